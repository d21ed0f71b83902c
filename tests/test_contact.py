import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads

import jkr_jax as jj

R, E, W = 2e-3, 1.5e6, 0.05  # sphere 2 mm, E* 1.5 MPa, w 50 mJ/m^2
A = jnp.linspace(5e-5, 5e-4, 11)


def test_hertz_and_jkr_closed_forms():
    np.testing.assert_allclose(jj.hertz_penetration(A, R), A**2 / R, rtol=1e-15)
    np.testing.assert_allclose(jj.hertz_force(A, R, E), 4 * E * A**3 / (3 * R), rtol=1e-15)
    np.testing.assert_allclose(
        jj.jkr_penetration(A, R, E, W), A**2 / R - np.sqrt(2 * np.pi * A * W / E), rtol=1e-13
    )
    np.testing.assert_allclose(
        jj.jkr_force(A, R, E, W),
        4 * E * A**3 / (3 * R) - np.sqrt(8 * np.pi * A**3 * E * W),
        rtol=1e-13,
    )
    # w = (2/pi) g^2 / (a E) (Eq_Cohesive_Zone_Elastic) and K^2/(2E) = w with K = -2g/sqrt(pi a)
    g = jj.jkr_stress_intensity(A, E, W)
    np.testing.assert_allclose(2 / np.pi * g**2 / (A * E), W, rtol=1e-14)
    K = -2 * g / np.sqrt(np.pi * A)
    np.testing.assert_allclose(K**2 / (2 * E), W, rtol=1e-14)


@pytest.mark.parametrize(
    "control,factor,curve",
    [("load", -1.5, jj.jkr_force), ("displacement", -5 / 6, jj.jkr_penetration)],
)
def test_pull_off_is_the_extremum_with_the_classical_force(control, factor, curve):
    p = jj.jkr_pull_off(R, E, W, control=control)
    assert float(p.force) == pytest.approx(factor * np.pi * W * R, rel=1e-13)
    slope = jax.grad(lambda a: curve(a, R, E, W))(p.radius)
    scale = float(curve(p.radius, R, E, W)) / float(p.radius)
    assert abs(float(slope)) < 1e-12 * abs(scale) + 1e-9
    assert float(p.penetration) == pytest.approx(float(jj.jkr_penetration(p.radius, R, E, W)))


@pytest.mark.parametrize("da_dt", [1e-6, -1e-6, 0.0, 3.0, -3.0])
def test_elastic_limit_reproduces_jkr(da_dt):
    model = jj.ThreeElement(1.0, 1e-3, E_inf=E)
    state = jj.viscoelastic_contact(model, A, da_dt, R=R, w=W, eps_inf=1e-8)
    np.testing.assert_allclose(state.penetration, jj.jkr_penetration(A, R, E, W), rtol=1e-10)
    np.testing.assert_allclose(state.force, jj.jkr_force(A, R, E, W), rtol=1e-10)
    assert bool(jnp.all(state.converged))


def test_load_controlled_pull_off_of_the_elastic_limit():
    model = jj.ThreeElement(1.0, 1e-3, E_inf=E)
    radius = jj.jkr_pull_off(R, E, W).radius
    force = jax.vmap(
        lambda a: jj.viscoelastic_contact(model, a, -1.0, R=R, w=W, eps_inf=1e-8).force
    )(jnp.linspace(0.5, 2.0, 301) * radius)
    assert float(jnp.min(force)) == pytest.approx(-1.5 * np.pi * W * R, rel=1e-4)


@pytest.mark.parametrize("da_dt", [1e-9, 1e-6, 1e-3, 1.0, -1e-9, -1e-6, -1e-3, -1.0])
def test_jkr_reduction_returns_g_eff(da_dt):
    # G = (F_H(a) - F)^2 / (8 pi E_inf a^3) with the relaxed modulus is G_eff (docs/theory.md)
    model = jj.Prony(jnp.asarray([0.5, 0.49]), jnp.asarray([1e-4, 1e-1]), E_inf=E)
    state = jj.viscoelastic_contact(model, A, da_dt, R=R, w=W, eps_inf=2e-8)
    G = (jj.hertz_force(A, R, E) - state.force) ** 2 / (8 * np.pi * E * A**3)
    contact = "growing" if da_dt > 0 else "receding"
    expected = W * jj.g_eff(model, jnp.abs(da_dt), eps_inf=2e-8, contact=contact)
    np.testing.assert_allclose(G, expected, rtol=1e-12)
    assert bool(jnp.all(state.growing == (da_dt > 0)))


def test_flat_punch_displacement_spans_sqrt_k_to_one_over_sqrt_k():
    k = 0.01
    model = jj.ThreeElement(k, 1e-3, E_inf=E)
    d_eq = np.sqrt(2 * np.pi * A * W / E)  # relaxed JKR flat-punch displacement
    for da_dt, ratio in [(1e6, np.sqrt(k)), (-1e6, 1 / np.sqrt(k)), (1e-12, 1.0), (-1e-12, 1.0)]:
        state = jj.viscoelastic_contact(model, A, da_dt, R=R, w=W, eps0=1e-7)
        d = jj.hertz_penetration(A, R) - state.penetration
        np.testing.assert_allclose(d / d_eq, ratio, rtol=2e-3)
    rest = jj.viscoelastic_contact(model, A, 0.0, R=R, w=W, eps0=1e-7)
    np.testing.assert_allclose(rest.force, jj.jkr_force(A, R, E, W), rtol=1e-13)
    assert np.all(np.isinf(np.asarray(rest.dwell_time)))


@pytest.mark.slow
def test_force_gradients_with_respect_to_the_spectrum():
    def force(params):
        k, log_T = params
        model = jj.ThreeElement(k, jnp.exp(log_T), E_inf=E)
        s = jj.viscoelastic_contact(model, A[3], jnp.asarray([0.02, -0.02]), R=R, w=W, eps_inf=1e-7)
        return s.force * 1e3  # mN

    params = (jnp.asarray(0.05), jnp.log(jnp.asarray(1e-4)))
    check_grads(force, (params,), order=1, modes=("fwd", "rev"), atol=1e-6, rtol=1e-6, eps=1e-6)


def test_bad_contact_input():
    model = jj.ThreeElement(0.1, 1.0, E_inf=E)
    with pytest.raises(ValueError, match="a must be positive"):
        jj.viscoelastic_contact(model, -1e-4, 1.0, R=R, w=W, eps0=1e-7)
    with pytest.raises(ValueError, match="R must be positive"):
        jj.hertz_force(A, -1.0, E)
    with pytest.raises(ValueError, match="w must be"):
        jj.jkr_force(A, R, E, jnp.nan)
    with pytest.raises(ValueError, match="control"):
        jj.jkr_pull_off(R, E, W, control="velocity")
