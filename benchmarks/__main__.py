"""Every benchmark in one run: ``python -m benchmarks [--quick] [--only forward,fit,...]``.

forward (knobs against mpmath, Pareto plot), throughput (1e2-1e7 velocities, baselines,
gradient cost, scaling), fit (fits against scipy, sizes, fit_many), cycle (JKR-cycle
knobs), bem (the cycle against boundary-element pull-off runs), rheology (DMA fits
against pyvisco, interconversion, joint fit), theories (cost per velocity of each
crack-tip theory, the Dugdale time quadrature), uncertainty (coverage of the fit's
bands), cyclefit (the fit from raw JKR cycles against reduce -> fit, over noise
realisations: hours on 2 cores at its default 20).  The rest takes about 45 minutes on
2 cores; the full run, writing to
``benchmarks/results/``, regenerates the measured block of ``docs/performance.md``; ``--quick`` is a
smoke run (small sizes) into ``--out`` that leaves the page alone.
"""

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

NAMES = (
    "forward", "throughput", "fit", "cycle", "bem", "rheology", "theories", "uncertainty",
    "cyclefit",
)  # fmt: skip


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__)
    parser.add_argument("--quick", action="store_true", help="small sizes (smoke test)")
    parser.add_argument("--out", default=None, help="results folder (default benchmarks/results)")
    parser.add_argument("--only", default=",".join(NAMES), help="comma-separated subset")
    args = parser.parse_args(argv)
    chosen = [n.strip() for n in args.only.split(",") if n.strip()]
    unknown = sorted(set(chosen) - set(NAMES))
    if unknown:
        parser.error(f"unknown benchmark(s) {', '.join(unknown)} (have {', '.join(NAMES)})")
    import report

    out = args.out or report.RESULTS
    for name in chosen:
        module = __import__(name)
        t0 = time.perf_counter()
        print(f"\n===== {name} =====", flush=True)
        module.main((["--quick"] if args.quick else []) + ["--out", out])
        print(f"===== {name}: {time.perf_counter() - t0:.0f} s", flush=True)
    if not args.quick and os.path.abspath(out) == os.path.abspath(report.RESULTS):
        report.update_page()
        print("updated docs/performance.md")


if __name__ == "__main__":
    main()
