import jax.numpy as jnp
import numpy as np
import pytest

import jkr_jax as jj

R, E, W = 2e-3, 1.0e6, 0.04
MODEL = jj.Prony(jnp.asarray([0.5, 0.49]), jnp.asarray([1e-3, 1.0]), E_inf=E)
EPS_INF = 1e-6


def _simulated_force(a, da_dt):
    return np.asarray(jj.viscoelastic_contact(MODEL, a, da_dt, R=R, w=W, eps_inf=EPS_INF).force)


def test_local_slope_is_exact_for_polynomials_on_a_non_uniform_grid():
    rng = np.random.default_rng(0)
    t = np.sort(rng.uniform(0, 10, 80))
    y = 3 - 2 * t + 0.5 * t**2
    slope, stderr = jj.local_slope(t, y, window=9, order=2)
    np.testing.assert_allclose(slope, -2 + t, rtol=1e-9, atol=1e-9)
    assert np.all(stderr < 1e-8)
    # the window really matters: a linear fit cannot follow the curvature exactly
    linear, _ = jj.local_slope(t, y, window=9, order=1)
    assert np.max(np.abs(linear - (-2 + t))) > 1e-3


def test_local_slope_standard_error_tracks_the_noise():
    rng = np.random.default_rng(1)
    t = np.linspace(0, 1, 2000)
    noise = 1e-3
    slopes, errors = [], []
    for _ in range(20):
        y = 5 * t + rng.normal(0, noise, t.size)
        s, e = jj.local_slope(t, y, window=21, order=1)
        slopes.append(s[1000])
        errors.append(e[1000])
    assert np.std(slopes) == pytest.approx(np.mean(errors), rel=0.4)


def test_noise_free_jkr_test_reduces_to_g_eff_exactly():
    # a(t) quadratic in each half, so the order-2 local fit gives the exact da/dt
    t = np.linspace(0.0, 2.0, 401)
    a = np.where(t < 1, 1e-4 + 2e-4 * t - 0.5e-4 * t**2, 2.5e-4 - 1e-4 * (t - 1) ** 2)
    da_dt = np.where(t < 1, 2e-4 - 1e-4 * t, -2e-4 * (t - 1))
    F = _simulated_force(jnp.asarray(a), jnp.asarray(da_dt))
    data = jj.reduce_jkr(t, a, F, R=R, E_inf=E, window=7)
    assert {"growing", "receding"} == set(data.contact)
    inside = (np.abs(data.time - 1.0) > 0.02) & (data.time > 0.02) & (data.time < 1.98)
    for label in ("growing", "receding"):
        sel = inside & (data.contact == label)
        want = W * np.asarray(jj.g_eff(MODEL, data.velocity[sel], eps_inf=EPS_INF, contact=label))
        np.testing.assert_allclose(data.G[sel], want, rtol=1e-8)


def test_noisy_jkr_test_reduces_to_g_eff_within_two_percent():
    rng = np.random.default_rng(2)
    t = np.linspace(0.0, 40.0, 4001)
    a_true = 2e-4 + 1e-4 * np.sin(2 * np.pi * t / 40) ** 3 + 1e-4 * t / 40
    da_true = np.gradient(a_true, t)
    F_true = _simulated_force(jnp.asarray(a_true), jnp.asarray(da_true))
    a = a_true * (1 + rng.normal(0, 2e-5, t.size))
    F = F_true + rng.normal(0, 1e-4 * np.max(np.abs(F_true)), t.size)
    data = jj.reduce_jkr(t, a, F, R=R, E_inf=E, window=41)
    assert len(data) > 1000 and {"growing", "receding"} == set(data.contact)
    # where the edge really moves (well above the rest threshold)
    fast = data.velocity > 2e-6
    for label in ("growing", "receding"):
        sel = fast & (data.contact == label)
        assert np.count_nonzero(sel) > 200
        want = W * np.asarray(jj.g_eff(MODEL, data.velocity[sel], eps_inf=EPS_INF, contact=label))
        assert np.median(np.abs(data.G[sel] / want - 1)) < 0.02
        assert np.quantile(np.abs(data.G[sel] / want - 1), 0.9) < 0.05


def test_points_at_rest_are_dropped():
    t = np.linspace(0, 1, 200)
    a = np.full_like(t, 2e-4) + np.random.default_rng(3).normal(0, 1e-9, t.size)
    F = _simulated_force(jnp.asarray(a), jnp.zeros_like(jnp.asarray(a)))
    data = jj.reduce_jkr(t, a, F, R=R, E_inf=E)
    assert len(data) < 0.05 * t.size


def test_peel_reduction():
    F = np.array([0.5, 1.0, 2.0])
    d = jj.reduce_peel(F, angle=90, width=0.02, velocity=[1e-5, 1e-4, 1e-3])
    np.testing.assert_allclose(d.G, F / 0.02, rtol=1e-14)
    assert list(d.contact) == ["receding"] * 3
    d = jj.reduce_peel(F, angle=180, width=0.02, crosshead_speed=2e-4)
    np.testing.assert_allclose(d.G, 2 * F / 0.02, rtol=1e-14)
    np.testing.assert_allclose(d.velocity, 1e-4, rtol=1e-14)
    d = jj.reduce_peel(F, angle=90, width=0.02, velocity=1e-4, arm_thickness=1e-4, arm_modulus=1e9)
    np.testing.assert_allclose(d.G, F / 0.02 + F**2 / (2 * 0.02**2 * 1e-4 * 1e9), rtol=1e-14)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(time=[0.0, 1.0, 1.0, 2.0]), r"strictly increasing; time\[2\]"),
        (dict(radius=[1e-4, -1e-4, 1e-4, 1e-4]), r"radius\[1\] = -0.0001"),
        (dict(force=[0.0, 0.1, 0.2]), "force has 3 values"),
        (dict(force=[0.0, np.nan, 0.1, 0.2]), r"force\[1\] = nan"),
    ],
)
def test_bad_jkr_columns(kwargs, match):
    columns = dict(time=[0.0, 1.0, 2.0, 3.0], radius=[1e-4, 2e-4, 3e-4, 4e-4], force=[0.0] * 4)
    columns.update(kwargs)
    with pytest.raises(ValueError, match=match):
        jj.reduce_jkr(columns["time"], columns["radius"], columns["force"], R=R, E_inf=E, window=3)


def test_bad_peel_input():
    with pytest.raises(ValueError, match="angle"):
        jj.reduce_peel([1.0], angle=0, width=0.01, velocity=1e-3)
    with pytest.raises(ValueError, match="exactly one"):
        jj.reduce_peel([1.0], angle=90, width=0.01)
    with pytest.raises(ValueError, match="both arm_thickness"):
        jj.reduce_peel([1.0], angle=90, width=0.01, velocity=1e-3, arm_thickness=1e-4)
    with pytest.raises(ValueError, match=r"force\[0\]"):
        jj.reduce_peel([-1.0], angle=90, width=0.01, velocity=1e-3)
    with pytest.raises(ValueError, match="R must be positive"):
        jj.reduce_jkr([0, 1, 2], [1e-4] * 3, [0.0] * 3, R=-1.0, E_inf=E, window=3)


def test_reduced_data_is_plain_float64_numpy():
    d = jj.reduce_peel([1.0], angle=90, width=0.01, velocity=1e-3)
    assert isinstance(d.G, np.ndarray) and d.G.dtype == np.float64
