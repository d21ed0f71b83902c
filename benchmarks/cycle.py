"""Cost and error of the JKR-cycle knobs (`jkr_jax.jkr_cycle`), in one run.

    python benchmarks/cycle.py            # full table, about 10 minutes on 2 cores
    python benchmarks/cycle.py --quick    # the defaults and one coarse setting

Two cycles of a three-element material (k = 0.1, T = 1 s, E∞* = 1 MPa, R = 2 mm,
w = 0.04 J/m², ε∞ = 1 µm): displacement control (approach to 6 µm in 4 s, hold 2 s,
retract to −12 µm in 4 s) and load control (load to 1 mN in 10 s, hold 5 s, pull to
−3 mN in 10 s).  For each setting of ``fast_tolerance`` (the fast-branch level, the
model's own approximation) and ``rtol`` (diffrax's step control) the table gives the
accepted steps, the wall time of a second, compiled cycle, and the relative
error of the pull-off and separation forces against a tight reference
(``fast_tolerance = 1e-6``, ``rtol = 1e-12``, ``atol = 1e-14``).

Writes ``benchmarks/results/cycle.csv`` and ``cycle.md``.
"""

import argparse
import os
import sys
import time

import jax

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
import jkr_jax as jj  # noqa: E402
from benchmarks._common import machine_description, print_row, write_results  # noqa: E402

jax.config.update("jax_enable_x64", True)

R, E, W, EPS_INF = 2e-3, 1e6, 0.04, 1e-6
MATERIAL = jj.ThreeElement(k=0.1, T=1.0, E_inf=E)
HISTORIES = {
    "displacement": ([0.0, 4.0, 6.0, 10.0], [-1e-6, 6e-6, 6e-6, -12e-6]),
    "load": ([0.0, 10.0, 15.0, 25.0], [0.0, 1e-3, 1e-3, -3e-3]),
}
DEFAULT = dict(fast_tolerance=1e-4, rtol=1e-8, atol=1e-10)
REFERENCE = dict(fast_tolerance=1e-6, rtol=1e-12, atol=1e-14)


def run(control, **knobs):
    times, values = HISTORIES[control]
    t0 = time.perf_counter()
    res = jj.jkr_cycle(MATERIAL, times, values, control=control, R=R, w=W, eps_inf=EPS_INF, **knobs)
    return res, time.perf_counter() - t0


def settings(quick):
    if quick:
        return [DEFAULT, dict(fast_tolerance=1e-2, rtol=1e-6, atol=1e-8)]
    grid = [dict(fast_tolerance=f, rtol=1e-8, atol=1e-10) for f in (1e-2, 1e-3, 1e-4, 1e-5)]
    grid += [dict(fast_tolerance=1e-4, rtol=r, atol=1e-2 * r) for r in (1e-6, 1e-10)]
    return grid


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results"))
    args = parser.parse_args(argv)
    rows = []
    for control in HISTORIES:
        run(control, **DEFAULT)  # compile once per control
        reference, _ = run(control, **REFERENCE)
        for knobs in settings(args.quick):
            run(control, **knobs)  # a new setting may compile a new padding once
            res, seconds = run(control, **knobs)
            row = dict(section="knobs", control=control, **knobs, steps=res.steps)
            row["seconds"] = seconds
            row["pull_off_mN"] = 1e3 * res.pull_off_force
            row["pull_off_rel_err"] = abs(res.pull_off_force / reference.pull_off_force - 1)
            if res.separation_force is not None and reference.separation_force is not None:
                err = abs(res.separation_force / reference.separation_force - 1)
                row["separation_rel_err"] = err
            row["default"] = knobs == DEFAULT
            print_row(row)
            rows.append(row)
    write_results(rows, args.out, machine_description(), "cycle", "JKR-cycle benchmark")


if __name__ == "__main__":
    main()
