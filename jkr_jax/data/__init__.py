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
}


def path(name: str) -> Path:
    """Path of a bundled dataset (one of `DATASETS`)."""
    if name not in DATASETS:
        raise ValueError(f"no bundled dataset {name!r} (have {', '.join(DATASETS)})")
    return Path(str(resources.files(__name__).joinpath(name)))
