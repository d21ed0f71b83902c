"""The rheometer commands of ``jkr-jax``: ``rheology`` (a spectrum from DMA data) and
``master`` (time–temperature superposition).  ``fit --rheology`` lives with ``fit``."""

from __future__ import annotations

import os

from ._commands import UserError, _notes, _outputs, _setup_jax, _stages, _table

CARD_FORMATS = {".inp": "abaqus", ".mac": "ansys", ".ans": "ansys", ".csv": "csv"}


def _stem(out, suffix, example):
    stem = out[: -len(suffix)] if out.lower().endswith(suffix) else out
    if out.endswith(("/", os.sep)) or os.path.isdir(out) or not os.path.basename(stem):
        raise UserError(f"--out {out} is a folder or has no file name; give e.g. {example}")
    return stem


def read_dma_for(path, modulus):
    """DMA data of a command: one temperature (or none), the kind of modulus settled."""
    from jkr_jax import io

    table = io.read_dma(path, modulus=modulus)
    T = table["temperature"]
    if T is not None and len(set(T.tolist())) > 1:
        raise UserError(
            f"{path} holds sweeps at {len(set(T.tolist()))} temperatures: shift them onto "
            "one master curve first (jkr-jax master DATA --T-ref T --out MASTER.csv)"
        )
    return table


def rheology_command(args) -> int:
    import jkr_jax as jj
    from jkr_jax import io, plot

    stem = _stem(args.out, ".json", "R.json")
    outputs = {"json": stem + ".json", "png": stem + ".png"}
    if args.card is not None:
        kind = CARD_FORMATS.get(os.path.splitext(args.card)[1].lower())
        if kind is None:
            raise UserError(
                f"--card {args.card}: name it .inp (Abaqus), .mac (ANSYS) or .csv (table)"
            )
        outputs["card"] = args.card
    files = _outputs(outputs.values(), args.force)
    table = read_dma_for(args.data, args.modulus)
    _setup_jax()
    poisson = 0.5 if args.poisson is None else args.poisson
    stages = ["rheology: lambda scan, L-BFGS, Laplace covariance", "rheology: files and plots"]
    in_summary = set()
    with files, _stages(args, stages) as next_stage, _notes(in_summary):
        result = jj.fit_rheology(
            table["omega"],
            table["storage"],
            table["loss"],
            modulus=table["modulus"],
            poisson=poisson,
            sigma_storage=table["sigma_storage"],
            sigma_loss=table["sigma_loss"],
            lam=args.lam,
            modes_per_decade=args.modes_per_decade,
        )
        in_summary.update(result.warnings)
        next_stage()
        settings = {"data": args.data, "lam": args.lam, "modes_per_decade": args.modes_per_decade}
        io.save_rheology(result, outputs["json"], force=args.force, settings=settings)
        plot.rheology(
            result, table["omega"], table["storage"], table["loss"], path=outputs["png"],
            force=args.force,
        )  # fmt: skip
        if args.card is not None:
            io.write_prony(result.relaxation, args.card, format=kind, force=args.force)
    print(_rheology_summary(result))
    print("\nwrote " + ", ".join(outputs.values()))
    return 0


def _rheology_summary(result) -> str:
    import numpy as np

    m = result.modulus
    lines = [
        f"{m}_inf   = {result.E_inf:.5g} ± {result.E_inf_sd:.2g} Pa (relaxed; {m} modulus, "
        f"poisson {result.poisson})",
        f"{m}_0     = {result.E_0:.5g} Pa (instantaneous)",
        f"k       = {result.k:.4g} ± {result.k_sd:.2g}",
        f"E_inf*  = {float(result.model.E_inf):.5g} Pa (reduced, for the contact theory)",
        f"chi2/N  = {result.chi2:.4g}/{result.residuals.size} (reduced "
        f"{result.reduced_chi2:.3g}, {result.dof:.1f} effective parameters)",
        f"lambda  = {result.lam:.3g} ({result.lam_rule}); converged: {result.converged}",
        "noise   = "
        + (
            "sigma as given"
            if result.relative_noise is None
            else f"{100 * result.relative_noise:.3g} % of the moduli (estimated)"
        ),
        f"omega   = {result.frequency_window[0]:.3g} .. {result.frequency_window[1]:.3g} rad/s",
        "identified: "
        + ", ".join(f"{p} {'yes' if ok else 'NO'}" for p, ok in result.identified.items()),
    ]
    relax = result.relaxation
    E, rho = np.asarray(relax.E), np.asarray(relax.rho)
    big = E >= 0.01 * E.max()
    rows = [(f"{r:.3g}", f"{e:.4g}") for r, e in zip(rho[big], E[big])]
    lines += ["", f"relaxation spectrum ({E.size} modes; those >= 1 % of the largest):"]
    lines.append(_table(rows, ["rho (s)", f"{m}_i (Pa)"]))
    for note in result.warnings:
        lines.append(f"note: {note}")
    return "\n".join(lines)


def master_command(args) -> int:
    import numpy as np

    import jkr_jax as jj
    from jkr_jax import io, plot

    stem = _stem(args.out, ".csv", "MASTER.csv")
    outputs = {"csv": stem + ".csv", "shift": stem + "_shift.csv", "png": stem + ".png"}
    files = _outputs(outputs.values(), args.force)
    table = io.read_dma(args.data, modulus=args.modulus)
    if table["temperature"] is None:
        raise UserError(f"{args.data}: no temperature column (T or temperature, °C)")
    _setup_jax()
    poisson = 0.5 if args.poisson is None else args.poisson
    stages = ["master: pairwise shifts, spectrum, joint refinement", "master: files and plots"]
    with files, _stages(args, stages) as next_stage, _notes():
        curve = jj.fit_master_curve(
            table["temperature"],
            table["omega"],
            table["storage"],
            table["loss"],
            T_ref=args.T_ref,
            shift=args.shift,
            modulus=table["modulus"],
            poisson=poisson,
        )
        next_stage()
        order = np.argsort(curve.omega_reduced)
        m = table["modulus"]
        law = _law(curve)
        io.write_table(
            outputs["csv"],
            {
                "omega": curve.omega_reduced[order],
                f"{m}_stor": curve.storage[order],
                f"{m}_loss": curve.loss[order],
                "T_measured": curve.temperature[order],
                "omega_measured": curve.omega[order],
            },
            comments=[
                f"master curve at T_ref = {curve.T_ref:g} C of {args.data}: {law}",
                f"omega = reduced frequency omega a_T (rad/s); {m}_stor, {m}_loss Pa; "
                "T_measured C; omega_measured rad/s",
            ],
            force=args.force,
        )
        io.write_table(
            outputs["shift"],
            {"T": curve.temperatures, "log_aT": curve.log_aT, "log_aT_sd": curve.log_aT_sd},
            comments=[f"shift factors log10 a_T at T_ref = {curve.T_ref:g} C: {law}"],
            force=args.force,
        )
        plot.master_curve(curve, path=outputs["png"], force=args.force)
    rows = [
        (f"{T:g}", f"{a:.4f}", f"{s:.2g}")
        for T, a, s in zip(curve.temperatures, curve.log_aT, curve.log_aT_sd)
    ]
    print(f"shift ({curve.shift}) at T_ref = {curve.T_ref:g} C: {law}")
    print(_table(rows, ["T (C)", "log10 a_T", "sd"]))
    print(f"master curve spectrum: {curve.rheology!r}")
    print(f"converged: {curve.converged}")
    print("\nwrote " + ", ".join(outputs.values()))
    return 0


def _law(curve) -> str:
    if curve.shift == "wlf":
        return (
            f"WLF C1 = {curve.C1:.4g} ± {curve.C1_sd:.2g}, "
            f"C2 = {curve.C2:.4g} ± {curve.C2_sd:.2g} C"
        )
    if curve.shift == "arrhenius":
        Ea, sd = curve.activation_energy, curve.activation_energy_sd
        return f"Arrhenius E_a = {Ea:.4g} ± {sd:.2g} J/mol"
    return "free shift factors"


def parse_shift(text):
    """``--shift``: ``wlf:C1,C2,T_ref``, ``arrhenius:E_a,T_ref`` or a ``*_shift.csv`` of
    ``jkr-jax master`` (its log10 a_T interpolated in T, no extrapolation)."""
    import numpy as np

    from jkr_jax import io

    law, _, numbers = text.partition(":")
    if law.lower() in ("wlf", "arrhenius") and numbers:
        try:
            values = [float(x) for x in numbers.split(",")]
        except ValueError:
            raise UserError(f"--shift {text}: the constants must be numbers") from None
        need = 3 if law.lower() == "wlf" else 2
        if len(values) != need:
            form = "wlf:C1,C2,T_ref" if need == 3 else "arrhenius:E_a,T_ref"
            raise UserError(f"--shift {text}: give {form}")
        return (law.lower(), *values)
    table = io.read_table(text, ["T", "log_aT"])
    T, log_a = table["T"], table["log_aT"]
    order = np.argsort(T)
    T, log_a = T[order], log_a[order]

    def log_shift(t):
        t = np.asarray(t, np.float64)
        if np.any((t < T[0]) | (t > T[-1])):
            bad = float(t[(t < T[0]) | (t > T[-1])].flat[0])
            raise UserError(
                f"temperature {bad:g} C lies outside the shift table {text} "
                f"({T[0]:g} .. {T[-1]:g} C)"
            )
        return np.interp(t, T, log_a)

    return log_shift
