"""Worked example: a viscoelastic JKR test, simulated, reduced and fitted back.

A three-element elastomer (k = 0.1, T = 1 s, E_inf* = 1 MPa) is pressed by a 2 mm
sphere and pulled off under displacement control at three speeds.  The cycles are
simulated with `jkr_cycle`, the a(t), F(t) records (with 0.01 % noise) are reduced to
G(V) with `reduce_jkr`, and `fit` recovers the creep function from them.  The
gradient of the pull-off force with respect to the material follows from `replay`.

Run:  python examples/jkr_cycle.py      (a few minutes on 2 CPU cores, mostly compilation)
"""

import jax
import numpy as np

import jkr_jax as jj

jax.config.update("jax_enable_x64", True)  # float64 for the gradient below

R, E, W, EPS_INF = 2e-3, 1e6, 0.04, 1e-6  # m, Pa, J/m², m
material = jj.ThreeElement(k=0.1, T=1.0, E_inf=E)
rng = np.random.default_rng(0)

print(" cycle  pull-off (mN)  separation (mN)  events")
parts = []
for duration in (100.0, 10.0, 1.0):  # approach to 6 um, hold, retract to -12 um
    times = [0.0, 0.4 * duration, 0.6 * duration, duration]
    delta = [-1e-6, 6e-6, 6e-6, -12e-6]
    res = jj.jkr_cycle(material, times, delta, control="displacement", R=R, w=W,
                       eps_inf=EPS_INF)  # fmt: skip
    kinds = ", ".join(kind for _, kind, *_ in res.events)
    print(f"{duration:5.0f} s  {1e3 * res.pull_off_force:12.4f}  "
          f"{1e3 * res.separation_force:15.4f}  {kinds}")  # fmt: skip
    c = res.radius > 0
    a = res.radius[c] * (1 + 1e-4 * rng.standard_normal(c.sum()))
    F = res.force[c] + 1e-4 * np.abs(res.force[c]).max() * rng.standard_normal(c.sum())
    parts.append(jj.reduce_jkr(res.time[c], a, F, R=R, E_inf=E, window=15))

elastic = jj.jkr_pull_off(R, E, W, control="displacement")
print(f"relaxed JKR: pull-off {-1.5e3 * np.pi * W * R:.4f} mN, "
      f"separation {1e3 * float(elastic.force):.4f} mN")  # fmt: skip

# the fastest cycle's pull-off force and its sensitivity to the material
grad = jax.grad(lambda m: res.replay(m).pull_off_force)(material)
print(f"d(pull-off)/dk = {float(grad.k):.4e} N,  d(pull-off)/dT = {float(grad.T):.4e} N/s")

V = np.concatenate([d.velocity for d in parts])
G = np.concatenate([d.G for d in parts])
contact = np.concatenate([d.contact for d in parts])
result = jj.fit(V, G, contact, eps_inf=EPS_INF, E_inf=E)
print(f"fit: w = {result.w:.5f} ± {result.w_sd:.5f} J/m² (true {W}), "
      f"k = {result.k:.4f} ± {result.k_sd:.4f} (true 0.1)")  # fmt: skip
t = np.geomspace(*result.dwell_window, 7)
band = result.creep(t)
print("      t (s)   psi fitted  [95 % band]          psi true")
for ti, v, lo, hi, true in zip(t, band.value, band.lower, band.upper, material.normalised(t)):
    print(f"{ti:11.3g}  {float(v):10.4f}  [{float(lo):.4f}, {float(hi):.4f}]  {float(true):10.4f}")
