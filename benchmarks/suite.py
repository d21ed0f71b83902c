"""Where the test suite's time goes: wall time, and tracing, lowering and XLA per file and program.

    python benchmarks/suite.py                     # the whole suite (~10 min on 2 cores)
    python benchmarks/suite.py --files tests/test_io.py --out /tmp/suite

Runs the README's test command (``pytest``, one pytest-xdist worker per core) with
the plugin `_suite_probe`, which listens to JAX's compile events in each worker
(nothing a test sees changes), and writes ``suite.md`` and ``suite.csv``:

Each row's ``name`` is the command, the test file, the program or the test.

* ``suite``: wall time, the tests' summed wall time over the workers, and how much of
  it JAX spent tracing, lowering and compiling (XLA) in the workers' own processes;
* ``files``: the same per test file, biggest first, with ``other_s`` the rest (running
  programs, Python, and any subprocess a test starts: notebook kernels, the command
  line, benchmark scripts);
* ``programs``: the compiled programs that cost most, with how often each was traced
  and compiled (``compiles`` counts XLA compilations, ``hits`` the persistent cache's);
* ``tests``: the slowest tests.

The run's compilation cache is a fresh folder unless ``--warm-cache`` keeps the
repository's ``.jax_cache`` (what ``tests/conftest.py`` uses), so the numbers are a
clean clone's.  Compare runs side by side: this machine's speed changes by the hour.
"""

import argparse
import collections
import json
import os
import shlex
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
RESULTS = os.path.join(HERE, "results")
KINDS = ("trace", "lower", "xla")


def run_suite(files=(), warm_cache=False, extra=()):
    """Run pytest as the README does (plus ``files``/``extra`` arguments) with the
    probe; return (wall seconds, pytest's last line, return code, per-test records,
    number of workers)."""
    with tempfile.TemporaryDirectory() as scratch:
        probe = os.path.join(scratch, "probe")
        os.makedirs(probe)
        # nothing of a calling pytest (its xdist worker's settings) or of a cache the
        # caller's shell names
        env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST_")}
        if not warm_cache:
            env.pop("JAX_COMPILATION_CACHE_DIR", None)
            env.pop("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", None)
            env["JKR_JAX_TEST_CACHE"] = os.path.join(scratch, "jax_cache")
        env["PYTHONPATH"] = os.pathsep.join([HERE] + [p for p in [env.get("PYTHONPATH")] if p])
        env["JKR_JAX_SUITE_PROBE"] = probe
        cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider"]
        cmd += ["-p", "_suite_probe", *extra, *files]
        t0 = time.perf_counter()
        out = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        lines = out.stdout.strip().splitlines()
        records, workers = {}, 1
        for name in sorted(os.listdir(probe)):
            if name.endswith(".json"):
                with open(os.path.join(probe, name)) as handle:
                    found = json.load(handle)
                workers = max(workers, found["workers"])
                for test, record in found["tests"].items():
                    records.setdefault(test, []).append(record)
    if out.returncode not in (0, 1):  # 1: some test failed, the timings still stand
        raise RuntimeError(f"pytest exited with {out.returncode}:\n{out.stdout[-3000:]}")
    for line in lines:  # pytest's short summary (-ra) names what failed
        if line.startswith(("FAILED ", "ERROR ")):
            print(line, file=sys.stderr)
    return wall, (lines[-1].strip("= ") if lines else ""), out.returncode, records, workers


def _compile_of(record):
    """Seconds (trace, lower, xla), XLA compiles and cache hits of one test's record."""
    total = dict.fromkeys(KINDS, 0.0)
    compiles = hits = 0
    for row in record["programs"].values():
        for kind in KINDS:
            total[kind] += row[f"{kind}_s"]
        compiles += row["xla_n"]
        hits += row["hits"]
    return total, compiles, hits


def _summary(counts):
    """Tests, worker seconds, trace/lower/XLA seconds, the rest, compiles and hits."""
    spent = sum(counts[f"{k}_s"] for k in KINDS)
    return {
        "tests": int(counts["tests"]),
        "worker_s": counts["worker_s"],
        **{f"{k}_s": counts[f"{k}_s"] for k in KINDS},
        "other_s": counts["worker_s"] - spent,
        "compiles": int(counts["compiles"]),
        "hits": int(counts["hits"]),
    }


def tables(wall, tail, records, n_workers, cache):
    """The ``suite``, ``files``, ``programs`` and ``tests`` rows of a run."""
    per_file = collections.defaultdict(lambda: collections.Counter())
    per_program = collections.defaultdict(lambda: collections.Counter())
    per_test = []
    for test, parts in records.items():
        file, in_test = test.split("::")[0], "::" in test
        for record in parts:
            spent, compiles, hits = _compile_of(record)
            row = per_file[file]
            row["tests"] += in_test
            # outside a test (collection, between tests) the compiling is all there is
            row["worker_s"] += record["wall_s"] if in_test else sum(spent.values())
            row["compiles"] += compiles
            row["hits"] += hits
            for kind in KINDS:
                row[f"{kind}_s"] += spent[kind]
            if in_test:
                per_test.append((record["wall_s"], sum(spent.values()), test))
            for name, p in record["programs"].items():
                per_program[name].update(p)
    totals = collections.Counter()
    for row in per_file.values():
        totals.update(row)
    rows = [
        {
            "section": "suite",
            "name": "pytest",
            "workers": n_workers,
            "cache": cache,
            "wall_s": wall,
            **_summary(totals),
            "result": tail,
        }
    ]
    for file, row in sorted(per_file.items(), key=lambda kv: -kv[1]["worker_s"]):
        rows.append({"section": "files", "name": file, **_summary(row)})
    cost = lambda p: sum(p[f"{k}_s"] for k in KINDS)  # noqa: E731
    for name, p in sorted(per_program.items(), key=lambda kv: -cost(kv[1]))[:30]:
        rows.append(
            {
                "section": "programs",
                "name": name,
                "traces": int(p["trace_n"]),
                "compiles": int(p["xla_n"]),
                "hits": int(p["hits"]),
                **{f"{k}_s": p[f"{k}_s"] for k in KINDS},
                "xla_per_compile_s": p["xla_s"] / max(p["xla_n"], 1),
            }
        )
    for seconds, spent, test in sorted(per_test, reverse=True)[:25]:
        rows.append({"section": "tests", "name": test, "wall_s": seconds, "compile_s": spent})
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--files", nargs="*", default=[], help="test files (default: all)")
    parser.add_argument("--warm-cache", action="store_true", help="keep .jax_cache")
    parser.add_argument("--pytest-args", default="", help="more pytest arguments ('-n 0')")
    parser.add_argument("--out", default=RESULTS, help="results folder")
    args = parser.parse_args(argv)
    sys.path.insert(0, HERE)
    from _common import machine_description, print_row, write_results

    wall, tail, code, records, n_workers = run_suite(
        args.files, args.warm_cache, shlex.split(args.pytest_args)
    )
    rows = tables(wall, tail, records, n_workers, "warm" if args.warm_cache else "cold")
    for row in rows:
        if row["section"] in ("suite", "files"):
            print_row(row)
    machine = machine_description()
    machine += (
        f" The README's test command, pytest-xdist with {n_workers} worker"
        + ("s" if n_workers != 1 else "")
        + (f", files {' '.join(args.files)}" if args.files else "")
        + (f", {args.pytest_args}" if args.pytest_args else "")
        + "; seconds of the workers' own processes (subprocesses only in wall times)."
    )
    write_results(rows, args.out, machine, "suite", "Where the test suite's time goes")
    if code:
        print(f"some tests failed: {tail}", file=sys.stderr)
    return code


if __name__ == "__main__":
    sys.exit(main())
