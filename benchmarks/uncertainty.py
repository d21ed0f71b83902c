"""Are the fit's bands honest?  Coverage of the truth across noise realisations.

    python benchmarks/uncertainty.py            # 50 realisations of each truth (~10 min)
    python benchmarks/uncertainty.py --quick    # 8 realisations (smoke test)
    python benchmarks/uncertainty.py --only 3-mode --realisations 20
    python benchmarks/uncertainty.py --modes-per-decade 3   # the fit's grid density

Each truth is sampled at 30 receding + 30 growing velocities over
``V = 3e-11 … 1e-2 m/s`` (``eps_inf = 5e-10 m``) with 3 % Gaussian noise on G and
σ given, then fitted with `jkr_jax.fit`'s defaults.  For every realisation and
every band (``laplace``: the plain Laplace band at the chosen λ, what `fit` gave
before issue 16; ``bias-aware``: the default since, which adds the estimated
smoothing bias, `docs/theory.md` §14), on 60 log-spaced times inside the fit's
``dwell_window``:

* ``pointwise``: fraction of the times whose 95 % band covers the truth's ψ (mean,
  smallest and largest over realisations);
* ``all_points``: whether the pointwise band covers the truth at every time;
  ``simultaneous``: the same for the simultaneous 95 % band (``creep(t,
  simultaneous=True)``), which should hold in 95 % of realisations;
* ``w_cover``, ``k_cover``: whether the 95 % intervals of w and k (in ln w, ln k, from
  ``w_sd``/``k_sd``) contain the truth;
* ``width``: median of ``ln(upper/lower)`` of the pointwise band (relative width);
* ``psi_err``: largest relative error of the fitted ψ in the window (median);
* ``fit_s``: median seconds per fit.

Truths: ``three-element`` (one mode, both plateaus probed), ``3-mode`` (the
case of issue 16), ``log-normal`` (a broad continuous spectrum, 3 decades wide)
and ``no-fast-plateau`` (modes faster than the shortest dwell time: k is not
fixed by the data).

``--alternatives`` adds, on the same fits, two bands measured and rejected
(``docs/theory.md`` §14), in the section ``alternatives``: ``mse``, the estimator's
frequentist spread (the sandwich ``s² H⁻¹JᵀJH⁻¹``) plus the estimated bias b² (the
Laplace variance already holds the prior's expected bias, which b² counts again), and
``rbc``, robust bias correction (the band of the undersmoothed fit, its centre and its
Laplace spread at ``lam_under``).

Writes ``benchmarks/results/uncertainty.csv`` and ``uncertainty.md``.
"""

import argparse
import os
import statistics
import sys
import time
import warnings

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from _common import knobs, machine_description, print_row, write_results  # noqa: E402

import jkr_jax as jj  # noqa: E402
from jkr_jax import _inverse as inv  # noqa: E402
from jkr_jax._runtime._arrays import x64  # noqa: E402

RESULTS = os.path.join(os.path.dirname(__file__), "results")
EPS_INF, W, NOISE, LEVEL = 5e-10, 0.05, 0.03, 0.95
V = np.logspace(np.log10(3e-11), -2, 30)
TRUTHS = {
    "three-element": lambda: jj.ThreeElement(k=0.05, T=1e-3),
    "3-mode": lambda: jj.Prony(
        c=jnp.asarray([0.45, 0.35, 0.19]), tau=jnp.asarray([1e-4, 1e-2, 1.0])
    ),
    "log-normal": lambda: jj.LogNormalSpectrum(
        c=jnp.asarray([0.9]), tau=jnp.asarray([1e-3]), sigma=jnp.asarray([3.0])
    ),
    "no-fast-plateau": lambda: jj.Prony(
        c=jnp.asarray([0.5, 0.3, 0.15]), tau=jnp.asarray([3e-10, 1e-7, 1e-4])
    ),
}
KINDS = ("laplace", "bias-aware")
ALTERNATIVES = ("mse", "rbc")


def clean_data(truth):
    """Noise-free ``(V, G, contact)`` of a truth: 30 receding + 30 growing points."""
    with x64():
        g = [np.asarray(jj.g_eff(truth, jnp.asarray(V), eps_inf=EPS_INF, contact=c))
             for c in ("receding", "growing")]  # fmt: skip
    contact = np.array(["receding"] * V.size + ["growing"] * V.size)
    return np.concatenate([V, V]), W * np.concatenate(g), contact


def band_of(result, t, kind):
    """The 95 % band of ψ(t): the fit's (``bias-aware``, the default) or the plain
    Laplace band at the chosen λ that `fit` gave before issue 16 (``laplace``)."""
    s = result._solution
    if kind == "laplace":
        return inv.creep_band(s.theta, result._problem, result._cfg, result.covariance, t, LEVEL)
    if kind == "sample-plain":  # the posterior draws' quantiles alone, without the bias
        return inv.creep_band(
            s.theta, result._problem, result._cfg, result.covariance, t, LEVEL,
            samples=result.samples,
        )  # fmt: skip
    return result.creep(t, level=LEVEL)


def _alternative(result, t, kind):
    """``(centre, sd, multiplier, lw, sw, lk, sk)`` of an alternative band of ln ψ(t)
    (`ALTERNATIVES`): its centre and standard deviation at each t, the simultaneous
    multiplier of the sd, and the centre and sd of ln w and ln k."""
    s, problem, cfg = result._solution, result._problem, result._cfg
    t = jnp.asarray(t)
    with x64():
        theta, under = jnp.asarray(s.theta), jnp.asarray(s.theta_under)
        log_k = lambda th: inv.spectrum(th, problem, cfg)[2]  # noqa: E731
        # JᵀJ of the weighted residuals, as the fit's Hessian has it
        gauss_newton = lambda th: inv.normal_equations(th, problem, cfg).jtj  # noqa: E731
        f, J = map(np.asarray, inv.log_psi_and_jacobian(theta, problem, cfg, t))
        if kind == "mse":
            fu = np.asarray(inv.log_psi_and_jacobian(under, problem, cfg, t)[0])
            jtj, C = np.asarray(gauss_newton(theta)), result.covariance
            S = C @ jtj @ C / result.noise  # the sandwich: the spread of θ̂ under noise
            g = np.asarray(jax.grad(log_k)(theta))
            var = np.einsum("ij,jk,ik->i", J, S, J) + (fu - f) ** 2
            bw, bk = float(under[0] - theta[0]), float(log_k(under) - log_k(theta))
            sw, sk = np.sqrt(S[0, 0] + bw**2), np.sqrt(g @ S @ g + bk**2)
            c = inv.sup_multiplier(J, S, LEVEL)
            return f, np.sqrt(var), c, float(theta[0]), sw, float(log_k(theta)), sk
        fu, Ju = map(np.asarray, inv.log_psi_and_jacobian(under, problem, cfg, t))
        jtj = gauss_newton(under)
        Q = inv.prior_precision(s.lam_under, problem, theta.size, theta.dtype, cfg)[1]
        Cu = result.noise * np.linalg.inv(np.asarray(inv.with_ridge(jtj + Q)))
        g = np.asarray(jax.grad(log_k)(under))
        sd = np.sqrt(np.einsum("ij,jk,ik->i", Ju, Cu, Ju))
        c = inv.sup_multiplier(Ju, Cu, LEVEL)
        return (
            fu,
            sd,
            c,
            float(under[0]),
            np.sqrt(Cu[0, 0]),
            float(log_k(under)),
            np.sqrt(g @ Cu @ g),
        )


def measure_alternative(result, truth, kind):
    """`measure` for an alternative band (`ALTERNATIVES`)."""
    t = np.logspace(*np.log10(result.dwell_window), 60)
    with x64():
        psi = np.log(np.asarray(truth.normalised(jnp.asarray(t))))
    centre, sd, c, lw, sw, lk, sk = _alternative(result, t, kind)
    z = inv.normal_quantile(LEVEL)
    inside = np.abs(psi - centre) <= z * sd
    return dict(
        pointwise=float(inside.mean()),
        all_points=float(inside.all()),
        simultaneous=float(np.all(np.abs(psi - centre) <= c * sd)),
        w_cover=float(abs(lw - np.log(W)) <= z * sw),
        k_cover=float(abs(lk - np.log(float(truth.k))) <= z * sk),
        width=float(np.median(2.0 * z * sd)),
        psi_err=float(np.max(np.abs(np.exp(centre - psi) - 1.0))),
    )


def intervals(result, kind):
    """95 % intervals ``(w_lo, w_hi, k_lo, k_hi)``, in ln w and ln k."""
    z = inv.normal_quantile(LEVEL)
    if kind == "laplace":
        s = result._solution
        sw, sk = np.sqrt(result.covariance[0, 0]), np.sqrt(float(s.log_k_var))
    elif kind == "sample-plain":
        post = result.samples
        sw, sk = np.std(post.flat(post.w)) / result.w, np.std(post.flat(post.k)) / result.k
    else:
        sw, sk = result.w_sd / result.w, result.k_sd / result.k
    w, k = result.w, result.k
    with np.errstate(over="ignore"):  # a k the data leave free: k_sd/k can be 1e6
        return w * np.exp(-z * sw), w * np.exp(z * sw), k * np.exp(-z * sk), k * np.exp(z * sk)


def measure(result, truth, kind):
    t = np.logspace(*np.log10(result.dwell_window), 60)
    with x64():
        psi = np.asarray(truth.normalised(jnp.asarray(t)))
    band = band_of(result, t, kind)
    inside = (band.lower <= psi) & (psi <= band.upper)
    w_lo, w_hi, k_lo, k_hi = intervals(result, kind)
    simultaneous = float("nan")
    if kind not in ("laplace", "sample-plain"):
        sim = result.creep(t, level=LEVEL, simultaneous=True)
        simultaneous = float(np.all((sim.lower <= psi) & (psi <= sim.upper)))
    return dict(
        pointwise=float(inside.mean()),
        all_points=float(inside.all()),
        simultaneous=simultaneous,
        w_cover=float(w_lo <= W <= w_hi),
        k_cover=float(k_lo <= float(truth.k) <= k_hi),
        width=float(np.median(np.log(band.upper / band.lower))),
        psi_err=float(np.max(np.abs(band.value / psi - 1.0))),
    )


def summary_of(ms):
    """Mean (and range of the pointwise) coverage over realisations, median width."""
    pw = [m["pointwise"] for m in ms]
    row = dict(pointwise=statistics.mean(pw), pointwise_min=min(pw), pointwise_max=max(pw))
    for key in ("all_points", "simultaneous", "w_cover", "k_cover"):
        row[key] = statistics.mean(m[key] for m in ms)
    row["width"] = statistics.median(m["width"] for m in ms)
    row["psi_err"] = statistics.median(m["psi_err"] for m in ms)
    return row


def study(name, realisations, seed=0, alternatives=False, **fit_kw):
    truth = TRUTHS[name]()
    V_all, G0, contact = clean_data(truth)
    rng = np.random.default_rng(seed)
    per_kind = {kind: [] for kind in KINDS + (ALTERNATIVES if alternatives else ())}
    seconds = []
    for _ in range(realisations):
        G = G0 * (1.0 + NOISE * rng.standard_normal(G0.size))
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = jj.fit(V_all, G, contact, sigma=NOISE * G0, eps_inf=EPS_INF, **knobs(**fit_kw))
        seconds.append(time.perf_counter() - t0)
        for kind in per_kind:
            alternative = kind in ALTERNATIVES
            per_kind[kind].append(
                (measure_alternative if alternative else measure)(result, truth, kind)
            )
    rows = []
    grid = fit_kw.get("modes_per_decade", inv.MODES_PER_DECADE)
    for kind, ms in per_kind.items():
        section = "alternatives" if kind in ALTERNATIVES else "coverage"
        row = dict(section=section, truth=name, band=kind, per_decade=grid)
        row["realisations"] = realisations
        row |= summary_of(ms)
        row["fit_s"] = statistics.median(seconds[1:] or seconds)
        rows.append(row)
        print_row(row)
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="8 realisations per truth")
    parser.add_argument("--realisations", type=int, default=None)
    parser.add_argument("--only", default=None, help="comma-separated truths")
    parser.add_argument("--modes-per-decade", type=float, default=None, help="fit's grid")
    parser.add_argument("--out", default=RESULTS, help="results folder")
    parser.add_argument(
        "--alternatives", action="store_true", help="also the rejected bands (ALTERNATIVES)"
    )
    args = parser.parse_args(argv)
    n = args.realisations or (8 if args.quick else 50)
    names = list(TRUTHS) if args.only is None else args.only.split(",")
    unknown = sorted(set(names) - set(TRUTHS))
    if unknown:
        parser.error(f"unknown truth(s) {unknown}; choose from {sorted(TRUTHS)}")
    kw = {} if args.modes_per_decade is None else {"modes_per_decade": args.modes_per_decade}
    rows = []
    for name in names:
        rows += study(name, n, alternatives=args.alternatives, **kw)
    note = (
        f"{machine_description()} {n} realisations per truth, 3 % noise, σ given, "
        f"{LEVEL:.0%} bands; pointwise: mean fraction of 60 times in the dwell window covered."
    )
    write_results(rows, args.out, note, "uncertainty", "Coverage of the fit's bands",
                  merge=True, key=("section", "truth", "band", "per_decade"))  # fmt: skip
    return rows


if __name__ == "__main__":
    jax.config.update("jax_enable_x64", True)
    main()
