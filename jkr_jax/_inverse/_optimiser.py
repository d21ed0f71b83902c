"""The optimiser: size buckets, the Gauss–Newton normal equations accumulated over
chunks, their linearisation (evidence, GCV) and the preconditioned L-BFGS that
`minimise` runs at one λ."""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax
from jaxtyping import Array

from ._linesearch import wolfe_step
from ._objective import (
    edge,
    objective_and_dwell,
    prior_precision,
    rheology_residuals,
    smoothness_eigenvalues,
    weighted_residuals,
)
from ._problem import FitConfig, Problem

# Points are processed in chunks of at most this many (`lax.map`): memory of the
# Jacobian pass is O(chunk × P × modes) whatever the number of points.
CHUNK = 1024


def size_bucket(n: int) -> int:
    """Padded number of points for n: the next power of two, at least 64, so datasets
    of nearby sizes share one compiled fit (a compilation costs seconds; padding a
    small problem costs little, its run time being mostly fixed overhead)."""
    return max(64, 1 << (max(n, 1) - 1).bit_length())


def chunk_size(n: int) -> int:
    if n <= CHUNK:
        return n
    return CHUNK  # buckets beyond CHUNK are multiples of it


def _padded_rows(problem: Problem, n: int, fields: tuple) -> Problem:
    """``fields`` of ``problem`` (arrays of the same length) padded to n rows with
    copies of their first row, the last field (the weight) with zeros; NumPy arrays
    stay NumPy (a problem built on the host is padded there)."""
    extra = n - getattr(problem, fields[0]).shape[0]
    if extra == 0:
        return problem

    def pad(x, fill):
        xp = np if isinstance(x, np.ndarray) else jnp
        return xp.concatenate([x, xp.broadcast_to(fill, (extra, *x.shape[1:])).astype(x.dtype)])

    *copied, weight = fields
    new = {f: pad(getattr(problem, f), getattr(problem, f)[0]) for f in copied}
    return dataclasses.replace(problem, **new, **{weight: pad(getattr(problem, weight), 0)})


def pad_points(problem: Problem, n: int) -> Problem:
    """The point arrays padded to n with zero-weight copies of the first point."""
    return _padded_rows(problem, n, ("log_V", "log_G", "growing", "inv_s"))


def pad_rheometer(problem: Problem, n: int) -> Problem:
    """The rheometer rows (``log_omega``, ``log_M``, ``inv_s_M``) padded to n with
    zero-weight copies of the first row, as `pad_points` pads the points: their
    residuals and Jacobian rows are exactly zero, and ``n_data`` counts the real rows."""
    return _padded_rows(problem, n, ("log_omega", "log_M", "inv_s_M"))


def bucketed(problem: Problem) -> Problem:
    """The points, and the rheometer rows of a problem with them, padded to their
    `size_bucket`: a dataset of a nearby size (adhesion points or DMA points) reuses
    the compiled fit."""
    problem = pad_points(problem, size_bucket(problem.log_V.shape[0]))
    if problem.log_omega is not None:
        problem = pad_rheometer(problem, size_bucket(problem.log_omega.shape[0]))
    return problem


def rheometer_rows(problem: Problem) -> np.ndarray:
    """Which rheometer rows of ``problem`` are data (the rest is padding: zero weight)."""
    return np.asarray(problem.inv_s_M)[:, 0] > 0


def map_chunks(f, *arrays):
    """``f`` on chunks of `chunk_size` points of ``arrays`` (of a bucketed length), one
    after another (`lax.map`: bounded memory); outputs stacked along a chunk axis."""
    n = arrays[0].shape[0]
    size = chunk_size(n)
    chunks = tuple(x.reshape(n // size, size) for x in arrays)
    if n == size:
        return jax.tree.map(lambda x: x[None], f(*(x[0] for x in chunks)))
    return jax.lax.map(lambda c: f(*c), chunks)


class AtData(eqx.Module):
    """The model at the adhesion points, per point (placeholders without adhesion data)."""

    log_model: Array  # ln G_model
    dwell_time: Array
    converged: Array  # the dwell-time solve's flag


def no_data(log_V, dtype, shape=None) -> AtData:
    """`AtData` placeholders: of the points' shape, or of ``shape`` (``()``: an entry
    of a stacked scan that keeps no per-point values)."""
    shape = log_V.shape if shape is None else shape
    zeros = jnp.zeros(shape, dtype)
    return AtData(zeros, zeros, jnp.ones(shape, bool))


class Normal(eqx.Module):
    """Gauss–Newton normal equations of the data misfit at one θ."""

    jtj: Array  # JᵀJ (P, P)
    jtr: Array  # Jᵀr (P,)
    rss: Array  # rᵀr
    at_data: AtData  # the model at θ, from the same pass (its primal)


def normal_equations(theta, problem: Problem, cfg: FitConfig, guess=None) -> Normal:
    """``JᵀJ``, ``Jᵀr`` and ``rᵀr`` of the residuals, accumulated chunk by chunk
    (forward-mode Jacobian of each chunk): the full N × P Jacobian is never held.
    The model at the points comes with them (the Jacobian pass computes it anyway).
    ``guess``: dwell times to start the solve from (`edge`), or None."""

    def chunk(log_V, log_G, inv_s, growing, *guess):
        def r_of(th):
            log_g, t_r, ok = edge(th, problem, cfg, log_V, growing, *guess)
            r = weighted_residuals(log_g, log_G, inv_s)
            return r, (r, AtData(log_g, t_r, ok))

        J, (r, at_data) = jax.jacfwd(r_of, has_aux=True)(theta)
        return (J.T @ J, J.T @ r, r @ r), at_data

    P = theta.shape[0]
    zero = jnp.zeros((), theta.dtype)
    total = Normal(
        jnp.zeros((P, P), theta.dtype),
        jnp.zeros(P, theta.dtype),
        zero,
        no_data(problem.log_V, theta.dtype),
    )
    if cfg.adhesion:
        points = (problem.log_V, problem.log_G, problem.inv_s, problem.growing)
        sums, at_data = map_chunks(chunk, *points, *([] if guess is None else [guess]))
        jtj, jtr, rss = (jnp.sum(x, axis=0) for x in sums)
        total = Normal(jtj, jtr, rss, jax.tree.map(lambda x: x.reshape(-1), at_data))
    if cfg.rheology:
        J, r = jax.jacfwd(
            lambda th: (lambda r: (r, r))(rheology_residuals(th, problem, cfg)), has_aux=True
        )(theta)
        total = Normal(total.jtj + J.T @ J, total.jtr + J.T @ r, total.rss + r @ r, total.at_data)
    return total


class Linearised(eqx.Module):
    """The Gauss–Newton picture at one point θ of the objective with weight λ."""

    rss: Array  # Σ r²
    penalty: Array  # Σ (Δ² z)²
    dof: Array  # γ = tr(J H⁻¹ Jᵀ), effective number of parameters
    gcv: Array
    log_evidence: Array
    hessian: Array  # JᵀJ + λ ΔᵀΔ (+ a whisper of ridge)
    newton_step: Array  # max |C⁻¹ ∇f|, H = C Cᵀ: the Newton step in standard deviations
    value: Array  # the objective f = ½|r|² + ½ θᵀQθ
    grad: Array  # ∇f = Jᵀr + Qθ
    at_data: AtData  # the model at the points (scalar placeholders in a stacked scan)


PRECONDITIONER_RIDGE = 1e-6


def with_ridge(H, ridge=1e-12):
    """Ridge relative to the largest curvature: unfixed directions stay invertible."""
    scale = jnp.maximum(jnp.max(jnp.abs(jnp.diag(H))), 1.0)
    return H + ridge * scale * jnp.eye(H.shape[0], dtype=H.dtype)


def linearise(
    theta, lam, problem: Problem, cfg: FitConfig, normal: Normal | None = None, guess=None
):
    """GN Hessian and the λ-choice scores at θ (from its normal equations; ``guess``:
    dwell times to start their solve from, `edge`)."""
    ne = normal_equations(theta, problem, cfg, guess) if normal is None else normal
    L, Q = prior_precision(lam, problem, theta.shape[0], theta.dtype, cfg)
    JtJ = ne.jtj
    posterior_precision = JtJ + Q
    H = with_ridge(posterior_precision)
    chol = jnp.linalg.cholesky(H)
    dof = jnp.trace(jax.scipy.linalg.cho_solve((chol, True), JtJ))
    n = problem.n_data.astype(theta.dtype)
    rss = ne.rss + problem.rss_within
    d = L @ theta
    penalty = jnp.sum(d * d)
    total = rss + theta @ (Q @ theta)
    gcv = n * rss / jnp.maximum(n - dof, 1.0) ** 2
    # linearised evidence: Gaussian likelihood and prior; the prior on ln w is flat
    # (its constant drops out).  Unknown noise: σ² marginalised (Jeffreys prior).
    # both log-determinants exact: the ridge that keeps `chol` invertible is about μ
    # in the directions the data leave to the prior, and in ln det H it shifted the
    # evidence by up to 0.3 nats at small λ (48 modes), where λ's marginal
    # (`_sample.marginal`) has none
    exact = jnp.linalg.cholesky(posterior_precision)
    logdet_H = 2.0 * jnp.sum(jnp.log(jnp.diag(exact)))
    logdet_chol = 2.0 * jnp.sum(jnp.log(jnp.diag(chol)))  # H not positive in floating point
    logdet_H = jnp.where(jnp.isfinite(logdet_H), logdet_H, logdet_chol)
    # the flat priors (ln w, ln E∞*) drop out
    eig = jnp.asarray(smoothness_eigenvalues(problem.log_tau.shape[0], theta.shape[0], cfg))
    logdet_Q = jnp.sum(jnp.log(lam * eig.astype(theta.dtype) + problem.ridge))
    fit_term = jnp.where(problem.known_noise, -0.5 * total, -0.5 * n * jnp.log(total))
    log_evidence = fit_term - 0.5 * logdet_H + 0.5 * logdet_Q
    grad = ne.jtr + Q @ theta
    # measured in a firmer metric: a direction fixed a million times more weakly
    # than the best one counts as unfixed, not as unconverged
    chol_pre = jnp.linalg.cholesky(with_ridge(H, PRECONDITIONER_RIDGE))
    step = jax.scipy.linalg.solve_triangular(chol_pre, grad, lower=True)
    value = 0.5 * (ne.rss + theta @ (Q @ theta))  # `objective` from the same residuals
    newton_step = jnp.max(jnp.abs(step))
    return Linearised(rss, penalty, dof, gcv, log_evidence, H, newton_step, value, grad, ne.at_data)


def blank_linearised(P, dtype, log_V) -> Linearised:
    """A placeholder of `linearise`'s structure (identity Hessian), built without
    tracing it: tracing only for shapes would double the fit's trace time."""
    zero = jnp.zeros((), dtype)
    eye, zeros = jnp.eye(P, dtype=dtype), jnp.zeros(P, dtype)
    at_data = no_data(log_V, dtype)
    return Linearised(zero, zero, zero, zero, zero, eye, zero, zero, zeros, at_data)


class Minimum(eqx.Module):
    theta: Array
    value: Array
    iterations: Array  # L-BFGS iterations, all rounds
    rounds: Array  # Gauss–Newton preconditioner updates
    converged: Array
    linear: Linearised  # at theta


def _lbfgs(fun, xi0, value0, grad0, dwell0, limit, problem: Problem, cfg: FitConfig):
    """L-BFGS from ``xi0`` for at most ``limit`` iterations: optax's direction
    (`optax.scale_by_lbfgs`) and a strong-Wolfe line search (`wolfe_step`).

    ``fun(ξ, guess) -> (f, dwell times)``; ``value0, grad0, dwell0``: its value,
    gradient and dwell times at ``xi0``, known from the round's linearisation.  Every
    later value and gradient is the line search's, carried to the next iteration, so
    the objective's gradient appears once in the compiled program.  (``optax.lbfgs``'s
    zoom line search holds it twice, one copy in each branch of its ``lax.cond``
    between widening and zooming: a larger program to compile, and a slower fit.)

    Each search's dwell-time solves start from the dwell times at its base point
    (`edge`'s warm start): the cold solve's bracket evaluations and first Newton steps
    were half the cost of an objective's value and gradient.
    """
    direction_of = optax.scale_by_lbfgs(memory_size=cfg.memory)
    value_and_grad = jax.value_and_grad(fun, has_aux=True)

    def cond(carry):
        _, _, _, grad, _, it, stall = carry
        going = (jnp.max(jnp.abs(grad)) > 0.1 * problem.gtol) & (stall < problem.patience)
        return (it < limit) & ((it == 0) | going)  # 0.1 gtol: margin for the outer test

    def body(carry):
        xi, state, value, grad, dwell, it, stall = carry
        scaled, state = direction_of.update(grad, state, xi)
        vg = lambda y: value_and_grad(y, dwell)  # noqa: E731
        step, direction, new, grad, dwell = wolfe_step(vg, xi, -scaled, value, grad, aux=dwell)
        xi = xi + step * direction
        small = jnp.abs(new - value) <= problem.ftol * (1.0 + jnp.abs(new))
        stall = jnp.where(small, stall + 1, 0)
        if cfg.callback is not None:
            jax.debug.callback(cfg.callback, it, new, jnp.max(jnp.abs(grad)))
        return xi, state, new, grad, dwell, it + 1, stall

    init = (xi0, direction_of.init(xi0), value0, grad0, dwell0, jnp.asarray(0), jnp.asarray(0))
    xi, _, _, _, dwell, it, _ = jax.lax.while_loop(cond, body, init)
    return xi, it, dwell


def minimise(lam, theta0, problem: Problem, cfg: FitConfig, guess=None) -> Minimum:
    """Minimise the objective at weight λ: Gauss–Newton-preconditioned L-BFGS.

    Each round factors the Gauss–Newton Hessian at the current point, ``H = C Cᵀ``,
    and runs optax L-BFGS in ``ξ = Cᵀ (θ − θ_round)``, where the objective is close
    to ``½|ξ|²`` + const: the line search and the L-BFGS memory then work on a
    well-conditioned problem however differently the data fix each parameter.
    Converged when the Newton step at the end of a round is below ``gtol``
    standard deviations in every direction (``max |C⁻¹ ∇f| <= gtol``); at most
    ``max_rounds`` rounds of ``max_iter`` iterations each.  Round 0 only
    linearises at the start.  A round whose line searches accepted no step (ξ still
    0), or none that lowers f by more than ``ftol (1 + |f|)``, ends the minimisation
    unconverged: the next round would start from (nearly) the same point with the same
    preconditioner and fail the same way (before `K_FLOOR`, one of
    a seeded study's starts at k ≈ 1e-22 repeated such a round 78 times, 4.3 s of a
    4.7 s fit).
    ``guess``: dwell times at the points near θ0 (the previous λ's minimum) to start
    the first solve from, or None (a cold solve); every later solve starts from the
    previous evaluation's (`edge`).
    """

    def fun_at(theta_ref, chol):
        def to_theta(xi):
            return theta_ref + jax.scipy.linalg.solve_triangular(chol.T, xi, lower=False)

        def fun(xi, dwell):
            return objective_and_dwell(to_theta(xi), lam, problem, cfg, dwell)

        return to_theta, fun

    def cond(carry):
        _, _, rounds, _, done, stuck = carry
        return (rounds <= problem.max_rounds) & ~done & ~stuck

    def body(carry):
        theta, lin, rounds, total, _, _ = carry
        # a firmer ridge for the preconditioner than for the covariance: a step
        # along a direction nothing fixes stays a few units of z long
        chol = jnp.linalg.cholesky(with_ridge(lin.hessian, PRECONDITIONER_RIDGE))
        to_theta, fun = fun_at(theta, chol)
        limit = jnp.where(rounds == 0, 0, problem.max_iter)
        # at ξ = 0 (θ): f and ∂f/∂ξ = C⁻¹ ∇f from the linearisation (round 0 runs no step)
        grad0 = jax.scipy.linalg.solve_triangular(chol, lin.grad, lower=True)
        dwell = lin.at_data.dwell_time
        xi, it, dwell = _lbfgs(
            fun, jnp.zeros_like(theta), lin.value, grad0, dwell, limit, problem, cfg
        )
        theta = to_theta(xi)
        before = lin.value
        lin = linearise(theta, lam, problem, cfg, guess=dwell)
        # no step, or none that lowers f by more than ftol (1 + |f|), L-BFGS's own
        # threshold: where gtol is out of reach the accepted steps shrink to rounding
        # level, and whether one is exactly 0 depends on the last bits of the data
        gain = before - lin.value > problem.ftol * (1.0 + jnp.abs(lin.value))
        stuck = (rounds > 0) & (jnp.all(xi == 0) | ~gain)
        return theta, lin, rounds + 1, total + it, lin.newton_step <= problem.gtol, stuck

    lin0 = blank_linearised(theta0.shape[0], theta0.dtype, problem.log_V)
    if guess is not None:  # round 0 linearises at θ0 from it (zeros: a cold solve)
        lin0 = eqx.tree_at(lambda l: l.at_data.dwell_time, lin0, guess)
    no = jnp.asarray(False)
    init = (theta0, lin0, jnp.asarray(0), jnp.asarray(0), no, no)
    theta, lin, rounds, total, done, _ = jax.lax.while_loop(cond, body, init)
    value = 0.5 * (lin.rss + lam * lin.penalty)
    return Minimum(theta, value, total, rounds - 1, done, lin)
