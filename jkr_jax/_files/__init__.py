"""File formats, one module each: atomic writes (`_atomic`), CSV tables and adhesion
data (`_csv`), models and fit results as JSON (`_json`), relaxation Prony series as
tables and FE cards (`_prony`), DMA tables (`_dma`).  `jkr_jax.io` is their public
face; this ``__init__`` re-exports nothing.
"""
