"""The fit's bands: the smoothing-bias term, simultaneous bands, and coverage of the truth.

The coverage test repeats a seeded experiment the plain Laplace band fails (a material
whose fastest modes lie outside the probed window: the smoothness prior biases the
curve near the window's fast end) and checks that the default band holds the truth at
about its nominal rate.  ``benchmarks/uncertainty.py`` is the full study.
"""

import os
import statistics
import sys
import warnings

import jax.numpy as jnp
import numpy as np
import pytest

import jkr_jax as jj
from jkr_jax import _inverse as inv

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks"))
import uncertainty  # noqa: E402  (the study's data and bands; its smoke test is below)

V, EPS_INF, NOISE = uncertainty.V, uncertainty.EPS_INF, uncertainty.NOISE
TRUTH = uncertainty.TRUTHS["no-fast-plateau"]()


@pytest.fixture(scope="module")
def clean():
    return uncertainty.clean_data(TRUTH)


def _fit_noisy(clean, rng, **kw):
    V_all, G0, contact = clean
    G = G0 * (1.0 + NOISE * rng.standard_normal(G0.size))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", jj.IdentifiabilityWarning)  # k is not fixed here
        return jj.fit(V_all, G, contact, sigma=NOISE * G0, eps_inf=EPS_INF, **kw)


def _plain_band(result, t):
    """The Laplace band at the chosen λ alone (no bias term)."""
    return uncertainty.band_of(result, t, "laplace")


def test_sup_multiplier_matches_independent_and_identical_points():
    from statistics import NormalDist

    T, level = 20, 0.95
    c = inv.sup_multiplier(np.eye(T), np.eye(T), level)
    exact = NormalDist().inv_cdf(0.5 * (1.0 + level ** (1.0 / T)))  # max of T independent |N|
    assert c == pytest.approx(exact, rel=0.03)
    assert c == inv.sup_multiplier(np.eye(T), np.eye(T), level)  # seeded: the same band
    one = inv.sup_multiplier(np.ones((T, 1)), np.eye(1), level)  # one curve moving as one
    assert one == pytest.approx(NormalDist().inv_cdf(0.975), rel=0.03)
    assert one >= NormalDist().inv_cdf(0.975)  # never narrower than the pointwise band
    # points the parameters do not move (ψ = 1 beyond every mode) are left out
    jac = np.vstack([np.eye(T), np.zeros((5, T))])
    assert inv.sup_multiplier(jac, np.eye(T), level) == pytest.approx(c)


def test_bands_carry_the_smoothing_bias_and_simultaneous_bands_contain_pointwise(clean):
    result = _fit_noisy(clean, np.random.default_rng(0))
    assert result.lam_under <= result.lam / inv.UNDERSMOOTH * (1 + 1e-9)
    t = np.logspace(*np.log10(result.dwell_window), 40)
    band, plain = result.creep(t), _plain_band(result, t)
    assert np.all(band.lower <= plain.lower * (1 + 1e-12))
    assert np.all(band.upper >= plain.upper * (1 - 1e-12))
    assert np.all(band.upper <= 1.0)
    # the bias term matters here: somewhere the band is much wider than the plain one
    assert np.max(np.log(band.upper / band.lower) / np.log(plain.upper / plain.lower)) > 1.5
    sim = result.creep(t, simultaneous=True)
    assert np.all(sim.lower <= band.lower) and np.all(sim.upper >= band.upper)
    assert np.all(sim.value == band.value)
    g, g_sim = result.g_eff(V, "receding"), result.g_eff(V, "receding", simultaneous=True)
    assert np.all(g_sim.lower < g.lower) and np.all(g_sim.upper > g.upper)
    # a fixed λ has no scan to compare: its band is the plain Laplace one
    fixed = _fit_noisy(clean, np.random.default_rng(0), lam=result.lam)
    assert fixed.lam_under == fixed.lam
    np.testing.assert_allclose(fixed.creep(t).lower, _plain_band(fixed, t).lower, rtol=1e-12)


@pytest.mark.slow
def test_bands_cover_the_truth_in_repeated_experiments(clean):
    """20 seeded realisations: the default 95 % band covers the truth at 85-98 % of the
    window's times on average, where the plain Laplace band of the same fits does not."""
    rng = np.random.default_rng(2026)
    default, plain = [], []
    for _ in range(20):
        result = _fit_noisy(clean, rng)
        t = np.logspace(*np.log10(result.dwell_window), 60)
        psi = np.asarray(TRUTH.normalised(jnp.asarray(t)))
        for band, out in ((result.creep(t), default), (_plain_band(result, t), plain)):
            out.append(np.mean((band.lower <= psi) & (psi <= band.upper)))
    assert 0.85 <= statistics.mean(default) <= 0.98
    assert statistics.mean(plain) < statistics.mean(default) - 0.05


@pytest.mark.slow
def test_coverage_benchmark_runs_and_writes_its_table(tmp_path):
    import csv

    argv = ["--only", "log-normal", "--realisations", "2", "--alternatives"]
    uncertainty.main(argv + ["--out", str(tmp_path)])
    with open(tmp_path / "uncertainty.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert [r["band"] for r in rows] == ["laplace", "bias-aware", "mse", "rbc"]
    assert [r["section"] for r in rows] == ["coverage"] * 2 + ["alternatives"] * 2
    for r in rows:  # a mean over 2 realisations of the fraction of 60 times covered
        covered = float(r["pointwise"]) * 2 * 60
        assert covered == pytest.approx(round(covered), abs=1e-9) and 0 <= covered <= 120
    width = {r["band"]: float(r["width"]) for r in rows}
    point = {r["band"]: float(r["pointwise"]) for r in rows}
    assert point["bias-aware"] >= point["laplace"]  # it contains the Laplace band
    assert width["bias-aware"] >= width["laplace"]  # the bias term only widens
    # the sandwich H⁻¹JᵀJH⁻¹ is below the Laplace H⁻¹ (JᵀJ ≤ JᵀJ + Q): with the same b²
    # the mse band is the narrower one
    assert width["mse"] < width["bias-aware"]
    assert (tmp_path / "uncertainty.md").read_text().startswith("# Coverage of the fit's bands")


def _scaled(band, factor):
    """The band with its log half-widths times ``factor`` (about the same centre)."""
    return band.value * (band.lower / band.value) ** factor, band.value * (
        band.upper / band.value
    ) ** factor


@pytest.mark.slow
def test_bands_are_calibrated_from_both_sides():
    """A truth the bands resolve (3 modes; ``benchmarks/uncertainty.py``: 0.941 over 50
    realisations): over 20 seeded realisations the default 95 % band covers the truth
    at 0.90-0.98 of the window's times (measured 0.945), the same band 1.5× wider
    over-covers (0.996) and 1.5× narrower under-covers (0.675), so a band mis-sized by
    half fails; and the bias term widens the plain Laplace band by 8.7 % on average
    (at most 25 %), not by a factor."""
    truth = uncertainty.TRUTHS["3-mode"]()
    V_all, G0, contact = uncertainty.clean_data(truth)
    rng = np.random.default_rng(2026)
    cover = {1 / 1.5: [], 1.0: [], 1.5: []}
    widening = []
    for _ in range(20):
        G = G0 * (1.0 + NOISE * rng.standard_normal(G0.size))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", jj.IdentifiabilityWarning)
            result = jj.fit(V_all, G, contact, sigma=NOISE * G0, eps_inf=EPS_INF)
        t = np.logspace(*np.log10(result.dwell_window), 60)
        psi = np.asarray(truth.normalised(jnp.asarray(t)))
        band, plain = result.creep(t), _plain_band(result, t)
        for factor, out in cover.items():
            lower, upper = _scaled(band, factor)
            out.append(np.mean((lower <= psi) & (psi <= upper)))
        widening.append(
            np.mean(np.log(band.upper / band.lower) / np.log(plain.upper / plain.lower))
        )
    mean = {factor: statistics.mean(v) for factor, v in cover.items()}
    assert 0.90 <= mean[1.0] <= 0.98, mean
    assert mean[1.5] > 0.98 and mean[1 / 1.5] < 0.90, mean
    assert min(widening) >= 1 - 1e-9 and 1.02 < statistics.mean(widening) < 1.25, widening
