"""jkr_jax: effective adhesion of elastomer contacts from their creep function.

Implements Barthel & Frétigny, J. Phys. D 42 (2009) as jit-compiled, vmappable,
differentiable JAX functions.  See the README for conventions.
"""

import importlib

from ._adhesion import (
    EdgeResponse,
    coupling,
    dwell_time,
    edge_response,
    g_eff,
    g_eff_creep_approximation,
    zone_size,
)
from ._batch import fit_many
from ._contact import (
    ContactState,
    PullOff,
    hertz_force,
    hertz_penetration,
    jkr_force,
    jkr_penetration,
    jkr_pull_off,
    jkr_stress_intensity,
    viscoelastic_contact,
)
from ._creep import (
    AbstractCreep,
    AbstractExponentialCreep,
    CreepFunction,
    LogNormalSpectrum,
    ModifiedPowerLaw,
    PowerLaw,
    Prony,
    ThreeElement,
)
from ._dwell import DwellSolver
from ._fit import FitResult, fit
from ._functionals import phi, phi0, phi1_closing, phi1_opening
from ._inverse import Band, IdentifiabilityWarning
from ._inverse._knobs import Optimiser, SpectrumGrid
from ._inverse._sample import Posterior, Sampling
from ._kinetics import GROWING, JUMP_IN, RECEDING, REST, SNAP_OFF, EdgeKinetics, edge_kinetics
from ._persson import persson_brener
from ._quadrature import FourierQuadrature, TimeQuadrature
from ._reduce import AdhesionData, ReductionWarning, local_slope, reduce_jkr, reduce_peel
from ._rheometer._fit import RheologyData, RheologyFit, fit_rheology
from ._rheometer._interconvert import creep_to_relaxation, relaxation_modulus, relaxation_to_creep
from ._rheometer._moduli import (
    RelaxationProny,
    complex_compliance,
    complex_modulus,
    loss_modulus,
    loss_tangent,
    reduced_factor,
    storage_modulus,
)
from ._rheometer._shift import MasterCurve, arrhenius_shift, fit_master_curve, wlf_shift
from ._runtime._programs import keep_compiled_programs
from ._table import Tabulated
from ._tabulate import dwell_time_range, tabulate
from ._zone import AbstractZone, DoubleHertz, Dugdale

__all__ = [
    "Band",
    "DwellSolver",
    "Optimiser",
    "RheologyData",
    "SpectrumGrid",
    "FitResult",
    "IdentifiabilityWarning",
    "Posterior",
    "Sampling",
    "fit",
    "fit_many",
    "keep_compiled_programs",
    "CycleData",
    "CycleFit",
    "CycleResult",
    "CycleTrace",
    "jkr_cycle",
    "fit_cycles",
    "history_from_record",
    "EdgeKinetics",
    "GROWING",
    "JUMP_IN",
    "RECEDING",
    "REST",
    "SNAP_OFF",
    "edge_kinetics",
    "AdhesionData",
    "ReductionWarning",
    "local_slope",
    "reduce_jkr",
    "reduce_peel",
    "ContactState",
    "PullOff",
    "hertz_force",
    "hertz_penetration",
    "jkr_force",
    "jkr_penetration",
    "jkr_pull_off",
    "jkr_stress_intensity",
    "viscoelastic_contact",
    "EdgeResponse",
    "coupling",
    "dwell_time",
    "edge_response",
    "g_eff",
    "g_eff_creep_approximation",
    "zone_size",
    "AbstractCreep",
    "AbstractExponentialCreep",
    "CreepFunction",
    "LogNormalSpectrum",
    "ModifiedPowerLaw",
    "PowerLaw",
    "Prony",
    "ThreeElement",
    "TimeQuadrature",
    "FourierQuadrature",
    "RelaxationProny",
    "MasterCurve",
    "arrhenius_shift",
    "fit_master_curve",
    "wlf_shift",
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
    "Tabulated",
    "dwell_time_range",
    "tabulate",
    "phi",
    "phi0",
    "phi1_closing",
    "phi1_opening",
    "persson_brener",
    "AbstractZone",
    "DoubleHertz",
    "Dugdale",
]

# Imported on first use (PEP 562): the JKR cycle needs diffrax and optimistix, which
# would slow every `import jkr_jax` and every command line run.
_LAZY = {
    "CycleData": "._cycle",
    "CycleFit": "._cyclefit",
    "fit_cycles": "._cyclefit",
    "history_from_record": "._cycle",
    "CycleResult": "._cycle",
    "CycleTrace": "._cycle",
    "jkr_cycle": "._cycle",
}


def __getattr__(name):
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted({*globals(), *_LAZY})
