import functools
import math

import jax
import jax.numpy as jnp
import mpmath as mp
import numpy as np
import pytest
from helpers import tolerance
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from jax.test_util import check_grads
from reference import dwell_time as mp_dwell_time
from reference import power_law_functional, prony_functional

import jkr_jax as jj

CRACK = {"receding": "opening", "growing": "closing"}


def _cast(model, dtype):
    return jax.tree.map(lambda x: jnp.asarray(x, dtype), model)


def _mp_g_eff(contact, psi):
    """G_eff/w from mpmath normalised functionals psi(kind, t) at t_r."""

    def g(t):
        if contact == "receding":
            return 1 / psi("opening", t)
        return psi("coupling", t) ** 2 / psi("closing", t)

    return g


@functools.cache
def _three_element_reference(k, contact):
    v_hat = np.logspace(-10, 10, 21)  # V T / eps0, with T = 1 and eps0 = 1

    def psi(kind, t):
        return prony_functional(kind, k, [1 - k], [1.0], t)

    t_r, g = [], []
    with mp.workdps(40):
        for V in v_hat:
            t = mp_dwell_time(lambda s: psi(CRACK[contact], s), k * 1.0, V, k)
            t_r.append(float(t))
            g.append(float(_mp_g_eff(contact, psi)(t)))
    return v_hat, np.array(t_r), np.array(g)


@pytest.mark.parametrize("contact", ["receding", "growing"])
@pytest.mark.parametrize("k", [1e-4, 0.01, 0.5, 0.9])
def test_three_element_dwell_time_and_g_eff_match_mpmath(k, contact, dtype):
    v_hat, t_want, g_want = _three_element_reference(k, contact)
    model = _cast(jj.ThreeElement(k, 1.0), dtype)
    V = jnp.asarray(v_hat, dtype)
    eps0 = jnp.asarray(1.0, dtype)
    response = jj.edge_response(model, V, eps0=eps0, contact=contact)
    assert bool(jnp.all(response.converged))
    assert response.g_eff.dtype == dtype
    tol = tolerance(dtype, 1e-10, 1e-4)
    np.testing.assert_allclose(response.dwell_time, t_want, rtol=tol)
    np.testing.assert_allclose(response.g_eff, g_want, rtol=tol)
    t_r = jj.dwell_time(model, V, eps0=eps0, crack=CRACK[contact])
    np.testing.assert_allclose(t_r, t_want, rtol=tol)


def test_eps_inf_and_eps0_give_the_same_answer_from_one_compiled_solve():
    model = jj.ThreeElement(0.02, 3.0)
    V = jnp.logspace(-6, 6, 13)
    seen, listen = _traces("_edge_core")
    for contact in ["receding", "growing"]:
        a = jj.g_eff(model, V, eps0=2.0, contact=contact)
        jax.monitoring.register_event_duration_secs_listener(listen)
        try:  # which length was given is traced, not a new program
            b = jj.g_eff(model, V, eps_inf=0.04, contact=contact)
        finally:
            jax.monitoring.unregister_event_duration_listener(listen)
        np.testing.assert_allclose(a, b, rtol=1e-13)
    assert not seen


@pytest.mark.parametrize("contact", ["receding", "growing"])
def test_prony_over_24_decades_matches_mpmath(contact):
    c = [0.25, 0.125, 0.25, 0.25, 0.125 - 2.0**-12]
    tau = [1e-12, 1e-6, 1.0, 1e6, 1e12]
    k = float(1 - mp.fsum(c))
    model = jj.Prony(jnp.asarray(c), jnp.asarray(tau))
    V = np.logspace(-14, 14, 15)
    got = jj.edge_response(model, jnp.asarray(V), eps_inf=1e-3, contact=contact)

    def psi(kind, t):
        return prony_functional(kind, k, c, tau, t)

    with mp.workdps(40):
        t_want = [mp_dwell_time(lambda s: psi(CRACK[contact], s), 1e-3, v, k) for v in V]
        g_want = [float(_mp_g_eff(contact, psi)(t)) for t in t_want]
    np.testing.assert_allclose(got.dwell_time, [float(t) for t in t_want], rtol=1e-10)
    np.testing.assert_allclose(got.g_eff, g_want, rtol=1e-10)


@pytest.mark.parametrize("contact", ["receding", "growing"])
def test_power_law_g_eff_matches_mpmath(contact):
    k, T, n = 0.01, 1.0, 0.5
    model = jj.PowerLaw(k, T, n)
    V = np.logspace(-6, 6, 5)

    def psi(kind, t):
        return power_law_functional(kind, k, T, n, t)

    with mp.workdps(20):
        t_want = [mp_dwell_time(lambda s: psi(CRACK[contact], s), k, v, k) for v in V]
        g_want = [float(_mp_g_eff(contact, psi)(t)) for t in t_want]
    got = jj.g_eff(model, jnp.asarray(V), eps0=1.0, contact=contact)
    np.testing.assert_allclose(got, g_want, rtol=1e-8)


def test_paper_limits_and_transition_k001():
    model = jj.ThreeElement(0.01, 1.0)
    V = jnp.logspace(-6, 6, 241)
    receding = jj.g_eff(model, V, eps0=1.0, contact="receding")
    growing = jj.g_eff(model, V, eps0=1.0, contact="growing")
    assert float(receding[0]) == pytest.approx(1.0, rel=1e-3)
    assert float(receding[-1]) == pytest.approx(100.0, rel=1e-3)
    assert float(growing[0]) == pytest.approx(1.0, rel=1e-3)
    assert float(growing[-1]) == pytest.approx(0.01, rel=1e-3)
    # geometric mid-points of the transitions sit near V T / eps0 ~ 1
    mid_receding = float(V[jnp.argmin(jnp.abs(jnp.log(receding) - jnp.log(10.0)))])
    mid_growing = float(V[jnp.argmin(jnp.abs(jnp.log(growing) - jnp.log(0.1)))])
    assert 0.05 < mid_receding < 5 and 0.05 < mid_growing < 5


def test_zone_sizes_collapse_under_a_factor_two_velocity_rescaling():
    model = jj.ThreeElement(0.01, 1.0)
    V = jnp.logspace(-4, 4, 161)
    opening = jj.zone_size(model, V, eps0=1.0, contact="receding")
    ends = jj.zone_size(model, jnp.asarray([1e-8, 1e8]), eps0=1.0)
    np.testing.assert_allclose(ends, [0.01, 1.0], rtol=1e-5)  # k eps0 slow, eps0 fast

    def mismatch(factor):
        closing = jj.zone_size(model, factor * V, eps0=1.0, contact="growing")
        return float(jnp.max(jnp.abs(jnp.log(opening / closing))))

    factors = np.logspace(-1, 1, 81)
    best = factors[np.argmin([mismatch(f) for f in factors])]
    assert 1.5 < best < 3.0
    assert mismatch(best) < 0.1 < 0.25 < mismatch(1.0)


def test_coupling_coefficients():
    model = jj.ThreeElement(0.01, 1.0, E_inf=4.0)
    V = jnp.logspace(-6, 6, 25)
    growing = jj.coupling(model, V, eps0=1.0, contact="growing")
    receding = jj.coupling(model, V, eps0=1.0, contact="receding")
    np.testing.assert_allclose(receding, 0.5)  # 2/E_inf
    assert float(growing[0]) == pytest.approx(0.5, rel=1e-3)
    assert float(growing[-1]) == pytest.approx(0.5 * 0.01, rel=1e-3)  # 2/E_0
    r = jj.edge_response(model, V, eps0=1.0, contact="growing")
    np.testing.assert_allclose(r.coupling, jj.phi0(model, r.dwell_time), rtol=1e-13)


def test_creep_function_approximation_agrees_at_short_dwell_times_only():
    model = jj.ThreeElement(0.01, 1.0)
    fast, slow = jnp.asarray([1e3, 1e4]), jnp.asarray([1e-2, 3e-2])
    for V, close in [(fast, True), (slow, False)]:
        exact = jj.g_eff(model, V, eps0=1.0)
        approx = jj.g_eff_creep_approximation(model, V, eps0=1.0, p=1 / 3)
        gap = float(jnp.max(jnp.abs(approx / exact - 1)))
        assert (gap < 1e-3) if close else (gap > 0.05)
    # p is a real knob, and the growing form is E_inf phi(p t_r) / 2
    quarter = jj.g_eff_creep_approximation(model, fast, eps0=1.0, p=0.25)
    assert float(jnp.max(jnp.abs(quarter / jj.g_eff(model, fast, eps0=1.0) - 1))) > 1e-3
    # both forms against an independent solve of their dwell-time equation
    # V t ψ(p t) = k ε0 (ψ = E_inf φ/2 of the three-element solid, Brent in ln t)
    from scipy.optimize import brentq

    def psi(t):
        return 1.0 - (1.0 - 0.01) * math.exp(-t)

    for V in [1e-2, 1.0, 1e3]:
        s = brentq(lambda s: math.log(V) + s + math.log(psi(math.exp(s) / 3)) - math.log(0.01),
                   -60.0, 60.0, xtol=1e-14)  # fmt: skip
        expected = psi(math.exp(s) / 3)
        grow = jj.g_eff_creep_approximation(model, V, eps0=1.0, contact="growing")
        recede = jj.g_eff_creep_approximation(model, V, eps0=1.0)
        assert float(grow) == pytest.approx(expected, rel=1e-9)  # E_inf φ(p t_r)/2
        assert float(recede) == pytest.approx(1.0 / expected, rel=1e-9)  # 2/(E_inf φ(p t_r))


# --- properties over random spectra -------------------------------------------------


@st.composite
def prony_models(draw):
    n = draw(st.integers(1, 5))
    log_tau = draw(st.lists(st.floats(-10, 10), min_size=n, max_size=n))
    raw = draw(st.lists(st.floats(0.01, 1.0), min_size=n, max_size=n))
    k = draw(st.floats(1e-4, 0.95))
    c = (1 - k) * np.asarray(raw) / np.sum(raw)
    return jj.Prony(jnp.asarray(c), jnp.asarray(10.0 ** np.asarray(log_tau)))


V_GRID = jnp.logspace(-14, 14, 57)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(prony_models())
def test_bounds_monotonicity_and_dwell_identity(model):
    k = float(model.k)
    for contact, crack in CRACK.items():
        r = jj.edge_response(model, V_GRID, eps_inf=1.0, contact=contact)
        assert bool(jnp.all(r.converged))
        g = np.asarray(r.g_eff)
        if contact == "receding":
            assert np.all((g >= 1 - 1e-12) & (g <= (1 + 1e-12) / k))
            assert np.all(np.diff(g) >= -1e-12 * g[1:])
        else:
            assert np.all((g >= k * (1 - 1e-12)) & (g <= 1 + 1e-12))
            assert np.all(np.diff(g) <= 1e-12 * g[1:])
        t = np.asarray(r.dwell_time)
        L = 1.0 / np.asarray(V_GRID)
        assert np.all((t >= L * (1 - 1e-12)) & (t <= L / k * (1 + 1e-12)))
        assert np.all(np.diff(t) < 0)
        # the dwell-time equation itself: V t_r phi1(t_r) = phi(inf) eps_inf
        phi1 = jj.phi1_opening if crack == "opening" else jj.phi1_closing
        lhs = V_GRID * r.dwell_time * phi1(model, r.dwell_time)
        np.testing.assert_allclose(lhs, 2.0 / model.E_inf, rtol=1e-12)
        # zone size from eps_inf (slow) to eps0 = eps_inf/k (fast), V = eps / t_r
        np.testing.assert_allclose(r.zone_size, V_GRID * r.dwell_time, rtol=1e-13)


@settings(max_examples=20, deadline=None)
@given(st.floats(1e-12, 1e-3), st.floats(-8, 8))
def test_nearly_elastic_material_has_no_rate_effect(deficit, log_tau):
    model = jj.Prony(jnp.asarray([deficit]), jnp.asarray([10.0**log_tau]))
    for contact in CRACK:
        g = jj.g_eff(model, V_GRID, eps0=1.0, contact=contact)
        np.testing.assert_allclose(g, 1.0, rtol=2 * deficit)


def test_elastic_limit_k_equal_one_is_allowed():
    model = jj.ThreeElement(1.0, 1.0)
    for contact in CRACK:
        np.testing.assert_array_equal(jj.g_eff(model, V_GRID, eps0=1.0, contact=contact), 1.0)
    np.testing.assert_allclose(jj.dwell_time(model, V_GRID, eps0=1.0), 1.0 / V_GRID, rtol=1e-15)


# --- gradients ----------------------------------------------------------------------


def _g(model_fn, contact):
    def f(params, V):
        return jj.g_eff(model_fn(*params), V, eps0=1.3, contact=contact)

    return f


GRAD_CASES = {
    "three_element": (lambda k, T, E: jj.ThreeElement(k, T, E), (0.05, 2.0, 1.5)),
    # retardation times enter as ln tau so one finite-difference step suits them all
    "prony": (
        lambda c, log_tau, E: jj.Prony(c, jnp.exp(log_tau), E),
        (jnp.asarray([0.3, 0.4, 0.2]), jnp.log(jnp.asarray([1e-3, 1.0, 1e3])), 2.0),
    ),
    "power_law": (lambda k, T, n: jj.PowerLaw(k, T, n), (0.05, 1.0, 0.7)),
    "log_normal": (
        lambda c, log_tau, s: jj.LogNormalSpectrum(c, jnp.exp(log_tau), s, order=8, panels=8),
        (jnp.asarray([0.5, 0.4]), jnp.log(jnp.asarray([1e-2, 10.0])), jnp.asarray([1.0, 0.5])),
    ),
}


@pytest.mark.parametrize("contact", ["receding", "growing"])
@pytest.mark.parametrize("name", GRAD_CASES)
def test_gradients_through_the_root_solve_match_finite_differences(name, contact):
    model_fn, params = GRAD_CASES[name]
    params = tuple(jnp.asarray(p, jnp.float64) for p in params)
    f = _g(model_fn, contact)
    V = jnp.asarray([0.03, 1.0, 40.0])
    # second order (fwd-over-rev included) once: the recursion is the same for both contacts
    order = 2 if (name, contact) == ("three_element", "receding") else 1
    check_grads(f, (params, V), order=order, modes=("fwd", "rev"), atol=1e-6, rtol=1e-6, eps=1e-6)


def test_dwell_time_gradient_matches_implicit_function_theorem():
    # d t_r / dV = -t_r / (V (1 + t phi1'/phi1)) from differentiating V t phi1(t) = const
    model = jj.ThreeElement(0.01, 1.0)
    V = jnp.asarray(0.7)
    t = jj.dwell_time(model, V, eps0=1.0)
    dt_dV = jax.grad(lambda v: jj.dwell_time(model, v, eps0=1.0))(V)
    slope = jax.grad(lambda s: jnp.log(jj.phi1_opening(model, jnp.exp(s))))(jnp.log(t))
    assert float(dt_dV) == pytest.approx(float(-t / (V * (1 + slope))), rel=1e-12)


def test_creep_function_parameters_get_gradients():
    def psi(t, p):
        return 1.0 - (1.0 - p["k"]) * jnp.exp(-((t / p["T"]) ** p["beta"]))

    def f(params):
        # eps_inf, not eps0: eps0 needs dk/dparams = d psi(0)/dparams, and (t/T)**beta
        # has no finite beta-derivative at t = 0
        model = jj.CreepFunction(psi, params)
        return jnp.sum(jj.g_eff(model, jnp.asarray([0.1, 10.0]), eps_inf=0.05))

    params = {"k": jnp.asarray(0.05), "T": jnp.asarray(1.0), "beta": jnp.asarray(0.6)}
    check_grads(f, (params,), order=1, modes=("rev",), atol=1e-5, rtol=1e-5, eps=1e-6)


@pytest.mark.parametrize("k", [1e-6, 1 - 1e-6])
def test_values_and_gradients_are_finite_at_the_extremes(k, dtype):
    V = jnp.asarray(np.logspace(-12, 12, 49), dtype)
    tau = jnp.asarray(np.logspace(-12, 12, 4), dtype)
    c = jnp.full((4,), (1 - k) / 4, dtype)
    eps0 = jnp.asarray(1.0, dtype)
    for contact in CRACK:

        def loss(c, tau, V):
            return jnp.sum(jnp.log(jj.g_eff(jj.Prony(c, tau), V, eps0=eps0, contact=contact)))

        value = loss(c, tau, V)
        grads = jax.grad(loss, argnums=(0, 1, 2))(c, tau, V)
        assert np.isfinite(float(value))
        for g in grads:
            assert np.all(np.isfinite(np.asarray(g))), (contact, g)

        def loss3(k_, T, V):
            model = jj.ThreeElement(k_, T)
            return jnp.sum(jj.g_eff(model, V, eps0=eps0, contact=contact))

        for T in [1e-12, 1e12]:
            grads = jax.grad(loss3, argnums=(0, 1, 2))(
                jnp.asarray(k, dtype), jnp.asarray(T, dtype), V
            )
            for g in grads:
                assert np.all(np.isfinite(np.asarray(g))), (contact, T, g)


# --- bad input ----------------------------------------------------------------------


@pytest.mark.parametrize(
    "make,match",
    [
        (lambda: jj.ThreeElement(0.0, 1.0), r"k must lie in \(0, 1\]; got k = 0.0"),
        (lambda: jj.ThreeElement(1.5, 1.0), "got k = 1.5"),
        (lambda: jj.ThreeElement(jnp.nan, 1.0), "got k = nan"),
        (lambda: jj.ThreeElement(0.1, -2.0), "T must be positive and finite; got T = -2.0"),
        (lambda: jj.ThreeElement(0.1, 1.0, E_inf=0.0), "E_inf"),
        (lambda: jj.Prony(jnp.asarray([0.6, 0.5]), jnp.asarray([1.0, 2.0])), r"sum\(c\)"),
        (lambda: jj.Prony(jnp.asarray([0.6, -0.1]), jnp.asarray([1.0, 2.0])), r"c\[1\] = -0.1"),
        (lambda: jj.Prony(jnp.asarray([0.1, 0.2]), jnp.asarray([1.0, 0.0])), r"tau\[1\] = 0.0"),
        (lambda: jj.Prony(jnp.asarray([0.1, 0.2]), jnp.asarray([1.0])), "same length"),
        (lambda: jj.PowerLaw(0.1, 1.0, -1.0), "n must be positive"),
        (
            lambda: jj.LogNormalSpectrum(
                jnp.asarray([0.1]), jnp.asarray([1.0]), jnp.asarray([0.0])
            ),
            "sigma",
        ),
    ],
)
def test_bad_model_parameters_raise_naming_the_value(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_bad_call_arguments_raise_clear_errors():
    model = jj.ThreeElement(0.01, 1.0)
    with pytest.raises(ValueError, match=r"V must be positive and finite; got V\[1\] = -1.0"):
        jj.g_eff(model, jnp.asarray([1.0, -1.0]), eps0=1.0)
    with pytest.raises(ValueError, match="V = 0.0"):
        jj.g_eff(model, 0.0, eps0=1.0)
    with pytest.raises(ValueError, match="nan"):
        jj.dwell_time(model, jnp.asarray([jnp.nan]), eps0=1.0)
    with pytest.raises(ValueError, match="eps0 must be positive"):
        jj.g_eff(model, 1.0, eps0=-1.0)
    with pytest.raises(ValueError, match="exactly one length"):
        jj.g_eff(model, 1.0)
    with pytest.raises(ValueError, match="exactly one length"):
        jj.g_eff(model, 1.0, eps0=1.0, eps_inf=0.01)
    with pytest.raises(ValueError, match="contact must be"):
        jj.g_eff(model, 1.0, eps0=1.0, contact="sideways")
    with pytest.raises(ValueError, match="crack must be"):
        jj.dwell_time(model, 1.0, eps0=1.0, crack="receding")
    with pytest.raises(ValueError, match="do not broadcast"):
        jj.g_eff(model, jnp.ones(3), eps0=jnp.ones(2))
    with pytest.raises(ValueError, match="max_steps"):
        jj.g_eff(model, 1.0, eps0=1.0, solver=jj.DwellSolver(max_steps=0))
    with pytest.raises(TypeError, match="creep model"):
        jj.g_eff("rubber", 1.0, eps0=1.0)


def test_too_few_steps_is_reported_not_returned_as_garbage():
    model = jj.ThreeElement(1e-4, 1.0)
    V = jnp.logspace(-3, 3, 7)
    with pytest.raises(RuntimeError, match="did not converge"):
        jj.g_eff(model, V, eps0=1.0, solver=jj.DwellSolver(max_steps=1))
    r = jj.edge_response(model, V, eps0=1.0, solver=jj.DwellSolver(max_steps=1))
    assert not bool(jnp.all(r.converged))


def test_inside_jit_bad_input_gives_finite_flagged_results():
    @jax.jit
    def f(k, V):
        return jj.edge_response(jj.ThreeElement(k, 1.0), V, eps0=1.0)

    r = f(jnp.asarray(0.01), jnp.asarray([1.0, -1.0, jnp.nan, jnp.inf]))
    np.testing.assert_array_equal(r.converged, [True, False, False, False])
    for leaf in (r.g_eff, r.dwell_time, r.zone_size, r.coupling):
        assert np.all(np.isfinite(np.asarray(leaf)))
    r = f(jnp.asarray(-0.5), jnp.asarray([1.0]))
    assert not bool(r.converged[0]) and np.all(np.isfinite(np.asarray(r.g_eff)))
    grads = jax.grad(lambda k: jnp.sum(f(k, jnp.asarray([1.0, -1.0])).g_eff))(jnp.asarray(0.01))
    assert np.isfinite(float(grads))


def test_a_jitted_function_of_constants_gives_the_eager_values():
    """Inside ``jax.jit`` with the model and the velocities closed over (no traced
    argument), the padded eager path's results are traced: they are sliced in the
    program, not converted on the host (a TracerArrayConversionError before)."""
    model = jj.Prony(jnp.asarray([0.3, 0.4, 0.2]), jnp.asarray([1e-3, 1.0, 1e3]))
    V, t = jnp.logspace(-4, 4, 37), jnp.logspace(-3, 3, 11)
    g = jax.jit(lambda: jj.g_eff(model, V, eps0=1.0, contact="growing"))()
    phi1 = jax.jit(lambda: jj.phi1_opening(model, t))()
    np.testing.assert_allclose(g, jj.g_eff(model, V, eps0=1.0, contact="growing"), rtol=1e-13)
    np.testing.assert_allclose(phi1, jj.phi1_opening(model, t), rtol=1e-13)


def test_vmap_over_velocities_and_models():
    model = jj.ThreeElement(0.01, 1.0)
    V = jnp.logspace(-3, 3, 9)
    direct = jj.g_eff(model, V, eps0=1.0)
    mapped = jax.vmap(lambda v: jj.edge_response(model, v, eps0=1.0).g_eff)(V)
    np.testing.assert_allclose(mapped, direct, rtol=1e-14)
    ks = jnp.asarray([0.01, 0.1, 0.5])
    per_k = jax.vmap(lambda k: jj.edge_response(jj.ThreeElement(k, 1.0), V, eps0=1.0).g_eff)(ks)
    for i, k in enumerate(ks):
        np.testing.assert_allclose(per_k[i], jj.g_eff(jj.ThreeElement(k, 1.0), V, eps0=1.0))


@pytest.mark.parametrize("name", ["three_element", "power_law"])
def test_large_batches_presolve_in_float32_to_the_same_roots(name):
    # the float32 pre-solve + Halley polish (the default from PRESOLVE_FROM lanes,
    # counted over a vmap too) against the plain float64 Newton solve, both cracks
    from jkr_jax import _dwell
    from jkr_jax._functionals import DEFAULT_QUADRATURE

    model_fn, params = GRAD_CASES[name]
    model = model_fn(*(jnp.asarray(p, jnp.float64) for p in params))
    n = _dwell.PRESOLVE_FROM
    log_L = jnp.linspace(-30.0, 30.0, n)  # L = eps_inf / V over 26 decades
    growing = jnp.arange(n) % 3 == 0

    def solve(presolve, log_L, growing):
        cfg = _dwell.SolverConfig("mixed", DEFAULT_QUADRATURE, 16, None, presolve=presolve)
        sigma, error = _dwell.solve_log_dwell(cfg, model, log_L, growing)
        return sigma, _dwell.converged(cfg, sigma, error, log_L)

    @jax.jit
    def roots():  # one program
        auto = jax.vmap(lambda x, g: solve(None, x, g))  # a vmap counts the whole batch
        small = (log_L[:8], growing[:8])
        return {
            "pre": solve(True, log_L, growing),
            "plain": solve(False, log_L, growing),
            "auto": auto(log_L, growing),
            "small plain": solve(False, *small),
            "small auto": solve(None, *small),
        }

    got = roots()
    assert all(bool(jnp.all(ok)) for _, ok in got.values())
    sigma = {key: np.asarray(s) for key, (s, _) in got.items()}
    ln_t_r = {key: np.asarray(log_L[: s.size]) + s for key, s in sigma.items()}
    np.testing.assert_allclose(ln_t_r["pre"], ln_t_r["plain"], rtol=0, atol=4e-15 * 34)
    # the two paths differ at rounding level, which shows which one each default took
    assert np.any(sigma["pre"] != sigma["plain"])
    np.testing.assert_array_equal(sigma["auto"], sigma["pre"])
    np.testing.assert_array_equal(sigma["small auto"], sigma["small plain"])


@pytest.mark.parametrize("name", ["prony", "power_law"])
def test_a_warm_start_finds_the_same_roots_and_gradients(name):
    # the fit's solves start from the previous point's dwell times: whatever the
    # guess (near the root, far, at or outside the bracket), the same root to the
    # solver's tolerance; a guess with a non-finite lane is the cold solve itself;
    # derivatives do not depend on the guess; a vmap over materials takes it along
    from jkr_jax import _dwell
    from jkr_jax._adhesion import edge_mixed
    from jkr_jax._functionals import DEFAULT_QUADRATURE

    model_fn, params = GRAD_CASES[name]
    params = tuple(jnp.asarray(p, jnp.float64) for p in params)
    model = model_fn(*params)
    n = 64
    log_L = jnp.linspace(-30.0, 30.0, n)
    growing = jnp.arange(n) % 3 == 0
    cfg = _dwell.SolverConfig("mixed", DEFAULT_QUADRATURE, 16, None, presolve=False)
    top = -float(jnp.log(model.k))

    @jax.jit
    def roots(start):
        sigma, error = _dwell.solve_log_dwell(cfg, model, log_L, growing, start)
        return sigma, _dwell.converged(cfg, sigma, error, log_L)

    cold, ok = roots(None)
    assert bool(jnp.all(ok))
    wiggle = jnp.where(jnp.arange(n) % 2 == 0, 1.0, -1.0)
    guesses = {f"root {d:+g}": cold + d * wiggle for d in (1e-9, 1e-3, 0.5)}
    guesses |= {"bracket ends": jnp.where(growing, 0.0, top), "outside": cold + 50.0 * wiggle}
    anywhere = np.random.default_rng(7).uniform(-1.0, top + 1.0, (3, n))
    guesses |= {f"anywhere {i}": jnp.asarray(g) for i, g in enumerate(anywhere)}
    for label, start in guesses.items():
        sigma, ok = roots(start)
        assert bool(jnp.all(ok)), label
        np.testing.assert_allclose(sigma + log_L, cold + log_L, rtol=0, atol=4e-15 * 34)
        if label == "root +1e-09":  # another path to the root: rounding shows it was taken
            assert np.any(np.asarray(sigma) != np.asarray(cold))
    partial = guesses["root +0.001"].at[5].set(jnp.nan)
    np.testing.assert_array_equal(np.asarray(roots(partial)[0]), np.asarray(cold))

    V = jnp.exp(-log_L)  # eps_inf = 1: L = 1/V
    t_r = jnp.exp(cold + log_L) * (1.0 + 1e-4 * wiggle)

    def g(params, guess):
        r = edge_mixed(model_fn(*params), V, jnp.asarray(1.0), growing, False, guess=guess)
        return r.g_eff

    got, want = (jax.jacrev(g)(params, guess) for guess in (t_r, None))
    for a, b in zip(jax.tree.leaves(got), jax.tree.leaves(want)):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15)
    if name != "prony":
        return
    scales = jnp.asarray([0.5, 0.8, 1.05])  # three materials, each from its own guess
    batch = jax.vmap(lambda s, tr: g((params[0] * s, *params[1:]), tr))(
        scales, t_r * scales[:, None]
    )
    for i, s in enumerate(scales):
        one = edge_mixed(model_fn(params[0] * s, *params[1:]), V, 1.0, growing, False)
        np.testing.assert_allclose(batch[i], one.g_eff, rtol=1e-13)


@pytest.mark.parametrize("name", GRAD_CASES)
def test_mixed_solve_matches_each_contact_values_and_gradients(name):
    # the fit's one solve for both contacts (fused kernels for exponential modes,
    # per-lane selection otherwise) against the per-contact public path
    from jkr_jax._adhesion import edge_mixed

    model_fn, params = GRAD_CASES[name]
    params = tuple(jnp.asarray(p, jnp.float64) for p in params)
    V = jnp.logspace(-6, 6, 13)
    growing = jnp.arange(13) % 2 == 1

    def mixed(params):
        return edge_mixed(model_fn(*params), V, jnp.asarray(0.7), growing, presolve=False)

    def separate(params):
        r = [jj.edge_response(model_fn(*params), V, eps_inf=0.7, contact=c) for c in CRACK]
        return jax.tree.map(lambda rec, gro: jnp.where(growing, gro, rec), *r)

    got, want = mixed(params), separate(params)
    for field in ("g_eff", "dwell_time", "coupling"):
        np.testing.assert_allclose(getattr(got, field), getattr(want, field), rtol=1e-13)
    assert bool(jnp.all(got.converged))
    if name not in ("prony", "power_law"):  # one fused, one selected path: compile time
        return
    grad = [jax.jacrev(lambda p, f=f: f(p).g_eff)(params) for f in (mixed, separate)]
    for a, b in zip(jax.tree.leaves(grad[0]), jax.tree.leaves(grad[1])):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-13)


def _traces(name):
    """A list that records every trace of the jitted function ``name`` (a new trace is
    a new compiled program; the persistent cache cannot hide it)."""
    seen = []

    def listen(event, duration, **kwargs):
        if event == "/jax/core/compile/jaxpr_trace_duration" and kwargs.get("fun_name") == name:
            seen.append(duration)

    return seen, listen


_SEVEN = np.logspace(-4, 1, 7)


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda m, x: jj.g_eff(m, _SEVEN, eps_inf=x), "_edge_core"),
        (lambda m, x: jj.dwell_time(m, _SEVEN, eps0=x, crack="closing"), "_edge_core"),
        (lambda m, x: jj.phi1_opening(m, x), "_evaluate_core"),
    ],
    ids=["g_eff-eps_inf", "dwell_time-eps0", "phi1-time"],
)
def test_a_new_length_or_time_value_reuses_the_compiled_program(call, name):
    # Python numbers are traced, not held static: a user scanning eps_inf (or a test
    # with several lengths) compiles the solve once, not once per value
    model = jj.ThreeElement(k=0.03, T=2.0)
    seen, listen = _traces(name)
    jax.monitoring.register_event_duration_secs_listener(listen)
    try:
        first = call(model, 0.37)
        traced = len(seen)
        second = [call(model, x) for x in (0.41, 3.0, 1e-5)]
    finally:
        jax.monitoring.unregister_event_duration_listener(listen)
    assert traced <= 1 and len(seen) == traced  # at most the first call compiles
    assert not np.allclose(first, second[0])  # and the value is the new one
    assert np.allclose(call(model, 0.37), first, rtol=0, atol=0)


def test_lane_buckets_bound_the_padding():
    from jkr_jax._runtime._buckets import lane_bucket

    sizes = np.unique(np.geomspace(1, 3e6, 400).astype(int))
    buckets = np.array([lane_bucket(int(n)) for n in sizes])
    assert np.all(buckets >= sizes) and np.all(np.diff(buckets) >= 0)
    assert np.all(buckets[sizes > 64] <= 1.25 * sizes[sizes > 64])
    assert np.all(buckets[sizes <= 64] == 64)  # one program for every small call
    assert lane_bucket(100) == lane_bucket(110) == 112 and lane_bucket(1 << 20) == 1 << 20


def test_an_eager_call_of_a_new_size_in_its_bucket_compiles_no_program_at_all(caplog):
    """Nothing after the solve runs as an eager jax.numpy operation (each would compile
    a one-operation program per new shape, 20-60 ms): a second size is free."""
    import logging

    model = jj.ThreeElement(0.01, 1.0)
    jj.g_eff(model, np.logspace(-3, 3, 13), eps0=1.0, contact="growing")
    with jax.log_compiles(), caplog.at_level(logging.WARNING):
        for fn in (jj.g_eff, jj.zone_size):
            for n in (20, 50):
                value = fn(model, np.logspace(-3, 3, n), eps0=1.0, contact="growing")
                assert value.shape == (n,) and np.all(np.asarray(value) > 0)
    assert not [r.getMessage() for r in caplog.records if "Compiling" in r.getMessage()]


def test_eager_calls_for_pronys_of_nearby_mode_counts_share_one_compilation(caplog):
    """An eager call pads a Prony to a multiple of 4 modes (zero-weight copies of its
    last mode, `mode_padded`): materials of 6, 7 and 8 modes after one of 5 compile
    nothing, and their values are the unpadded material's (under jit nothing is padded)
    to a few ulp."""
    import logging

    V = np.logspace(-4, 4, 30)

    prony = {n: jj.Prony(np.full(n, 0.9 / n), np.logspace(-3, 3, n)) for n in (5, 6, 7, 8)}
    for contact in CRACK:
        jj.g_eff(prony[5], V, eps0=1.0, contact=contact)
    jj.storage_modulus(prony[5], V)
    with jax.log_compiles(), caplog.at_level(logging.WARNING):
        eager = {
            (n, c): jj.g_eff(prony[n], V, eps0=1.0, contact=c) for n in (6, 7, 8) for c in CRACK
        }
        storage = jj.storage_modulus(prony[7], V)
    assert not [r.getMessage() for r in caplog.records if "Compiling" in r.getMessage()]
    for (n, contact), value in eager.items():
        exact = jax.jit(lambda m, contact=contact: jj.g_eff(m, V, eps0=1.0, contact=contact))
        np.testing.assert_allclose(value, exact(prony[n]), rtol=1e-14)
    exact = jax.jit(lambda m: jj.storage_modulus(m, jnp.asarray(V)))(prony[7])
    np.testing.assert_allclose(storage, exact, rtol=1e-14)


def test_eager_calls_of_nearby_sizes_share_one_compilation_and_match_the_unpadded(caplog):
    """An eager call is padded to a lane bucket: a second size in the same bucket
    compiles nothing, and the values (of every shape) are those of the solve at the
    exact shape, bit for bit."""
    import logging

    from jkr_jax import _adhesion
    from jkr_jax._creep import mode_padded

    model = jj.Prony(c=jnp.asarray([0.3, 0.4, 0.25]), tau=jnp.asarray([1e-5, 1e-2, 10.0]))
    first = jj.edge_response(model, np.logspace(-9, 2, 100), eps_inf=1e-6, contact="growing")
    V = np.logspace(-9, 2, 110).reshape(2, 55)
    with jax.log_compiles(), caplog.at_level(logging.WARNING):
        again = jj.edge_response(model, V, eps_inf=1e-6, contact="growing")
    assert not [r for r in caplog.records if "_edge_core" in r.getMessage()]
    assert first.g_eff.shape == (100,) and again.g_eff.shape == (2, 55)
    cfg = _adhesion.SolverConfig("closing", _adhesion.DEFAULT_QUADRATURE, 16, None)
    exact = _adhesion._edge_core(  # of the material as the eager call pads it, to 4 modes
        cfg, "growing", mode_padded(model), jnp.asarray(V), jnp.asarray(1e-6), jnp.asarray(True)
    )
    for field in ("dwell_time", "zone_size", "coupling", "g_eff", "converged", "valid"):
        np.testing.assert_array_equal(getattr(again, field), getattr(exact, field))
        assert getattr(again, field).dtype == getattr(exact, field).dtype
    # broadcasting of V against an array length, and a float32 model with Python
    # scalars, keep their shapes and dtypes
    g = jj.g_eff(model, np.logspace(-9, 2, 12).reshape(3, 4), eps_inf=np.full((2, 1, 1), 1e-6))
    assert g.shape == (2, 3, 4)
    m32 = jj.ThreeElement(k=jnp.float32(0.1), T=jnp.float32(1.0))
    assert jj.g_eff(m32, np.logspace(-3, 3, 7, dtype=np.float32), eps0=1.0).dtype == jnp.float32


def test_the_old_solve_keywords_still_work_with_a_warning():
    """``quadrature=``, ``max_steps=``, ``rtol=`` are `DwellSolver` fields now; for one
    release each public edge function still takes them, with a DeprecationWarning."""
    model = jj.ThreeElement(k=0.01, T=1.0)
    V = np.logspace(-3, 3, 7)
    new = jj.edge_response(model, V, eps0=1.0, solver=jj.DwellSolver(max_steps=20, rtol=1e-12))
    for function in (jj.edge_response, jj.g_eff, jj.zone_size, jj.coupling, jj.dwell_time):
        name = function.__name__
        with pytest.warns(DeprecationWarning) as record:
            old = function(model, V, eps0=1.0, max_steps=20, rtol=1e-12)
        assert sorted(str(w.message).split(" is ")[0] for w in record) == [
            f"{name}(max_steps=...)",
            f"{name}(rtol=...)",
        ]
        field = new if name == "edge_response" else getattr(new, name)
        np.testing.assert_array_equal(
            np.asarray(old.g_eff if name == "edge_response" else old),
            np.asarray(field.g_eff if name == "edge_response" else field),
        )
    with pytest.raises(TypeError, match="solver must be a DwellSolver"):
        jj.g_eff(model, V, eps0=1.0, solver=jj.TimeQuadrature())
    with pytest.raises(TypeError, match=r"unexpected keyword argument\(s\) \['max_step'\]"):
        jj.g_eff(model, V, eps0=1.0, max_step=3)
    with pytest.raises(TypeError, match="quadrature must be a TimeQuadrature"):
        jj.DwellSolver(quadrature=16)
    with pytest.raises(ValueError, match="rtol must be positive, got -1"):
        jj.DwellSolver(rtol=-1.0)
