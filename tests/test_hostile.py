"""Hostile and careless input: each case once misbehaved (issue 12), now fails cleanly.

The promises checked here are the README's: one clear error naming the offending
value (file, line and column for files), nothing written on failure, finite values
and gradients under ``jit`` with the invalid lanes flagged.
"""

import warnings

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
