"""The fit straight from raw JKR cycles (`jkr_jax.fit_cycles`) against the reduction to
G(V) and its fit (`reduce_jkr` + `fit`), side by side on the same records.

    python benchmarks/cyclefit.py                  # 20 noise realisations (hours on 2 cores)
    python benchmarks/cyclefit.py --realisations 3
    python benchmarks/cyclefit.py --quick          # one realisation, 300 samples per cycle

Three displacement cycles of a broad spectrum (eight modes, 1 ms to 1000 s, k = 0.02,
E∞* = 1 MPa, R = 2 mm, w = 0.04 J/m², ε∞ = 1 µm): approach to 6 µm in 10 s, hold
5 s, retraction to −12 µm in 1, 10 or 100 s; 1 000 samples each, force noise 1 % of
the record's range, contact-radius noise 0.5 µm (the camera's record: radius 0 out of
contact).  Per realisation and method: the largest relative error of ψ(t) over the
window the records probe (their shortest sample spacing to their longest duration),
the errors of w and k, whether the 95 % bands hold the truth (ψ at 13 times, w), and
the wall time (``first_s``: the first realisation, compilation included;
``seconds``: the others).  ``summary`` rows give the medians and the coverage over the
realisations.

Writes ``benchmarks/results/cyclefit.csv`` and ``cyclefit.md``.
"""

import argparse
import os
import sys
import time
import warnings

import jax
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
import jkr_jax as jj  # noqa: E402
from benchmarks._common import machine_description, print_row, write_results  # noqa: E402

jax.config.update("jax_enable_x64", True)

R, E_INF, W, EPS_INF = 2e-3, 1e6, 0.04, 1e-6
TAU = np.logspace(-3, 3, 8)
_WEIGHTS = np.exp(-0.5 * ((np.log10(TAU) - 0.0) / 1.6) ** 2)
TRUTH = jj.Prony(c=0.98 * _WEIGHTS / _WEIGHTS.sum(), tau=TAU, E_inf=E_INF)  # k = 0.02
RETRACTIONS = (1.0, 10.0, 100.0)
FORCE_NOISE, RADIUS_NOISE = 0.01, 0.5e-6


def history(retraction: float):
    return [0.0, 10.0, 15.0, 15.0 + retraction], [-1e-6, 6e-6, 6e-6, -12e-6]


def records(seed: int, n: int):
    """The three noisy cycles of one realisation (clean simulations cached)."""
    rng = np.random.default_rng(seed)
    out = []
    for retraction in RETRACTIONS:
        times, values = history(retraction)
        clean = _clean(retraction, n)
        s_force = FORCE_NOISE * float(np.ptp(clean.force))
        force = clean.force + s_force * rng.normal(size=n)
        contact = clean.radius > 0
        radius = np.where(contact, clean.radius + RADIUS_NOISE * rng.normal(size=n), 0.0)
        radius = np.maximum(radius, 0.0)
        out.append(jj.CycleData(clean.time, force, radius, times=times, values=values,
                                sigma_force=s_force, sigma_radius=RADIUS_NOISE))  # fmt: skip
    return out


_CLEAN = {}


def _clean(retraction, n):
    if (retraction, n) not in _CLEAN:
        times, values = history(retraction)
        _CLEAN[retraction, n] = jj.jkr_cycle(
            TRUTH, times, values, R=R, w=W, eps_inf=EPS_INF, n_save=n
        )
    return _CLEAN[retraction, n]


def window(cycles):
    return min(float(np.min(np.diff(c.time))) for c in cycles), max(c.duration for c in cycles)


def scores(band, w, w_sd, k, t):
    truth = np.asarray(TRUTH.normalised(t))
    inside = (band.lower <= truth) & (truth <= band.upper)
    return {
        "psi_max_rel_err": float(np.max(np.abs(band.value / truth - 1.0))),
        "w_rel_err": abs(w / W - 1.0),
        "k_rel_err": abs(k / float(TRUTH.k) - 1.0),
        "psi_coverage": float(np.mean(inside)),
        "w_covered": bool(abs(w - W) <= 1.96 * w_sd),
    }


def direct(cycles, t):
    start = time.perf_counter()
    fit = jj.fit_cycles(cycles, R=R, eps_inf=EPS_INF, E_inf=E_INF)
    seconds = time.perf_counter() - start
    row = scores(fit.creep(t), fit.w, fit.w_sd, fit.k, t)
    return row | {"seconds": seconds, "converged": fit.converged, "points": fit.n_points,
                  "iterations": fit.iterations, "lam": fit.lam}  # fmt: skip


def reduced(cycles, t):
    start = time.perf_counter()
    parts = []
    for c in cycles:
        moving = c.radius > 0
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            parts.append(jj.reduce_jkr(c.time[moving], c.radius[moving], c.force[moving],
                                       R=R, E_inf=E_INF))  # fmt: skip
    V = np.concatenate([p.velocity for p in parts])
    G = np.concatenate([p.G for p in parts])
    contact = np.concatenate([p.contact for p in parts])
    fit = jj.fit(V, G, contact, eps_inf=EPS_INF, E_inf=E_INF)
    seconds = time.perf_counter() - start
    row = scores(fit.creep(t), fit.w, fit.w_sd, fit.k, t)
    return row | {"seconds": seconds, "converged": fit.converged, "points": int(V.size),
                  "iterations": fit.iterations, "lam": fit.lam}  # fmt: skip


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--realisations", type=int, default=20)
    parser.add_argument("--samples", type=int, default=1000)
    parser.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results"))
    args = parser.parse_args(argv)
    n_real, n = (1, 300) if args.quick else (args.realisations, args.samples)
    rows = []
    for seed in range(n_real):
        cycles = records(seed, n)
        lo, hi = window(cycles)
        t = np.geomspace(lo, hi, 13)
        for method, run in (("fit_cycles", direct), ("reduce_jkr + fit", reduced)):
            row = {"section": "realisation", "seed": seed, "method": method, **run(cycles, t)}
            print_row(row)
            rows.append(row)
        # written after every realisation: a long run stopped early keeps what it measured
        write_results(rows + summaries(rows, n), args.out, note(n), "cyclefit",
                      "Fit from raw JKR cycles vs reduce -> fit")  # fmt: skip
    for row in summaries(rows, n):
        print_row(row)


def summaries(rows, n) -> list:
    out = []
    for method in ("fit_cycles", "reduce_jkr + fit"):
        mine = [r for r in rows if r["method"] == method]
        summary = {"section": "summary", "method": method, "realisations": len(mine), "samples": n}
        for key in ("psi_max_rel_err", "w_rel_err", "k_rel_err"):
            summary[f"median_{key}"] = float(np.median([r[key] for r in mine]))
        summary["psi_coverage"] = float(np.mean([r["psi_coverage"] for r in mine]))
        summary["w_coverage"] = float(np.mean([r["w_covered"] for r in mine]))
        summary["first_s"] = mine[0]["seconds"]
        later = [r["seconds"] for r in mine[1:]]
        summary["median_s_after_first"] = float(np.median(later)) if later else float("nan")
        summary["converged"] = sum(bool(r["converged"]) for r in mine)
        out.append(summary)
    return out


def note(n) -> str:
    return (f"{machine_description()} Truth: {TRUTH.tau.size} modes, k = {float(TRUTH.k):.3g}; "
            f"{n} samples per cycle, retractions {RETRACTIONS} s.")  # fmt: skip


if __name__ == "__main__":
    main()
