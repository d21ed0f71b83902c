"""The model and the objective: θ to a valid spectrum, residuals of adhesion and
rheometer data, the smoothness prior and its eigenvalues."""

import math

import jax
import jax.numpy as jnp
import numpy as np

from .._adhesion import edge_mixed
from .._creep import Prony, mode_response
from ._problem import FitConfig, Problem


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
# where the arithmetic, not the fixed overhead, dominates the run time (the fit's
# solves also run in every gradient; forward calls follow `_dwell.PRESOLVE_FROM`).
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


def weighted_residuals(log_g, log_G, inv_s):
    """``(ln G_model − ln G)/s``, 0 where the weight is 0 (padding)."""
    return jnp.where(inv_s > 0, (log_g - log_G) * inv_s, 0.0)


def adhesion_residuals(log_g, problem: Problem):
    return weighted_residuals(log_g, problem.log_G, problem.inv_s)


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
    return weighted_residuals(log_m, problem.log_M, problem.inv_s_M).reshape(-1)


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
        parts.append(adhesion_residuals(log_g, problem))
    if cfg.rheology:
        parts.append(rheology_residuals(theta, problem, cfg))
    return jnp.concatenate(parts), dwell


def smoothness_matrix(M, P):
    """``Δ²`` acting on the z block of θ, shape (M − 2, P)."""
    L = np.zeros((max(M - 2, 0), P))
    for i in range(M - 2):
        L[i, 1 + i : 4 + i] = (1.0, -2.0, 1.0)
    return L


def spectrum_block(P, cfg: FitConfig) -> slice:
    """Where z (and u) sit in θ: between ln w and, with rheometer data, ln E∞*."""
    return slice(1, P - 1 if cfg.rheology else P)


def smoothness_eigenvalues(M, P, cfg: FitConfig) -> np.ndarray:
    """Eigenvalues of ``ΔᵀΔ`` on the spectrum block (host, float64): the prior's
    ``ln det Q(λ) = Σ ln(λ e + μ)`` over them, exactly, for every λ."""
    L = smoothness_matrix(M, P)
    block = spectrum_block(P, cfg)
    return np.maximum(np.linalg.eigvalsh((L.T @ L)[block, block]), 0.0)


def prior_precision(lam, problem: Problem, P, dtype, cfg: FitConfig):
    """``λ ΔᵀΔ + μ D`` (D = 1 on the z and u blocks, 0 on ln w and ln E∞*), shape (P, P).

    Without adhesion data nothing fixes ln w: a unit prior pins it at 0 (its curvature
    enters both log-determinants of the evidence alike, so it cancels there).
    """
    L = jnp.asarray(smoothness_matrix(problem.log_tau.shape[0], P), dtype)
    d = np.zeros(P)
    d[spectrum_block(P, cfg)] = 1.0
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
