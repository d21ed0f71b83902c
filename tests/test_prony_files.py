"""Relaxation Prony series in files: CSV tables, ANSYS and Abaqus cards, the CLI's --model."""

import numpy as np
import pytest
from files import columns

import jkr_jax as jj
from jkr_jax import io
from jkr_jax.cli import main

SERIES = jj.RelaxationProny(1.0e6, [2.0e6, 5.0e6, 1.0e7], [1e-4, 1e-2, 1.0], modulus="G")
OMEGA = np.logspace(-3, 6, 19)


def _same_material(a, b, rtol=1e-13):
    for kind in ("E", "G"):
        np.testing.assert_allclose(
            jj.complex_modulus(a, OMEGA, modulus=kind),
            jj.complex_modulus(b, OMEGA, modulus=kind),
            rtol=rtol,
        )


@pytest.mark.parametrize("fmt", ["csv", "ansys", "abaqus"])
def test_write_then_read_is_the_same_material(tmp_path, fmt):
    path = tmp_path / f"card.{fmt}"
    io.write_prony(SERIES, path, format=fmt)
    assert io.prony_format(path) == fmt
    back = io.read_prony(path)
    _same_material(SERIES, back)
    np.testing.assert_allclose(back.rho, SERIES.rho)
    with pytest.raises(FileExistsError, match="--force"):
        io.write_prony(SERIES, path, format=fmt)
    io.write_prony(SERIES, path, format=fmt, force=True)


def test_table_with_units_row_and_normalised_terms(tmp_path):
    path = tmp_path / "pyvisco.csv"
    path.write_text("tau_i,E_i\nms,MPa\n0.1,2\n10,5\n1000,10\ninf,1\n")
    relax = io.read_prony(path)
    np.testing.assert_allclose(relax.rho, [1e-4, 1e-2, 1.0])
    np.testing.assert_allclose(relax.E, [2e6, 5e6, 1e7])
    np.testing.assert_allclose(relax.E_inf, 1e6)
    assert relax.modulus == "E"
    norm = tmp_path / "norm.csv"
    norm.write_text("# normalised\ntau,g_i\n1e-4,0.1\n1e-2,0.3\n")
    relax = io.read_prony(norm, E_0=2e6, modulus="G", poisson=0.45)
    np.testing.assert_allclose(relax.E, [2e5, 6e5])
    np.testing.assert_allclose(relax.E_inf, 2e6 * 0.6)
    assert (relax.modulus, relax.poisson) == ("G", 0.45)
    np.testing.assert_allclose(io.read_prony(norm, E_inf=1.2e6).E_0, 2e6)


def test_ansys_card_as_written_by_hand(tmp_path):
    card = tmp_path / "rubber.mac"
    card.write_text(
        "/PREP7\n"
        "! a rubber\n"
        "MP,EX,2,9.9e9\n"  # another material: ignored when material=1
        "MP,EX,1,3.0e7   ! instantaneous Young's modulus\n"
        "MP,NUXY,1,0.4999\n"
        "TB,PRONY,1,1,4,SHEAR\n"
        "TBDATA,1,0.2,1e-4,0.3,1e-2,0.1,1.0\n"
        "TBDATA,7,0.05,100.0\n"
        "TB,PRONY,1,1,1,BULK\n"
        "TBDATA,1,0.5,1.0\n"
    )
    relax = io.read_prony(card)
    np.testing.assert_allclose(relax.rho, [1e-4, 1e-2, 1.0, 100.0])
    np.testing.assert_allclose(relax.E, 3e7 * np.array([0.2, 0.3, 0.1, 0.05]))
    np.testing.assert_allclose(relax.E_inf, 3e7 * 0.35)
    assert relax.poisson == 0.4999 and relax.modulus == "E"


def test_abaqus_card_with_long_term_modulus(tmp_path):
    card = tmp_path / "rubber.inp"
    card.write_text(
        "*MATERIAL, NAME=RUBBER\n"
        "** long-term elasticity\n"
        "*ELASTIC, MODULI=LONG TERM\n"
        "1.0e6, 0.49\n"
        "*VISCOELASTIC, TIME=PRONY\n"
        "0.5, 0.5, 0.01\n"
        "0.3, 0.0, 1.0\n"
    )
    relax = io.read_prony(card)
    np.testing.assert_allclose(relax.E_inf, 1e6)
    np.testing.assert_allclose(relax.E_0, 1e6 / 0.2)
    np.testing.assert_allclose(relax.E, [0.5e6 / 0.2, 0.3e6 / 0.2])
    assert relax.poisson == 0.49


@pytest.mark.parametrize(
    "name, text, kwargs, match",
    [
        ("a.inp", "*VISCOELASTIC, TIME=PRONY\n0.5, 0.5, 0.01\n", {}, "need the modulus"),
        (
            "a.inp",
            "*VISCOELASTIC, TIME=PRONY\n0.5, 0.5, 0.01\n-0.1, 0, 1\n",
            {"E_0": 1e6},
            r"line 3: Prony term must be non-negative and finite, got -0.1",
        ),
        (
            "a.inp",
            "*VISCOELASTIC, TIME=PRONY\n0.7, 0.5, 0.01\n0.4, 0, 1\n",
            {"E_0": 1e6},
            "sum to 1.1",
        ),
        ("a.inp", "*VISCOELASTIC, TIME=PRONY\n0.5, x, 0.01e\n", {"E_0": 1e6}, "line 2: tau_i"),
        (
            "a.inp",
            "*VISCOELASTIC, TIME=FREQUENCY DATA\n",
            {},
            "line 1: \\*VISCOELASTIC needs TIME=PRONY",
        ),
        ("a.mac", "TB,PRONY,1,1,2,SHEAR\nTBDATA,1,0.2,1e-4\n", {"E_0": 1.0}, "declares 2 terms"),
        ("a.mac", "MP,EX,1,1e6\nTB,PRONY,1,1,1,SHEAR\nTBDATA,1,0.2,-1\n", {}, "line 3"),
        ("a.csv", "tau,E_i\ns,MPa\n1,2\n", {}, "no long-term modulus"),
        ("a.csv", "tau,E_i\ns,bar\n1,2\n", {}, r"line 2, column 'E_i': unknown unit 'bar'"),
        ("a.csv", "tau,E_i\n1,abc\ninf,1\n", {}, r"line 2: column 'E_i' is not a number"),
        ("a.csv", "time,E_i\n1,2\n", {}, "needs a time column"),
        ("a.csv", "tau,g_i\n1,0.5\ninf,0.4\n", {}, "sum to 0.9"),
        ("a.csv", "tau,G_i\n1,0.5\ninf,0.4\n", {"modulus": "E"}, "holds G moduli"),
    ],
)
def test_bad_files_name_the_line(tmp_path, name, text, kwargs, match):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(ValueError, match=match):
        io.read_prony(path, **kwargs)


@pytest.mark.slow
def test_sweep_and_simulate_take_a_card(tmp_path, capsys):
    card = tmp_path / "rubber.inp"
    io.write_prony(SERIES, card, format="abaqus")
    out = tmp_path / "sweep.csv"
    args = ["sweep", "--model", str(card), "--points", "5", "--eps-inf", "1e-6"]
    assert main([*args, "--out", str(out), "--quiet"]) == 0
    assert "3-term relaxation Prony series" in capsys.readouterr().out
    model = jj.relaxation_to_creep(SERIES)
    written = columns(out)
    expected = jj.edge_response(model, written["velocity"], eps_inf=1e-6, contact="receding")
    np.testing.assert_allclose(written["g_eff_receding"], expected.g_eff, rtol=1e-10)
    bare = tmp_path / "bare.inp"
    bare.write_text("*VISCOELASTIC, TIME=PRONY\n0.5, 0.5, 0.01\n")
    assert main(["sweep", "--model", str(bare), "--points", "3", "--quiet"]) == 2
    assert "--instantaneous" in capsys.readouterr().err
    table = tmp_path / "cycle.csv"
    sim = ["simulate", "--model", str(bare), "--instantaneous", "3e6", "--samples", "40"]
    assert main([*sim, "--out", str(table), "--quiet"]) == 0
    cycle = columns(table)
    assert cycle["force"].size == 40
    # a JKR cycle of the card's material: compressive under load, tensile before separation
    assert np.nanmax(cycle["force"]) > 0 > np.nanmin(cycle["force"])
