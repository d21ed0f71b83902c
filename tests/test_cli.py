import csv

import numpy as np
import pytest

import jkr_jax as jj
from jkr_jax.cli import main


def test_demo_prints_the_paper_sweep(capsys):
    assert main(["demo", "--points", "5"]) == 0
    out = capsys.readouterr().out
    rows = [line.split() for line in out.splitlines() if line[:1] == " " and line.split()]
    table = np.array([[float(v) for v in r] for r in rows[1:]])  # skip the header
    assert table.shape == (5, 5)
    np.testing.assert_allclose(table[:, 0], np.logspace(-4, 4, 5), rtol=1e-5)
    expected = jj.g_eff(jj.ThreeElement(0.01, 1.0), np.logspace(-4, 4, 5), eps0=1.0)
    np.testing.assert_allclose(table[:, 1], expected, rtol=1e-5)
    assert table[0, 1] == pytest.approx(1.0, abs=0.03) and table[-1, 1] > 90
    assert table[0, 2] == pytest.approx(1.0, abs=0.03) and table[-1, 2] < 0.011


def test_demo_csv_is_written_once_and_not_overwritten(tmp_path, capsys):
    path = tmp_path / "sweep.csv"
    assert main(["demo", "--k", "0.1", "--points", "4", "--csv", str(path)]) == 0
    with open(path) as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 4
    g = np.array([float(r["G_over_w_receding"]) for r in rows])
    V = np.array([float(r["V_T_over_eps0"]) for r in rows])
    np.testing.assert_allclose(g, jj.g_eff(jj.ThreeElement(0.1, 1.0), V, eps0=1.0), rtol=1e-12)
    before = path.read_text()
    assert main(["demo", "--points", "3", "--csv", str(path)]) == 2
    assert "exists" in capsys.readouterr().err
    assert path.read_text() == before
    assert main(["demo", "--points", "3", "--csv", str(path), "--force"]) == 0
    assert path.read_text() != before
    assert not [p for p in tmp_path.iterdir() if p.suffix == ".tmp"]


@pytest.mark.parametrize(
    "argv,message",
    [
        (["demo", "--k", "2"], "--k must lie in (0, 1]"),
        (["demo", "--vmin", "10", "--vmax", "1"], "must be below"),
    ],
)
def test_demo_user_errors_are_one_line(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_demo_rejects_non_numbers(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["demo", "--k", "rubber"])
    assert exit_info.value.code == 2
    assert "not a number" in capsys.readouterr().err
