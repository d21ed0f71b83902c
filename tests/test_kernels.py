import jax
import jax.numpy as jnp
import mpmath as mp
import numpy as np
import pytest
from helpers import tolerance
from reference import complement

from jkr_jax._kernels import KINDS, complement_kernel, crack_complements
from jkr_jax._quadrature import TimeQuadrature, composite, gauss_legendre, normal_rule


def _grid(dtype):
    if jnp.dtype(dtype) == jnp.float64:
        return np.logspace(-300, 300, 1201)
    return np.logspace(-36, 36, 289).astype(np.float32)


@pytest.mark.parametrize("kind", KINDS)
def test_complement_kernel_matches_mpmath_everywhere(kind, dtype):
    x = _grid(dtype)
    got = np.asarray(complement_kernel(kind, jnp.asarray(x, dtype)), np.float64)
    want = np.array([float(complement(kind, float(v))) for v in x])
    rel = np.abs(got / want - 1)
    assert rel.max() < tolerance(dtype, 2e-15, 1e-6), (kind, x[rel.argmax()], rel.max())


@pytest.mark.parametrize("kind", KINDS)
def test_complement_kernel_accurate_across_branch_switch(kind):
    # the series/closed-form switch at x = 1 is where the closed form is worst
    x = np.linspace(0.5, 2.0, 301)
    got = np.asarray(complement_kernel(kind, jnp.asarray(x)))
    want = np.array([float(complement(kind, v)) for v in x])
    assert np.max(np.abs(got / want - 1)) < 4e-15


@pytest.mark.parametrize("kind", KINDS)
def test_complement_kernel_derivative_matches_mpmath_and_is_finite(kind, dtype):
    x = _grid(dtype)
    grad = jax.vmap(jax.grad(lambda v: complement_kernel(kind, v)))(jnp.asarray(x, dtype))
    assert np.all(np.isfinite(np.asarray(grad)))
    # against mpmath's derivative at moderate x, both branches
    xs = np.array([1e-8, 1e-3, 0.3, 0.999, 1.0, 1.001, 3.0, 50.0, 1e6])
    g = jax.vmap(jax.grad(lambda v: complement_kernel(kind, v)))(jnp.asarray(xs))
    with mp.workdps(60):
        want = [float(mp.diff(lambda v: complement(kind, v), mp.mpf(v))) for v in xs]
    np.testing.assert_allclose(np.asarray(g), want, rtol=1e-12, atol=0)


def test_complement_kernel_limits():
    x = jnp.asarray([0.0, jnp.inf])
    for kind in KINDS:
        np.testing.assert_array_equal(np.asarray(complement_kernel(kind, x)), [0.0, 1.0])


def test_crack_complements_match_mpmath_per_lane(dtype):
    # the fused kernel of a mixed batch: closing + creep where growing, opening +
    # coupling elsewhere, on every lane of a grid spanning both branches
    x = _grid(dtype)[::4]
    growing = np.arange(x.size) % 3 == 0
    crack, partner = crack_complements(jnp.asarray(x, dtype), jnp.asarray(growing))
    want_crack = [complement("closing" if g else "opening", float(v)) for v, g in zip(x, growing)]
    want_partner = [
        -mp.expm1(-mp.mpf(float(v))) if g else complement("coupling", float(v))
        for v, g in zip(x, growing)
    ]
    for got, want in ((crack, want_crack), (partner, want_partner)):
        want = np.array([float(w) for w in want])
        rel = np.abs(np.asarray(got, np.float64) / want - 1)
        assert rel.max() < tolerance(dtype, 2e-15, 1e-6), (x[rel.argmax()], rel.max())
    # derivatives finite everywhere (both branches, both cracks), limits exact
    for g in (True, False):
        d = jax.vmap(jax.grad(lambda v: sum(crack_complements(v, g))))(jnp.asarray(x, dtype))
        assert np.all(np.isfinite(np.asarray(d)))
        ends = crack_complements(jnp.asarray([0.0, jnp.inf], dtype), g)
        np.testing.assert_array_equal(np.asarray(ends), [[0.0, 1.0], [0.0, 1.0]])


def test_complement_kernel_rejects_unknown_kind():
    with pytest.raises(ValueError, match="kernel kind"):
        complement_kernel("sideways", 1.0)


@pytest.mark.parametrize("order", [1, 2, 5, 8, 12])
def test_gauss_legendre_exact_to_degree_2n_minus_1_and_not_beyond(order):
    x, w = gauss_legendre(order)
    for degree in range(2 * order):
        exact = (1 - (-1) ** (degree + 1)) / (degree + 1)
        assert abs(np.sum(w * x**degree) - exact) < 1e-13
    degree = 2 * order
    exact = 2.0 / (degree + 1)
    assert abs(np.sum(w * x**degree) - exact) > 1e-10


def test_composite_rule_integrates_piecewise_polynomials():
    x, w = composite(3, np.array([0.0, 0.5, 2.0, 3.0]))
    assert abs(np.sum(w * x**5) - 3.0**6 / 6) < 1e-12


@pytest.mark.parametrize("kind,exact", [("coupling", 1.0), ("opening", 1.0), ("closing", 1.0)])
def test_time_rule_weights_integrate_to_one(kind, exact):
    u, w = TimeQuadrature().rule(kind)  # the double-Hertz zone (tests/test_zone.py: others)
    assert np.all((u > 0) & (u < 1)) and np.all(w > 0)
    assert abs(np.sum(w) - exact) < 1e-14


def test_time_quadrature_validates_knobs():
    with pytest.raises(ValueError, match="order"):
        TimeQuadrature(order=0)
    with pytest.raises(ValueError, match="decades"):
        TimeQuadrature(decades=2.5)
    assert TimeQuadrature(order=4, panels_per_decade=2, decades=10).size == 81


def test_normal_rule_moments():
    z, w = normal_rule(8, 12, 8.5)
    assert abs(w.sum() - 1) < 1e-15
    assert abs(np.sum(w * z)) < 1e-15
    assert abs(np.sum(w * z**2) - 1) < 1e-12
    assert abs(np.sum(w * z**4) - 3) < 1e-11
