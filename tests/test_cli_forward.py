"""The command line's forward commands on the bundled data: sweep, reduce, simulate, figures.

Each checks the files written against the library's own functions.
"""

import os
import pathlib
import re

import numpy as np
import pytest
from files import assert_png, columns

import jkr_jax as jj
from jkr_jax import data, io, paper
from jkr_jax.cli import main


def test_sweep_prints_and_writes_the_edge_response(tmp_path, capsys):
    out = tmp_path / "sweep.csv"
    assert main(["sweep", "--k", "0.1", "--points", "5", "--out", str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out
    rows = [line.split() for line in printed.splitlines()[2:] if line.strip()]
    table = np.array([[float(v) for v in r] for r in rows[:5]])
    np.testing.assert_allclose(table[:, 0], np.logspace(-4, 4, 5), rtol=1e-5)
    model = jj.ThreeElement(0.1, 1.0)
    written = columns(out)
    assert set(written) == {"velocity"} | {
        f"{f}_{c}"
        for f in ("g_eff", "dwell_time", "zone_size", "coupling")
        for c in ("receding", "growing")
    }
    for contact in ("receding", "growing"):
        r = jj.edge_response(model, written["velocity"], eps0=1.0, contact=contact)
        for field in ("g_eff", "dwell_time", "zone_size", "coupling"):
            np.testing.assert_allclose(written[f"{field}_{contact}"], getattr(r, field), rtol=1e-12)
    np.testing.assert_allclose(table[:, 1], written["g_eff_receding"], rtol=1e-5)
    assert written["g_eff_receding"][-1] > 9 and written["g_eff_growing"][-1] < 0.11
    assert_png(tmp_path / "sweep.png")


def test_sweep_of_a_json_prony_model_in_si_units(tmp_path):
    model = jj.Prony(c=np.array([0.5, 0.3]), tau=np.array([1e-3, 1.0]), E_inf=2e6)
    spec = tmp_path / "model.json"
    io.save_model(model, spec)
    assert io.model_to_dict(io.load_model(spec)) == io.model_to_dict(model)
    out = tmp_path / "s.csv"
    argv = ["sweep", "--model", str(spec), "--eps-inf", "1e-6", "--vmin", "1e-9", "--vmax", "1"]
    assert main(argv + ["--points", "7", "--out", str(out), "--quiet"]) == 0
    written = columns(out)
    expected = jj.g_eff(model, written["velocity"], eps_inf=1e-6, contact="growing")
    np.testing.assert_allclose(written["g_eff_growing"], expected, rtol=1e-12)
    np.testing.assert_allclose(written["coupling_receding"], 2 / 2e6, rtol=1e-12)


def test_reduce_commands_match_the_library(tmp_path, capsys):
    files = [data.path(f"jkr_cycle_{d}s.csv") for d in (1, 10)]
    out = tmp_path / "jkr.csv"
    argv = ["reduce", "jkr", *map(str, files), "--R", "2e-3", "--E-inf", "1e6", "--out", str(out)]
    assert main(argv) == 0
    assert "wrote" in capsys.readouterr().out
    written = io.read_adhesion(out)  # the reduced file is valid input for `fit`
    parts = []
    for f in files:
        raw = columns(f)
        parts.append(
            jj.reduce_jkr(raw["time"], raw["radius"], raw["force"], R=2e-3, E_inf=1e6, window=15)
        )
    np.testing.assert_allclose(written["velocity"], np.concatenate([p.velocity for p in parts]))
    np.testing.assert_allclose(written["G"], np.concatenate([p.G for p in parts]))
    assert list(written["contact"]) == list(np.concatenate([p.contact for p in parts]))
    assert {"receding", "growing"} == set(written["contact"])
    # receding edges run above w (JKR_SETTING: 0.04 J/m^2), growing ones below, within w/k, w k
    G, receding = written["G"], written["contact"] == "receding"
    assert np.quantile(G[receding], 0.05) > 0.9 * 0.04 and G[receding].max() < 0.4 * 1.1
    assert np.quantile(G[~receding], 0.95) < 1.1 * 0.04 and G[~receding].min() > 0.004 * 0.9

    out = tmp_path / "peel.csv"
    argv = ["reduce", "peel", str(data.path("peel.csv")), "--angle", "90", "--width", "0.02"]
    assert main(argv + ["--out", str(out)]) == 0
    written = io.read_adhesion(out)
    raw = columns(data.path("peel.csv"))
    np.testing.assert_allclose(written["velocity"], raw["crosshead_speed"])  # 90 degrees
    np.testing.assert_allclose(written["G"], raw["force"] / 0.02)
    assert set(written["contact"]) == {"receding"}


def test_simulate_writes_the_cycle_and_its_hysteresis(tmp_path, capsys):
    out = tmp_path / "cycle.csv"
    argv = ["simulate", "--times", "0,2,3,5", "--values=-1e-6,6e-6,6e-6,-12e-6"]
    assert main(argv + ["--samples", "400", "--out", str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out
    written = columns(out)
    assert set(written) == {"time", "penetration", "radius", "force", "G", "velocity", "regime"}
    assert written["time"].size == 400
    res = jj.jkr_cycle(
        jj.ThreeElement(k=0.1, T=1.0, E_inf=1e6),
        [0, 2, 3, 5],
        [-1e-6, 6e-6, 6e-6, -12e-6],
        R=2e-3,
        w=0.04,
        eps_inf=1e-6,
        n_save=400,
    )
    np.testing.assert_allclose(written["force"], res.force, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(written["radius"], res.radius, rtol=1e-12)
    pull_off = float(printed.split("pull-off force")[1].split()[0])
    assert pull_off == pytest.approx(1e3 * res.pull_off_force, rel=1e-4)
    # viscoelastic: more tensile than the relaxed JKR pull-off, dissipative loop
    assert res.pull_off_force < -1.5 * np.pi * 0.04 * 2e-3
    work = float(printed.split("dissipated work")[1].split()[0])  # nJ
    c = written["radius"] > 0
    inside = c[1:] & c[:-1]  # ∫ F dδ of the written record, over intervals in contact
    f, d = written["force"], written["penetration"]
    loop = np.sum((0.5 * (f[1:] + f[:-1]) * np.diff(d))[inside])
    assert work == pytest.approx(1e9 * loop, rel=1e-4)
    assert loop > 0  # dissipative: the loop runs clockwise in (δ, F)
    assert "separation" in printed
    assert_png(tmp_path / "cycle.png")


def test_simulate_says_when_the_contact_never_separates(tmp_path, capsys):
    # once printed "pull-off force" for the last force of a contact still held at the end
    out = tmp_path / "held.csv"
    argv = ["simulate", "--times", "0,2,3", "--values", "5e-6,5e-6,2e-6", "--samples", "400"]
    argv += ["--max-steps", "5000", "--fast-tolerance", "1e-4", "--rtol", "1e-8"]
    assert main(argv + ["--out", str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "no separation within the history" in printed and "pull-off" not in printed
    written = columns(out)
    final = float(printed.split("final radius")[1].split()[0])
    assert final == pytest.approx(1e6 * written["radius"][-1], rel=1e-4) and final > 0
    minimum = float(printed.split("force minimum")[1].split()[0])
    assert minimum == pytest.approx(1e3 * np.min(written["force"]), rel=1e-4)
    assert main(argv[:-2] + ["--max-steps", "3", "--out", str(out), "--force", "--quiet"]) == 2
    assert "max_steps = 3" in capsys.readouterr().err


def test_figures_writes_all_five_and_their_data_are_the_librarys(tmp_path, capsys):
    out = tmp_path / "figs"
    assert main(["figures", "--out", str(out), "--points", "9", "--quiet"]) == 0
    assert "k = 0.01" in capsys.readouterr().out
    assert sorted(os.listdir(out)) == sorted(
        f"figure_{n}.{ext}" for n in range(3, 8) for ext in ("png", "csv")
    )
    for n in range(3, 8):
        assert_png(out / f"figure_{n}.png")
        assert set(columns(out / f"figure_{n}.csv")) == set(paper.figure_data(n, points=3))
    model = jj.ThreeElement(0.01, 1.0)
    f6 = columns(out / "figure_6.csv")
    V = f6["V"]
    np.testing.assert_allclose(V, np.logspace(-4, 4, 9))
    for contact in ("receding", "growing"):
        np.testing.assert_allclose(
            f6[f"G_{contact}"], jj.g_eff(model, V, eps0=1.0, contact=contact), rtol=1e-12
        )
        approx = jj.g_eff_creep_approximation(model, V, eps0=1.0, contact=contact)
        np.testing.assert_allclose(f6[f"product_rule_{contact}"], approx, rtol=1e-12)
    # the paper's limits: G/w -> 1 slow, 1/k receding and k growing fast
    assert f6["G_receding"][0] == pytest.approx(1, abs=0.03) and f6["G_receding"][-1] > 95
    assert f6["G_growing"][-1] == pytest.approx(0.01, rel=0.05)
    f3, f4, f5 = (columns(out / f"figure_{n}.csv") for n in (3, 4, 5))
    np.testing.assert_allclose(f3["eps_opening"], jj.zone_size(model, V, eps0=1.0), rtol=1e-12)
    t_r = jj.dwell_time(model, V, eps0=1.0, crack="closing")
    np.testing.assert_allclose(f4["t_r_closing"], t_r, rtol=1e-12)
    np.testing.assert_allclose(f5["C_growing"], jj.phi0(model, t_r) / 2, rtol=1e-10)
    np.testing.assert_allclose(f5["C_receding"], 1.0)
    f7 = columns(out / "figure_7.csv")
    t = f7["t"]
    x = t  # appendix A closed forms (labels of op/cl swapped in the seed; docs/theory.md)
    op = 1 + 2 * 0.99 / x**2 * (1 - x - np.exp(-x))
    cl = 1 - 2 * 0.99 / x**2 * (1 - (1 + x) * np.exp(-x))
    np.testing.assert_allclose(f7["phi1_opening"], op, rtol=1e-6)
    np.testing.assert_allclose(f7["phi1_closing"], cl, rtol=1e-6)
    np.testing.assert_allclose(f7["phi0"], 1 - 0.99 / x * (1 - np.exp(-x)), rtol=1e-6)
    np.testing.assert_allclose(f7["creep_t_over_3"], 1 - 0.99 * np.exp(-t / 3), rtol=1e-12)


@pytest.mark.slow
def test_the_readmes_round_trip_gives_the_numbers_it_quotes(tmp_path, capsys):
    """The README's round trip on the bundled raw JKR records, run as written: reduce
    the three cycles, fit, simulate.  The numbers its comments quote (k, the pull-off,
    and the truth's pull-off by the independent Radau reference) are read from the
    README itself, so the two cannot drift apart."""
    from cycle_reference import cycle_reference

    readme = (pathlib.Path(__file__).parents[1] / "README.md").read_text()
    block = readme.split("A newcomer's round trip")[1].split("```")[1]
    k_quoted, k_true = re.search(r"k ≈ ([0-9.]+) \(true ([0-9.]+)\)", block).groups()
    pull_quoted, pull_true = re.search(
        r"pull-off (-?[0-9.]+) mN \(truth (-?[0-9.]+)\)", block
    ).groups()
    files = [str(data.path(f"jkr_cycle_{d}s.csv")) for d in (1, 10, 100)]
    G, fit, cycle = (str(tmp_path / name) for name in ("jkr_G.csv", "jkr_fit.json", "cycle.csv"))
    assert main(["reduce", "jkr", *files, "--R", "2e-3", "--E-inf", "1e6", "--out", G]) == 0
    fitted = ["fit", G, "--eps-inf", "1e-6", "--E-inf", "1e6", "--out", fit, "--quiet"]
    assert main(fitted) == 0
    capsys.readouterr()
    assert main(["simulate", "--model", fit, "--out", cycle]) == 0
    printed = capsys.readouterr().out
    pull_off = float(printed.split("pull-off force")[1].split()[0])  # mN
    k = io.load_fit(fit).k
    s = data.JKR_SETTING
    assert float(k_true) == s["k"]
    assert round(k, len(k_quoted.split(".")[1])) == float(k_quoted), k
    assert round(pull_off, len(pull_quoted.split(".")[1])) == float(pull_quoted), pull_off
    truth = cycle_reference([1 - s["k"]], [s["T"]], E=s["E_inf"], R=s["R"], w=s["w"],
                            eps_inf=s["eps_inf"], times=[0.0, 4.0, 6.0, 10.0],
                            values=[-1e-6, 6e-6, 6e-6, -12e-6], f=1e-4,
                            sample_times=np.linspace(0.0, 10.0, 1000))  # fmt: skip
    assert round(1e3 * truth["pull_off"], len(pull_true.split(".")[1])) == float(pull_true)


def test_sweep_gives_g_eff_in_joules_and_a_peel_force_with_w(tmp_path, capsys):
    """With --w the sweep writes G = w g_eff (J/m²), with --angle the peel force per width
    G/(1 − cos θ) of the receding edge; an angle without w is refused."""
    out = tmp_path / "s.csv"
    argv = ["sweep", "--k", "0.1", "--points", "4", "--w", "0.05", "--angle", "60"]
    assert main([*argv, "--out", str(out), "--quiet"]) == 0
    table = columns(out)
    np.testing.assert_allclose(table["G_receding"], 0.05 * table["g_eff_receding"], rtol=1e-15)
    np.testing.assert_allclose(table["G_growing"], 0.05 * table["g_eff_growing"], rtol=1e-15)
    np.testing.assert_allclose(table["peel_force_per_width"], table["G_receding"] / 0.5, rtol=1e-12)
    assert main(["sweep", "--k", "0.1", "--angle", "90", "--quiet"]) == 2
    assert "--angle needs --w" in capsys.readouterr().err
