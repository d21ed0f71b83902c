"""Tabulated functionals: any creep law at the speed of a few exponential modes.

A sweep of many velocities for one material evaluates ψ1 (and ψ0) a few times per
velocity inside the dwell-time solve; for a quadrature law (`PowerLaw`) or a
finely discretised spectrum (`LogNormalSpectrum`, hundreds of modes) each
evaluation costs a full rule.  `tabulate` evaluates the normalised functionals
once, on Chebyshev nodes of equal panels in ``ln t``, and represents each
``ln ψ_F(ln t)`` by its piecewise Chebyshev interpolant; the result is a creep
model (`Tabulated`) that every function of the library accepts, whose functionals
cost one small polynomial per evaluation.

Accuracy: ``ln ψ_F`` is smooth (ψ_F is a sigmoid in ln t between k and 1), so the
interpolant converges geometrically in the order; the table's error estimate is
the size of the last two Chebyshev coefficients on each panel (the next ones are
smaller still), and `tabulate` doubles the number of panels until it is below the
requested ``rtol`` — a bound on the relative error of every ψ_F, hence of t_r and
G_eff up to a factor of order one.  Outside ``[t_min, t_max]`` the table holds its
end values: give the range of dwell times the sweep needs (`dwell_time_range`).

Derivatives: the coefficients are a fixed linear map of the node values, which are
the exact functionals of the material, so ``jax.grad`` of anything computed on a
table built inside the differentiated function flows to the material's
parameters (give ``panels`` then: the adaptive choice needs concrete values).
"""

import math

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array

from ._chebyshev import chebyshev_matrices, clenshaw, derivative_matrix
from ._creep import AbstractCreep, _modulus_ratio_constraint
from ._quadrature import TimeQuadrature
from ._runtime._arrays import cast_floats, common_float_dtype, is_concrete, traced
from ._runtime._checks import check_positive, show
from ._runtime._xla import fast_jit
from ._zone import DOUBLE_HERTZ, AbstractZone, check_zone

KINDS = ("creep", "coupling", "opening", "closing")
DEFAULT_ORDER = 16
MAX_PANELS = 1 << 14


class Tabulated(AbstractCreep):
    """A creep model whose functionals come from a table (see `tabulate`).

    ``coeffs[i, p]`` are the Chebyshev coefficients of ``ln ψ_F`` (F = `KINDS[i]`:
    creep, coupling, opening, closing) on panel p of width ``panel_width`` starting
    at ``log_t_lo + p · panel_width``; ``k`` and ``E_inf`` are the material's;
    ``zone`` is the cohesive zone whose functionals the table holds.
    """

    coeffs: Array
    log_t_lo: Array
    panel_width: Array
    k: Array
    E_inf: Array
    zone: AbstractZone = eqx.field(static=True, default=DOUBLE_HERTZ)

    def constraints(self):
        return (*super().constraints(), _modulus_ratio_constraint(self.k))

    def _parameters(self):
        return {**super()._parameters(), "k": (0, 0.5)}

    def _panel(self, log_t):
        """Panel index and local coordinate ``x ∈ [-1, 1]`` of ``ln t`` (clamped)."""
        panels = self.coeffs.shape[1]
        s = (log_t - self.log_t_lo) / self.panel_width
        s = jnp.clip(jnp.where(jnp.isfinite(s), s, jnp.where(s > 0, panels, 0.0)), 0.0, panels)
        start = jnp.minimum(jnp.floor(s), panels - 1)
        return start.astype(jnp.int32), 2.0 * (s - start) - 1.0

    def log_functional(self, log_t, kind: str, derivatives: int = 0):
        """``ln ψ_F`` at ``ln t`` and, with ``derivatives``, its first (and second)
        derivative with respect to ``ln t``; zero slopes outside the table."""
        a = self.coeffs[KINDS.index(kind)]  # (panels, order)
        index, x = self._panel(log_t)
        out = [clenshaw(a[index], x)]
        if derivatives:
            D = jnp.asarray(derivative_matrix(a.shape[-1]), a.dtype)
            end = self.log_t_lo + self.coeffs.shape[1] * self.panel_width
            inside = (log_t >= self.log_t_lo) & (log_t <= end)
            scale = 2.0 / self.panel_width
            for _ in range(derivatives):
                a = a @ D  # per panel, before the gather: cheap
                value = (scale ** len(out)) * clenshaw(a[index], x)
                out.append(jnp.where(inside, value, 0.0))
        return out[0] if not derivatives else tuple(out)

    def normalised(self, t):
        t = jnp.asarray(t)
        log_t = jnp.log(jnp.where(t > 0, t, 1.0))
        return jnp.where(t > 0, jnp.exp(self.log_functional(log_t, "creep")), self.k)


def tabulated_functional(model: Tabulated, log_t, kind, derivatives=0):
    """``ψ_F`` (and ``D ψ_F``, ``D² ψ_F`` with ``D = t d/dt``) from the table."""
    if not derivatives:
        return jnp.exp(model.log_functional(log_t, kind))
    f, *d = model.log_functional(log_t, kind, derivatives)
    psi = jnp.exp(f)
    if derivatives == 1:
        return psi, psi * d[0]
    return psi, psi * d[0], psi * (d[1] + d[0] * d[0])


@fast_jit
def _build(model, log_t_lo, width, panels: int, order: int, quadrature, zone):
    """Coefficients ``(4, panels, order)`` of ``ln ψ_F`` (differentiable in the model)."""
    from ._functionals import normalised_functional

    x, C = chebyshev_matrices(order)
    dtype = common_float_dtype(model, log_t_lo)
    starts = log_t_lo + width * jnp.arange(panels, dtype=dtype)
    log_t = starts[:, None] + (0.5 * width) * (jnp.asarray(x, dtype) + 1.0)[None, :]
    tiny = jnp.finfo(dtype).tiny
    values = jnp.stack(
        [
            jnp.log(
                jnp.maximum(normalised_functional(model, log_t, kind, quadrature, zone=zone), tiny)
            )
            for kind in KINDS
        ]
    )
    return values @ jnp.asarray(C, dtype)


def table_of(
    model,
    log_t_lo,
    log_t_hi,
    panels: int,
    order: int = DEFAULT_ORDER,
    quadrature=None,
    zone: AbstractZone = DOUBLE_HERTZ,
):
    """The `Tabulated` model on ``panels`` equal panels of ``[log_t_lo, log_t_hi]``.

    No checks and nothing on the host: usable with traced models and bounds (the fit
    rebuilds its spectrum's table at every evaluation, differentiably).
    """
    from ._functionals import DEFAULT_QUADRATURE

    quadrature = DEFAULT_QUADRATURE if quadrature is None else quadrature
    log_t_lo, width = traced(log_t_lo, (log_t_hi - log_t_lo) / panels)  # no recompile per range
    coeffs = _build(model, log_t_lo, width, panels, order, quadrature, zone)
    return Tabulated(coeffs, log_t_lo, width, model.k, model.E_inf, zone)


def _error_estimate(coeffs) -> float:
    """Largest ``|a_{n-2}| + |a_{n-1}|`` over panels and functionals (ln units)."""
    tail = np.abs(np.asarray(coeffs[..., -2:], dtype=np.float64)).sum(-1)
    return float(np.max(tail))


def dwell_time_range(model: AbstractCreep, V, *, eps0=None, eps_inf=None) -> tuple:
    """``(t_min, t_max)``: the dwell times velocities V can have, ``[ε_inf/V_max,
    ε0/V_min]`` (``t_r ψ1(t_r) = ε_inf/V`` with ψ1 between k and 1)."""
    V = np.asarray(V, dtype=np.float64)
    check_positive("V", V)
    k = float(model.k)
    if (eps0 is None) == (eps_inf is None):
        raise ValueError("give exactly one length scale: eps0 or eps_inf")
    length = np.asarray(eps_inf if eps0 is None else eps0, dtype=np.float64)
    check_positive("eps0" if eps_inf is None else "eps_inf", length)
    e_inf = length if eps0 is None else k * length
    return float(np.min(e_inf) / V.max()), float(np.max(e_inf) / (k * V.min()))


def tabulate(
    model: AbstractCreep,
    t_min: float,
    t_max: float,
    *,
    rtol: float = 1e-10,
    order: int = DEFAULT_ORDER,
    panels: int | None = None,
    quadrature: TimeQuadrature | None = None,
    zone: AbstractZone | str = DOUBLE_HERTZ,
) -> Tabulated:
    """Tabulate a material's normalised functionals over ``[t_min, t_max]``.

    Parameters
    ----------
    model
        Any creep model (`PowerLaw`, `LogNormalSpectrum`, a many-mode `Prony`, ...).
    t_min, t_max
        The range of dwell times needed, ``0 < t_min < t_max`` (a sweep's:
        `dwell_time_range`).  Outside it the table holds its end values.
    rtol
        Requested bound on the relative error of every functional (default 1e-10;
        float64 reaches 1e-13).  The number of panels is doubled from one per unit
        of ``ln t`` until the error estimate (last Chebyshev coefficients) meets it;
        ``panels`` fixes it instead (needed when the model is traced, e.g. under
        ``jax.grad``).
    order
        Chebyshev nodes per panel (default 16).
    quadrature
        The time quadrature used to build the table for laws without exponential
        modes (default `TimeQuadrature()`).
    zone
        The cohesive zone whose functionals are tabulated (`DoubleHertz` default,
        `Dugdale`); the table then serves that zone only (another raises).

    Returns
    -------
    Tabulated
        A creep model: pass it to `g_eff`, `edge_response`, `dwell_time`, ... in place
        of ``model``.  ``benchmarks/forward.py`` measures its cost and error.
    """
    from ._functionals import DEFAULT_QUADRATURE

    if isinstance(model, Tabulated):
        raise TypeError("model is already tabulated")
    quadrature = DEFAULT_QUADRATURE if quadrature is None else quadrature
    zone = check_zone(zone)
    for name, value in (("t_min", t_min), ("t_max", t_max)):
        check_positive(name, value)
    if not float(t_min) < float(t_max):
        raise ValueError(f"need t_min < t_max, got {show(t_min)} and {show(t_max)}")
    if not isinstance(order, int) or order < 4:
        raise ValueError(f"order must be an integer >= 4, got {show(order)}")
    dtype = common_float_dtype(model)
    model = cast_floats(model, dtype)
    lo, hi = math.log(float(t_min)), math.log(float(t_max))
    span = hi - lo
    if panels is not None:
        if not isinstance(panels, int) or panels < 1:
            raise ValueError(f"panels must be a positive integer, got {show(panels)}")
        counts = [panels]
    else:
        if not rtol > 0:
            raise ValueError(f"rtol must be positive, got {show(rtol)}")
        if not is_concrete(model):
            raise ValueError(
                "the adaptive table size needs a concrete model: under jax.grad/jit give "
                "panels= (e.g. the count a concrete tabulate chose)"
            )
        first = max(1, math.ceil(span))
        counts = []
        while first <= MAX_PANELS:
            counts.append(first)
            first *= 2
    bounds = jnp.asarray(lo, dtype), jnp.asarray(hi, dtype)
    previous = math.inf
    for count in counts:
        table = table_of(model, *bounds, count, order, quadrature, zone)
        if panels is not None:
            return table
        estimate = _error_estimate(table.coeffs)
        if estimate <= rtol:
            return table
        if estimate > 0.5 * previous:  # no longer converging: rounding level reached
            break
        previous = estimate
    raise ValueError(
        f"tabulate: rtol={show(rtol)} not reached with {count} panels of order {order} "
        f"(estimate {estimate:.2g}, the rounding level of {jnp.dtype(dtype).name}?); "
        "loosen rtol or raise order"
    )
