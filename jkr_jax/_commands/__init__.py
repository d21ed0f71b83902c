"""The commands of ``jkr-jax``, parsed by `jkr_jax.cli`: `_shared` (what they share),
`_adhesion`, `_rheometer` and `_theories` (the commands, each module adding its own
subparsers).  This ``__init__`` re-exports nothing."""
