"""Tabulated functionals (`jkr_jax.tabulate`): accuracy against the exact path,
gradients through the table's construction, the size chosen from the tolerance."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jkr_jax as jj
from jkr_jax._chebyshev import chebyshev_matrices, clenshaw, derivative_matrix

V = np.logspace(-6, 6, 41)
MODELS = {
    "PowerLaw": lambda: jj.PowerLaw(0.01, 1.0, 0.5),
    "LogNormal": lambda: jj.LogNormalSpectrum(
        c=jnp.asarray([0.6, 0.39]), tau=jnp.asarray([1e-3, 10.0]), sigma=jnp.asarray([1.0, 3.0])
    ),
    "Prony64": lambda: jj.Prony(c=jnp.full(64, 0.95 / 64), tau=jnp.logspace(-7, 7, 64)),
}


def test_chebyshev_pieces_are_exact_for_polynomials_and_not_beyond():
    order = 8
    x, C = chebyshev_matrices(order)
    for degree in (order - 1, order):
        f = x**degree
        a = jnp.asarray(f @ C)
        probe = np.linspace(-1, 1, 7)
        got = np.asarray(clenshaw(jnp.broadcast_to(a, (7, order)), jnp.asarray(probe)))
        error = np.max(np.abs(got - probe**degree))
        assert (error < 1e-13) if degree < order else (error > 1e-4)
    # the derivative matrix differentiates: d/dx x^5 = 5 x^4
    a = jnp.asarray((x**5) @ C) @ jnp.asarray(derivative_matrix(order))
    probe = np.linspace(-1, 1, 5)
    got = np.asarray(clenshaw(jnp.broadcast_to(a, (5, order)), jnp.asarray(probe)))
    assert np.allclose(got, 5 * probe**4, atol=1e-12)


@pytest.mark.parametrize("name", sorted(MODELS))
def test_table_matches_the_exact_path_to_its_tolerance(name):
    model = MODELS[name]()
    table = jj.tabulate(model, *jj.dwell_time_range(model, V, eps0=1.0), rtol=1e-10)
    for contact in ("receding", "growing"):
        exact = jj.edge_response(model, V, eps0=1.0, contact=contact)
        approx = jj.edge_response(table, V, eps0=1.0, contact=contact)
        assert bool(jnp.all(approx.converged))
        for field in ("g_eff", "dwell_time", "coupling"):
            a, e = np.asarray(getattr(approx, field)), np.asarray(getattr(exact, field))
            assert np.max(np.abs(a / e - 1)) < 1e-9, (contact, field)


def test_a_looser_tolerance_gives_a_smaller_table_and_still_meets_it():
    model = MODELS["PowerLaw"]()
    span = jj.dwell_time_range(model, V, eps0=1.0)
    coarse = jj.tabulate(model, *span, rtol=1e-5, order=6)
    fine = jj.tabulate(model, *span, rtol=1e-11, order=6)
    assert coarse.coeffs.shape[1] < fine.coeffs.shape[1]
    exact = np.asarray(jj.g_eff(model, V, eps0=1.0))
    for table, tol in ((coarse, 1e-5), (fine, 1e-11)):
        assert np.max(np.abs(np.asarray(jj.g_eff(table, V, eps0=1.0)) / exact - 1)) < 3 * tol


def test_gradient_flows_to_the_material_through_the_table():
    model = MODELS["PowerLaw"]()
    span = jj.dwell_time_range(model, V, eps0=1.0)
    panels = jj.tabulate(model, *span).coeffs.shape[1]

    def loss(m, tabulated):
        m = jj.tabulate(m, *span, panels=panels) if tabulated else m
        return jnp.sum(jnp.log(jj.edge_response(m, V[::4], eps0=1.0, contact="growing").g_eff))

    exact = jax.grad(loss)(model, False)
    table = jax.grad(loss)(model, True)
    for name in ("k", "T", "n"):
        e, t = float(getattr(exact, name)), float(getattr(table, name))
        assert abs(t - e) <= 1e-8 * (1 + abs(e)), name


def test_float32_table_is_float32_accurate():
    model = jj.PowerLaw(jnp.float32(0.01), jnp.float32(1.0), jnp.float32(0.5))
    V32 = jnp.asarray(V, jnp.float32)
    table = jj.tabulate(model, *jj.dwell_time_range(model, V, eps0=1.0), rtol=1e-6)
    assert table.coeffs.dtype == jnp.float32
    got = jj.g_eff(table, V32, eps0=jnp.float32(1.0))
    assert got.dtype == jnp.float32
    exact = np.asarray(jj.g_eff(jj.PowerLaw(0.01, 1.0, 0.5), V, eps0=1.0))
    assert np.max(np.abs(np.asarray(got, np.float64) / exact - 1)) < 1e-4


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"t_min": 0.0}, "t_min must be positive"),
        ({"t_min": 10.0, "t_max": 1.0}, "need t_min < t_max"),
        ({"order": 2}, "order must be an integer >= 4"),
        ({"panels": 0}, "panels must be a positive integer"),
        ({"rtol": 1e-30}, "rtol=1e-30 not reached"),
    ],
)
def test_bad_table_settings_get_clear_errors(kwargs, match):
    args = {"t_min": 1e-3, "t_max": 1e3, **kwargs}
    with pytest.raises(ValueError, match=match):
        jj.tabulate(MODELS["PowerLaw"](), args.pop("t_min"), args.pop("t_max"), **args)


def test_adaptive_size_under_grad_asks_for_panels():
    with pytest.raises(ValueError, match="give panels="):
        jax.grad(lambda k: jj.tabulate(jj.PowerLaw(k, 1.0, 0.5), 1e-3, 1e3).k)(0.1)
