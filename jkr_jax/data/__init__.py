"""Bundled example datasets (synthetic; how each was made is in ``README.md`` here).

``path(name)`` gives the file; ``DATASETS`` maps each name to a one-line provenance
note.  ``python -m jkr_jax.data._make --out DIR`` regenerates them.
"""

from importlib import resources
from pathlib import Path

#: The material behind every dataset (SI units).
TRUTH = {
    "c": [0.3, 0.4, 0.25],  # Prony weights: psi(t) = 1 - sum c_i exp(-t/tau_i), k = 0.05
    "tau": [1e-5, 1e-2, 10.0],  # s
    "w": 0.05,  # J/m^2
    "E_inf": 1e6,  # Pa, reduced relaxed modulus
    "eps_inf": 1e-6,  # m, cohesive-zone size at E_inf
}
#: The rheometer behind ``dma.csv`` and ``dma_sweeps.csv``: TRUTH's Young's moduli
#: (E = 3/4 E* at nu = 1/2), sweeps shifted by WLF at T_ref.
DMA_SETTING = {"poisson": 0.5, "T_ref": 20.0, "C1": 8.86, "C2": 101.6}
JKR_SETTING = {"R": 2e-3, "w": 0.04, "E_inf": 1e6, "eps_inf": 1e-6, "k": 0.1, "T": 1.0}
PEEL_SETTING = {"angle": 90.0, "width": 0.02}

DATASETS = {
    "adhesion.csv": "G(V) of the 3-mode Prony material TRUTH, 20 receding + 20 growing "
    "points on 1e-7..10 m/s, 2.5 % Gaussian noise, sigma column = 2.5 % of G",
    "peel.csv": "steady 90 deg peel of TRUTH (width 0.02 m): force plateaus at 13 "
    "crosshead speeds 1e-7..1e-1 m/s, 2 % noise on the force",
    "jkr_cycle_1s.csv": "JKR displacement cycle of a three-element solid (JKR_SETTING), "
    "approach to 6 um, hold, retract to -12 um in 1 s; 1e-4 noise on a and F",
    "jkr_cycle_10s.csv": "JKR displacement cycle of a three-element solid (JKR_SETTING), "
    "approach to 6 um, hold, retract to -12 um in 10 s; 1e-4 noise on a and F",
    "jkr_cycle_100s.csv": "JKR displacement cycle of a three-element solid (JKR_SETTING), "
    "approach to 6 um, hold, retract to -12 um in 100 s; 1e-4 noise on a and F",
    "dma.csv": "DMA master curve of TRUTH at 20 C: Young's storage and loss moduli at 56 "
    "frequencies 1.6e-4..1.6e7 Hz (omega 1e-3..1e8 rad/s), 2 % noise on each, sigma columns = 2 %",
    "dma_sweeps.csv": "DMA frequency sweeps of TRUTH at -20..40 C (7 temperatures, 21 "
    "frequencies 0.01..100 Hz each), WLF-shifted (DMA_SETTING), 2 % noise, pyvisco layout",
    "rubber_prony.inp": "Abaqus card of TRUTH's exact relaxation series (creep_to_relaxation, "
    "Young's moduli, nu = 0.5)",
}


def path(name: str) -> Path:
    """Path of a bundled dataset (one of `DATASETS`)."""
    if name not in DATASETS:
        raise ValueError(f"no bundled dataset {name!r} (have {', '.join(DATASETS)})")
    return Path(str(resources.files(__name__).joinpath(name)))
