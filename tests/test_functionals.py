import jax
import jax.numpy as jnp
import mpmath as mp
import numpy as np
import pytest
from helpers import tolerance
from reference import (
    KINDS,
    power_law_functional,
    power_law_psi,
    prony_functional,
    quadrature_functional,
)

import jkr_jax as jj
from jkr_jax._functionals import normalised_functional

FUNCTIONS = {
    "creep": jj.phi,
    "coupling": jj.phi0,
    "opening": jj.phi1_opening,
    "closing": jj.phi1_closing,
}


def _cast(model, dtype):
    return jax.tree.map(lambda x: jnp.asarray(x, dtype), model)


def _rel(got, want):
    got = np.asarray(got, np.float64)
    return np.max(np.abs(got / np.asarray(want, np.float64) - 1))


@pytest.mark.parametrize("kind", KINDS)
def test_three_element_matches_mpmath(kind, dtype):
    k, T, E = 0.01, 2.5, 3.0
    model = _cast(jj.ThreeElement(k, T, E), dtype)
    x = np.logspace(-12, 12, 97)
    got = FUNCTIONS[kind](model, jnp.asarray(x * T, dtype))
    want = [float(2 / mp.mpf(E) * prony_functional(kind, k, [1 - k], [T], xi * T)) for xi in x]
    assert got.dtype == dtype
    assert _rel(got, want) < tolerance(dtype, 1e-12, 1e-4)


@pytest.mark.parametrize("kind", KINDS)
def test_prony_over_24_decades_matches_mpmath(kind, dtype):
    tau = np.logspace(-12, 12, 7)
    # dyadic weights: 1 - sum(c) = 2**-13 exactly (a generic sum near 1 loses eps/k)
    c = np.array([0.25, 0.125, 0.25, 0.0625, 0.125, 0.0625, 0.125 - 2.0**-13])
    model = _cast(jj.Prony(c, tau), dtype)
    t = np.logspace(-24, 24, 193)  # t/tau_i spans [1e-36, 1e36] for the extreme modes
    got = FUNCTIONS[kind](model, jnp.asarray(t, dtype))
    k = 1 - mp.fsum(c)
    want = [float(2 * prony_functional(kind, k, c, tau, ti)) for ti in t]
    assert _rel(got, want) < tolerance(dtype, 1e-12, 1e-4)


@pytest.mark.parametrize("n", [0.3, 1.0, 2.0])
@pytest.mark.parametrize("kind", ["coupling", "opening", "closing"])
def test_power_law_default_quadrature_matches_mpmath(kind, n, dtype):
    k, T = 0.01, 3.0
    model = _cast(jj.PowerLaw(k, T, n), dtype)
    x = np.logspace(-8, 8, 9)
    got = FUNCTIONS[kind](model, jnp.asarray(x * T, dtype))
    with mp.workdps(25):
        want = [float(2 * power_law_functional(kind, k, T, n, xi * T)) for xi in x]
    assert _rel(got, want) < tolerance(dtype, 1e-8, 1e-3)


@pytest.mark.parametrize("n", [0.3, 2.0])
def test_power_law_closed_form_reference_is_the_quadrature_of_its_definition(n):
    # the hypergeometric closed form the tests compare with is ∫ w(u) ψ(t u) du itself
    k, T = 0.01, 3.0
    psi = power_law_psi(k, T, n)
    with mp.workdps(25):
        for kind in ("coupling", "opening", "closing"):
            for t in (1e-4 * T, T, 1e4 * T):
                quad = quadrature_functional(kind, psi, t)
                closed = power_law_functional(kind, k, T, n, t)
                assert abs(closed / quad - 1) < 1e-20, (kind, t)


def test_power_law_quadrature_is_not_exact_when_coarse():
    # the knob matters: a coarse rule is measurably worse (so the test above can fail)
    model = jj.PowerLaw(0.01, 1.0, 2.0)
    coarse = jj.TimeQuadrature(order=2, panels_per_decade=1, decades=20)
    t = jnp.asarray([1e-3, 1.0, 1e3])
    want = [float(2 * power_law_functional("opening", 0.01, 1.0, 2.0, float(ti))) for ti in t]
    assert _rel(jj.phi1_opening(model, t, quadrature=coarse), want) > 1e-6
    assert _rel(jj.phi1_opening(model, t), want) < 1e-10


@pytest.mark.parametrize("kind", ["coupling", "opening", "closing"])
def test_log_normal_spectrum_matches_mpmath_double_integral(kind):
    c, tau, sigma = [0.6, 0.39], [1e-3, 10.0], [1.0, 3.0]
    model = jj.LogNormalSpectrum(jnp.asarray(c), jnp.asarray(tau), jnp.asarray(sigma))
    t = np.logspace(-6, 6, 7)
    got = FUNCTIONS[kind](model, jnp.asarray(t))
    from reference import complement

    def want(ti):
        with mp.workdps(20):
            total = 1 - mp.fsum(c)
            for cj, tj, sj in zip(c, tau, sigma):

                def integrand(z, tj=tj, sj=sj):
                    return mp.npdf(z) * complement(kind, ti / (tj * mp.exp(sj * z)))

                total += cj * mp.quad(integrand, mp.linspace(-12, 12, 25))
            return 2 * float(total)

    assert _rel(got, [want(ti) for ti in t]) < 1e-11


def test_creep_function_wrapper_reproduces_exact_modes():
    def psi(t, p):
        return 1.0 - (1.0 - p["k"]) * jnp.exp(-t / p["T"])

    wrapped = jj.CreepFunction(psi, {"k": jnp.asarray(0.02), "T": jnp.asarray(1.5)}, E_inf=2.0)
    exact = jj.ThreeElement(0.02, 1.5, E_inf=2.0)
    t = jnp.logspace(-6, 6, 25)
    assert float(wrapped.k) == pytest.approx(0.02)
    for kind, f in FUNCTIONS.items():
        assert _rel(f(wrapped, t), f(exact, t)) < 1e-12, kind


def test_appendix_a_closed_forms_with_their_labels_swapped():
    # The paper prints the phi_1,op formula under the phi_1,cl label and vice versa
    # (docs/theory.md). Evaluate the printed formulas where they are stable.
    k, T = 0.01, 1.0
    model = jj.ThreeElement(k, T)
    x = np.logspace(-1, 2, 31)
    e = np.exp(-x)
    printed_phi0 = 2 * (1 - (1 - k) / x * (1 - e))
    printed_under_cl_label = 2 * (1 - 2 * (1 - k) / x**2 * (1 - (1 + x) * e))
    printed_under_op_label = 2 * (1 + 2 * (1 - k) / x**2 * (1 - x - e))
    t = jnp.asarray(x * T)
    np.testing.assert_allclose(jj.phi0(model, t), printed_phi0, rtol=1e-13)
    np.testing.assert_allclose(jj.phi1_closing(model, t), printed_under_cl_label, rtol=1e-12)
    np.testing.assert_allclose(jj.phi1_opening(model, t), printed_under_op_label, rtol=1e-12)
    # the definitions themselves (Eq_Effective_Compliance_*) decide which is which
    with mp.workdps(30):
        for ti in [0.3, 3.0]:
            phi = lambda s: 2 * (1 - (1 - k) * mp.exp(-s / T))  # noqa: E731
            op = 2 / ti**2 * mp.quad(lambda s: (ti - s) * phi(s), [0, ti])
            cl = 2 / ti**2 * mp.quad(lambda s: s * phi(s), [0, ti])
            assert float(jj.phi1_opening(model, ti)) == pytest.approx(float(op), rel=1e-13)
            assert float(jj.phi1_closing(model, ti)) == pytest.approx(float(cl), rel=1e-13)


MODELS = {
    "three_element": lambda: jj.ThreeElement(0.01, 1.0, 2.0),
    "prony": lambda: jj.Prony(jnp.asarray([0.3, 0.5, 0.19]), jnp.asarray([1e-9, 1.0, 1e9])),
    "power_law": lambda: jj.PowerLaw(0.05, 1.0, 0.6),
    "log_normal": lambda: jj.LogNormalSpectrum(
        jnp.asarray([0.5, 0.4]), jnp.asarray([1e-2, 1e2]), jnp.asarray([1.0, 2.0])
    ),
}


@pytest.mark.parametrize("name", MODELS)
def test_identity_limits_and_monotonicity(name, dtype):
    model = _cast(MODELS[name](), dtype)
    t = jnp.asarray(np.logspace(-20, 20, 161), dtype)
    f0, op, cl = jj.phi0(model, t), jj.phi1_opening(model, t), jj.phi1_closing(model, t)
    # phi1op + phi1cl = 2 phi0
    np.testing.assert_allclose(op + cl, 2 * f0, rtol=tolerance(dtype, 1e-13, 2e-6))
    ends = jnp.asarray([0.0, jnp.inf], dtype)
    phi_0, phi_inf = 2 * model.k / model.E_inf, 2 / model.E_inf
    for f in FUNCTIONS.values():
        np.testing.assert_allclose(
            f(model, ends), [phi_0, phi_inf], rtol=tolerance(dtype, 1e-12, 1e-5)
        )
        values = np.asarray(f(model, t))
        assert np.all(np.diff(values) >= -tolerance(dtype, 1e-15, 1e-6) * values[1:])
        assert np.all((values >= phi_0 * (1 - 1e-6)) & (values <= phi_inf * (1 + 1e-6)))


def test_short_time_expansions():
    # phi1op(t) ~ phi(t/3), phi1cl(t) ~ phi(2t/3), phi0(t) ~ phi(t/2): relative error O(t^2)
    model = jj.ThreeElement(0.01, 1.0)
    for t, tol in [(1e-2, 1e-3), (1e-3, 1e-5)]:
        t = jnp.asarray(t)
        assert float(jj.phi1_opening(model, t) / jj.phi(model, t / 3)) == pytest.approx(1, abs=tol)
        assert float(jj.phi1_closing(model, t) / jj.phi(model, 2 * t / 3)) == pytest.approx(
            1, abs=tol
        )
        assert float(jj.phi0(model, t) / jj.phi(model, t / 2)) == pytest.approx(1, abs=tol)
    # and the expansion is not exact: at t = T the approximation is off by > 1 %
    t = jnp.asarray(1.0)
    assert abs(float(jj.phi1_opening(model, t) / jj.phi(model, t / 3)) - 1) > 1e-2


def test_dtype_follows_inputs():
    model32 = _cast(jj.ThreeElement(0.01, 1.0), jnp.float32)
    assert jj.phi0(model32, jnp.ones(3, jnp.float32)).dtype == jnp.float32
    # python scalars in the model do not force a dtype
    assert jj.phi0(jj.ThreeElement(0.01, 1.0), jnp.ones(3, jnp.float32)).dtype == jnp.float32
    assert jj.phi0(jj.ThreeElement(0.01, 1.0), jnp.ones(3, jnp.float64)).dtype == jnp.float64


def test_gradients_of_functionals_are_finite_at_extremes(dtype):
    model = _cast(jj.Prony(jnp.asarray([0.5, 0.499999]), jnp.asarray([1e-12, 1e12])), dtype)
    t = jnp.asarray(np.logspace(-30, 30, 61), dtype)
    for f in FUNCTIONS.values():
        g_model, g_t = jax.grad(lambda m, t: jnp.sum(f(m, t)), argnums=(0, 1))(model, t)
        for leaf in jax.tree.leaves((g_model, g_t)):
            assert np.all(np.isfinite(np.asarray(leaf)))


def test_negative_or_nan_time_is_rejected():
    model = jj.ThreeElement(0.01, 1.0)
    with pytest.raises(ValueError, match=r"t\[1\] = -1.0"):
        jj.phi0(model, jnp.asarray([1.0, -1.0]))
    with pytest.raises(ValueError, match="nan"):
        jj.phi1_opening(model, jnp.nan)


def test_unknown_functional_kind():
    with pytest.raises(ValueError, match="functional"):
        normalised_functional(jj.ThreeElement(0.1, 1.0), jnp.zeros(()), "sideways")


def test_eager_functionals_pad_to_lane_buckets_and_keep_shape_dtype_and_values():
    """Eager φ, φ0, φ1 are padded like the edge solve (`_runtime._buckets.lane_bucket`): the
    values are those of the exact shape, bit for bit, and so are shape and dtype."""
    from jkr_jax import _functionals

    model = jj.PowerLaw(0.01, 1.0, 0.5)
    t = np.concatenate([[0.0, np.inf], np.logspace(-6, 6, 98)]).reshape(10, 10)
    for kind, f in (("creep", jj.phi), ("coupling", jj.phi0), ("opening", jj.phi1_opening)):
        exact = _functionals._evaluate_core(
            kind, model, jnp.asarray(t), jj.TimeQuadrature(), jj.DoubleHertz()
        )
        value = f(model, t)
        assert value.shape == (10, 10) and value.dtype == exact.dtype
        np.testing.assert_array_equal(value, exact)
    m32 = jj.ThreeElement(k=jnp.float32(0.1), T=jnp.float32(1.0))
    assert jj.phi(m32, np.logspace(-3, 3, 5, dtype=np.float32)).dtype == jnp.float32
    assert jj.phi(m32, 2.0).dtype == jnp.float32  # a Python scalar stays weak
