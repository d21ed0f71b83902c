"""Mutation testing: plausible bugs in the physics, each one run against the quick tier.

    python -m benchmarks.mutations                    # every mutation (~30 min on 2 cores)
    python -m benchmarks.mutations --only edge-speed,wlf-sign --out /tmp/mut
    python -m benchmarks.mutations --repo OLD_WORKTREE --guards-only --out /tmp/old

Each mutation replaces one exact snippet of one file in a copy of the repository (the
package, tests and benchmarks; the snippet must occur exactly once, so a refactor
that moves it fails loudly here instead of silently testing nothing).  The copy is
tested with the quick tier (``pytest -m "not slow" -x``): first the files named as the
mutation's guard, then, if those pass, the whole quick tier.  A mutation is *killed*
when a test fails; the first failing test is recorded.  A surviving mutation is a
missing test.  Before any mutation, the unmutated copy must pass the guards (a guard
that fails on ``main`` proves nothing).  Results: ``benchmarks/results/mutations.csv``
and ``.md``.
"""

import argparse
import dataclasses
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

try:
    from ._common import machine_description, write_results
except ImportError:  # run as a script
    from _common import machine_description, write_results

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
COPIED = (
    "jkr_jax",
    "tests",
    "benchmarks",
    "pyproject.toml",
    "README.md",
    "notebooks",
    "docs",
    "mkdocs.yml",
)


@dataclasses.dataclass(frozen=True)
class Mutation:
    name: str
    path: str  # relative to the repository root
    old: str
    new: str
    bug: str  # what a developer would have got wrong
    guards: tuple[str, ...]  # test files (or node ids) expected to kill it


MUTATIONS = (
    Mutation(
        "edge-speed",
        "jkr_jax/_kinetics.py",
        "speed = eps_inf_value / (psi1 * t_r)",
        "speed = 1.1 * eps_inf_value / (psi1 * t_r)",
        "edge speed 10 % fast (V = ε/t_r)",
        ("tests/test_cycle.py",),
    ),
    Mutation(
        "growing-exponent",
        "jkr_jax/_kinetics.py",
        "return jnp.where(growing, 2.0 * jnp.log(psi0), 0.0) - jnp.log(psi1)",
        "return jnp.where(growing, 1.0 * jnp.log(psi0), 0.0) - jnp.log(psi1)",
        "growing G_eff with ψ0 for ψ0² in the edge kinetics",
        ("tests/test_kinetics.py", "tests/test_cycle.py"),
    ),
    Mutation(
        "g-eff-growing-power",
        "jkr_jax/_adhesion.py",
        "        g = psi0 * psi0 / psi1\n",
        "        g = psi0 / psi1\n",
        "Eq_Effective_Adhesion_Growing with ψ0 for ψ0²",
        ("tests/test_adhesion.py",),
    ),
    Mutation(
        "creep-approximation-swap",
        "jkr_jax/_adhesion.py",
        'g = 1.0 / psi if contact == "receding" else psi',
        'g = 1.0 / psi if contact == "growing" else psi',
        "receding and growing swapped in the creep-function approximation",
        ("tests/test_adhesion.py",),
    ),
    Mutation(
        "jkr-stress-intensity",
        "jkr_jax/_contact.py",
        "return -jnp.sqrt(PI * jnp.asarray(a) * E * w / 2.0)",
        "return -jnp.sqrt(PI * jnp.asarray(a) * E * w / 4.0)",
        "a factor 2 in the JKR edge stress intensity",
        ("tests/test_contact.py",),
    ),
    Mutation(
        "flat-punch-hertz",
        "jkr_jax/_cycle/_scene.py",
        '    if control == "displacement":\n        return a * a / R - f\n',
        '    if control == "displacement":\n        return a * a / (2.0 * R) - f\n',
        "Hertz penetration a²/(2R) in the cycle's flat-punch displacement",
        ("tests/test_cycle.py",),
    ),
    Mutation(
        "dropped-mode",
        "jkr_jax/_creep.py",
        "        return self.c, jnp.log(self.tau)\n",
        "        return self.c[:-1], jnp.log(self.tau[:-1])\n",
        "a Prony series' last mode dropped",
        ("tests/test_functionals.py", "tests/test_adhesion.py"),
    ),
    Mutation(
        "kernel-series",
        "jkr_jax/_kernels.py",
        "return tuple((-1.0) ** j / math.factorial(j + 3) for j in range(_SERIES_TERMS))",
        "return tuple((-1.0) ** j / math.factorial(j + 2) for j in range(_SERIES_TERMS))",
        "the small-x series of the kernels off by one factorial",
        ("tests/test_kernels.py",),
    ),
    Mutation(
        "panel-off-by-one",
        "jkr_jax/_quadrature.py",
        "v, wv = composite(order, np.linspace(v_min, 0.0, n_panels + 1))",
        "v, wv = composite(order, np.linspace(v_min, 0.0, n_panels))",
        "one time-quadrature panel too few",
        ("tests/test_functionals.py",),
    ),
    Mutation(
        "poisson-factor",
        "jkr_jax/_rheometer/_moduli.py",
        'return {"E": 1.0 / (1.0 - nu * nu), "G": 2.0 / (1.0 - nu), "reduced": 1.0}[modulus]',
        'return {"E": 1.0 / (1.0 - nu), "G": 2.0 / (1.0 - nu), "reduced": 1.0}[modulus]',
        "reduced modulus E/(1 − ν) for E/(1 − ν²)",
        ("tests/test_rheometer.py",),
    ),
    Mutation(
        "wlf-sign",
        "jkr_jax/_rheometer/_shift.py",
        "    return -C1 * dT / (C2 + dT)\n",
        "    return -C1 * dT / (C2 - dT)\n",
        "WLF denominator C2 − (T − T_ref)",
        ("tests/test_master_curve.py",),
    ),
    Mutation(
        "wlf-start",
        "jkr_jax/_rheometer/_shift.py",
        "        C2 = intercept * C1 * -1.0\n",
        "        C2 = intercept * C1\n",
        "a sign slip in the WLF start regression (C2 = +C1 × intercept)",
        ("tests/test_master_curve.py",),
    ),
    Mutation(
        "arrhenius-kelvin",
        "jkr_jax/_rheometer/_shift.py",
        "(1 / (T + KELVIN) - 1 / (T_ref + KELVIN))\n",
        "(1 / T - 1 / T_ref)\n",
        "Arrhenius in °C instead of kelvin",
        ("tests/test_master_curve.py",),
    ),
    Mutation(
        "peel-angle",
        "jkr_jax/_reduce.py",
        "one_minus_cos = 1.0 - np.cos(np.deg2rad(theta))",
        "one_minus_cos = 1.0 - np.cos(theta)",
        "peel angle in degrees taken as radians",
        ("tests/test_reduce.py",),
    ),
    Mutation(
        "jkr-reduction",
        "jkr_jax/_reduce.py",
        "G = E_inf * d * d / (2.0 * np.pi * a)",
        "G = E_inf * d * d / (4.0 * np.pi * a)",
        "a factor 2 in the JKR reduction G = E∞* d²/(2π a)",
        ("tests/test_reduce.py",),
    ),
    Mutation(
        "unit-mpa",
        "jkr_jax/_files/_columns.py",
        '"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "GPa": 1e9,',
        '"Pa": 1.0, "kPa": 1e3, "MPa": 1e3, "GPa": 1e9,',
        "MPa read as kPa in a column's unit",
        ("tests/test_io.py", "tests/test_dma_files.py", "tests/test_prony_files.py"),
    ),
    Mutation(
        "abaqus-tau-column",
        "jkr_jax/_files/_prony.py",
        'tau = _number(fields[2], path, line_no, "tau_i")',
        'tau = _number(fields[1], path, line_no, "tau_i")',
        "an Abaqus Prony line's k_i read as tau_i",
        ("tests/test_prony_files.py",),
    ),
)


def _copy(dest, root=ROOT):
    for name in COPIED:
        src = os.path.join(root, name)
        if os.path.isdir(src):
            shutil.copytree(
                src,
                os.path.join(dest, name),
                ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"),
            )
        else:
            shutil.copy2(src, dest)


def _apply(dest, mutation):
    path = os.path.join(dest, mutation.path)
    with open(path, encoding="utf-8") as handle:
        text = handle.read()
    count = text.count(mutation.old)
    if count != 1:
        raise SystemExit(
            f"mutation {mutation.name}: the snippet occurs {count} times in {mutation.path} "
            "(expected once): update benchmarks/mutations.py"
        )
    with open(path, "w", encoding="utf-8") as handle:
        handle.write(text.replace(mutation.old, mutation.new))


def _pytest(dest, targets, workers):
    """Run the quick tier on ``targets`` in the copy; (passed, first failing test, s).

    The copies share one compilation cache (an entry is keyed by the program, so a
    mutated program never hits an unmutated one's entry).
    """
    cache = os.path.join(os.path.dirname(dest), "cache")
    env = {**os.environ, "PYTHONPATH": dest, "JKR_JAX_TEST_CACHE": cache}
    cmd = [sys.executable, "-m", "pytest", "-m", "not slow", "-x", "-q", "-p", "no:cacheprovider"]
    cmd += ["-n", str(workers) if workers > 1 else "0"]
    start = time.perf_counter()
    run = subprocess.run(cmd + list(targets), cwd=dest, env=env, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    failed = re.findall(r"^(?:FAILED|ERROR) (\S+)", run.stdout, re.MULTILINE)
    # -x under xdist ends a failing run as "interrupted" (status 2): failures were found
    if run.returncode not in (0, 1, 5) and not failed:  # 5: nothing selected
        tail = "\n".join((run.stdout + run.stderr).splitlines()[-15:])
        raise SystemExit(f"pytest could not run in {dest} (status {run.returncode}):\n{tail}")
    return not failed and run.returncode in (0, 5), (failed[0] if failed else ""), seconds


def _check_import(dest):
    """The copy, not the installed package, is what the tests import."""
    env = {**os.environ, "PYTHONPATH": dest}
    out = subprocess.run(
        [sys.executable, "-c", "import jkr_jax; print(jkr_jax.__file__)"],
        cwd=dest, env=env, capture_output=True, text=True, check=True,
    ).stdout.strip()  # fmt: skip
    if not out.startswith(dest):
        raise SystemExit(f"the copy's tests import {out}, not the copy in {dest}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", help="comma-separated mutation names")
    parser.add_argument("--out", default=os.path.join(ROOT, "benchmarks", "results"))
    parser.add_argument("--workers", type=int, default=2, help="xdist workers, whole tier")
    parser.add_argument(
        "--repo", default=ROOT, help="the checkout to copy (e.g. a worktree of an older commit)"
    )
    parser.add_argument(
        "--guards-only", action="store_true", help="do not fall back to the whole quick tier"
    )
    args = parser.parse_args(argv)
    chosen = MUTATIONS
    if args.only:
        names = args.only.split(",")
        unknown = set(names) - {m.name for m in MUTATIONS}
        if unknown:
            parser.error(f"unknown mutation(s) {sorted(unknown)}")
        chosen = tuple(m for m in MUTATIONS if m.name in names)
    rows = []
    with tempfile.TemporaryDirectory(prefix="jkr-mutations-") as base:
        clean = os.path.join(base, "clean")
        _copy(clean, args.repo)
        _check_import(clean)
        guards = sorted({g for m in chosen for g in m.guards})
        ok, failed, seconds = _pytest(clean, guards, args.workers)
        if not ok:
            raise SystemExit(f"the unmutated copy fails its guards ({failed}): fix main first")
        print(f"baseline: the guards pass on the unmutated copy ({seconds:.0f} s)", flush=True)
        for mutation in chosen:
            dest = os.path.join(base, mutation.name)
            _copy(dest, args.repo)
            _apply(dest, mutation)
            workers = min(len(mutation.guards), args.workers)  # xdist splits by file
            survived, failed, seconds = _pytest(dest, mutation.guards, workers)
            tier = "guards"
            if survived and not args.guards_only:
                survived, failed, more = _pytest(dest, ["tests"], args.workers)
                seconds, tier = seconds + more, "quick tier"
            rows.append(
                {
                    "section": "mutations",
                    "name": mutation.name,
                    "file": mutation.path,
                    "bug": mutation.bug,
                    "killed": not survived,
                    "killed_by": failed,
                    "run": tier,
                    "seconds": seconds,
                }
            )
            verdict = f"killed by {failed}" if not survived else "SURVIVED"
            print(f"{mutation.name}: {verdict} ({tier}, {seconds:.0f} s)", flush=True)
            shutil.rmtree(dest, ignore_errors=True)
    write_results(
        rows, args.out, machine_description(), "mutations", "Mutations against the quick tier"
    )
    survivors = [r["name"] for r in rows if not r["killed"]]
    if survivors:
        print(f"{len(survivors)} mutation(s) survived: {', '.join(survivors)}")
        return 1
    print(f"all {len(rows)} mutations killed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
