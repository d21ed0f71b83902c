"""The strong-Wolfe line search of the fit's L-BFGS (`jkr_jax._inverse._linesearch`)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jkr_jax._inverse._linesearch import CURVATURE, DECREASE, wolfe_step


def rosenbrock(x):
    return jnp.sum(100.0 * (x[1:] - x[:-1] ** 2) ** 2 + (1.0 - x[:-1]) ** 2)


def _search(f, x, d, max_steps=20):
    vg = jax.value_and_grad(f)
    value, grad = vg(x)
    return jax.jit(lambda x, d: wolfe_step(vg, x, d, value, grad, max_steps))(x, d), value, grad


def _wolfe(f, x, d, step, value, grad):
    """The strong Wolfe conditions at x + step d (recomputed independently)."""
    new_value, new_grad = jax.value_and_grad(f)(x + step * d)
    slope0 = grad @ d
    decrease = new_value <= value + DECREASE * step * slope0
    curvature = abs(new_grad @ d) <= CURVATURE * abs(slope0)
    return bool(decrease), bool(curvature)


@pytest.mark.parametrize("scale", [1e-6, 1e-2, 1.0, 30.0, 1e4])
def test_steps_meet_the_strong_wolfe_conditions_whatever_the_direction_length(scale):
    """Too long a direction is bracketed and zoomed, too short one widened."""
    x = jnp.asarray([-1.2, 1.0, 0.5, -0.3])
    grad = jax.grad(rosenbrock)(x)
    d = -scale * grad / jnp.linalg.norm(grad)
    (step, direction, f, g), value, grad = _search(rosenbrock, x, d, max_steps=60)
    np.testing.assert_array_equal(direction, d)
    assert step > 0
    assert _wolfe(rosenbrock, x, d, step, value, grad) == (True, True)
    # value and gradient returned are those at the new point
    f_ref, g_ref = jax.value_and_grad(rosenbrock)(x + step * d)
    np.testing.assert_allclose(f, f_ref, rtol=1e-12)
    np.testing.assert_allclose(g, g_ref, rtol=1e-10)


def test_a_quadratic_takes_the_newton_step_at_once():
    """Along the exact Newton direction of a quadratic the first trial (step 1) meets
    both conditions: one evaluation."""
    A = jnp.asarray([[3.0, 1.0], [1.0, 2.0]])

    def f(x):
        return 0.5 * x @ (A @ x) - x[0]

    x = jnp.asarray([2.0, -1.0])
    d = -jnp.linalg.solve(A, jax.grad(f)(x))
    (step, _, f_new, _), _, _ = _search(f, x, d)
    assert step == 1.0
    np.testing.assert_allclose(f_new, f(x + d))


def test_an_ascent_direction_is_replaced_by_steepest_descent():
    x = jnp.asarray([-1.2, 1.0])
    grad = jax.grad(rosenbrock)(x)
    (step, direction, f, _), value, _ = _search(rosenbrock, x, grad)  # uphill
    np.testing.assert_array_equal(direction, -grad)
    assert step > 0 and f < value


def test_a_region_where_the_objective_is_not_finite_is_backed_out_of():
    """Beyond x = 1 the objective is NaN (e.g. a model outside its domain): the
    search shrinks the step until it is finite and decreasing, without NaN."""

    def f(x):
        return jnp.where(x[0] < 1.0, (x[0] - 0.9) ** 2, jnp.nan)

    x = jnp.asarray([0.0])
    (step, _, value, grad), value0, _ = _search(f, x, jnp.asarray([50.0]))
    assert 0 < step * 50.0 < 1.0 and value < value0
    assert np.isfinite(value) and np.all(np.isfinite(grad))


def test_no_acceptable_step_leaves_the_point_in_place():
    """A direction along which nothing decreases (at the minimum) returns step 0 and
    the starting value and gradient."""

    def f(x):
        return jnp.sum(x * x)

    x = jnp.asarray([0.0, 0.0])
    (step, direction, value, grad), value0, grad0 = _search(f, x, jnp.asarray([1.0, 0.0]))
    assert step == 0.0 and value == value0
    np.testing.assert_array_equal(grad, grad0)


@pytest.mark.parametrize("dtype", [jnp.float32, jnp.float64])
def test_the_search_keeps_the_dtype(dtype):
    x = jnp.asarray([-1.2, 1.0], dtype)
    d = -jax.grad(rosenbrock)(x)
    (step, direction, f, g), _, _ = _search(rosenbrock, x, d)
    assert step.dtype == f.dtype == g.dtype == direction.dtype == dtype


def test_by_products_come_back_from_the_accepted_point():
    """With ``aux`` the objective's by-products (the fit's dwell times) are those of
    the point the search accepts (here after bracketing and zooming)."""

    def f_aux(x):
        return rosenbrock(x), {"at": x, "n": jnp.sum(x**2)}

    x = jnp.asarray([-1.2, 1.0, 0.5, -0.3])
    (value, aux0), grad = jax.value_and_grad(f_aux, has_aux=True)(x)
    d = -30.0 * grad / jnp.linalg.norm(grad)  # too long: bracketed, then zoomed
    vg = jax.value_and_grad(f_aux, has_aux=True)
    step, direction, f, g, aux = jax.jit(
        lambda x, d: wolfe_step(vg, x, d, value, grad, 60, aux=aux0)
    )(x, d)
    plain = jax.jit(lambda x, d: wolfe_step(jax.value_and_grad(rosenbrock), x, d, value, grad, 60))
    np.testing.assert_array_equal(np.asarray(plain(x, d)[0]), np.asarray(step))
    assert 0 < step < 1
    np.testing.assert_allclose(aux["at"], x + step * direction, rtol=1e-15)
    np.testing.assert_allclose(aux["n"], jnp.sum((x + step * direction) ** 2), rtol=1e-15)
    # no acceptable step (at the minimum): the point stays, and so do its by-products
    bowl = jax.value_and_grad(lambda y: (jnp.sum(y * y), y + 7.0), has_aux=True)
    origin = jnp.zeros(2)
    (v0, a0), g0 = bowl(origin)
    out = wolfe_step(bowl, origin, jnp.asarray([1.0, 0.0]), v0, g0, aux=a0)
    assert float(out[0]) == 0.0
    np.testing.assert_array_equal(np.asarray(out[4]), [7.0, 7.0])
