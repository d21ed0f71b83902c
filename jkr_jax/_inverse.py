"""Inverse fit: the retardation spectrum and w from adhesion-versus-velocity data.

The data are points ``(V, G, contact)``; the model is ``G = w · g_eff(V)`` with
``g_eff`` the paper's effective adhesion (Eq_Effective_Adhesion_Receding /
_Growing) of a Prony spectrum on a fixed log-spaced grid of retardation times.

Parameterisation (physics valid by construction)
    ``θ = (ln w, z_1 … z_M [, u_1 … u_M])``: softmax-with-slack weights
    ``c_i = e^{z_i} / (1 + Σ e^{z_j})`` and ``k = 1 / (1 + Σ e^{z_j})``, so every
    ``c_i > 0`` and ``Σ c_i = 1 − k < 1``; ``w = e^{ln w} > 0``.  With free times,
    ``ln τ_i = ln τ_i⁰ + (h/2) tanh u_i`` keeps each time inside its own grid cell
    of width h (ordered, never colliding).

Objective
    ``½ Σ_j r_j² + ½ λ Σ (Δ² z)² + ½ μ (|z|² + |u|²)`` with ``r_j = (ln G_model − ln G_j)/s_j`` and
    ``s_j = σ_j/G_j`` the relative uncertainty (1 when none is given).  ``Δ²`` is
    the second difference along the ln τ grid: Tikhonov smoothness of the
    log-spectrum ``ln c_i = z_i − const`` (pyReSpect's choice); it leaves a constant
    and a linear trend of z free, so modes outside the probed window could drift
    (taking k to 0): the weak ridge μ (default 1e-6, far below the curvature any
    data point gives) pulls what the data do not fix towards ``c_i = k``.

Rheometer data (`fit_rheology`, the joint `fit(..., rheology=)`)
    Storage and loss moduli add residuals ``(ln M′_model − ln M′)/s′`` and
    ``(ln M″_model − ln M″)/s″`` (`log_moduli`: exact from the modes) and θ gains
    ``ln E∞*`` as its last entry (flat prior); without adhesion data a unit prior pins
    the unused ln w.  ``docs/theory.md`` §11.

Regularisation weight
    A descending scan of λ, each fit warm-started from the previous one, scored
    by the Bayesian evidence of the linearised problem (the noise variance
    marginalised when σ is not given), or by generalised cross-validation, and
    stopped once the score is clearly past its peak (`SCAN_DROP`); the user can
    fix λ.

Large datasets
    Points are padded to size buckets (one compilation serves nearby sizes), the
    Jacobian is accumulated as normal equations over chunks (`normal_equations`:
    no N × P matrix), and beyond ``BIN_ABOVE`` points `fit` folds them into
    weighted bin means (`bin_points`, ``docs/theory.md`` §10).

Optimiser
    L-BFGS (optax's direction, a strong-Wolfe line search of our own: `_linesearch`)
    inside ``lax.while_loop``s, preconditioned by the Gauss–Newton Hessian (see
    `minimise`), jit-compiled end to end; several starts at the first λ.  Every
    dwell-time solve starts from the dwell times of the previous evaluation (the
    solver's warm start, `solve_log_dwell`).  It stops when the Newton step is below
    ``gtol`` standard deviations in every direction (``max |C⁻¹∇f| ≤ gtol``,
    ``H = CCᵀ``).

Uncertainty
    Gauss–Newton/Laplace: ``Cov θ = s² (JᵀJ + λ ΔᵀΔ)⁻¹`` at the optimum (J the
    Jacobian of the residuals, by JAX); ``s² = 1`` with given σ, else the residual
    variance ``RSS/(N − γ)`` with γ the effective number of parameters.  Bands on
    ψ(t) and G(V) follow by the delta method in log space (so they stay positive),
    with the smoothing bias estimated from the minimum at an undersmoothed λ
    (`UNDERSMOOTH`, ``Solution.theta_under``; ``docs/theory.md`` §14).
"""

import contextlib
import dataclasses
import math
from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax
from jaxtyping import Array, Bool, Float

from ._adhesion import edge_mixed
from ._creep import Prony, mode_response
from ._linesearch import wolfe_step
from ._runtime._checks import check_positive
from ._runtime._programs import skeleton, stored
from ._zone import DOUBLE_HERTZ, AbstractZone

_LABELS = {"receding": False, "growing": True}


class IdentifiabilityWarning(UserWarning):
    """The data cannot fix a fitted quantity (k or w); see ``FitResult.identified``."""


class FitConfig(eqx.Module):
    """Static settings of the fit (hashable: one compilation per configuration).

    Only what changes the program's structure is here; the numbers a user tunes
    (tolerances, iteration limits, λ and how it is chosen, the material's scales) are
    arrays of the `Problem`, so changing them reuses the compiled fit.
    """

    # which cracks the adhesion model solves (both: the points' growing flags select);
    # `prepare` sets both for the double-Hertz zone whatever the data
    receding: bool
    growing: bool
    length: str  # "eps_inf" (known) or "sigma0" (eps_inf = w x a known factor)
    free_tau: bool
    memory: int  # L-BFGS pairs (a shape: static)
    # progress: None, or `report_progress` (which calls the running fit's own callback)
    callback: Callable | None = None
    adhesion: bool = True  # adhesion points are fitted (else ln w is pinned by a unit prior)
    rheology: bool = False  # rheometer points too: θ gains ln E∞* as its last entry
    zone: AbstractZone = DOUBLE_HERTZ  # the cohesive zone of the adhesion model


# A progress callback is not part of the compiled fit: the program calls
# `report_progress`, which forwards to the callback of the fit running now
# (`reporting`), so fits with different callbacks (a fresh lambda each time) share one
# compiled program instead of compiling the fit again (seconds) for each.
_REPORTS_TO: list = [None]


def report_progress(iteration, value, grad_norm):
    """The compiled fit's progress report: ``callback(iteration, objective, grad_norm)``
    of the fit in `reporting`."""
    callback = _REPORTS_TO[0]
    if callback is not None:
        callback(iteration, value, grad_norm)


def progress_setting(callback) -> Callable | None:
    """`FitConfig.callback` for a user's ``callback`` (checked: callable or None)."""
    if callback is None:
        return None
    if not callable(callback):
        raise TypeError(f"callback must be callable, got {type(callback).__name__}")
    return report_progress


@contextlib.contextmanager
def reporting(callback):
    """Within it, the compiled fit reports its progress to ``callback`` (None: to
    nobody); on leaving, every report of the programs run in it has been delivered."""
    previous, _REPORTS_TO[0] = _REPORTS_TO[0], callback
    try:
        yield
        if callback is not None:
            jax.effects_barrier()
    finally:
        _REPORTS_TO[0] = previous


class Problem(eqx.Module):
    """The arrays of one specimen (padded points carry ``weight = 0``)."""

    log_V: Float[Array, " N"]
    log_G: Float[Array, " N"]
    inv_s: Float[Array, " N"]  # 1/(relative uncertainty); 0 on padding
    growing: Array  # bool (N,)
    log_tau: Float[Array, " M"]
    log_length: Float[Array, ""]  # ln eps_inf, or ln(E_inf/(2 c sigma0^2)) (zone's c)
    E_inf: Float[Array, ""]
    starts: Float[Array, "S P"]
    lams: Float[Array, " L"]  # descending; padded to `lam_bucket` with copies of the last
    n_lams: Array  # int: how many of ``lams`` are scanned (the rest are never fitted)
    rule: Array  # int: how λ is chosen, an index into `RULES`
    ridge: Float[Array, ""]  # μ: weak prior pulling z (and u) to 0
    gtol: Float[Array, ""]  # stopping: Newton step in standard deviations
    ftol: Float[Array, ""]  # stopping: relative change of f (with patience)
    max_iter: Array  # int: L-BFGS iterations per round
    patience: Array  # int
    max_rounds: Array  # int: Gauss–Newton preconditioner updates
    n_data: Float[Array, ""]  # degrees of freedom of the data: points, less one per binned line
    rss_within: Float[Array, ""]  # Σ s⁻² (ln G − bin mean)²: the scatter binning folds away
    # σ given (residuals in units of it) or not (one relative noise level, estimated and
    # marginalised): data of the program, so fits with and without σ share it
    known_noise: Bool[Array, ""]
    # rheometer points (cfg.rheology): ln ω, (ln M′, ln M″) and their 1/s; M = E*/e^{log_factor}
    log_omega: Float[Array, " R"] | None = None
    log_M: Float[Array, "R 2"] | None = None
    inv_s_M: Float[Array, "R 2"] | None = None
    log_factor: Float[Array, ""] | None = None


# How λ is chosen: the largest log evidence, the smallest GCV, or the one λ given.  The
# rule and the scanned grid are data of the `Problem` (its λ padded to a bucket), so a
# fit with a fixed λ, with GCV or on another grid reuses the compiled default fit:
# before, each of them compiled the solve again (6.4-6.7 s on 2 cores).
RULES = ("evidence", "gcv", "fixed")
LAM_BUCKET = 21  # the length of `_fit.DEFAULT_LAM_GRID`


def lam_bucket(n: int) -> int:
    """Scan length for ``n`` λ: the default grid's 21 up to 21, else the next power of two."""
    return LAM_BUCKET if n <= LAM_BUCKET else 1 << (n - 1).bit_length()


def lam_fields(rule: str, lams) -> dict:
    """The λ fields of a `Problem` (NumPy): ``lams`` (descending) padded with copies of
    the last to `lam_bucket`, how many were given (``n_lams``) and the ``rule``'s code."""
    lams = np.asarray(lams, np.float64).reshape(-1)
    pad = np.full(lam_bucket(lams.size) - lams.size, lams[-1])
    return {
        "lams": np.concatenate([lams, pad]),
        "n_lams": np.int32(lams.size),
        "rule": np.int32(RULES.index(rule)),
    }


def setting_fields(rule, lams, ridge, gtol, ftol, max_iter, patience, max_rounds) -> dict:
    """The λ and optimiser fields of a `Problem`, as NumPy values (a problem is built on
    the host and moved to the device in one transfer)."""
    return {
        **lam_fields(rule, lams),
        "ridge": np.float64(ridge),
        "gtol": np.float64(gtol),
        "ftol": np.float64(ftol),
        "max_iter": np.int32(max_iter),
        "patience": np.int32(patience),
        "max_rounds": np.int32(max_rounds),
    }


def rule_of(problem: Problem) -> str:
    """The name of the problem's λ rule (of the first specimen of a batch)."""
    return RULES[int(np.asarray(problem.rule).reshape(-1)[0])]


def scanned_lams(problem: Problem) -> int:
    """How many of the problem's ``lams`` the scan fits (the rest pad it to a bucket)."""
    return int(np.asarray(problem.n_lams).reshape(-1)[0])


# --------------------------------------------------------------------------- model


def _split(theta, M, cfg: FitConfig):
    """``(ln w, z, u)`` of θ = (ln w, z_1…z_M [, u_1…u_M] [, ln E∞*])."""
    u = theta[M + 1 : 2 * M + 1] if cfg.free_tau else theta[:0]
    return theta[0], theta[1 : M + 1], u


def n_parameters(M: int, cfg: FitConfig) -> int:
    return 1 + M * (2 if cfg.free_tau else 1) + (1 if cfg.rheology else 0)


def log_modulus(theta, problem: Problem, cfg: FitConfig):
    """``ln E∞*``: fitted (the last entry of θ) with rheometer data, else the given one."""
    return theta[-1] if cfg.rheology else jnp.log(problem.E_inf)


def log_odds(theta, problem: Problem, cfg: FitConfig):
    """``L = ln Σ e^z = ln(1/k − 1)``, k's unbounded coordinate (``ln k = −ln(1 + e^L)``,
    `spectrum`).  The sampler's held directions' spread is linearised in L
    (`_sample.Posterior`), so that every draw keeps k between 0 and 1: linearised in
    ln k, a held direction of hundreds in z along which the fit had put weight into
    modes faster than the data (k not identified) gave draws of ln k from −500 to +500
    (k > 1 in 45 % of them, ``k_sd`` infinite); where k is identified the two agree to
    first order."""
    _, z, _ = _split(theta, problem.log_tau.shape[0], cfg)
    return jax.nn.logsumexp(z)


# The fitted k is held at K_FLOOR or above: the fitted `Prony` carries k as 1 − Σc, and
# below about 1e-16 that rounds to 0 or less in float64 (an invalid model, whose every
# dwell-time solve fails: one start of a seeded study whose data leave k free drifted to
# k ≈ 2e-22 and could not leave it); at 1e-12, 1 − Σc keeps k to 1e-4.  A fit whose k
# stays above the floor is unchanged but for rounding (21 fits of that study: w within
# 8e-12, an unidentified k ≈ 1e-5 within 4e-4 of itself).
K_FLOOR = 1e-12
_MAX_LOG_ODDS = math.log(1.0 / K_FLOOR - 1.0)


def spectrum(theta, problem: Problem, cfg: FitConfig):
    """``(ln w, c, ln k, ln τ)`` of a parameter vector (k at least `K_FLOOR`: beyond it
    the weights keep their shares ``e^z/Σe^z`` and sum to ``1 − K_FLOOR``)."""
    M = problem.log_tau.shape[0]
    log_w, z, u = _split(theta, M, cfg)
    odds = log_odds(theta, problem, cfg)
    held = jnp.minimum(odds, _MAX_LOG_ODDS)
    log_norm = jnp.logaddexp(0.0, held)  # ln(1 + Σ e^z), or 1/K_FLOOR beyond the floor
    c = jnp.exp(jnp.where(odds > _MAX_LOG_ODDS, z - odds + held - log_norm, z - log_norm))
    log_tau = problem.log_tau
    if cfg.free_tau:
        h = (log_tau[-1] - log_tau[0]) / max(M - 1, 1)
        log_tau = log_tau + 0.5 * h * jnp.tanh(u)
    return log_w, c, -log_norm, log_tau


def model_of(theta, problem: Problem, cfg: FitConfig) -> Prony:
    _, c, _, log_tau = spectrum(theta, problem, cfg)
    return Prony(c=c, tau=jnp.exp(log_tau), E_inf=jnp.exp(log_modulus(theta, problem, cfg)))


# The fit's solves pre-solve in float32 (then polish in float64) only for batches of at
# least this many points: the pre-solve doubles the compiled program, and it pays only
# where the arithmetic, not the fixed overhead, dominates the run time.  (Measured for
# the fit's solves, which also run in every gradient; forward calls follow the rule of
# `_dwell.PRESOLVE_FROM`, measured for them.)
PRESOLVE_FROM = 256


def edge(theta, problem, cfg, log_V, growing, guess=None):
    """``(ln G_model, t_r, converged)`` at velocities ``exp(log_V)``; ``guess``: dwell
    times the solve starts from (those of a nearby θ, `solve_log_dwell`), or None."""
    log_w = theta[0]
    model = model_of(theta, problem, cfg)
    log_eps = problem.log_length
    if cfg.length == "sigma0":  # eps_inf = w E∞*/(2c σ0²); E∞* is in log_length unless fitted
        log_eps = log_eps + log_w + (theta[-1] if cfg.rheology else 0.0)
    V, eps = jnp.exp(log_V), jnp.exp(log_eps)
    # one solve for both kinds of point; for zones without a fused kernel, data of a
    # single kind take a solve of that crack alone (the double-Hertz fit always has both
    # flags set, `prepare`: its points' own flags select)
    if not (cfg.receding and cfg.growing):
        growing = cfg.growing
    presolve = log_V.shape[0] >= PRESOLVE_FROM
    r = edge_mixed(model, V, eps, growing, presolve=presolve, zone=cfg.zone, guess=guess)
    return log_w + jnp.log(r.g_eff), r.dwell_time, r.converged


def _weighted_residuals(log_g, log_G, inv_s):
    """``(ln G_model − ln G)/s``, 0 where the weight is 0 (padding)."""
    return jnp.where(inv_s > 0, (log_g - log_G) * inv_s, 0.0)


def _weighted(log_g, problem: Problem):
    return _weighted_residuals(log_g, problem.log_G, problem.inv_s)


def log_moduli(theta, problem: Problem, cfg: FitConfig, log_omega):
    """``(ln M′, ln M″)`` of the fitted spectrum at ``ln ω``, shape (R, 2); M = E*/factor.

    Exact Carson transform of the modes: ``E∞* J*(ω) = a − i b`` with
    ``a = k + Σ c_i/(1 + x_i²)``, ``b = Σ c_i x_i/(1 + x_i²)``, ``x = ωτ``, so
    ``M′ = (E∞*/f) a/(a² + b²)`` and ``M″ = (E∞*/f) b/(a² + b²)``.
    """

    _, c, log_k, log_tau = spectrum(theta, problem, cfg)
    real, imag = mode_response(log_omega, log_tau)
    a = jnp.exp(log_k) + real @ c
    b = imag @ c
    scale = log_modulus(theta, problem, cfg) - problem.log_factor - jnp.log(a * a + b * b)
    return jnp.stack([scale + jnp.log(a), scale + jnp.log(b)], axis=-1)


def rheology_residuals(theta, problem: Problem, cfg: FitConfig):
    """``(ln M_model − ln M)/s`` of the storage and loss moduli, flattened (R·2,)."""
    log_m = log_moduli(theta, problem, cfg, problem.log_omega)
    return _weighted_residuals(log_m, problem.log_M, problem.inv_s_M).reshape(-1)


def residuals(theta, problem: Problem, cfg: FitConfig):
    """Weighted log residuals ``(ln G_model − ln G)/s`` (0 on padded points), then the
    rheometer's (with rheometer data)."""
    return residuals_and_dwell(theta, problem, cfg)[0]


def residuals_and_dwell(theta, problem: Problem, cfg: FitConfig, guess=None):
    """`residuals` and the dwell times at the adhesion points (zeros without adhesion
    data); ``guess``: dwell times to start the solve from (`edge`)."""
    parts, dwell = [], jnp.zeros(problem.log_V.shape, theta.dtype)
    if cfg.adhesion:
        log_g, dwell, _ = edge(theta, problem, cfg, problem.log_V, problem.growing, guess)
        parts.append(_weighted(log_g, problem))
    if cfg.rheology:
        parts.append(rheology_residuals(theta, problem, cfg))
    return jnp.concatenate(parts), dwell


def _smoothness_matrix(M, P):
    """``Δ²`` acting on the z block of θ, shape (M − 2, P)."""
    L = np.zeros((max(M - 2, 0), P))
    for i in range(M - 2):
        L[i, 1 + i : 4 + i] = (1.0, -2.0, 1.0)
    return L


def _spectrum_block(P, cfg: FitConfig) -> slice:
    """Where z (and u) sit in θ: between ln w and, with rheometer data, ln E∞*."""
    return slice(1, P - 1 if cfg.rheology else P)


def smoothness_eigenvalues(M, P, cfg: FitConfig) -> np.ndarray:
    """Eigenvalues of ``ΔᵀΔ`` on the spectrum block (host, float64): the prior's
    ``ln det Q(λ) = Σ ln(λ e + μ)`` over them, exactly, for every λ."""
    L = _smoothness_matrix(M, P)
    block = _spectrum_block(P, cfg)
    return np.maximum(np.linalg.eigvalsh((L.T @ L)[block, block]), 0.0)


def prior_precision(lam, problem: Problem, P, dtype, cfg: FitConfig):
    """``λ ΔᵀΔ + μ D`` (D = 1 on the z and u blocks, 0 on ln w and ln E∞*), shape (P, P).

    Without adhesion data nothing fixes ln w: a unit prior pins it at 0 (its curvature
    enters both log-determinants of the evidence alike, so it cancels there).
    """
    L = jnp.asarray(_smoothness_matrix(problem.log_tau.shape[0], P), dtype)
    d = np.zeros(P)
    d[_spectrum_block(P, cfg)] = 1.0
    D = jnp.diag(jnp.asarray(d, dtype))
    Q = lam * (L.T @ L) + problem.ridge * D
    if not cfg.adhesion:
        Q = Q.at[0, 0].add(1.0)
    return L, Q


def objective(theta, lam, problem: Problem, cfg: FitConfig):
    """``½|r|² + ½ θᵀ Q θ``: data misfit plus the smoothness and ridge priors."""
    return objective_and_dwell(theta, lam, problem, cfg)[0]


def objective_and_dwell(theta, lam, problem: Problem, cfg: FitConfig, guess=None):
    """`objective` and the dwell times at the points (`residuals_and_dwell`), which
    start the next evaluation's solve near its root."""
    r, dwell = residuals_and_dwell(theta, problem, cfg, guess)
    _, Q = prior_precision(lam, problem, theta.shape[0], theta.dtype, cfg)
    return 0.5 * jnp.sum(r * r) + 0.5 * theta @ (Q @ theta), dwell


# ----------------------------------------------------------------------- optimiser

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


def _no_data(log_V, dtype, shape=None) -> AtData:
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
            r = _weighted_residuals(log_g, log_G, inv_s)
            return r, (r, AtData(log_g, t_r, ok))

        J, (r, at_data) = jax.jacfwd(r_of, has_aux=True)(theta)
        return (J.T @ J, J.T @ r, r @ r), at_data

    P = theta.shape[0]
    zero = jnp.zeros((), theta.dtype)
    total = Normal(
        jnp.zeros((P, P), theta.dtype),
        jnp.zeros(P, theta.dtype),
        zero,
        _no_data(problem.log_V, theta.dtype),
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


def _regularised(H, ridge=1e-12):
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
    H = _regularised(posterior_precision)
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
    regularised = 2.0 * jnp.sum(jnp.log(jnp.diag(chol)))  # H not positive in floating point
    logdet_H = jnp.where(jnp.isfinite(logdet_H), logdet_H, regularised)
    # the flat priors (ln w, ln E∞*) drop out
    eig = jnp.asarray(smoothness_eigenvalues(problem.log_tau.shape[0], theta.shape[0], cfg))
    logdet_Q = jnp.sum(jnp.log(lam * eig.astype(theta.dtype) + problem.ridge))
    fit_term = jnp.where(problem.known_noise, -0.5 * total, -0.5 * n * jnp.log(total))
    log_evidence = fit_term - 0.5 * logdet_H + 0.5 * logdet_Q
    grad = ne.jtr + Q @ theta
    # measured in a firmer metric: a direction fixed a million times more weakly
    # than the best one counts as unfixed, not as unconverged
    chol_pre = jnp.linalg.cholesky(_regularised(H, PRECONDITIONER_RIDGE))
    step = jax.scipy.linalg.solve_triangular(chol_pre, grad, lower=True)
    value = 0.5 * (ne.rss + theta @ (Q @ theta))  # `objective` from the same residuals
    newton_step = jnp.max(jnp.abs(step))
    return Linearised(rss, penalty, dof, gcv, log_evidence, H, newton_step, value, grad, ne.at_data)


def _blank_linearised(P, dtype, log_V) -> Linearised:
    """A placeholder of `linearise`'s structure (identity Hessian), built without
    tracing it: tracing only for shapes would double the fit's trace time."""
    zero = jnp.zeros((), dtype)
    eye, zeros = jnp.eye(P, dtype=dtype), jnp.zeros(P, dtype)
    at_data = _no_data(log_V, dtype)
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
    between widening and zooming.  Measured on the bundled demo's fit, cache off, 2
    cores, alternating runs: lowered program of one minimisation 7 807 -> 7 402 lines,
    its XLA time 5.7–6.4 -> 5.1–5.5 s; the whole fit's 10 239 -> 9 835 lines, its XLA
    time within the machine's noise (6.3–7.5 s either way); the fit itself 1.3 -> 1.1 s.)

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
        chol = jnp.linalg.cholesky(_regularised(lin.hessian, PRECONDITIONER_RIDGE))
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

    lin0 = _blank_linearised(theta0.shape[0], theta0.dtype, problem.log_V)
    if guess is not None:  # round 0 linearises at θ0 from it (zeros: a cold solve)
        lin0 = eqx.tree_at(lambda l: l.at_data.dwell_time, lin0, guess)
    no = jnp.asarray(False)
    init = (theta0, lin0, jnp.asarray(0), jnp.asarray(0), no, no)
    theta, lin, rounds, total, done, _ = jax.lax.while_loop(cond, body, init)
    value = 0.5 * (lin.rss + lam * lin.penalty)
    return Minimum(theta, value, total, rounds - 1, done, lin)


class Solution(eqx.Module):
    """Everything `fit` computes on the device for one specimen."""

    theta: Array
    covariance: Array
    noise: Array  # s² multiplying (JᵀJ + λΔᵀΔ)⁻¹
    lam: Array
    index: Array  # position of the chosen λ in the scan
    scan_theta: Array
    scan: Linearised  # one entry per λ (hessian dropped)
    minimum: Minimum  # of the chosen λ
    log_model: Array  # ln G_model at the data
    residuals: Array
    dwell_time: Array
    edge_converged: Array
    log_k_var: Array  # variance of ln k
    theta_under: Array  # the minimum at the undersmoothed λ (= theta with λ fixed)
    lam_under: Array
    log_k_under: Array
    log_w: Array
    c: Array
    log_k: Array
    log_tau: Array
    E_inf: Array  # E∞* (fitted with rheometer data, else the given one)
    rheology_residuals: Array  # (R·2,) with rheometer data, else (0,)


# The scan stops fitting once the score (log evidence, or -n/2 ln GCV) has fallen for
# two λ in a row and lies this far (nats) below its best: the remaining, smaller λ
# are not chosen (a Bayes factor of e^-3 ≈ 1/20 against them, and falling).
SCAN_DROP = 3.0

# The bands add the smoothing bias, estimated as the change of the curve from the
# chosen λ to an undersmoothed λ ≤ λ/UNDERSMOOTH (`docs/theory.md` §14): the scan goes
# on at least that far below its best λ before it stops.
UNDERSMOOTH = 100.0


_UNDER = (1.0 + 1e-9) / UNDERSMOOTH  # a grid point at λ/UNDERSMOOTH to rounding counts


def undersmoothed_index(lams, index, n_lams):
    """Index of the first scanned λ ≤ ``lams[index]/UNDERSMOOTH`` among the first
    ``n_lams`` (the last of them if the grid ends before; ``index`` itself with a
    fixed λ)."""
    at = jnp.arange(lams.shape[0])
    later = (at > index) & (at < n_lams) & (lams <= lams[index] * _UNDER)
    return jnp.where(jnp.any(later), jnp.argmax(later), n_lams - 1)


def _score(linear: Linearised, problem: Problem):
    """What the λ rule maximises (NaN-safe): ``-n/2 ln GCV`` for GCV, else the log
    evidence (a fixed λ scans nothing past it)."""
    gcv = -0.5 * problem.n_data * jnp.log(linear.gcv)
    value = jnp.where(problem.rule == RULES.index("gcv"), gcv, linear.log_evidence)
    return jnp.where(jnp.isfinite(value), value, -jnp.inf)


def _choice_key(linear: Linearised, rule):
    """What the choice of λ maximises, first maximum taken: ``−GCV`` for GCV, else the
    log evidence; ``-inf`` where not finite (the scan's padding and skipped λ)."""
    gcv = jnp.where(jnp.isfinite(linear.gcv), -linear.gcv, -jnp.inf)
    evidence = jnp.where(jnp.isfinite(linear.log_evidence), linear.log_evidence, -jnp.inf)
    return jnp.where(rule == RULES.index("gcv"), gcv, evidence)


def _skipped(m: Minimum) -> Minimum:
    """The entry of a λ the scan did not fit: never chosen (scores -inf/+inf)."""
    linear = eqx.tree_at(
        lambda l: (l.log_evidence, l.gcv),
        m.linear,
        (jnp.full_like(m.linear.log_evidence, -jnp.inf), jnp.full_like(m.linear.gcv, jnp.inf)),
    )
    zero = jnp.zeros_like(m.iterations)
    return Minimum(m.theta, m.value, zero, jnp.zeros_like(m.rounds), m.converged, linear)


def _path(problem: Problem, cfg: FitConfig) -> tuple[Minimum, AtData]:
    """Minima along the descending λ scan, one per λ, and the model at the points at
    the minimum `solve` chooses.

    One ``lax.scan`` runs the starts at the first λ (keeping the best) and then
    each further λ warm-started from the previous minimum, so the optimiser is
    traced (and compiled) once.  The starts run one after another rather than
    vmapped: a vmapped while loop runs every start as long as the slowest one, and
    a second trace of the optimiser would double the compile time.  Once the rule's
    score is past its peak (`SCAN_DROP`) and the scan has reached the undersmoothed
    λ ≤ λ_best/`UNDERSMOOTH` that the bands need, the smaller λ are skipped: small λ
    are the slowest to fit, and the scan's tail costs most of the time.

    The model at the points of the chosen minimum is carried along (the entry the
    rule's first maximum picks, `_choice_key`), not stacked per λ, and not computed
    again afterwards: each linearisation has it from its Jacobian pass, and a second
    evaluation compiled the dwell-time solve once more (the bundled demo's fit,
    alternating runs on 2 cores: its program 9 791 -> 8 405 lines, XLA's compile
    4.5–4.6 -> 3.9–4.1 s; a fit of rheometer data alone now compiles no dwell-time
    solve at all).
    """
    starts, lams = problem.starts, problem.lams
    S, P = starts.shape
    lam_seq = jnp.concatenate([jnp.full(S, lams[0]), lams[1:]])
    start_seq = jnp.concatenate([starts, jnp.zeros((lams.shape[0] - 1, P), starts.dtype)])
    fresh_seq = jnp.arange(lam_seq.shape[0]) < S
    # entry S - 1 + j fits λ_j: the grid's padding (j >= n_lams) is never fitted
    pad_seq = jnp.arange(lam_seq.shape[0]) - (S - 1) >= problem.n_lams

    first_seq = jnp.arange(lam_seq.shape[0]) == 0
    fixed = problem.rule == RULES.index("fixed")

    def step(carry, x):
        best_theta, best_value, previous, top, last, falls, top_lam, last_lam, stopped = carry[:9]
        chosen_key, chosen_data, best_dwell = carry[9:]
        lam, start, fresh, padding, first = x
        past = (falls >= 2) & (last < top - SCAN_DROP) & (last_lam <= top_lam * _UNDER)
        stopped = stopped | (~fresh & (past | padding))
        theta0 = jnp.where(fresh, start, best_theta)
        # a start solves cold; each further λ from the dwell times of the minimum it
        # starts from
        guess = jnp.where(fresh, 0.0, best_dwell)
        m = jax.lax.cond(
            stopped,
            lambda: _skipped(previous),
            lambda: minimise(lam, theta0, problem, cfg, guess),
        )
        value = jnp.where(jnp.isfinite(m.value), m.value, jnp.inf)
        take = ~fresh | (value < best_value)
        score = _score(m.linear, problem)
        raised = jnp.where(fresh, take, score > top)
        top_lam = jnp.where(raised, lam, top_lam)
        top = jnp.where(fresh, jnp.where(take, score, top), jnp.maximum(top, score))
        falls = jnp.where(fresh, 0, jnp.where(score < last, falls + 1, 0))
        last = jnp.where(fresh & ~take, last, score)
        # the entry `solve` chooses: the best start (the first of the lowest values),
        # then any λ whose key beats every earlier one's
        key = _choice_key(m.linear, problem.rule)
        chosen = jnp.where(fresh, first | take, ~fixed & (key > chosen_key))
        chosen_key = jnp.where(chosen, key, chosen_key)
        chosen_data = jax.tree.map(
            lambda new, old: jnp.where(chosen, new, old), m.linear.at_data, chosen_data
        )
        best_theta = jnp.where(take, m.theta, best_theta)
        best_value = jnp.where(take, value, best_value)
        best_dwell = jnp.where(take, m.linear.at_data.dwell_time, best_dwell)
        carry = (best_theta, best_value, m, top, last, falls, top_lam, lam, stopped)
        stacked = eqx.tree_at(lambda m: m.linear.at_data, m, _no_data(None, value.dtype, ()))
        return carry + (chosen_key, chosen_data, best_dwell), stacked

    zero = jnp.zeros((), starts.dtype)
    blank = _blank_linearised(P, starts.dtype, problem.log_V)
    template = Minimum(starts[0], zero, jnp.asarray(0), jnp.asarray(0), jnp.asarray(False), blank)
    minus_inf = jnp.asarray(-jnp.inf, starts.dtype)
    init = (starts[0], jnp.asarray(jnp.inf, starts.dtype), template, minus_inf, minus_inf, 0)
    init += (lams[0], lams[0], jnp.asarray(False), minus_inf, blank.at_data)
    init += (blank.at_data.dwell_time,)
    xs = (lam_seq, start_seq, fresh_seq, pad_seq, first_seq)
    carry, mins = jax.lax.scan(step, init, xs)
    best = jnp.argmin(jnp.where(jnp.isfinite(mins.value[:S]), mins.value[:S], jnp.inf))
    mins = jax.tree.map(lambda x: jnp.concatenate([x[best][None], x[S:]]), mins)
    return mins, carry[-2]


def solve(problem: Problem, cfg: FitConfig) -> Solution:
    """Multi-start, λ scan, choice of λ, Laplace covariance and diagnostics."""
    lams = problem.lams
    mins, at_data = _path(problem, cfg)
    lins = mins.linear
    # the scan's padding and the λ it skipped have GCV +inf and evidence -inf
    index = jnp.argmax(_choice_key(lins, problem.rule))
    index = jnp.where(problem.rule == RULES.index("fixed"), 0, index)
    chosen = jax.tree.map(lambda x: x[index], mins)
    under = undersmoothed_index(lams, index, problem.n_lams)
    theta_under = mins.theta[under]
    lin = jax.tree.map(lambda x: x[index], lins)
    theta = chosen.theta
    n = problem.n_data.astype(theta.dtype)
    noise = jnp.where(problem.known_noise, 1.0, lin.rss / jnp.maximum(n - lin.dof, 1.0))
    cov = noise * jnp.linalg.inv(lin.hessian)  # already carries the whisper of ridge
    cov = 0.5 * (cov + cov.T)
    log_g, t_r, ok = at_data.log_model, at_data.dwell_time, at_data.converged
    grad_log_k = jax.grad(lambda th: spectrum(th, problem, cfg)[2])(theta)
    return Solution(
        theta=theta,
        covariance=cov,
        noise=noise.astype(theta.dtype),
        lam=lams[index],
        index=index,
        scan_theta=mins.theta,
        scan=eqx.tree_at(lambda s: s.hessian, lins, jnp.zeros(())),
        minimum=chosen,
        log_model=log_g,
        residuals=_weighted(log_g, problem),
        dwell_time=t_r,
        edge_converged=ok | (problem.inv_s == 0),
        log_k_var=grad_log_k @ cov @ grad_log_k,
        theta_under=theta_under,
        lam_under=lams[under],
        log_k_under=spectrum(theta_under, problem, cfg)[2],
        **dict(zip(("log_w", "c", "log_k", "log_tau"), spectrum(theta, problem, cfg))),
        E_inf=jnp.exp(theta[-1]) if cfg.rheology else problem.E_inf,
        rheology_residuals=(rheology_residuals(theta, problem, cfg) if cfg.rheology else theta[:0]),
    )


# `eqx.filter_jit`, its compiled programs kept across processes where the command line
# keeps them (`_programs`)
solve_jit = stored("solve", lambda: skeleton(Solution))(solve)


# ------------------------------------------------------------------ host-side input


def parse_contact(contact, n):
    """``contact`` as a boolean 'growing' array; strings or booleans (True = receding)."""
    arr = np.asarray(contact)
    if arr.ndim == 0:
        arr = np.full(n, arr.item(), dtype=arr.dtype)
    if arr.shape != (n,):
        raise ValueError(f"contact has shape {arr.shape} but V has {n} points")
    if arr.dtype == bool:
        return ~arr
    labels = np.char.lower(np.char.strip(arr.astype(str)))
    unknown = sorted(set(labels.tolist()) - set(_LABELS))
    if unknown:
        raise ValueError(
            f"unknown contact label(s) {unknown}; use 'receding' or 'growing' (or booleans, "
            "True = receding)"
        )
    return labels == "growing"


def bin_points(log_V, log_G, inv_s, growing, per_decade):
    """Weighted means of the points in bins of ``1/per_decade`` decades of V, per contact.

    With weights ``w = s⁻²``, bin totals ``W = Σ w`` and weighted means ``x̄, ȳ`` of
    ln V and ln G, the misfit of a bin's points to a model m splits exactly into
    ``W (m(x̄) − ȳ)²``, a slope term ``S_xx (m′ − b)²`` (``b = S_xy/S_xx`` the data's
    own slope across the bin) and the scatter about the bin's line,
    ``S_yy − S_xy²/S_xx`` (m linear across the bin; ``docs/theory.md`` §10).  The first is one row
    of weight ``√W``; the scatter is a constant of the fit (returned summed, with the
    number of bins whose line used up one more degree of freedom); the slope term,
    second order in the model's error, is dropped: at 20 bins per decade a bin spans
    0.05 decades, over which G(V) is a straight line far within any noise.
    Returns ``(log_V, log_G, inv_s, growing, rss_within, lines)`` of the bins.
    """
    w = inv_s * inv_s
    key = np.floor(log_V / math.log(10.0) * per_decade).astype(np.int64)
    pairs = np.stack([growing.astype(np.int64), key])
    groups = np.asarray(np.unique(pairs, axis=1, return_inverse=True)[1]).reshape(-1)
    count = int(groups.max()) + 1

    def total(values):
        return np.bincount(groups, values, count)

    W = total(w)
    x = total(w * log_V) / W
    y = total(w * log_G) / W
    dx, dy = log_V - x[groups], log_G - y[groups]
    Sxx, Sxy, Syy = total(w * dx * dx), total(w * dx * dy), total(w * dy * dy)
    line = Sxx > 1e-12 * np.maximum(W, 1e-300)  # spread in V: the scatter is about a line
    scatter = np.where(line, Syy - Sxy**2 / np.where(line, Sxx, 1.0), Syy)
    kind = np.zeros(count, dtype=bool)
    kind[groups] = growing
    return x, y, np.sqrt(W), kind, float(np.sum(np.maximum(scatter, 0.0))), int(line.sum())


def column(name, values, n=None, against="V"):
    arr = np.asarray(values, dtype=np.float64)
    if arr.ndim == 0 and n is not None:
        arr = np.full(n, float(arr))
    if arr.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array of points, got shape {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise ValueError(f"{name} has {arr.shape[0]} values but {against} has {n}")
    check_positive(name, arr)
    return arr


def length_setting(eps_inf, sigma0, E_inf, zone=DOUBLE_HERTZ):
    """``(kind, ln length, E_inf)`` from the user's length-scale keywords; with σ0 the
    length is ``eps_inf / w = E_inf/(2 c σ0²)``, ``c`` the zone's energy constant."""
    if eps_inf is not None:
        if sigma0 is not None:
            raise ValueError("give eps_inf or (sigma0 and E_inf), not both")
        check_positive("eps_inf", eps_inf)
        E = 1.0 if E_inf is None else float(E_inf)
        check_positive("E_inf", E)
        return "eps_inf", math.log(float(eps_inf)), E
    if sigma0 is None or E_inf is None:
        raise ValueError(
            "missing length scale: give eps_inf (cohesive-zone size at the relaxed modulus, "
            "metres) or both sigma0 (Pa) and E_inf (Pa), from which eps_inf = 4 w E_inf/(pi "
            "sigma0^2) (double-Hertz zone; pi w E_inf/(4 sigma0^2) Dugdale) follows with the "
            "fitted w"
        )
    check_positive("sigma0", sigma0)
    check_positive("E_inf", E_inf)
    return "sigma0", math.log(float(zone.eps_inf(1.0, float(E_inf), float(sigma0)))), float(E_inf)


def initial_guess(V, G, growing, w_init=None, k_init=None):
    """Heuristic ``(w, k)``: receding G lie above w (up to w/k), growing below (to w k)."""
    rec, gro = G[~growing], G[growing]
    if w_init is None:
        if rec.size and gro.size:
            w_init = math.sqrt(rec.min() * gro.max()) if rec.min() >= gro.max() else rec.min()
        elif rec.size:
            w_init = 0.95 * rec.min()
        else:
            w_init = 1.05 * gro.max()
    if k_init is None:
        ratios = [w_init / rec.max()] if rec.size else []
        ratios += [gro.min() / w_init] if gro.size else []
        k_init = min(ratios)
    k_init = float(np.clip(k_init, 1e-6, 0.9))
    return float(w_init), k_init


def theta_from(w, k, M, free_tau):
    z = np.full(M, math.log((1.0 - k) / (M * k)))
    parts = [np.array([math.log(w)]), z] + ([np.zeros(M)] if free_tau else [])
    return np.concatenate(parts)
