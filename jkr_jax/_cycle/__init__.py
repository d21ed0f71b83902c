"""A full viscoelastic JKR cycle: integrate the contact-edge kinetics in time.

Given an imposed history of the penetration δ(t) (displacement control) or of the force
F(t) (load control), piecewise linear through ``(times, values)``, the contact radius
obeys ``da/dt = V(a, t)``: the edge velocity that the flat-punch displacement
``d(a, t)`` imposes (`jkr_jax.edge_kinetics`; ``docs/theory.md``, edge
kinetics).  With ``r = d/d_eq`` the edge is at rest at ``r = 1``, grows for
``√k < r < 1`` and recedes for ``1 < r < 1/√k``; the speed diverges at both ends.

Near those ends the ODE is arbitrarily stiff (an edge at ``r → 1/√k`` moves at
``V ∝ 1/(1/√k − r)``), so the integration switches between modes (diffrax, adaptive
Tsit5, the history's kinks as step-size jump points; events end each segment):

* ``slow``: the kinetics ODE in ``ln a`` while ``G/w = r²`` stays inside the band
  ``[k(1 + f), (1 − f)/k]``, ``f = fast_tolerance``;
* ``fast receding`` / ``fast growing``: at the band's ends the edge moves faster than
  the speed ``V_f`` at which ``G_eff`` is within ``f`` of its instantaneous limit
  (``w/k`` receding, ``k w`` growing).  There ``G`` is held at the band's end and the
  radius follows the algebraic branch ``r(a, t) = r*``: ``d ln a/dt = −∂_t r/∂_{ln a} r``
  (non-stiff; samples are projected back onto the branch).  The segment ends when the
  branch's speed falls back to ``V_f`` (return to ``slow``, continuous in a and V) or at
  a fold (``∂_{ln a} r = 0``, located by Newton in (a, t)), where no nearby radius can
  carry the load: the edge jumps, at fixed far field, to the nearest stable radius on
  the branch (inward: snap-off; outward: jump-in) or, when none exists inward, the
  contact separates (pull-off);
* ``slaved``: a slow edge that relaxes onto the rate its drive asks for far faster than
  the drive changes (after `SLAVE_BUDGET` steps, or a run of segments that barely
  advance, where its stiffness is above `SLAVE_ENTER`) sits where
  ``h = (d ln a/dt)_slow − (d ln a/dt)_branch = 0`` (`Scene.slaved_gap`), to first
  order in 1/stiffness: ln a is then a root at each time, marched by root solves (the
  edge pinned near a band's end, or sliding along it);
* ``quasi-static``: when the whole band lies within ``f`` of ``w`` (``k`` close to 1)
  the edge follows relaxed JKR, ``r = 1``;
* ``separated``: under displacement control contact is made again (jump-in on the fast
  growing branch from ``a = 0``) when δ rises through 0; under load control the history
  ends at separation.

On a fast branch G is within ``f`` of its true value (``1e-4`` by default); forces
that depend on when the edge reaches the branch move by a few ``f`` (the separation
force by 2.2 f in ``benchmarks/cycle.py``).  It is the knob that trades accuracy for
steps.  The jumps are instantaneous: the kinetics has no
finite-speed state there (``docs/theory.md``).

Modules: `_scene` (the traced algebra and rates), `_segment` (integration in t and
in r), `_host` (event logic and the slaved march in NumPy), `_simulation` (the loop,
`jkr_cycle`), `_result` (`CycleResult`), `_replay` (`CycleTrace`, the
differentiable replay), `_data` (`CycleData`, a measured cycle; `history_from_record`).
"""

from ._data import CycleData, history_from_record, noise_of
from ._replay import CycleTrace
from ._result import CycleResult
from ._scene import CONTROLS
from ._simulation import jkr_cycle

__all__ = [
    "CONTROLS",
    "CycleData",
    "CycleResult",
    "CycleTrace",
    "history_from_record",
    "jkr_cycle",
    "noise_of",
]
