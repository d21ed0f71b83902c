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

The ``broad`` section runs materials whose slow band reaches astronomical edge speeds
(issue 45: each failed with max_steps before the runaway/settling integration in r):
a rheometer-like Prony (90 modes over 30 decades, k = 1e-5; and with k = 3.5e-5 on a
hold-and-retract; 300 modes over 40 decades, k = 1e-8), a three-element solid with
k = 1e-8, two broad log-normal bands (k = 1e-4), the modified power law on the
boundary-element mapping of Maghami et al. (2024) (`benchmarks/bem.py`'s, at α = 60.09
and μ = 3: R = 27, w = E∞* = 1, ε∞ = 1.208, δ from α down by
D = α + 12 (π² R)^{1/3} k^{−2/3} at |r_u|; and its slowest run, an edge pinned near its
fast branch), a penetration of metres (sliding at the growing band's end) and the power
law of issue 12, item 6b; each with the defaults against the tight reference.  Where the
default run slaved a stiff slow edge (``slaved`` pieces), ``slaved_rel_err`` is its
pull-off against the same knobs with every slow edge integrated (``integrated_seconds``;
NaN where that does not complete): the slaving's own error.  The tight reference
integrates every slow edge too (``integrated_reference``), except where only slaving
completes (sliding), where it is slaved at the tight knobs.

    python benchmarks/cycle.py --section broad   # only that section, merged in

Writes ``benchmarks/results/cycle.csv`` and ``cycle.md``.
"""

import argparse
import contextlib
import dataclasses
import math
import os
import sys
import time

import jax
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
import jkr_jax as jj  # noqa: E402
from benchmarks import bem  # noqa: E402
from benchmarks._common import machine_description, print_row, write_results  # noqa: E402
from jkr_jax._cycle import _scene, _simulation  # noqa: E402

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


def _broad_prony(k, modes=90, decades=(-14.0, 16.0)):
    tau = np.logspace(*decades, modes)
    c = tau**-0.15
    return jj.Prony(c=(1 - k) * c / c.sum(), tau=tau, E_inf=E)


def _bem(k, n, r_u, alpha=60.09, mu=3.0):
    return bem.scene(dict(k=k, n=n, r_u=r_u, alpha=alpha, mu=mu))  # bem.py's mapping


BROAD = {  # name: (model, times, values, scene)
    "prony 90 modes k 1e-5, approach-retract": lambda: (
        _broad_prony(1e-5),
        *HISTORIES["displacement"],
        dict(R=R, w=W, eps_inf=EPS_INF),
    ),
    "prony 90 modes k 3.5e-5, hold-retract": lambda: (
        _broad_prony(3.5e-5),
        [0.0, 2.0, 6.0],
        [5e-5, 5e-5, -2e-3],
        dict(R=R, w=0.05, eps_inf=1e-7),
    ),  # fmt: skip
    "prony 90 modes k 1e-5, load control": lambda: (
        _broad_prony(1e-5),
        *HISTORIES["load"],
        dict(control="load", R=R, w=W, eps_inf=EPS_INF),
    ),
    "prony 300 modes over 40 decades k 1e-8, approach-retract": lambda: (
        _broad_prony(1e-8, 300, (-16.0, 24.0)),
        *HISTORIES["displacement"],
        dict(R=R, w=W, eps_inf=EPS_INF),
    ),
    "three-element k 1e-8, approach-retract": lambda: (
        jj.ThreeElement(k=1e-8, T=1.0, E_inf=E),
        *HISTORIES["displacement"],
        dict(R=R, w=W, eps_inf=EPS_INF),
    ),
    "log-normal 2 bands sigma 3-4 k 1e-4, approach-retract": lambda: (
        jj.LogNormalSpectrum(c=[0.5, 0.4999], tau=[1e-6, 1e3], sigma=[3.0, 4.0], E_inf=E),
        *HISTORIES["displacement"],
        dict(R=R, w=W, eps_inf=EPS_INF),
    ),
    "MPL k 0.1 n 0.2, BEM r_u -1e4": lambda: _bem(0.1, 0.2, -1e4),
    "MPL k 0.1 n 0.6, BEM r_u -1": lambda: _bem(0.1, 0.6, -1.0),
    "MPL k 1e-4 n 0.8, BEM r_u -1": lambda: _bem(1e-4, 0.8, -1.0),
    "MPL k 0.1 n 0.9, BEM r_u -1e7 (pinned edge)": lambda: _bem(0.1, 0.9, -1e7, 55.74, 3.24),
    "three-element k 0.1, a penetration of metres (sliding)": lambda: (
        MATERIAL,
        [0.0, 4.0, 6.0, 10.0],
        [-1e-6, 1.0, 1.0, -2.0],
        dict(R=R, w=W, eps_inf=EPS_INF),
    ),
    "power law k 0.1 n 0.2, item 6b": lambda: (
        jj.PowerLaw(0.1, 1.0, 0.2),
        [0.0, 0.03],
        [60.0, -240.0],
        dict(R=27.0, w=1.0, eps_inf=1.2),
    ),
}


@contextlib.contextmanager
def _integrated():
    """Every slow edge integrated, none slaved (the slaving's own error: against this)."""
    saved = _simulation.SLAVE_BUDGET, _simulation.SLAVE_CHATTER
    _simulation.SLAVE_BUDGET = _simulation.SLAVE_CHATTER = 10**9
    try:
        yield
    finally:
        _simulation.SLAVE_BUDGET, _simulation.SLAVE_CHATTER = saved


def _timed_cycle(model, times, values, scene, knobs):
    t0 = time.perf_counter()
    res = jj.jkr_cycle(model, times, values, **scene, **knobs)
    return res, time.perf_counter() - t0


def broad_rows(quick):
    rows = []
    for name, make in list(BROAD.items())[: 1 if quick else None]:
        case = make()
        res, first = _timed_cycle(*case, DEFAULT)
        res, seconds = _timed_cycle(*case, DEFAULT)
        try:  # the reference integrates every slow edge (slaving is an approximation)
            with _integrated():
                reference, _ = _timed_cycle(*case, REFERENCE)
            integrated_reference = True
        except RuntimeError:  # (an edge that only slaving carries: sliding)
            integrated_reference = False
            try:
                reference, _ = _timed_cycle(*case, REFERENCE)
            except RuntimeError as error:  # no tight reference at all
                print(f"  reference: {str(error)[:120]}")
                reference = None
        row = dict(section="broad", case=name, steps=res.steps, first_seconds=first)
        row["integrated_reference"] = integrated_reference
        row["seconds"] = seconds
        row["pull_off"] = res.pull_off_force
        if reference is None:
            reference = dataclasses.replace(res, pull_off_force=math.nan, separation_force=None)
        row["pull_off_rel_err"] = abs(res.pull_off_force / reference.pull_off_force - 1)
        if res.separation_force is not None and reference.separation_force is not None:
            row["separation_rel_err"] = abs(res.separation_force / reference.separation_force - 1)
        row["in_r"] = sum(
            math.isfinite(p.t_run) + math.isfinite(p.t_settle) for p in res._plan
        )  # runaways and settling starts integrated in r
        row["slaved"] = sum(p.mode == _scene.SLAVED for p in res._plan)
        if row["slaved"]:  # the same knobs, integrated throughout (where that completes)
            try:
                with _integrated():
                    plain, plain_seconds = _timed_cycle(*case, DEFAULT)
                row["integrated_seconds"] = plain_seconds
                row["slaved_rel_err"] = abs(res.pull_off_force / plain.pull_off_force - 1)
            except RuntimeError as error:
                row["integrated_seconds"] = math.nan
                row["slaved_rel_err"] = math.nan
                print(f"  integrated: {str(error)[:120]}")
        print_row(row)
        rows.append(row)
    return rows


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
    parser.add_argument("--section", choices=["knobs", "broad"], help="run only this section")
    args = parser.parse_args(argv)
    rows = []
    if args.section == "broad":
        rows = broad_rows(args.quick)
        write_results(rows, args.out, machine_description(), "cycle", "JKR-cycle benchmark",
                      merge=True)  # fmt: skip
        return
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
    if args.section is None:
        rows += broad_rows(args.quick)
    write_results(rows, args.out, machine_description(), "cycle", "JKR-cycle benchmark",
                  merge=args.section is not None)  # fmt: skip


if __name__ == "__main__":
    main()
