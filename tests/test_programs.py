"""The store of compiled programs (`jkr_jax._runtime._programs`): the command line's warm start."""

import json
import os
import subprocess
import sys
import textwrap

import jax
import numpy as np
import pytest

import jkr_jax as jj
from jkr_jax import _inverse as inv
from jkr_jax._inverse import _path as lambda_path
from jkr_jax._runtime import _programs
from jkr_jax._runtime._arrays import x64

EPS_INF = 1e-6
V = np.logspace(-7, 3, 16)


def data():
    rng = np.random.default_rng(0)
    with x64():
        g = np.asarray(jj.g_eff(jj.ThreeElement(0.1, 1e-3), V, eps_inf=EPS_INF))
    G = 0.05 * g * (1 + 0.02 * rng.standard_normal(V.size))
    return V, G, "receding"


KW = {"eps_inf": EPS_INF, "grid": jj.SpectrumGrid(n_modes=8), "optimiser": jj.Optimiser(n_starts=2)}


@pytest.fixture
def store(tmp_path, monkeypatch):
    """A folder for the store (switched on by the test), switched off afterwards.

    The package's digest is made unique to the test, so its programs are new to the
    run's persistent compilation cache (filled by earlier runs)."""
    monkeypatch.setattr(_programs, "source_digest", lambda: f"test {tmp_path}")
    yield tmp_path / "programs"
    _programs.keep_compiled_programs(None)


def _counting(monkeypatch):
    traces = []
    path = lambda_path._path  # called once per trace of the solve
    monkeypatch.setattr(lambda_path, "_path", lambda *a: traces.append(1) or path(*a))
    return traces


@pytest.mark.slow
def test_a_stored_fit_is_the_plain_fit_and_runs_again_without_tracing(store, monkeypatch):
    plain = jj.fit(*data(), **KW)  # no store yet: the plain compiled call
    assert not store.exists()
    jj.keep_compiled_programs(store)
    first = jj.fit(*data(), **KW)
    assert [p.name.split("-")[0] for p in store.iterdir()] == ["solve"]
    np.testing.assert_allclose(first.theta, plain.theta, rtol=1e-12, atol=1e-12)
    assert first.iterations == plain.iterations and first.lam == plain.lam
    # a new process finds the programs: emulated by forgetting the loaded ones
    _programs.keep_compiled_programs(store)
    traces = _counting(monkeypatch)
    again = jj.fit(*data(), **KW)
    assert traces == []
    np.testing.assert_array_equal(again.theta, first.theta)
    np.testing.assert_array_equal(again.covariance, first.covariance)
    t = np.logspace(-9, 0, 7)
    stale = store / "solve-0123456789ab-0.jaxexe"
    stale.write_bytes(b"a program of another version of the package")
    band = first.creep(t)  # compiled and stored (which removes the other version's) ...
    assert not stale.exists()
    _programs.keep_compiled_programs(store)
    np.testing.assert_array_equal(again.creep(t).upper, band.upper)  # ... and loaded
    assert {p.name.split("-")[0] for p in store.iterdir()} == {"solve", "log_psi_and_jacobian"}
    # a file that is not a program (truncated, foreign) is compiled again; the new
    # executable replaces it unless JAX's persistent cache supplied it (serialised
    # again, such an executable lacks kernels: it is run, not stored)
    (solve,) = store.glob("solve-*")
    solve.write_bytes(b"not a program")
    _programs.keep_compiled_programs(store)
    replaced = jj.fit(*data(), **KW)
    assert traces == [1]
    np.testing.assert_array_equal(replaced.theta, first.theta)
    if jax.config.jax_compilation_cache_dir is None:
        assert solve.read_bytes().startswith(_programs._MAGIC)
    else:
        assert not solve.exists()
    # a callback is no stable setting: such a fit is the plain call, and stores nothing
    before = sorted(store.iterdir())
    jj.fit(*data(), **{**KW, "optimiser": jj.Optimiser(n_starts=2, callback=lambda *a: None)})
    assert sorted(store.iterdir()) == before


def test_without_jaxlibs_lapack_hook_the_store_is_off(store, monkeypatch):
    # a loaded program would call LAPACK through a table nothing filled: a crash
    monkeypatch.setattr(_programs, "_lapack_ready", lambda: False)
    _programs.keep_compiled_programs(store)
    jj.fit(*data(), **KW)
    assert not store.exists()


@pytest.mark.slow
def test_a_fresh_process_runs_the_stored_programs(store):
    """A fresh process has not lowered any linear algebra, which is where jaxlib
    binds its LAPACK kernels: a loaded program must not depend on that."""
    _programs.keep_compiled_programs(store)
    first = jj.fit(*data(), **KW)
    script = textwrap.dedent(
        f"""
        import json, sys
        import numpy as np
        sys.path.insert(0, {os.path.dirname(__file__)!r})
        import jkr_jax as jj
        from jkr_jax._inverse import _path as lambda_path
        from jkr_jax._runtime import _programs
        from test_programs import KW, data
        _programs.source_digest = lambda: {_programs.source_digest()!r}
        traces = []
        path = lambda_path._path
        lambda_path._path = lambda *a: traces.append(1) or path(*a)
        _programs.keep_compiled_programs({str(store)!r})
        r = jj.fit(*data(), **KW)
        print(json.dumps({{"traces": len(traces), "theta": r.theta.tolist()}}))
        """
    )
    proc = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["traces"] == 0
    np.testing.assert_array_equal(np.asarray(out["theta"]), first.theta)


def test_the_key_changes_with_every_input_of_the_trace(monkeypatch):
    import jax.numpy as jnp

    x = [jnp.zeros(3), jnp.zeros((), jnp.int32)]
    cfg = inv.FitConfig(True, False, "eps_inf", False, 4)
    tree = ("tree",)
    key = _programs.program_key("solve", cfg, tree, x)
    assert key == _programs.program_key("solve", cfg, tree, x)
    other_cfg = inv.FitConfig(True, True, "eps_inf", False, 4)
    assert key != _programs.program_key("solve", other_cfg, tree, x)
    assert key != _programs.program_key("edge", cfg, tree, x)
    assert key != _programs.program_key("solve", cfg, ("other",), x)
    assert key != _programs.program_key("solve", cfg, tree, [jnp.zeros(4), x[1]])
    assert key != _programs.program_key("solve", cfg, tree, [x[0].astype(jnp.float32), x[1]])
    monkeypatch.setenv("XLA_FLAGS", os.environ.get("XLA_FLAGS", "") + " --xla_dump_to=/x")
    assert key != _programs.program_key("solve", cfg, tree, x)
    monkeypatch.undo()
    monkeypatch.setattr(_programs, "source_digest", lambda: "edited")
    assert key != _programs.program_key("solve", cfg, tree, x)
