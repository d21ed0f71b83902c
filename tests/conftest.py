import os
import pathlib
import subprocess
import sys

# One persistent compilation cache for the whole run, shared by the xdist workers and
# by the processes tests start (notebook kernels, subprocesses): a program that two
# test files (or two workers) compile is built once.  Results do not depend on it (a
# cache entry is keyed by the program and the compiler); a fresh clone starts empty.
# JKR_JAX_TEST_CACHE=off runs without it; the library itself never sets a cache.
_CACHE = os.environ.get("JKR_JAX_TEST_CACHE", str(pathlib.Path(__file__).parents[1] / ".jax_cache"))
if _CACHE.lower() != "off":
    os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", _CACHE)
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.2")

# Compiling is most of this suite's time: each test compiles programs it then runs a
# few times.  XLA's classic CPU emitters compile the library's programs about 45 %
# faster than its default fusion emitters, with bit-identical results (G_eff of 1e5
# velocities for three model families, both contacts), and LLVM's optimisation level
# 1 takes another 15-20 % off the larger programs at the same run times, and without
# XLA's tree-reduction rewriter the fit's program compiles another 25 % faster (the
# command line's flags and measurements, `jkr_jax._runtime._xla.FAST_CPU_COMPILE`), so the tests
# use the same flags process-wide (library calls get them per program, `jkr_jax._runtime._xla`;
# with them in XLA_FLAGS those leave the programs alone).  An XLA flag this jaxlib does not know
# aborts the process, so the flags are probed once in a child process (the verdict is
# inherited by the xdist workers and by the processes the tests start).
# JKR_JAX_TEST_XLA=default skips them.
# (importing the package starts no XLA backend: the flags still take effect)
from jkr_jax._runtime._xla import FAST_CPU_COMPILE  # noqa: E402

_FAST_COMPILE = " ".join(f"--{name}={value}" for name, value in FAST_CPU_COMPILE)
if os.environ.get("JKR_JAX_TEST_XLA", "").lower() not in ("default", "known", "unknown"):
    _flags = f"{os.environ.get('XLA_FLAGS', '')} {_FAST_COMPILE}".strip()
    _probe = subprocess.run(
        [sys.executable, "-c", "import jax.numpy as jnp; jnp.zeros(1).block_until_ready()"],
        env={**os.environ, "XLA_FLAGS": _flags, "JAX_PLATFORMS": "cpu"},
        capture_output=True,
        timeout=120,
    )
    os.environ["JKR_JAX_TEST_XLA"] = "known" if _probe.returncode == 0 else "unknown"
    if _probe.returncode == 0:
        os.environ["XLA_FLAGS"] = _flags

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import mpmath  # noqa: E402
import pytest  # noqa: E402

if _CACHE.lower() != "off":
    jax.config.update("jax_compilation_cache_dir", os.environ["JAX_COMPILATION_CACHE_DIR"])
    jax.config.update(
        "jax_persistent_cache_min_compile_time_secs",
        float(os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"]),
    )

# Tests run in float64 *and* float32; x64 must be on for float64 to exist. Strict
# promotion catches any silent float32 -> float64 mixing inside the library.
jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_dtype_promotion", "strict")
# The command line keeps a compilation cache in ~/.cache/jkr_jax; tests leave it alone
# (the CLI honours JAX_COMPILATION_CACHE_DIR, so in-process commands use the run's).
os.environ["JKR_JAX_CACHE"] = "off"


@pytest.fixture(params=[jnp.float64, jnp.float32], ids=["f64", "f32"])
def dtype(request):
    return request.param


@pytest.fixture(autouse=True)
def _mpmath_precision_is_left_alone():
    """A test that sets ``mp.mp.dps`` changes every later test of its worker: use
    ``mp.workdps``."""
    before = mpmath.mp.dps
    yield
    assert mpmath.mp.dps == before, f"the test left mpmath at dps {mpmath.mp.dps} (was {before})"
