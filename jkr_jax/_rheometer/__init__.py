"""From the rheometer to adhesion: moduli and their conventions (`_moduli`),
creep <-> relaxation interconversion (`_interconvert`), DMA fits (`_fit`) and shift
factors of time-temperature superposition (`_shift`).  The public names are
re-exported by `jkr_jax`; this ``__init__`` re-exports nothing, so that the file
readers below it can import `_moduli` without pulling in the fits above it.
"""
