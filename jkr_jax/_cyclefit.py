"""`fit_cycles`: w and the retardation spectrum straight from raw JKR cycles.

Each measured cycle (`CycleData`: force and/or contact radius against time, with the
imposed history) is simulated for the current parameters (`jkr_cycle`) and compared
sample by sample; the Jacobian of the simulated samples comes from the cycle's
differentiable replay (`CycleResult.replay`, forward mode in the spectrum, in w and
in nothing else), never from finite differences.  The parameters and the smoothness
prior are `fit`'s: θ = (ln w, z_1…z_M), the softmax-with-slack spectrum on a log grid
of retardation times, Tikhonov smoothness of the second differences of z with weight
λ and a whisper of ridge; E∞* and the cohesive-zone length ε∞ are given.

Each cycle is simulated at its record's own sample times (`jkr_cycle`'s ``save_at``:
no interpolation).  Samples within `GUARD` sample spacings of a jump whose time the
parameters move (jump-in, snap-off, separation) are left out of χ² (`_Cycles.guard`).

The minimisation is Levenberg–Marquardt with geodesic acceleration on the host: every
trial step simulates the cycles anew, so the sequence of events is the one the trial
parameters give, and the Jacobian is the replay of that sequence; the result counts
how often the sequence changed between accepted steps.  λ is chosen by the Laplace
evidence over a descending grid (warm starts), as `fit`'s, the scan going on to the
undersmoothed λ (≤ λ/100) whose minimum (its Gauss–Newton point) gives the bands'
smoothing bias.
"""

import dataclasses
import math
import os
import warnings
from concurrent.futures import ThreadPoolExecutor
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import _inverse as inv
from ._cycle import CycleData, jkr_cycle, noise_of
from ._cycle._replay import replay_key
from ._inverse import Band, creep_band, fitted_prony
from ._runtime._arrays import x64
from ._runtime._checks import check_positive, show

# the default λ grid (descending: smooth first, then warm starts); the scan stops at the
# first λ ≤ its best/`inv.UNDERSMOOTH`, whose minimum gives the bands' smoothing bias
CYCLE_LAM_GRID = (1e2, 1e1, 1.0, 1e-1, 1e-2, 1e-3)
# the default grid density: coarser than fit's, the cycles' Jacobian being the cost
CYCLE_MODES_PER_DECADE = 2.0
_UNDER = (1.0 + 1e-9) / inv.UNDERSMOOTH  # a grid point at λ/UNDERSMOOTH to rounding


# the events whose time depends on the parameters, and the samples either side of one
# left out of χ² (in the record's median sample spacings; `_Cycles.guard`)
MOVING_EVENTS = ("jump-in", "snap-off", "separation")
GUARD = 5.0
# the default grid: decades beyond the shortest sample spacing and the longest record
WINDOW_MARGIN = 1.0


class SpectrumSetting(NamedTuple):
    """What `fit`'s parameterisation and prior read of a problem (`inv.spectrum`,
    `inv.model_of`, `inv.prior_precision`): the grid, the given E∞* and the ridge."""

    log_tau: jax.Array
    E_inf: jax.Array
    ridge: jax.Array


_CFG = inv.FitConfig(receding=True, growing=True, length="eps_inf", free_tau=False, memory=0)


@dataclasses.dataclass(frozen=True)
class CycleFit:
    """w and a retardation spectrum fitted to raw JKR cycles (`fit_cycles`).

    Attributes
    ----------
    model
        The fitted creep `Prony` (reduced moduli, E∞* as given).
    w, w_sd, k, k_sd
        Adhesion energy (J/m²), ``k = E∞/E0`` and their standard deviations (Laplace,
        with the smoothing bias in quadrature in ln w and ln k, as the bands).
    theta, covariance, tau
        The parameter vector ``(ln w, z…)``, its covariance and the grid of times.
    theta_under
        The minimum at the first scanned λ ≤ λ/100 (UNDERSMOOTH; its Gauss–Newton
        point, `_minimise`): the bands' smoothing bias; None with λ fixed.
    lam, scan
        The chosen λ and ``{"lam", "chi2", "log_evidence"}`` over the scanned grid.
    chi2, n_points, reduced_chi2
        ``Σ residuals²`` over all recorded samples, their number and ``chi2/(n − dof)``.
    sigma
        Per cycle, ``{"force": σ, "radius": σ}`` as used (given, or estimated from the
        record's neighbouring differences).
    cycles
        The fitted cycles (`CycleResult`), one per record.
    iterations, converged, decrement, sequence_changes
        Levenberg–Marquardt steps accepted over the scan, whether the chosen λ's
        minimisation met its tolerance, its last Newton decrement (the χ² + prior
        decrease a full Gauss–Newton step predicts) and how often the simulated
        sequence of events changed between accepted steps (each time the replay
        follows the new one).
    R, eps_inf, zone
        The given sphere radius, cohesive-zone size at E∞* and zone.
    warnings
        What the fit says not to trust (also issued as RuntimeWarnings): a chosen λ's
        minimisation that stopped short of its tolerance, and cycles that miss the
        records by more than their noise (``reduced_chi2 > MISFIT``), where the bands
        hold the noise and not the model's error.
    """

    model: object
    w: float
    w_sd: float
    k: float
    k_sd: float
    theta: np.ndarray
    covariance: np.ndarray
    tau: np.ndarray
    theta_under: np.ndarray | None
    lam: float
    scan: dict
    chi2: float
    n_points: int
    reduced_chi2: float
    sigma: tuple
    cycles: tuple
    iterations: int
    converged: bool
    decrement: float
    sequence_changes: int
    R: float
    eps_inf: float
    zone: str
    warnings: tuple
    _setting: SpectrumSetting = dataclasses.field(repr=False)

    def weights(self) -> tuple[np.ndarray, np.ndarray]:
        """Mode weights ``c_i`` on ``tau`` and their marginal standard deviations
        (Laplace; strongly correlated, as `FitResult.weights`')."""
        with x64():
            theta = jnp.asarray(self.theta, jnp.float64)
            c = np.asarray(inv.spectrum(theta, self._setting, _CFG)[1])
            jac = np.asarray(jax.jacfwd(lambda th: inv.spectrum(th, self._setting, _CFG)[1])(theta))
        var = np.einsum("ij,jk,ik->i", jac, self.covariance, jac)
        return c, np.sqrt(np.maximum(var, 0.0))

    def creep(self, t, level: float = 0.95) -> Band:
        """Fitted normalised creep function ψ(t) with its band (Laplace, capped at 1),
        widened by the smoothing bias: the change of ψ to the minimum at an
        undersmoothed λ (``theta_under``; as `FitResult.creep`'s)."""
        return creep_band(
            self.theta, self._setting, _CFG, self.covariance, t, level, self.theta_under
        )


class _Cycles:
    """The records and what simulating them for a θ needs."""

    def __init__(self, cycles, R, eps_inf, zone, setting, workers=1):
        self.cycles, self.R, self.eps_inf, self.zone = cycles, R, eps_inf, zone
        self.setting, self.workers = setting, workers
        self.sigma, self.sigma_given = [], True  # given for every recorded column
        for data in cycles:
            sigma = {}
            for name in ("force", "radius"):
                column = getattr(data, name)
                if column is None:
                    continue
                given = getattr(data, f"sigma_{name}")
                # a radius record's zeros (out of contact) carry no noise to estimate
                estimate = noise_of(column[column > 0] if name == "radius" else column)
                if given is None and not estimate > 0:
                    raise ValueError(
                        f"fit_cycles: the {name} record has no noise to estimate (identical "
                        f"neighbours): give sigma_{name}"
                    )
                sigma[name] = given if given is not None else np.full(column.size, estimate)
                self.sigma_given &= given is not None
            self.sigma.append(sigma)

    def model(self, theta):
        return fitted_prony(*inv.spectrum(theta, self.setting, _CFG)[1::2], self.setting.E_inf)

    def each(self, f, *columns) -> list:
        """``[f(*row) for row in zip(*columns)]``, the rows in `workers` threads: the
        cycles' simulations and replays run compiled programs, which release the GIL,
        and are independent of each other."""
        rows = list(zip(*columns))
        if self.workers <= 1 or len(rows) <= 1:
            return [f(*row) for row in rows]
        with ThreadPoolExecutor(min(self.workers, len(rows))) as pool:
            return list(pool.map(lambda row: f(*row), rows))

    def simulate(self, theta):
        with x64():
            model = self.model(jnp.asarray(theta, jnp.float64))
        w = math.exp(float(theta[0]))

        def one(d):
            return jkr_cycle(model, d.times, d.values, control=d.control, R=self.R, w=w,
                             eps_inf=self.eps_inf, zone=self.zone, save_at=d.time)  # fmt: skip

        return self.each(one, self.cycles)

    def guard(self, results) -> list:
        """Per record, the samples kept in χ²: all but those within `GUARD` sample
        spacings of a jump the simulated cycles make at a time θ moves (jump-in,
        snap-off, separation).  There a sample's simulated value jumps when the event
        crosses it, and just before a fold it varies as the square root of the time
        left: no linearisation holds, and the minimisation would stall against the
        sample the event cannot cross.  The level and the timing of the jump are still
        fitted from the samples around the guard."""
        kept = []
        for data, result in zip(self.cycles, results):
            spacing = float(np.median(np.diff(data.time)))
            keep = np.ones(data.time.size, bool)
            for t_event, kind, _, _ in result.events:
                if kind in MOVING_EVENTS:
                    keep &= np.abs(data.time - t_event) > GUARD * spacing
            kept.append(keep)
        return kept

    def residuals(self, theta, results, jacobian: bool, kept):
        """Residuals of the recorded samples ``kept`` (0 elsewhere), their Jacobian in
        θ (None unless asked) and how many samples they count."""

        def jacobian_of(result, sigma):
            def sampled(th):
                trace = result.replay(self.model(th), w=jnp.exp(th[0]))
                return {name: getattr(trace, name) for name in sigma}

            with x64():
                jac = jax.jacfwd(sampled)(jnp.asarray(theta, jnp.float64))
            return {name: np.asarray(column) for name, column in jac.items()}

        # the cycles are simulated at the recorded times: values from the simulation
        # itself (the replay repeats it to the solver's tolerance), the Jacobian from
        # the replay's forward mode
        jacs_of = self.each(jacobian_of, results, self.sigma) if jacobian else None
        rows, jacs, count = [], [], 0
        for i, (data, sigma, result, keep) in enumerate(
            zip(self.cycles, self.sigma, results, kept)
        ):
            for name in sigma:
                value = np.asarray(getattr(result, name))
                measured = getattr(data, name)
                ok = np.isfinite(value) & keep  # load control after separation: no force
                rows.append(np.where(ok, (value - measured) / sigma[name], 0.0))
                count += int(np.count_nonzero(ok))
                if jacobian:
                    J = jacs_of[i][name] / sigma[name][:, None]
                    jacs.append(np.where(ok[:, None], J, 0.0))
        r = np.concatenate(rows)
        return r, (np.vstack(jacs) if jacobian else None), count


def _prior(lam, setting, P) -> np.ndarray:
    """The prior's precision Q at λ (`inv.prior_precision`; it does not depend on θ)."""
    with x64():
        return np.asarray(inv.prior_precision(lam, setting, P, jnp.float64, _CFG)[1])


def _objective(r, theta, Q):
    return float(r @ r + theta @ Q @ theta)


class _Minimum(NamedTuple):
    """Where `_minimise` ended at one λ: θ, its simulated cycles, residuals r, their
    Jacobian J and count n; the Gauss–Newton Hessian ``H = JᵀJ + Q``; the accepted
    steps, whether the Newton decrement met the tolerance, the decrement, how often the
    event sequence changed; and ``gauss_newton = θ − H⁻¹g``, the minimum of the
    quadratic model there."""

    theta: np.ndarray
    results: list
    r: np.ndarray
    J: np.ndarray
    n: int
    H: np.ndarray
    steps: int
    converged: bool
    decrement: float
    changes: int
    gauss_newton: np.ndarray


def _minimise(problem, theta, lam, Q, max_iter, tolerance, callback=None) -> _Minimum:
    """Levenberg–Marquardt with geodesic acceleration at one λ (prior precision Q)
    from ``theta``.

    The step is ``v + a/2``: v the damped Gauss–Newton step, a its geodesic
    acceleration from the residuals' second derivative along v (one extra simulation
    at ``θ + hv``), accepted while ``2|a| ≤ 0.75 |v|`` (Transtrum & Sethna) — the
    cycles' residuals curve strongly along the weakly determined directions, where
    plain LM creeps.  Damping as Nielsen's from the gain ratio.  Converged when the
    Newton decrement ``gᵀH⁻¹g`` (the predicted decrease of χ² + prior) is below
    ``tolerance``; a stall (no damped step lowers the objective) is not convergence.

    A decrement below 1 leaves θ within a standard deviation of the minimum, and a
    warm start from a λ ten times larger is often there already: the scan's minima
    then coincide, and the smoothing bias estimated from them is zero.  Their
    Gauss–Newton points ``gauss_newton`` tell them apart, to the quadratic model's
    accuracy (`fit_cycles`' ``theta_under``)."""
    results = problem.simulate(theta)
    kept = problem.guard(results)
    r, J, n = problem.residuals(theta, results, True, kept)
    value = _objective(r, theta, Q)
    mu, nu, steps, changes, slow = 1e-3, 2.0, 0, 0, 0

    def trial_value(trial):
        try:
            trial_results = problem.simulate(trial)
            r_trial, _, _ = problem.residuals(trial, trial_results, False, kept)
        except (RuntimeError, ValueError):  # a cycle the trial cannot complete
            return math.inf, None, None
        return _objective(r_trial, trial, Q), r_trial, trial_results

    for _ in range(max_iter):
        H = J.T @ J + Q
        g = J.T @ r + Q @ theta
        decrement = float(g @ np.linalg.solve(H, g))
        if callback is not None:
            callback(lam, steps, value, decrement)
        if decrement < tolerance:
            break
        D = np.diag(np.maximum(np.diag(H), 1e-12 * np.max(np.diag(H))))
        accepted = False
        while mu < 1e8:
            A = H + mu * D
            v = -np.linalg.solve(A, g)
            _, r_h, _ = trial_value(theta + GEODESIC_H * v)
            if r_h is None:
                mu, nu = mu * nu, 2 * nu
                continue
            r_vv = (2.0 / GEODESIC_H) * ((r_h - r) / GEODESIC_H - J @ v)
            a = -np.linalg.solve(A, J.T @ r_vv)
            if 2.0 * math.sqrt(a @ D @ a) > 0.75 * math.sqrt(v @ D @ v):
                mu, nu = mu * nu, 2 * nu
                continue
            step = v + 0.5 * a
            predicted = -(2.0 * g @ v + v @ H @ v)  # of the Gauss–Newton part
            new_value, _, new_results = trial_value(theta + step)
            gain = (value - new_value) / predicted if predicted > 0 else -1.0
            if gain > 0:
                mu *= max(1.0 / 3.0, 1.0 - (2.0 * gain - 1.0) ** 3)
                nu, accepted = 2.0, True
                break
            mu, nu = mu * nu, 2 * nu
        if not accepted:
            break
        changes += [replay_key(x) for x in new_results] != [replay_key(x) for x in results]
        # a run of steps that each gain less than STALL of the tolerance: the objective's
        # own resolution (the fast branches' tolerance) stops the descent, not the data
        slow = slow + 1 if value - new_value < STALL * tolerance else 0
        theta, results = theta + step, new_results
        kept = problem.guard(results)  # the guard follows the events (`_Cycles.guard`)
        r, J, n = problem.residuals(theta, results, True, kept)
        value = _objective(r, theta, Q)
        steps += 1
        if slow >= STALL_STEPS:
            break
    g = J.T @ r + Q @ theta  # where the minimisation ended, whatever ended it
    H = J.T @ J + Q
    newton = np.linalg.solve(H, g)
    decrement = float(g @ newton)
    return _Minimum(theta, results, r, J, n, H, steps, decrement < tolerance, decrement,
                    changes, theta - newton)  # fmt: skip


# the step along v at which the residuals' second derivative is estimated; a stall:
# STALL_STEPS accepted steps in a row that each lower the objective by less than
# STALL × tolerance
GEODESIC_H = 0.1
STALL, STALL_STEPS = 0.01, 3


# reduced χ² above which the fitted cycles do not describe the records to their noise:
# its spread is sqrt(2/n) about 1, 0.03 at the 2 000 samples of two short records
MISFIT = 1.5


def _fit_warnings(chosen: _Minimum, tolerance, lam, reduced_chi2, sigma_given):
    notes = []
    if not chosen.converged:
        notes.append(
            f"fit_cycles: the minimisation at the chosen lam = {lam:g} stopped short of its "
            f"tolerance (Newton decrement {chosen.decrement:.3g} > {tolerance:g}, "
            f"{chosen.steps} steps): "
            "the minimum and its bands are approximate; raise max_iter or give w_init and "
            "k_init nearer the answer"
        )
    if reduced_chi2 > MISFIT:
        source = "as given" if sigma_given else "estimated from neighbouring samples"
        notes.append(
            f"fit_cycles: the fitted cycles miss the records by more than their noise "
            f"(chi2/dof = {reduced_chi2:.3g}, sigma {source}): the model (its grid of tau, "
            "the zone, the history) does not describe them to that precision, and the "
            "bands hold the noise, not that error; compare fit.cycles with the records, "
            "or give sigma_force/sigma_radius for the error you accept"
        )
    return tuple(notes)


# the start's scan: w below the elastic pull-off's (viscous losses raise the pull-off
# force above 3πwR/2, by a factor that grows with the rate) and k across its range
START_W_FACTORS = (1.0, 0.5, 0.25, 0.125)
START_K = (0.02, 0.1, 0.3)


def _start(problem, w_init, k_init, M, R):
    """θ to start from: the given w and k, else the best χ² over `START_W_FACTORS` of
    the most tensile recorded force's elastic w, ``−2F/(3πR)``, and `START_K` (one
    simulation of the cycles each)."""
    forces = [c.force for c in problem.cycles if c.force is not None]
    tensile = min((float(np.min(f)) for f in forces), default=0.0)
    elastic = -2.0 * tensile / (3.0 * math.pi * R) if tensile < 0 else 0.05
    ws = [w_init] if w_init is not None else [elastic * f for f in START_W_FACTORS]
    ks = [k_init] if k_init is not None else list(START_K)
    best, best_chi2 = None, math.inf
    for w in ws:
        for k in ks:
            theta = inv.theta_from(float(w), float(k), M, False)
            try:
                results = problem.simulate(theta)
                r, _, _ = problem.residuals(theta, results, False, problem.guard(results))
            except (RuntimeError, ValueError):
                continue
            if float(r @ r) < best_chi2:
                best, best_chi2 = theta, float(r @ r)
    if best is None:
        raise ValueError(
            "fit_cycles: no start simulates the cycles (w from "
            f"{min(ws):.3g} to {max(ws):.3g} J/m^2); give w_init and k_init"
        )
    return best


def fit_cycles(
    cycles,
    *,
    R: float,
    eps_inf: float,
    E_inf: float,
    zone: str = "double-hertz",
    w_init: float | None = None,
    k_init: float | None = None,
    tau=None,
    modes_per_decade: float = CYCLE_MODES_PER_DECADE,
    lam="auto",
    lam_grid=CYCLE_LAM_GRID,
    ridge: float = 1e-6,
    max_iter: int = 30,
    tolerance: float = 1.0,
    callback=None,
    workers: int | None = None,
) -> CycleFit:
    """Fit w and a retardation spectrum to measured JKR cycles.

    Parameters
    ----------
    cycles
        One `CycleData` or a sequence of them (cycles of different rates and holds
        are fitted jointly).
    R, eps_inf, E_inf
        Sphere radius (m), cohesive-zone size at the relaxed modulus (m) and the
        reduced relaxed modulus E∞* (Pa): given, held fixed.
    zone
        The cohesive zone (as `jkr_cycle`).
    w_init, k_init
        Start of w and k (default: the best of a few, `_start`: w below the most
        tensile recorded force's elastic ``−2F/(3πR)``, k from 0.02 to 0.3).
    tau, modes_per_decade
        The grid of retardation times, or its density over the default window
        (`WINDOW_MARGIN` decades below the shortest sample spacing and above the
        longest record).
    lam, lam_grid, ridge
        ``"auto"`` (Laplace evidence over ``lam_grid``, descending with warm starts) or
        a fixed λ; the ridge as `fit`'s.
    max_iter, tolerance
        Levenberg–Marquardt steps per λ, and the Newton decrement ``gᵀH⁻¹g`` (the
        objective's predicted decrease, in χ² units) below which a minimisation has
        converged: at 1, the minimum lies within one standard deviation along every
        direction.  The simulated samples repeat to the fast branches' tolerance
        (`jkr_cycle`'s ``fast_tolerance``, 1e-4 in G), which resolves χ² to about
        0.01–1 on precise records: a far smaller tolerance cannot be met.  A
        minimisation also stops (not converged) after `STALL_STEPS` steps in a row
        that each gain less than ``STALL × tolerance``.
    callback
        Called as ``callback(lam, step, objective, decrement)`` before each step, to
        report progress.
    workers
        How many cycles are simulated (and replayed for the Jacobian) at once, in
        threads; default one per cycle up to the CPU count, 1 one after another.  The
        result does not depend on it.

    Returns
    -------
    CycleFit
    """
    if isinstance(cycles, CycleData):
        cycles = [cycles]
    cycles = list(cycles)
    if not cycles or not all(isinstance(c, CycleData) for c in cycles):
        raise ValueError(f"fit_cycles needs CycleData records, got {show(cycles)}")
    for name, value in (("R", R), ("eps_inf", eps_inf), ("E_inf", E_inf)):
        check_positive(name, value)
    if w_init is not None:
        check_positive("w_init", w_init)
    if k_init is not None and not 0.0 < k_init < 1.0:
        raise ValueError(f"k_init must lie in (0, 1), got {show(k_init)}")
    if tau is None:
        shortest = min(float(np.min(np.diff(c.time))) for c in cycles)
        longest = max(c.duration for c in cycles)
        lo, hi = math.log10(shortest) - WINDOW_MARGIN, math.log10(longest) + WINDOW_MARGIN
        tau = np.logspace(lo, hi, max(3, math.ceil((hi - lo) * modes_per_decade) + 1))
    tau = np.asarray(tau, np.float64)
    check_positive("tau", tau)
    M = tau.size
    setting = SpectrumSetting(
        jnp.asarray(np.log(tau)), jnp.asarray(float(E_inf)), jnp.asarray(float(ridge))
    )
    if workers is None:
        workers = min(len(cycles), os.cpu_count() or 1)
    elif isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be a positive integer, got {show(workers)}")
    problem = _Cycles(cycles, float(R), float(eps_inf), zone, setting, workers)
    rule, lams = inv.rule_and_lams(lam, lam_grid, True)
    if rule == "gcv":
        raise ValueError("fit_cycles chooses lam by the evidence ('auto') or takes a number")
    theta = _start(problem, w_init, k_init, M, R)
    P = theta.size
    eig = inv.smoothness_eigenvalues(M, P, _CFG)
    scan, best = {"lam": [], "chi2": [], "log_evidence": []}, None
    iterations, changes, minima = 0, 0, []
    for lam_value in lams:
        Q = _prior(float(lam_value), setting, P)
        m = _minimise(problem, theta, float(lam_value), Q, max_iter, tolerance, callback)
        theta = m.theta  # the next λ's warm start
        iterations, changes = iterations + m.steps, changes + m.changes
        chi2 = float(m.r @ m.r)
        log_ev = -0.5 * (chi2 + theta @ Q @ theta)
        log_ev += 0.5 * float(np.sum(np.log(lam_value * eig + ridge)))
        log_ev -= 0.5 * float(np.linalg.slogdet(m.H)[1])
        scan["lam"].append(float(lam_value))
        scan["chi2"].append(chi2)
        scan["log_evidence"].append(log_ev)
        minima.append((float(lam_value), m.gauss_newton))
        if rule == "fixed" and lam_value != lams[-1]:
            continue
        if best is None or rule == "fixed" or log_ev > best[0]:
            best = (log_ev, float(lam_value), Q, m)
        elif lam_value <= best[1] * _UNDER:
            break  # past the evidence's peak, at the undersmoothed λ
    _, lam_chosen, Q, chosen = best
    theta, r, n, H = chosen.theta, chosen.r, chosen.n, chosen.H
    # the bands' smoothing bias: the Gauss–Newton point of the minimum at the first
    # λ ≤ λ/UNDERSMOOTH scanned (the last, where the grid ends before; none with λ
    # fixed), as `fit`'s.  Not the minimisation's end point: at tolerance 1 it often
    # stops at its warm start, b = 0, and the ψ bands undercover (docs/theory.md §14)
    under = [th for lam_value, th in minima if lam_value <= lam_chosen * _UNDER]
    theta_under = None if rule == "fixed" else (under[0] if under else minima[-1][1])
    covariance = np.linalg.inv(H)
    covariance = 0.5 * (covariance + covariance.T)
    with x64():
        model = problem.model(jnp.asarray(theta))

        def log_k_of(th):
            return inv.spectrum(jnp.asarray(th), setting, _CFG)[2]

        grad_log_k = np.asarray(jax.grad(log_k_of)(jnp.asarray(theta)))
        # the standard deviations carry the smoothing bias in quadrature, as the bands
        # (and as `fit`'s): in ln w and in ln k
        bias_w = bias_k = 0.0
        if theta_under is not None:
            bias_w = float(theta_under[0] - theta[0])
            bias_k = float(log_k_of(theta_under) - log_k_of(theta))
    w = math.exp(float(theta[0]))
    k = float(model.k)
    dof = float(np.trace(np.linalg.solve(H, H - Q)))
    reduced_chi2 = float(r @ r) / max(n - dof, 1.0)
    notes = _fit_warnings(chosen, tolerance, lam_chosen, reduced_chi2, problem.sigma_given)
    for note in notes:
        warnings.warn(note, RuntimeWarning, stacklevel=2)
    return CycleFit(
        model=model,
        w=w,
        w_sd=w * math.sqrt(max(float(covariance[0, 0]), 0.0) + bias_w**2),
        k=k,
        k_sd=k * math.sqrt(max(float(grad_log_k @ covariance @ grad_log_k), 0.0) + bias_k**2),
        theta=np.asarray(theta),
        covariance=covariance,
        tau=tau,
        theta_under=None if theta_under is None else np.asarray(theta_under),
        lam=lam_chosen,
        scan={key: np.asarray(v) for key, v in scan.items()},
        chi2=float(r @ r),
        n_points=n,
        reduced_chi2=reduced_chi2,
        sigma=tuple(
            {name: float(np.median(s)) for name, s in sigma.items()} for sigma in problem.sigma
        ),
        cycles=tuple(chosen.results),
        iterations=iterations,
        converged=chosen.converged,
        decrement=chosen.decrement,
        sequence_changes=changes,
        R=float(R),
        eps_inf=float(eps_inf),
        zone=zone,
        warnings=notes,
        _setting=setting,
    )
