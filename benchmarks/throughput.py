"""Throughput of G_eff sweeps from 1e2 to 1e7 velocities, gradient cost and scaling.

    python benchmarks/throughput.py            # full run, ~5 minutes on 2 cores
    python benchmarks/throughput.py --quick    # small sizes, for a smoke test

Next to jkr_jax (jit + vmap, float64, receding contact, eps0 = 1) it times the baselines a
user would otherwise write for the exponential models: a NumPy vectorised closed form of
φ1,op per mode with a vectorised bisection of the dwell-time equation, and a scipy
``quad`` + ``brentq`` loop (from ``forward.py``).  Sizes above ``CHUNK`` velocities are
swept in chunks with ``jax.lax.map`` so memory stays bounded (the compiled program's
buffer sizes are reported).  Also: the reverse-mode gradient of a 100-point loss with
respect to 8/32/128 Prony modes as a ratio to the forward pass, and log-log slopes of
time against velocities, modes and quadrature nodes; and ``table``: `jkr_jax.tabulate`
(build time, time per velocity, error against the exact path) for every model.

Writes ``results/throughput.csv``, ``.md`` and ``throughput.png``.  Times are medians over
repeats after a warm-up call that compiles; compile time is reported separately.
"""

import argparse
import os
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)  # a script, not the library

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(__file__))
from _common import machine_description, median_time, print_row, timed, write_results  # noqa: E402
from forward import scipy_g_eff  # noqa: E402

import jkr_jax as jj  # noqa: E402

RESULTS = os.path.join(os.path.dirname(__file__), "results")
CHUNK = 2**18  # velocities per chunk of a large sweep of a few modes (~120 MB for Prony16)


def chunk_size(model):
    """Velocities per chunk: buffers grow with the modes (or quadrature nodes) per velocity."""
    if isinstance(model, jj.AbstractExponentialCreep):
        modes = int(np.asarray(model.modes()[0]).size)
    else:
        modes = jj.TimeQuadrature().size
    return int(max(2**12, CHUNK // max(1, modes // 16)))


def models():
    return {
        "ThreeElement": jj.ThreeElement(0.01, 1.0),
        "Prony16": jj.Prony(jnp.full((16,), 0.99 / 16), jnp.logspace(-8, 8, 16)),
        "LogNormal2x192": jj.LogNormalSpectrum(
            c=jnp.asarray([0.6, 0.39]), tau=jnp.asarray([1e-3, 10.0]), sigma=jnp.asarray([1.0, 3.0])
        ),
        "PowerLaw": jj.PowerLaw(0.01, 1.0, 0.5),
    }


# ---------------------------------------------------------------------- jkr_jax
def sweep_fn(n, chunk):
    """jit(G_eff/w over n velocities), chunked with lax.map above ``chunk``."""

    def direct(model, V):
        return jax.vmap(lambda v: jj.edge_response(model, v, eps0=1.0).g_eff)(V)

    if n <= chunk:
        return jax.jit(direct)

    def chunked(model, V):
        pad = (-V.size) % chunk
        Vp = jnp.concatenate([V, jnp.full((pad,), V[-1])]).reshape(-1, chunk)
        return jax.lax.map(lambda v: direct(model, v), Vp).reshape(-1)[: V.size]

    return jax.jit(chunked)


def buffer_mb(compiled):
    """Argument + output + temporary buffers of a compiled program (MB)."""
    m = compiled.memory_analysis()
    if m is None:
        return float("nan")
    total = m.argument_size_in_bytes + m.output_size_in_bytes + m.temp_size_in_bytes
    return total / 1e6


# ---------------------------------------------------------------------- NumPy baseline
def numpy_g_eff(c, tau, V, iterations=64):
    """Receding G_eff/w, eps0 = 1: closed-form φ1,op per mode, vectorised bisection in ln t.

    ψ1,op(t) = 1 − Σ c_i 2(x − 1 + e^{−x})/x², x = t/τ_i (its series below x = 1e-2,
    where the closed form cancels);
    dwell time: V t ψ1,op(t) = k, with ln t in [ln(k/V), ln(1/V)].
    """
    c, tau, V = np.asarray(c)[None, :], np.asarray(tau)[None, :], np.asarray(V)[:, None]
    k = 1.0 - c.sum()

    def psi_op(log_t):
        x = np.exp(log_t) / tau
        small = x < 1e-2
        xs = np.where(small, 1.0, x)
        series = 1 - x / 3 + x**2 / 12 - x**3 / 60 + x**4 / 360 - x**5 / 2520
        kernel = np.where(small, series, 2 * (xs + np.expm1(-xs)) / xs**2)
        return 1.0 - np.sum(c * kernel, axis=1, keepdims=True)

    lo, hi = np.log(k / V), np.log(1.0 / V)
    target = np.log(k / V)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        above = mid + np.log(psi_op(mid)) > target
        lo, hi = np.where(above, lo, mid), np.where(above, mid, hi)
    return (1.0 / psi_op(0.5 * (lo + hi)))[:, 0]


# ---------------------------------------------------------------------- sections
def throughput(rows, sizes, big_sizes_for, n_scipy):
    for name, model in models().items():
        exponential = name in ("ThreeElement", "Prony16")
        if exponential:
            c, log_tau = (np.asarray(a) for a in model.modes())
            tau = np.exp(log_tau)
            sub = np.logspace(-6, 6, n_scipy)
            t0 = time.perf_counter()
            scipy_g_eff(model, sub)
            scipy_pp = (time.perf_counter() - t0) / n_scipy
        for n in sizes:
            if n > big_sizes_for.get(name, max(sizes)):
                continue
            V = jnp.logspace(-6, 6, n)
            chunk = chunk_size(model)
            # compiled ahead of time: its memory analysis and the timed calls share one
            # compilation (a jitted call and `.lower().compile()` compile separately)
            t0 = time.perf_counter()
            fn = sweep_fn(n, chunk).lower(model, V).compile()
            lowered_s = time.perf_counter() - t0
            repeats = 3 if n >= 1_000_000 else 7
            first_s, run_s = timed(fn, model, V, repeats=repeats)
            compile_s = lowered_s + first_s
            g = np.asarray(fn(model, V))
            row = dict(
                section="throughput",
                model=name,
                n=n,
                seconds=run_s,
                per_point_s=run_s / n,
                compile_s=compile_s,
                buffers_MB=buffer_mb(fn),
                chunk=min(n, chunk),
            )
            if exponential:
                row["scipy_per_point_s"] = scipy_pp
                row["speedup_vs_scipy"] = scipy_pp / row["per_point_s"]
                if n <= 1_000_000:
                    Vn = np.asarray(V)
                    reps = 1 if n >= 1_000_000 else 3 if n >= 100_000 else 7
                    np_s, g_np = median_time(
                        lambda c=c, tau=tau, Vn=Vn: numpy_g_eff(c, tau, Vn), reps
                    )
                    row["numpy_per_point_s"] = np_s / n
                    row["speedup_vs_numpy"] = np_s / run_s
                    row["numpy_vs_jax_max_rel_diff"] = float(np.max(np.abs(g_np / g - 1)))
            rows.append(row)
            print_row(row)


def gradient_cost(rows, n=100, modes=(8, 32, 128)):
    V = jnp.logspace(-6, 6, n)
    for m in modes:
        model = jj.Prony(jnp.full((m,), 0.99 / m), jnp.logspace(-8, 8, m))

        def loss(model):
            return jnp.sum(jnp.log(jj.edge_response(model, V, eps0=1.0).g_eff))

        fwd, rev = jax.jit(loss), jax.jit(jax.grad(loss))
        _, t_fwd = timed(fwd, model, repeats=21)
        compile_rev, t_rev = timed(rev, model, repeats=21)
        row = dict(
            section="gradient",
            model=f"Prony{m}",
            n=n,
            modes=m,
            forward_s=t_fwd,
            gradient_s=t_rev,
            grad_over_forward=t_rev / t_fwd,
            compile_s=compile_rev,
        )
        rows.append(row)
        print_row(row)


def quadrature_cost(rows, n, orders=(4, 8, 12, 16)):
    model, V = jj.PowerLaw(0.01, 1.0, 0.5), jnp.logspace(-6, 6, n)
    for order in orders:
        quad = jj.TimeQuadrature(order=order)
        fn = jax.jit(
            lambda m, V, q=quad: (
                jj.edge_response(m, V, eps0=1.0, solver=jj.DwellSolver(quadrature=q)).g_eff
            )
        )
        _, secs = timed(fn, model, V, repeats=5)
        row = dict(section="quadrature", model="PowerLaw", n=n, nodes=quad.size, seconds=secs)
        rows.append(row)
        print_row(row)


def tabulated(rows, n, n_exact):
    """`jj.tabulate` against the exact path: build time, time per velocity, error.

    The error is the largest relative error of G_eff/w (receding) over ``n_exact``
    velocities spread over the same 12 decades, against the exact functionals.
    """
    cases = {**models(), "Prony64": jj.Prony(jnp.full((64,), 0.99 / 64), jnp.logspace(-8, 8, 64))}
    V = jnp.logspace(-6, 6, n)
    V_check = jnp.logspace(-6, 6, n_exact)
    # one jitted sweep of tables for each size: tables of the same size (panels) share
    # its compilation whatever the material
    table_fn, check_fn = sweep_fn(n, CHUNK), sweep_fn(n_exact, CHUNK)
    for name, model in cases.items():
        exact_fn = sweep_fn(n_exact, chunk_size(model))
        _, exact_secs = timed(exact_fn, model, V_check, repeats=3)
        exact = np.asarray(exact_fn(model, V_check))
        span = jj.dwell_time_range(model, V, eps0=1.0)
        for rtol in (1e-6, 1e-10):

            def build_table(model=model, span=span, rtol=rtol):
                return jax.block_until_ready(jj.tabulate(model, *span, rtol=rtol))

            t0 = time.perf_counter()
            table = build_table()
            build = time.perf_counter() - t0
            build_again, _ = median_time(build_table, 3)
            compile_s, secs = timed(table_fn, table, V, repeats=3)
            err = float(np.max(np.abs(np.asarray(check_fn(table, V_check)) / exact - 1)))
            row = dict(
                section="table",
                model=name,
                rtol=rtol,
                panels=int(table.coeffs.shape[1]),
                n=n,
                build_first_s=build,
                build_s=build_again,
                seconds=secs,
                per_velocity_us=1e6 * secs / n,
                exact_per_velocity_us=1e6 * exact_secs / n_exact,
                speedup=(exact_secs / n_exact) / (secs / n),
                max_rel_err=err,
            )
            print_row(row)
            rows.append(row)


def slope(x, y):
    return float(np.polyfit(np.log(np.asarray(x, float)), np.log(np.asarray(y, float)), 1)[0])


def scaling(rows):
    out = []

    def add(of, sub, x, y):
        if len(sub) >= 2:
            exponent = slope([r[x] for r in sub], [r[y] for r in sub])
            out.append(dict(section="scaling", of=of, exponent=exponent))

    for name in models():
        sub = [r for r in rows if r["section"] == "throughput" and r["model"] == name]
        add(
            f"{name}: time vs velocities",
            [r for r in sub if r["n"] >= 10_000] or sub,
            "n",
            "seconds",
        )
    grad = [r for r in rows if r["section"] == "gradient"]
    add("Prony forward: time vs modes", grad, "modes", "forward_s")
    add("Prony gradient: time vs modes", grad, "modes", "gradient_s")
    quad = [r for r in rows if r["section"] == "quadrature"]
    add("PowerLaw: time vs quadrature nodes", quad, "nodes", "seconds")
    for row in out:
        print_row(row)
    rows += out


def plot(rows, path):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.5, 4.5))
    ax = fig.add_subplot()
    for name in models():
        sub = [r for r in rows if r["section"] == "throughput" and r["model"] == name]
        if not sub:
            continue
        (line,) = ax.plot(
            [r["n"] for r in sub], [r["per_point_s"] for r in sub], "o-", label=f"jkr_jax {name}"
        )
        base = [r for r in sub if "numpy_per_point_s" in r]
        if base:
            ax.plot(
                [r["n"] for r in base],
                [r["numpy_per_point_s"] for r in base],
                "s--",
                color=line.get_color(),
                label=f"NumPy bisection {name}",
            )
            ax.axhline(
                sub[0]["scipy_per_point_s"],
                color=line.get_color(),
                ls=":",
                label=f"scipy quad+brentq {name}",
            )
    ax.set(
        xscale="log",
        yscale="log",
        xlabel="velocities per sweep",
        ylabel="seconds per velocity",
        title="G_eff sweep throughput (float64, after compile)",
    )
    ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="small sizes (smoke test)")
    parser.add_argument("--out", default=RESULTS, help="results folder")
    args = parser.parse_args(argv)
    machine = machine_description() + " float64."
    print(machine)
    rows = []
    if args.quick:
        sizes, big, n_scipy = [100, 1_000], {}, 3  # two sizes: a slope, and the plot
    else:
        sizes = [100, 1_000, 10_000, 100_000, 1_000_000, 10_000_000]
        big = {"LogNormal2x192": 1_000_000, "PowerLaw": 1_000_000}  # 1e7 would take minutes
        n_scipy = 30
    throughput(rows, sizes, big, n_scipy)
    gradient_cost(rows, modes=(8, 16) if args.quick else (8, 32, 128))
    quadrature_cost(rows, 200 if args.quick else 10_000, (4, 12) if args.quick else (4, 8, 12, 16))
    tabulated(rows, 10_000 if args.quick else 1_000_000, 1_000 if args.quick else 10_000)
    scaling(rows)
    write_results(rows, args.out, machine, "throughput", "Throughput, gradient cost and scaling")
    os.makedirs(args.out, exist_ok=True)
    plot(rows, os.path.join(args.out, "throughput.png"))
    print(f"wrote {os.path.join(args.out, 'throughput.csv')}, throughput.md, throughput.png")
    return rows


if __name__ == "__main__":
    main()
