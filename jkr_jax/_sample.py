"""Posterior sampling of the fit: NUTS (blackjax) over θ, with λ as a hyperparameter.

`fit(..., uncertainty="sample")` runs this after the Laplace fit.  The target is the
posterior of the fit's own model (`jkr_jax._inverse`): Gaussian data in ln G with
the given σ, the smoothness prior ``θ ~ N(0, Q(λ)⁻¹)`` on the spectrum block with
``Q(λ) = λ ΔᵀΔ + μ I`` and its normaliser ``½ ln det Q(λ)``, a flat prior on ln w
(and ln E∞*), and ln λ uniform over the scanned λ the evidence supports
(`lam_range`).  Without σ the noise level s is marginalised with Jeffreys' prior,
the smoothness prior scaled by it, as the evidence does:
``p(θ, λ) ∝ det Q^{1/2} (RSS + θᵀQθ)^{-(n+m)/2}`` (m the size of the spectrum block).
``docs/theory.md`` §14.

The chains run in the coordinates of a `Chart`: at each λ the scan's minimum θ̂(λ)
plus the Cholesky-whitened Gauss–Newton directions the data and the prior fix, where
the posterior is close to a unit Gaussian for every λ (no funnel); Stan's window
adaptation then tunes a diagonal mass matrix and the step size.  Chains are vmapped,
each from a unit-Gaussian draw in those coordinates, and the whole run is one
compiled program, the same for every dataset of one size bucket and grid.
Diagnostics: split-R̂ and the effective sample size per coordinate
(`blackjax.diagnostics`), divergences, leapfrog steps per draw.
"""

import dataclasses
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import _inverse as inv
from ._misc import show

RHAT_LIMIT = 1.01  # Vehtari et al. (2021): chains agree
ESS_MIN = 400  # effective draws of every coordinate, all chains together


@dataclasses.dataclass(frozen=True)
class Sampling:
    """Settings of posterior sampling (`fit(..., uncertainty=Sampling(...))`).

    Parameters
    ----------
    chains
        Independent NUTS chains, run side by side (vmapped: on 2 CPU cores a
        gradient of four costs about 2.5 times one), each started from a unit-
        Gaussian draw in the `Chart`; at least 2 for R̂ (default 4).
    warmup, draws
        Adaptation steps and kept draws per chain (default 300 and 300: 1200 draws;
        ``benchmarks/sampling.py`` measures their effective number and cost).  With
        λ sampled on spectra of ~50 modes they are often not enough (λ below the
        fit's opens rougher spectra the chains cross rarely): read the R̂ warning.
    seed
        Seed of the run: the same seed gives the same draws.
    target_acceptance
        Mean acceptance probability the step size is tuned to (0.8).
    max_tree_depth
        Largest number of trajectory doublings per NUTS step (2^depth leapfrog
        steps; default 6).
    subspace_sd
        Directions of θ whose Laplace standard deviation exceeds this (in units of
        z, the log mode weights) are not sampled: they stay at the fit's minimum for
        the sampled λ, their volume counted in the Gaussian approximation.  They are
        spectrum directions the data barely see, where the posterior is one-sided
        and steep-walled (a weight can vanish, not dominate); sampling them costs
        several times more for bands that change little inside the dwell window
        (default 1.5; ``benchmarks/sampling.py``).
    """

    chains: int = 4
    warmup: int = 300
    draws: int = 300
    seed: int = 0
    target_acceptance: float = 0.8
    max_tree_depth: int = 6
    subspace_sd: float = 1.5

    def __post_init__(self):
        for name, low in (("chains", 2), ("warmup", 20), ("draws", 4), ("max_tree_depth", 1)):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < low:
                raise ValueError(f"Sampling.{name} must be an integer >= {low}, got {show(value)}")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool):
            raise ValueError(f"Sampling.seed must be an integer, got {show(self.seed)}")
        if not 0.0 < self.target_acceptance < 1.0:
            raise ValueError(
                f"Sampling.target_acceptance must lie in (0, 1), got {show(self.target_acceptance)}"
            )
        if not (isinstance(self.subspace_sd, int | float) and self.subspace_sd > 0):
            raise ValueError(f"Sampling.subspace_sd must be > 0, got {show(self.subspace_sd)}")


def sampling_setting(uncertainty) -> Sampling | None:
    """``fit``'s ``uncertainty`` argument as a `Sampling` (None for Laplace)."""
    if isinstance(uncertainty, Sampling):
        return uncertainty
    if uncertainty == "laplace":
        return None
    if uncertainty == "sample":
        return Sampling()
    raise ValueError(
        f"uncertainty must be 'laplace', 'sample' or a jkr_jax.Sampling, got {show(uncertainty)}"
    )


# ------------------------------------------------------------------ the sampler


def run_nuts(log_fn, init, sampling: Sampling, args=()):
    """NUTS chains on ``log_fn(x, *args)`` from ``init`` (chains, D), one compiled program.

    ``log_fn`` is a module-level function (its identity keys the compiled program)
    and ``args`` a pytree of its arrays and settings, so a new dataset reuses the
    program.  Returns ``(draws (chains, n, D), divergent (chains, n), step_size
    (chains,), mean acceptance (chains,), mean leapfrog steps per draw (chains,))``.
    Generic: the fit's posterior and the tests' toy targets use the same code.
    """
    keys = jax.random.split(jax.random.PRNGKey(sampling.seed), init.shape[0])
    # only what shapes the program is static: a new seed (or subspace) reuses it
    knobs = (sampling.warmup, sampling.draws, sampling.target_acceptance, sampling.max_tree_depth)
    # blackjax's adaptation schedule mixes bools and ints: under a caller's strict dtype
    # promotion (this project's tests) it must be traced with JAX's standard rules
    with jax.numpy_dtype_promotion("standard"):
        return _chains(log_fn, args, init, keys, knobs)


@eqx.filter_jit
def _chains(log_fn, args, init, keys, knobs):
    import blackjax

    warmup_steps, draws, target_acceptance, depth = knobs

    def logdensity(x):
        return log_fn(x, *args)

    def one(key, x0):
        k_warm, k_draw = jax.random.split(key)
        warmup = blackjax.window_adaptation(
            blackjax.nuts,
            logdensity,
            target_acceptance_rate=target_acceptance,
            max_num_doublings=depth,
            adaptation_info_fn=lambda state, info, adaptation_state: None,
        )
        (state, parameters), _ = warmup.run(k_warm, x0, num_steps=warmup_steps)
        parameters = {**parameters, "max_num_doublings": depth}  # returned by newer blackjax
        step = blackjax.nuts(logdensity, **parameters).step

        def body(state, k):
            state, info = step(k, state)
            out = (state.position, info.is_divergent, info.acceptance_rate)
            return state, out + (info.num_integration_steps,)

        _, (xs, divergent, accept, steps) = jax.lax.scan(
            body, state, jax.random.split(k_draw, draws)
        )
        return xs, divergent, parameters["step_size"], jnp.mean(accept), jnp.mean(steps)

    return jax.vmap(one)(keys, init)


def diagnostics(draws) -> tuple[np.ndarray, np.ndarray]:
    """Split-R̂ and effective sample size of each coordinate of ``draws`` (chains, n, D).

    Each chain is split in half before R̂ (BDA3's split-R̂: it also sees a chain that
    drifts); the ESS is over all chains.  A coordinate that does not move at all
    gets R̂ = 1 and ESS = the number of draws (nothing to mix).
    """
    from blackjax.diagnostics import effective_sample_size, potential_scale_reduction

    draws = np.asarray(draws, dtype=np.float64)
    c, n, d = draws.shape
    half = n // 2
    split = np.concatenate([draws[:, :half], draws[:, half : 2 * half]], axis=0)
    still = np.ptp(draws.reshape(-1, d), axis=0) <= 1e-12 * np.maximum(
        np.abs(draws.reshape(-1, d)).max(axis=0), 1e-300
    )
    with np.errstate(invalid="ignore", divide="ignore"):
        rhat = np.asarray(potential_scale_reduction(jnp.asarray(split)))
        ess = np.asarray(effective_sample_size(jnp.asarray(draws)))
    rhat = np.where(still, 1.0, rhat)
    ess = np.where(still, float(c * n), ess)
    return rhat, ess


# -------------------------------------------------------------- the fit's target


class Target(eqx.Module):
    """What the fit's log posterior needs besides θ: the problem, λ's range and the
    eigenvalues of ΔᵀΔ on the spectrum block (for ``ln det Q(λ)``)."""

    problem: inv.Problem
    log_lam_range: jax.Array  # (2,): ln λ uniform between these (equal: λ fixed)
    eig: jax.Array  # eigenvalues of (ΔᵀΔ)[block, block]
    m: jax.Array  # size of the spectrum block (the prior's rank)


# ln λ's prior is uniform over the scanned λ whose evidence lies within this many nats
# of the best: outside, the posterior of λ (∝ evidence) holds less than e^-10 of the
# mass, and leaving out the smallest λ spares the chains the narrow neck of the
# funnel that a hierarchical prior scale makes (small λ: very wide spectrum directions).
LAM_SUPPORT = 10.0


def lam_range(lams, log_evidence) -> np.ndarray:
    """``[λ_min, λ_max]`` of the scanned λ within `LAM_SUPPORT` nats of the best."""
    lams, ev = np.asarray(lams), np.asarray(log_evidence)
    finite = np.isfinite(ev)
    if not finite.any():
        return np.array([lams.min(), lams.max()])
    keep = finite & (ev >= ev[finite].max() - LAM_SUPPORT)
    return np.array([lams[keep].min(), lams[keep].max()])


def target_of(problem: inv.Problem, cfg: inv.FitConfig, P: int, lams) -> Target:
    lams = np.asarray(lams)
    L = inv._smoothness_matrix(problem.log_tau.shape[0], P)
    block = inv._spectrum_block(P, cfg)
    eig = np.linalg.eigvalsh((L.T @ L)[block, block])
    eig = np.maximum(eig, 0.0)
    with np.errstate(divide="ignore"):  # λ = 0 fixed: ln λ = -inf, λ = 0
        rng = np.log([lams.min(), lams.max()])
    f64 = lambda x: jnp.asarray(x, jnp.float64)  # noqa: E731
    return Target(problem, f64(rng), f64(eig), f64(eig.size))


def _log_lam(eta, target: Target):
    """``ln λ`` of the unconstrained η (a logistic map onto the scanned range) and the
    log-Jacobian of the map."""
    a, b = target.log_lam_range[0], target.log_lam_range[1]
    log_jac = jnp.log(b - a) + jax.nn.log_sigmoid(eta) + jax.nn.log_sigmoid(-eta)
    return a + (b - a) * jax.nn.sigmoid(eta), log_jac


def log_posterior(theta, log_lam, target: Target, cfg: inv.FitConfig):
    """``ln p(θ, ln λ | data)`` up to a constant (ln λ's prior uniform on its range)."""
    problem = target.problem
    lam = jnp.exp(log_lam)
    r = inv.residuals(theta, problem, cfg)
    rss = r @ r + problem.rss_within
    _, Q = inv.prior_precision(lam, problem, theta.shape[0], theta.dtype, cfg)
    quad = theta @ (Q @ theta)
    log_det = jnp.sum(jnp.log(lam * target.eig + problem.ridge))
    if cfg.known_noise:
        fit_term = -0.5 * (rss + quad)
    else:
        fit_term = -0.5 * (problem.n_data + target.m) * jnp.log(rss + quad)
    value = fit_term + 0.5 * log_det
    return jnp.where(jnp.isfinite(value), value, -jnp.inf)


def convergence_warnings(rhat: float, ess: float, divergences: int) -> tuple[str, ...]:
    """What a user must hear about a run: R̂ above `RHAT_LIMIT`, an effective sample
    size below `ESS_MIN`, divergent transitions."""
    notes = []
    if not rhat <= RHAT_LIMIT or not ess >= ESS_MIN:
        notes.append(
            f"the posterior sampler's chains disagree or mix slowly: largest R-hat "
            f"{rhat:.3g} (want <= {RHAT_LIMIT}), smallest effective sample size "
            f"{ess:.0f} (want >= {ESS_MIN}); raise Sampling(warmup=..., draws=...) "
            "or check the fit's identifiability"
        )
    if divergences:
        notes.append(
            f"{divergences} divergent NUTS transitions: the draws may miss part of "
            "the posterior; raise Sampling(target_acceptance=0.95)"
        )
    return tuple(notes)


class Posterior:
    """Draws of the fit's posterior (`fit(..., uncertainty="sample")`).

    Attributes
    ----------
    theta
        Parameter vectors, shape (chains, draws, P), as `FitResult.theta`.
    w, k, lam
        Adhesion energy, modulus ratio and smoothness weight per draw (chains, draws);
        ``lam`` is the fixed λ everywhere when λ was fixed.
    rhat, ess
        Largest split-R̂ and smallest effective sample size over the coordinates,
        and per quantity in ``rhat_of``/``ess_of`` (``"ln w"``, ``"ln k"``,
        ``"ln lam"``).
    divergences
        Divergent transitions after warmup (all chains).
    step_size, acceptance, leapfrog
        Adapted step size, mean acceptance probability and mean number of leapfrog
        steps per draw (the cost: one gradient each), per chain.
    seconds
        Wall time of the sampling, compilation included.
    settings
        The `Sampling` used.
    """

    def __init__(self, theta, lam, w, k, rhat_all, ess_all, rhat_of, ess_of, info, sampling):
        self.theta, self.lam, self.w, self.k = theta, lam, w, k
        self.rhat, self.ess = float(np.max(rhat_all)), float(np.min(ess_all))
        self.rhat_of, self.ess_of = rhat_of, ess_of
        self.divergences, self.step_size, self.acceptance, self.leapfrog, self.seconds = info
        self.settings = sampling

    @property
    def flat_theta(self) -> np.ndarray:
        """All draws of θ, chains concatenated: shape (chains·draws, P)."""
        return self.theta.reshape(-1, self.theta.shape[-1])

    def warnings(self) -> tuple[str, ...]:
        return convergence_warnings(self.rhat, self.ess, self.divergences)

    def summary(self) -> dict:
        """JSON-able diagnostics of the run (for result files)."""
        c, n = self.w.shape
        return {
            "sampler": "NUTS (blackjax), window adaptation",
            "chains": c,
            "draws": n,
            "warmup": self.settings.warmup,
            "seed": self.settings.seed,
            "rhat": self.rhat,
            "ess": self.ess,
            "rhat_of": dict(self.rhat_of),
            "ess_of": dict(self.ess_of),
            "divergences": self.divergences,
            "step_size": np.asarray(self.step_size).tolist(),
            "acceptance": np.asarray(self.acceptance).tolist(),
            "leapfrog": np.asarray(self.leapfrog).tolist(),
            "seconds": self.seconds,
        }

    def __repr__(self):
        c, n = self.w.shape
        return (
            f"Posterior(chains={c}, draws={n}, rhat={self.rhat:.3g}, ess={self.ess:.0f}, "
            f"divergences={self.divergences})"
        )


def _half_log_det(chol):
    return jnp.sum(jnp.log(jnp.diag(chol)))


def _cell(x, log_lam):
    """``(i, t)``: ln λ lies a fraction t of the way from node i to node i + 1 of x."""
    i = jnp.clip(jnp.searchsorted(x, log_lam) - 1, 0, x.shape[0] - 2)
    return i, jnp.clip((log_lam - x[i]) / (x[i + 1] - x[i]), 0.0, 1.0)


def _hermite(values, slopes, x, log_lam):
    """Cubic Hermite interpolation at ln λ of ``values`` (n, ...) with ``slopes`` at the
    nodes x (C¹)."""
    if x.shape[0] == 1:
        return values[0]
    i, t = _cell(x, log_lam)
    h = x[i + 1] - x[i]
    p0, p1, m0, m1 = values[i], values[i + 1], slopes[i] * h, slopes[i + 1] * h
    t2, t3 = t * t, t * t * t
    h00, h10, h01, h11 = 2 * t3 - 3 * t2 + 1, t3 - 2 * t2 + t, 3 * t2 - 2 * t3, t3 - t2
    return h00 * p0 + h10 * m0 + h01 * p1 + h11 * m1


def _slopes(values, x):
    """Finite-difference slopes of ``values`` at the nodes x (zero for one node)."""
    values = np.asarray(values)
    return np.gradient(values, x, axis=0) if len(x) > 1 else np.zeros_like(values)


class Path(eqx.Module):
    """A C¹ path in ln λ through values at nodes (cubic Hermite, slopes precomputed)."""

    log_lams: jax.Array  # (n,) increasing
    values: jax.Array | tuple  # (n, ...) each
    slopes: jax.Array | tuple

    def __call__(self, log_lam):
        return jax.tree.map(
            lambda v, s: _hermite(v, s, self.log_lams, log_lam), self.values, self.slopes
        )


def _path(values, log_lams) -> Path:
    """`Path` through ``values`` (an array or a tuple of arrays) at the nodes."""
    f64 = lambda x: jax.tree.map(lambda a: jnp.asarray(a, jnp.float64), x)  # noqa: E731
    slopes = jax.tree.map(lambda v: _slopes(v, np.asarray(log_lams)), values)
    return Path(f64(log_lams), f64(values), f64(slopes))


# JᵀJ is taken at this many points per cell of the scan (on θ̂(λ) between its minima):
# the held directions' conditional mode and volume come from JᵀJ, which changes by
# orders of magnitude from one scanned λ to the next where a mode switches on; an
# interpolation across a whole cell put λ's density 1–1.5 nats too low between nodes.
SUBNODES = 8


def chart_parts(jtj, lam, curvature, ridge, noise, keep):
    """``(C, g)`` of the Gauss–Newton precision ``H = (JᵀJ + λ ΔᵀΔ + μD)/s²`` (in the
    eigenbasis of the fit's covariance) at one λ: C its block on the sampled directions
    (``keep``), padded to P × P with an identity (every dataset on one grid then gives
    the sampler the same shapes: one compiled program), and ``g = ½ ln det C − ½ ln
    det H``, the volume the held directions add in the Gaussian approximation, their
    coupling to the sampled ones included.  Host float64."""
    v = keep > 0
    H = (jtj + lam * curvature + ridge) / noise
    C = np.eye(keep.size)
    C[np.ix_(v, v)] = H[np.ix_(v, v)]
    return C, 0.5 * (np.linalg.slogdet(C)[1] - np.linalg.slogdet(H)[1])


class Chart(eqx.Module):
    """The map from the sampler's coordinates ``(ξ, ζ)`` to ``(θ, ln λ)``.

    ``ln λ = a + (b − a) sigmoid(η₀ + s_η ζ)`` covers the supported range of λ.  At
    that λ, with E the eigenvectors of the fit's covariance, split into the directions
    v the data and the smoothness prior fix (Laplace sd below ``Sampling.subspace_sd``)
    and the rest w, ``θ = θ̂(λ) + E v`` with ``v = L(λ)^{-T} ξ``:

    - θ̂(λ) the scan's minima, interpolated in ln λ;
    - ``L Lᵀ = C(λ)``, the Gauss–Newton precision on v (`chart_parts`), so that in
      ``(ξ, ζ)`` the posterior is close to a unit Gaussian at every λ (without the
      λ-dependent scale a hierarchical prior is a funnel, small λ letting the spectrum
      spread, whose neck forces tiny steps);
    - w held at θ̂(λ), their volume ``g(λ) = ½ ln det C − ½ ln det H`` added to the
      density (the Gaussian approximation of their integral, coupling to v included):
      at ξ = 0 the density is then the Laplace evidence of λ.

    C and g come from JᵀJ on a fine grid of ln λ along θ̂(λ) (`SUBNODES` per cell of
    the scan) and, like θ̂, are cubic Hermite paths between nodes: the density is C¹
    (a kink's jump in the gradient forces tiny steps).  For each λ the map is affine
    and bijective onto the sampled directions, and its log-Jacobian ``−ln det L``
    enters the density.

    The held block's own ``−½ ln det H_ww`` in place of g would drop the coupling:
    ``det C · det H_ww ≥ det H`` (Fischer's inequality), so λ away from the fit's,
    where v and w couple, would lose mass it has (measured: 3–8 nats one scan step
    from the best).  Carrying w along its linearised conditional mode ``−H_ww⁻¹ H_wv v``
    instead is exact for a Gaussian, but the directions only the ridge fixes make that
    map huge (measured: the density fell 21–31 nats 0.3 from the centre).
    """

    centre: Path  # θ̂(λ) through the scan's minima in the range
    parts: Path  # (C, g) of `chart_parts` on the fine grid
    vectors: jax.Array  # E (P, P)
    keep: jax.Array  # (P,) 1 on the sampled directions
    eta0: jax.Array
    sd_eta: jax.Array

    def __call__(self, y, target: "Target", sample_lam: bool):
        """``(θ, ln λ, log-Jacobian)`` at the sampler's coordinates y = (ξ[, ζ])."""
        if sample_lam:
            xi, (log_lam, log_jac) = y[:-1], _log_lam(self.eta0 + self.sd_eta * y[-1], target)
        else:
            xi, log_lam, log_jac = y, target.log_lam_range[0], 0.0
        C, g = self.parts(log_lam)
        chol = jnp.linalg.cholesky(C)
        v = self.keep * jax.scipy.linalg.solve_triangular(chol.T, xi, lower=False)
        # the idle coordinates of ξ (those of held directions) move nothing: a unit
        # Gaussian keeps them proper
        idle = 1.0 - self.keep
        log_jac = log_jac - _half_log_det(chol) - 0.5 * jnp.sum(idle * xi * xi) + g
        return self.centre(log_lam) + self.vectors @ v, log_lam, log_jac


def _charted(y, chart, target, cfg, sample_lam):
    """`log_posterior` in the sampler's coordinates (`Chart`)."""
    theta, log_lam, log_jac = chart(y, target, sample_lam)
    return log_posterior(theta, log_lam, target, cfg) + log_jac


def chart_of(solution, problem, cfg, target: Target, sample_lam: bool, subspace_sd) -> Chart:
    """The `Chart` around a fit: its Gauss–Newton Hessian split into JᵀJ and the prior."""
    theta_hat = np.asarray(solution.theta, np.float64)
    P = theta_hat.size
    lams = np.asarray(problem.lams)
    inside = np.isfinite(np.asarray(solution.scan.log_evidence))
    if sample_lam:
        low, high = np.exp(np.asarray(target.log_lam_range))
        inside &= (lams >= low * (1 - 1e-9)) & (lams <= high * (1 + 1e-9))
        order = np.argsort(lams[inside])
        centres = np.asarray(solution.scan_theta)[inside][order]
        log_lams = np.log(lams[inside][order])
    else:
        centres, log_lams = theta_hat[None], np.log([max(float(solution.lam), 1e-300)])
    lam_hat = float(solution.lam)
    noise = float(solution.noise)
    L, Q = (np.asarray(x) for x in inv.prior_precision(lam_hat, problem, P, jnp.float64, cfg))
    cov = np.asarray(solution.covariance)
    values, vectors = np.linalg.eigh(0.5 * (cov + cov.T))
    # directions the data and the prior fix only loosely are far from Gaussian (one-
    # sided: a mode can vanish, not dominate; quartic walls) and would force tiny steps
    keep = (values < subspace_sd**2).astype(np.float64)
    centre = _path(centres, log_lams)
    # the fine grid: SUBNODES points per cell of the scan, on θ̂(λ); JᵀJ at each (at
    # every λ's own minimum, not only the fit's: the chart stays a good fit of the
    # posterior at the range's ends, where the spectrum has moved from θ̂)
    fine = np.interp(
        np.arange((len(log_lams) - 1) * SUBNODES + 1) / SUBNODES, np.arange(len(log_lams)), log_lams
    )
    points = jax.vmap(centre)(jnp.asarray(fine))
    rotate = lambda M: vectors.T @ M @ vectors  # noqa: E731
    jtjs = rotate(np.asarray(_jtj_at(points, problem, cfg)))
    curvature, ridge = rotate(L.T @ L), rotate(Q - lam_hat * (L.T @ L))
    parts = [chart_parts(j, math.exp(x), curvature, ridge, noise, keep) for j, x in zip(jtjs, fine)]
    parts = _path(tuple(np.stack(p) for p in zip(*parts)), fine)
    eta0 = sd_eta = 0.0
    if sample_lam:
        a, b = np.asarray(target.log_lam_range)
        u = np.clip((math.log(lam_hat) - a) / (b - a), 0.02, 0.98)
        eta0 = math.log(u / (1.0 - u))
        sd_eta = 2.0 / ((b - a) * u * (1.0 - u))  # ~2 in ln λ: a few grid steps
    f64 = lambda x: jnp.asarray(x, jnp.float64)  # noqa: E731
    return Chart(centre, parts, f64(vectors), f64(keep), f64(eta0), f64(sd_eta))


def sample_posterior(solution, problem, cfg, sampling: Sampling) -> Posterior:
    """NUTS draws of θ (and λ when it was chosen) around a fit's solution."""
    import time

    from ._fit import x64

    start = time.perf_counter()
    cfg = dataclasses.replace(cfg, callback=None)
    P = np.asarray(solution.theta).size
    sample_lam = cfg.rule != "fixed"
    with x64():
        lams = np.asarray(problem.lams)
        if sample_lam:
            lams = lam_range(lams, solution.scan.log_evidence)
        target = target_of(problem, cfg, P, lams)
        chart = chart_of(solution, problem, cfg, target, sample_lam, sampling.subspace_sd)
        D = P + int(sample_lam)
        rng = np.random.default_rng(sampling.seed)
        init = jnp.asarray(rng.standard_normal((sampling.chains, D)))
        args = (chart, target, cfg, sample_lam)
        ys, divergent, step_size, accept, steps = run_nuts(_charted, init, sampling, args)
        theta, log_lam, log_k = _mapped(ys.reshape(-1, D), chart, target, problem, cfg, sample_lam)
    shape = ys.shape[:2]
    theta = np.asarray(theta).reshape(*shape, P)
    lam = np.exp(np.asarray(log_lam)).reshape(shape)
    log_k = np.asarray(log_k).reshape(shape)
    rhat_all, ess_all = diagnostics(ys)
    named = {"ln w": theta[..., 0], "ln k": log_k}
    if sample_lam:
        named["ln lam"] = np.log(lam)
    rhat_q, ess_q = diagnostics(np.stack(list(named.values()), axis=-1))
    info = (
        int(np.sum(np.asarray(divergent))),
        np.asarray(step_size),
        np.asarray(accept),
        np.asarray(steps),
        time.perf_counter() - start,
    )
    return Posterior(
        theta,
        lam,
        np.exp(theta[..., 0]),
        np.exp(log_k),
        np.r_[rhat_all, rhat_q],
        np.r_[ess_all, ess_q],
        dict(zip(named, rhat_q.tolist())),
        dict(zip(named, ess_q.tolist())),
        info,
        sampling,
    )


@eqx.filter_jit
def _jtj_at(thetas, problem, cfg):
    return jax.lax.map(lambda th: inv.normal_equations(th, problem, cfg).jtj, thetas)


@eqx.filter_jit
def _mapped(ys, chart, target, problem, cfg, sample_lam):
    """θ, ln λ and ln k of each draw."""

    def one(y):
        theta, log_lam, _ = chart(y, target, sample_lam)
        return theta, log_lam, inv.spectrum(theta, problem, cfg)[2]

    return jax.vmap(one)(ys)
