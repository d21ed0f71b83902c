"""The posterior sampler (`jkr_jax._inverse._sample`): exactness on a Gaussian toy, diagnostics
that fire on a multimodal target, reproducibility; and `fit(..., uncertainty="sample")`.
"""

import dataclasses
import os
import sys
import time

import jax.numpy as jnp
import numpy as np
import pytest

import jkr_jax as jj
from jkr_jax import _inverse as inv
from jkr_jax._inverse import _sample
from jkr_jax._runtime._arrays import x64

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks"))

# A linear toy problem: y = A x + noise (sd S), prior x ~ N(0, I).  Its posterior is
# Gaussian with covariance (AᵀA/S² + I)⁻¹ and mean Σ Aᵀy/S².
A = np.array([[1.0, 0.5, 0.0], [0.3, 1.0, 0.8], [0.0, -0.4, 1.0], [1.0, 1.0, 1.0]])
Y = np.array([0.7, -0.2, 1.1, 0.4])
S = 0.5
COV = np.linalg.inv(A.T @ A / S**2 + np.eye(3))
MEAN = COV @ A.T @ Y / S**2
TOY = _sample.Sampling(chains=4, warmup=300, draws=500, seed=3)


def linear_gaussian(x, A, y, s):
    r = (A @ x - y) / s
    return -0.5 * (r @ r) - 0.5 * (x @ x)


def bimodal(x, centre):
    """Two unit Gaussians at ±centre: 8 sd apart, no chain crosses."""
    return jnp.logaddexp(-0.5 * jnp.sum((x - centre) ** 2), -0.5 * jnp.sum((x + centre) ** 2))


def _toy(sampling=TOY, init=None):
    init = jnp.zeros((sampling.chains, 3)) if init is None else init
    args = tuple(jnp.asarray(a) for a in (A, Y, S))
    return _sample.run_nuts(linear_gaussian, init, sampling, args)


@pytest.fixture(scope="module")
def toy():
    return _toy()


def test_gaussian_toy_mean_and_covariance_within_monte_carlo_error(toy):
    draws, divergent, step, accept, leapfrog = toy
    rhat, ess = _sample.diagnostics(draws)
    assert np.all(rhat < 1.01) and np.all(ess > 500)
    flat = np.asarray(draws).reshape(-1, 3)
    sd = np.sqrt(np.diag(COV))
    # the mean is off by sd/sqrt(ESS) in each coordinate; 4 of those is a 1-in-16000 miss
    np.testing.assert_array_less(np.abs(flat.mean(0) - MEAN), 4.0 * sd / np.sqrt(ess))
    # Var of a sample covariance: (Σ_ii Σ_jj + Σ_ij²)/n, n the effective draws
    cov = np.cov(flat, rowvar=False)
    tol = 4.0 * np.sqrt((np.outer(sd**2, sd**2) + COV**2) / ess.min())
    np.testing.assert_array_less(np.abs(cov - COV), tol)
    assert not np.any(np.asarray(divergent))
    named = {f"x{i}": (r, e) for i, (r, e) in enumerate(zip(rhat.tolist(), ess.tolist()))}
    assert _sample.convergence_warnings(*_split(named), 0) == ()


def test_the_toy_check_fails_for_a_wrong_posterior(toy):
    """The tolerances above are tight enough to see a 10 % error in the scale."""
    flat = np.asarray(toy[0]).reshape(-1, 3)
    wrong = 1.1 * (flat - MEAN) + MEAN
    ess = _sample.diagnostics(toy[0])[1]
    sd = np.sqrt(np.diag(COV))
    tol = 4.0 * np.sqrt((np.outer(sd**2, sd**2) + COV**2) / ess.min())
    assert np.any(np.abs(np.cov(wrong, rowvar=False) - COV) > tol)


def test_diagnostics_fire_on_a_multimodal_target():
    sampling = _sample.Sampling(chains=4, warmup=100, draws=200, seed=0)
    centre = jnp.full(2, 4.0)
    init = jnp.asarray([[4.0, 4.0], [-4.0, -4.0], [4.0, 4.0], [-4.0, -4.0]])
    draws = _sample.run_nuts(bimodal, init, sampling, (centre,))[0]
    rhat, ess = _sample.diagnostics(draws)
    assert rhat.max() > 2.0  # chains stuck in different modes
    notes = _sample.convergence_warnings({"x": rhat.max()}, {"x": ess.min()}, 0)
    assert len(notes) == 1 and "R-hat" in notes[0]
    # each chain on its own is fine: the diagnostic sees the disagreement, not bad mixing
    assert np.all(_sample.diagnostics(draws[:1])[0] < 1.05)


def shifted_gaussian(x, mean):
    return -0.5 * jnp.sum((x - mean) ** 2)


def test_chains_with_their_own_targets_and_diagnostics_per_node():
    """``per_chain`` gives each chain its own target (the fit's chains sit at different
    λ); R̂ is then taken within the chains of one node, the ESS of the mixture of the
    nodes is stratified."""
    sampling = _sample.Sampling(chains=4, warmup=100, draws=300, seed=2)
    means = jnp.asarray([[-5.0, 0.0], [-5.0, 0.0], [5.0, 1.0], [5.0, 1.0]])
    draws = np.asarray(
        _sample.run_nuts(shifted_gaussian, jnp.zeros((4, 2)), sampling, (), (means,))[0]
    )
    np.testing.assert_allclose(draws.mean(axis=1), means, atol=0.35)  # 300 draws, sd 1
    assert _sample.diagnostics(draws)[0].max() > 2.0  # pooled, the two targets disagree
    node_of = np.array([0, 0, 1, 1])
    rhat, ess = _sample.node_diagnostics(draws, node_of)
    assert rhat.max() < 1.05
    per_node = [_sample.diagnostics(draws[node_of == j])[1] for j in (0, 1)]
    np.testing.assert_allclose(ess, 4.0 / (1.0 / per_node[0] + 1.0 / per_node[1]))


def test_coordinate_diagnostics_skip_held_coordinates_and_do_not_pool_nodes():
    """The chains' ξ: R̂ within a node over its sampled coordinates only (a held one
    moves nothing, whatever its ξ does), the stratified ESS of each node's slowest
    coordinate; a node with every direction held adds nothing."""
    rng = np.random.default_rng(4)
    xs = rng.standard_normal((6, 40, 3))
    xs[0, :, 2] += 50.0  # node 0's third coordinate disagrees between its chains ...
    sampled = np.ones((6, 3), bool)
    sampled[:2, 2] = False  # ... but it is held there
    sampled[4:] = False  # node 2 holds everything
    node_of = np.array([0, 0, 1, 1, 2, 2])
    rhat, ess = _sample.coordinate_diagnostics(xs, node_of, sampled)
    per_node = [_sample.diagnostics(xs[:2, :, :2]), _sample.diagnostics(xs[2:4])]
    assert rhat.tolist() == [max(r.max() for r, _ in per_node)] and rhat[0] < 1.2
    slowest = np.array([e.min() for _, e in per_node])
    np.testing.assert_allclose(ess, [1.0 / np.sum(1.0 / (9.0 * slowest))])  # N = 3 nodes
    sampled[0, 2] = sampled[1, 2] = True
    assert _sample.coordinate_diagnostics(xs, node_of, sampled)[0][0] > 2.0
    none = _sample.coordinate_diagnostics(xs, node_of, np.zeros((6, 3), bool))
    assert none[0].size == 0 and none[1].size == 0


def test_chain_nodes_pair_chains_and_keep_nodes_equal_in_the_mixture():
    np.testing.assert_array_equal(_sample.chain_nodes(8, True), [0, 0, 1, 1, 2, 2, 3, 3])
    np.testing.assert_array_equal(_sample.chain_nodes(5, True), [0, 0, 1, 1, 1])
    np.testing.assert_array_equal(_sample.chain_nodes(2, True), [0, 0])
    np.testing.assert_array_equal(_sample.chain_nodes(4, False), [0, 0, 0, 0])


def test_lam_nodes_are_the_mid_quantiles_of_the_marginal():
    """On a Gaussian log marginal the nodes are Φ⁻¹((j + ½)/n); shifted and scaled
    with it; a single node at a one-point grid."""
    from scipy.stats import norm

    x = np.linspace(-9.0, 9.0, 721)
    for n in (1, 2, 4, 7):
        exact = norm.ppf((np.arange(n) + 0.5) / n)
        np.testing.assert_allclose(_sample.lam_nodes(x, -0.5 * x**2, n), exact, atol=2e-3)
        shifted = _sample.lam_nodes(3 + 2 * x, -0.5 * x**2 + 40.0, n)
        np.testing.assert_allclose(shifted, 3 + 2 * exact, atol=4e-3)
    assert _sample.lam_nodes(np.array([1.5]), np.array([0.0]), 3).tolist() == [1.5] * 3


def test_same_seed_same_draws_other_seed_other_draws():
    small = _sample.Sampling(chains=2, warmup=50, draws=30, seed=7)
    a, b = _toy(small)[0], _toy(small)[0]
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    c = _toy(_sample.Sampling(chains=2, warmup=50, draws=30, seed=8))[0]
    assert not np.allclose(np.asarray(a), np.asarray(c))


def _split(named):
    """``({name: R̂}, {name: ESS})`` of ``{name: (R̂, ESS)}``."""
    return {n: r for n, (r, _) in named.items()}, {n: e for n, (_, e) in named.items()}


def test_divergences_are_reported():
    assert "divergent" in _sample.convergence_warnings({"ln w": 1.0}, {"ln w": 1e4}, 3)[0]


def test_the_warning_names_what_mixes_slowly_and_what_is_fine():
    named = {"sampled directions": (1.1, 277.0), "ln w": (1.004, 2344.0), "ln k": (1.0, 90.0)}
    (note,) = _sample.convergence_warnings(*_split(named), 0)
    slow, fine = note.split("; fine: ")
    assert "sampled directions (R-hat 1.1, 277 effective draws)" in slow
    assert "ln k (R-hat 1, 90 effective draws)" in slow  # its ESS alone fails
    assert fine.startswith("ln w (R-hat 1, 2344 effective draws)")
    assert "ln w" not in slow
    assert _sample.convergence_warnings(*_split({"ln w": (1.01, 400.0)}), 0) == ()
    assert "fine" not in _sample.convergence_warnings(*_split({"ln w": (1.02, 400.0)}), 0)[0]


@pytest.mark.parametrize(
    "bad",
    [
        {"chains": 1},
        {"warmup": 5},
        {"draws": 2.5},
        {"seed": "one"},
        {"target_acceptance": 1.0},
        {"max_tree_depth": 0},
    ],
)
def test_bad_settings_are_named(bad):
    name = next(iter(bad))
    with pytest.raises(ValueError, match=name):
        _sample.Sampling(**bad)


def test_unknown_uncertainty_is_named():
    with pytest.raises(ValueError, match="'bootstrap'"):
        jj.fit([1e-3, 1e-2], [1.0, 2.0], "receding", eps_inf=1e-9, uncertainty="bootstrap")


def _three_element_data():
    """``(V, G, contact, fit keywords)``: the three-element material of
    ``benchmarks/uncertainty.py`` (its 60 points), one noisy realisation."""
    from uncertainty import EPS_INF, NOISE, TRUTHS, clean_data

    V, G0, contact = clean_data(TRUTHS["three-element"]())
    G = G0 * (1.0 + NOISE * np.random.default_rng(0).standard_normal(G0.size))
    return V, G, contact, dict(sigma=NOISE * G0, eps_inf=EPS_INF)


@pytest.fixture(scope="module")
def sampled_fit():
    """A fit of `_three_element_data` (the benchmark's mode grid) with a short NUTS run
    on top: the settings of ``benchmarks/sampling.py --quick``, whose test below then
    reuses these compiled programs (the fit's solve and the sampler's)."""
    import warnings

    from sampling import QUICK

    V, G, contact, kw = _three_element_data()
    sampling = dataclasses.replace(QUICK, seed=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        plain = jj.fit(V, G, contact, **kw)
        sampled = jj.fit(V, G, contact, uncertainty=sampling, **kw)
    return plain, sampled


def _log_psi(fit, thetas, t):
    return np.asarray(
        inv.log_psi_draws(jnp.asarray(thetas), fit._problem, fit._cfg, jnp.asarray(t))
    )


def _log_psi_jacobian(fit, theta, t):
    return np.asarray(inv.log_psi_and_jacobian(jnp.asarray(theta), fit._problem, fit._cfg, t)[1])


@pytest.mark.slow
def test_fit_with_sampling_exposes_draws_and_takes_bands_from_them(sampled_fit):
    plain, sampled = sampled_fit
    post = sampled.samples
    assert plain.samples is None and isinstance(post, jj.Posterior)
    P, n = sampled.theta.size, sampled.samples.settings.draws
    assert post.theta.shape == (5, n, P) and post.lam.shape == (5, n)
    np.testing.assert_array_equal(sampled.theta, plain.theta)  # the fit itself is unchanged
    # two λ nodes within the scanned range the evidence supports: chains 0, 1 at the
    # first, 2-4 at the second; each chain at one λ
    assert post.node_of.tolist() == [0, 0, 1, 1, 1]
    low, high = post.lam_nodes
    assert np.min(plain.scan["lam"]) <= low < high <= np.max(plain.scan["lam"])
    at_node = np.where(post.node_of == 0, low, high)
    np.testing.assert_array_equal(post.lam, np.repeat(at_node[:, None], n, axis=1))
    # in the mixture each node weighs the same: the three chains give 2/3 of theirs each
    assert n == 12 and post.flat_theta.shape == (2 * 12 + 3 * 8, P)
    # the draws' spread, with the smoothing bias (the change to the undersmoothed fit)
    # in quadrature as in the Laplace band
    under = sampled._theta_under
    assert not np.array_equal(under, sampled.theta)  # λ was chosen: there is a bias
    bias_w = sampled.w * (under[0] - sampled.theta[0])
    assert sampled.w_sd == pytest.approx(np.hypot(np.std(post.flat(post.w)), bias_w))
    assert sampled.k_sd >= np.std(post.flat(post.k))
    t = np.geomspace(*sampled.dwell_window, 9)
    band = sampled.creep(t)
    # each draw of ln ψ: at the chain's θ, plus the held directions' Laplace part
    # linearised at the chain's centre θ̂(λ) (the chains of a node share it)
    held = np.stack([post.held[c] @ _log_psi_jacobian(sampled, post.centre[c], t).T
                     for c in range(post.node_of.size)])  # fmt: skip
    assert np.all(np.std(held, axis=1) > 0)  # every chain holds directions
    assert post.n_held.shape == (5,) and np.all(post.n_held > 0)
    np.testing.assert_array_equal(post.centre[0], post.centre[1])  # one node
    log_draws = _log_psi(sampled, post.flat_theta, t) + post.flat(held)
    log_psi = lambda th: _log_psi(sampled, th, t)  # noqa: E731
    bias = 1.959963984540054 * (log_psi(under[None])[0] - log_psi(sampled.theta[None])[0])
    m = np.median(log_draws, axis=0)
    lower, upper = np.quantile(log_draws, [0.025, 0.975], axis=0)
    widened = np.hypot(m - lower, bias) - (m - lower)
    lower, upper = m - np.hypot(m - lower, bias), m + np.hypot(upper - m, bias)
    np.testing.assert_allclose(band.lower, np.exp(lower), rtol=1e-9)
    np.testing.assert_allclose(band.upper, np.minimum(np.exp(upper), 1.0), rtol=1e-9)
    assert np.max(widened) > 1e-5  # the bias widens it somewhere, far beyond the rtol
    np.testing.assert_allclose(band.value, plain.creep(t).value)  # the fit's curve
    wide = sampled.creep(t, simultaneous=True)
    assert np.all(wide.lower <= band.lower + 1e-12) and np.all(wide.upper >= band.upper - 1e-12)
    g = sampled.g_eff(np.geomspace(1e-9, 1e-3, 5), "growing")
    assert np.all(g.lower < g.value) and np.all(g.value < g.upper)


@pytest.mark.slow
def test_the_held_directions_carry_the_laplace_spread(sampled_fit):
    """With every direction held (a tiny ``subspace_sd``) and λ fixed, each draw is the
    fit's θ̂ plus an exact draw of its Laplace posterior: the draws' spread of ln ψ
    and ln w is the Laplace band's, to Monte Carlo error.  (Before the held
    directions were put back, they gave no spread at all: a band of zero width.)
    Ten seeds of the quick sampler, whose compiled program the fixture made."""
    import warnings

    from sampling import QUICK

    V, G, contact, kw = _three_element_data()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fixed = jj.fit(V, G, contact, lam=float(sampled_fit[0].lam), **kw)
    t = np.geomspace(*fixed.dwell_window, 7)
    jac = _log_psi_jacobian(fixed, fixed.theta, t)
    laplace_sd = np.sqrt(np.einsum("ij,jk,ik->i", jac, fixed.covariance, jac))
    draws, log_w, odds = [], [], []
    for seed in range(10):
        sampling = dataclasses.replace(QUICK, seed=seed, subspace_sd=1e-9)
        post = _sample.sample_posterior(fixed._solution, fixed._problem, fixed._cfg, sampling)
        assert np.all(post.n_held == fixed.theta.size)  # nothing sampled
        np.testing.assert_allclose(
            post.flat_theta, np.broadcast_to(fixed.theta, post.flat_theta.shape)
        )
        curve = inv.posterior_curve(
            post,
            lambda ths: _log_psi(fixed, ths, t),
            lambda th: _log_psi_jacobian(fixed, th, t),
        )
        draws.append(curve)
        log_w.append(np.log(post.flat(post.w)))
        k = post.flat(post.k)
        assert np.all((0 < k) & (k < 1))
        odds.append(np.log(1.0 / k - 1.0))
    draws, log_w, odds = np.concatenate(draws), np.concatenate(log_w), np.concatenate(odds)
    assert draws.shape == (600, t.size)
    # sd of a sample sd of 600 Gaussian draws: 2.9 %; the cut at 12 % is 4 of those
    np.testing.assert_allclose(np.std(draws, axis=0), laplace_sd, rtol=0.12)
    np.testing.assert_allclose(np.std(log_w), np.sqrt(fixed.covariance[0, 0]), rtol=0.12)
    # k's spread is linearised in its log-odds ln(1/k - 1) (`_inverse.log_odds`)
    import jax

    with x64():
        slope = np.asarray(
            jax.grad(jj._inverse.log_odds)(jnp.asarray(fixed.theta), fixed._problem, fixed._cfg)
        )
    np.testing.assert_allclose(np.std(odds), np.sqrt(slope @ fixed.covariance @ slope), rtol=0.12)
    np.testing.assert_allclose(np.mean(draws, axis=0), _log_psi(fixed, fixed.theta[None], t)[0],
                               atol=4 * laplace_sd.max() / np.sqrt(600))  # fmt: skip


def test_k_stays_between_0_and_1_where_the_data_do_not_fix_it(sampled_fit):
    """The benchmark's fourth truth (modes faster than every dwell time: k free): the
    fit puts weight into modes beyond the data, and the held directions (hundreds in
    z) move them.  Linearised in ln k they gave k > 1 in 45 % of the draws and an
    infinite ``k_sd``; in k's log-odds every draw keeps 0 <= k <= 1 (to rounding) and
    ``k_sd`` says that k is anywhere in between."""
    import warnings

    from sampling import QUICK
    from uncertainty import EPS_INF, NOISE, TRUTHS, clean_data

    truth = TRUTHS["no-fast-plateau"]()
    V, G0, contact = clean_data(truth)
    G = G0 * (1.0 + NOISE * np.random.default_rng(0).standard_normal(G0.size))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fit = jj.fit(V, G, contact, sigma=NOISE * G0, eps_inf=EPS_INF)
    assert not fit.identified["k"]
    post = _sample.sample_posterior(
        fit._solution, fit._problem, fit._cfg, dataclasses.replace(QUICK, subspace_sd=1e-9)
    )
    fit._attach(post)
    k = post.flat(post.k)
    assert np.all((0 <= k) & (k <= 1)) and np.ptp(np.log(np.maximum(k, 1e-300))) > 10
    assert 0.05 < fit.k_sd < 1.0 and np.isfinite(fit.k_sd)
    # the benchmark's interval, ln k ± 2 k_sd/k, holds the truth
    assert abs(np.log(float(truth.k) / fit.k)) < 2 * fit.k_sd / fit.k


@pytest.mark.slow
def test_the_lambda_marginal_is_the_scan_evidence_and_smooth_across_nodes(sampled_fit):
    """λ's Laplace marginal along the scan's path of minima equals the scan's evidence
    at every scanned λ (up to a constant), and its slope in ln λ does not jump at a
    node (the path is C¹): its quantiles then move smoothly with the data."""
    import jax

    fit = sampled_fit[0]
    sol, problem = fit._solution, fit._problem
    cfg = dataclasses.replace(fit._cfg, callback=None)
    with x64():
        lams = _sample.lam_range(np.asarray(problem.lams), sol.scan.log_evidence)
        target = _sample.target_of(problem, cfg, fit.theta.size)
        path = _sample.path_of(sol, problem, lams)
        nodes = np.asarray(path.log_lams)
        assert nodes.size >= 3

        # one compiled program for the values and slopes (eagerly, each call ran the
        # Hessian's forward model op by op: 28 s of a 30 s test)
        value_and_slope = jax.jit(
            jax.value_and_grad(lambda x: _sample.marginal(x, path, target, cfg))
        )
        values = np.array([float(value_and_slope(x)[0]) for x in nodes])
        ev = np.asarray(sol.scan.log_evidence)
        scanned = np.log(np.asarray(problem.lams))
        evidence = np.array([ev[np.argmin(abs(scanned - x))] for x in nodes])
        np.testing.assert_allclose(values - values[0], evidence - evidence[0], atol=0.05)
        for x in nodes[1:-1]:
            below, above = (float(value_and_slope(x + d)[1]) for d in (-1e-7, 1e-7))
            assert abs(above - below) < 1e-3 * max(1.0, abs(above))


def test_sampled_result_files_carry_the_diagnostics(sampled_fit, tmp_path):
    import json

    from jkr_jax import io

    saved = io.save_fit(sampled_fit[1], tmp_path / "r.json")
    post = json.loads((tmp_path / "r.json").read_text())["posterior"]
    assert post["chains"] == 5 and post["draws"] == 12 and post["seed"] == 1
    assert len(post["lam_nodes"]) == 2
    assert post == json.loads(json.dumps(saved["posterior"]))
    assert io.fit_to_dict(sampled_fit[0])["posterior"] is None


def test_command_line_takes_uncertainty_and_seed():
    from jkr_jax import cli

    args = cli.build_parser().parse_args(
        ["fit", "d.csv", "--out", "r.json", "--uncertainty", "sample", "--seed", "3"]
    )
    assert args.uncertainty == "sample" and args.seed == 3
    assert cli.build_parser().parse_args(["demo"]).uncertainty == "laplace"
    with pytest.raises(SystemExit):
        cli.build_parser().parse_args(["demo", "--uncertainty", "bootstrap"])


@pytest.mark.slow
def test_quick_sampling_benchmark_writes_cost_and_coverage(tmp_path):
    import sampling

    # one section at a time (each run once): the second keeps the first's rows
    start = time.perf_counter()
    rows = sampling.main(["--quick", "--out", str(tmp_path), "--sections", "cost"])
    wall = time.perf_counter() - start
    assert (tmp_path / "sampling.csv").exists() and (tmp_path / "sampling.md").exists()
    cost = [r for r in rows if r["section"] == "cost"]
    assert len(cost) == 1
    (c,) = cost
    assert 0 < c["sample_s"] < wall  # timed inside the run
    # the cost per 1 000 effective draws of the slower named coordinate, and the
    # smallest effective size over every coordinate is at most the named ones'
    slowest = min(c["ess_ln_w"], c["ess_ln_k"])
    assert c["s_per_1000"] == pytest.approx(1000.0 * c["sample_s"] / slowest, rel=1e-12)
    assert 0 < c["ess_min"] <= slowest
    rows = sampling.main(["--quick", "--out", str(tmp_path), "--sections", "coverage"])
    cover = {r["band"]: r for r in rows if r["section"] == "coverage"}
    assert set(cover) == {"bias-aware", "sample", "sample-plain"}
    # the same draws' band widened by the bias term covers at least as much
    assert cover["sample"]["pointwise"] >= cover["sample-plain"]["pointwise"]
    # the bias term only widens the draws' band
    assert cover["sample"]["width"] >= cover["sample-plain"]["width"]
    # --sections coverage kept the cost rows already in the results file
    text = (tmp_path / "sampling.md").read_text()
    assert "## cost" in text and "## coverage" in text
    # the README's Performance section shows both tables, one row per result
    import report

    readme = report.section(str(tmp_path))
    assert "Posterior sampling" in readme and "Coverage of the sampled 95 % bands" in readme
    table = [line for line in readme.splitlines() if line.startswith("| 3-mode | s")]
    assert len(table) == 2  # sample, sample-plain
