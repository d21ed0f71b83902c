"""The ``jkr-jax`` command line (``jkr-jax COMMAND --help`` for each command).

* ``demo``      fit the bundled G(V) dataset: summary, JSON, CSV curves and PNG plots;
* ``sweep``     forward model: G_eff, dwell time, zone size, coupling versus V;
* ``fit``       a G(V) CSV -> fitted w, k and spectrum with uncertainties (JSON + plots);
* ``reduce``    a raw JKR record (t, a, F) or peel forces -> the G(V) CSV ``fit`` reads;
* ``simulate``  a viscoelastic JKR loading-unloading cycle -> CSV and hysteresis plot;
* ``figures``   the seed paper's figures 3-7 (three-element model, k = 0.01).

The command line computes in float64 (it enables JAX's x64 mode for its own process; the
library never changes JAX's configuration) and keeps JAX's compilation cache in
``~/.cache/jkr_jax`` (or ``$JKR_JAX_CACHE``; ``JKR_JAX_CACHE=off`` disables it) so a second
run skips most compilation.  User mistakes print one line ``jkr-jax CMD: error: ...`` and
exit with status 2; outputs are written atomically and never replace a file unless
``--force``.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import threading
import warnings

DEMO_DATA = "adhesion.csv"


class UserError(ValueError):
    """A mistake in the command line or its files: reported in one line."""


# ---------------------------------------------------------------------- argument types
def _positive_float(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be positive and finite, got {text}")
    return value


def _float(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text}")
    return value


def _float_list(text):
    return [_float(part) for part in text.split(",") if part.strip()]


def _points(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 2:
        raise argparse.ArgumentTypeError(f"need at least 2 points, got {value}")
    return value


# ---------------------------------------------------------------------- helpers
def _setup_jax():
    import jax

    jax.config.update("jax_enable_x64", True)
    cache = os.environ.get("JKR_JAX_CACHE", os.path.join("~", ".cache", "jkr_jax"))
    if cache.lower() != "off" and not os.environ.get("JAX_COMPILATION_CACHE_DIR"):
        cache = os.path.expanduser(cache)
        with contextlib.suppress(OSError):
            os.makedirs(cache, exist_ok=True)
            if os.access(cache, os.W_OK):
                jax.config.update("jax_compilation_cache_dir", cache)
                jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    return jax


def _refuse_existing(paths, force):
    """Fail before any work if an output exists (and --force was not given)."""
    for path in paths:
        if os.path.exists(path) and not force:
            raise FileExistsError(f"{path} exists; pass --force to overwrite it")
        folder = os.path.dirname(os.path.abspath(path))
        if not os.path.isdir(folder):
            raise FileNotFoundError(f"folder {folder} does not exist")


def _progress(args, **kwargs):
    from tqdm.auto import tqdm

    return tqdm(disable=args.quiet, file=sys.stderr, leave=False, **kwargs)


@contextlib.contextmanager
def _stages(args, names):
    """A progress bar over the named stages of a job, its clock ticking while one runs.

    (A per-iteration bar would need a host callback inside the compiled fit, and JAX
    does not cache such a computation on disk: reruns would compile again.)
    """
    bar = _progress(
        args, total=len(names), unit="stage", bar_format="{desc} {n}/{total} [{elapsed}]"
    )
    stop = threading.Event()
    ticker = threading.Thread(
        target=lambda: [bar.refresh() for _ in iter(lambda: stop.wait(0.5), True)], daemon=True
    )
    remaining = list(names)

    def advance():
        if bar.n or remaining[0] != names[0]:
            bar.update(1)
        if remaining:
            bar.set_description_str(remaining.pop(0))

    advance()
    ticker.start()
    try:
        yield advance
    finally:
        stop.set()
        ticker.join()
        bar.close()


@contextlib.contextmanager
def _notes():
    """Collect library warnings and print each as one ``note:`` line afterwards."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        yield
    for w in caught:
        print(f"note: {w.message}", file=sys.stderr)


def _table(rows, header):
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]
    lines = ["  ".join(h.rjust(n) for h, n in zip(header, widths))]
    lines += ["  ".join(c.rjust(n) for c, n in zip(r, widths)) for r in rows]
    return "\n".join(lines)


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
    kwargs = {"eps_inf": eps_inf, "sigma0": sigma0, "E_inf": E_inf, "sigma": sigma}
    stages = ["fit: lambda scan, L-BFGS, Laplace covariance", "fit: bands", "fit: files and plots"]
    with _stages(args, stages) as next_stage, _notes():
        result = jj.fit(
            V, G, contact, lam=args.lam, modes_per_decade=args.modes_per_decade, **kwargs
        )
        next_stage()
        t = np.geomspace(result.dwell_window[0] / 100, result.dwell_window[1] * 100, 61)
        settings = {
            "data": args.data,
            "eps_inf": eps_inf,
            "sigma0": sigma0,
            "E_inf": E_inf,
            "lam": args.lam,
            "modes_per_decade": args.modes_per_decade,
        }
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
    print("\nwrote " + ", ".join(outputs.values()))
    return result


def _write_fit_files(args, result, saved, curves, data, outputs, truth):
    import numpy as np

    from jkr_jax import io, plot

    V, G, contact, sigma = data["velocity"], data["G"], data["contact"], data["sigma"]
    units = "velocity m/s, G J/m^2; lower/upper: 95 % credible band"
    io.write_table(outputs["adhesion_csv"], curves, comments=[units], force=args.force)
    psi = saved["psi"]
    creep = {
        "t": psi["t"],
        "psi": psi["value"],
        "psi_lower": psi["lower"],
        "psi_upper": psi["upper"],
    }
    io.write_table(
        outputs["creep_csv"], creep, comments=["t s, psi = phi(t)/phi(inf)"], force=args.force
    )
    plot.fit_adhesion(
        result, V, G, contact, sigma, curves=curves, path=outputs["adhesion_png"], force=args.force
    )
    truth_psi = None if truth is None else np.asarray(truth.normalised(np.asarray(psi["t"])))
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
        w_true, k_true = f"  (true {truth.w:g})", f"  (true {float(truth.model.k):.4g})"
    lines = [
        f"w       = {result.w:.5g} ± {result.w_sd:.2g} J/m²{w_true}",
        f"k       = {result.k:.4g} ± {result.k_sd:.2g}{k_true}",
        f"eps_inf = {result.eps_inf:.4g} m",
        f"t_1/2   = {result.creep_time(0.5):.4g} s (psi halfway from k to 1)",
        f"chi2/N  = {result.chi2:.4g}/{result.residuals.size} "
        f"(reduced {result.reduced_chi2:.3g}, {result.dof:.1f} effective parameters)",
        f"lambda  = {result.lam:.3g} ({result.lam_rule}); converged: {result.converged}",
        f"dwell times probed: {result.dwell_window[0]:.3g} .. {result.dwell_window[1]:.3g} s",
        "identified: "
        + ", ".join(f"{p} {'yes' if ok else 'NO'}" for p, ok in result.identified.items()),
    ]
    c, c_sd, tau = np.asarray(saved["c"]), np.asarray(saved["c_sd"]), result.tau
    big = c >= 0.01 * c.max()
    rows = [
        (f"{t:.3g}", f"{ci:.4f}", f"{si:.4f}") for t, ci, si in zip(tau[big], c[big], c_sd[big])
    ]
    lines += ["", f"spectrum ({c.size} modes; those with c >= 1 % of the largest):"]
    lines.append(_table(rows, ["tau (s)", "c", "sd"]))
    psi = saved["psi"]
    t = np.asarray(psi["t"])
    inside = np.flatnonzero((t >= result.dwell_window[0]) & (t <= result.dwell_window[1]))
    pick = inside[:: max(1, inside.size // 6)]
    header = ["t (s)", "psi", "95 % band"] + (["true"] if truth is not None else [])
    rows = []
    for i in pick:
        row = [
            f"{t[i]:.3g}",
            f"{psi['value'][i]:.4f}",
            f"[{psi['lower'][i]:.4f}, {psi['upper'][i]:.4f}]",
        ]
        if truth is not None:
            row.append(f"{float(truth.model.normalised(t[i])):.4f}")
        rows.append(row)
    lines += ["", "creep function psi(t) = phi(t)/phi(inf) over the probed dwell times:"]
    lines.append(_table(rows, header))
    for note in result.warnings:
        lines.append(f"note: {note}")
    return "\n".join(lines)


class _Truth:
    def __init__(self):
        import numpy as np

        import jkr_jax as jj
        from jkr_jax.data import TRUTH

        self.w = TRUTH["w"]
        self.model = jj.Prony(c=np.asarray(TRUTH["c"]), tau=np.asarray(TRUTH["tau"]))

    def normalised(self, t):
        return self.model.normalised(t)


def demo(args) -> int:
    _setup_jax()
    from jkr_jax import data, io

    os.makedirs(args.out, exist_ok=True)
    outputs = _fit_outputs(os.path.join(args.out, "fit"))
    _refuse_existing(outputs.values(), args.force)
    source = data.path(DEMO_DATA)
    args.data = str(source)
    print(f"jkr-jax demo: fitting the bundled dataset {DEMO_DATA}")
    print(f"  ({data.DATASETS[DEMO_DATA]}; eps_inf = 1e-6 m, E_inf = 1e6 Pa)\n")
    truth = _Truth()
    _run_fit(
        args,
        io.read_adhesion(source),
        eps_inf=data.TRUTH["eps_inf"],
        sigma0=None,
        E_inf=data.TRUTH["E_inf"],
        outputs=outputs,
        truth=truth,
    )
    return 0


def fit_command(args) -> int:
    from jkr_jax import io

    if (args.eps_inf is None) == (args.sigma0 is None):
        raise UserError("give either --eps-inf METRES or --sigma0 PA with --E-inf PA")
    if args.sigma0 is not None and args.E_inf is None:
        raise UserError("--sigma0 needs --E-inf (the reduced relaxed modulus, Pa)")
    stem = args.out[:-5] if args.out.endswith(".json") else args.out
    outputs = _fit_outputs(stem)
    outputs["json"] = args.out if args.out.endswith(".json") else stem + ".json"
    _refuse_existing(outputs.values(), args.force)
    table = io.read_adhesion(args.data)  # errors name the file, line and column
    _setup_jax()
    _run_fit(
        args, table, eps_inf=args.eps_inf, sigma0=args.sigma0, E_inf=args.E_inf, outputs=outputs
    )
    return 0


# ---------------------------------------------------------------------- forward sweep
def _model_from_args(args):
    """The creep model, and ``w``, ``eps_inf`` when the JSON is a saved fit result."""
    from jkr_jax import io

    if args.model is not None:
        spec = io.read_json(args.model)
        fitted = {}
        if spec.get("format") == io.FIT_FORMAT:
            fitted = {"w": float(spec["w"]), "eps_inf": float(spec["eps_inf"])}
        return io.model_from_dict(spec, where=args.model), fitted
    import jkr_jax as jj

    if not 0 < args.k <= 1:
        raise UserError(f"--k must lie in (0, 1], got {args.k}")
    return jj.ThreeElement(k=args.k, T=args.T, E_inf=args.E_inf if args.E_inf else 1.0), {}


def sweep(args) -> int:
    _setup_jax()
    import numpy as np

    import jkr_jax as jj
    from jkr_jax import io, plot

    if not args.vmin < args.vmax:
        raise UserError(f"--vmin ({args.vmin}) must be below --vmax ({args.vmax})")
    if args.eps0 is not None and args.eps_inf is not None:
        raise UserError("give at most one of --eps0 and --eps-inf")
    png = None
    if args.out:
        png = os.path.splitext(args.out)[0] + ".png"
        _refuse_existing([args.out, png], args.force)
    model, fitted = _model_from_args(args)
    if args.eps0 is None and args.eps_inf is None and "eps_inf" in fitted:
        args.eps_inf = fitted["eps_inf"]  # a fit result knows its length scale
    length = {"eps_inf": args.eps_inf} if args.eps_inf is not None else {"eps0": args.eps0 or 1.0}
    V = np.logspace(math.log10(args.vmin), math.log10(args.vmax), args.points)
    table = {"velocity": V}
    chunk = 4096
    with _progress(args, total=2 * V.size, desc="sweep", unit="V") as bar:
        for contact in ("receding", "growing"):
            parts = []
            for start in range(0, V.size, chunk):
                parts.append(
                    jj.edge_response(model, V[start : start + chunk], contact=contact, **length)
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
    print(
        f"{type(model).__name__}: G_eff/w (Eq_Effective_Adhesion_Receding/_Growing), dwell "
        f"time t_r, zone size eps and coupling C for {length}"
    )
    step = max(1, V.size // 40)
    rows = [[f"{table[n][i]:.6g}" for n in shown] for i in range(0, V.size, step)]
    print(_table(rows, shown))
    if args.out:
        units = (
            "velocity m/s (or eps/T units with the default eps0 = 1); g_eff = G_eff/w; "
            "dwell_time s; zone_size m; coupling 1/Pa (2/E_inf receding, phi0(t_r) growing)"
        )
        io.write_table(
            args.out, table, comments=[units, f"model: {io.model_to_dict(model)}"], force=args.force
        )
        plot.sweep(table, path=png, force=args.force)
        print(f"\nwrote {args.out}, {png}")
    return 0


# ---------------------------------------------------------------------- reduce
def reduce_command(args) -> int:
    import numpy as np

    import jkr_jax as jj
    from jkr_jax import io

    _refuse_existing([args.out], args.force)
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
                    f"{path}, line {t['_lines'][i]}: negative radius {t['radius'][i]!r}"
                )
            try:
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
                raise UserError(f"{path}: {error}") from None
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
            raise UserError(f"{path}: {error}") from None
        velocity, G, contact = d.velocity, d.G, d.contact
        note = f"reduced from {path}: peel at {args.angle} deg, width {args.width} m"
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
    _setup_jax()
    import numpy as np

    import jkr_jax as jj
    from jkr_jax import io, plot

    png = os.path.splitext(args.out)[0] + ".png"
    _refuse_existing([args.out, png], args.force)
    if args.E_inf is None:
        args.E_inf = 1e6
    model, fitted = _model_from_args(args)
    for name, default in (("w", 0.04), ("eps_inf", 1e-6)):  # a fit result gives its own
        if getattr(args, name) is None:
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
    with _progress(args, total=1, desc="simulate", unit="cycle") as bar:
        res = jj.jkr_cycle(
            model,
            times,
            values,
            control=args.control,
            R=args.R,
            w=args.w,
            eps_inf=args.eps_inf,
            n_save=args.samples,
        )
        bar.update(1)
    table = {
        f: getattr(res, f)
        for f in ("time", "penetration", "radius", "force", "G", "velocity", "regime")
    }
    comments = [
        f"jkr_cycle of {io.model_to_dict(model)}, R = {args.R} m, w = {args.w} J/m^2, "
        f"eps_inf = {args.eps_inf} m, {args.control} control, knots {times} -> {values}",
        "time s, penetration m, radius m, force N (compression > 0), G J/m^2, "
        "velocity m/s (da/dt), regime 1 growing / -1 receding / 0 rest",
    ]
    io.write_table(args.out, table, comments=comments, force=args.force)
    plot.cycle(res, path=png, force=args.force)
    F = np.nan_to_num(res.force)
    work = float(np.sum(0.5 * (F[1:] + F[:-1]) * np.diff(res.penetration)))  # loop integral
    print(f"pull-off force   {1e3 * res.pull_off_force:.5g} mN")
    if res.separation_force is not None:
        print(f"separation force {1e3 * res.separation_force:.5g} mN")
    print(f"dissipated work  {1e9 * work:.5g} nJ (the loop integral of F d delta)")
    for t, kind, a0, a1 in res.events:
        print(f"event {kind:>10} at t = {t:.6g} s: a {1e6 * a0:.4g} -> {1e6 * a1:.4g} um")
    print(f"wrote {args.out}, {png}")
    return 0


# ---------------------------------------------------------------------- figures
def figures(args) -> int:
    _setup_jax()
    from jkr_jax import io, paper, plot

    if not 0 < args.k <= 1:
        raise UserError(f"--k must lie in (0, 1], got {args.k}")
    os.makedirs(args.out, exist_ok=True)
    names = {n: os.path.join(args.out, f"figure_{n}") for n in paper.FIGURES}
    _refuse_existing([p + ext for p in names.values() for ext in (".png", ".csv")], args.force)
    written = []
    for number in _progress(args, iterable=list(paper.FIGURES), desc="figures", unit="fig"):
        data = paper.figure_data(number, k=args.k, points=args.points)
        comment = f"Barthel & Fretigny 2009, Fig. {number}: {paper.TITLES[number]}; k = {args.k}"
        io.write_table(names[number] + ".csv", data, comments=[comment], force=args.force)
        plot.paper_figure(number, data, path=names[number] + ".png", force=args.force)
        written.append(names[number] + ".png")
    print(
        "three-element model, k = {:g}; wrote {} (and a .csv of each)".format(
            args.k, ", ".join(written)
        )
    )
    return 0


# ---------------------------------------------------------------------- the parser
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="jkr-jax",
        description="Effective adhesion of elastomer contacts from their creep function "
        "(Barthel & Fretigny 2009): forward model, fits, JKR cycles, the paper's figures.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--force", action="store_true", help="overwrite existing output files")
    common.add_argument("--quiet", action="store_true", help="no progress bars")

    def fit_knobs(p):
        p.add_argument(
            "--lam",
            default="auto",
            help="smoothness weight: auto (evidence), gcv or a number (default auto)",
        )
        p.add_argument(
            "--modes-per-decade",
            type=_positive_float,
            default=3.0,
            help="retardation-time grid density (default 3)",
        )

    p = sub.add_parser(
        "demo",
        parents=[common],
        help="fit the bundled dataset (main job)",
        description="Fit w, k and a retardation spectrum to the bundled G(V) "
        "dataset; print a summary and write fit.json, fit_adhesion.csv, "
        "fit_creep.csv and three PNG plots to --out.",
    )
    p.add_argument("--out", default="jkr-jax-demo", help="output folder (default ./jkr-jax-demo)")
    fit_knobs(p)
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
    p.add_argument("--model", metavar="JSON", help="creep model or saved fit result (JSON)")
    p.add_argument("--k", type=_positive_float, default=0.01, help="three-element E_inf/E_0 (0.01)")
    p.add_argument("--T", type=_positive_float, default=1.0, help="three-element creep time, s (1)")
    p.add_argument(
        "--E-inf", dest="E_inf", type=_positive_float, help="reduced relaxed modulus, Pa"
    )
    p.add_argument("--eps0", type=_positive_float, help="cohesive-zone size at E_0, m (default 1)")
    p.add_argument(
        "--eps-inf",
        dest="eps_inf",
        type=_positive_float,
        help="cohesive-zone size at E_inf, m (a fit result's by default)",
    )
    p.add_argument("--vmin", type=_positive_float, default=1e-4, help="lowest V (1e-4)")
    p.add_argument("--vmax", type=_positive_float, default=1e4, help="highest V (1e4)")
    p.add_argument("--points", type=_points, default=17, help="number of velocities (17)")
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
    p.add_argument("data", help="the G(V) CSV file")
    p.add_argument(
        "--eps-inf",
        dest="eps_inf",
        type=_positive_float,
        help="cohesive-zone size at the relaxed modulus, m",
    )
    p.add_argument("--sigma0", type=_positive_float, help="cohesive stress, Pa (with --E-inf)")
    p.add_argument(
        "--E-inf", dest="E_inf", type=_positive_float, help="reduced relaxed modulus, Pa"
    )
    p.add_argument("--out", required=True, metavar="RESULT.json", help="result file")
    fit_knobs(p)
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
    p.add_argument("--R", type=_positive_float, help="jkr: sphere radius, m")
    p.add_argument(
        "--E-inf", dest="E_inf", type=_positive_float, help="jkr: reduced relaxed modulus, Pa"
    )
    p.add_argument("--window", type=int, default=15, help="jkr: Savitzky-Golay window (15)")
    p.add_argument("--angle", type=_positive_float, help="peel: angle, degrees")
    p.add_argument("--width", type=_positive_float, help="peel: strip width, m")
    p.add_argument("--arm-thickness", type=_positive_float, help="peel: elastic-arm thickness, m")
    p.add_argument("--arm-modulus", type=_positive_float, help="peel: elastic-arm modulus, Pa")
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
    p.add_argument("--model", metavar="JSON", help="creep model or saved fit result (JSON)")
    p.add_argument("--k", type=_positive_float, default=0.1, help="three-element E_inf/E_0 (0.1)")
    p.add_argument("--T", type=_positive_float, default=1.0, help="three-element creep time, s (1)")
    p.add_argument("--E-inf", dest="E_inf", type=_positive_float, help="E_inf*, Pa (1e6)")
    p.add_argument("--R", type=_positive_float, default=2e-3, help="sphere radius, m (2e-3)")
    p.add_argument(
        "--w", type=_positive_float, help="adhesion energy, J/m^2 (0.04, or a fit result's)"
    )
    p.add_argument(
        "--eps-inf",
        dest="eps_inf",
        type=_positive_float,
        help="cohesive-zone size at E_inf, m (1e-6, or a fit result's)",
    )
    p.add_argument("--control", choices=["displacement", "load"], default="displacement")
    p.add_argument("--times", type=_float_list, help="history knots, s, comma separated")
    p.add_argument(
        "--values",
        type=_float_list,
        help="penetration (m) or force (N) at the knots, comma separated; write --values=-1e-6,... "
        "when the first is negative",
    )
    p.add_argument("--samples", type=_points, default=1000, help="saved samples (1000)")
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
    p.add_argument("--k", type=_positive_float, default=0.01, help="E_inf/E_0 (0.01)")
    p.add_argument("--points", type=_points, default=121, help="points per curve (121)")
    p.set_defaults(func=figures)
    return parser


def _lam(value):
    if value in ("auto", "gcv", "evidence"):
        return value
    try:
        lam = float(value)
    except ValueError:
        raise UserError(
            f"--lam must be auto, gcv, evidence or a number >= 0, got {value!r}"
        ) from None
    if not lam >= 0 or not math.isfinite(lam):
        raise UserError(f"--lam must be >= 0 and finite, got {value}")
    return lam


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if hasattr(args, "lam"):
            args.lam = _lam(args.lam)
        return args.func(args)
    except BrokenPipeError:  # e.g. `jkr-jax sweep | head`: the reader left, not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except (ValueError, FileExistsError, OSError, RuntimeError) as error:
        message = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        print(f"jkr-jax {args.command}: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"jkr-jax {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
