"""What a user waits for: first-call (compile) and later-call times, cache off and on.

    python benchmarks/compile.py            # every entry point and CLI command, ~10 min
    python benchmarks/compile.py --quick    # a few cases (smoke test)
    python benchmarks/compile.py --suite    # also the test suite's wall time (~10 min)

Every measurement runs in a fresh Python process, as a user's script or command
does, three times: with the persistent compilation cache off, with an empty cache
(``cold``: the process compiles and fills it) and again with that cache (``warm``).

Sections:

* ``api``: each public entry point — `g_eff` per model family (100 velocities), `fit`
  on the bundled 40-point dataset and on other sizes, `fit_many`, `jkr_cycle` and
  `CycleResult.replay` with its gradient.  ``import`` is the time to import jkr_jax,
  ``first`` the first call (trace, compile or cache load, run), ``again`` a second
  call with the same shapes, ``other`` (fits) a call on data of another size, a new
  λ and a new tolerance: the time a second dataset costs.
* ``cli``: each command as a whole process (``jkr-jax demo``, ``fit``, ``sweep``,
  ``simulate``, ``figures``), wall time from start to exit.
* ``compile``: where the fit's compile time goes (trace, lowering, XLA) and the size
  of the lowered program, from one process with the cache off.
* ``suite`` (``--suite``): ``pytest`` wall time, as the README runs it in a clean clone
  (an empty compilation cache); ``benchmarks/suite.py`` says where the time goes.

Writes ``benchmarks/results/compile.csv`` and ``compile.md``.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
RESULTS = os.path.join(HERE, "results")
sys.path.insert(0, HERE)

CACHE_MODES = ("off", "cold", "warm")


# ----------------------------------------------------------------- child processes
def _fit_data(n, seed=0):
    """``n`` points (half receding, half growing) of the bundled demo material."""
    import numpy as np

    import jkr_jax as jj
    from jkr_jax import data

    truth = jj.Prony(c=np.asarray(data.TRUTH["c"]), tau=np.asarray(data.TRUTH["tau"]))
    rng = np.random.default_rng(seed)
    V = np.logspace(-7, 1, n)
    contact = np.where(np.arange(n) % 2 == 0, "receding", "growing")
    G = np.empty(n)
    for kind in ("receding", "growing"):
        pick = contact == kind
        g = jj.g_eff(truth, V[pick], eps_inf=data.TRUTH["eps_inf"], contact=kind)
        G[pick] = data.TRUTH["w"] * np.asarray(g) * (1 + 0.025 * rng.standard_normal(pick.sum()))
    return V, G, contact, 0.025 * G


def _case_g_eff(family):
    import jax.numpy as jnp
    import numpy as np

    import jkr_jax as jj

    models = {
        "ThreeElement": lambda: jj.ThreeElement(k=0.05, T=1.0),
        "Prony16": lambda: jj.Prony(c=jnp.full(16, 0.9 / 16), tau=jnp.logspace(-6, 6, 16)),
        "PowerLaw": lambda: jj.PowerLaw(0.01, 1.0, 0.5),
        "LogNormalSpectrum": lambda: jj.LogNormalSpectrum(
            c=jnp.asarray([0.6, 0.39]), tau=jnp.asarray([1e-3, 10.0]), sigma=jnp.asarray([1.0, 3.0])
        ),
    }
    model = models[family]()
    V = jnp.asarray(np.logspace(-6, 6, 100))
    return [lambda: np.asarray(jj.g_eff(model, V, eps0=1.0))]


def _case_fit(n):
    import warnings

    import jkr_jax as jj

    V, G, contact, sigma = _fit_data(n)
    V2, G2, contact2, sigma2 = _fit_data(n + 17, seed=1)

    def first():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return jj.fit(V, G, contact, sigma=sigma, eps_inf=1e-6, E_inf=1e6).w

    def other():  # another size, a fixed λ and a tolerance: a user's second dataset
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            jj.fit(V2, G2, contact2, sigma=sigma2, eps_inf=1e-6, E_inf=1e6)
            jj.fit(
                V2,
                G2,
                contact2,
                sigma=sigma2,
                eps_inf=1e-6,
                E_inf=1e6,
                lam=0.3,
                optimiser=jj.Optimiser(gtol=3e-3),
            )

    return [first, first, other]


def _case_fit_many():
    import warnings

    import jkr_jax as jj

    sets = [_fit_data(40, seed=s) for s in range(4)]

    def call():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return [r.w for r in jj.fit_many(sets, eps_inf=1e-6, E_inf=1e6)]

    return [call, call]


CYCLE = dict(R=2e-3, w=0.04, eps_inf=1e-6)
CYCLE_HISTORY = ([0.0, 4.0, 6.0, 10.0], [-1e-6, 6e-6, 6e-6, -12e-6])


def _cycle_model():
    import jkr_jax as jj

    return jj.ThreeElement(k=0.1, T=1.0, E_inf=1e6)


def _case_cycle():
    import jkr_jax as jj

    def call():
        return jj.jkr_cycle(_cycle_model(), *CYCLE_HISTORY, **CYCLE).pull_off_force

    return [call, call]


def _case_replay():
    import jax

    import jkr_jax as jj

    result = jj.jkr_cycle(_cycle_model(), *CYCLE_HISTORY, **CYCLE)

    def call():
        return jax.grad(lambda m: result.replay(m).pull_off_force)(_cycle_model()).k

    return [call, call]


def _case_second(change):
    """A second call that differs from the first in one way a user's next dataset or
    material does, all of which the compiled programs take as data (``other``): the
    contacts of the points, whether σ is given, a progress callback, the number of DMA
    points, of master-curve points, of Prony modes, of history knots and of samples (a
    cycle's, and its replay's with the gradient)."""
    import warnings

    import jax
    import numpy as np

    import jkr_jax as jj
    from jkr_jax import data, io

    warnings.simplefilter("ignore")
    V, G, contact, sigma = _fit_data(40)
    kw = {"eps_inf": 1e-6, "E_inf": 1e6}
    receding, growing = contact == "receding", contact == "growing"
    dma = io.read_dma(data.path("dma.csv"))
    sweeps = io.read_dma(data.path("dma_sweeps.csv"))
    columns = [sweeps[c] for c in ("temperature", "omega", "storage", "loss")]
    fewer = np.arange(columns[0].size) % 20 != 10  # 7 of the 147 points left out

    def prony(n):
        return jj.Prony(np.full(n, 0.9 / n), np.logspace(-3, 3, n))

    def g_eff(model):
        return [np.asarray(jj.g_eff(model, np.logspace(-3, 3, 50), eps0=1.0, contact=c))
                for c in ("receding", "growing")]  # fmt: skip

    def cycle(times, values, n_save=300):
        return jj.jkr_cycle(_cycle_model(), times, values, **{**CYCLE, "n_save": n_save})

    def replay_gradient(n_save):  # the cycle (its programs compiled once) and its replay
        result = cycle(*CYCLE_HISTORY, n_save)
        return jax.grad(lambda m: result.replay(m).pull_off_force)(_cycle_model()).k

    first, other = {
        "contacts": (
            lambda: jj.fit(V[receding], G[receding], "receding", sigma=sigma[receding], **kw),
            lambda: jj.fit(V[growing], G[growing], "growing", sigma=sigma[growing], **kw),
        ),
        "sigma": (
            lambda: jj.fit(V, G, contact, sigma=sigma, **kw),
            lambda: jj.fit(V, G, contact, **kw),
        ),
        "callback": (
            lambda: jj.fit(
                V, G, contact, sigma=sigma, **kw, optimiser=jj.Optimiser(callback=lambda *a: None)
            ),
            lambda: jj.fit(
                V, G, contact, sigma=sigma, **kw, optimiser=jj.Optimiser(callback=lambda *a: None)
            ),
        ),
        "dma points": (
            lambda: jj.fit_rheology(dma["omega"], dma["storage"], dma["loss"]),
            lambda: jj.fit_rheology(dma["omega"][1:], dma["storage"][1:], dma["loss"][1:]),
        ),
        "master points": (
            lambda: jj.fit_master_curve(*columns, T_ref=data.DMA_SETTING["T_ref"]),
            lambda: jj.fit_master_curve(
                *(c[fewer] for c in columns), T_ref=data.DMA_SETTING["T_ref"]
            ),
        ),
        "prony modes": (lambda: g_eff(prony(5)), lambda: g_eff(prony(7))),
        "cycle knots": (
            lambda: cycle(*CYCLE_HISTORY),
            lambda: cycle([0.0, 4.0, 5.0, 6.0, 10.0], [-1e-6, 6e-6, 6e-6, 6e-6, -12e-6]),
        ),
        "cycle n_save": (lambda: cycle(*CYCLE_HISTORY), lambda: cycle(*CYCLE_HISTORY, 280)),
        "replay n_save": (lambda: replay_gradient(300), lambda: replay_gradient(280)),
    }[change]

    def timed(fn):  # `child` blocks on what a call returns: these results are host-side
        def call():
            fn()
            return 0

        return call

    return [timed(first), timed(first), timed(other)]


def _api_cases(quick):
    cases = {f"g_eff {f}": ("g_eff", f) for f in ("ThreeElement", "Prony16")}
    cases["fit 40"] = ("fit", 40)
    if quick:
        return cases
    cases |= {f"g_eff {f}": ("g_eff", f) for f in ("PowerLaw", "LogNormalSpectrum")}
    cases |= {"fit 200": ("fit", 200), "fit 1000": ("fit", 1000)}
    cases |= {"fit_many 4x40": ("fit_many",), "jkr_cycle": ("cycle",), "replay+grad": ("replay",)}
    changes = ("contacts", "sigma", "callback", "dma points", "master points", "prony modes",
               "cycle knots", "cycle n_save", "replay n_save")  # fmt: skip
    cases |= {f"second: {c}": ("second", c) for c in changes}
    return cases


def child(spec):
    """Run one case in this (fresh) process; print its timings as JSON."""
    t0 = time.perf_counter()
    import jax

    import jkr_jax  # noqa: F401

    timings = {"import": time.perf_counter() - t0}
    jax.config.update("jax_enable_x64", True)
    kind, *args = spec
    calls = {
        "g_eff": _case_g_eff,
        "fit": _case_fit,
        "fit_many": _case_fit_many,
        "cycle": _case_cycle,
        "replay": _case_replay,
        "second": _case_second,
    }[kind](*args)
    for name, call in zip(("first", "again", "other"), calls):
        t = time.perf_counter()
        jax.block_until_ready(call())
        timings[name] = time.perf_counter() - t
    print("RESULT " + json.dumps(timings))


def _env(mode, cache, cli=False):
    """The child's environment.  A command gets only ``JKR_JAX_CACHE``, as a user's
    shell gives it: given ``JAX_COMPILATION_CACHE_DIR`` too, the command line takes that
    cache as the user's and keeps its threshold, and a warm run compiled the programs
    under 0.5 s again (warm ``jkr-jax demo`` 5.8 s against 3.9–4.5 s run by hand)."""
    env = dict(os.environ)
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    env.pop("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", None)
    # a user's Python keeps bytecode caches (this machine's sessions set this variable:
    # compiling jkr_jax's sources again costs each process about 0.4 s)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    if mode == "off":
        env["JKR_JAX_CACHE"] = "off"
    else:
        env["JKR_JAX_CACHE"] = cache
        if not cli:  # library calls: a user's script that turns JAX's cache on
            env["JAX_COMPILATION_CACHE_DIR"] = cache
            env["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0.5"
    return env


def _run_child(spec, mode, cache):
    cmd = [sys.executable, os.path.abspath(__file__), "--child", json.dumps(spec)]
    t0 = time.perf_counter()
    out = subprocess.run(cmd, env=_env(mode, cache), capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    line = [x for x in out.stdout.splitlines() if x.startswith("RESULT ")]
    if out.returncode or not line:
        raise RuntimeError(f"case {spec} failed:\n{out.stderr[-3000:]}")
    return json.loads(line[-1][7:]) | {"process": wall}


def _cli_commands(quick, folder):
    data = os.path.join(ROOT, "jkr_jax", "data", "adhesion.csv")
    commands = {"demo": ["demo", "--out", os.path.join(folder, "demo")]}
    if quick:
        return commands
    return commands | {
        "fit": ["fit", data, "--eps-inf", "1e-6", "--out", os.path.join(folder, "fit")],
        "sweep": ["sweep", "--out", os.path.join(folder, "sweep.csv")],
        "simulate": ["simulate", "--out", os.path.join(folder, "cycle.csv")],
        "figures": ["figures", "--out", os.path.join(folder, "figures")],
    }


def _run_cli(args, mode, cache):
    # what the console script runs, with this interpreter (and its PYTHONPATH)
    entry = "import sys, _jkr_jax_entry; sys.exit(_jkr_jax_entry.main())"
    cmd = [sys.executable, "-c", entry, *args, "--force", "--quiet"]
    t0 = time.perf_counter()
    env = _env(mode, cache, cli=True)
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=ROOT)
    if out.returncode:
        raise RuntimeError(f"jkr-jax {' '.join(args)} failed:\n{out.stderr[-3000:]}")
    return time.perf_counter() - t0


def compile_breakdown():
    """Trace / lower / XLA seconds and program size of the default fit (cache off)."""
    import jax

    from jkr_jax import _fit
    from jkr_jax import _inverse as inv
    from jkr_jax._runtime._arrays import x64

    jax.config.update("jax_enable_x64", True)
    V, G, contact, sigma = _fit_data(40)
    options = _fit.fit_defaults() | {"eps_inf": 1e-6, "E_inf": 1e6, "sigma": sigma}
    prepared = _fit.prepare(V, G, contact, **options)
    rows = []
    with x64():
        for name, fn, args in (
            ("fit: residuals", lambda p: inv.residuals(p.starts[0], p, prepared.cfg), None),
            ("fit: whole solve", lambda p: inv.solve(p, prepared.cfg), None),
        ):
            del args
            t0 = time.perf_counter()
            traced = jax.jit(fn).trace(prepared.problem)
            t1 = time.perf_counter()
            lowered = traced.lower()
            t2 = time.perf_counter()
            lowered.compile()
            t3 = time.perf_counter()
            text = lowered.as_text()
            rows.append(
                {
                    "section": "compile",
                    "program": name,
                    "trace_s": t1 - t0,
                    "lower_s": t2 - t1,
                    "xla_s": t3 - t2,
                    "stablehlo_lines": text.count("\n"),
                    "while_loops": text.count("stablehlo.while"),
                }
            )
    return rows


def _suite():
    """The suite's wall time as a clean clone's run gives it (`suite.run_suite`: an
    empty compilation cache); `suite.py` says where the time goes."""
    from suite import run_suite

    wall, tail, *_ = run_suite()
    return {"section": "suite", "command": "pytest", "wall_s": wall, "tail": tail}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--suite", action="store_true", help="also time the test suite")
    parser.add_argument("--out", default=RESULTS)
    parser.add_argument("--only", default="", help="comma-separated case names to run (substrings)")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        child(json.loads(args.child))
        return
    from _common import machine_description, print_row, write_results

    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        wanted = [w.strip() for w in args.only.split(",") if w.strip()]

        def chosen(name):
            return not wanted or any(w in name for w in wanted)

        for name, spec in _api_cases(args.quick).items():
            if not chosen(name):
                continue
            cache = os.path.join(scratch, "cache-" + name.replace(" ", "_"))
            for mode in CACHE_MODES:
                t = _run_child(spec, mode, cache)
                row = {"section": "api", "case": name, "cache": mode}
                row |= {k: t[k] for k in ("import", "first", "again", "other", "process") if k in t}
                rows.append(row)
                print_row(row)
        for name, command in _cli_commands(args.quick, scratch).items():
            if not chosen(f"jkr-jax {name}"):
                continue
            cache = os.path.join(scratch, "cli-cache-" + name)
            for mode in CACHE_MODES:
                row = {"section": "cli", "command": f"jkr-jax {name}", "cache": mode}
                row["wall_s"] = _run_cli(command, mode, cache)
                rows.append(row)
                print_row(row)
    os.environ["JKR_JAX_CACHE"] = "off"
    for row in compile_breakdown():
        rows.append(row)
        print_row(row)
    if args.suite:
        row = _suite()
        rows.append(row)
        print_row(row)
    import jax

    jax.config.update("jax_enable_x64", True)
    write_results(
        rows,
        args.out,
        machine_description(),
        "compile",
        "Compile-time and cold-start benchmark",
        merge=bool(wanted),  # --only: the other cases' rows stay
        key=("section", "case", "command", "program", "cache"),
    )


if __name__ == "__main__":
    main()
