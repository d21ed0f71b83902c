"""Posterior sampling (`fit(..., uncertainty="sample")`): its cost and its coverage.

    python benchmarks/sampling.py              # cost on both grids + 10 coverage realisations
    python benchmarks/sampling.py --quick      # cost on one grid, 2 realisations (smoke test)
    python benchmarks/sampling.py --realisations 20 --only 3-mode,no-fast-plateau
    python benchmarks/sampling.py --sections coverage   # keeps the cost rows
    python benchmarks/sampling.py --sections coverage --seed 1 --out DIR   # 10 other realisations

``cost``: the 3-mode material of issue 16 (60 points, 3 % noise, σ given; the data of
``benchmarks/uncertainty.py``), fitted on the fit's default grid (4 modes per decade,
48 modes) and on 3 per decade (36 modes), then sampled with the default `Sampling` (8
chains × 300 warmup + 600 draws, NUTS, pairs of chains at 4 λ). Reported: the Laplace
fit after compiling (``fit_s``), the sampler's first call (``first_s``, compiling
included) and a second call with another seed (``sample_s``), R-hat (largest over
every coordinate), effective draws of ln w and ln k and the smallest over every
coordinate (``ess_min``), divergences, and the seconds per 1 000 effective draws of
the slower of ln w and ln k (``s_per_1000``; target of issue 16: ≤ 30 s).

``coverage``: for each realisation the fit's default band (bias-aware Laplace), the
band from the posterior draws of the same fit (``sample``: the draws' quantiles with
the smoothing bias in quadrature, what `fit(..., uncertainty="sample")` gives) and
the draws' quantiles alone (``sample-plain``), measured as in
``benchmarks/uncertainty.py`` (pointwise coverage of the truth's ψ over 60 times in
the dwell window, the simultaneous band, w and k intervals, width).

Writes ``benchmarks/results/sampling.csv`` and ``sampling.md``.
"""

import argparse
import dataclasses
import os
import statistics
import sys
import time
import warnings

import jax
import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from _common import knobs, machine_description, print_row, write_results  # noqa: E402
from uncertainty import EPS_INF, NOISE, TRUTHS, clean_data, measure, summary_of  # noqa: E402

import jkr_jax as jj  # noqa: E402
from jkr_jax import _inverse as inv  # noqa: E402
from jkr_jax._inverse._sample import sample_posterior  # noqa: E402

RESULTS = os.path.join(os.path.dirname(__file__), "results")
# --quick's sampler (a smoke test, short and shallow): five chains, so two λ nodes,
# one of three chains; tests/test_sample.py samples with it too and shares its program
QUICK = jj.Sampling(chains=5, warmup=20, draws=12, max_tree_depth=4)


def _noisy_fit(truth_name, rng, **fit_kw):
    V_all, G0, contact = clean_data(TRUTHS[truth_name]())
    G = G0 * (1.0 + NOISE * rng.standard_normal(G0.size))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0 = time.perf_counter()
        result = jj.fit(V_all, G, contact, sigma=NOISE * G0, eps_inf=EPS_INF, **knobs(**fit_kw))
    return result, time.perf_counter() - t0


def _sample(result, sampling):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0 = time.perf_counter()
        post = sample_posterior(result._solution, result._problem, result._cfg, sampling)
    return post, time.perf_counter() - t0


def cost(per_decade, sampling):
    rng = np.random.default_rng(0)
    kw = {"modes_per_decade": per_decade}
    _noisy_fit("3-mode", np.random.default_rng(99), **kw)  # compiles the fit
    result, fit_s = _noisy_fit("3-mode", rng, **kw)
    post, first_s = _sample(result, sampling)
    again, sample_s = _sample(result, dataclasses.replace(sampling, seed=sampling.seed + 1))
    named = {k: again.ess_of[k] for k in ("ln w", "ln k")}  # what a user reads
    slowest = min(named.values())
    row = dict(section="cost", truth="3-mode", per_decade=per_decade, modes=result.tau.size)
    row |= dict(chains=sampling.chains, warmup=sampling.warmup, draws=sampling.draws)
    row |= dict(fit_s=fit_s, first_s=first_s, sample_s=sample_s, rhat=again.rhat)
    row |= {f"ess_{k.replace(' ', '_')}": v for k, v in named.items()}
    row |= dict(ess_min=again.ess, divergences=again.divergences)
    row |= dict(step=float(np.median(again.step_size)), accept=float(np.mean(again.acceptance)))
    row["s_per_1000"] = 1000.0 * sample_s / slowest
    print_row(row)
    return [row]


def coverage(name, realisations, sampling, seed=0):
    rng = np.random.default_rng(seed)
    per_kind = {"bias-aware": [], "sample": [], "sample-plain": []}
    seconds, rhats, divergences = [], [], []
    truth = TRUTHS[name]()
    for _ in range(realisations):
        result, _ = _noisy_fit(name, rng)
        per_kind["bias-aware"].append(measure(result, truth, "bias-aware"))
        post, s = _sample(result, sampling)
        result._attach(post)  # the bands and w_sd, k_sd now come from the draws
        per_kind["sample"].append(measure(result, truth, "bias-aware"))
        per_kind["sample-plain"].append(measure(result, truth, "sample-plain"))
        seconds.append(s)
        rhats.append(post.rhat)
        divergences.append(post.divergences)
    rows = []
    for kind, ms in per_kind.items():
        row = dict(section="coverage", truth=name, band=kind, realisations=realisations)
        row |= summary_of(ms)
        if kind != "bias-aware":
            row |= dict(sample_s=statistics.median(seconds), rhat_max=max(rhats))
            row["divergences"] = sum(divergences)
        rows.append(row)
        print_row(row)
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one grid, 2 realisations")
    parser.add_argument("--realisations", type=int, default=None)
    parser.add_argument("--only", default="3-mode", help="comma-separated truths (coverage)")
    parser.add_argument("--out", default=RESULTS, help="results folder")
    parser.add_argument(
        "--seed", type=int, default=0, help="seed of the coverage's noise (other realisations)"
    )
    parser.add_argument(
        "--sections",
        default="cost,coverage",
        help="comma-separated: cost, coverage (the results file keeps the other section's rows)",
    )
    args = parser.parse_args(argv)
    sections = set(args.sections.split(","))
    if not sections <= {"cost", "coverage"}:
        parser.error(f"unknown section(s) {sorted(sections - {'cost', 'coverage'})}")
    names = args.only.split(",")
    unknown = sorted(set(names) - set(TRUTHS))
    if unknown:
        parser.error(f"unknown truth(s) {unknown}; choose from {sorted(TRUTHS)}")
    n = args.realisations or (2 if args.quick else 10)
    sampling = jj.Sampling()
    rows = []
    grids = (inv.MODES_PER_DECADE,) if args.quick else (inv.MODES_PER_DECADE, 3.0)
    for per_decade in grids if "cost" in sections else ():
        rows += cost(per_decade, QUICK if args.quick else sampling)
    for name in names if "coverage" in sections else ():
        rows += coverage(name, n, QUICK if args.quick else sampling, seed=args.seed)
    note = (
        f"{machine_description()} Sampling: {'quick smoke settings' if args.quick else sampling}; "
        f"coverage: {n} realisations (noise seed {args.seed}), 3 % noise, σ given, 95 % bands."
    )
    write_results(rows, args.out, note, "sampling", "Posterior sampling: cost and coverage",
                  merge=True, key=("section", "truth", "per_decade", "band"))  # fmt: skip
    return rows


if __name__ == "__main__":
    jax.config.update("jax_enable_x64", True)
    main()
