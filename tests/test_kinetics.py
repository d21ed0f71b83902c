import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads

import jkr_jax as jj

R, E, W, EPS = 2e-3, 1.0e6, 0.04, 1e-6
A = jnp.full((8,), 2e-4)
SPEEDS = jnp.asarray([1e-9, 1e-6, 1e-3, 1.0, -1e-9, -1e-6, -1e-3, -1.0])
MODELS = {
    "prony": jj.Prony(jnp.asarray([0.5, 0.49]), jnp.asarray([1e-3, 1.0]), E_inf=E),
    "power_law": jj.PowerLaw(0.02, 1e-2, 0.6, E_inf=E),
}


@pytest.mark.parametrize("name", MODELS)
def test_kinetics_inverts_the_viscoelastic_contact(name):
    model = MODELS[name]
    state = jj.viscoelastic_contact(model, A, SPEEDS, R=R, w=W, eps_inf=EPS)
    # displacement control: d = delta_H - delta; load control: (F_H - F)/(2 E a): the same
    d = A**2 / R - state.penetration
    d_load = (jj.hertz_force(A, R, E) - state.force) / (2 * E * A)
    np.testing.assert_allclose(d_load, d, rtol=1e-12)
    kin = jj.edge_kinetics(model, A, d, w=W, eps_inf=EPS)
    np.testing.assert_allclose(kin.velocity, SPEEDS, rtol=1e-8)
    np.testing.assert_array_equal(kin.regime, np.where(SPEEDS > 0, jj.GROWING, jj.RECEDING))
    np.testing.assert_allclose(kin.g_eff, state.g_eff, rtol=1e-12)
    np.testing.assert_allclose(kin.dwell_time, state.dwell_time, rtol=1e-8)


def test_regimes_at_and_beyond_the_attainable_range():
    k = 0.01
    model = jj.ThreeElement(k, 1e-3, E_inf=E)
    a = jnp.full((7,), 2e-4)
    d_eq = jnp.sqrt(2 * jnp.pi * a * W / E)
    factors = jnp.asarray([-0.5, 0.0, 0.99 * k**0.5, 1.0, 1.01 / k**0.5, 0.5, 2.0])
    kin = jj.edge_kinetics(model, a, factors * d_eq, w=W, eps0=1e-7)
    np.testing.assert_array_equal(
        kin.regime,
        [jj.JUMP_IN, jj.JUMP_IN, jj.JUMP_IN, jj.REST, jj.SNAP_OFF, jj.GROWING, jj.RECEDING],
    )
    np.testing.assert_array_equal(np.asarray(kin.velocity)[:5], 0.0)
    assert float(kin.velocity[5]) > 0 > float(kin.velocity[6])
    assert np.all(np.isinf(np.asarray(kin.dwell_time)[:5]))


def test_equilibrium_is_rest_whatever_the_rounding_of_d_eq(dtype):
    # d set to d_eq by the caller: the program's own d_eq may differ in the last bits
    model = jj.ThreeElement(jnp.asarray(0.01, dtype), jnp.asarray(1e-3, dtype), E_inf=E)
    a = jnp.full((5,), 2e-4, dtype)
    d_eq = np.sqrt(2 * np.pi * 2e-4 * W / E)
    eps = float(jnp.finfo(dtype).eps)
    # ρ = (d/d_eq)² moves twice as far from 1 as d: ±2 ulp of d is ±4 in ρ, within rest
    factors = np.asarray([1.0, 1 - 2 * eps, 1 + 2 * eps, 1 - 64 * eps, 1 + 64 * eps])
    kin = jj.edge_kinetics(model, a, jnp.asarray(factors * d_eq, dtype), w=W, eps0=1e-7)
    rest, moving = kin.regime[:3], kin.regime[3:]
    np.testing.assert_array_equal(rest, jj.REST)
    np.testing.assert_array_equal(moving, [jj.GROWING, jj.RECEDING])
    np.testing.assert_array_equal(np.asarray(kin.velocity)[:3], 0.0)
    assert np.all(np.isfinite(np.asarray(kin.velocity)))


def test_edge_velocity_gradients():
    d = jnp.asarray([0.5, 2.0]) * jnp.sqrt(2 * jnp.pi * 2e-4 * W / E)

    def velocity(params):
        k, log_T = params
        model = jj.ThreeElement(k, jnp.exp(log_T), E_inf=E)
        return jj.edge_kinetics(model, 2e-4, d, w=W, eps_inf=EPS).velocity * 1e3

    params = (jnp.asarray(0.05), jnp.log(jnp.asarray(1e-2)))
    check_grads(velocity, (params,), order=1, modes=("fwd", "rev"), atol=1e-6, rtol=1e-6, eps=1e-6)


def test_gradients_are_finite_where_the_edge_does_not_move():
    a = jnp.full((4,), 2e-4)
    d_eq = jnp.sqrt(2 * jnp.pi * a * W / E)

    def total(k):
        model = jj.ThreeElement(k, 1e-3, E_inf=E)
        factors = jnp.asarray([-1.0, 1.0, 50.0, 0.5])
        return jnp.sum(jj.edge_kinetics(model, a, factors * d_eq, w=W, eps0=1e-7).velocity)

    assert np.isfinite(float(jax.grad(total)(jnp.asarray(0.01))))


def test_bad_kinetics_input():
    model = jj.ThreeElement(0.1, 1.0, E_inf=E)
    with pytest.raises(ValueError, match="a must be positive"):
        jj.edge_kinetics(model, -1e-4, 1e-6, w=W, eps0=1e-7)
    with pytest.raises(ValueError, match="w must be positive"):
        jj.edge_kinetics(model, 1e-4, 1e-6, w=0.0, eps0=1e-7)
    with pytest.raises(ValueError, match="exactly one length"):
        jj.edge_kinetics(model, 1e-4, 1e-6, w=W)
