"""The dwell-time equation and its implicit-function derivatives.

The dwell time ``t_r`` is the time the contact edge takes to cross its own cohesive
zone, ``V = ε(t_r)/t_r`` (the seed paper misprints this as ``V = ε t_r``; see
``docs/theory.md``).  With Eq_Cohesive_Zone_Size_Normalized_Viscoelastic it
solves

    V t_r φ1(t_r) = φ(0) ε0 = φ(∞) ε_inf,   i.e.   t_r ψ1(t_r) = L := ε_inf / V,

with ψ1 = (E_inf*/2) φ1 ∈ [k, 1].  ``t ψ1(t)`` is increasing, so the root is unique
and lies in ``[L, L/k]``.  We solve for ``σ = ln(t_r/L) ∈ [0, ln(1/k)]``
(from ``−ln(1 + overshoot)`` for a zone whose closing compliance can exceed φ(∞),
`jkr_jax.Dugdale`):

    f(σ) = σ + ln ψ1(L e^σ) = 0,      f' >= 1,

by Newton's method safeguarded by bisection inside the shrinking bracket, started
from the false-position point.  Working with σ keeps every iterate
finite for any V, ε and τ representable in the dtype, and gives ``t_r = L e^σ``
to a relative accuracy of a few ulp times ``1 + |ln t_r|``.

Derivatives never go through the iterations: a `jax.custom_jvp` applies the implicit
function theorem, ``dσ = −(∂f/∂θ · dθ) / (∂f/∂σ)``, and calls the solver itself for
its primal, so derivatives of every order (forward and reverse) are exact.
"""

import dataclasses
import functools
import math
import warnings
from typing import NamedTuple

import jax
import jax.numpy as jnp

from ._creep import AbstractCreep, AbstractExponentialCreep
from ._functionals import (
    DEFAULT_QUADRATURE,
    normalised_crack,
    normalised_functional,
    normalised_with_slope,
    normalised_with_two_slopes,
)
from ._quadrature import TimeQuadrature
from ._runtime._arrays import cast_floats
from ._runtime._checks import show
from ._zone import DOUBLE_HERTZ, AbstractZone

DEFAULT_MAX_STEPS = 16


@dataclasses.dataclass(frozen=True)
class DwellSolver:
    """How the dwell-time equation is solved: the knobs of every edge solve (`g_eff`,
    `edge_response`, `dwell_time`, `zone_size`, `coupling`, `viscoelastic_contact`,
    `persson_brener`, `g_eff_creep_approximation`).

    Parameters
    ----------
    quadrature
        Time quadrature for creep laws without exponential modes (`PowerLaw`,
        `CreepFunction`; ignored otherwise), a `TimeQuadrature`.
    max_steps
        Most safeguarded Newton steps per stage of the solve (default 16).  The solve
        stops as soon as every velocity has converged: in float32 4–5 steps for
        exponential models, up to 8 for sharply curved laws; in float64 a float32 solve
        is followed by one Halley step (``benchmarks/forward.py``).
    rtol
        Tolerance on the estimated error of ``ln t_r``, per unit of ``1 + |ln t_r|``
        (default and minimum: 4 ulp of the dtype).
    """

    quadrature: TimeQuadrature = DEFAULT_QUADRATURE
    max_steps: int = DEFAULT_MAX_STEPS
    rtol: float | None = None

    def __post_init__(self):
        if not isinstance(self.quadrature, TimeQuadrature):
            raise TypeError(f"quadrature must be a TimeQuadrature, got {show(self.quadrature)}")
        steps = self.max_steps
        if not isinstance(steps, int) or isinstance(steps, bool) or steps < 1:
            raise ValueError(f"max_steps must be a positive integer, got {show(steps)}")
        if self.rtol is not None and not self.rtol > 0:
            raise ValueError(f"rtol must be positive, got {show(self.rtol)}")

    def knobs(self) -> tuple:
        """``(quadrature, max_steps, rtol)``, as the solve takes them."""
        return self.quadrature, self.max_steps, self.rtol


DEFAULT_SOLVER = DwellSolver()


def solver_of(function: str, solver, deprecated: dict, stacklevel: int = 3) -> DwellSolver:
    """``solver`` with the old keywords ``quadrature=``, ``max_steps=``, ``rtol=`` of
    ``function`` applied (one release, each with a DeprecationWarning pointing
    ``stacklevel`` frames up: at the user's call)."""
    if not isinstance(solver, DwellSolver):
        raise TypeError(f"{function}: solver must be a DwellSolver, got {show(solver)}")
    unknown = sorted(set(deprecated) - {"quadrature", "max_steps", "rtol"})
    if unknown:
        raise TypeError(f"{function}() got unexpected keyword argument(s) {unknown}")
    for name in deprecated:
        warnings.warn(
            f"{function}({name}=...) is deprecated: pass solver=DwellSolver({name}=...)",
            DeprecationWarning,
            stacklevel=stacklevel,
        )
    return dataclasses.replace(solver, **deprecated) if deprecated else solver


class SolverConfig(NamedTuple):
    """Static settings of the dwell-time solve (hashable, so usable under ``jit``)."""

    # "opening" | "closing" | "creep" (creep-function approximation) | "mixed": closing
    # where the solve's ``growing`` flag is set and opening elsewhere (one solve, one
    # compiled loop, for data of both contacts)
    crack: str
    quadrature: TimeQuadrature
    max_steps: int
    rtol: float | None
    p: float = 1.0  # time scale factor: ψ1(t) := ψ_F(p t) (1 for the exact functionals)
    # float64: find the root in float32 first, then polish (cheaper per step on CPUs for
    # many velocities; without it the compiled program is half the size).  None: only
    # for batches of at least `PRESOLVE_FROM` lanes, counted where the solve runs (so a
    # ``vmap`` over velocities counts the whole batch)
    presolve: bool | None = None
    zone: AbstractZone = DOUBLE_HERTZ  # the cohesive zone whose functionals define ψ1
    # ψ1(t_r) of the edge response from the dwell-time equation itself, t_r ψ1(t_r) = L,
    # i.e. ψ1 = e^(−σ) at the root, instead of evaluating the functional once more (the
    # fit's edge: its value and gradient, and its Jacobian, are cheaper without it)
    psi1_at_root: bool = False


# Where ``presolve`` is None, float64 solves of at least this many lanes pre-solve in
# float32: the pre-solve makes the program larger to compile, and pays only for large
# batches (``benchmarks/throughput.py``).
PRESOLVE_FROM = 1024


def _presolves(cfg: SolverConfig, log_L) -> bool:
    if log_L.dtype != jnp.float64 or cfg.crack == "creep":
        return False
    return log_L.size >= PRESOLVE_FROM if cfg.presolve is None else cfg.presolve


def _log_time(cfg: SolverConfig, log_t):
    if cfg.p != 1.0:
        return log_t + jnp.log(jnp.asarray(cfg.p, log_t.dtype))
    return log_t


# functionals whose mixed evaluation `normalised_crack` does in one pass
_FUSED = {normalised_functional: lambda pair: pair[0], normalised_with_slope: lambda pair: pair}


def _per_crack(functional, cfg: SolverConfig, model, log_t, growing, **kwargs):
    """``functional(model, ln t, crack, quadrature)`` of the solve's crack, lane by lane.

    For ``"mixed"`` the value and slope come from `normalised_crack` (one pass over
    the modes); other functionals evaluate both cracks and select per lane.
    """
    log_t = _log_time(cfg, log_t)
    kwargs["zone"] = cfg.zone
    if cfg.crack != "mixed":
        return functional(model, log_t, cfg.crack, cfg.quadrature, **kwargs)
    if functional in _FUSED:  # one pass over the modes for both cracks
        return _FUSED[functional](normalised_crack(model, log_t, growing, cfg.quadrature, **kwargs))
    closing = functional(model, log_t, "closing", cfg.quadrature, **kwargs)
    opening = functional(model, log_t, "opening", cfg.quadrature, **kwargs)
    return jax.tree.map(lambda c, o: jnp.where(growing, c, o), closing, opening)


def crack_compliance(cfg: SolverConfig, model, log_t, growing=None):
    return _per_crack(normalised_functional, cfg, model, log_t, growing)


def _residual(cfg, model, sigma, log_L, growing=None):
    """``f(σ) = σ + ln ψ1(L e^σ)``; its implicit derivatives give the tangents."""
    tiny = jnp.finfo(sigma.dtype).tiny  # keeps an invalid model (traced) NaN-free
    return sigma + jnp.log(jnp.maximum(crack_compliance(cfg, model, log_L + sigma, growing), tiny))


def _tolerance(cfg, sigma, log_L):
    eps = float(jnp.finfo(sigma.dtype).eps)
    rtol = 4.0 * eps if cfg.rtol is None else cfg.rtol
    return max(rtol, 4.0 * eps) * (1.0 + jnp.abs(log_L + sigma))


# Newton's error after a step of size h is about C h^2 with C = |f''/(2 f')| (Halley's:
# C h^3); for the smooth, sigmoid-like ln ψ1(ln t) of creep laws C is O(1), so we
# allow 100.  Laws with much sharper transitions (PowerLaw with n >= 4) can then be
# flagged converged at ~1e-13 rather than at the 4-ulp tolerance.
_QUADRATIC_CONSTANT = 100.0


def _lowest(cfg: SolverConfig) -> float:
    """Lower end of the bracket of σ: 0, or ``−ln(1 + overshoot)`` where the zone's
    closing compliance can exceed φ(∞) (`jkr_jax.Dugdale`)."""
    if cfg.crack in ("closing", "mixed") and cfg.zone.overshoot > 0:
        return -math.log1p(cfg.zone.overshoot)
    return 0.0


def _bracket(cfg: SolverConfig, model: AbstractCreep, log_L):
    """The bracket ``[lo, hi]`` of σ per lane: ``[0, ln(1/k)]`` (`_lowest` below 0)."""
    tiny = jnp.finfo(log_L.dtype).tiny
    lo = jnp.full_like(log_L, _lowest(cfg))
    hi = jnp.broadcast_to(-jnp.log(jnp.clip(model.k, tiny, 1.0)), log_L.shape)
    return lo, hi


def _false_position(cfg: SolverConfig, model: AbstractCreep, log_L, growing):
    """The false-position point of f on the bracket (two evaluations of f)."""
    lo, hi = _bracket(cfg, model, log_L)
    f_lo = _residual(cfg, model, lo, log_L, growing)
    f_hi = _residual(cfg, model, hi, log_L, growing)
    span = f_hi - f_lo
    ok_span = span > 0
    start = lo - f_lo * (hi - lo) / jnp.where(ok_span, span, 1.0)
    return jnp.where(ok_span, jnp.clip(start, lo, hi), lo)


def _newton(
    cfg: SolverConfig,
    model: AbstractCreep,
    log_L,
    growing,
    start=None,
    start_error=None,
    ends_seen=None,
):
    """Safeguarded Newton iterations; returns ``(σ, error estimate)``.

    Starts from ``start`` or else from the false-position point of ``f`` on the
    bracket ``[0, ln(1/k)]``, then takes Newton steps on f with the slope from
    `normalised_with_slope`; a step that leaves the current bracket, or is not at
    most half the previous one, is replaced by bisection (as in rtsafe).  Stops when
    every lane's error estimate (``C h²`` after a Newton step of size h, ``h`` after
    a bisection) is within tolerance, or after ``cfg.max_steps`` steps.

    ``ends_seen`` (booleans per lane, for a start that may lie anywhere): where False,
    the bracket's ends have not been evaluated; the first Newton step is then not
    held to half the bracket, and a Newton step past an end not yet evaluated goes to
    that end instead of bisecting.  From a start far from a root that sits near one
    end, bisection would crawl towards it (one bit per step; the false-position start
    of a cold solve lands next to such a root instead).
    """
    tiny = jnp.finfo(log_L.dtype).tiny
    lo, hi = _bracket(cfg, model, log_L)
    if start is None:
        sigma = _false_position(cfg, model, log_L, growing)
    else:
        sigma = jnp.clip(start, lo, hi)
    track = ends_seen is not None
    seen = (ends_seen, ends_seen) if track else ()

    def body(state):
        sigma, lo, hi, previous, _, _, i, *seen = state
        psi1, slope = _per_crack(
            normalised_with_slope, cfg, model, log_L + sigma, growing, fast=True
        )
        psi1 = jnp.maximum(psi1, tiny)
        value = sigma + jnp.log(psi1)  # f(σ)
        lo = jnp.where(value < 0, sigma, lo)
        hi = jnp.where(value > 0, sigma, hi)
        growth = 1.0 + slope / psi1  # f'(σ) >= 1 for a valid model
        newton = sigma - value / jnp.where(growth > 0, growth, 1.0)
        # rtsafe's rule: bisect when Newton leaves the bracket or fails to halve the
        # step, which rules out the ping-pong of Newton on a strongly curved f.
        # (Once converged, rounding-level steps need not shrink.)
        tol = _tolerance(cfg, sigma, log_L)
        inside = (newton >= lo) & (newton <= hi) & (growth > 0)
        size = jnp.abs(newton - sigma)
        use_newton = inside & ((size <= 0.5 * previous) | (size <= tol))
        new = jnp.where(use_newton, newton, 0.5 * (lo + hi))
        if track:  # an end is evaluated once the bracket moved onto f's points or a step went there
            lo_seen, hi_seen = seen[0] | (value < 0), seen[1] | (value > 0)
            to_lo = ~use_newton & (growth > 0) & (newton < lo) & ~lo_seen
            to_hi = ~use_newton & (growth > 0) & (newton > hi) & ~hi_seen
            new = jnp.where(to_lo, lo, jnp.where(to_hi, hi, new))
            seen = [lo_seen | to_lo, hi_seen | to_hi]
        new = jnp.where(value == 0, sigma, new)
        step = jnp.abs(new - sigma)
        error = jnp.where(use_newton, jnp.minimum(step, _QUADRATIC_CONSTANT * step * step), step)
        return new, lo, hi, step, error, error <= tol, i + 1, *seen

    def cond(state):
        done, i = state[5], state[6]
        return (i < cfg.max_steps) & ~jnp.all(done)

    error = jnp.full_like(log_L, jnp.inf) if start_error is None else start_error
    done = error <= _tolerance(cfg, sigma, log_L)
    # a start that may lie anywhere takes its first Newton step unrestricted: halving
    # the bracket's width would turn every later step into a bisection for a root at
    # the far end (each Newton step there spans the rest of the bracket)
    previous = hi - lo if not track else jnp.where(ends_seen, hi - lo, jnp.inf)
    state = (sigma, lo, hi, previous, error, done, 0, *seen)
    sigma, _, _, _, error, *_ = jax.lax.while_loop(cond, body, state)
    return sigma, error


class _Modes(AbstractExponentialCreep):
    """Bare exponential modes with a given k (for the low-precision pre-solve)."""

    k: jax.Array
    c: jax.Array
    log_tau: jax.Array
    E_inf: jax.Array

    def modes(self):
        return self.c, self.log_tau


def _in_float32(model: AbstractCreep) -> AbstractCreep:
    """The model in float32; k is rounded from its float64 value, not recomputed."""
    f32 = jnp.float32
    if isinstance(model, AbstractExponentialCreep):
        c, log_tau = model.modes()
        return _Modes(
            model.k.astype(f32), c.astype(f32), log_tau.astype(f32), model.E_inf.astype(f32)
        )
    return cast_floats(model, f32)


@functools.partial(jax.custom_jvp, nondiff_argnums=(0,))
def solve_log_dwell(cfg: SolverConfig, model: AbstractCreep, log_L, growing=None, start=None):
    """``σ = ln(t_r / L)`` and an estimate of its error (for the flag).

    ``growing`` (booleans of ``log_L``'s shape) picks the crack per lane when
    ``cfg.crack`` is ``"mixed"``; otherwise it is None.

    In float64, for large batches (``cfg.presolve``), the root is first found in
    float32 (about three times cheaper per step on CPUs), then polished in float64 by
    one Halley step, which triples the number of correct digits, and Newton steps only
    where that was not enough.

    ``start``: a guess of σ per lane (not differentiated), e.g. the root of a nearby
    material: Newton's iterations start there instead of at the false-position point
    of the bracket (no pre-solve), which spares the bracket's two evaluations and the
    first steps; from a far guess the iterations reach the root as from a cold start
    (a step past a bracket end not yet evaluated goes to that end, `_newton`).  A
    guess with any non-finite lane is ignored.  The root is the same to the solver's
    tolerance; only the work differs.
    """
    model, log_L, start = jax.lax.stop_gradient((model, log_L, start))
    return _batch_friendly_solver(cfg)(model, log_L, growing, start)


def _halley_polish(cfg, model, log_L, growing, sigma):
    """One Halley step (cubic convergence) from a float32 root; with its error estimate.

    From the ~1e-6 error of a float32 root one step reaches float64 rounding.
    Where the step is not small (the rough solve failed) it is skipped and flagged
    with an infinite error, so the safeguarded Newton loop takes over.
    """
    tiny = jnp.finfo(log_L.dtype).tiny
    psi1, d1, d2 = _per_crack(
        normalised_with_two_slopes, cfg, model, log_L + sigma, growing, fast=True
    )
    psi1 = jnp.maximum(psi1, tiny)
    f = sigma + jnp.log(psi1)
    g1, g2 = d1 / psi1, d2 / psi1
    f1, f2 = 1.0 + g1, g2 - g1 * g1
    denominator = 2.0 * f1 * f1 - f * f2
    step = -2.0 * f * f1 / jnp.where(denominator > 0, denominator, 1.0)
    small = (jnp.abs(step) < 1e-3) & (denominator > 0)
    hi = -jnp.log(jnp.clip(model.k, tiny, 1.0))
    polished = jnp.clip(sigma + jnp.where(small, step, 0.0), _lowest(cfg), hi)
    size = jnp.abs(step)
    error = jnp.where(small, jnp.minimum(size, _QUADRATIC_CONSTANT * size**3), jnp.inf)
    return polished, error


def _cold(cfg, model, log_L, growing):
    if _presolves(cfg, log_L):
        rough, _ = _newton(cfg, _in_float32(model), log_L.astype(jnp.float32), growing)
        sigma, error = _halley_polish(cfg, model, log_L, growing, rough.astype(jnp.float64))
        return _newton(cfg, model, log_L, growing, sigma, error)
    return _newton(cfg, model, log_L, growing)


def _solve(cfg, model, log_L, growing, start=None):
    if start is None:
        return _cold(cfg, model, log_L, growing)
    # a warm start needs no bracket evaluations nor pre-solve; a guess with a
    # non-finite lane (no earlier root there) is replaced by the false-position start,
    # whose ends are evaluated: one Newton loop either way
    start = jnp.broadcast_to(start.astype(log_L.dtype), log_L.shape)
    warm = jnp.all(jnp.isfinite(start))
    sigma = jax.lax.cond(warm, lambda: start, lambda: _false_position(cfg, model, log_L, growing))
    return _newton(
        cfg, model, log_L, growing, sigma, ends_seen=jnp.broadcast_to(~warm, sigma.shape)
    )


@functools.cache
def _batch_friendly_solver(cfg: SolverConfig):
    """`_solve` whose ``vmap`` over velocities alone is a call on the whole batch.

    The solver is elementwise in ``log_L``, so a batch of velocities needs no
    batching at all; JAX's generic rule for a while loop with a per-lane stopping
    test would instead add a select per carried array and step.  When the model is
    batched too (``vmap`` over materials), the generic rule is used.
    """
    solve = jax.custom_batching.custom_vmap(functools.partial(_solve, cfg))

    @solve.def_vmap
    def _rule(axis_size, in_batched, model, log_L, growing, start):
        model_batched, log_L_batched, growing_batched, start_batched = in_batched
        if not any(jax.tree.leaves(model_batched)):

            def batch(x, batched):
                return x if batched else jnp.broadcast_to(x, (axis_size, *jnp.shape(x)))

            log_L = batch(log_L, log_L_batched)
            if growing is not None:
                growing = batch(growing, growing_batched)
            if start is not None:
                start = batch(start, start_batched)
            return _solve(cfg, model, log_L, growing, start), (True, True)
        model_axes = jax.tree.map(lambda b: 0 if b else None, model_batched)
        axes = [0 if b else None for b in (log_L_batched, growing_batched, start_batched)]
        out = jax.vmap(functools.partial(_solve, cfg), in_axes=(model_axes, *axes))(
            model, log_L, growing, start
        )
        return out, (True, True)

    return solve


@solve_log_dwell.defjvp
def _solve_log_dwell_jvp(cfg, primals, tangents):
    model, log_L, growing, start = primals
    d_model, d_log_L, _, _ = tangents
    sigma, step = solve_log_dwell(cfg, model, log_L, growing, start)
    residual = functools.partial(_residual, cfg)
    _, f_sigma = jax.jvp(
        lambda s: residual(model, s, log_L, growing), (sigma,), (jnp.ones_like(sigma),)
    )
    _, f_theta = jax.jvp(
        lambda m, ll: residual(m, sigma, ll, growing), (model, log_L), (d_model, d_log_L)
    )
    d_sigma = -f_theta / f_sigma
    return (sigma, step), (d_sigma, jnp.zeros_like(step))


def converged(cfg: SolverConfig, sigma, error, log_L):
    """Boolean per lane: the estimated error of σ is within tolerance."""
    return error <= _tolerance(cfg, sigma, log_L)
