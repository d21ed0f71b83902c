"""The Barthel–Frétigny functionals of the creep function.

With ``u = τ/t`` (``docs/theory.md``):

* coupling       φ0(t)    = ∫_0^1 φ(t u) du               (Eq_Phi_0)
* opening crack  φ1,op(t) = 2 ∫_0^1 (1 − u) φ(t u) du     (Eq_Effective_Compliance_Opening)
* closing crack  φ1,cl(t) = 2 ∫_0^1 u φ(t u) du           (Eq_Effective_Compliance_Closing)

These are the double-Hertz zone's weights (the seed paper's); every function takes a
``zone`` (`jkr_jax.DoubleHertz` default, `jkr_jax.Dugdale`) whose weights replace
them (`jkr_jax._zone`).  Exponential models use exact per-mode kernels
(`jkr_jax._kernels`, `jkr_jax._zone`); other laws use a graded Gauss–Legendre rule
in ``ln u`` (`TimeQuadrature`).  Internally every
functional is evaluated from ``ln t`` in normalised form (values between k and 1) so
that the dwell-time solve never forms ``t`` outside the floating range.
"""

import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from ._creep import AbstractCreep, AbstractExponentialCreep, mode_padded, safe_log
from ._kernels import complement_kernel, crack_complements, log_float_max, log_x_max
from ._quadrature import TimeQuadrature
from ._runtime._arrays import cast_floats, common_float_dtype, is_concrete, traced
from ._runtime._buckets import padded_lanes, unpadded
from ._runtime._checks import check_positive, show
from ._runtime._xla import fast_jit
from ._table import Tabulated, tabulated_functional
from ._zone import DOUBLE_HERTZ, AbstractZone, check_zone

DEFAULT_QUADRATURE = TimeQuadrature()
FUNCTIONALS = ("creep", "coupling", "opening", "closing")


def _mode_ratios(log_t, log_tau, fast):
    """``x = t/τ`` per time and mode (last axis: modes); ``fast``: see below."""
    if fast:
        x = jnp.exp(jnp.minimum(log_t, log_float_max(log_t.dtype)))[..., None]
        return x * jnp.exp(-log_tau)
    return jnp.exp(jnp.minimum(log_t[..., None] - log_tau, log_x_max(log_t.dtype)))


def _check_table_zone(model: Tabulated, kind: str, zone: AbstractZone) -> None:
    """A table answers only for the zone it was built with (checked at trace time)."""
    if kind != "creep" and zone != model.zone:
        raise ValueError(
            f"this table holds the functionals of the {model.zone.name} zone, not of "
            f"the {zone.name} zone: tabulate the model with zone={zone!r}"
        )


def normalised_functional(
    model: AbstractCreep,
    log_t: Float[Array, "..."],
    kind: str,
    quadrature: TimeQuadrature = DEFAULT_QUADRATURE,
    *,
    fast: bool = False,
    zone: AbstractZone = DOUBLE_HERTZ,
) -> Float[Array, "..."]:
    """``(E_inf*/2) F(t)`` for ``F`` = φ, φ0, φ1,op or φ1,cl of ``zone``, from ``ln t``.

    ``model`` and ``log_t`` must share one dtype.  ``log_t = -inf`` means ``t = 0``.
    ``fast=True`` forms ``x = t/τ`` as ``t · (1/τ)`` (one exponential per time rather
    than per mode); the values are the same but derivatives through an overflowing
    product would not be finite, so only the (non-differentiated) root solve uses it.
    """
    if kind not in FUNCTIONALS:
        raise ValueError(f"functional must be one of {FUNCTIONALS}, got {show(kind)}")
    if isinstance(model, Tabulated):
        _check_table_zone(model, kind, zone)
        return tabulated_functional(model, log_t, kind)
    if isinstance(model, AbstractExponentialCreep):
        c, log_tau = model.modes()
        x = _mode_ratios(log_t, log_tau, fast)
        if kind == "creep":
            terms = -jnp.expm1(-x)
        elif zone == DOUBLE_HERTZ:
            terms = complement_kernel(kind, x)
        else:
            terms = zone.complement(kind, x)
        return model.k + jnp.sum(c * terms, axis=-1)
    if kind == "creep":
        return model.normalised(jnp.exp(log_t))
    u, w = quadrature.rule(kind, zone)
    log_u = jnp.asarray(jnp.log(u), log_t.dtype)
    w = jnp.asarray(w, log_t.dtype)
    t_u = jnp.exp(jnp.minimum(log_t[..., None] + log_u, log_float_max(log_t.dtype)))
    return jnp.sum(w * model.normalised(t_u), axis=-1)


def _log_slope(function, log_t):
    """``(f, df/d ln t)`` of an elementwise function of ``ln t`` by one forward pass."""
    return jax.jvp(function, (log_t,), (jnp.ones_like(log_t),))


def normalised_with_slope(
    model, log_t, kind, quadrature=DEFAULT_QUADRATURE, *, fast=False, zone=DOUBLE_HERTZ
):
    """``(ψ_F(t), t dψ_F/dt)`` for the functional ``kind``, from ``ln t``.

    For the double-Hertz zone the logarithmic slopes follow from differentiating the
    definitions,

        t ψ0' = ψ − ψ0,   t ψ1,op' = 2 (ψ0 − ψ1,op),   t ψ1,cl' = 2 (ψ − ψ1,cl),

    so they cost one more (cheap) functional instead of a derivative pass; for exact
    modes XLA shares ``x = t/τ`` and the exponentials between the two.  Other zones
    use their per-mode slopes for exponential models (`AbstractZone.complement_and_slope`:
    closed form for `Dugdale`) and one forward-mode pass otherwise, as ψ itself does.
    """
    if isinstance(model, Tabulated):  # the table's own derivative
        _check_table_zone(model, kind, zone)
        return tabulated_functional(model, log_t, kind, derivatives=1)
    if kind != "creep" and zone != DOUBLE_HERTZ and isinstance(model, AbstractExponentialCreep):
        c, log_tau = model.modes()  # per-mode slopes of the zone (closed form for Dugdale)
        terms, slopes = zone.complement_and_slope(kind, _mode_ratios(log_t, log_tau, fast))
        return model.k + jnp.sum(c * terms, axis=-1), jnp.sum(c * slopes, axis=-1)
    if kind == "creep" or zone != DOUBLE_HERTZ:
        return _log_slope(
            lambda lt: normalised_functional(model, lt, kind, quadrature, fast=fast, zone=zone),
            log_t,
        )
    value = normalised_functional(model, log_t, kind, quadrature, fast=fast)
    partner = "coupling" if kind == "opening" else "creep"
    other = normalised_functional(model, log_t, partner, quadrature, fast=fast)
    factor = 1.0 if kind == "coupling" else 2.0
    return value, factor * (other - value)


def normalised_crack(
    model, log_t, growing, quadrature=DEFAULT_QUADRATURE, *, fast=False, zone=DOUBLE_HERTZ
):
    """``(ψ1, t dψ1/dt)`` of the closing crack where ``growing``, the opening one elsewhere.

    ``growing`` has ``log_t``'s shape.  For exponential modes and the double-Hertz
    zone both come from `crack_complements` (two kernels per mode instead of the four
    of evaluating both cracks); other laws and zones evaluate both cracks and select.
    Both double-Hertz slopes are ``2 (partner − ψ1)`` (`normalised_with_slope`).
    """
    if isinstance(model, AbstractExponentialCreep) and zone == DOUBLE_HERTZ:
        c, log_tau = model.modes()
        crack, partner = crack_complements(_mode_ratios(log_t, log_tau, fast), growing[..., None])
        value = model.k + jnp.sum(c * crack, axis=-1)
        return value, 2.0 * (model.k + jnp.sum(c * partner, axis=-1) - value)
    closing = normalised_with_slope(model, log_t, "closing", quadrature, fast=fast, zone=zone)
    opening = normalised_with_slope(model, log_t, "opening", quadrature, fast=fast, zone=zone)
    return jax.tree.map(lambda cl, op: jnp.where(growing, cl, op), closing, opening)


def normalised_with_two_slopes(
    model, log_t, kind, quadrature=DEFAULT_QUADRATURE, *, fast=False, zone=DOUBLE_HERTZ
):
    """``(ψ_F, D ψ_F, D² ψ_F)`` with ``D = t d/dt``, for ``kind`` opening or closing.

    Differentiating the identities of `normalised_with_slope` once more,
    ``D²ψ1,op = 2 (Dψ0 − Dψ1,op)`` with ``Dψ0 = ψ − ψ0``, and
    ``D²ψ1,cl = 2 (Dψ − Dψ1,cl)``, where only ``Dψ`` needs a derivative of ψ itself.
    Other zones differentiate the slope once more in forward mode.
    """
    if isinstance(model, Tabulated):
        _check_table_zone(model, kind, zone)
        return tabulated_functional(model, log_t, kind, derivatives=2)
    if zone != DOUBLE_HERTZ:
        (value, slope), (_, curvature) = _log_slope(
            lambda lt: normalised_with_slope(model, lt, kind, quadrature, fast=fast, zone=zone),
            log_t,
        )
        return value, slope, curvature
    value, slope = normalised_with_slope(model, log_t, kind, quadrature, fast=fast)
    if kind == "opening":
        psi = normalised_functional(model, log_t, "creep", quadrature, fast=fast)
        psi0 = normalised_functional(model, log_t, "coupling", quadrature, fast=fast)
        return value, slope, 2.0 * ((psi - psi0) - slope)
    if kind == "closing":
        _, d_psi = normalised_with_slope(model, log_t, "creep", quadrature, fast=fast)
        return value, slope, 2.0 * (d_psi - slope)
    raise ValueError(f"second slopes are for opening/closing, got {show(kind)}")


def _evaluate(kind, model, t, quadrature, zone=DOUBLE_HERTZ):
    check_positive("t", t, allow_zero=True, allow_inf=True)
    n = None  # under a transformation the shapes are the user's
    if is_concrete(model, t):  # eager: nearby sizes share one compilation
        (t,), n, shape = padded_lanes(t)
        model = mode_padded(model)
    value = _evaluate_core(kind, model, traced(t), quadrature, check_zone(zone))
    return value if n is None else unpadded(value, n, shape)


@fast_jit
def _evaluate_core(kind, model, t, quadrature, zone):
    dtype = common_float_dtype(model, t)
    model, t = cast_floats((model, t), dtype)
    psi = normalised_functional(model, safe_log(t), kind, quadrature, zone=zone)
    return (2.0 / model.E_inf) * psi


def phi(
    model: AbstractCreep,
    t: Float[ArrayLike, "..."],
    *,
    quadrature: TimeQuadrature = DEFAULT_QUADRATURE,
) -> Float[Array, "..."]:
    """Creep function φ(t), from ``φ(0) = 2/E_0*`` to ``φ(∞) = 2/E_inf*``.

    Parameters
    ----------
    model
        A creep model (`ThreeElement`, `Prony`, `LogNormalSpectrum`, `PowerLaw`,
        `CreepFunction`, ...).
    t
        Times ``>= 0`` (``inf`` allowed), any shape; the result has that shape and the
        dtype of ``model`` and ``t`` (the wider of the two).
    quadrature
        Unused for φ itself; accepted so all functionals share one signature.
    """
    return _evaluate("creep", model, t, quadrature)


def phi0(
    model: AbstractCreep,
    t: Float[ArrayLike, "..."],
    *,
    quadrature: TimeQuadrature = DEFAULT_QUADRATURE,
    zone: AbstractZone | str = DOUBLE_HERTZ,
) -> Float[Array, "..."]:
    """Coupling functional ``φ0(t) = (1/t) ∫_0^t φ(t − τ) dτ`` (Eq_Phi_0).

    The coupling coefficient of a growing contact, ``C = φ0(t_r)``.  Runs from
    ``φ(0)`` to ``φ(∞)``; short times ``φ0(t) ≈ φ(t/2)``.

    Parameters
    ----------
    model
        A creep model.
    t
        Times ``>= 0`` (``inf`` allowed), any shape.
    quadrature
        Time quadrature for laws without exponential modes (default `TimeQuadrature()`);
        exponential models use exact kernels and ignore it.
    zone
        Cohesive zone whose weights define the functional: `DoubleHertz` (default,
        the paper's weights quoted here) or `Dugdale` (weight ``1/(2√(1−u))`` in
        ``u = τ/t``; short times ``φ0 ≈ φ(2t/3)``), or their names.
    """
    return _evaluate("coupling", model, t, quadrature, zone)


def phi1_opening(
    model: AbstractCreep,
    t: Float[ArrayLike, "..."],
    *,
    quadrature: TimeQuadrature = DEFAULT_QUADRATURE,
    zone: AbstractZone | str = DOUBLE_HERTZ,
) -> Float[Array, "..."]:
    """Effective crack-tip compliance of an opening crack (Eq_Effective_Compliance_Opening).

    ``φ1,op(t) = (2/t²) ∫_0^t (t − τ) φ(τ) dτ``; short times ``φ1,op(t) ≈ φ(t/3)``.
    Used for receding contacts (peel, JKR unloading).  Arguments as in `phi0`; with
    ``zone=Dugdale()`` the weight is ``artanh √(1−u)`` (short times still ``φ(t/3)``).
    """
    return _evaluate("opening", model, t, quadrature, zone)


def phi1_closing(
    model: AbstractCreep,
    t: Float[ArrayLike, "..."],
    *,
    quadrature: TimeQuadrature = DEFAULT_QUADRATURE,
    zone: AbstractZone | str = DOUBLE_HERTZ,
) -> Float[Array, "..."]:
    """Effective crack-tip compliance of a closing crack (Eq_Effective_Compliance_Closing).

    ``φ1,cl(t) = (2/t²) ∫_0^t τ φ(τ) dτ``; short times ``φ1,cl(t) ≈ φ(2t/3)``.
    Used for growing contacts (JKR loading).  Arguments as in `phi0`; with
    ``zone=Dugdale()`` the weight is ``1/√(1−u) − artanh √(1−u)`` (short times ``φ(t)``).
    """
    return _evaluate("closing", model, t, quadrature, zone)
