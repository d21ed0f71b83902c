"""Cohesive zones: weights, Dugdale kernels, functionals and solves under each zone."""

import functools

import jax
import jax.numpy as jnp
import mpmath as mp
import numpy as np
import pytest
from helpers import tolerance
from jax.test_util import check_grads

import jkr_jax as jj
from jkr_jax._functionals import normalised_functional
from jkr_jax._quadrature import TimeQuadrature
from jkr_jax._zone import ZONE_KINDS, check_zone, dugdale_complement

ZONES = [jj.DoubleHertz(), jj.Dugdale()]
ZONE_IDS = ["double-hertz", "dugdale"]


def _weight_mp(zone, kind, u):
    """The weights written out independently of the library (mpmath)."""
    if isinstance(zone, jj.DoubleHertz):
        return {"coupling": 1, "opening": 2 * (1 - u), "closing": 2 * u}[kind]
    coupling = 1 / (2 * mp.sqrt(1 - u))
    opening = mp.log((1 + mp.sqrt(1 - u)) / mp.sqrt(u))  # artanh √(1−u), finite for u > 0
    return {"coupling": coupling, "opening": opening, "closing": 2 * coupling - opening}[kind]


def _integral_mp(f, zone):
    # the Dugdale weights are singular at u = 0 (log) and u = 1 (inverse square root)
    return mp.quad(f, [0, mp.mpf(1) / 2, 1])


@pytest.mark.parametrize("zone", ZONES, ids=ZONE_IDS)
@pytest.mark.parametrize("kind", ZONE_KINDS)
def test_weights_integrate_to_one_and_rules_agree(zone, kind):
    with mp.workdps(30):  # local: a global dps leaks into later tests
        total = _integral_mp(lambda u: _weight_mp(zone, kind, u), zone)
        assert abs(total - 1) < 1e-15  # tanh-sinh at the inverse square root: ~1e-17
        assert abs(zone.weight_integral(kind, 1.0) - 1.0) < 1e-15
        u, w = TimeQuadrature().rule(kind, zone)
        assert np.all((u > 0) & (u < 1))
        assert abs(w.sum() - 1.0) < 1e-13
        # the host weights are the mpmath ones
        for v in (1e-9, 0.3, 0.9, 0.999):
            want = float(_weight_mp(zone, kind, mp.mpf(v)))
            assert abs(float(zone.weight(kind, v)) / want - 1) < 1e-12
        # the sliver integral next to u = 0 is exact
        a = 1e-7
        want = float(mp.quad(lambda s: _weight_mp(zone, kind, s), [0, a]))
        assert abs(zone.weight_integral(kind, a) / want - 1) < 1e-12


@pytest.mark.parametrize(
    "zone,means",
    [(jj.DoubleHertz(), (1 / 2, 1 / 3, 2 / 3)), (jj.Dugdale(), (2 / 3, 1 / 3, 1.0))],
    ids=ZONE_IDS,
)
def test_mean_lags_give_the_short_time_limits(zone, means):
    # φ_F(t) ≈ φ(<u>_F t) at short times: the first moments of the weights
    with mp.workdps(30):  # local: a global dps leaks into later tests
        for kind, mean in zip(ZONE_KINDS, means):
            got = _integral_mp(lambda u: u * _weight_mp(zone, kind, u), zone)
            assert abs(got - mean) < 1e-15, (kind, got)
        # and the identity W_cl = 2 W_0 − W_op
        u = np.linspace(0.01, 0.99, 9)
        assert np.allclose(
            zone.weight("closing", u), 2 * zone.weight("coupling", u) - zone.weight("opening", u)
        )


def test_dugdale_overshoot_is_the_negative_part_of_the_closing_weight():
    with mp.workdps(30):  # local: a global dps leaks into later tests
        zone = jj.Dugdale()
        root = mp.findroot(lambda u: _weight_mp(zone, "closing", u), 0.3)
        want = -mp.quad(lambda u: _weight_mp(zone, "closing", u), [0, root])
        assert abs(zone.overshoot - float(want)) < 1e-13
        assert jj.DoubleHertz().overshoot == 0.0


def _dugdale_mp(kind, x):
    """``1 − K_F(x)`` from the definition ``∫ W_F(u)(1 − e^{−xu}) du`` (mpmath)."""
    x = mp.mpf(x)
    zone = jj.Dugdale()
    ends = {mp.mpf(0), mp.mpf(1) / 2, mp.mpf(1)}
    points = sorted(ends | {min(c / x, mp.mpf(1) / 4) for c in (1, 30)})
    return mp.quad(lambda u: _weight_mp(zone, kind, u) * -mp.expm1(-x * u), points)


def _dugdale_closed_mp(kind, x):
    """The same from ``K_0 = ₁F₁(1; 3/2; −x)`` and ``K_op = ₂F₂(1, 1; 3/2, 2; −x)``."""
    k0, kop = mp.hyp1f1(1, 1.5, -x), mp.hyp2f2(1, 1, 1.5, 2, -x)
    return {"coupling": 1 - k0, "opening": 1 - kop, "closing": 1 - 2 * k0 + kop}[kind]


# t/τ over 24 decades, every branch switch (1 and 40) and the closing maximum (6.2)
_X = np.concatenate([np.logspace(-12, 12, 13), [0.5, 0.999, 1.001, 3.0, 39.99, 40.01, 6.2, 1e3]])


@functools.cache
def _references(kind):
    """``1 − K`` at `_X` from the definition and from the closed forms (mpmath)."""
    with mp.workdps(25):  # local: a global dps leaks into later tests
        return tuple(
            np.array([float(reference(kind, mp.mpf(float(v)))) for v in _X])
            for reference in (_dugdale_mp, _dugdale_closed_mp)
        )


@pytest.mark.parametrize("kind", ZONE_KINDS)
def test_dugdale_kernels_match_mpmath_definitions(kind, dtype):
    x = _X.astype(np.dtype(dtype))
    got = np.asarray(dugdale_complement(kind, jnp.asarray(x, dtype)), np.float64)
    for reference, want in zip(("definition", "closed form"), _references(kind)):
        rel = np.abs(got / want - 1)
        assert rel.max() < tolerance(dtype, 1e-13, 1e-6), (reference, x[rel.argmax()], rel.max())


@pytest.mark.parametrize("kind", ZONE_KINDS)
def test_dugdale_kernels_have_finite_derivatives_everywhere(kind, dtype):
    x = jnp.asarray([0.0, 1e-30, 0.5, 1.0, 39.999, 40.0, 1e10, 1e30, jnp.inf], dtype)
    d = jax.vmap(jax.grad(lambda v: dugdale_complement(kind, v)))(x)
    assert np.all(np.isfinite(np.asarray(d)))
    # slope across the branch switches: the centred difference of the value
    for v in (1.0, 40.0):
        h = 1e-6 * v
        fd = (dugdale_complement(kind, v + h) - dugdale_complement(kind, v - h)) / (2 * h)
        assert abs(float(jax.grad(lambda y: dugdale_complement(kind, y))(v)) - float(fd)) < 1e-8


def test_zone_names_and_errors():
    assert check_zone("Dugdale") == jj.Dugdale()
    assert check_zone("double-hertz") == jj.DoubleHertz()
    with pytest.raises(ValueError, match="'maugis'"):
        check_zone("maugis")
    with pytest.raises(ValueError, match="zone"):
        jj.g_eff(jj.ThreeElement(0.1, 1.0), 1.0, eps0=1.0, zone=3)


@pytest.mark.parametrize("zone", ZONES, ids=ZONE_IDS)
@pytest.mark.parametrize("kind", ZONE_KINDS)
def test_exact_modes_match_time_quadrature(zone, kind):
    # the same three-element law through exact kernels and through the time rule
    k, T = 0.01, 2.0
    exact = jj.ThreeElement(k, T)
    law = jj.CreepFunction(lambda t, p: 1.0 - (1.0 - p) * jnp.exp(-t / T), jnp.asarray(k))
    log_t = jnp.log(jnp.logspace(-6, 6, 25))
    a = normalised_functional(exact, log_t, kind, zone=zone)
    b = normalised_functional(law, log_t, kind, zone=zone)
    assert np.max(np.abs(np.asarray(a / b) - 1)) < 1e-11


@pytest.mark.parametrize("zone", ZONES, ids=ZONE_IDS)
def test_functional_limits_are_the_elastic_compliances(zone, dtype):
    model = jj.Prony(jnp.asarray([0.3, 0.69], dtype), jnp.asarray([1e-2, 1e3], dtype))
    t = jnp.asarray([0.0, 1e-30, 1e30, jnp.inf], dtype)
    for f in (jj.phi0, jj.phi1_opening, jj.phi1_closing):
        v = np.asarray(f(model, t, zone=zone)) * float(model.E_inf) / 2
        assert np.allclose(v[:2], 0.01, rtol=tolerance(dtype, 1e-12, 1e-5))
        assert np.allclose(v[2:], 1.0, rtol=tolerance(dtype, 1e-12, 1e-5))


@pytest.mark.parametrize("contact", ["receding", "growing"])
def test_dugdale_g_eff_limits_and_dwell_equation(contact, dtype):
    k = 0.01
    model = jj.ThreeElement(jnp.asarray(k, dtype), jnp.asarray(1.0, dtype))
    V = jnp.logspace(-12, 8, 41).astype(dtype)  # slow: G/w − 1 ~ ln(t_r)/t_r (Dugdale)
    r = jj.edge_response(model, V, eps0=jnp.asarray(1.0, dtype), contact=contact, zone="dugdale")
    assert bool(jnp.all(r.converged))
    g = np.asarray(r.g_eff, np.float64)
    slow, fast = (1.0, 1.0 / k) if contact == "receding" else (1.0, k)
    assert abs(g[0] / slow - 1) < tolerance(dtype, 1e-6, 1e-4)
    assert abs(g[-1] / fast - 1) < tolerance(dtype, 1e-6, 1e-4)
    steps = np.diff(g) * (1 if contact == "receding" else -1)
    assert np.all(steps > -tolerance(dtype, 1e-12, 1e-6) * g[1:])  # monotone
    # V t_r φ1(t_r) = φ(0) ε0, also where ψ1,cl > 1 (slow growing: the overshoot)
    f = jj.phi1_opening if contact == "receding" else jj.phi1_closing
    lhs = V * r.dwell_time * f(model, r.dwell_time, zone="dugdale")
    rhs = jj.phi(model, 0.0) * 1.0
    assert np.max(np.abs(np.asarray(lhs / rhs, np.float64) - 1)) < tolerance(dtype, 1e-12, 1e-5)


def test_dugdale_differs_from_double_hertz_where_it_should():
    """Same fast and slow plateaus; in between the README's 3.2 % (receding, Dugdale
    above) and 4.0 % (growing, Dugdale below), to the digit it quotes."""
    model = jj.ThreeElement(0.01, 1.0)
    V = jnp.logspace(-8, 4, 121)  # the peaks lie near V T/ε0 = 1e-3
    quoted = {"receding": 3.2, "growing": -4.0}
    for contact, percent in quoted.items():
        a = jj.g_eff(model, V, eps0=1.0, contact=contact)
        b = jj.g_eff(model, V, eps0=1.0, contact=contact, zone="dugdale")
        gap = 100 * (np.asarray(b / a) - 1)
        extreme = gap.max() if percent > 0 else gap.min()
        assert round(float(extreme), 1) == percent, (contact, extreme)
        assert np.all(np.sign(percent) * gap > -1e-4)  # one side throughout
        assert abs(gap[0]) < 0.01 and abs(gap[-1]) < 0.01  # the plateaus agree


@pytest.mark.slow
def test_gradients_through_the_dugdale_solve():
    V = jnp.asarray([1e-3, 0.1, 10.0])

    def receding(k, T):
        return jj.g_eff(jj.ThreeElement(k, T), V, eps0=1.0, zone="dugdale")

    def growing(k, T):
        return jj.g_eff(jj.ThreeElement(k, T), V, eps0=1.0, contact="growing", zone="dugdale")

    for f in (receding, growing):
        check_grads(f, (0.05, 2.0), order=1, modes=["fwd", "rev"], eps=1e-6, atol=1e-7, rtol=1e-7)


def test_gradients_of_dugdale_functionals_of_a_quadrature_law():
    def f(n, log_t):
        return jj.phi1_closing(jj.PowerLaw(0.05, 1.0, n), jnp.exp(log_t), zone="dugdale")

    log_t = jnp.log(jnp.asarray([1e-3, 1.0, 1e3]))
    check_grads(f, (0.5, log_t), order=1, eps=1e-6, atol=1e-8, rtol=1e-8)


def test_tabulated_model_serves_its_own_zone_only():
    model = jj.LogNormalSpectrum(jnp.asarray([0.98]), jnp.asarray([1.0]), jnp.asarray([1.5]))
    table = jj.tabulate(model, 1e-4, 1e4, zone="dugdale")
    t = jnp.logspace(-3, 3, 7)
    want = jj.phi1_opening(model, t, zone="dugdale")
    assert np.max(np.abs(np.asarray(jj.phi1_opening(table, t, zone="dugdale") / want) - 1)) < 1e-9
    V = jnp.logspace(-2, 2, 5)
    a = jj.g_eff(table, V, eps0=1.0, contact="growing", zone="dugdale")
    b = jj.g_eff(model, V, eps0=1.0, contact="growing", zone="dugdale")
    assert np.max(np.abs(np.asarray(a / b) - 1)) < 1e-8
    with pytest.raises(ValueError, match="dugdale zone"):
        jj.g_eff(table, V, eps0=1.0)


def _best_constant_p(zone, k=0.02):
    """The p of φ1,op(t) ≈ φ(p t) (three-element) over t/T ∈ [1e-3, 1e3]: pointwise at
    short dwell, and the constant that minimises the largest error in ln φ."""
    model = jj.ThreeElement(k, 1.0)
    t = np.logspace(-3, 3, 601)
    psi = np.asarray(normalised_functional(model, jnp.log(jnp.asarray(t)), "opening", zone=zone))
    pointwise = -np.log((1 - psi[0]) / (1 - k)) / t[0]
    ps = np.linspace(0.15, 0.40, 501)
    errors = [np.max(np.abs(np.log1p(-(1 - k) * np.exp(-p * t)) - np.log(psi))) for p in ps]
    return pointwise, ps[int(np.argmin(errors))]


def test_creep_function_approximation_p_under_each_zone():
    short_dh, best_dh = _best_constant_p(jj.DoubleHertz())
    short_d, best_d = _best_constant_p(jj.Dugdale())
    assert abs(short_dh - 1 / 3) < 1e-3 and abs(short_d - 1 / 3) < 1e-3  # mean lag 1/3
    assert 0.24 < best_d < 0.28  # Greenwood (2004), Dugdale zone: about 1/4
    assert best_d < best_dh < 0.3


def test_fit_recovers_data_generated_with_the_dugdale_zone(tmp_path):
    truth = jj.Prony(jnp.asarray([0.45, 0.5]), jnp.asarray([1e-2, 1.0]))  # k = 0.05
    V = np.logspace(-7, 1, 20)
    noise = np.exp(0.02 * np.random.default_rng(1).standard_normal(V.size))
    G = 0.05 * np.asarray(jj.g_eff(truth, V, eps_inf=1e-4, zone="dugdale")) * noise
    r = jj.fit(
        V,
        G,
        "receding",
        eps_inf=1e-4,
        sigma=0.02 * G,
        zone="dugdale",
        lam=1.0,
        grid=jj.SpectrumGrid(modes_per_decade=2.0),
        optimiser=jj.Optimiser(n_starts=1),
    )
    assert r.converged and r.zone == jj.Dugdale()
    assert abs(r.w - 0.05) < 3 * r.w_sd and abs(r.k - 0.05) < 3 * r.k_sd
    assert r.reduced_chi2 < 2.5
    # the fitted curve is the Dugdale model of the fitted spectrum
    want = r.w * np.asarray(jj.g_eff(r.model, V, eps_inf=r.eps_inf, zone="dugdale"))
    assert np.max(np.abs(r.g_eff(V).value / want - 1)) < 1e-9
    # saved and read back with its zone
    from jkr_jax import io

    io.save_fit(r, tmp_path / "fit.json")
    assert io.load_fit(tmp_path / "fit.json").zone == "dugdale"


def test_sigma0_length_follows_the_zone():
    from jkr_jax import _inverse as inv

    E, sigma0 = 1e6, 2e5
    for zone, factor in ((jj.DoubleHertz(), 4 / np.pi), (jj.Dugdale(), np.pi / 4)):
        kind, log_length, _ = inv.length_setting(None, sigma0, E, zone)
        assert kind == "sigma0"
        assert abs(np.exp(log_length) / (factor * E / sigma0**2) - 1) < 1e-14
        assert abs(zone.eps_inf(0.05, E, sigma0) / (factor * 0.05 * E / sigma0**2) - 1) < 1e-14


def test_sweep_command_takes_the_zone(tmp_path):
    from jkr_jax import io
    from jkr_jax.cli import main

    out = tmp_path / "s.csv"
    assert main(["sweep", "--zone", "dugdale", "--points", "3", "--out", str(out), "--quiet"]) == 0
    text = out.read_text()
    assert "# zone: dugdale" in text
    table = io.read_table(out, ["velocity", "g_eff_receding"])
    want = jj.g_eff(jj.ThreeElement(0.01, 1.0), table["velocity"], eps0=1.0, zone="dugdale")
    assert np.allclose(table["g_eff_receding"], np.asarray(want), rtol=1e-12)


def test_jkr_cycle_takes_the_zone():
    model = jj.ThreeElement(0.1, 1.0, E_inf=1e6)
    history = ([0.0, 4.0, 6.0, 10.0], [-1e-6, 6e-6, 6e-6, -12e-6])
    kw = dict(R=2e-3, w=0.04, eps_inf=1e-6, n_save=100)
    dh = jj.jkr_cycle(model, *history, **kw)
    dugdale = jj.jkr_cycle(model, *history, zone="dugdale", **kw)
    # the zones change the pull-off by a fraction of a per cent here (k = 0.1)
    assert 0 < abs(dugdale.pull_off_force / dh.pull_off_force - 1) < 0.01


@pytest.mark.slow
def test_the_replay_of_a_dugdale_cycle_has_the_gradient_of_resimulation():
    """The replay keys on the zone (`replay_key`): d pull-off/dk of the Dugdale cycle
    by the replay against central differences of re-simulated cycles (0.0048640 N
    both, against 0.0048969 N for double Hertz)."""
    import equinox as eqx

    model = jj.ThreeElement(0.1, 1.0, E_inf=1e6)
    history = ([0.0, 4.0, 6.0, 10.0], [-1e-6, 6e-6, 6e-6, -12e-6])
    kw = dict(R=2e-3, w=0.04, eps_inf=1e-6, n_save=100, zone="dugdale")
    res = jj.jkr_cycle(model, *history, **kw)
    grad = jax.grad(lambda m: res.replay(m).pull_off_force)(model)
    h = 1e-4

    def pull_off(k):
        return jj.jkr_cycle(eqx.tree_at(lambda m: m.k, model, k), *history, **kw).pull_off_force

    fd = (pull_off(0.1 + h) - pull_off(0.1 - h)) / (2 * h)
    assert float(grad.k) == pytest.approx(fd, rel=1e-4)
    assert float(grad.k) == pytest.approx(0.0048640, rel=1e-3)


def test_saved_zone_is_checked():
    from jkr_jax import io

    assert io.zone_of({}) == "double-hertz"  # files written before zones existed
    for bad in ("maugis", [1], 3):
        with pytest.raises(ValueError, match="f.json: unknown 'zone'"):
            io.zone_of({"zone": bad}, where="f.json")
