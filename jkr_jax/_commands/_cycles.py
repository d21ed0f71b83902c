"""``jkr-jax fit --cycle``: w and the spectrum straight from raw JKR records
(`fit_cycles`), the records `reduce jkr` reads."""

from __future__ import annotations

import os

from .._inverse._host import MODES_PER_DECADE
from ._shared import (
    UserError,
    at_line,
    output_set,
    output_stem,
    printed_notes,
    setup_jax,
    stage_progress,
    write_creep_csv,
)

# the columns of a raw JKR record: time and at least one of radius and force; the
# penetration (displacement control) or the force (load control) gives the history
# when --times/--values do not
RAW_COLUMNS = ("time", "radius", "force", "penetration")


def cycle_outputs(stem: str, json_path: str) -> dict:
    return {
        "json": json_path,
        "cycles_csv": stem + "_cycles.csv",
        "creep_csv": stem + "_creep.csv",
        "cycles_png": stem + "_cycles.png",
        "creep_png": stem + "_creep.png",
        "spectrum_png": stem + "_spectrum.png",
    }


def read_cycle(path: str, args):
    """A `CycleData` from a raw record: its columns, its history (``--times/--values``,
    else the recorded penetration or, under load control, force)."""
    import numpy as np

    import jkr_jax as jj
    from jkr_jax import io

    table = io.read_table(path, RAW_COLUMNS, optional={"radius", "force", "penetration"})
    force, radius = table["force"], table["radius"]
    if force is None and radius is None:
        raise UserError(f"{path}: a raw JKR record needs a 'force' or a 'radius' column (or both)")
    if args.times is not None:
        if args.values is None or len(args.values) != len(args.times):
            raise UserError(
                f"--times has {len(args.times)} values but --values has "
                f"{0 if args.values is None else len(args.values)}"
            )
        times, values = np.asarray(args.times), np.asarray(args.values)
        source = "--times/--values"
    else:
        imposed = "penetration" if args.control == "displacement" else "force"
        column = table[imposed]
        if column is None:
            raise UserError(
                f"{path}: no '{imposed}' column to take the imposed history from: add one "
                "or give --times and --values"
            )
        times, values = jj.history_from_record(
            table["time"], column, from_contact=args.control == "displacement"
        )
        source = f"its {imposed} column ({times.size} knots)"
        if args.control == "load":
            force = None  # imposed, not a response to fit
            if radius is None:
                raise UserError(f"{path}: under load control the fit needs a 'radius' column")
    try:
        data = jj.CycleData(
            table["time"], force, radius, times=times, values=values, control=args.control
        )
    except ValueError as error:
        raise UserError(at_line(path, error, table["_lines"])) from None
    return data, source


def cycle_fit_command(args) -> int:
    import numpy as np

    import jkr_jax as jj
    from jkr_jax import io

    for flag, given in (("a G(V) file", args.data), ("--rheology", args.rheology),
                        ("--shift", args.shift), ("--sigma0", args.sigma0)):  # fmt: skip
        if given is not None:
            raise UserError(f"--cycle fits raw records: drop {flag} (or fit it without --cycle)")
    missing = [f for f, v in (("--R", args.R), ("--E-inf", args.E_inf), ("--eps-inf", args.eps_inf))
               if v is None]  # fmt: skip
    if missing:
        raise UserError(f"fit --cycle needs {', '.join(missing)} (held fixed in the fit)")
    stem = output_stem(args.out, ".json", "fit.json")
    outputs = cycle_outputs(stem, args.out if args.out.endswith(".json") else stem + ".json")
    files = output_set(outputs.values(), args.force)
    cycles, names = [], []
    for path in args.cycles:
        data, source = read_cycle(path, args)
        cycles.append(data)
        names.append(os.path.basename(path))
        print(f"{path}: {data!r}; history from {source}")
    try:
        lam = args.lam if args.lam == "auto" else float(args.lam)
    except ValueError:
        raise UserError(f"--lam with --cycle is auto or a number, got {args.lam}") from None
    from jkr_jax._cyclefit import CYCLE_MODES_PER_DECADE

    # fit's grid default (4 per decade) is the G(V) fit's; the cycles' own is coarser
    given = args.modes_per_decade != MODES_PER_DECADE
    modes = args.modes_per_decade if given else CYCLE_MODES_PER_DECADE
    setup_jax()
    zone = args.zone or "double-hertz"
    stages = ["fit: start, lambda scan (simulated cycles)", "fit: files and plots"]
    with files, stage_progress(args, stages) as next_stage, printed_notes():
        try:
            fit = jj.fit_cycles(
                cycles, R=args.R, eps_inf=args.eps_inf, E_inf=args.E_inf, zone=zone,
                lam=lam, modes_per_decade=modes,
            )  # fmt: skip
        except ValueError as error:
            raise UserError(str(error)) from None
        next_stage()
        t = np.geomspace(float(fit.tau[0]), float(fit.tau[-1]), 61)
        settings = {"cycles": list(args.cycles), "R": args.R, "eps_inf": args.eps_inf,
                    "E_inf": args.E_inf, "zone": zone, "lam": args.lam,
                    "modes_per_decade": modes}  # fmt: skip
        saved = io.cycle_fit_to_dict(fit, t=t, settings=settings)
        import json

        io.write_atomically(outputs["json"], json.dumps(saved, indent=2) + "\n", force=args.force)
        _write_cycle_files(args, fit, cycles, names, saved, outputs)
    print(_cycle_summary(fit, names))
    print("\nwrote " + ", ".join(outputs.values()))
    return 0


def _write_cycle_files(args, fit, cycles, names, saved, outputs):
    import numpy as np

    from jkr_jax import io, plot

    table = {"cycle": [], "time": [], "force": [], "force_fit": [], "radius": [], "radius_fit": []}
    for name, data, result in zip(names, cycles, fit.cycles):
        table["cycle"] += [name] * data.time.size
        table["time"].append(data.time)
        for column in ("force", "radius"):
            measured = getattr(data, column)
            missing = np.full(data.time.size, np.nan)
            table[column].append(missing if measured is None else measured)
            fitted = np.interp(data.time, result.time, getattr(result, column))
            table[column + "_fit"].append(fitted)
    columns = {k: (v if k == "cycle" else np.concatenate(v)) for k, v in table.items()}
    io.write_table(outputs["cycles_csv"], columns,
                   comments=["time s, force N, radius m; *_fit: the fitted cycle at the samples"],
                   force=args.force)  # fmt: skip
    psi = saved["psi"]
    write_creep_csv(outputs["creep_csv"], psi, args.force)
    plot.cycle_fit(fit, cycles, names=names, path=outputs["cycles_png"], force=args.force)
    window = (min(float(c.time[1] - c.time[0]) for c in cycles), max(c.duration for c in cycles))
    plot.creep_band(np.asarray(psi["t"]), np.asarray(psi["value"]), np.asarray(psi["lower"]),
                    np.asarray(psi["upper"]), window=window, path=outputs["creep_png"],
                    force=args.force)  # fmt: skip
    plot.spectrum(fit.tau, np.asarray(saved["c"]), np.asarray(saved["c_sd"]),
                  path=outputs["spectrum_png"], force=args.force)  # fmt: skip


def _cycle_summary(fit, names) -> str:
    lines = [
        "",
        f"w = {fit.w:.5g} ± {fit.w_sd:.2g} J/m²   k = {fit.k:.4g} ± {fit.k_sd:.2g}",
        f"{fit.n_points} samples of {len(names)} cycle(s); chi2 = {fit.chi2:.5g}, reduced "
        f"{fit.reduced_chi2:.3g}; lambda = {fit.lam:g}",
        f"Levenberg-Marquardt: {fit.iterations} steps, "
        + ("converged" if fit.converged else "NOT converged")
        + f" (Newton decrement {fit.decrement:.3g})"
        + f"; event sequence changed {fit.sequence_changes} time(s)",
    ]
    for name, sigma in zip(names, fit.sigma):
        noise = ", ".join(f"sigma_{k} {v:.3g}" for k, v in sigma.items())
        lines.append(f"  {name}: {noise}")
    return "\n".join(lines)
