"""``jkr-jax compare``: one material's G_eff(V) under each crack-tip theory."""

from __future__ import annotations

import math
import os

from ._commands import UserError, _model_from_args, _outputs, _setup_jax, _table


def compare_table(model, V, *, eps_inf, a0):
    """``{column: values}``: G_eff/w of both contacts under every theory that applies.

    Persson–Brener is receding only and needs exponential modes (its column is left
    out otherwise); the creep-function approximation uses the dwell time of the same
    length (`jkr_jax.g_eff_creep_approximation`).
    """
    import numpy as np

    import jkr_jax as jj

    table = {"velocity": np.asarray(V, np.float64)}
    for contact in ("receding", "growing"):
        for zone in ("double-hertz", "dugdale"):
            g = jj.g_eff(model, V, eps_inf=eps_inf, contact=contact, zone=zone)
            table[f"{contact}_{zone.replace('-', '_')}"] = np.asarray(g)
        if contact == "receding" and isinstance(model, jj.AbstractExponentialCreep):
            table["receding_persson_brener"] = np.asarray(jj.persson_brener(model, V, a0=a0))
        for p, name in ((1 / 3, "creep_p1_3"), (1 / 4, "creep_p1_4")):
            g = jj.g_eff_creep_approximation(model, V, eps_inf=eps_inf, contact=contact, p=p)
            table[f"{contact}_{name}"] = np.asarray(g)
    return table


def compare(args) -> int:
    _setup_jax()
    import numpy as np

    from jkr_jax import io, plot

    if not args.vmin < args.vmax:
        raise UserError(f"--vmin ({args.vmin}) must be below --vmax ({args.vmax})")
    stem = os.path.join(args.out, "compare")
    csv, png = stem + ".csv", stem + ".png"
    files = _outputs([csv, png], args.force, folder=args.out)
    model, fitted = _model_from_args(args)
    eps_inf = args.eps_inf or fitted.get("eps_inf") or float(model.k)  # default eps0 = 1
    a0 = args.a0 if args.a0 is not None else 2.0 * math.pi * eps_inf
    V = np.logspace(math.log10(args.vmin), math.log10(args.vmax), args.points)
    table = compare_table(model, V, eps_inf=eps_inf, a0=a0)
    if "receding_persson_brener" not in table:
        print(f"note: Persson-Brener needs exponential modes; {type(model).__name__} has none")
    shown = [name for name in table if name == "velocity" or name.startswith("receding")]
    step = max(1, V.size // 20)
    rows = [[f"{table[n][i]:.5g}" for n in shown] for i in range(0, V.size, step)]
    print(
        f"{type(model).__name__}: receding G_eff/w under each theory, eps_inf = {eps_inf:.4g}, "
        f"Persson-Brener a0 = {a0:.4g} (2 pi eps_inf unless --a0)"
    )
    print(_table(rows, [n.removeprefix("receding_") for n in shown]))
    comments = [
        "velocity m/s (V T/eps0 with the default three-element model); columns G_eff/w by "
        "contact and theory: double_hertz, dugdale (cohesive zones), persson_brener "
        "(receding), creep_p1_3 / creep_p1_4 (creep-function approximation)",
        f"model: {io.model_to_dict(model)}; eps_inf = {eps_inf!r}; a0 = {a0!r}",
    ]
    with files:
        io.write_table(csv, table, comments=comments, force=args.force)
        plot.theories(table, path=png, force=args.force)
    print(f"\nwrote {csv}, {png}")
    return 0
