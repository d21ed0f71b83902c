"""The full JKR cycle: elastic limit, relaxed limit, hysteresis, round trip, gradients."""

import math

import jax
import numpy as np
import pytest
from cycle_reference import cycle_reference

import jkr_jax as jj

R, E, W, EPS_INF = 2e-3, 1.0e6, 0.04, 1e-6
N_SAVE = 400  # one sample grid for every test, so the segment solvers compile once
# approach from out of contact, hold, retract (displacement control, m)
APPROACH = [0.0, 10.0, 15.0, 25.0], [-1e-6, 6e-6, 6e-6, -12e-6]
# load, hold, pull (load control, N)
LOADING = [0.0, 10.0, 15.0, 25.0], [0.0, 1e-3, 1e-3, -3e-3]


def cycle(model, history, control, **kw):
    times, values = history
    kw.setdefault("n_save", N_SAVE)
    return jj.jkr_cycle(model, times, values, control=control, R=R, w=W, eps_inf=EPS_INF, **kw)


def scaled(history, factor):
    """The same history run ``factor`` times slower."""
    return [factor * t for t in history[0]], history[1]


MATERIAL = dict(k=0.1, T=1.0, E_inf=E)
SLOWNESS = (1e4, 10.0, 1.0, 0.1)  # the approach-retract cycle run this many times slower


@pytest.fixture(scope="module")
def approach_cycles():
    """The three-element material through the approach-retract cycle at four rates."""
    model = jj.ThreeElement(**MATERIAL)
    return {f: cycle(model, scaled(APPROACH, f), "displacement") for f in SLOWNESS}


@pytest.mark.parametrize("k", [1.0, 1 - 1e-12])
def test_elastic_limit_is_jkr_under_load_control(k):
    res = cycle(jj.ThreeElement(k, 1.0, E_inf=E), LOADING, "load")
    assert set(res.mode) <= {"quasi-static", "separated"}
    assert res.separation_force == pytest.approx(-1.5 * math.pi * W * R, rel=1e-10)
    assert res.pull_off_force == pytest.approx(-1.5 * math.pi * W * R, rel=1e-10)
    pull = jj.jkr_pull_off(R, E, W, control="load")
    (t_sep, kind, a_sep, _) = res.events[-1]
    assert kind == "separation" and a_sep == pytest.approx(float(pull.radius), rel=1e-6)
    c = res.radius > 0
    a = res.radius[c]
    np.testing.assert_allclose(res.force[c], jj.jkr_force(a, R, E, W), rtol=1e-10, atol=1e-16)
    np.testing.assert_allclose(
        res.penetration[c], jj.jkr_penetration(a, R, E, W), rtol=1e-10, atol=1e-16
    )
    assert np.all(np.isnan(res.force[~c])) and np.all(res.time[~c] > t_sep)
    # after separation the imposed force cannot be carried: no penetration either (it
    # once came out as the placeholder radius' 166.67 m), and the loop work is finite
    assert np.all(np.isnan(res.penetration[~c]))
    inside = c[1:] & c[:-1]
    expected = np.sum((0.5 * (res.force[1:] + res.force[:-1]) * np.diff(res.penetration))[inside])
    assert math.isfinite(res.work()) and res.work() == pytest.approx(expected, rel=1e-12)


def test_elastic_limit_is_jkr_under_displacement_control():
    res = cycle(jj.ThreeElement(1.0, 1.0, E_inf=E), APPROACH, "displacement")
    kinds = [e[1] for e in res.events]
    assert kinds == ["contact", "separation"]
    # contact at delta = 0 jumps to the JKR radius there, a^3 = 2 pi w R^2 / E
    assert res.events[0][3] == pytest.approx((2 * math.pi * W * R**2 / E) ** (1 / 3), rel=1e-10)
    # most tensile force -3/2 pi w R on the way; separation at d delta/da = 0, -5/6 pi w R
    assert res.pull_off_force == pytest.approx(-1.5 * math.pi * W * R, rel=1e-10)
    assert res.separation_force == pytest.approx(-5 / 6 * math.pi * W * R, rel=1e-10)
    c = res.radius > 0
    a = res.radius[c]
    np.testing.assert_allclose(res.force[c], jj.jkr_force(a, R, E, W), rtol=1e-10, atol=1e-16)
    np.testing.assert_allclose(res.penetration[c], jj.jkr_penetration(a, R, E, W), rtol=1e-10)
    assert np.all(res.force[~c] == 0)


def loop_area(res):
    """Energy dissipated over the cycle, ∫ F dδ (J): F = 0 before contact and after
    separation, so the work done on the unloaded-to-unloaded history."""
    return np.trapezoid(res.force, res.penetration)


def test_hysteresis_grows_with_rate_and_vanishes_at_low_rates(approach_cycles):
    areas, splits = [], []
    for factor in [1e4, 10.0, 1.0]:  # slower to faster
        res = approach_cycles[factor]
        c = res.radius > 0
        areas.append(loop_area(res))
        receding = np.median(res.G[c & (res.regime == jj.RECEDING)])
        growing = np.median(res.G[c & (res.regime == jj.GROWING)])
        splits.append(receding / growing)  # 1 when loading and unloading coincide
        if factor == 1e4:  # vanishing rate: both branches on relaxed JKR
            assert splits[-1] == pytest.approx(1.0, abs=0.01)
            bulk = np.abs(res.G[c] / W - 1)
            assert np.percentile(bulk, 90) < 0.01  # (the jump-in and the run-away at
            # separation are fast even at vanishing rates)
            after_jump = np.nonzero(c)[0][1:]  # the first sample is the jump-in itself
            np.testing.assert_allclose(
                res.force[after_jump],
                jj.jkr_force(res.radius[after_jump], R, E, W),
                atol=0.01 * np.max(np.abs(res.force[c])),
            )
    assert 1 < splits[0] < splits[1] < splits[2]
    # the elastic instabilities (jump-in, separation) dissipate even at vanishing rates
    assert 0 < areas[0] < areas[1] < areas[2]


def assert_matches_the_radau_reference(res, c, tau, history):
    """Pull-off, separation and the force record against `cycle_reference` (scipy's
    Radau on the same kinetics, written without the library): within 1e-5, where a
    10 % error in the edge speed moves the pull-off by 2.1 % and the separation force
    by 4.7 % (`APPROACH`; `benchmarks.mutations`)."""
    ref = cycle_reference(c, tau, E=E, R=R, w=W, eps_inf=EPS_INF, times=history[0],
                          values=history[1], f=1e-4, sample_times=res.time)  # fmt: skip
    assert [e[1] for e in res.events] == ["contact", "separation"]
    assert ref["separation"] is not None
    assert res.events[-1][0] == pytest.approx(ref["separation"][0], rel=1e-6)
    assert res.pull_off_force == pytest.approx(ref["pull_off"], rel=1e-5)
    assert res.separation_force == pytest.approx(ref["separation"][1], rel=1e-5)
    scale = np.max(np.abs(ref["force"]))
    np.testing.assert_allclose(res.force, ref["force"], rtol=0, atol=1e-5 * scale)
    np.testing.assert_allclose(res.radius, ref["radius"], rtol=1e-5, atol=1e-12)


@pytest.mark.parametrize("slowness", [10.0, 1.0, 0.1])
def test_pull_off_and_separation_match_an_independent_radau_solve(approach_cycles, slowness):
    """Three loading rates, each with a hold: the three-element solid."""
    history = scaled(APPROACH, slowness)
    assert_matches_the_radau_reference(approach_cycles[slowness], [0.9], [1.0], history)


@pytest.mark.slow
def test_a_twenty_mode_spectrum_matches_an_independent_radau_solve():
    """Twenty modes over ten decades, k = 1e-3: the edge settles after contact and
    runs away at retraction faster than t resolves (both integrated in r)."""
    tau = np.logspace(-4.0, 6.0, 20)
    c = tau**-0.15
    c = (1 - 1e-3) * c / c.sum()
    res = cycle(jj.Prony(c=c, tau=tau, E_inf=E), APPROACH, "displacement")
    assert_matches_the_radau_reference(res, list(c), list(tau), APPROACH)


def test_faster_retraction_pulls_harder():
    model = jj.ThreeElement(0.1, 1.0, E_inf=E)
    forces = [cycle(model, scaled(LOADING, f), "load").separation_force for f in (10.0, 1.0)]
    relaxed = -1.5 * math.pi * W * R
    assert relaxed > forces[0] > forces[1] > relaxed / 0.1  # bounded by the w/k limit


def test_fast_retraction_rides_the_fast_branch_and_separates_at_w_over_k():
    """Retracting far faster than the material relaxes: G = w(1 - f)/k at separation."""
    k, f = 0.1, 1e-4
    history = [0.0, 10.0, 15.0, 15.001], [-1e-6, 6e-6, 6e-6, -60e-6]
    res = cycle(jj.ThreeElement(k, 1.0, E_inf=E), history, "displacement", fast_tolerance=f)
    assert "fast receding" in set(res.mode) or any(s[0] == "fast receding" for s in res.segments)
    w_fast = W * (1 - f) / k
    assert res.separation_force == pytest.approx(-5 / 6 * math.pi * w_fast * R, rel=1e-3)


@pytest.mark.parametrize("k", [1e-7, 1e-8])
def test_a_nearly_rigid_instantaneous_modulus_makes_contact_and_replays(k):
    """k = 1e-7: the contact is placed at the growing band's end, where the edge moves
    at 7e17 m/s, and settles in r.  diffrax's own first step leapt to ln a = 150 there
    and the step controller never recovered from the infinite error ("did not slow
    down within max_steps")."""
    model = jj.ThreeElement(k, 1.0, E_inf=E)
    res = cycle(model, APPROACH, "displacement")
    assert [e[1] for e in res.events] == ["contact"]
    assert any(math.isfinite(p.t_settle) for p in res._plan)
    # held by the glassy response: far above the relaxed pull-off, far below w/k's
    relaxed = 1.5 * math.pi * W * R
    assert 3 * relaxed < -res.pull_off_force < relaxed / k
    tight = cycle(model, APPROACH, "displacement", rtol=1e-10, atol=1e-12)
    assert res.pull_off_force == pytest.approx(tight.pull_off_force, rel=1e-6)
    np.testing.assert_allclose(res.replay(model).radius, res.radius, rtol=1e-6, atol=1e-12)


def reduced(res, noise, rng):
    """The JKR data reduction of a simulated cycle with relative noise on a and F."""
    c = res.radius > 0
    a = res.radius[c] * (1 + noise * rng.standard_normal(c.sum()))
    F = res.force[c] + noise * np.abs(res.force[c]).max() * rng.standard_normal(c.sum())
    return jj.reduce_jkr(res.time[c], a, F, R=R, E_inf=E, window=15)


def test_round_trip_reduced_g_matches_g_eff(approach_cycles):
    """Simulate, add noise to a(t) and F(t), reduce: G(V) is g_eff(V) where the edge moves."""
    model = jj.ThreeElement(**MATERIAL)
    data = reduced(approach_cycles[1.0], 1e-4, np.random.default_rng(0))
    assert {"growing", "receding"} <= set(data.contact)
    for contact in ("growing", "receding"):
        sel = data.contact == contact
        g = jj.g_eff(model, data.velocity[sel], contact=contact, eps_inf=EPS_INF)
        err = np.abs(data.G[sel] / (W * np.asarray(g)) - 1)
        # the edge moves steadily except just after the jump-in and before separation
        assert np.median(err) < 0.005 and np.percentile(err, 80) < 0.02, contact


def test_a_history_of_another_length_or_a_nearby_n_save_reuses_the_compiled_cycle(
    approach_cycles, caplog
):
    """Eagerly the history's knots are padded at the front with copies of the first (to
    8 knots) and the samples to a lane bucket: the approach-retract cycle with a fifth
    knot inside its hold, and with 390 samples instead of 400 (448 lanes either way),
    compile nothing, and the fifth knot (the same history) changes nothing."""
    import logging

    model = jj.ThreeElement(**MATERIAL)
    (t0, t1, t2, t3), (d0, d1, d2, d3) = APPROACH
    five = [t0, t1, 12.5, t2, t3], [d0, d1, d1, d2, d3]
    with jax.log_compiles(), caplog.at_level(logging.WARNING):
        knotted = cycle(model, five, "displacement")
        coarser = cycle(model, APPROACH, "displacement", n_save=390)
    compiled = [r.getMessage() for r in caplog.records if "Compiling" in r.getMessage()]
    assert not compiled
    first = approach_cycles[1.0]
    np.testing.assert_allclose(knotted.force, first.force, rtol=1e-6, atol=1e-9)
    assert knotted.pull_off_force == pytest.approx(first.pull_off_force, rel=1e-6)
    assert coarser.time.shape == (390,) and coarser.force.shape == (390,)
    assert coarser.pull_off_force == pytest.approx(first.pull_off_force, rel=1e-3)


def test_end_to_end_simulate_reduce_fit_recovers_the_creep_function(approach_cycles):
    model = jj.ThreeElement(**MATERIAL)
    rng = np.random.default_rng(1)
    parts = [reduced(approach_cycles[f], 1e-4, rng) for f in (10.0, 1.0, 0.1)]
    V = np.concatenate([d.velocity for d in parts])
    G = np.concatenate([d.G for d in parts])
    contact = np.concatenate([d.contact for d in parts])
    result = jj.fit(V, G, contact, eps_inf=EPS_INF, E_inf=E, optimiser=jj.Optimiser(n_starts=1))
    assert result.w == pytest.approx(W, rel=0.01)
    lo, hi = result.dwell_window
    t = np.geomspace(lo, hi, 25)
    psi = np.asarray(result.creep(t).value)
    np.testing.assert_allclose(psi, np.asarray(model.normalised(t)), rtol=0.05)


def test_pull_off_gradient_matches_finite_differences_load_control():
    k, T = 0.1, 1.0
    res = cycle(jj.ThreeElement(k, T, E_inf=E), LOADING, "load")
    grad = jax.grad(lambda m: res.replay(m).pull_off_force)(jj.ThreeElement(k, T, E_inf=E))
    h = 1e-3
    fd_k = (
        cycle(jj.ThreeElement(k * (1 + h), T, E_inf=E), LOADING, "load").pull_off_force
        - cycle(jj.ThreeElement(k * (1 - h), T, E_inf=E), LOADING, "load").pull_off_force
    ) / (2 * h * k)
    fd_T = (
        cycle(jj.ThreeElement(k, T * (1 + h), E_inf=E), LOADING, "load").pull_off_force
        - cycle(jj.ThreeElement(k, T * (1 - h), E_inf=E), LOADING, "load").pull_off_force
    ) / (2 * h * T)
    assert float(grad.k) == pytest.approx(fd_k, rel=2e-3)
    assert float(grad.T) == pytest.approx(fd_T, rel=2e-3)
    # without x64 (a float32 model) the same gradient: the replay and its Jacobian are
    # float64 inside; reverse mode only transposes that Jacobian
    if callable(getattr(jax, "enable_x64", None)):
        without_x64 = jax.enable_x64(False)
    else:  # older JAX
        from jax.experimental import disable_x64

        without_x64 = disable_x64()
    with without_x64:
        model32 = jj.ThreeElement(k, T, E_inf=E)
        grad32 = jax.grad(lambda m: res.replay(m).pull_off_force)(model32)
        assert model32.k.dtype == grad32.k.dtype == np.float32
    assert float(grad32.k) == pytest.approx(float(grad.k), rel=1e-5)
    assert float(grad32.T) == pytest.approx(float(grad.T), rel=1e-5)
    assert float(grad32.E_inf) == pytest.approx(float(grad.E_inf), rel=1e-5)


def test_replay_reproduces_the_simulation(approach_cycles):
    model = jj.ThreeElement(**MATERIAL)
    res = approach_cycles[1.0]
    trace = res.replay(model)
    np.testing.assert_allclose(np.asarray(trace.radius), res.radius, rtol=1e-7, atol=1e-12)
    assert float(trace.pull_off_force) == pytest.approx(res.pull_off_force, rel=1e-7)


def test_a_replay_of_a_nearby_n_save_reuses_the_compiled_replay(approach_cycles, caplog):
    """The replay's samples are padded to the simulation's lane bucket: after the
    400-sample cycle's replay, the 390-sample one (448 lanes either way) compiles
    nothing and still reproduces its own simulation."""
    import logging

    model = jj.ThreeElement(**MATERIAL)
    approach_cycles[1.0].replay(model)
    coarser = cycle(model, APPROACH, "displacement", n_save=390)
    with jax.log_compiles(), caplog.at_level(logging.WARNING):
        trace = coarser.replay(model)
    assert not [r.getMessage() for r in caplog.records if "Compiling" in r.getMessage()]
    assert trace.radius.shape == trace.force.shape == (390,)
    np.testing.assert_allclose(np.asarray(trace.radius), coarser.radius, rtol=1e-7, atol=1e-12)
    np.testing.assert_allclose(np.asarray(trace.force), coarser.force, rtol=1e-6, atol=1e-12)
    assert float(trace.pull_off_force) == pytest.approx(coarser.pull_off_force, rel=1e-7)


_CALLBACKS = ("pure_callback", "io_callback", "debug_callback", "callback[")


def _host_callbacks(closed_jaxpr) -> int:
    text = str(closed_jaxpr)
    return sum(text.count(name) for name in _CALLBACKS)


def test_the_cycle_programs_have_no_host_callbacks_so_the_compilation_cache_keeps_them(
    monkeypatch,
):
    # JAX never writes a program with a host callback to its persistent compilation
    # cache, so each process would compile it again (diffrax's checks of traced save
    # times and a raising `throw=True` are such callbacks: 12 in a segment once).
    import equinox as eqx

    from jkr_jax._cycle import _simulation

    segment, seen = _simulation.integrate_segment, []

    def spy(*args, **kwargs):  # the jaxpr of each kind of segment the simulation runs
        seen.append(eqx.filter_make_jaxpr(lambda *a: segment(*a, **kwargs))(*args)[0])
        return segment(*args, **kwargs)

    monkeypatch.setattr(_simulation, "integrate_segment", spy)
    model = jj.ThreeElement(**MATERIAL)
    res = cycle(model, APPROACH, "displacement")
    monkeypatch.undo()
    assert len(seen) >= 1 and all("while" in str(j) for j in seen)
    assert [_host_callbacks(j) for j in seen] == [0] * len(seen)
    replayed = jax.make_jaxpr(jax.grad(lambda m: res.replay(m).pull_off_force))(model)
    assert "while" in str(replayed)  # the replay's integrations are in the program
    assert _host_callbacks(replayed) == 0


def test_a_replay_whose_integration_fails_is_an_error_not_nan():
    # replay's integrations cannot raise from inside the compiled program (a host
    # callback); a failure makes the outputs (and their derivatives) NaN, which the
    # eager replay reports.  (The cycle and its gradient are those of the load-control
    # gradient test: compiled once for both.)
    res = cycle(jj.ThreeElement(**MATERIAL), LOADING, "load")
    assert np.isfinite(float(res.replay(jj.ThreeElement(**MATERIAL)).pull_off_force))
    far = jj.ThreeElement(k=0.1, T=1e-4, E_inf=E)  # 1e4 times faster: over max_steps
    with pytest.raises(RuntimeError, match="replay's integration failed"):
        res.replay(far)
    grad = jax.grad(lambda m: res.replay(m).pull_off_force)(far)
    assert np.isnan(float(grad.k))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(times=[0.0, 2.0, 1.0], values=[0.0, 1.0, 2.0]), r"times\[2\] = 1.0 follows"),
        (dict(times=[0.0, 1.0, 2.0], values=[0.0, 1.0]), "same length"),
        (dict(times=[0.0, np.nan], values=[0.0, 1.0]), "finite"),
        (dict(times=[0.0, 1.0], values=[0.0, np.inf]), "finite"),
        (dict(R=-1.0), "R must be"),
        (dict(w=0.0), "w must be"),
        (dict(control="force"), "control must be"),
        (dict(n_save=1), "n_save"),
        (dict(fast_tolerance=2.0), "fast_tolerance"),
        (dict(rtol=-1.0), "rtol must be finite and in"),  # once ran 487 s before failing
        (dict(rtol=np.nan), "rtol must be finite"),  # once blamed max_steps
        (dict(rtol=0.0, atol=0.0), "rtol must be finite and in"),
        (dict(atol=np.inf), "atol must be finite"),
        (dict(max_steps=0), "max_steps must be a positive integer"),  # once an IndexError
        (dict(max_steps=2.5), "max_steps must be a positive integer"),
        (dict(save_at=[0.5]), "save_at must be 2 or more finite times"),
        (dict(save_at=[0.5, 0.5, 1.0]), r"save_at\[1\] = 0\.5 follows save_at\[0\] = 0\.5"),
        (dict(save_at=[0.2, 0.1]), r"save_at must be strictly increasing; save_at\[1\] = 0\.1"),
        (dict(save_at=[0.5, 2.0]), "outside the history's 0 .. 1 s"),
    ],
)
def test_bad_input_is_named(kwargs, match):
    args = dict(times=[0.0, 1.0], values=[1e-6, 0.0], R=R, w=W, eps_inf=EPS_INF)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        jj.jkr_cycle(jj.ThreeElement(0.1, 1.0, E_inf=E), **args)


def test_a_cycle_saved_at_given_times_is_the_cycle_at_those_times(approach_cycles):
    """``save_at`` (a record's own sample times, unevenly spaced) gives the cycle there:
    the same events, and the values a dense uniform run interpolates to, away from the
    separation's jump; the replay repeats it."""
    dense = approach_cycles[1.0]
    rng = np.random.default_rng(2)
    ts = np.sort(rng.uniform(0.5, 24.5, 150))
    model = jj.ThreeElement(**MATERIAL)
    at = jj.jkr_cycle(model, *APPROACH, R=R, w=W, eps_inf=EPS_INF, save_at=ts)
    np.testing.assert_array_equal(at.time, ts)
    assert [e[1] for e in at.events] == [e[1] for e in dense.events]
    np.testing.assert_allclose([e[0] for e in at.events], [e[0] for e in dense.events], rtol=1e-6)
    away = np.min(np.abs(ts[:, None] - np.asarray([e[0] for e in dense.events])), axis=1) > 0.3
    span = np.ptp(dense.force)
    gap = np.abs(np.interp(ts, dense.time, dense.force) - at.force)[away]
    assert np.max(gap) < 2e-3 * span  # the dense run's own interpolation error
    trace = at.replay(model)
    np.testing.assert_allclose(np.asarray(trace.force), at.force, rtol=0, atol=1e-8 * span)


def test_no_contact_to_start_from_is_an_error():
    with pytest.raises(ValueError, match="no relaxed JKR contact"):
        jj.jkr_cycle(
            jj.ThreeElement(0.1, 1.0, E_inf=E), [0.0, 1.0], [-1.0, -1.0], control="load",
            R=R, w=W, eps_inf=EPS_INF,
        )  # fmt: skip


def test_a_history_of_picoseconds_runs_and_separates_at_the_fast_limit():
    # once failed inside optimistix's bisection ("root is not contained"), then, with the
    # branch re-entered at the approach/hold kink, looped without progress
    res = cycle(jj.ThreeElement(**MATERIAL), scaled(APPROACH, 1e-12), "displacement")
    assert [e[1] for e in res.events] == ["contact", "jump-in", "separation"]
    fast = -(5 / 6) * math.pi * W * (1 - 1e-4) / MATERIAL["k"] * R  # on the fast branch
    assert res.separation_force == pytest.approx(fast, rel=1e-5)


METRES = [0.0, 4.0, 6.0, 10.0], [-1e-6, 1.0, 1.0, -2.0]  # a penetration of metres


@pytest.mark.slow
def test_a_penetration_of_metres_slides_at_the_growing_band_end_and_replays():
    """Driven at the growing band's end speed (sliding), the edge sits within 1e-9 of
    its end, where the slow kinetics is stiffest (-∂(d ln a/dt)/∂ ln a ≈ 1e9 /s): it
    once chattered between the band and the fast branch and stopped ("stopped making
    progress", at 1.4 ms).  Slaved (h = 0), it rides the band's end to the hold, and
    the replay repeats it."""
    model = jj.ThreeElement(**MATERIAL)
    with pytest.warns(UserWarning, match=r"reaches .* 22 R .*assumes a << R"):
        res = cycle(model, METRES, "displacement")  # metres on a 2 mm sphere: said
    assert [e[1] for e in res.events] == ["contact", "separation"]
    loading = (res.time > 0.01) & (res.time < METRES[0][1])
    assert set(res.mode[loading]) == {"slaved"}
    # G at the growing end k w (1 + f) within what a stiff, fast edge lags: 5e-3
    k = MATERIAL["k"]
    assert np.all((res.G[loading] > k * W * (1 + 1e-4)) & (res.G[loading] < k * W * 1.01))
    trace = res.replay(model)
    inside = res.radius > 0
    np.testing.assert_allclose(np.asarray(trace.radius)[inside], res.radius[inside], rtol=1e-9)
    assert float(trace.pull_off_force) == pytest.approx(res.pull_off_force, rel=1e-5)


@pytest.mark.slow
def test_a_slaved_radius_has_the_implicit_derivative_of_its_root():
    """The replay's slaved samples are one Newton step onto h = 0 with the slope the
    simulation found (`on_slaved`): its derivative in the material is the root's, by
    central differences of the simulation's own root solve (`slaved_root`), at a point
    of the sliding cycle (k) and of a stiff hold (T)."""
    import equinox as eqx

    from jkr_jax._cycle import _host, _scene

    def scene_of(model):
        setting = _scene.Setting(
            tuple(METRES[0]), tuple(METRES[1]), "displacement", R, W, EPS_INF, False, 1e-4,
            False,
        )  # fmt: skip
        return _scene.scene_for(model, setting, lanes=64), setting

    model = jj.ThreeElement(**MATERIAL)
    scene, setting = scene_of(model)
    for t in (0.5, 3.0):
        y0 = _host.stable_root(scene, t, float(scene.r_grow) * 1.0001, math.log(1e-3), True)
        y, _, _, h_y = _host.slaved_root(scene, y0, t)
        for name, h in (("k", 1e-6), ("T", 1e-3)):  # (T moves the root little: a wide step)

            def root(x):
                m = eqx.tree_at(lambda m: getattr(m, name), model, x)
                return _host.slaved_root(scene_of(m)[0], y, t)[0]

            x = float(getattr(model, name))
            fd = (root(x * (1 + h)) - root(x * (1 - h))) / (2 * h * x)

            def replayed(x):
                m = eqx.tree_at(lambda m: getattr(m, name), model, x)
                return _scene.on_slaved(_scene.scene_for(m, setting), y, t, h_y)

            tangent = jax.jvp(replayed, (jax.numpy.asarray(x),), (jax.numpy.asarray(1.0),))[1]
            assert float(tangent) == pytest.approx(fd, rel=1e-5, abs=3e-11), (t, name)


@pytest.mark.parametrize("control, history", [("displacement", APPROACH), ("load", LOADING)])
def test_the_host_side_scene_is_the_scenes_algebra_and_its_gradient(control, history):
    """The simulation builds its scene and reads r, its slopes, the branch rate, force,
    penetration, the event conditions and (through one kinetics program) the slow rate
    and the slaved edge's stiffness on the host (`HostScene`, slopes written out); they
    are the scene's own definitions (`Scene` traced, slopes by `jax.grad`) at random points, at the
    history's knots (where the right-hand slope is taken), outside the history and
    where the radius is clipped."""
    import equinox as eqx

    from jkr_jax._cycle import _host, _scene

    times, values = history
    setting = _scene.Setting(
        tuple(times), tuple(values), control, R, W, EPS_INF, False, 1e-4, False
    )
    model = jj.ThreeElement(**MATERIAL)
    scene = _scene.scene_for(model, setting, lanes=64)
    traced = eqx.filter_jit(_scene.scene_for)(model, setting)
    for name in ("eps_inf", "r_grow", "r_recede", "v_grow", "v_recede"):
        assert float(getattr(scene, name)) == pytest.approx(float(getattr(traced, name)), rel=1e-13)
    host = _host.HostScene.of(scene)
    ln_scale = math.log(W * R**2 / E) / 3
    rng = np.random.default_rng(0)
    y = ln_scale + np.concatenate([rng.uniform(-3, 3, 40), [-70.0, 75.0, 0.5, -0.2]])
    t = np.concatenate([rng.uniform(-1.0, 26.0, 40), [5.0, times[1], times[2], times[3] + 1]])
    t[:4] = times  # the knots themselves

    def reference(y, t):
        r_y, r_t = scene.slopes(y, t)
        conditions = {
            m: jax.numpy.stack([c(t, y, 0.0) for c in _scene.event_conditions(scene, m)])
            for m in (_scene.SLOW, _scene.FAST_RECEDING, _scene.FAST_GROWING, _scene.QUASI_STATIC)
        }
        a = jax.numpy.exp(y)
        return dict(
            ratio=scene.ratio(y, t), r_y=r_y, r_t=r_t, branch_rate=scene.branch_rate(y, t),
            force=scene.force(a, t), penetration=scene.penetration(a, t),
            slow_rate=scene.slow_rate(y, t), conditions=conditions,
            gap=scene.slaved_gap(y, t), gap_y=jax.grad(scene.slaved_gap)(y, t),
            stiffness=scene.stiffness(y, t),
        )  # fmt: skip

    with jax.numpy_dtype_promotion("standard"):
        want = jax.jit(jax.vmap(reference))(y, t)
    for i in range(y.size):
        got = host.point(y[i], t[i])
        for name in ("ratio", "r_y", "r_t", "branch_rate", "force"):
            assert got[name] == pytest.approx(float(want[name][i]), rel=1e-12, abs=1e-300), name
        for mode, c in got["conditions"].items():
            if mode == _scene.SLOW:  # the runaway condition needs the kinetics: `slow_pace`
                span = times[-1] - times[0]
                runaway = 1.0 - _scene.RUNAWAY * span * min(_host.slow_pace(scene, y[i], t[i], 64))
                c = np.append(c, runaway)
                # the slaved edge's gap h, its slope and stiffness, read by one program
                h, h_y, _, stiffness = _host.slaved_values(scene, y[i], t[i])
                assert h == pytest.approx(float(want["gap"][i]), rel=1e-9, abs=1e-300)
                assert h_y == pytest.approx(float(want["gap_y"][i]), rel=1e-9, abs=1e-300)
                assert stiffness == pytest.approx(float(want["stiffness"][i]), rel=1e-9)
            np.testing.assert_allclose(c, np.asarray(want["conditions"][mode][i]), rtol=1e-12)
    # the root scan's ratios along a line of radii, and the samples of a run of points
    np.testing.assert_allclose(host.ratio(y, t), np.asarray(want["ratio"]), rtol=1e-13)
    run = _host.sampled(scene, y, t, 64)
    for name in ("ratio", "r_y", "r_t", "branch_rate", "force", "penetration", "slow_rate"):
        np.testing.assert_allclose(run[name], np.asarray(want[name]), rtol=1e-11, err_msg=name)


def broad_spectrum():
    """A rheometer-like creep spectrum: 90 modes over 30 decades (1e-14 to 1e16 s), k =
    1e-5, weights falling as tau^-0.15.  Its slow band reaches edge speeds of 1e15 m/s:
    a cycle of it once spent max_steps on steps shorter than an ulp of t."""
    tau = np.logspace(-14.0, 16.0, 90)
    c = tau**-0.15
    k = 1e-5
    return jj.Prony(c=(1 - k) * c / c.sum(), tau=tau, E_inf=E)


@pytest.fixture(scope="module")
def broad_cycle():
    return cycle(broad_spectrum(), APPROACH, "displacement")


@pytest.mark.slow
def test_a_broad_spectrum_cycle_completes_and_matches_a_tight_reference(broad_cycle):
    # failed before with "a slow segment from t = 0.571 needed more than max_steps":
    # after contact the edge is placed where the band's end moves at 1e19 m/s, and
    # at retraction it runs away to snap-off faster than t can resolve
    res = broad_cycle
    assert [e[1] for e in res.events] == ["contact", "separation"]
    plan = res._plan
    assert any(math.isfinite(p.t_run) for p in plan)  # the retraction's runaway
    assert any(math.isfinite(p.t_settle) for p in plan)  # the start after contact
    tight = cycle(broad_spectrum(), APPROACH, "displacement", fast_tolerance=1e-6, rtol=1e-11,
                  atol=1e-13)  # fmt: skip
    assert res.pull_off_force == pytest.approx(tight.pull_off_force, rel=1e-6)
    assert res.separation_force == pytest.approx(tight.separation_force, rel=5e-4)
    np.testing.assert_allclose(res.radius, tight.radius, rtol=1e-5, atol=1e-12)
    # the pull-off lies between the relaxed JKR value and the instantaneous one
    relaxed = 1.5 * math.pi * W * R
    assert relaxed < -res.pull_off_force < relaxed / 1e-5


@pytest.mark.slow
def test_the_replay_of_a_broad_spectrum_cycle_has_the_gradient_of_resimulation(broad_cycle):
    """Through the settled start and the runaway (both integrated in r): the pull-off's
    derivative in the spectrum's time scale, by the replay's forward-mode Jacobian and
    by central differences of re-simulated cycles.  The differences need tight
    re-simulations: at the default rtol = 1e-8 they are stable in h (1e-3 … 1e-5) but
    2.3 % off (-8.934e-7), the slope of the integration error; at rtol = 1e-10 they
    give -8.7243e-7 against the replay's -8.7261e-7."""
    import equinox as eqx

    model, res = broad_spectrum(), broad_cycle
    trace = res.replay(model)
    np.testing.assert_allclose(trace.radius, res.radius, rtol=1e-6, atol=1e-12)
    grad = jax.grad(lambda m: res.replay(m).pull_off_force)(model)
    along_tau = float(np.sum(np.asarray(grad.tau) * np.asarray(model.tau)))
    h = 1e-4

    def pull_off(scale):
        shifted = eqx.tree_at(lambda m: m.tau, model, model.tau * scale)
        return cycle(shifted, APPROACH, "displacement", rtol=1e-10, atol=1e-12).pull_off_force

    fd = (pull_off(1 + h) - pull_off(1 - h)) / (2 * h)
    assert along_tau == pytest.approx(fd, rel=2e-3)
    assert np.all(np.isfinite(np.asarray(grad.c))) and np.isfinite(float(grad.E_inf))


def test_replay_is_differentiable_in_w_and_the_zone_length():
    """Issue 48's groundwork: a fit of raw cycles moves w and eps_inf with the spectrum;
    the replay differentiated the model's parameters only."""
    model = jj.ThreeElement(**MATERIAL)
    res = cycle(model, APPROACH, "displacement")
    trace = res.replay(model, w=W, length=EPS_INF)  # the simulation's own: the same cycle
    np.testing.assert_allclose(np.asarray(trace.radius), res.radius, rtol=1e-7, atol=1e-12)

    def pull_off(w, length):
        return res.replay(model, w=w, length=length).pull_off_force

    d_w, d_length = jax.grad(pull_off, argnums=(0, 1))(W, EPS_INF)
    h = 1e-4
    kw = {"n_save": N_SAVE}
    times, values = APPROACH

    def simulate(w, eps):
        return jj.jkr_cycle(model, times, values, R=R, w=w, eps_inf=eps, **kw).pull_off_force

    fd_w = (simulate(W * (1 + h), EPS_INF) - simulate(W * (1 - h), EPS_INF)) / (2 * h * W)
    fd_length = (simulate(W, EPS_INF * (1 + h)) - simulate(W, EPS_INF * (1 - h))) / (
        2 * h * EPS_INF
    )
    assert float(d_w) == pytest.approx(fd_w, rel=2e-3)
    assert float(d_length) == pytest.approx(fd_length, rel=2e-3)
    # the model's gradient is unchanged by differentiating w too
    both = jax.grad(lambda m: res.replay(m, w=W).pull_off_force)(model)
    alone = jax.grad(lambda m: res.replay(m).pull_off_force)(model)
    assert float(both.k) == pytest.approx(float(alone.k), rel=1e-10)


_RECORD = np.linspace(0.0, 25.0, 6)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"force": None, "radius": None}, "give the recorded force, the contact radius or both"),
        (
            {"time": _RECORD[::-1]},
            r"CycleData: time must be strictly increasing; time\[1\] = 20\.0 follows "
            r"time\[0\] = 25\.0 \(sort the record",
        ),
        ({"force": np.ones(5)}, r"force has shape \(5,\); it needs one value per time \(6\)"),
        (
            {"radius": np.r_[1e-4, np.nan, 1e-4, 1e-4, 1e-4, 1e-4]},
            r"radius\[1\] = nan is not finite",
        ),
        (
            {"radius": np.r_[1e-4, -1e-6, 1e-4, 1e-4, 1e-4, 1e-4]},
            r"radius\[1\] = -1e-06 is negative",
        ),
        (
            {"times": [0.0, 10.0, 20.0], "values": [0, 1e-6, 0]},
            r"the history covers 0 \.\. 20 s but the record runs 0 \.\. 25 s",
        ),
        (
            {"times": [0.0, 30.0, 20.0], "values": [0, 1e-6, 0]},
            r"the history's times must be strictly increasing",
        ),
        ({"sigma_force": -1.0}, r"sigma_force\[0\] = -1\.0 must be positive"),
        ({"sigma_radius": 1e-6, "radius": None}, "sigma_radius given without its column"),
        ({"control": "speed"}, "control must be 'displacement' or 'load'"),
    ],
)
def test_bad_cycle_records_give_one_clear_line(kwargs, match):
    """Issue 48: a measured cycle is checked where it is built, each fault named."""
    record = {"time": _RECORD, "force": np.zeros(6), "radius": np.full(6, 1e-4)}
    record |= {"times": APPROACH[0], "values": APPROACH[1]}
    record |= kwargs
    with pytest.raises(ValueError, match=match) as caught:
        jj.CycleData(record.pop("time"), record.pop("force"), record.pop("radius"), **record)
    assert "\n" not in str(caught.value) and str(caught.value).startswith("CycleData: ")


def test_a_measured_cycle_keeps_what_was_recorded():
    data = jj.CycleData(_RECORD, radius=np.full(6, 1e-4), times=APPROACH[0], values=APPROACH[1],
                        sigma_radius=5e-7)  # fmt: skip
    assert data.force is None and data.sigma_force is None
    np.testing.assert_array_equal(data.sigma_radius, np.full(6, 5e-7))
    assert (
        repr(data) == "CycleData(6 samples over 25 s, radius, displacement control, 4-knot history)"
    )
