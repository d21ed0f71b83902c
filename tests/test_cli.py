"""The command line end to end on the bundled data: the fitting commands and user errors.

Commands run in-process (``main(argv)``) so they share compiled functions.
"""

import json
import os

import numpy as np
import pytest
from files import assert_png, columns

import jkr_jax as jj
from jkr_jax import data, io
from jkr_jax._commands._shared import compile_flags
from jkr_jax.cli import build_parser, main

FIT_FILES = ["fit.json", "fit_adhesion.csv", "fit_creep.csv"] + [
    f"fit_{n}.png" for n in ("adhesion", "creep", "spectrum")
]


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    from contextlib import redirect_stdout
    from io import StringIO

    buffer = StringIO()
    with redirect_stdout(buffer):
        code = main(["demo", "--out", str(out), "--quiet"])
    return code, buffer.getvalue(), out


@pytest.mark.slow
def test_demo_fits_the_bundled_data_and_writes_every_file(demo_run):
    code, stdout, out = demo_run
    assert code == 0
    assert sorted(os.listdir(out)) == sorted(FIT_FILES)
    for name in FIT_FILES:
        if name.endswith(".png"):
            assert_png(out / name)
    # the summary table: w, k with the truth, chi2/N, identifiability, spectrum, psi
    for text in ("w       = ", "(true 0.05)", "chi2/N  = ", "identified: k yes, w yes", "tau (s)"):
        assert text in stdout
    saved = io.load_fit(out / "fit.json")
    assert saved.w == pytest.approx(data.TRUTH["w"], rel=0.02)
    assert saved.k == pytest.approx(1 - sum(data.TRUTH["c"]), rel=0.15)
    assert abs(saved.k - 0.05) < 3 * saved.k_sd + 0.005
    assert saved.data["converged"] and saved.data["identified"] == {"k": True, "w": True}
    assert saved.c.shape == saved.tau.shape == saved.c_sd.shape and np.all(saved.c_sd > 0)
    # the JSON's model is the fitted curve: G = w g_eff(model) reproduces the CSV curves
    curves = columns(out / "fit_adhesion.csv")
    V = curves["velocity"]
    assert V.size == 100 and V.min() < 1e-7 and V.max() > 10
    for contact in ("receding", "growing"):
        G = saved.w * np.asarray(jj.g_eff(saved.model, V, eps_inf=saved.eps_inf, contact=contact))
        np.testing.assert_allclose(curves[f"G_{contact}"], G, rtol=1e-9)
        assert np.all(curves[f"G_{contact}_lower"] < G) and np.all(G < curves[f"G_{contact}_upper"])
    # psi(t) in the CSV is the saved model's and follows the truth over the probed window
    creep = columns(out / "fit_creep.csv")
    psi = np.asarray(saved.model.normalised(creep["t"]))
    np.testing.assert_allclose(creep["psi"], psi, rtol=1e-9)
    truth = jj.Prony(c=np.asarray(data.TRUTH["c"]), tau=np.asarray(data.TRUTH["tau"]))
    lo, hi = saved.data["dwell_window"]
    inside = (creep["t"] >= lo) & (creep["t"] <= hi)
    err = np.abs(creep["psi"][inside] / np.asarray(truth.normalised(creep["t"][inside])) - 1)
    assert err.max() < 0.05


def test_demo_refuses_to_overwrite_its_outputs(demo_run, capsys):
    _, _, out = demo_run
    before = {n: (out / n).read_bytes() for n in FIT_FILES}
    assert main(["demo", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "exists; pass --force" in err and len(err.splitlines()) == 1
    assert {n: (out / n).read_bytes() for n in FIT_FILES} == before
    assert not [p for p in os.listdir(out) if p.endswith(".tmp")]


def test_fit_command_on_the_bundled_data_matches_the_demo(demo_run, tmp_path, capsys):
    _, _, demo_out = demo_run
    result = tmp_path / "result.json"
    E, eps = data.TRUTH["E_inf"], data.TRUTH["eps_inf"]
    argv = ["fit", str(data.path("adhesion.csv")), "--eps-inf", str(eps), "--E-inf", str(E)]
    assert main(argv + ["--out", str(result), "--quiet"]) == 0
    assert "wrote" in capsys.readouterr().out
    saved, demo = io.load_fit(result), io.load_fit(demo_out / "fit.json")
    assert saved.w == demo.w and np.array_equal(saved.c, demo.c)  # the same fit
    assert saved.E_inf == E and saved.eps_inf == pytest.approx(eps, rel=1e-14)
    assert saved.data["settings"]["eps_inf"] == eps
    for suffix in ("_adhesion.csv", "_creep.csv", "_adhesion.png", "_creep.png", "_spectrum.png"):
        assert (tmp_path / f"result{suffix}").exists()
    # a saved result is a model for the forward sweep: G_eff/w of the fitted spectrum
    sweep_csv = tmp_path / "sweep.csv"
    argv = ["sweep", "--model", str(result), "--points", "6"]  # eps_inf: the result's
    assert main(argv + ["--vmin", "1e-6", "--vmax", "1", "--out", str(sweep_csv), "--quiet"]) == 0
    table = columns(sweep_csv)
    expected = jj.g_eff(saved.model, table["velocity"], eps_inf=saved.eps_inf)
    np.testing.assert_allclose(table["g_eff_receding"], expected, rtol=1e-12)


def test_fit_command_passes_sigma0_and_E_inf_to_fit(tmp_path, monkeypatch):
    # `fit` with sigma0 itself is tested in test_fit.py; here only the wiring (no second
    # compilation of the solver): the call is captured and stopped.
    seen = {}

    def capture(V, G, contact, **kwargs):
        seen.update(kwargs, n=len(V), contact=set(contact))
        raise RuntimeError("captured")

    monkeypatch.setattr(jj, "fit", capture)
    argv = ["fit", str(data.path("adhesion.csv")), "--sigma0", "2.5e5", "--E-inf", "1e6"]
    assert main(argv + ["--out", str(tmp_path / "r.json"), "--lam", "gcv", "--quiet"]) == 2
    assert seen["sigma0"] == 2.5e5 and seen["E_inf"] == 1e6 and seen["eps_inf"] is None
    assert seen["lam"] == "gcv" and seen["n"] == 40 and seen["contact"] == {"receding", "growing"}
    np.testing.assert_allclose(seen["sigma"], io.read_adhesion(data.path("adhesion.csv"))["sigma"])
    assert os.listdir(tmp_path) == []


def _write(path, text):
    path.write_text(text)
    return str(path)


BAD_TABLES = {
    "wrong columns": ("speed,G,contact\n1,2,receding\n", "missing column(s) velocity"),
    "non-numeric": ("velocity,G,contact\n1e-3,abc,receding\n", "line 2, column 'G': not a number"),
    "non-positive": ("velocity,G,contact\n1e-3,0.1,receding\n-1,0.1,growing\n", "must be positive"),
    "bad label": ("velocity,G,contact\n1e-3,0.1,receding\n1e-2,0.1,sideways\n", "unknown label"),
    "no rows": ("velocity,G,contact\n", "no data rows"),
}


@pytest.mark.parametrize("case", list(BAD_TABLES))
def test_fit_user_errors_are_one_line_with_status_2(case, tmp_path, capsys):
    text, message = BAD_TABLES[case]
    path = _write(tmp_path / "data.csv", text)
    out = tmp_path / "r.json"
    assert main(["fit", path, "--eps-inf", "1e-6", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err
    assert err.startswith("jkr-jax fit: error: ") and "data.csv" in err
    assert not out.exists()


@pytest.mark.parametrize(
    "argv,message",
    [
        (["fit", "missing.csv", "--eps-inf", "1e-6", "--out", "r.json"], "no such file"),
        (["fit", "{adhesion}", "--out", "r.json"], "give either --eps-inf"),
        (["fit", "{adhesion}", "--sigma0", "1e5", "--out", "r.json"], "--sigma0 needs --E-inf"),
        (["fit", "{adhesion}", "--eps-inf", "1e-6", "--lam", "-1", "--out", "r.json"], "--lam"),
        (["sweep", "--vmin", "10", "--vmax", "1"], "must be below"),
        (["sweep", "--k", "2"], "--k must lie in (0, 1]"),
        (["sweep", "--model", "missing.json"], "no such file"),
        (["reduce", "jkr", "{jkr}", "--out", "g.csv"], "needs --R"),
        (["reduce", "peel", "{peel}", "--out", "g.csv"], "needs --angle"),
        (
            ["reduce", "jkr", "{adhesion}", "--R", "1e-3", "--E-inf", "1e6", "--out", "g.csv"],
            "missing column(s) time, radius, force",
        ),
        (["simulate", "--times", "0,1", "--values", "0", "--out", "c.csv"], "--times has 2"),
        (["figures", "--k", "3", "--out", "figs"], "--k must lie in (0, 1]"),
    ],
)
def test_user_errors_give_one_line_and_status_2(argv, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    names = {"adhesion": "adhesion.csv", "jkr": "jkr_cycle_1s.csv", "peel": "peel.csv"}
    argv = [a.format(**{k: str(data.path(v)) for k, v in names.items()}) for a in argv]
    assert main(argv + ["--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err
    assert os.listdir(tmp_path) == []  # nothing written on error


def test_model_json_errors_name_the_field(tmp_path, capsys):
    path = _write(tmp_path / "m.json", json.dumps({"model": "ThreeElement", "k": 0.1}))
    assert main(["sweep", "--model", path, "--quiet"]) == 2
    assert "ThreeElement needs field(s) T" in capsys.readouterr().err
    path = _write(
        tmp_path / "m.json", json.dumps({"model": "Prony", "c": [0.5, "x"], "tau": [1, 2]})
    )
    assert main(["sweep", "--model", path, "--quiet"]) == 2
    assert "c[1] must be a number, got 'x'" in capsys.readouterr().err
    path = _write(tmp_path / "m.json", "{not json")
    assert main(["sweep", "--model", path, "--quiet"]) == 2
    assert "not valid JSON" in capsys.readouterr().err


def test_every_command_has_help(capsys):
    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices
    assert set(commands) == {
        "demo", "sweep", "fit", "reduce", "simulate", "figures", "rheology", "master", "compare",
    }  # fmt: skip
    for name in commands:
        with pytest.raises(SystemExit) as exit_info:
            main([name, "--help"])
        assert exit_info.value.code == 0
        assert f"usage: jkr-jax {name}" in capsys.readouterr().out


def test_bad_numbers_on_the_command_line_are_argparse_errors(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["sweep", "--k", "rubber"])
    assert exit_info.value.code == 2
    assert "not a number" in capsys.readouterr().err


EMITTERS = "--xla_cpu_use_fusion_emitters=false"
LEVEL = "--xla_backend_optimization_level=1"
TREE = "--xla_disable_hlo_passes=tree_reduction_rewriter"


@pytest.mark.parametrize(
    "flags, jaxlib, setting, expected",
    [
        ("", "0.10.2", "", f"{EMITTERS} {LEVEL} {TREE}"),
        ("--xla_dump_to=x", "0.6.0", "", f"--xla_dump_to=x {EMITTERS} {LEVEL} {TREE}"),
        ("", "0.5.3", "", None),  # jaxlib 0.5 has no such flag: XLA would abort
        ("", "0.11.0", "", None),  # not checked yet
        ("", "1.0.0", "", None),
        ("", "0.10.2", "default", None),  # the user keeps XLA's defaults
        # the user's choice of either is kept
        (
            "--xla_cpu_use_fusion_emitters=true",
            "0.10.2",
            "",
            f"--xla_cpu_use_fusion_emitters=true {LEVEL} {TREE}",
        ),
        (
            "--xla_backend_optimization_level=3",
            "0.10.2",
            "",
            f"--xla_backend_optimization_level=3 {EMITTERS} {TREE}",
        ),
        (
            f"--xla_backend_optimization_level=0 --xla_cpu_use_fusion_emitters=true {TREE}",
            "0.10.2",
            "",
            None,
        ),
        # a user's own list of disabled passes is kept as it is
        (
            "--xla_disable_hlo_passes=algsimp",
            "0.10.2",
            "",
            f"--xla_disable_hlo_passes=algsimp {EMITTERS} {LEVEL}",
        ),
        ("", "not a version", "", None),
    ],
)
def test_the_command_line_compiles_with_the_classic_cpu_emitters_where_jaxlib_has_them(
    flags, jaxlib, setting, expected
):
    assert compile_flags(flags, jaxlib, setting) == expected


def test_the_emitter_flag_is_set_only_before_jax_starts_its_backends(monkeypatch):
    from jax._src import xla_bridge

    from jkr_jax._commands import _shared

    for started, flags in ((True, None), (False, f"{EMITTERS} {LEVEL} {TREE}")):
        monkeypatch.delenv("XLA_FLAGS", raising=False)
        monkeypatch.delenv("JKR_JAX_XLA", raising=False)
        monkeypatch.setattr(xla_bridge, "backends_are_initialized", lambda s=started: s)
        monkeypatch.setattr("importlib.metadata.version", lambda name: "0.10.2")
        _shared.fast_compile()
        assert os.environ.get("XLA_FLAGS") == flags
