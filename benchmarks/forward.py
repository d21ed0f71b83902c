"""Speed and accuracy of the forward model, side by side in one run.

    python benchmarks/forward.py            # full run (1e6 velocities), ~2 minutes
    python benchmarks/forward.py --quick    # small sizes, for a smoke test

Prints tables and writes ``benchmarks/results/forward.csv`` (one row per measurement)
and ``forward.md`` (the same tables with the machine they were measured on).
Times are medians over repeats, after a warm-up call that compiles; compile time is
reported separately.  Ratios compare measurements taken in this same run.
"""

import argparse
import os
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)  # a script, not the library: float64 available

import jax.numpy as jnp  # noqa: E402
import mpmath as mp  # noqa: E402
import numpy as np  # noqa: E402
from scipy import integrate, optimize  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))
sys.path.insert(0, os.path.dirname(__file__))
import reference  # noqa: E402
from _common import machine_description, print_row, timed, write_results  # noqa: E402

import jkr_jax as jj  # noqa: E402

RESULTS = os.path.join(os.path.dirname(__file__), "results")


def models(dtype):
    return {
        "ThreeElement": jj.ThreeElement(jnp.asarray(0.01, dtype), jnp.asarray(1.0, dtype)),
        "Prony16": jj.Prony(
            jnp.full((16,), 0.99 / 16, dtype), jnp.logspace(-8, 8, 16, dtype=dtype)
        ),
    }


def mp_g_eff(model, V, contact):
    """mpmath reference for an exponential model, eps0 = 1."""
    c, log_tau = (np.asarray(a, np.float64) for a in model.modes())
    tau = np.exp(log_tau)
    k = float(model.k)
    crack = "opening" if contact == "receding" else "closing"

    def psi(kind, t):
        return reference.prony_functional(kind, k, c, tau, t)

    out = []
    with mp.workdps(30):
        for v in V:
            t = reference.dwell_time(lambda s: psi(crack, s), k, float(v), k)
            if contact == "receding":
                out.append(float(1 / psi("opening", t)))
            else:
                out.append(float(psi("coupling", t) ** 2 / psi("closing", t)))
    return np.array(out)


def scipy_g_eff(model, V):
    """What a user would write: quad for phi1,op inside brentq, one velocity at a time."""
    c, log_tau = (np.asarray(a, np.float64) for a in model.modes())
    tau = np.exp(log_tau)
    k = float(model.k)

    def psi(t):
        return k + np.sum(c * -np.expm1(-t / tau))

    def psi_op(t):
        # a careful user: relative tolerance only, and the modes' times as break points
        points = tau / t
        points = points[(points > 0) & (points < 1)]
        return integrate.quad(
            lambda u: 2 * (1 - u) * psi(t * u),
            0,
            1,
            points=points if len(points) else None,
            epsabs=0,
            epsrel=1e-10,
            limit=200,
        )[0]

    out = []
    for v in V:
        L = k / v
        t = optimize.brentq(lambda t, L=L: t * psi_op(t) - L, L, L / k, xtol=1e-300, rtol=1e-13)
        out.append(1 / psi_op(t))
    return np.array(out)


def sweep_benchmarks(rows, n_velocities, n_scipy, n_reference):
    for dtype in (jnp.float64, jnp.float32):
        for name, model in models(dtype).items():
            V = jnp.logspace(-6, 6, n_velocities, dtype=dtype)
            eps0 = jnp.asarray(1.0, dtype)

            @jax.jit
            def sweep(model, V, eps0=eps0):
                return jax.vmap(lambda v: jj.edge_response(model, v, eps0=eps0).g_eff)(V)

            compile_s, run_s = timed(sweep, model, V)
            g = np.asarray(sweep(model, V), np.float64)
            pick = np.linspace(0, n_velocities - 1, n_reference).astype(int)
            ref = mp_g_eff(model, np.asarray(V, np.float64)[pick], "receding")
            err = float(np.max(np.abs(g[pick] / ref - 1)))
            row = dict(
                section="sweep",
                model=name,
                dtype=jnp.dtype(dtype).name,
                n=n_velocities,
                seconds=run_s,
                per_point_s=run_s / n_velocities,
                compile_s=compile_s,
                max_rel_err=err,
            )
            if dtype == jnp.float64:
                sub = np.asarray(V, np.float64)[
                    np.linspace(0, n_velocities - 1, n_scipy).astype(int)
                ]
                t0 = time.perf_counter()
                g_scipy = scipy_g_eff(model, sub)
                scipy_per_point = (time.perf_counter() - t0) / n_scipy
                ref_sub = mp_g_eff(model, sub[: min(5, n_scipy)], "receding")
                row["scipy_per_point_s"] = scipy_per_point
                row["speedup_vs_scipy"] = scipy_per_point / row["per_point_s"]
                row["scipy_max_rel_err"] = float(
                    np.max(np.abs(g_scipy[: len(ref_sub)] / ref_sub - 1))
                )
            rows.append(row)
            print_row(row)


def gradient_benchmarks(rows, n):
    for name, model in models(jnp.float64).items():
        V = jnp.logspace(-6, 6, n)

        def loss(model, V):
            return jnp.sum(jnp.log(jj.edge_response(model, V, eps0=1.0).g_eff))

        fwd = jax.jit(loss)
        rev = jax.jit(jax.grad(loss))
        _, t_fwd = timed(fwd, model, V)
        _, t_rev = timed(rev, model, V)
        row = dict(
            section="gradient",
            model=name,
            dtype="float64",
            n=n,
            seconds=t_rev,
            forward_s=t_fwd,
            grad_over_forward=t_rev / t_fwd,
        )
        rows.append(row)
        print_row(row)


def knob_benchmarks(rows, n, quick=False):
    """Accuracy against mpmath and cost of each approximation knob."""
    V = jnp.logspace(-6, 6, n)
    # time quadrature (PowerLaw functionals) against mpmath
    t = np.logspace(-8, 8, 9)
    for expo in (2.0,) if quick else (0.5, 2.0):
        model = jj.PowerLaw(0.01, 1.0, expo)
        psi = reference.power_law_psi(0.01, 1.0, expo)
        with mp.workdps(25):
            want = np.array(
                [float(2 * reference.quadrature_functional("opening", psi, x)) for x in t]
            )
        for order, ppd in (
            [(8, 1), (12, 1)] if quick else [(4, 1), (8, 1), (12, 1), (8, 2), (16, 1)]
        ):
            quad = jj.TimeQuadrature(order=order, panels_per_decade=ppd)
            err = float(
                np.max(np.abs(np.asarray(jj.phi1_opening(model, t, quadrature=quad)) / want - 1))
            )
            fn = jax.jit(
                lambda m, V, q=quad: (
                    jj.edge_response(m, V, eps0=1.0, solver=jj.DwellSolver(quadrature=q)).g_eff
                )
            )
            _, secs = timed(fn, model, V, repeats=3)
            row = dict(
                section="knob",
                model=f"PowerLaw n={expo}",
                knob=f"TimeQuadrature(order={order}, panels_per_decade={ppd}) [{quad.size} nodes]",
                dtype="float64",
                n=n,
                seconds=secs,
                max_rel_err=err,
                default=(quad == jj.TimeQuadrature()),
            )
            rows.append(row)
            print_row(row)
    # log-normal spectrum discretisation (sigma = 3) against a fine rule
    base = dict(
        c=jnp.asarray([0.6, 0.39]), tau=jnp.asarray([1e-3, 10.0]), sigma=jnp.asarray([1.0, 3.0])
    )
    fine = jj.LogNormalSpectrum(**base, order=16, panels=48)
    ref = np.asarray(jj.g_eff(fine, V, eps0=1.0))
    settings = [(8, 12), (12, 16)] if quick else [(8, 12), (8, 16), (12, 16), (8, 32), (16, 16)]
    for order, panels in settings:
        model = jj.LogNormalSpectrum(**base, order=order, panels=panels)
        fn = jax.jit(lambda m, V: jj.edge_response(m, V, eps0=1.0).g_eff)
        _, secs = timed(fn, model, V, repeats=3)
        err = float(np.max(np.abs(np.asarray(fn(model, V)) / ref - 1)))
        row = dict(
            section="knob",
            model="LogNormalSpectrum sigma=3",
            knob=f"order={order}, panels={panels} [{2 * order * panels} modes]",
            dtype="float64",
            n=n,
            seconds=secs,
            max_rel_err=err,
            default=(order, panels) == (12, 16),
        )
        rows.append(row)
        print_row(row)
    # root-solve steps: error against a 40-step solve, k = 1e-4
    model = jj.ThreeElement(1e-4, 1.0)
    ref = np.asarray(
        jj.edge_response(model, V, eps0=1.0, solver=jj.DwellSolver(max_steps=40)).g_eff
    )
    for steps in (2, 16) if quick else (2, 3, 4, 6, 16):
        fn = jax.jit(
            lambda m, V, s=steps: (
                jj.edge_response(m, V, eps0=1.0, solver=jj.DwellSolver(max_steps=s)).g_eff
            )
        )
        _, secs = timed(fn, model, V, repeats=3)
        err = float(np.max(np.abs(np.asarray(fn(model, V)) / ref - 1)))
        row = dict(
            section="knob",
            model="ThreeElement k=1e-4",
            knob=f"max_steps={steps}",
            dtype="float64",
            n=n,
            seconds=secs,
            max_rel_err=err,
            default=steps == 16,
        )
        rows.append(row)
        print_row(row)


def more_knob_benchmarks(rows, n, quick=False):
    """Root-solve tolerance, and closed form against quadrature for the same material."""
    model = jj.ThreeElement(0.01, 1.0)
    V = jnp.logspace(-6, 6, n)
    pick = np.linspace(0, n - 1, 5 if quick else 15).astype(int)
    ref = mp_g_eff(model, np.asarray(V)[pick], "receding")
    for rtol in (1e-4, 1e-12) if quick else (1e-3, 1e-5, 1e-8, 1e-11, None):
        fn = jax.jit(
            lambda m, V, r=rtol: (
                jj.edge_response(m, V, eps0=1.0, solver=jj.DwellSolver(rtol=r)).g_eff
            )
        )
        _, secs = timed(fn, model, V, repeats=5)
        err = float(np.max(np.abs(np.asarray(fn(model, V))[pick] / ref - 1)))
        row = dict(
            section="knob",
            model="ThreeElement k=0.01",
            dtype="float64",
            n=n,
            seconds=secs,
            max_rel_err=err,
            knob=f"rtol={rtol or '4 ulp'}",
            default=rtol is None,
        )
        rows.append(row)
        print_row(row)

    def psi(t, p):  # the same three-element law, as a user function: time quadrature
        return 1.0 - (1.0 - p["k"]) * jnp.exp(-t / p["T"])

    generic = jj.CreepFunction(psi, {"k": jnp.asarray(0.01), "T": jnp.asarray(1.0)})
    cases = [("closed form (exact kernels)", model, None)] + [
        (f"CreepFunction, TimeQuadrature(order={o})", generic, jj.TimeQuadrature(order=o))
        for o in ((8, 12) if quick else (4, 8, 12, 16))
    ]
    for label, m, quad in cases:
        kw = {} if quad is None else {"solver": jj.DwellSolver(quadrature=quad)}
        fn = jax.jit(lambda m, V, kw=kw: jj.edge_response(m, V, eps0=1.0, **kw).g_eff)
        _, secs = timed(fn, m, V, repeats=5)
        err = float(np.max(np.abs(np.asarray(fn(m, V))[pick] / ref - 1)))
        row = dict(
            section="knob",
            model="ThreeElement k=0.01 as",
            dtype="float64",
            n=n,
            seconds=secs,
            max_rel_err=err,
            knob=label,
            default=quad is None or quad == jj.TimeQuadrature(),
        )
        rows.append(row)
        print_row(row)


def pareto_plot(rows, path):
    """Error against time for each knob family (and the dtype), defaults starred."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import NullFormatter

    families = {}
    for r in rows:
        if r["section"] == "knob":
            family = r["model"]
            if family.endswith(" as"):
                family = family[:-3] + ": closed form vs quadrature"
            for name in ("rtol", "max_steps"):
                if r["knob"].startswith(name):
                    family += f": {name}"
            families.setdefault(family, []).append((r["seconds"], r["max_rel_err"], r["default"]))
        elif r["section"] == "sweep":
            families.setdefault(f"{r['model']}: dtype", []).append(
                (r["seconds"], r["max_rel_err"], r["dtype"] == "float64")
            )
    fig = Figure(figsize=(10, 6.5))
    n = len(families)
    cols = 3
    for i, (family, points) in enumerate(families.items()):
        ax = fig.add_subplot((n + cols - 1) // cols, cols, i + 1)
        t, e, d = (np.array(x) for x in zip(*points))
        e = np.maximum(e, 1e-17)
        ax.plot(t, e, "o", color="tab:blue")
        ax.plot(t[d], e[d], "*", ms=14, color="tab:red", label="default")
        ax.set(xscale="log", yscale="log", title=family)
        for axis in (ax.xaxis, ax.yaxis):  # narrow log ranges: no crowded minor labels
            axis.set_minor_formatter(NullFormatter())
        ax.set_xticks([t.min(), t.max()], [f"{t.min():.2g}", f"{t.max():.2g}"])
        ax.title.set_fontsize(8)
        ax.tick_params(labelsize=7)
        if i % cols == 0:
            ax.set_ylabel("max relative error", fontsize=8)
        if i >= n - cols:
            ax.set_xlabel("seconds (after compile)", fontsize=8)
    fig.suptitle("Speed against accuracy of every knob (red star: the default)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="small sizes (smoke test)")
    parser.add_argument("--out", default=RESULTS, help="results folder")
    args = parser.parse_args(argv)
    n = 10_000 if args.quick else 1_000_000
    machine = machine_description()
    print(machine)
    rows = []
    sweep_benchmarks(rows, n, n_scipy=5 if args.quick else 100, n_reference=5 if args.quick else 25)
    gradient_benchmarks(rows, 100 if args.quick else 10_000)
    knob_benchmarks(rows, 200 if args.quick else 10_000, quick=args.quick)
    more_knob_benchmarks(rows, 200 if args.quick else 10_000, quick=args.quick)
    write_results(rows, args.out, machine, "forward", "Forward-model benchmark")
    pareto_plot(rows, os.path.join(args.out, "pareto.png"))
    print(f"wrote {os.path.join(args.out, 'forward.csv')}, forward.md and pareto.png")
    return rows


if __name__ == "__main__":
    main()
