"""From the rheometer to adhesion: moduli, interconversion, DMA fits, shift factors, cards."""

from ._fit import RheologyFit, fit_rheology
from ._interconvert import creep_to_relaxation, relaxation_to_creep
from ._moduli import (
    MODULI,
    RelaxationProny,
    complex_compliance,
    complex_modulus,
    loss_modulus,
    loss_tangent,
    reduced_factor,
    relaxation_modulus,
    storage_modulus,
)
from ._shift import MasterCurve, arrhenius_shift, fit_master_curve, wlf_shift

__all__ = [
    "MODULI",
    "MasterCurve",
    "arrhenius_shift",
    "fit_master_curve",
    "wlf_shift",
    "RelaxationProny",
    "RheologyFit",
    "fit_rheology",
    "complex_compliance",
    "complex_modulus",
    "creep_to_relaxation",
    "loss_modulus",
    "loss_tangent",
    "reduced_factor",
    "relaxation_modulus",
    "relaxation_to_creep",
    "storage_modulus",
]
