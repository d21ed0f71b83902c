"""Building tables (`tabulate`, `table_of`): the normalised functionals of a material
evaluated on Chebyshev nodes of equal panels in ``ln t``.  This sits above
`jkr_jax._functionals`, which evaluates both the exact functionals the nodes need and
the `Tabulated` models it returns (`jkr_jax._table`: accuracy and derivatives there)."""

import math

import jax.numpy as jnp
import numpy as np

from ._chebyshev import chebyshev_matrices
from ._creep import AbstractCreep
from ._functionals import DEFAULT_QUADRATURE, normalised_functional
from ._quadrature import TimeQuadrature
from ._runtime._arrays import cast_floats, common_float_dtype, is_concrete, traced
from ._runtime._checks import check_positive, show
from ._runtime._xla import fast_jit
from ._table import KINDS, Tabulated
from ._zone import DOUBLE_HERTZ, AbstractZone, check_zone

DEFAULT_ORDER = 16


MAX_PANELS = 1 << 14


@fast_jit
def _build(model, log_t_lo, width, panels: int, order: int, quadrature, zone):
    """Coefficients ``(4, panels, order)`` of ``ln ψ_F`` (differentiable in the model)."""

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
