"""Timing, printing and result files shared by the benchmark scripts."""

import os
import platform
import statistics
import tempfile
import time

import jax
import numpy as np


def parse_arguments(doc, argv, results):
    """``--quick`` and ``--out`` of a benchmark script (float64 enabled for the run)."""
    import argparse

    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small sizes (smoke test)")
    parser.add_argument("--out", default=results, help="results folder")
    args = parser.parse_args(argv)
    jax.config.update("jax_enable_x64", True)
    return args


def timed(fn, *args, repeats=5):
    """(compile+first-call seconds, median seconds of later calls)."""
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    first = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t0)
    return first, statistics.median(times)


def median_time(fn, repeats):
    """(median seconds of ``fn()`` over repeats, the last result), for host-side work."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def print_row(row):
    keys = [k for k in row if k != "section"]
    print(f"[{row['section']}] " + "  ".join(f"{k}={_fmt(row[k])}" for k in keys), flush=True)


def _fmt(value):
    if isinstance(value, float):
        return f"{value:.3g}"
    return str(value)


def write_results(rows, out_dir, machine, name, title, merge=False, key=("section",)):
    """Write ``name.csv`` (one row per measurement) and ``name.md``, atomically.

    ``merge``: a partial run.  Rows of the existing ``name.csv`` whose ``key`` columns
    match none of ``rows`` are kept (in their place), the others are replaced by the
    new rows; the Markdown says which sections hold rows from an earlier run.
    """
    os.makedirs(out_dir, exist_ok=True)
    if merge:
        rows, kept = _merged(rows, os.path.join(out_dir, f"{name}.csv"), key)
        if kept:
            machine += f" Rows of {', '.join(kept)} are kept from an earlier run."
    keys = []
    for row in rows:
        keys += [k for k in row if k not in keys]
    csv_lines = [",".join(keys)] + [",".join(_csv(row.get(k, "")) for k in keys) for row in rows]
    md = [f"# {title}\n\n{machine}\n"]
    for section in dict.fromkeys(r["section"] for r in rows):
        sub = [r for r in rows if r["section"] == section]
        cols = [k for k in keys if any(k in r for r in sub) and k != "section"]
        md.append(f"\n## {section}\n\n| " + " | ".join(cols) + " |\n|" + "---|" * len(cols))
        md += ["| " + " | ".join(_fmt(r.get(k, "")) for k in cols) + " |" for r in sub]
    for filename, text in (
        (f"{name}.csv", "\n".join(csv_lines) + "\n"),
        (f"{name}.md", "\n".join(md) + "\n"),
    ):
        fd, tmp = tempfile.mkstemp(dir=out_dir, suffix=".tmp")
        with os.fdopen(fd, "w") as handle:
            handle.write(text)
        os.replace(tmp, os.path.join(out_dir, filename))


def _merged(rows, path, key):
    """``rows`` in place of the rows of ``path`` with the same ``key`` columns, the
    others of ``path`` kept; and the sections of the kept ones."""
    import csv

    if not os.path.exists(path):
        return rows, []

    def ident(row):
        return tuple(str(row.get(k, "")) for k in key)

    with open(path, newline="") as handle:
        old = [{k: _number(v) for k, v in r.items() if v != ""} for r in csv.DictReader(handle)]
    new = {ident(r) for r in rows}
    merged, placed, kept = [], set(), []
    for r in old:
        i = ident(r)
        if i not in new:
            merged.append(r)
            kept += [r["section"]] if r["section"] not in kept else []
        elif i not in placed:  # the new rows of this key replace the old ones here
            merged += [x for x in rows if ident(x) == i]
            placed.add(i)
    merged += [x for x in rows if ident(x) not in placed]
    return merged, kept


def _number(text):
    """A CSV cell back as the int or float it was written from (labels stay text)."""
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def _csv(value):
    text = _fmt(value) if not isinstance(value, float) else repr(value)
    return f'"{text}"' if "," in text else text


def machine_description():
    return (
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, jax {jax.__version__} "
        f"({jax.devices()[0].platform}), numpy {np.__version__}."
    )


def knobs(**options) -> dict:
    """`fit` keywords from flat ones: the benchmarks' tables name a grid density or a
    start count as a knob; `fit` takes them in its knob objects."""
    import jkr_jax as jj
    from jkr_jax._inverse._knobs import GRID_FIELDS, OPTIMISER_FIELDS

    grid = {k: options.pop(k) for k in list(options) if k in GRID_FIELDS}
    optimiser = {k: options.pop(k) for k in list(options) if k in OPTIMISER_FIELDS}
    if grid:
        options["grid"] = jj.SpectrumGrid(**grid)
    if optimiser:
        options["optimiser"] = jj.Optimiser(**optimiser)
    return options
