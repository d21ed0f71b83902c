"""Per-program XLA settings (`jkr_jax._runtime._xla`): library calls compile with the fast CPU
options where the process's ``XLA_FLAGS`` leave them unset, give the plain program's
results, and keep working under every transformation."""

import json
import os
import subprocess
import sys

import pytest

from jkr_jax._runtime._xla import FAST_CPU_COMPILE, fast_options

# A user's process: no XLA flags of ours (the tests set them process-wide, where the
# library then leaves its programs alone), so `fast_jit` compiles with the options.
_CHILD = r"""
import json
import jax, jax.numpy as jnp
import jkr_jax as jj
from jkr_jax._runtime import _xla

jax.config.update("jax_enable_x64", True)
out = {"options": _xla.compiler_options()}
if OPTIONS_ONLY:  # the settings are read before any program is compiled
    print("RESULT " + json.dumps(out))
    raise SystemExit
model = jj.Prony(jnp.asarray([0.3, 0.4, 0.2]), jnp.asarray([1e-3, 1.0, 1e3]))
V = jnp.logspace(-6, 4, 200)
g = lambda m, v: jj.g_eff(m, v, eps0=1.0, contact="receding")
fast = g(model, V)  # eager: the fast program
inside = jax.jit(g)(model, V)  # staged: the plain program, inlined
# a staged call whose arguments are all constants: refused with options, run plain
constant = jax.jit(lambda: g(model, V))()
grad = jax.grad(lambda c: jnp.sum(g(jj.Prony(c, model.tau), V)))(model.c)
jac = jax.jacfwd(lambda c: g(jj.Prony(c, model.tau), V[:5]))(model.c)
batch = jax.vmap(lambda v: g(model, v))(V.reshape(4, 50))
out["eager_vs_jit"] = float(jnp.max(jnp.abs(fast / inside - 1)))
out["eager_vs_constant"] = float(jnp.max(jnp.abs(fast / constant - 1)))
out["vmap_vs_eager"] = float(jnp.max(jnp.abs(batch.reshape(-1) / fast - 1)))
out["grad_vs_jacfwd"] = float(jnp.max(jnp.abs(jnp.sum(jax.jacfwd(
    lambda c: g(jj.Prony(c, model.tau), V))(model.c), 0) / grad - 1)))
out["jac_shape"] = list(jac.shape)
out["finite"] = bool(jnp.all(jnp.isfinite(grad)) and jnp.all(jnp.isfinite(jac)))
out["fallbacks"] = _xla.FALLBACKS[0]  # the constant-only call above, refused once
# a gradient inside jit (a training loop's step): its arguments wrap staged tracers,
# seen as such, so the program is traced once, never refused
step = jax.jit(jax.grad(lambda c: jnp.sum(g(jj.Prony(c, model.tau), V))))
out["jit_grad_vs_grad"] = float(jnp.max(jnp.abs(step(model.c) / grad - 1)))
jax.jit(jax.vmap(lambda v: g(model, v)))(V.reshape(4, 50))
out["fallbacks_after"] = _xla.FALLBACKS[0]
print("RESULT " + json.dumps(out))
"""


_OURS = tuple(f"--{name}=" for name, _ in FAST_CPU_COMPILE)


def _run_child(xla_flags="", setting=None, options_only=False):
    env = dict(os.environ)
    kept = [f for f in env.get("XLA_FLAGS", "").split() if not f.startswith(_OURS)]
    env["XLA_FLAGS"] = " ".join(kept + xla_flags.split())
    env.pop("JKR_JAX_XLA", None)
    if setting is not None:
        env["JKR_JAX_XLA"] = setting
    proc = subprocess.run(
        [sys.executable, "-c", f"OPTIONS_ONLY = {options_only}\n{_CHILD}"],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    line = [x for x in proc.stdout.splitlines() if x.startswith("RESULT ")][-1]
    return json.loads(line[7:])


def test_library_programs_compile_with_the_fast_options_and_work_under_transformations():
    out = _run_child()
    assert out["options"] == {
        "xla_cpu_use_fusion_emitters": False,
        "xla_backend_optimization_level": 1,
        "xla_disable_hlo_passes": "tree_reduction_rewriter",
    }
    # the same forward values whichever program ran (bit-identical where measured)
    assert out["eager_vs_jit"] < 1e-13 and out["eager_vs_constant"] < 1e-13
    assert out["vmap_vs_eager"] < 1e-13
    assert out["grad_vs_jacfwd"] < 1e-10 and out["jac_shape"] == [5, 3] and out["finite"]
    assert out["jit_grad_vs_grad"] < 1e-12
    assert out["fallbacks"] == 1 and out["fallbacks_after"] == 1


def test_a_flag_the_user_sets_is_left_to_the_user():
    user_level = _run_child("--xla_backend_optimization_level=2", options_only=True)
    assert user_level["options"] == {
        "xla_cpu_use_fusion_emitters": False,
        "xla_disable_hlo_passes": "tree_reduction_rewriter",
    }
    assert _run_child(setting="default", options_only=True)["options"] is None


@pytest.mark.parametrize(
    "flags,jaxlib,setting,expected",
    [
        ("", "0.10.2", "", FAST_CPU_COMPILE),
        ("--xla_cpu_use_fusion_emitters=true", "0.10.0", "", FAST_CPU_COMPILE[1:]),
        ("", "0.5.3", "", ()),  # older than the emitters flag
        ("", "0.11.0", "", ()),  # newer than checked
        ("", "0.10.2", "default", ()),
    ],
)
def test_fast_options_respect_the_users_flags_and_known_releases(flags, jaxlib, setting, expected):
    assert fast_options(flags, jaxlib, setting) == tuple(expected)
