"""Contact-edge kinetics: the edge velocity that a given far field imposes.

For a contact of radius ``a`` held at penetration δ (or force F), the flat-punch
displacement is ``d = δ_H(a) − δ`` (or ``d = (F_H(a) − F)/(2 E∞* a)``, the same
relation for both directions of motion).  Eliminating ``g`` between
Eq_Cohesive_Zone_Viscolastic and Eq_Penetration_Viscoelastic_Growing/_Receding gives,
in both directions,

    (d / d_eq)² = G_eff(V) / w,      d_eq = √(2π a w / E∞*)   (relaxed JKR),

so ``ρ = (d/d_eq)²`` fixes the edge state: ``ρ = 1`` at rest; ``k < ρ < 1`` growing
with ``G_eff,growing(V)/w = ρ``; ``1 < ρ < 1/k`` receding with
``G_eff,receding(V)/w = ρ``; ``ρ <= k`` (including d <= 0) the edge jumps in; ``ρ >=
1/k`` it snaps off (no finite-speed solution).  The velocity follows from the dwell
time: solve ``G_eff(t_r)/w = ρ`` for ``t_r`` (monotone), then ``V = ε(t_r)/t_r =
ε_inf/(ψ1(t_r) t_r)``.
"""

import functools
import math

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float, Int

from ._adhesion import validate_model_and_length
from ._creep import AbstractCreep
from ._functionals import DEFAULT_QUADRATURE, normalised_crack, normalised_functional
from ._kernels import log_float_max
from ._quadrature import TimeQuadrature
from ._runtime._arrays import cast_floats, common_float_dtype
from ._runtime._checks import check_positive
from ._runtime._xla import fast_jit
from ._zone import DOUBLE_HERTZ, AbstractZone, check_zone

REST, GROWING, RECEDING, JUMP_IN, SNAP_OFF = 0, 1, -1, 2, -2
REST_ULPS = 8  # |ρ − 1| within this many ulp of 1 is rest (`EdgeKinetics.regime`)


def _log_g(model, s, growing, quadrature, zone):
    """ln(G_eff/w) as a function of s = ln t_r: growing where ``growing``, else receding.

    Receding ``−ln ψ1,op``, growing ``2 ln ψ0 − ln ψ1,cl``; the crack's compliance
    of every lane comes from one pass over the modes (`normalised_crack`).
    """
    psi1, _ = normalised_crack(model, s, growing, quadrature, zone=zone)
    psi0 = normalised_functional(model, s, "coupling", quadrature, zone=zone)
    return jnp.where(growing, 2.0 * jnp.log(psi0), 0.0) - jnp.log(psi1)


@functools.partial(jax.custom_jvp, nondiff_argnums=(0, 1))
def _log_dwell_for(quadrature, zone, model, log_rho, growing):
    """s = ln t_r with ln(G_eff(t_r)/w) = log_rho, by bisection over the dtype's range.

    G_eff/w is monotone in t_r (decreasing for receding, increasing for growing), so
    bisection on [−B, B] (B = 0.9 ln(max float)) always converges; a target outside
    the attainable range ends on the bound.  One loop serves lanes of both
    directions (``growing`` per lane): a contact edge moves one way at a time, so
    solving both and selecting would double the work and the compiled program.
    """
    model, log_rho = jax.lax.stop_gradient((model, log_rho))
    dtype = log_rho.dtype
    bound = log_float_max(dtype)
    steps = int(math.ceil(math.log2(2 * bound / (float(jnp.finfo(dtype).eps)))))
    sign = jnp.where(growing, 1.0, -1.0).astype(dtype)  # make the function increasing

    def body(_, bracket):
        lo, hi = bracket
        mid = 0.5 * (lo + hi)
        above = sign * (_log_g(model, mid, growing, quadrature, zone) - log_rho) > 0
        return jnp.where(above, lo, mid), jnp.where(above, mid, hi)

    lo = jnp.full_like(log_rho, -bound)
    hi = jnp.full_like(log_rho, bound)
    lo, hi = jax.lax.fori_loop(0, steps, body, (lo, hi))
    return 0.5 * (lo + hi)


@_log_dwell_for.defjvp
def _log_dwell_for_jvp(quadrature, zone, primals, tangents):
    model, log_rho, growing = primals
    d_model, d_log_rho, _ = tangents
    s = _log_dwell_for(quadrature, zone, model, log_rho, growing)

    def h(m, s_, lr):
        return _log_g(m, s_, growing, quadrature, zone) - lr

    _, h_s = jax.jvp(lambda s_: h(model, s_, log_rho), (s,), (jnp.ones_like(s),))
    _, h_theta = jax.jvp(lambda m, lr: h(m, s, lr), (model, log_rho), (d_model, d_log_rho))
    flat = jnp.abs(h_s) < jnp.finfo(s.dtype).eps  # saturated ends: no sensitivity
    return s, jnp.where(flat, 0.0, -h_theta / jnp.where(flat, 1.0, h_s))


class EdgeKinetics(eqx.Module):
    """Edge state imposed by the far field.

    Attributes
    ----------
    velocity
        Signed ``da/dt`` (> 0 growing, < 0 receding, 0 at rest, jump-in or snap-off).
    regime
        ``REST`` (0), ``GROWING`` (1), ``RECEDING`` (−1), ``JUMP_IN`` (2) or
        ``SNAP_OFF`` (−2).  ``REST`` where ``ρ`` is 1 to within `REST_ULPS` units in
        the last place: a penetration set to ``d_eq`` is at rest whatever the
        rounding of ``d_eq`` on the way.
    g_eff
        ``ρ = (d/d_eq)²``, the G_eff/w the far field demands.
    dwell_time
        ``t_r`` of the moving edge (``inf`` otherwise).
    """

    velocity: Float[Array, "..."]
    regime: Int[Array, "..."]
    g_eff: Float[Array, "..."]
    dwell_time: Float[Array, "..."]


def edge_kinetics(
    model: AbstractCreep,
    a: Float[ArrayLike, "..."],
    d: Float[ArrayLike, "..."],
    *,
    w: Float[ArrayLike, "..."],
    eps0: Float[ArrayLike, "..."] | None = None,
    eps_inf: Float[ArrayLike, "..."] | None = None,
    zone: AbstractZone | str = DOUBLE_HERTZ,
    quadrature: TimeQuadrature = DEFAULT_QUADRATURE,
) -> EdgeKinetics:
    """Edge velocity of a contact of radius ``a`` with flat-punch displacement ``d``.

    Parameters
    ----------
    model
        Creep model; ``E_inf`` is the reduced relaxed modulus E∞*.
    a
        Contact radius (> 0).
    d
        Flat-punch displacement ``δ_H(a) − δ`` (displacement control) or
        ``(F_H(a) − F)/(2 E∞* a)`` (load control); any sign.
    w
        Reversible adhesion energy.
    eps0, eps_inf
        Exactly one cohesive-zone length (see `g_eff`).
    zone
        The cohesive zone (`DoubleHertz` default, `Dugdale`; see `g_eff`).  Both give
        a growing G_eff/w increasing from k to 1 and a receding one decreasing from
        1/k to 1 with the dwell time, so the regimes above hold for either.
    quadrature
        Time quadrature for laws without exponential modes.
    """
    zone = check_zone(zone)
    check_positive("a", a)
    check_positive("w", w)
    length_name, length = validate_model_and_length(model, eps0, eps_inf)
    relaxed = length_name == "eps_inf"
    dtype = common_float_dtype(model, a, d, w, length)
    model, a, d, w, length = cast_floats((model, a, d, w, length), dtype)
    a, d = jnp.broadcast_arrays(a, d)
    return _kinetics(model, a, d, w, length, relaxed, zone, quadrature)


# one compiled program: eagerly, the regimes and the solve's set-up ran op by op (each
# operation compiled on its own for every new shape: 400 of them in one gradient test)
@fast_jit
def _kinetics(model, a, d, w, length, relaxed: bool, zone, quadrature) -> EdgeKinetics:
    dtype = a.dtype
    k = model.k
    E = model.E_inf
    eps_inf_value = length if relaxed else length * k
    d_eq = jnp.sqrt(2.0 * jnp.pi * a * w / E)
    ratio = d / d_eq
    rho = jnp.where(ratio > 0, ratio * ratio, 0.0)
    # equilibrium to rounding: d_eq computed inside this program and by the caller
    # differ by an ulp or two with the CPU's instruction set and XLA's fusion
    rest = jnp.abs(rho - 1.0) <= REST_ULPS * jnp.finfo(dtype).eps
    growing = (rho > k) & (rho < 1) & ~rest
    receding = (rho > 1) & (rho * k < 1) & ~rest
    moving = growing | receding
    # lanes that do not move are solved as receding with a harmless attainable target
    # (ln(1/√k) lies strictly inside its range), so that values and gradients stay
    # finite; masked below
    half = 0.5 * jnp.log(jnp.clip(k, jnp.finfo(dtype).tiny, 1.0))
    target = jnp.where(moving, jnp.log(jnp.where(moving, rho, 1.0)), -half)
    s = _log_dwell_for(quadrature, zone, model, target, growing)
    psi1, _ = normalised_crack(model, s, growing, quadrature, zone=zone)
    t_r = jnp.exp(s)
    speed = eps_inf_value / (psi1 * t_r)
    velocity = jnp.where(growing, speed, jnp.where(receding, -speed, 0.0))
    regime = jnp.where(
        growing,
        GROWING,
        jnp.where(
            receding,
            RECEDING,
            jnp.where(rho <= k, JUMP_IN, jnp.where(rho * k >= 1, SNAP_OFF, REST)),
        ),
    )
    return EdgeKinetics(
        velocity=velocity,
        regime=regime,
        g_eff=rho,
        dwell_time=jnp.where(moving, t_r, jnp.inf),
    )
