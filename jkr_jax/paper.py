"""The data of the seed paper's figures 3–7 (Barthel & Frétigny 2009), from the library.

Each ``figure_N(k, points)`` returns a dict of NumPy columns for the three-element
model of the paper (``T = 1``, ``E_inf* = 1``, lengths in units of ``ε0``), so velocities
are ``V T/ε0`` and times ``t/T``:

* 3 ``Fig_Cohesive_Zone_Size``  — ε/ε0 for opening (receding) and closing (growing) cracks;
* 4 ``Fig_Dwell_Time``          — t_r/T for both;
* 5 ``Fig_Coupling_Coefficient``— C E_inf*/2 for both (1 receding; φ0(t_r) E_inf*/2 growing);
* 6 ``Fig_Effective_Adhesion``  — G_eff/w for both, with the product rule / creep-function
  approximation (appendix B, Eq_G_eff_rec_GJ / Eq_G_eff_grow_GJ, p = 1/3);
* 7 ``Fig_Effective_Compliance``— E_inf* φ1/2 for opening and closing cracks against
  t/T with the creep-function approximation ψ(t/3) (and ψ(2t/3) for closing), and the
  coupling φ0 with its short-time form ψ(t/2).

The figures are plotted by `jkr_jax.plot.paper_figure` (``jkr-jax figures``).
"""

from __future__ import annotations

import numpy as np

from ._adhesion import edge_response, g_eff_creep_approximation
from ._creep import ThreeElement
from ._functionals import phi, phi0, phi1_closing, phi1_opening
from ._runtime._arrays import x64
from ._runtime._checks import show

TITLES = {
    3: "Cohesive zone size (Fig_Cohesive_Zone_Size)",
    4: "Dwell time (Fig_Dwell_Time)",
    5: "Coupling coefficient (Fig_Coupling_Coefficient)",
    6: "Effective adhesion energy (Fig_Effective_Adhesion)",
    7: "Effective compliances (Fig_Effective_Compliance)",
}
CONTACTS = {"opening": "receding", "closing": "growing"}


def _model(k):
    if not 0 < k <= 1:
        raise ValueError(f"k must lie in (0, 1], got {show(k)}")
    return ThreeElement(k=np.float64(k), T=np.float64(1.0))


def velocities(points: int = 121) -> np.ndarray:
    """V T/ε0 from 1e-4 to 1e4, the paper's range."""
    if points < 2:
        raise ValueError(f"need at least 2 points, got {points}")
    return np.logspace(-4, 4, points)


def _edges(k, points):
    V = velocities(points)
    with x64():  # the model too: built outside, its k would keep float32 rounding
        model = _model(k)
        out = {"V": V}
        for crack, contact in CONTACTS.items():
            r = edge_response(model, V, eps0=1.0, contact=contact)
            out[crack] = {f: np.asarray(getattr(r, f)) for f in ("dwell_time", "zone_size")}
            out[crack]["coupling"] = np.asarray(r.coupling) * float(model.E_inf) / 2
            out[crack]["g_eff"] = np.asarray(r.g_eff)
            out[crack]["product_rule"] = np.asarray(
                g_eff_creep_approximation(model, V, eps0=1.0, contact=contact)
            )
    return out


# figure -> {column: (crack, field)} of the edge response
_EDGE_COLUMNS = {
    3: {"eps_opening": ("opening", "zone_size"), "eps_closing": ("closing", "zone_size")},
    4: {"t_r_opening": ("opening", "dwell_time"), "t_r_closing": ("closing", "dwell_time")},
    5: {"C_receding": ("opening", "coupling"), "C_growing": ("closing", "coupling")},
    6: {
        "G_receding": ("opening", "g_eff"),
        "G_growing": ("closing", "g_eff"),
        "product_rule_receding": ("opening", "product_rule"),
        "product_rule_growing": ("closing", "product_rule"),
    },
}


def _edge_figure(number, k, points):
    e = _edges(k, points)
    return {"V": e["V"]} | {
        name: e[crack][field] for name, (crack, field) in _EDGE_COLUMNS[number].items()
    }


def figure_3(k: float = 0.01, points: int = 121) -> dict:
    """Fig_Cohesive_Zone_Size: ``V``, ``eps_opening``, ``eps_closing`` (ε/ε0)."""
    return _edge_figure(3, k, points)


def figure_4(k: float = 0.01, points: int = 121) -> dict:
    """Fig_Dwell_Time: ``V``, ``t_r_opening``, ``t_r_closing`` (t_r/T)."""
    return _edge_figure(4, k, points)


def figure_5(k: float = 0.01, points: int = 121) -> dict:
    """Fig_Coupling_Coefficient: ``V``, ``C_receding``, ``C_growing`` (C E∞*/2)."""
    return _edge_figure(5, k, points)


def figure_6(k: float = 0.01, points: int = 121) -> dict:
    """Fig_Effective_Adhesion: ``V``, ``G_receding``, ``G_growing`` (G_eff/w) and the
    product rule ``product_rule_receding``, ``product_rule_growing``."""
    return _edge_figure(6, k, points)


def figure_7(k: float = 0.01, points: int = 121) -> dict:
    """Fig_Effective_Compliance: against ``t`` (t/T), E∞* φ/2 of ``phi1_opening``,
    ``phi1_closing``, the creep function at t/3 and 2t/3, ``phi0`` and its short-time
    form ``phi0_short_time`` = ψ(t/2)."""
    if points < 2:
        raise ValueError(f"need at least 2 points, got {points}")
    t = np.logspace(-3, 3, points)
    with x64():
        model = _model(k)
        scale = float(model.E_inf) / 2
        return {
            "t": t,
            "phi1_opening": np.asarray(phi1_opening(model, t)) * scale,
            "phi1_closing": np.asarray(phi1_closing(model, t)) * scale,
            "creep_t_over_3": np.asarray(phi(model, t / 3)) * scale,
            "creep_2t_over_3": np.asarray(phi(model, 2 * t / 3)) * scale,
            "phi0": np.asarray(phi0(model, t)) * scale,
            "phi0_short_time": np.asarray(phi(model, t / 2)) * scale,
        }


FIGURES = {3: figure_3, 4: figure_4, 5: figure_5, 6: figure_6, 7: figure_7}


def figure_data(number: int, k: float = 0.01, points: int = 121) -> dict:
    """Columns of the paper's figure ``number`` (3–7)."""
    if number not in FIGURES:
        raise ValueError(f"the paper's figures with data are 3-7, got {show(number)}")
    return FIGURES[number](k, points)
