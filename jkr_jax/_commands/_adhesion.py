"""The adhesion commands of ``jkr-jax``: ``demo``, ``sweep``, ``fit``, ``reduce``,
``simulate`` and ``figures``; each takes the parsed arguments.

Heavy imports (jax, the library, matplotlib) happen inside the commands, so
``jkr-jax --help`` is instant.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
from types import SimpleNamespace

from .._inverse._host import MODES_PER_DECADE
from .._runtime._checks import show
from ._cycles import cycle_fit_command
from ._shared import (
    DEMO_DATA,
    UserError,
    adhesion_unit_arguments,
    adhesion_w,
    at_line,
    fit_knobs,
    history_arguments,
    length_label,
    model_arguments,
    model_from_args,
    output_set,
    parse_fraction,
    parse_points,
    parse_positive_float,
    parse_shift,
    parse_steps,
    peel_force_per_width,
    printed_notes,
    progress_bar,
    read_dma_for,
    require_length,
    rheometer_arguments,
    setup_jax,
    stage_progress,
    text_table,
    write_creep_csv,
    zone_argument,
)

# ---------------------------------------------------------------------- helpers


# ---------------------------------------------------------------------- fitting
def _fit_outputs(stem):
    return {
        "json": stem + ".json",
        "adhesion_csv": stem + "_adhesion.csv",
        "creep_csv": stem + "_creep.csv",
        "adhesion_png": stem + "_adhesion.png",
        "creep_png": stem + "_creep.png",
        "spectrum_png": stem + "_spectrum.png",
    }


def _run_fit(args, data, *, eps_inf, sigma0, E_inf, outputs, truth=None):
    """Fit, print the summary, write JSON, CSV and PNG; return the FitResult."""
    import numpy as np

    import jkr_jax as jj
    from jkr_jax import io, plot

    V, G, contact, sigma = data["velocity"], data["G"], data["contact"], data["sigma"]
    zone = getattr(args, "zone", None) or "double-hertz"
    kwargs = {"eps_inf": eps_inf, "sigma0": sigma0, "E_inf": E_inf, "sigma": sigma, "zone": zone}
    shift = getattr(args, "shift", None)
    if (shift is None) != (data.get("temperature") is None):
        raise UserError(
            f"{args.data} has a temperature column: give --shift to reduce it to one T_ref"
            if shift is None
            else f"--shift needs a temperature column (C) in {args.data}"
        )
    if shift is not None:
        kwargs |= {"temperature": data["temperature"], "shift": parse_shift(shift)}
    if getattr(args, "rheology", None) is not None:  # joint fit with rheometer data
        dma = read_dma_for(args.rheology, args)
        if (dma["sigma_storage"] is None) != (sigma is None):
            raise UserError(
                f"give uncertainties in both files or in neither: {args.data} "
                f"{'has' if sigma is not None else 'has no'} sigma column, {args.rheology} "
                f"{'has' if dma['sigma_storage'] is not None else 'has no'} sigma_storage/"
                "sigma_loss columns"
            )
        kwargs["rheology"] = jj.RheologyData(
            dma["omega"],
            dma["storage"],
            dma["loss"],
            sigma=None if sigma is None else (dma["sigma_storage"], dma["sigma_loss"]),
            weight=args.rheology_weight,
            modulus=dma["modulus"],
            poisson=0.5 if args.poisson is None else args.poisson,
        )
    stages = ["fit: lambda scan, L-BFGS, Laplace covariance", "fit: bands", "fit: files and plots"]
    sampled = getattr(args, "uncertainty", "laplace") == "sample"
    if sampled:
        stages[0] += ", NUTS posterior draws"
    in_summary = set()
    from jkr_jax import _fit

    if V.size > _fit.BIN_ABOVE:  # say what the fit does with them
        print(
            f"note: {V.size} points, fitted through weighted bin means "
            f"({_fit.BINS_PER_DECADE:g} per decade of V per contact); residuals and chi2 "
            "are per point",
            file=sys.stderr,
        )
    with stage_progress(args, stages) as next_stage, printed_notes(in_summary):
        result = jj.fit(
            V,
            G,
            contact,
            lam=args.lam,
            uncertainty=jj.Sampling(seed=args.seed) if sampled else "laplace",
            **kwargs,
            grid=jj.SpectrumGrid(modes_per_decade=args.modes_per_decade),
        )
        in_summary.update(result.warnings)
        next_stage()
        t = np.geomspace(result.dwell_window[0] / 100, result.dwell_window[1] * 100, 61)
        settings = {
            "data": args.data,
            "eps_inf": eps_inf,
            "sigma0": sigma0,
            "E_inf": E_inf,
            "lam": args.lam,
            "modes_per_decade": args.modes_per_decade,
            "zone": zone,
            "uncertainty": "sample" if sampled else "laplace",
        }
        if sampled:
            settings["seed"] = args.seed
        saved = io.save_fit(result, outputs["json"], force=args.force, t=t, settings=settings)
        grid = np.geomspace(V.min() / 3, V.max() * 3, plot.CURVE_POINTS)
        curves = {"velocity": grid}
        for kind in ("receding", "growing"):
            band = result.g_eff(grid, kind)
            curves |= {
                f"G_{kind}": band.value,
                f"G_{kind}_lower": band.lower,
                f"G_{kind}_upper": band.upper,
            }
        next_stage()
        _write_fit_files(args, result, saved, curves, data, outputs, truth)
    print(_summary(result, saved, truth))
    return result


def _write_fit_files(args, result, saved, curves, data, outputs, truth):
    import numpy as np

    from jkr_jax import io, plot

    V, G, contact, sigma = data["velocity"], data["G"], data["contact"], data["sigma"]
    units = "velocity m/s, G J/m^2; lower/upper: 95 % credible band"
    io.write_table(outputs["adhesion_csv"], curves, comments=[units], force=args.force)
    psi = saved["psi"]
    write_creep_csv(outputs["creep_csv"], psi, args.force)
    plot.fit_adhesion(
        result, V, G, contact, sigma, curves=curves, path=outputs["adhesion_png"], force=args.force
    )
    truth_psi = None if truth is None else truth.psi(psi["t"])
    plot.creep_band(
        np.asarray(psi["t"]),
        np.asarray(psi["value"]),
        np.asarray(psi["lower"]),
        np.asarray(psi["upper"]),
        truth=truth_psi,
        window=result.dwell_window,
        path=outputs["creep_png"],
        force=args.force,
    )
    plot.spectrum(
        result.tau,
        np.asarray(saved["c"]),
        np.asarray(saved["c_sd"]),
        path=outputs["spectrum_png"],
        force=args.force,
    )


def _summary(result, saved, truth):
    import numpy as np

    w_true = k_true = ""
    if truth is not None:
        w_true, k_true = f"  (true {truth.w:g})", f"  (true {truth.k:.4g})"
    lines = [
        f"w       = {result.w:.5g} ± {result.w_sd:.2g} J/m²{w_true}",
        f"k       = {result.k:.4g} ± {result.k_sd:.2g}{k_true}",
        f"eps_inf = {result.eps_inf:.4g} m",
        f"t_1/2   = {result.creep_time(0.5):.4g} s (psi halfway from k to 1)",
        f"chi2/N  = {result.chi2:.4g}/{result.residuals.size} "
        f"(reduced {result.reduced_chi2:.3g}, {result.dof:.1f} effective parameters)",
        f"lambda  = {result.lam:.3g} ({result.lam_rule}); converged: {result.converged}",
        "noise   = "
        + (
            "sigma as given"
            if result.relative_noise is None
            else f"{100 * result.relative_noise:.3g} % of G (estimated: no sigma column)"
        ),
        f"dwell times probed: {result.dwell_window[0]:.3g} .. {result.dwell_window[1]:.3g} s",
    ]
    if result.rheology_residuals is not None:
        r = result.rheology_residuals
        lines += [
            f"E_inf*  = {result.E_inf:.5g} Pa (reduced; fitted with the rheometer data)",
            f"rheometer chi2/N = {float((r**2).sum()):.4g}/{r.size} (storage and loss moduli)",
        ]
    lines += [
        "identified: "
        + ", ".join(f"{p} {'yes' if ok else 'NO'}" for p, ok in result.identified.items()),
    ]
    if result.samples is not None:
        post = result.samples
        chains, draws = post.w.shape
        lines.append(
            f"posterior: NUTS, {chains} chains x {draws} draws at lambda "
            + ", ".join(f"{x:.3g}" for x in post.lam_nodes)
            + f" ({post.seconds:.0f} s); "
            "R-hat / effective draws: "
            + ", ".join(f"{n} {post.rhat_of[n]:.3g} / {post.ess_of[n]:.0f}" for n in post.rhat_of)
            + f"; {post.divergences} divergences; bands and sd from the draws"
        )
    c, c_sd, tau = np.asarray(saved["c"]), np.asarray(saved["c_sd"]), result.tau
    big = c >= 0.01 * c.max()
    rows = [
        (f"{t:.3g}", f"{ci:.4f}", f"{si:.4f}") for t, ci, si in zip(tau[big], c[big], c_sd[big])
    ]
    lines += ["", f"spectrum ({c.size} modes; those with c >= 1 % of the largest):"]
    lines.append(text_table(rows, ["tau (s)", "c", "sd"]))
    psi = saved["psi"]
    t = np.asarray(psi["t"])
    inside = np.flatnonzero((t >= result.dwell_window[0]) & (t <= result.dwell_window[1]))
    pick = inside[:: max(1, inside.size // 6)]
    header = ["t (s)", "psi", "95 % band"] + (["true"] if truth is not None else [])
    true_psi = None if truth is None else truth.psi(t)
    rows = []
    for i in pick:
        row = [
            f"{t[i]:.3g}",
            f"{psi['value'][i]:.4f}",
            f"[{psi['lower'][i]:.4f}, {psi['upper'][i]:.4f}]",
        ]
        if truth is not None:
            row.append(f"{true_psi[i]:.4f}")
        rows.append(row)
    lines += ["", "creep function psi(t) = phi(t)/phi(inf) over the probed dwell times:"]
    lines.append(text_table(rows, header))
    for note in result.warnings:
        lines.append(f"note: {note}")
    return "\n".join(lines)


def demo(args) -> int:
    jax = setup_jax()
    import numpy as np

    import jkr_jax as jj
    from jkr_jax import data, io

    outputs = _fit_outputs(os.path.join(args.out, "fit"))
    files = output_set(outputs.values(), args.force, folder=args.out)
    source = data.path(DEMO_DATA)
    args.data = str(source)
    print(f"jkr-jax demo: fitting the bundled dataset {DEMO_DATA}")
    print(f"  ({data.DATASETS[DEMO_DATA]}; eps_inf = 1e-6 m, E_inf = 1e6 Pa)\n")
    c, tau = np.asarray(data.TRUTH["c"]), np.asarray(data.TRUTH["tau"])
    # the material made inside one compiled call (its parameters traced): built eagerly,
    # its checks and ψ would each compile a dozen one-operation programs first
    truth_psi = jax.jit(lambda c, tau, t: jj.Prony(c=c, tau=tau).normalised(t))
    truth = SimpleNamespace(
        w=data.TRUTH["w"],
        k=float(1.0 - c.sum()),
        psi=lambda t: np.asarray(truth_psi(c, tau, np.asarray(t, np.float64))),
    )
    with files:
        _run_fit(
            args,
            io.read_adhesion(source),
            eps_inf=data.TRUTH["eps_inf"],
            sigma0=None,
            E_inf=data.TRUTH["E_inf"],
            outputs=outputs,
            truth=truth,
        )
    print("\nwrote " + ", ".join(outputs.values()))
    return 0


def fit_command(args) -> int:
    from jkr_jax import io

    if args.cycles:
        return cycle_fit_command(args)
    if args.data is None:
        raise UserError("give a G(V) file (DATA.csv) or raw JKR records with --cycle FILE")

    if (args.eps_inf is None) == (args.sigma0 is None):
        raise UserError("give either --eps-inf METRES or --sigma0 PA with --E-inf PA")
    if args.sigma0 is not None and args.E_inf is None and args.rheology is None:
        raise UserError(
            "--sigma0 needs --E-inf (the reduced relaxed modulus, Pa) or --rheology DMA.csv"
        )
    if args.E_inf is not None and args.rheology is not None:  # it used to be ignored
        raise UserError(
            f"--E-inf {args.E_inf:g} with --rheology: the joint fit fits E_inf* to the "
            "rheometer data; drop --E-inf"
        )
    stem = args.out[:-5] if args.out.endswith(".json") else args.out
    if args.out.endswith(("/", os.sep)) or os.path.isdir(args.out) or not os.path.basename(stem):
        raise UserError(
            f"--out {args.out} is a folder or has no file name; give a result file such as "
            f"{os.path.join(args.out.rstrip('/' + os.sep) or '.', 'fit.json')}"
        )
    outputs = _fit_outputs(stem)
    outputs["json"] = args.out if args.out.endswith(".json") else stem + ".json"
    files = output_set(outputs.values(), args.force)
    table = io.read_adhesion(args.data)  # errors name the file, line and column
    setup_jax()
    with files:
        _run_fit(
            args,
            table,
            eps_inf=args.eps_inf,
            sigma0=args.sigma0,
            E_inf=args.E_inf,
            outputs=outputs,
        )
    print("\nwrote " + ", ".join(outputs.values()))
    return 0


# ---------------------------------------------------------------------- forward sweep


def sweep(args) -> int:
    setup_jax()
    import numpy as np

    import jkr_jax as jj
    from jkr_jax import io, plot

    if not args.vmin < args.vmax:
        raise UserError(f"--vmin ({args.vmin}) must be below --vmax ({args.vmax})")
    if args.eps0 is not None and args.eps_inf is not None:
        raise UserError("give at most one of --eps0 and --eps-inf")
    png = None
    files = contextlib.nullcontext()
    if args.out:
        png = os.path.splitext(args.out)[0] + ".png"
        files = output_set([args.out, png], args.force)
    model, fitted = model_from_args(args)
    require_length(args, model, fitted)
    w = adhesion_w(args, fitted)
    if args.eps0 is None and args.eps_inf is None and "eps_inf" in fitted:
        args.eps_inf = fitted["eps_inf"]  # a fit result knows its length scale
    given = args.eps_inf is not None or args.eps0 is not None  # else eps0 = 1: V in eps0/T
    length = {"eps_inf": args.eps_inf} if args.eps_inf is not None else {"eps0": args.eps0 or 1.0}
    zone = args.zone or fitted.get("zone", "double-hertz")  # a fit result knows its zone
    V = np.logspace(math.log10(args.vmin), math.log10(args.vmax), args.points)
    table = {"velocity": V}
    chunk = 4096
    with progress_bar(args, total=2 * V.size, desc="sweep", unit="V") as bar:
        for contact in ("receding", "growing"):
            parts = []
            for start in range(0, V.size, chunk):
                parts.append(
                    jj.edge_response(
                        model, V[start : start + chunk], contact=contact, zone=zone, **length
                    )
                )
                bar.update(min(chunk, V.size - start))
            for field in ("g_eff", "dwell_time", "zone_size", "coupling"):
                table[f"{field}_{contact}"] = np.concatenate(
                    [np.asarray(getattr(p, field)) for p in parts]
                )
    shown = [
        "velocity",
        "g_eff_receding",
        "g_eff_growing",
        "dwell_time_receding",
        "zone_size_receding",
        "coupling_growing",
    ]
    if w is not None:  # G_eff in J/m^2, and the peel force of the receding edge
        for contact in ("receding", "growing"):
            table[f"G_{contact}"] = w * table[f"g_eff_{contact}"]
        shown[1:3] = ["G_receding", "G_growing"]
        if args.angle is not None:
            table["peel_force_per_width"] = peel_force_per_width(table["G_receding"], args.angle)
            shown.insert(3, "peel_force_per_width")
    print(
        f"{type(model).__name__}: G_eff/w (Eq_Effective_Adhesion_Receding/_Growing), dwell "
        f"time t_r, zone size eps and coupling C for {length}"
    )
    step = max(1, V.size // 40)
    rows = [[f"{table[n][i]:.6g}" for n in shown] for i in range(0, V.size, step)]
    print(text_table(rows, shown))
    if args.out:
        units = (
            "velocity m/s (or eps/T units with the default eps0 = 1); g_eff = G_eff/w; "
            "dwell_time s; zone_size m; coupling 1/Pa (2/E_inf receding, phi0(t_r) growing)"
            + ("" if w is None else f"; G = w g_eff J/m^2 with w = {w!r}")
            + ("" if args.angle is None else f"; peel_force_per_width N/m at {args.angle:g} deg")
        )
        with files:
            io.write_table(
                args.out,
                table,
                comments=[units, f"model: {io.model_to_dict(model)}", f"zone: {zone}"],
                force=args.force,
            )
            note = length_label(length, given) + ("" if w is None else f", w = {w:.3g} J/m²")
            plot.sweep(table, path=png, force=args.force, note=note, physical=given)
        print(f"\nwrote {args.out}, {png}")
    return 0


# ---------------------------------------------------------------------- reduce
def reduce_command(args) -> int:
    import numpy as np

    import jkr_jax as jj
    from jkr_jax import io

    files = output_set([args.out], args.force)
    if args.kind == "jkr":
        if args.R is None or args.E_inf is None:
            raise UserError("reduce jkr needs --R METRES and --E-inf PA")
        parts = []
        for path in args.raw:
            t = io.read_table(path, ["time", "radius", "force"])
            moving = t["radius"] > 0  # a = 0: out of contact (no edge to follow)
            if np.any(t["radius"] < 0):
                i = int(np.argmax(t["radius"] < 0))
                raise UserError(
                    f"{path}, line {t['_lines'][i]}: negative radius {show(t['radius'][i])}"
                )
            try:
                with printed_notes():
                    parts.append(
                        jj.reduce_jkr(
                            t["time"][moving],
                            t["radius"][moving],
                            t["force"][moving],
                            R=args.R,
                            E_inf=args.E_inf,
                            window=args.window,
                        )
                    )
            except ValueError as error:
                raise UserError(at_line(path, error, t["_lines"][moving])) from None
        velocity = np.concatenate([p.velocity for p in parts])
        G = np.concatenate([p.G for p in parts])
        contact = np.concatenate([p.contact for p in parts])
        note = f"reduced from {', '.join(args.raw)} with R = {args.R} m, E_inf = {args.E_inf} Pa"
    else:
        if args.angle is None or args.width is None:
            raise UserError("reduce peel needs --angle DEGREES and --width METRES")
        if len(args.raw) != 1:
            raise UserError("reduce peel takes one file of force plateaus")
        path = args.raw[0]
        t = io.read_table(
            path, ["force", "velocity", "crosshead_speed"], optional={"velocity", "crosshead_speed"}
        )
        if (t["velocity"] is None) == (t["crosshead_speed"] is None):
            raise UserError(
                f"{path}: give exactly one column 'velocity' (peel front) or 'crosshead_speed'"
            )
        try:
            d = jj.reduce_peel(
                t["force"],
                angle=args.angle,
                width=args.width,
                velocity=t["velocity"],
                crosshead_speed=t["crosshead_speed"],
                arm_thickness=args.arm_thickness,
                arm_modulus=args.arm_modulus,
            )
        except ValueError as error:
            raise UserError(at_line(path, error, t["_lines"])) from None
        velocity, G, contact = d.velocity, d.G, d.contact
        note = f"reduced from {path}: peel at {args.angle} deg, width {args.width} m"
    if len(G) == 0:
        raise UserError(f"no moving contact edge in {', '.join(args.raw)}: nothing to write")
    with files:
        io.write_table(
            args.out,
            {"velocity": velocity, "G": G, "contact": contact},
            comments=[note, "velocity m/s, G J/m^2"],
            force=args.force,
        )
    kinds = {k: int(np.sum(contact == k)) for k in ("receding", "growing")}
    print(
        f"{len(G)} points ({kinds['receding']} receding, {kinds['growing']} growing), "
        f"V {velocity.min():.3g} .. {velocity.max():.3g} m/s, G {G.min():.4g} .. {G.max():.4g} J/m²"
    )
    print(f"wrote {args.out}")
    return 0


# ---------------------------------------------------------------------- simulate
def simulate(args) -> int:
    setup_jax()
    import numpy as np

    import jkr_jax as jj
    from jkr_jax import io, plot

    png = os.path.splitext(args.out)[0] + ".png"
    files = output_set([args.out, png], args.force)
    if args.E_inf is None:
        args.E_inf = 1e6
    model, fitted = model_from_args(args)
    for name, default in (("w", 0.04), ("eps_inf", 1e-6), ("zone", "double-hertz")):
        if getattr(args, name) is None:  # a fit result gives its own
            setattr(args, name, fitted.get(name, default))
    times = args.times if args.times is not None else [0.0, 4.0, 6.0, 10.0]
    if args.values is not None:
        values = args.values
    elif args.control == "displacement":
        values = [-1e-6, 6e-6, 6e-6, -12e-6]
    else:
        values = [0.0, 2e-3, 2e-3, -3e-3]
    if len(times) != len(values):
        raise UserError(f"--times has {len(times)} values but --values has {len(values)}")
    with progress_bar(args, total=1, desc="simulate", unit="cycle") as bar, printed_notes():
        res = jj.jkr_cycle(
            model,
            times,
            values,
            control=args.control,
            R=args.R,
            w=args.w,
            eps_inf=args.eps_inf,
            zone=args.zone,
            n_save=args.samples,
            fast_tolerance=args.fast_tolerance,
            rtol=args.rtol,
            atol=1e-2 * args.rtol,
            max_steps=args.max_steps,
        )
        bar.update(1)
    table = {
        f: getattr(res, f)
        for f in ("time", "penetration", "radius", "force", "G", "velocity", "regime")
    }
    comments = [
        f"jkr_cycle of {io.model_to_dict(model)}, R = {args.R} m, w = {args.w} J/m^2, "
        f"eps_inf = {args.eps_inf} m, {args.zone} zone, {args.control} control, knots {times} "
        f"-> {values}",
        "time s, penetration m, radius m, force N (compression > 0), G J/m^2, "
        "velocity m/s (da/dt), regime 1 growing / -1 receding / 0 rest",
    ]
    if not np.any(res.radius > 0):
        raise UserError(
            "the sphere never touches the flat: the penetration stays below 0 over the whole "
            f"history ({values}); nothing to simulate"
        )
    with files:
        io.write_table(args.out, table, comments=comments, force=args.force)
        plot.cycle(res, path=png, force=args.force)
    work = res.work()  # the loop integral over the samples in contact
    if res.separation_force is None:  # the pull-off is the force that separates
        end = f"{1e6 * res.radius[-1]:.5g} um" if res.radius[-1] > 0 else "0 (out of contact)"
        print("no separation within the history")
        print(f"force minimum    {1e3 * res.pull_off_force:.5g} mN")
        print(f"final radius     {end}")
    else:
        print(f"pull-off force   {1e3 * res.pull_off_force:.5g} mN")
        print(f"separation force {1e3 * res.separation_force:.5g} mN")
    print(f"dissipated work  {1e9 * work:.5g} nJ (the loop integral of F d delta)")
    for t, kind, a0, a1 in res.events:
        print(f"event {kind:>10} at t = {t:.6g} s: a {1e6 * a0:.4g} -> {1e6 * a1:.4g} um")
    print(f"wrote {args.out}, {png}")
    return 0


# ---------------------------------------------------------------------- figures
def figures(args) -> int:
    setup_jax()
    from jkr_jax import io, paper, plot

    if not 0 < args.k <= 1:
        raise UserError(f"--k must lie in (0, 1], got {args.k}")
    names = {n: os.path.join(args.out, f"figure_{n}") for n in paper.FIGURES}
    paths = [p + ext for p in names.values() for ext in (".png", ".csv")]
    written = []
    with output_set(paths, args.force, folder=args.out):
        for number in progress_bar(args, iterable=list(paper.FIGURES), desc="figures", unit="fig"):
            data = paper.figure_data(number, k=args.k, points=args.points)
            comment = (
                f"Barthel & Fretigny 2009, Fig. {number}: {paper.TITLES[number]}; k = {args.k}"
            )
            io.write_table(names[number] + ".csv", data, comments=[comment], force=args.force)
            plot.paper_figure(number, data, path=names[number] + ".png", force=args.force)
            written.append(names[number] + ".png")
    print(
        "three-element model, k = {:g}; wrote {} (and a .csv of each)".format(
            args.k, ", ".join(written)
        )
    )
    return 0


def add_commands(sub, common) -> None:
    """Add the adhesion commands to the ``jkr-jax`` subparsers ``sub``."""
    p = sub.add_parser(
        "demo",
        parents=[common],
        help="fit the bundled dataset (main job)",
        description="Fit w, k and a retardation spectrum to the bundled G(V) "
        "dataset; print a summary and write fit.json, fit_adhesion.csv, "
        "fit_creep.csv and three PNG plots to --out.",
    )
    p.add_argument("--out", default="jkr-jax-demo", help="output folder (default ./jkr-jax-demo)")
    fit_knobs(p, MODES_PER_DECADE)
    p.set_defaults(func=demo)

    p = sub.add_parser(
        "sweep",
        parents=[common],
        help="forward model: G_eff etc. versus V",
        description="G_eff/w, dwell time, zone size and coupling versus V for "
        "receding and growing contacts.  The model is a JSON file (--model) or "
        "a three-element solid (--k, --T); without --eps-inf, eps0 = 1 so V is "
        "in units of eps0/T.",
    )
    model_arguments(p, k=0.01, E_inf="reduced relaxed modulus, Pa (1)")
    p.add_argument(
        "--eps0", type=parse_positive_float, help="cohesive-zone size at E_0, m (default 1)"
    )
    p.add_argument(
        "--eps-inf",
        dest="eps_inf",
        type=parse_positive_float,
        help="cohesive-zone size at E_inf, m (a fit result's by default)",
    )
    p.add_argument("--vmin", type=parse_positive_float, default=1e-4, help="lowest V (1e-4)")
    p.add_argument("--vmax", type=parse_positive_float, default=1e4, help="highest V (1e4)")
    p.add_argument("--points", type=parse_points, default=17, help="number of velocities (17)")
    zone_argument(p, "a fit result's, else double-hertz")
    adhesion_unit_arguments(p)
    p.add_argument("--out", metavar="CSV", help="write every column here (and a .png beside it)")
    p.set_defaults(func=sweep)

    p = sub.add_parser(
        "fit",
        parents=[common],
        help="fit a G(V) CSV",
        description="Fit w and a retardation spectrum to DATA.csv (columns "
        "velocity [m/s], G [J/m^2], contact [receding|growing], optional sigma "
        "[J/m^2]).  Writes RESULT.json and, beside it, RESULT_adhesion.csv, "
        "RESULT_creep.csv and RESULT_{adhesion,creep,spectrum}.png.",
    )
    p.add_argument("data", nargs="?", help="the G(V) CSV file (or --cycle)")
    p.add_argument(
        "--cycle",
        dest="cycles",
        action="append",
        metavar="RAW.csv",
        help="fit raw JKR records instead (repeat for several cycles): columns time, force "
        "and/or radius, and penetration (or --times/--values) for the imposed history; "
        "needs --R, --E-inf and --eps-inf",
    )
    p.add_argument("--R", type=parse_positive_float, help="--cycle: sphere radius, m")
    history_arguments(p, "--cycle: ")
    p.add_argument(
        "--eps-inf",
        dest="eps_inf",
        type=parse_positive_float,
        help="cohesive-zone size at the relaxed modulus, m",
    )
    p.add_argument("--sigma0", type=parse_positive_float, help="cohesive stress, Pa (with --E-inf)")
    p.add_argument(
        "--E-inf", dest="E_inf", type=parse_positive_float, help="reduced relaxed modulus, Pa"
    )
    p.add_argument("--out", required=True, metavar="RESULT.json", help="result file")
    p.add_argument(
        "--rheology",
        metavar="DMA.csv",
        help="joint fit: storage and loss moduli of the same material (one temperature)",
    )
    p.add_argument(
        "--shift",
        metavar="LAW",
        help="data with a temperature column [C]: reduce V to V a_T at T_ref with "
        "wlf:C1,C2,T_ref, arrhenius:E_a,T_ref or the MASTER_shift.csv of jkr-jax master",
    )
    p.add_argument(
        "--rheology-weight",
        dest="rheology_weight",
        type=parse_positive_float,
        default=1.0,
        help="weight of the rheometer residuals in the joint fit (1)",
    )
    rheometer_arguments(p)
    zone_argument(p)
    fit_knobs(p, MODES_PER_DECADE)
    p.set_defaults(func=fit_command)

    p = sub.add_parser(
        "reduce",
        parents=[common],
        help="raw JKR or peel record -> G(V) CSV",
        description="jkr: CSV files with columns time [s], radius [m], force "
        "[N] (one per test; rows with radius 0 are out of contact and skipped) "
        "-> G(V) by the JKR energy release rate with E_inf and R.  peel: a CSV "
        "of force [N] with velocity or crosshead_speed [m/s] -> G = F(1-cos "
        "theta)/b.",
    )
    p.add_argument("kind", choices=["jkr", "peel"])
    p.add_argument("raw", nargs="+", help="raw CSV file(s)")
    p.add_argument("--out", required=True, metavar="CSV", help="G(V) CSV to write")
    p.add_argument("--R", type=parse_positive_float, help="jkr: sphere radius, m")
    p.add_argument(
        "--E-inf", dest="E_inf", type=parse_positive_float, help="jkr: reduced relaxed modulus, Pa"
    )
    p.add_argument("--window", type=int, default=15, help="jkr: Savitzky-Golay window (15)")
    p.add_argument("--angle", type=parse_positive_float, help="peel: angle, degrees")
    p.add_argument("--width", type=parse_positive_float, help="peel: strip width, m")
    p.add_argument(
        "--arm-thickness", type=parse_positive_float, help="peel: elastic-arm thickness, m"
    )
    p.add_argument("--arm-modulus", type=parse_positive_float, help="peel: elastic-arm modulus, Pa")
    p.set_defaults(func=reduce_command)

    p = sub.add_parser(
        "simulate",
        parents=[common],
        help="a viscoelastic JKR cycle -> CSV + plot",
        description="Simulate a JKR loading-unloading cycle under a piecewise-"
        "linear penetration (or load) history.  Defaults: the bundled "
        "three-element material (k 0.1, T 1 s, E_inf 1 MPa), R 2 mm, w 0.04 J/m^2, "
        "eps_inf 1 um, approach to 6 um, hold, retract to -12 um in 10 s.",
    )
    model_arguments(p, k=0.1, E_inf="reduced relaxed modulus, Pa (1e6)")
    p.add_argument("--R", type=parse_positive_float, default=2e-3, help="sphere radius, m (2e-3)")
    p.add_argument(
        "--w", type=parse_positive_float, help="adhesion energy, J/m^2 (0.04, or a fit result's)"
    )
    p.add_argument(
        "--eps-inf",
        dest="eps_inf",
        type=parse_positive_float,
        help="cohesive-zone size at E_inf, m (1e-6, or a fit result's)",
    )
    history_arguments(p)
    p.add_argument("--samples", type=parse_points, default=1000, help="saved samples (1000)")
    p.add_argument(
        "--fast-tolerance",
        dest="fast_tolerance",
        type=parse_fraction,
        default=1e-4,
        help="G within this fraction of its fast limit puts the edge on its fast branch (1e-4)",
    )
    p.add_argument(
        "--rtol",
        type=parse_fraction,
        default=1e-8,
        help="relative step tolerance on ln a (1e-8; atol is 1e-2 rtol)",
    )
    p.add_argument(
        "--max-steps",
        dest="max_steps",
        type=parse_steps,
        default=20_000,
        help="ODE step budget per segment (20000)",
    )
    zone_argument(p, "a fit result's, else double-hertz")
    p.add_argument("--out", default="cycle.csv", help="CSV to write (and a .png beside it)")
    p.set_defaults(func=simulate)

    p = sub.add_parser(
        "figures",
        parents=[common],
        help="the paper's figures 3-7",
        description="Reproduce figures 3-7 of Barthel & Fretigny 2009 (cohesive "
        "zone size, dwell time, coupling, effective adhesion with the product "
        "rule, effective compliances) as figure_N.png with figure_N.csv.",
    )
    p.add_argument("--out", default="jkr-jax-figures", help="output folder")
    p.add_argument("--k", type=parse_positive_float, default=0.01, help="E_inf/E_0 (0.01)")
    p.add_argument("--points", type=parse_points, default=121, help="points per curve (121)")
    p.set_defaults(func=figures)
