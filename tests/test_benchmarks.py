import csv
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
from benchmarks import forward  # noqa: E402


def test_quick_benchmark_runs_and_writes_well_formed_results(tmp_path):
    forward.main(["--quick", "--out", str(tmp_path)])
    with open(tmp_path / "forward.csv") as handle:
        rows = list(csv.DictReader(handle))
    sections = {r["section"] for r in rows}
    assert sections == {"sweep", "gradient", "knob"}
    for r in rows:
        assert float(r["seconds"]) > 0
    sweeps = [r for r in rows if r["section"] == "sweep"]
    assert len(sweeps) == 4
    # the reported accuracy is measured, and good
    assert max(float(r["max_rel_err"]) for r in sweeps) < 1e-4
    assert all(float(r["speedup_vs_scipy"]) > 1 for r in sweeps if r["dtype"] == "float64")
    defaults = [r for r in rows if r.get("default") == "True"]
    assert len(defaults) == 3 and np.all([float(r["max_rel_err"]) < 1e-8 for r in defaults])
    assert (tmp_path / "forward.md").read_text().startswith("# Forward-model benchmark")


def test_quick_fit_benchmark_runs_and_compares_with_scipy(tmp_path):
    from benchmarks import fit as fit_benchmark

    fit_benchmark.main(["--quick", "--out", str(tmp_path)])
    with open(tmp_path / "fit.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert {r["section"] for r in rows} == {"fit", "baseline"}
    fits = {r["case"]: r for r in rows if r["section"] == "fit"}
    assert all(r["converged"] == "True" for r in fits.values())
    assert all(float(r["psi_err"]) < 0.1 and float(r["w_err"]) < 0.02 for r in fits.values())
    # the scipy baseline solves the very same problem: it lands on the same answer
    for r in (r for r in rows if r["section"] == "baseline"):
        assert abs(float(r["psi_err"]) - float(fits["lam fixed"]["psi_err"])) < 0.01
        assert float(r["time_ratio"]) > 0
    assert (tmp_path / "fit.md").read_text().startswith("# Inverse-fit benchmark")
