"""fit_cycles: w and the spectrum from raw JKR cycles through the differentiable replay."""

import jax.numpy as jnp
import numpy as np
import pytest

import jkr_jax as jj

R, W, EPS_INF, E_INF = 2e-3, 0.04, 1e-6, 1e6
TRUTH = jj.Prony(c=jnp.asarray([0.2, 0.3, 0.3, 0.15]), tau=jnp.asarray([1e-2, 1e-1, 1.0, 10.0]),
                 E_inf=E_INF)  # fmt: skip
APPROACH = [0.0, 10.0, 15.0, 25.0], [-1e-6, 6e-6, 6e-6, -12e-6]


def _records(seed=0, slowness=(1.0, 10.0), n=300):
    """Cycles of TRUTH at two rates, force noise 0.1 % of its range, radius 0.5 µm."""
    rng = np.random.default_rng(seed)
    records = []
    for slow in slowness:
        times = [slow * t for t in APPROACH[0]]
        res = jj.jkr_cycle(TRUTH, times, APPROACH[1], R=R, w=W, eps_inf=EPS_INF, n_save=n)
        s_force, s_radius = 1e-3 * float(np.max(np.abs(res.force))), 0.5e-6
        force = res.force + s_force * rng.normal(size=n)
        radius = np.maximum(res.radius + s_radius * rng.normal(size=n) * (res.radius > 0), 0.0)
        records.append(jj.CycleData(res.time, force, radius, times=times, values=APPROACH[1],
                                    sigma_force=s_force, sigma_radius=s_radius))  # fmt: skip
    return records


def test_a_fit_of_cycles_needs_cycle_records():
    with pytest.raises(ValueError, match="fit_cycles needs CycleData records"):
        jj.fit_cycles([], R=R, eps_inf=EPS_INF, E_inf=E_INF)
    with pytest.raises(ValueError, match="fit_cycles needs CycleData records"):
        jj.fit_cycles([{"time": [0, 1]}], R=R, eps_inf=EPS_INF, E_inf=E_INF)


@pytest.mark.slow
def test_fit_cycles_recovers_a_known_spectrum_from_noisy_cycles():
    """Two noisy approach-retract cycles, ten times apart in rate: every sample of force
    and radius fitted through the replay's Jacobian (no G(V) reduction)."""
    fit = jj.fit_cycles(_records(), R=R, eps_inf=EPS_INF, E_inf=E_INF, lam=1e-2)
    assert fit.converged
    assert fit.w == pytest.approx(W, rel=5e-3) and abs(fit.w - W) < 4 * fit.w_sd
    assert fit.reduced_chi2 == pytest.approx(1.0, abs=0.3)  # sigma given: chi2 per dof ~ 1
    t = np.geomspace(0.05, 20.0, 12)
    psi = fit.creep(t)
    truth = np.asarray(TRUTH.normalised(jnp.asarray(t)))
    np.testing.assert_allclose(psi.value, truth, rtol=0.05)
    assert np.mean((psi.lower <= truth) & (truth <= psi.upper)) >= 0.75
    assert len(fit.cycles) == 2 and fit.n_points == 2 * 2 * 300
