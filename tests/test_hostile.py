"""Hostile and careless input: each case once misbehaved (issue 12), now fails cleanly.

The promises checked here are the README's: one clear error naming the offending
value (file, line and column for files), nothing written on failure, finite values
and gradients under ``jit`` with the invalid lanes flagged.
"""

import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jkr_jax as jj

# --- reductions ---------------------------------------------------------------------


def test_peel_with_an_elastic_arm_converts_the_crosshead_speed_with_the_arm_stretch():
    # Kendall: per unit crack advance the load point moves 1 - cos(theta) + F/(b h E)
    F, b, h, E, v = 1.0, 1e-2, 1e-4, 1e7, 1e-3
    for angle in (10.0, 90.0):
        d = jj.reduce_peel(
            F, angle=angle, width=b, crosshead_speed=v, arm_thickness=h, arm_modulus=E
        )
        travel = 1 - np.cos(np.radians(angle)) + F / (b * h * E)
        assert d.velocity[0] == pytest.approx(v / travel, rel=1e-14)
    d = jj.reduce_peel(1.0, angle=10, width=b, crosshead_speed=v, arm_thickness=h, arm_modulus=E)
    assert d.velocity[0] == pytest.approx(0.00868, rel=1e-3)  # not 0.0658
    # an inextensible arm keeps v / (1 - cos theta); the front velocity is never converted
    assert jj.reduce_peel(F, angle=90, width=b, crosshead_speed=v).velocity[0] == pytest.approx(v)
    front = jj.reduce_peel(F, angle=10, width=b, velocity=v, arm_thickness=h, arm_modulus=E)
    assert front.velocity[0] == v


def test_peel_length_mismatch_names_the_columns():
    with pytest.raises(ValueError, match=r"velocity must be a scalar or one value per force"):
        jj.reduce_peel([1.0, 2.0], angle=90, width=1e-2, velocity=[1e-3, 2e-3, 3e-3])
    with pytest.raises(ValueError, match=r"crosshead_speed .* shape \(3,\) for 2 force"):
        jj.reduce_peel([1.0, 2.0], angle=90, width=1e-2, crosshead_speed=[1e-3, 2e-3, 3e-3])


def _ramp(n=50):
    t = np.linspace(0.0, 1.0, n)
    a = np.linspace(1e-4, 2e-4, n)
    return t, a, 4e6 * a**3 / 3e-3  # F_H for R = 1 mm, E = 1 MPa


def test_reduce_jkr_drops_and_counts_points_above_the_hertz_force():
    t, a, F_H = _ramp()
    with pytest.warns(jj.ReductionWarning, match=r"dropped 50 of 50 samples with F >= F_H"):
        d = jj.reduce_jkr(t, a, 1.01 * F_H, R=1e-3, E_inf=1e6)
    assert len(d) == 0  # once 50 small positive G "growing" points
    # half above, half below: only the physical half is kept, with the signed formula
    F = np.where(np.arange(50) % 2 == 0, 1.01 * F_H, 0.5 * F_H)
    with pytest.warns(jj.ReductionWarning, match="dropped 2[45] of 50"):
        d = jj.reduce_jkr(t, a, F, R=1e-3, E_inf=1e6)
    kept = np.isin(t, d.time)
    assert np.all(F[kept] < F_H[kept])
    np.testing.assert_allclose(
        d.G, (F_H - F)[kept] ** 2 / (8 * np.pi * 1e6 * a[kept] ** 3), rtol=1e-12
    )


def test_reduce_jkr_of_a_constant_radius_is_at_rest():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        d = jj.reduce_jkr(np.linspace(0, 1, 50), np.full(50, 1e-5), np.full(50, 1e-3), R=1e-3,
                          E_inf=1e6)  # fmt: skip
    assert len(d) == 0  # once 3 "growing" points at V = 1.8e-21 m/s (rounding noise)


def test_reduce_jkr_unrepresentable_g_is_an_error_naming_the_sample():
    t = np.linspace(0, 1, 50)
    with pytest.raises(ValueError, match=r"radius\[0\] = 1e-305 m .* not representable"):
        jj.reduce_jkr(t, np.linspace(1e-305, 2e-305, 50), np.ones(50), R=1e-3, E_inf=1e6)


# --- the creep-function approximation ----------------------------------------------


def test_creep_approximation_growing_gap_is_the_documented_one():
    """The growing Greenwood-Johnson form is 20-23 % above g_eff at V T/eps0 = 0.01-1
    (docstring, README); the short-time p of phi1,cl, 2/3, is worse, not better."""
    model = jj.ThreeElement(0.01, 1.0)
    V = np.asarray([0.01, 0.1, 1.0])
    exact = np.asarray(jj.g_eff(model, V, eps0=1.0, contact="growing"))
    third = np.asarray(jj.g_eff_creep_approximation(model, V, eps0=1.0, contact="growing"))
    assert np.all((third / exact - 1 > 0.19) & (third / exact - 1 < 0.235))
    two_thirds = jj.g_eff_creep_approximation(model, V, eps0=1.0, contact="growing", p=2 / 3)
    assert np.all(np.asarray(two_thirds) / exact - 1 > 0.4)
    fast = np.asarray(jj.g_eff_creep_approximation(model, 1e3, eps0=1.0, contact="growing"))
    assert fast / np.asarray(jj.g_eff(model, 1e3, eps0=1.0, contact="growing")) - 1 < 2e-3


# --- the forward API under jit, grad and vmap ---------------------------------------

THREE = jj.ThreeElement(0.01, 1.0)


def _finite(tree):
    return all(bool(jnp.all(jnp.isfinite(x))) for x in jax.tree.leaves(tree))


@pytest.mark.parametrize(
    "build, bad",
    [
        (lambda x: jj.ThreeElement(x, 1.0), np.nan),  # k NaN
        (lambda x: jj.ThreeElement(x, 1.0), 2.0),  # k > 1
        (lambda x: jj.ThreeElement(x, 1.0), 0.0),  # k = 0
        (lambda x: jj.ThreeElement(0.1, x), 0.0),  # T = 0
        (lambda x: jj.Prony(jnp.asarray([0.3, 0.3]), jnp.stack([x, 10.0])), -1.0),
        (lambda x: jj.PowerLaw(0.1, 1.0, x), -1.0),
    ],
    ids=["k-nan", "k-2", "k-0", "T-0", "prony-tau", "powerlaw-n"],
)
@pytest.mark.parametrize("contact", ["receding", "growing"])
def test_invalid_models_under_jit_are_flagged_with_finite_values_and_gradients(
    build, bad, contact, dtype
):
    x = jnp.asarray(bad, dtype)
    V = jnp.asarray([1.0, 10.0], dtype)

    def g(x):
        return jj.g_eff(build(x), V, eps0=1.0, contact=contact)

    total, grad = jax.jit(jax.value_and_grad(lambda x: jnp.sum(g(x))))(x)
    assert float(total) == -2.0  # the documented sentinel -1 per lane, not 16.25
    assert _finite(grad) and float(grad) == 0.0


def test_edge_response_flags_an_invalid_model_with_finite_fields(dtype):
    V = jnp.asarray([1.0, 10.0], dtype)
    r = jax.jit(lambda k: jj.edge_response(jj.ThreeElement(k, 1.0), V, eps0=1.0))(
        jnp.asarray(np.nan, dtype)
    )
    assert _finite(r) and not np.any(r.valid) and not np.any(r.converged)


def test_invalid_velocity_lanes_under_vmap_are_flagged_not_plausible(dtype):
    V = jnp.asarray([1.0, np.nan, -1.0, 0.0, np.inf, 10.0], dtype)
    for f in (jj.g_eff, jj.dwell_time, jj.zone_size, jj.coupling):
        out = np.asarray(jax.jit(jax.vmap(lambda v, f=f: f(THREE, v, eps0=1.0)))(V))
        assert np.all(np.isfinite(out))
        np.testing.assert_array_equal(out[1:5], -1.0)
        assert np.all(out[[0, 5]] > 0)
    grads = jax.jit(jax.vmap(jax.grad(lambda v: jj.g_eff(THREE, v, eps0=1.0))))(V)
    assert _finite(grads) and np.all(np.asarray(grads)[1:5] == 0)


def test_eager_grad_at_an_invalid_velocity_names_the_input_not_the_solver():
    with pytest.raises(ValueError, match="invalid input in 1 of 1 lanes"):
        jax.grad(lambda v: jj.g_eff(THREE, v, eps0=1.0))(jnp.nan)


@pytest.mark.parametrize("V", [[1.0, 2.0], (1.0, 2.0), np.asarray([1.0, 2.0])])
def test_python_sequences_are_accepted(V):
    expected = jj.g_eff(THREE, jnp.asarray([1.0, 2.0]), eps0=1.0)
    np.testing.assert_allclose(jj.g_eff(THREE, V, eps0=1.0), expected, rtol=1e-6)
    both = jnp.asarray([1.0, 2.0])
    np.testing.assert_allclose(
        jj.dwell_time(THREE, V, eps_inf=list(V)), jj.dwell_time(THREE, both, eps_inf=both)
    )


def test_empty_and_mismatched_inputs():
    assert jj.g_eff(THREE, [], eps0=1.0).shape == (0,)
    with pytest.raises(ValueError, match=r"V \(3,\), eps0 \(2,\)"):
        jj.g_eff(THREE, [1.0, 2.0, 3.0], eps0=[1.0, 2.0])
    with pytest.raises(ValueError, match=r"ThreeElement.k has shape \(2,\).*jax.vmap"):
        jj.g_eff(jj.ThreeElement(jnp.asarray([0.1, 0.2]), 1.0), [1.0, 2.0, 3.0], eps0=1.0)
    with pytest.raises(ValueError, match="must be a number"):
        jj.g_eff(THREE, ["a"], eps0=1.0)
    # a batch of materials is a vmap over models
    ks = jnp.asarray([0.1, 0.2])
    out = jax.vmap(lambda k: jj.g_eff(jj.ThreeElement(k, 1.0), 1.0, eps0=1.0))(ks)
    assert out.shape == (2,) and np.all(np.asarray(out) > 1)


def _x64(on):
    enable = getattr(jax, "enable_x64", None)
    if enable is None:  # older JAX
        from jax.experimental import enable_x64 as enable
    return enable(on)


def test_float32_unrepresentable_velocities_say_so():
    with _x64(False):
        with pytest.raises(ValueError, match=r"V = 1e-300 is not representable in float32.*x64"):
            jj.g_eff(THREE, 1e-300, eps0=1.0)
        with pytest.raises(ValueError, match="not representable in float32"):
            jj.dwell_time(THREE, jnp.float32(1e-38), eps0=1.0)  # subnormal: flushed to 0
        with pytest.raises(ValueError, match="not representable in float32"):
            jj.g_eff(THREE, 1e39, eps0=1.0)
        t = jj.dwell_time(THREE, jnp.float32(2e-38), eps0=1.0)  # the smallest normal decade
        assert t.dtype == jnp.float32 and np.isfinite(float(t)) and float(t) > 1e35
    assert float(jj.g_eff(THREE, 1e-300, eps0=1.0)) == pytest.approx(1.0)  # fine in float64
