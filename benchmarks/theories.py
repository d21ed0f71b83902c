"""Crack-tip theories side by side: cost per velocity and the singular-weight quadrature.

    python benchmarks/theories.py            # full (~3 min)
    python benchmarks/theories.py --quick    # small sizes (smoke test)

Sections:

* ``cost``: G_eff/w of 1e5 velocities (``--quick``: 1e3) for a three-element solid and a
  16-mode Prony series, receding and growing, under the double-Hertz zone (the
  default), the Dugdale zone, Persson–Brener (receding) and the creep-function
  approximation: first call (compilation) and microseconds per velocity after it
  (median of repeats), and the ratio to the double-Hertz time in the same run.
* ``quadrature``: the Dugdale functionals of a law without modes through
  `TimeQuadrature` (log panels, then ``s = √(1−u)`` where the weight is singular)
  against the exact per-mode kernels of the same three-element law: largest relative
  error over ``t/T`` in ``[1e-8, 1e8]`` and nodes per functional, for several orders.

Writes ``theories.csv`` and ``theories.md`` to ``--out`` (default benchmarks/results).
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import machine_description, parse_arguments, print_row, timed, write_results  # noqa: E402

RESULTS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results")


def _models():
    import jax.numpy as jnp

    import jkr_jax as jj

    tau = jnp.logspace(-6, 6, 16)
    c = jnp.full(16, 0.99 / 16)
    return {"ThreeElement": jj.ThreeElement(0.01, 1.0), "Prony16": jj.Prony(c, tau)}


def _cases():
    import jkr_jax as jj

    eps = 0.01
    return {
        ("double-hertz", "receding"): lambda m, V: jj.g_eff(m, V, eps_inf=eps),
        ("dugdale", "receding"): lambda m, V: jj.g_eff(m, V, eps_inf=eps, zone="dugdale"),
        ("persson-brener", "receding"): lambda m, V: jj.persson_brener(m, V, a0=6.283 * eps),
        ("creep p=1/3", "receding"): lambda m, V: jj.g_eff_creep_approximation(m, V, eps_inf=eps),
        ("double-hertz", "growing"): lambda m, V: jj.g_eff(m, V, eps_inf=eps, contact="growing"),
        ("dugdale", "growing"): lambda m, V: jj.g_eff(
            m, V, eps_inf=eps, contact="growing", zone="dugdale"
        ),
    }


def cost(n, repeats):
    import jax.numpy as jnp

    V = jnp.logspace(-6, 6, n)
    rows = []
    for name, model in _models().items():
        base = {}
        for (theory, contact), fn in _cases().items():
            first, later = timed(fn, model, V, repeats=repeats)
            if theory == "double-hertz":
                base[contact] = later
            row = {
                "section": "cost",
                "model": name,
                "theory": theory,
                "contact": contact,
                "velocities": n,
                "first_s": first,
                "per_velocity_us": 1e6 * later / n,
                "vs_double_hertz": later / base[contact],
            }
            print_row(row)
            rows.append(row)
    return rows


def quadrature(orders):
    import jax.numpy as jnp

    import jkr_jax as jj
    from jkr_jax._functionals import normalised_functional

    k, T = 0.01, 1.0
    exact = jj.ThreeElement(k, T)
    law = jj.CreepFunction(lambda t, p: 1.0 - (1.0 - p) * jnp.exp(-t / T), jnp.asarray(k))
    log_t = jnp.log(jnp.logspace(-8, 8, 161))
    rows = []
    for order in orders:
        rule = jj.TimeQuadrature(order=order)
        for kind in ("coupling", "opening", "closing"):
            want = normalised_functional(exact, log_t, kind, zone=jj.Dugdale())
            got = normalised_functional(law, log_t, kind, rule, zone=jj.Dugdale())
            nodes = rule.rule(kind, jj.Dugdale())[0].size
            row = {
                "section": "quadrature",
                "order": order,
                "kind": kind,
                "nodes": nodes,
                "max_rel_err": float(jnp.max(jnp.abs(got / want - 1))),
            }
            print_row(row)
            rows.append(row)
    return rows


def main(argv=None):
    args = parse_arguments(__doc__, argv, RESULTS)
    n, repeats = (1_000, 2) if args.quick else (100_000, 3)
    rows = cost(n, repeats)
    rows += quadrature((6, 8) if args.quick else (4, 6, 8, 12, 16))
    write_results(rows, args.out, machine_description(), "theories", "Crack-tip theories")
    return rows


if __name__ == "__main__":
    main()
