"""The JKR cycle against published boundary-element pull-off simulations (ML4Adh).

    python benchmarks/bem.py              # the seeded subset, about 5 minutes on 2 cores
    python benchmarks/bem.py --quick      # two runs (smoke test)

Maghami et al. (JMPS 193, 105844, 2024) pulled a rigid sphere off a half-space of the
modified power law material by boundary elements with a Lennard-Jones-like interaction;
their runs are public (``benchmarks/data/ml4adh_pull_off.csv``, MIT licence, see
``benchmarks/data/README.md``).  A row maps onto `jkr_jax.jkr_cycle` as

    R = μ³,  w = E∞* = 1,  τ0 = 1,  ε∞ = (4/π)(9√3/16)² = 1.208,
    δ(t) linear from α at t = 0 to α − D at t = D/|r_u|,  D = α + 12 (π² R)^{1/3} k^{−2/3}

(the contact starts in relaxed equilibrium at the largest penetration α, as theirs does
at the end of loading).  The amplification is the pull-off force over the relaxed JKR
pull-off (3/2) π w R.

The subset is seeded (``--seed``, default 0): for every (k, n) present among the rows
with μ ≥ 2.5, one row with α ≥ 30 (JKR-like: a large contact) and one with α < 30,
where there is one.  Per run the table gives completion, accepted steps, the seconds of
the call (after one warm-up cycle that compiles; a call that needed a new program shape
includes its compilation) and ours/BEM.  Writes ``benchmarks/results/bem.csv``, ``bem.md``
and ``bem.png``.
"""

import argparse
import csv
import math
import os
import sys
import time

import jax
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
import jkr_jax as jj  # noqa: E402
from benchmarks._common import machine_description, print_row, write_results  # noqa: E402

DATA = os.path.join(os.path.dirname(__file__), "data", "ml4adh_pull_off.csv")
EPS_INF = (4 / math.pi) * (9 * math.sqrt(3) / 16) ** 2
JKR_LIKE = 30.0  # α at and above which the contact is large (the README's summary rows)


def load(path=DATA):
    """The bundled rows, as dicts of floats (``source`` kept as text)."""
    with open(path, newline="") as handle:
        return [
            {k: (v if k == "source" else float(v)) for k, v in row.items()}
            for row in csv.DictReader(handle)
        ]


def subset(rows, seed=0):
    """One α ≥ 30 and one α < 30 row per (k, n), drawn with ``seed``, in a fixed order."""
    rng = np.random.default_rng(seed)
    groups = {}
    for row in rows:
        groups.setdefault((row["k"], row["n"], row["alpha"] >= JKR_LIKE), []).append(row)
    return [group[rng.integers(len(group))] for _, group in sorted(groups.items())]


def scene(row):
    """``(model, times, values, keywords)`` of `jkr_cycle` for one boundary-element run."""
    R = row["mu"] ** 3
    D = row["alpha"] + 12 * (math.pi**2 * R) ** (1 / 3) * row["k"] ** (-2 / 3)
    model = jj.ModifiedPowerLaw(k=row["k"], tau0=1.0, n=row["n"])
    times, values = [0.0, D / abs(row["r_u"])], [row["alpha"], row["alpha"] - D]
    return model, times, values, dict(control="displacement", R=R, w=1.0, eps_inf=EPS_INF)


def run(row):
    """The benchmark row of one boundary-element run."""
    model, times, values, keywords = scene(row)
    out = {"section": "runs"} | {k: row[k] for k in ("source", "r_u", "alpha", "mu", "k", "n")}
    out["bem"] = row["amplification"]
    t0 = time.perf_counter()
    try:
        res = jj.jkr_cycle(model, times, values, **keywords)
    except (RuntimeError, ValueError) as error:
        out.update(completed=False, seconds=time.perf_counter() - t0, error=str(error)[:120])
        return out
    out["seconds"] = time.perf_counter() - t0
    ours = -res.pull_off_force / (1.5 * math.pi * keywords["R"])
    out.update(completed=True, steps=res.steps, ours=ours, ratio=ours / row["amplification"])
    return out


def summary(rows):
    """The completed fraction, the slowest run and the ratio's median and range, over
    all runs and over the JKR-like ones (α ≥ 30)."""
    out = []
    for name, chosen in (("all", rows), ("alpha>=30", [r for r in rows if r["alpha"] >= JKR_LIKE])):
        done = [r for r in chosen if r["completed"]]
        ratios = np.array([r["ratio"] for r in done])
        out.append(
            dict(
                section="summary",
                rows=name,
                runs=len(chosen),
                completed=len(done) / max(len(chosen), 1),
                max_seconds=max((r["seconds"] for r in done), default=float("nan")),
                median_ratio=float(np.median(ratios)) if done else float("nan"),
                min_ratio=float(ratios.min()) if done else float("nan"),
                max_ratio=float(ratios.max()) if done else float("nan"),
            )
        )
    return out


def plot(rows, path):
    """Ours against theirs (log-log), coloured by k, α ≥ 30 filled."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5.2, 4.6))
    ax = fig.add_subplot()
    done = [r for r in rows if r["section"] == "runs" and r["completed"]]
    ks = sorted({r["k"] for r in done})
    colours = dict(zip(ks, ("C0", "C1", "C2", "C3", "C4", "C5", "C6", "C7")))
    for k in ks:
        label = f"k = {k:g}"
        for big in (True, False):
            sel = [r for r in done if r["k"] == k and (r["alpha"] >= JKR_LIKE) == big]
            if sel:
                face = colours[k] if big else "none"
                x, y = [r["bem"] for r in sel], [r["ours"] for r in sel]
                ax.scatter(x, y, s=22, edgecolors=colours[k], facecolors=face, label=label)
                label = None
    lo = min(min(r["bem"], r["ours"]) for r in done) / 1.3
    hi = max(max(r["bem"], r["ours"]) for r in done) * 1.3
    ax.plot([lo, hi], [lo, hi], color="0.5", lw=0.8)
    ax.set(xscale="log", yscale="log", xlim=(lo, hi), ylim=(lo, hi))
    ax.set_xlabel("boundary elements (Maghami et al. 2024): pull-off / JKR")
    ax.set_ylabel("jkr_jax.jkr_cycle: pull-off / JKR")
    ax.set_title("filled: α ≥ 30 (JKR-like), open: α < 30", fontsize=9)
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    tmp = path + ".tmp.png"
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, path)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="two runs (smoke test)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results"))
    args = parser.parse_args(argv)
    jax.config.update("jax_enable_x64", True)
    chosen = subset(load(), args.seed)
    if args.quick:
        chosen = [r for r in chosen if r["k"] == 0.1 and r["n"] == 0.6]
    model, times, values, keywords = scene(chosen[0])
    t0 = time.perf_counter()
    jj.jkr_cycle(model, times, values, **keywords)  # compiles
    compile_seconds = time.perf_counter() - t0
    rows = []
    for row in chosen:
        rows.append(run(row))
        print_row(rows[-1])
    rows += summary(rows)
    for r in rows[-2:]:
        print_row(r)
    machine = (
        machine_description() + f" float64. Warm-up (compiling) cycle {compile_seconds:.1f} s."
    )
    write_results(rows, args.out, machine, "bem", "JKR cycle against boundary elements")
    if any(r["section"] == "runs" and r["completed"] for r in rows):
        plot(rows, os.path.join(args.out, "bem.png"))


if __name__ == "__main__":
    main()
