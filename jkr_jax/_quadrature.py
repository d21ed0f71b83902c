"""Gauss–Legendre rules, built once on the host in float64 and cast at use.

Two graded composite rules serve the functionals:

* `TimeQuadrature`: integrals ``∫_0^1 w(u) ψ(t u) du`` for creep laws without an
  exponential form (Eq_Phi_0, Eq_Effective_Compliance_Opening/_Closing after the
  change of variable ``τ = t u``).  Panels are uniform in ``ln u`` (one decade each by
  default) down to ``u = 10**-decades``, so a creep feature at a time far shorter than
  ``t`` is still resolved; the remaining sliver ``[0, 10**-decades]`` is a one-point
  rule whose weight is exact.
* `normal_rule`: integrals ``∫ N(z) f(z) dz`` over a standard normal density,
  truncated at ``±half_width`` and split into equal panels, used to turn a log-normal
  retardation spectrum into effective exponential modes.
"""

import dataclasses
import functools
import math

import numpy as np

from ._runtime._checks import show
from ._zone import DOUBLE_HERTZ


@functools.cache
def gauss_legendre(order: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights of the ``order``-point Gauss–Legendre rule on ``[-1, 1]``."""
    if not isinstance(order, int) or order < 1:
        raise ValueError(f"quadrature order must be a positive integer, got {show(order)}")
    nodes, weights = np.polynomial.legendre.leggauss(order)
    return nodes, weights


def composite(order: int, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Composite Gauss–Legendre rule on consecutive panels ``edges[i]..edges[i+1]``."""
    nodes, weights = gauss_legendre(order)
    left, right = edges[:-1, None], edges[1:, None]
    half = 0.5 * (right - left)
    x = (0.5 * (left + right) + half * nodes).ravel()
    w = (half * weights).ravel()
    return x, w


def _require_positive_integers(rule) -> None:
    """Every field of a quadrature rule must be a positive integer (a ValueError names it)."""
    for field in dataclasses.fields(rule):
        value = getattr(rule, field.name)
        if not isinstance(value, int) or isinstance(value, bool) or value < 1:
            raise ValueError(
                f"{type(rule).__name__}.{field.name} must be a positive integer, got {show(value)}"
            )


@dataclasses.dataclass(frozen=True)
class TimeQuadrature:
    """Quadrature in time for creep laws without exponential modes.

    The functionals ``∫_0^1 w(u) ψ(t u) du`` are integrated in ``v = ln u`` on panels
    of ``1/panels_per_decade`` decades from ``u = 1`` down to ``u = 10**-decades``,
    with ``order`` Gauss–Legendre nodes per panel.  Cost is proportional to
    ``order * panels_per_decade * decades`` evaluations of ψ per time.

    Parameters
    ----------
    order
        Gauss–Legendre nodes per panel (default 12).
    panels_per_decade
        Panels per decade of ``u`` (default 1).
    decades
        Decades of ``u`` covered (default 20). Features of ψ at times shorter than
        ``t * 10**-decades`` contribute at most ``10**-decades`` to a functional.

    Notes
    -----
    With the defaults (241 nodes) the `PowerLaw` functionals agree with mpmath
    references to 1e-15 (n <= 1), 3e-12 (n = 2) and 2e-8 (n = 4) relative for
    ``t/T`` in [1e-8, 1e8]; ``order=8`` (161 nodes) gives 1e-11 for n <= 1 but 5e-8
    at n = 2.  ``benchmarks/forward.py`` prints the error-versus-cost table.
    """

    order: int = 12
    panels_per_decade: int = 1
    decades: int = 20

    def __post_init__(self):
        _require_positive_integers(self)

    @property
    def size(self) -> int:
        """Number of evaluations of ψ per time and functional."""
        return self.order * self.panels_per_decade * self.decades + 1

    def rule(self, kind: str, zone=None) -> tuple[np.ndarray, np.ndarray]:
        """Nodes ``u`` in (0, 1) and weights for the functional ``kind`` of ``zone``
        (a `jkr_jax.DoubleHertz` (default) or `jkr_jax.Dugdale` cohesive zone; float64)."""
        if zone is None:
            zone = DOUBLE_HERTZ
        return _time_rule(self.order, self.panels_per_decade, self.decades, kind, zone)


# Where a zone's weights are singular at u = 1 (Dugdale: 1/sqrt(1 - u)), the rule
# switches at u = 1/2 from ln u to s = sqrt(1 - u), in which the weight times du is
# smooth; the log panels then end at u = 1/10 plus one panel [1/10, 1/2].
_SWITCH = 0.5


@functools.cache
def _time_rule(order, panels_per_decade, decades, kind, zone):
    n_panels = panels_per_decade * decades
    v_min = -decades * math.log(10.0)
    if zone.singular_at_one:
        edges = np.linspace(v_min, -math.log(10.0), n_panels - panels_per_decade + 1)
        v, wv = composite(order, np.append(edges, math.log(_SWITCH)))
        s, ws = composite(order, np.linspace(0.0, math.sqrt(1.0 - _SWITCH), 3))
        u_s = 1.0 - s * s
        # W(u) du = W(1 - s^2) 2 s ds, finite at s = 0
        w_s = ws * 2.0 * s * zone.weight(kind, u_s)
    else:
        v, wv = composite(order, np.linspace(v_min, 0.0, n_panels + 1))
        u_s = w_s = np.zeros(0)
    u = np.exp(v)
    w = wv * u * zone.weight(kind, u)
    u_min = math.exp(v_min)
    u = np.concatenate([[0.5 * u_min], u, u_s])
    w = np.concatenate([[zone.weight_integral(kind, u_min)], w, w_s])
    return u, w


@functools.cache
def normal_rule(order: int, panels: int, half_width: float) -> tuple[np.ndarray, np.ndarray]:
    """Nodes ``z`` and weights for ``∫ N(z) f(z) dz``, normalised to sum to one.

    Renormalising absorbs the truncated tail mass (``erfc(half_width/√2)``), so a
    constant ``f`` is integrated exactly.
    """
    if not isinstance(panels, int) or panels < 1:
        raise ValueError(f"number of panels must be a positive integer, got {show(panels)}")
    if not half_width > 0:
        raise ValueError(f"half_width must be positive, got {show(half_width)}")
    z, w = composite(order, np.linspace(-half_width, half_width, panels + 1))
    w = w * np.exp(-0.5 * z * z)
    return z, w / w.sum()


@dataclasses.dataclass(frozen=True)
class FourierQuadrature:
    """Quadrature of ``∫_0^∞ ψ'(t) e^{−iωt} dt`` for creep laws without exponential modes.

    The complex compliance of such a law (`jkr_jax.complex_compliance`) needs a
    one-sided Fourier integral of the creep rate.  In ``x = ωt`` it is split in three:

    * ``0 < x ≤ π``: ``∫ ψ' dx`` is exactly ``ψ(π/ω) − ψ(0)``; the rest,
      ``∫ (dψ/d ln t)(e^{−ix} − 1) d ln x``, is a composite Gauss–Legendre rule on
      ``log_panels`` panels of one e-fold each below ``x = π`` (its integrand vanishes
      like ``x``, so the part below ``x = π e^{−log_panels}`` is negligible);
    * ``π ≤ x ≤ (2 periods + 1) π``: one panel per period of ``e^{−ix}``;
    * beyond: the asymptotic expansion from repeated integration by parts,
      ``e^{−iX} Σ_{n<4} (−i)^{n+1} g^{(n)}(X)`` with ``g(x) = ψ'(x/ω)/ω`` (derivatives
      by forward-mode AD).

    Parameters
    ----------
    order
        Gauss–Legendre nodes per panel (default 16).
    log_panels
        Panels, one e-fold each, of the logarithmic part (default 40: down to
        ``x = 1.3e-17``).
    periods
        Periods of ``e^{−ix}`` integrated panel by panel before the asymptotic tail
        (default 64; the tail's error falls like ``periods^-5``).

    Notes
    -----
    Cost: ``order × (log_panels + periods)`` evaluations of ``dψ/d ln t`` per
    frequency (1 664 with the defaults).  Against the exact three-element compliance
    and mpmath references for `PowerLaw` (``tests/test_rheometer.py``), the default
    rule agrees to 1e-9 relative or better for n = 0.5, 1 and 2 (what the tests pin);
    steeper laws (a transition narrower than one e-fold of time) need more, narrower
    panels.
    """

    order: int = 16
    log_panels: int = 40
    periods: int = 64

    def __post_init__(self):
        _require_positive_integers(self)

    @property
    def size(self) -> int:
        """Evaluations of ``dψ/d ln t`` per frequency (the tail's four derivatives aside)."""
        return self.order * (self.log_panels + self.periods)

    def rule(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
        """``(ln x, weights in ln x, x, weights in x, X)`` in float64: the logarithmic
        part, the periodic part and the start ``X`` of the asymptotic tail."""
        return _fourier_rule(self.order, self.log_panels, self.periods)


@functools.cache
def _fourier_rule(order, log_panels, periods):
    log_x, w_log = composite(order, math.log(math.pi) - np.arange(log_panels, -1, -1.0))
    end = (2 * periods + 1) * math.pi
    x, w_x = composite(order, np.linspace(math.pi, end, periods + 1))
    return log_x, w_log, x, w_x, end
