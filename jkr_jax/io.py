"""Files: CSV tables, creep models and fit results as JSON, Prony series and DMA tables
(SI units throughout).

Formats (all documented in the README):

* adhesion data — CSV with a header row, columns ``velocity`` (m/s, > 0), ``G``
  (J/m², > 0), ``contact`` (``receding`` | ``growing``) and optionally ``sigma``
  (J/m², > 0: standard uncertainty of G); other columns are ignored, lines starting
  with ``#`` are comments.
* creep model — JSON ``{"model": "ThreeElement", "k": 0.01, "T": 1.0, "E_inf": 1.0}``
  (or ``Prony`` with lists ``c``, ``tau``; ``LogNormalSpectrum`` with ``c``, ``tau``,
  ``sigma``; ``PowerLaw`` with ``k``, ``T``, ``n``).  A saved fit result is a model too.
* fit result — JSON (``"format": "jkr_jax.fit/1"``) with ``w``, ``k``, ``c``, ``tau``,
  their standard deviations and the fit's diagnostics; `load_fit` reads it back and
  its ``.model`` is the fitted `Prony` spectrum.
* relaxation Prony series — a CSV table, an ANSYS or an Abaqus card (`read_prony`,
  `write_prony`); DMA tables of storage and loss moduli (`read_dma`).

Every writer here is atomic (a temporary file in the target folder, then a rename) and
refuses to replace an existing file unless ``force=True``.  This module is the public
face of `jkr_jax._files`, where each format has its module; the core of `jkr_jax` does
not import it.
"""

from ._files._atomic import OutputSet, write_atomically
from ._files._csv import (
    CONTACT_LABELS,
    UNITS,
    read_adhesion,
    read_table,
    table_header,
    table_text,
    write_table,
)
from ._files._dma import KELVIN_OFFSET, dma_table_text, read_dma
from ._files._json import (
    FIT_FORMAT,
    RHEOLOGY_FORMAT,
    SavedFit,
    cycle_fit_to_dict,
    fit_to_dict,
    load_fit,
    load_model,
    model_from_dict,
    model_to_dict,
    read_json,
    rheology_to_dict,
    save_fit,
    save_model,
    save_rheology,
    zone_of,
)
from ._files._prony import (
    FORMATS,
    abaqus_text,
    ansys_text,
    prony_format,
    prony_table_text,
    read_abaqus,
    read_ansys,
    read_prony,
    read_prony_table,
    write_prony,
)

__all__ = [
    "CONTACT_LABELS",
    "FIT_FORMAT",
    "FORMATS",
    "KELVIN_OFFSET",
    "RHEOLOGY_FORMAT",
    "UNITS",
    "OutputSet",
    "SavedFit",
    "abaqus_text",
    "ansys_text",
    "cycle_fit_to_dict",
    "dma_table_text",
    "fit_to_dict",
    "load_fit",
    "load_model",
    "model_from_dict",
    "model_to_dict",
    "prony_format",
    "prony_table_text",
    "read_abaqus",
    "read_adhesion",
    "read_ansys",
    "read_dma",
    "read_json",
    "read_prony",
    "read_prony_table",
    "read_table",
    "rheology_to_dict",
    "save_fit",
    "save_model",
    "save_rheology",
    "table_header",
    "table_text",
    "write_atomically",
    "write_prony",
    "write_table",
    "zone_of",
]
