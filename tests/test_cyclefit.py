"""fit_cycles: w and the spectrum from raw JKR cycles through the differentiable replay;
history_from_record and noise_of, which read a raw record."""

import json
import re

import jax.numpy as jnp
import numpy as np
import pytest

import jkr_jax as jj
from jkr_jax import _cyclefit, cli, io

R, W, EPS_INF, E_INF = 2e-3, 0.04, 1e-6, 1e6
TRUTH = jj.Prony(c=jnp.asarray([0.2, 0.3, 0.3, 0.15]), tau=jnp.asarray([1e-2, 1e-1, 1.0, 10.0]),
                 E_inf=E_INF)  # fmt: skip
APPROACH = [0.0, 10.0, 15.0, 25.0], [-1e-6, 6e-6, 6e-6, -12e-6]


def _records(seed=0, slowness=(1.0, 10.0), n=300, end=-12e-6, noise=1e-2):
    """Cycles of TRUTH at two rates, force noise 1 % of its largest, radius 0.5 µm."""
    rng = np.random.default_rng(seed)
    records = []
    values = [*APPROACH[1][:3], end]
    for slow in slowness:
        times = [slow * t for t in APPROACH[0]]
        res = jj.jkr_cycle(TRUTH, times, values, R=R, w=W, eps_inf=EPS_INF, n_save=n)
        s_force, s_radius = noise * float(np.max(np.abs(res.force))), 0.5e-6
        force = res.force + s_force * rng.normal(size=n)
        radius = np.maximum(res.radius + s_radius * rng.normal(size=n) * (res.radius > 0), 0.0)
        records.append(jj.CycleData(res.time, force, radius, times=times, values=values,
                                    sigma_force=s_force, sigma_radius=s_radius))  # fmt: skip
    return records


# ------------------------------------------------------------------ reading a record
@pytest.mark.parametrize("n", [57, 400, 3001])
def test_history_from_record_finds_corners_between_samples(n):
    """Knots that fall between samples are found where the pieces' lines cross (a
    noiseless record: to rounding), not at the nearest sample."""
    knots = np.asarray([0.0, 3.3, 7.1, 12.0]), np.asarray([-1e-6, 5e-6, 5e-6, -9e-6])
    t = np.linspace(0.0, 12.0, n)
    times, values = jj.history_from_record(t, np.interp(t, *knots))
    np.testing.assert_allclose(times, knots[0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(values, knots[1], rtol=0, atol=1e-15)


def test_history_from_record_of_a_noisy_record():
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 25.0, 1000)
    delta = np.interp(t, *APPROACH) + 2e-9 * rng.normal(size=t.size)
    times, values = jj.history_from_record(t, delta)
    assert times.size == 4  # no knot for the noise
    np.testing.assert_allclose(times, APPROACH[0], atol=0.2 * (t[1] - t[0]))
    np.testing.assert_allclose(values, APPROACH[1], atol=5e-9)
    # a tolerance below the noise follows the noise: many knots
    assert jj.history_from_record(t, delta, tolerance=1e-9)[0].size > 20


def test_history_from_record_of_a_record_that_begins_in_contact():
    """from_contact: the first piece extended back to just below δ = 0, so that the
    simulation makes contact as the test did; a record that begins out of contact, or
    retracting, is left as it is."""
    t = np.linspace(2.0, 25.0, 800)  # the approach began at t = 0 from -1 µm
    delta = np.interp(t, *APPROACH)
    times, values = jj.history_from_record(t, delta, from_contact=True)
    assert values[0] < 0 < values[1] and times[0] < t[0] == times[1]
    slope = 7e-6 / 10.0  # the approach crosses δ = 0 at 10/7 s
    assert values[0] == pytest.approx(-1e-3 * np.ptp(delta))
    assert times[0] == pytest.approx(10.0 / 7.0 + values[0] / slope, rel=1e-9)
    np.testing.assert_array_equal(jj.history_from_record(t, delta)[0], times[1:])
    early = np.linspace(0.0, 25.0, 800)
    np.testing.assert_array_equal(
        jj.history_from_record(early, np.interp(early, *APPROACH), from_contact=True)[0],
        jj.history_from_record(early, np.interp(early, *APPROACH))[0],
    )


@pytest.mark.parametrize(
    ("time", "values", "match"),
    [
        ([0.0, 1.0, 2.0], [0.0, 1.0], "same length"),
        (
            [0.0, 2.0, 1.0],
            [0.0, 1.0, 2.0],
            r"history_from_record: time must be strictly increasing; time\[2\] = 1\.0",
        ),
        ([0.0, 1.0, 2.0], [0.0, np.nan, 2.0], r"values\[1\] = nan is not finite"),
    ],
)
def test_history_from_record_refuses_bad_records(time, values, match):
    with pytest.raises(ValueError, match=match):
        jj.history_from_record(time, values)


def test_noise_of_sees_the_noise_not_the_slope_or_the_jumps():
    rng = np.random.default_rng(0)
    t = np.linspace(0.0, 1.0, 2000)
    clean = 1e-3 * t + np.where(t > 0.6, -5e-4, 0.0)  # a ramp with a snap
    noisy = clean + 1e-6 * rng.normal(size=t.size)
    assert jj._cycle.noise_of(noisy) == pytest.approx(1e-6, rel=0.08)
    assert jj._cycle.noise_of(clean) < 1e-12


# ------------------------------------------------------------------ the fit's arguments
def test_a_fit_of_cycles_needs_cycle_records():
    with pytest.raises(ValueError, match="fit_cycles needs CycleData records"):
        jj.fit_cycles([], R=R, eps_inf=EPS_INF, E_inf=E_INF)
    with pytest.raises(ValueError, match="fit_cycles needs CycleData records"):
        jj.fit_cycles([{"time": [0, 1]}], R=R, eps_inf=EPS_INF, E_inf=E_INF)


def test_a_fit_of_cycles_refuses_bad_settings():
    data = jj.CycleData([0.0, 1.0, 2.0], [0.0, 1e-4, 0.0], times=[0.0, 2.0], values=[0.0, 1e-6])
    with pytest.raises(ValueError, match="R"):
        jj.fit_cycles(data, R=-1.0, eps_inf=EPS_INF, E_inf=E_INF)
    with pytest.raises(ValueError, match="evidence"):
        jj.fit_cycles(data, R=R, eps_inf=EPS_INF, E_inf=E_INF, lam="gcv")
    with pytest.raises(ValueError, match="w_init"):
        jj.fit_cycles(data, R=R, eps_inf=EPS_INF, E_inf=E_INF, w_init=-0.1)
    with pytest.raises(ValueError, match=r"k_init must lie in \(0, 1\), got 1.5"):
        jj.fit_cycles(data, R=R, eps_inf=EPS_INF, E_inf=E_INF, k_init=1.5)
    flat = jj.CycleData([0.0, 1.0, 2.0], [1e-4] * 3, times=[0.0, 2.0], values=[0.0, 1e-6])
    with pytest.raises(ValueError, match="no noise to estimate.*give sigma_force"):
        jj.fit_cycles(flat, R=R, eps_inf=EPS_INF, E_inf=E_INF)
    for workers in (0, 2.5, True):
        with pytest.raises(ValueError, match=f"workers must be a positive integer, got {workers}"):
            jj.fit_cycles(data, R=R, eps_inf=EPS_INF, E_inf=E_INF, workers=workers)


# ------------------------------------------------------------------ the minimisation
class _Linear:
    """A stand-in for the cycles whose residuals are linear in θ, ``r = Aθ − y``: the
    minimum of ``|r|² + θᵀQθ`` is known in closed form."""

    def __init__(self, A, y):
        self.A, self.y = A, y

    def simulate(self, theta):
        return []  # no cycles: no event sequence to follow

    def guard(self, results):
        return []

    def residuals(self, theta, results, jacobian, kept):
        r = self.A @ theta - self.y
        return r, (self.A if jacobian else None), r.size


def test_cycles_simulated_in_threads_are_the_cycles_simulated_in_turn():
    """`workers` runs the cycles' simulations and replays side by side: the same
    numbers, in the records' order, as one after another; a cycle that fails raises."""
    records = _records(slowness=(1.0, 3.0, 10.0), n=120)
    tau = np.logspace(-2, 1, 4)
    setting = _cyclefit.SpectrumSetting(jnp.log(jnp.asarray(tau)), jnp.asarray(E_INF),
                                        jnp.asarray(1e-6))  # fmt: skip
    theta = _cyclefit.inv.theta_from(W, 0.1, tau.size, False)
    out = {}
    for workers in (1, 3):
        problem = _cyclefit._Cycles(records, R, EPS_INF, "double-hertz", setting, workers)
        results = problem.simulate(theta)
        out[workers] = results, problem.residuals(theta, results, True, problem.guard(results))
    for one, other in zip(out[1][0], out[3][0]):
        np.testing.assert_array_equal(one.force, other.force)
        np.testing.assert_array_equal(one.time, other.time)
    for one, other in zip(out[1][1][:2], out[3][1][:2]):
        np.testing.assert_array_equal(one, other)

    def fails(i):
        if i == 1:
            raise RuntimeError("cycle 1 did not complete")
        return i

    with pytest.raises(RuntimeError, match="cycle 1 did not complete"):
        problem.each(fails, range(3))
    assert problem.each(lambda i, j: i * j, range(3), range(3)) == [0, 1, 4]


@pytest.mark.parametrize("tolerance", [1.0, 1e-20])
def test_minimise_returns_the_gauss_newton_point_of_where_it_stops(tolerance):
    """Started within the tolerance of the minimum (a warm start from the scan's larger
    λ), the minimisation takes no step; its Gauss–Newton point is the minimum itself,
    which the smoothing bias needs.  With a tolerance it cannot meet at once, its steps
    reach the minimum."""
    rng = np.random.default_rng(0)
    A, y, Q = rng.normal(size=(40, 3)), rng.normal(size=40), 0.1 * np.eye(3)
    H = A.T @ A + Q
    minimum = np.linalg.solve(H, A.T @ y)
    start = minimum + 0.5 * np.linalg.cholesky(np.linalg.inv(H)) @ np.ones(3) / np.sqrt(3)
    out = _cyclefit._minimise(_Linear(A, y), start, 1.0, Q, 30, tolerance)
    theta, steps, converged, decrement = out.theta, out.steps, out.converged, out.decrement
    gauss_newton = out.gauss_newton
    np.testing.assert_allclose(gauss_newton, minimum, rtol=1e-10)
    if tolerance == 1.0:
        assert steps == 0 and converged and decrement == pytest.approx(0.25)
        np.testing.assert_array_equal(theta, start)
    else:
        assert steps >= 1
        np.testing.assert_allclose(theta, minimum, rtol=1e-8)


# ------------------------------------------------------------------ recovery
@pytest.mark.slow
def test_fit_cycles_recovers_a_known_spectrum_from_noisy_cycles():
    """Two noisy approach-retract cycles, ten times apart in rate: every sample of force
    and radius fitted through the replay's Jacobian (no G(V) reduction), λ by the
    evidence."""
    fit = jj.fit_cycles(_records(), R=R, eps_inf=EPS_INF, E_inf=E_INF)
    assert fit.converged and fit.decrement < 1.0
    assert fit.w == pytest.approx(W, rel=1e-3) and abs(fit.w - W) < 4 * fit.w_sd
    assert abs(fit.k - float(TRUTH.k)) < 4 * fit.k_sd
    assert 0.7 < fit.reduced_chi2 < 1.2  # sigma given: chi2 per dof ~ 1
    t = np.geomspace(0.1, 100.0, 13)  # the records' window
    psi = fit.creep(t)
    truth = np.asarray(TRUTH.normalised(jnp.asarray(t)))
    np.testing.assert_allclose(psi.value, truth, rtol=0.03)
    # the band holds the truth over most of the window (its calibration over noise
    # realisations is benchmarks/cyclefit.py's: near ψ = 1 the smoothness prior biases)
    assert np.mean((psi.lower <= truth) & (truth <= psi.upper)) >= 0.5
    assert len(fit.cycles) == 2 and fit.n_points <= 2 * 2 * 300
    assert fit.lam in fit.scan["lam"] and fit.scan["lam"][0] == 1e2
    assert fit.warnings == ()  # converged, and the cycles describe the records to their noise


@pytest.mark.slow
def test_fit_cycles_says_when_not_to_trust_it():
    """σ given five times too small (a model error the records show and their noise
    does not) and a minimisation cut at two steps: both said, in the result and as
    warnings; the bands then hold the given noise only."""
    records = [
        jj.CycleData(d.time, d.force, d.radius, times=d.times, values=d.values,
                     sigma_force=d.sigma_force / 5, sigma_radius=d.sigma_radius / 5)
        for d in _records(n=150)
    ]  # fmt: skip
    with pytest.warns(RuntimeWarning) as caught:
        fit = jj.fit_cycles(records, R=R, eps_inf=EPS_INF, E_inf=E_INF, lam=100.0, max_iter=2)
    said = [str(w.message) for w in caught if str(w.message).startswith("fit_cycles")]
    assert not fit.converged and fit.reduced_chi2 > _cyclefit.MISFIT
    assert said == list(fit.warnings) and len(said) == 2
    assert re.search(
        r"stopped short of its tolerance \(Newton decrement .* > 1, 2 steps\)", said[0]
    )
    assert re.search(r"miss the records by more than their noise \(chi2/dof = .*, sigma as given\)",
                     said[1])  # fmt: skip
    assert io.cycle_fit_to_dict(fit)["warnings"] == said


@pytest.mark.slow
def test_fit_cycles_follows_a_change_of_the_event_sequence():
    """Retraction that the truth's contact does not survive but the start's (w twice
    as large) does: the fit must go from a held contact to a separation on the way,
    re-simulating and re-linearising, and say so."""
    (record,) = _records(slowness=(1.0,), n=200, end=-8e-6)
    truth_events = [e[1] for e in jj.jkr_cycle(TRUTH, record.times, record.values, R=R, w=W,
                                               eps_inf=EPS_INF).events]  # fmt: skip
    start_events = [e[1] for e in jj.jkr_cycle(TRUTH, record.times, record.values, R=R, w=2 * W,
                                               eps_inf=EPS_INF).events]  # fmt: skip
    assert "separation" in truth_events and "separation" not in start_events
    fit = jj.fit_cycles(record, R=R, eps_inf=EPS_INF, E_inf=E_INF, w_init=2 * W, k_init=0.05,
                        lam=1.0)  # fmt: skip
    assert fit.sequence_changes >= 1
    assert "separation" in [e[1] for e in fit.cycles[0].events]
    assert fit.w == pytest.approx(W, rel=5e-3)
    assert fit.reduced_chi2 < 1.3


# ------------------------------------------------------------------ the command line
def _write_raw(path, data, *, with_penetration=True, drop=()):
    columns = {"time": data.time, "force": data.force, "radius": data.radius}
    if with_penetration:
        columns["penetration"] = np.interp(data.time, data.times, data.values)
    io.write_table(path, {k: v for k, v in columns.items() if k not in drop})


def test_fit_cycle_command_refuses_what_it_cannot_use(tmp_path, capsys):
    (record,) = _records(slowness=(1.0,), n=60)
    raw = tmp_path / "raw.csv"
    _write_raw(raw, record, with_penetration=False)
    out = str(tmp_path / "f.json")
    base = ["fit", "--cycle", str(raw), "--out", out]
    cases = [
        (base + ["--E-inf", "1e6", "--eps-inf", "1e-6"], "needs --R"),
        (base + ["--R", "2e-3", "--E-inf", "1e6", "--eps-inf", "1e-6"], "no 'penetration' column"),
        (
            base
            + [
                "--R",
                "2e-3",
                "--E-inf",
                "1e6",
                "--eps-inf",
                "1e-6",
                "--times",
                "0,10",
                "--values=1e-6",
            ],
            "--times has 2 values but --values has 1",
        ),  # fmt: skip
        (
            ["fit", str(raw)] + base[1:] + ["--R", "2e-3", "--E-inf", "1e6", "--eps-inf", "1e-6"],
            "drop a G\\(V\\) file",
        ),  # fmt: skip
        (["fit", "--out", out], "give a G\\(V\\) file"),
    ]
    for argv, match in cases:
        assert cli.main(argv) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1, err
        assert re.search(match, err), err
    short = tmp_path / "short.csv"  # a history that ends before the record
    _write_raw(short, record, with_penetration=False)
    argv = base[:2] + [str(short)] + base[3:] + ["--R", "2e-3", "--E-inf", "1e6",
                                                 "--eps-inf", "1e-6", "--times", "0,10",
                                                 "--values=-1e-6,6e-6"]  # fmt: skip
    assert cli.main(argv) == 2
    assert "the history covers 0 .. 10 s but the record runs" in capsys.readouterr().err


@pytest.mark.slow
def test_fit_cycle_command_writes_a_fit_the_other_commands_read(tmp_path, capsys):
    records = _records(n=200)
    paths = []
    for i, record in enumerate(records):
        paths += ["--cycle", str(tmp_path / f"raw{i}.csv")]
        _write_raw(paths[-1], record)
    out = tmp_path / "cyc.json"
    argv = ["fit", *paths, "--R", "2e-3", "--E-inf", "1e6", "--eps-inf", "1e-6", "--out", str(out)]
    assert cli.main(argv) == 0
    text = capsys.readouterr().out
    assert re.search(r"w = 0\.0(39|40)\d* ± ", text) and "event sequence changed" in text
    saved = json.loads(out.read_text())
    assert saved["fitted_to"] == "cycles" and saved["w"] == pytest.approx(W, rel=3e-3)
    model = io.load_model(out)
    np.testing.assert_allclose(float(model.k), saved["k"], rtol=1e-9)
    for suffix in ("_cycles.csv", "_creep.csv", "_cycles.png", "_creep.png", "_spectrum.png"):
        assert (tmp_path / f"cyc{suffix}").stat().st_size > 0
    table = io.read_table(tmp_path / "cyc_cycles.csv", ["time", "force", "force_fit"])
    assert table["time"].size == sum(r.time.size for r in records)
    assert cli.main(argv) == 2  # nothing a user has is overwritten unasked
