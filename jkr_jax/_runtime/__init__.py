"""Runtime support shared by every layer: arrays and dtypes, input checks, padding
buckets, XLA's compile options and compiled programs kept on disk.

This package imports nothing else of `jkr_jax`, so any module may use it.  Its
``__init__`` re-exports nothing: importers name the module (``from ._runtime._checks
import show``), which keeps the import graph exact.
"""
