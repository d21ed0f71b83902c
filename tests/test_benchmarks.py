import csv
import os
import sys
import time

import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks"))
from benchmarks import forward  # noqa: E402


@pytest.mark.slow
def _timed_run(fn, *args):
    """Run a benchmark; the wall time of the whole run bounds every time it reports."""
    start = time.perf_counter()
    fn(*args)
    return time.perf_counter() - start


def test_quick_benchmark_runs_and_writes_well_formed_results(tmp_path):
    wall = _timed_run(forward.main, ["--quick", "--out", str(tmp_path)])
    with open(tmp_path / "forward.csv") as handle:
        rows = list(csv.DictReader(handle))
    sections = {r["section"] for r in rows}
    assert sections == {"sweep", "gradient", "knob"}
    for r in rows:  # each timed call lies inside the run (a unit slip would not)
        assert 0 < float(r["seconds"]) < wall
    sweeps = [r for r in rows if r["section"] == "sweep"]
    for r in sweeps:
        assert float(r["per_point_s"]) * int(r["n"]) == pytest.approx(float(r["seconds"]))
    assert len(sweeps) == 4
    # the reported accuracy is measured, and good
    assert max(float(r["max_rel_err"]) for r in sweeps) < 1e-4
    # speed ratios are measured and reported, not asserted (a loaded machine can flip them)
    for r in (r for r in sweeps if r["dtype"] == "float64"):  # the ratio of its two columns
        ratio = float(r["scipy_per_point_s"]) / float(r["per_point_s"])
        assert float(r["speedup_vs_scipy"]) == pytest.approx(ratio, rel=1e-9)
        assert float(r["scipy_per_point_s"]) * 2 < wall  # scipy timed on >= 2 points
    for r in (r for r in rows if r["section"] == "gradient"):
        ratio = float(r["seconds"]) / float(r["forward_s"])
        assert float(r["grad_over_forward"]) == pytest.approx(ratio, rel=1e-9)
    defaults = [r for r in rows if r.get("default") == "True"]
    assert len(defaults) == 5 and np.all([float(r["max_rel_err"]) < 1e-8 for r in defaults])
    assert (tmp_path / "forward.md").read_text().startswith("# Forward-model benchmark")
    assert (tmp_path / "pareto.png").read_bytes()[:4] == b"\x89PNG"
    knobs = {r["knob"] for r in rows if r["section"] == "knob"}
    assert any(k.startswith("rtol=") for k in knobs)
    assert "closed form (exact kernels)" in knobs


@pytest.mark.slow
def test_quick_fit_benchmark_runs_and_compares_with_scipy(tmp_path):
    from benchmarks import fit as fit_benchmark

    wall = _timed_run(fit_benchmark.main, ["--quick", "--out", str(tmp_path)])
    with open(tmp_path / "fit.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert {r["section"] for r in rows} == {"fit", "baseline"}
    fits = {r["case"]: r for r in rows if r["section"] == "fit"}
    assert all(r["converged"] == "True" for r in fits.values())
    assert all(float(r["psi_err"]) < 0.1 and float(r["w_err"]) < 0.02 for r in fits.values())
    # the scipy baseline solves the very same problem: it lands on the same answer
    for r in (r for r in rows if r["section"] == "baseline"):
        assert abs(float(r["psi_err"]) - float(fits["lam fixed"]["psi_err"])) < 0.01
        ratio = float(r["seconds"]) / float(fits["lam fixed"]["seconds"])
        assert float(r["time_ratio"]) == pytest.approx(ratio, rel=1e-9)
        assert 0 < float(r["seconds"]) < wall
    assert (tmp_path / "fit.md").read_text().startswith("# Inverse-fit benchmark")


@pytest.mark.slow
def test_quick_throughput_through_the_entry_point_writes_results_and_a_report(tmp_path):
    import runpy

    import report

    argv = sys.argv
    sys.argv = ["benchmarks", "--quick", "--only", "throughput", "--out", str(tmp_path)]
    try:
        wall = _timed_run(runpy.run_module, "benchmarks", None, "__main__")
    finally:
        sys.argv = argv
    with open(tmp_path / "throughput.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert {r["section"] for r in rows} == {
        "throughput",
        "gradient",
        "quadrature",
        "table",
        "scaling",
    }
    tables = [r for r in rows if r["section"] == "table"]
    assert {r["model"] for r in tables} >= {"PowerLaw", "LogNormal2x192", "Prony64"}
    for r in tables:  # the table meets its tolerance; its speed-up is reported, not asserted
        assert float(r["max_rel_err"]) < 10 * float(r["rtol"])
        ratio = float(r["exact_per_velocity_us"]) / float(r["per_velocity_us"])
        assert float(r["speedup"]) == pytest.approx(ratio, rel=1e-9)
    sweeps = [r for r in rows if r["section"] == "throughput"]
    assert {r["model"] for r in sweeps} == {"ThreeElement", "Prony16", "LogNormal2x192", "PowerLaw"}
    for r in sweeps:
        n = int(r["n"])
        assert 0 < float(r["seconds"]) < wall
        assert float(r["per_point_s"]) * n == pytest.approx(float(r["seconds"]))
        # at least the velocities in and G_eff out, 8 bytes each
        assert float(r["buffers_MB"]) >= 2 * 8 * min(n, int(r["chunk"])) / 1e6
        if r["model"] in ("ThreeElement", "Prony16"):  # the NumPy baseline computes the same G
            assert float(r["numpy_vs_jax_max_rel_diff"]) < 1e-10
            ratio = float(r["scipy_per_point_s"]) / float(r["per_point_s"])
            assert float(r["speedup_vs_scipy"]) == pytest.approx(ratio, rel=1e-9)
    for r in (r for r in rows if r["section"] == "gradient"):
        ratio = float(r["gradient_s"]) / float(r["forward_s"])
        assert float(r["grad_over_forward"]) == pytest.approx(ratio, rel=1e-9)
    png = (tmp_path / "throughput.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    text = report.section(str(tmp_path))
    assert text.startswith(report.START) and text.endswith(report.END)
    assert "reverse gradient / forward" in text


def test_quick_rheology_benchmark_fits_and_interconverts_accurately(tmp_path):
    from benchmarks import rheology

    wall = _timed_run(rheology.main, ["--quick", "--out", str(tmp_path)])
    with open(tmp_path / "rheology.csv") as handle:
        rows = list(csv.DictReader(handle))
    ours = next(r for r in rows if r["tool"] == "jkr_jax.fit_rheology")
    assert float(ours["storage_err"]) < 0.03 and float(ours["loss_err"]) < 0.05
    assert 0 < float(ours["seconds"]) < wall
    trips = [r for r in rows if r["section"] == "interconversion"]
    assert len(trips) == 2 and all(float(r["round_trip_err"]) < 1e-10 for r in trips)


def _record(wall, **programs):
    fields = ("trace_n", "trace_s", "lower_n", "lower_s", "xla_n", "xla_s", "hits", "hit_s")
    return {"wall_s": wall, "programs": {k: dict(zip(fields, v)) for k, v in programs.items()}}


def test_the_suite_tables_add_up_per_file_program_and_test():
    from benchmarks import suite

    records = {
        "tests/test_a.py::test_one": [_record(3.0, solve=(1, 0.5, 1, 0.25, 1, 1.5, 0, 0.0))],
        "tests/test_a.py::test_two": [_record(1.0, solve=(1, 0.5, 1, 0.25, 0, 0.0, 1, 0.1))],
        "tests/test_b.py::test_three": [_record(5.0, add=(2, 0.0, 2, 0.5, 2, 0.5, 0, 0.0))],
        "(collection)": [_record(0.0, add=(1, 0.0, 1, 0.25, 1, 0.25, 0, 0.0))],
    }
    rows = suite.tables(12.0, "3 passed in 11.0s", records, 2, "cold")
    (run,) = [r for r in rows if r["section"] == "suite"]
    assert run["tests"] == 3 and run["workers"] == 2 and run["wall_s"] == 12.0
    assert run["worker_s"] == 9.5  # the tests' 9 s and 0.5 s compiled outside any test
    assert (run["trace_s"], run["lower_s"], run["xla_s"]) == (1.0, 1.25, 2.25)
    assert run["other_s"] == 9.5 - 4.5 and run["compiles"] == 4 and run["hits"] == 1
    files = [r for r in rows if r["section"] == "files"]
    assert [f["name"] for f in files] == ["tests/test_b.py", "tests/test_a.py", "(collection)"]
    assert files[0]["worker_s"] == 5.0 and files[0]["other_s"] == 4.0 and files[2]["tests"] == 0
    assert files[1]["compiles"] == 1 and files[1]["hits"] == 1  # the cache read is no compile
    programs = {r["name"]: r for r in rows if r["section"] == "programs"}
    assert programs["solve"]["traces"] == 2 and programs["solve"]["xla_per_compile_s"] == 1.5
    assert programs["add"]["compiles"] == 3
    slowest = [r["name"] for r in rows if r["section"] == "tests"]
    assert slowest == ["tests/test_b.py::test_three", "tests/test_a.py::test_one",
                       "tests/test_a.py::test_two"]  # fmt: skip


def test_the_suite_benchmark_times_a_test_file_and_its_compiles(tmp_path):
    from benchmarks import suite

    code = suite.main(
        ["--files", "tests/test_io.py", "--pytest-args", "-n 0", "--out", str(tmp_path)]
    )
    assert code == 0
    with open(tmp_path / "suite.csv") as handle:
        rows = list(csv.DictReader(handle))
    (run,) = [r for r in rows if r["section"] == "suite"]
    n = int(run["result"].split()[0])  # "N passed in ..."
    assert run["result"].split()[1] == "passed" and int(run["tests"]) == n > 0
    (file,) = [r for r in rows if r["section"] == "files" and r["name"] == "tests/test_io.py"]
    assert int(file["tests"]) == n and int(file["compiles"]) > 0
    spent = sum(float(file[k]) for k in ("trace_s", "lower_s", "xla_s"))
    assert 0 < spent <= float(file["worker_s"]) < float(run["wall_s"])
    programs = [r for r in rows if r["section"] == "programs"]
    assert programs and sum(int(p["compiles"]) for p in programs) <= int(run["compiles"])
    assert (tmp_path / "suite.md").read_text().startswith("# Where the test suite's time goes")


def test_the_boundary_element_subset_covers_every_material_and_maps_the_runs():
    """`benchmarks/bem.py` without its cycles: the bundled ML4Adh rows, the seeded
    subset (every k and n, both sides of α = 30, reproducible) and the mapping."""
    import math

    from benchmarks import bem

    rows = bem.load()
    assert len(rows) == 1008 and all(r["mu"] >= 2.5 for r in rows)
    chosen = bem.subset(rows, seed=0)
    assert chosen == bem.subset(rows, seed=0) and chosen != bem.subset(rows, seed=1)
    assert {(r["k"], r["n"]) for r in chosen} == {(r["k"], r["n"]) for r in rows}
    for key in {(r["k"], r["n"]) for r in rows}:
        sides = {r["alpha"] >= 30 for r in rows if (r["k"], r["n"]) == key}
        assert {r["alpha"] >= 30 for r in chosen if (r["k"], r["n"]) == key} == sides
    row = dict(r_u=-1e4, alpha=60.0, mu=3.0, k=0.1, n=0.6)
    model, times, values, keywords = bem.scene(row)
    D = 60.0 + 12 * (math.pi**2 * 27.0) ** (1 / 3) * 0.1 ** (-2 / 3)
    assert (float(model.k), float(model.n), float(model.tau0)) == (0.1, 0.6, 1.0)
    assert times == [0.0, D / 1e4] and values == [60.0, 60.0 - D]
    assert keywords["R"] == 27.0 and keywords["w"] == 1.0
    assert keywords["eps_inf"] == (4 / math.pi) * (9 * math.sqrt(3) / 16) ** 2


def test_the_boundary_element_report_summarises_the_runs(tmp_path):
    """The README's lines from a `bem.csv`: completion, ratios, the JKR-like rows by k."""
    import report

    from benchmarks import _common, bem

    runs = [
        dict(section="runs", alpha=a, k=k, completed=True, seconds=s, bem=b, ours=o, ratio=o / b)
        for a, k, s, b, o in [(60.0, 0.1, 2.0, 5.0, 4.5), (10.0, 0.1, 3.0, 2.0, 2.2),
                              (60.0, 0.01, 9.0, 50.0, 25.0)]
    ]  # fmt: skip
    runs.append(dict(section="runs", alpha=70.0, k=0.5, completed=False, seconds=1.0))
    _common.write_results(runs + bem.summary(runs), str(tmp_path), "test", "bem", "t")
    text = "\n".join(report._bem_lines(str(tmp_path)))
    assert "| all | 4 | 75 % | 9 | 0.900 | 0.5–1.1 |" in text
    assert "| α ≥ 30 (JKR-like) | 3 | 67 % | 9 | 0.700 | 0.5–0.9 |" in text
    assert "k = 0.01: 0.50–0.50; k = 0.1: 0.90–0.90." in text


def test_the_readme_performance_block_is_what_the_report_makes_of_the_results():
    """The block between the README's markers is generated: regenerate it with
    ``python benchmarks/report.py`` after changing `benchmarks/results/` (it had drifted
    once: joint-fit times of 10.2/1.56 s in the README against 7.01/0.709 s measured)."""
    import report

    with open(report.PAGE) as handle:
        readme = handle.read()
    block = readme[readme.index(report.START) : readme.index(report.END) + len(report.END)]
    assert block == report.section(), "run python benchmarks/report.py"
