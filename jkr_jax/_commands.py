"""The commands of ``jkr-jax`` (parsed by `jkr_jax.cli`): each takes the parsed arguments.

Heavy imports (jax, the library, matplotlib) happen inside the commands, so
``jkr-jax --help`` is instant.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import threading
import warnings
from types import SimpleNamespace

from ._runtime._checks import show
from ._runtime._xla import fast_options

DEMO_DATA = "adhesion.csv"


class UserError(ValueError):
    """A mistake in the command line or its files: reported in one line."""


# ---------------------------------------------------------------------- helpers
def compile_flags(flags: str, jaxlib_version: str, setting: str) -> str | None:
    """``XLA_FLAGS`` for a command's process, or None to leave them as they are: each
    fast-compiling CPU flag (`jkr_jax._runtime._xla.FAST_CPU_COMPILE`, measured there) that the
    user's flags do not set, unless ``setting`` (``$JKR_JAX_XLA``) is ``default`` or this
    jaxlib is not known to have them.  The command line is a process of its own, so it
    sets them for the whole process; library calls get them per program."""
    added = [f"--{name}={value}" for name, value in fast_options(flags, jaxlib_version, setting)]
    return " ".join([flags.strip(), *added]).strip() if added else None


def _fast_compile():
    """Give this process the fast-compiling CPU emitters (`compile_flags`) if JAX has
    not started its backends yet (XLA reads its flags then; later they are ignored)."""
    from importlib.metadata import PackageNotFoundError, version

    from jax._src import xla_bridge

    initialised = getattr(xla_bridge, "backends_are_initialized", lambda: True)
    if initialised():
        return
    try:
        jaxlib = version("jaxlib")
    except PackageNotFoundError:
        return
    flags = compile_flags(
        os.environ.get("XLA_FLAGS", ""), jaxlib, os.environ.get("JKR_JAX_XLA", "")
    )
    if flags is not None:
        os.environ["XLA_FLAGS"] = flags


def _setup_jax():
    _fast_compile()
    import jax

    jax.config.update("jax_enable_x64", True)
    cache = os.environ.get("JKR_JAX_CACHE", os.path.join("~", ".cache", "jkr_jax"))
    if cache.lower() != "off":
        cache = os.path.expanduser(cache)
        with contextlib.suppress(OSError):
            os.makedirs(cache, exist_ok=True)
            if os.access(cache, os.W_OK):
                if not os.environ.get("JAX_COMPILATION_CACHE_DIR"):  # else the user's
                    jax.config.update("jax_compilation_cache_dir", cache)
                    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
                # and the fit's compiled programs themselves: a warm run skips tracing
                from jkr_jax._runtime import _programs

                _programs.keep_compiled_programs(os.path.join(cache, "programs"))
    return jax


def _outputs(paths, force, folder=None):
    """The command's files, checked before any work; written together or not at all."""
    from jkr_jax import io

    return io.OutputSet(paths, force=force, folder=folder)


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

    def tick():  # redraw (the elapsed time) twice a second until the job ends
        while not stop.wait(0.5):
            bar.refresh()

    remaining, started = list(names), []

    def advance():
        if started:
            bar.update(1)
        if remaining:
            started.append(remaining.pop(0))
            bar.set_description_str(started[-1])

    advance()
    ticker = threading.Thread(target=tick, daemon=True)
    ticker.start()
    try:
        yield advance
    finally:
        stop.set()
        ticker.join()
        bar.close()


@contextlib.contextmanager
def _notes(reported=()):
    """Collect library warnings and print each as one ``note:`` line afterwards.

    ``reported``: a collection filled in the block with messages the command reports
    itself (a fit's identifiability notes go into its summary), not repeated here.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        yield
    for w in caught:
        if str(w.message) not in reported:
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
        from ._commands_rheometer import parse_shift

        kwargs |= {"temperature": data["temperature"], "shift": parse_shift(shift)}
    if getattr(args, "rheology", None) is not None:  # joint fit with rheometer data
        from ._commands_rheometer import read_dma_for

        dma = read_dma_for(args.rheology, args.modulus)
        if (dma["sigma_storage"] is None) != (sigma is None):
            raise UserError(
                f"give uncertainties in both files or in neither: {args.data} "
                f"{'has' if sigma is not None else 'has no'} sigma column, {args.rheology} "
                f"{'has' if dma['sigma_storage'] is not None else 'has no'} sigma_storage/"
                "sigma_loss columns"
            )
        kwargs |= {
            "rheology": (dma["omega"], dma["storage"], dma["loss"]),
            "rheology_sigma": None if sigma is None else (dma["sigma_storage"], dma["sigma_loss"]),
            "rheology_weight": args.rheology_weight,
            "modulus": dma["modulus"],
            "poisson": 0.5 if args.poisson is None else args.poisson,
        }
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
    with _stages(args, stages) as next_stage, _notes(in_summary):
        result = jj.fit(
            V,
            G,
            contact,
            lam=args.lam,
            modes_per_decade=args.modes_per_decade,
            uncertainty=jj.Sampling(seed=args.seed) if sampled else "laplace",
            **kwargs,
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
    lines.append(_table(rows, ["tau (s)", "c", "sd"]))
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
    lines.append(_table(rows, header))
    for note in result.warnings:
        lines.append(f"note: {note}")
    return "\n".join(lines)


def demo(args) -> int:
    jax = _setup_jax()
    import numpy as np

    import jkr_jax as jj
    from jkr_jax import data, io

    outputs = _fit_outputs(os.path.join(args.out, "fit"))
    files = _outputs(outputs.values(), args.force, folder=args.out)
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

    if (args.eps_inf is None) == (args.sigma0 is None):
        raise UserError("give either --eps-inf METRES or --sigma0 PA with --E-inf PA")
    if args.sigma0 is not None and args.E_inf is None and args.rheology is None:
        raise UserError(
            "--sigma0 needs --E-inf (the reduced relaxed modulus, Pa) or --rheology DMA.csv"
        )
    stem = args.out[:-5] if args.out.endswith(".json") else args.out
    if args.out.endswith(("/", os.sep)) or os.path.isdir(args.out) or not os.path.basename(stem):
        raise UserError(
            f"--out {args.out} is a folder or has no file name; give a result file such as "
            f"{os.path.join(args.out.rstrip('/' + os.sep) or '.', 'fit.json')}"
        )
    outputs = _fit_outputs(stem)
    outputs["json"] = args.out if args.out.endswith(".json") else stem + ".json"
    files = _outputs(outputs.values(), args.force)
    table = io.read_adhesion(args.data)  # errors name the file, line and column
    _setup_jax()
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
def _is_json(path) -> bool:
    """A JSON model (by extension, or by content when the name says nothing)."""
    if path.lower().endswith(".json"):
        return True
    if os.path.splitext(path)[1].lower() in (".csv", ".inp", ".mac", ".cdb", ".txt", ".dat"):
        return False
    with contextlib.suppress(OSError):
        with open(path, "rb") as handle:
            return handle.read(64).lstrip(b"\xef\xbb\xbf \t\r\n").startswith(b"{")
    return True  # missing: the JSON reader names the file


def _model_from_args(args):
    """The creep model, and ``w``, ``eps_inf`` when the JSON is a saved fit result."""
    from jkr_jax import io

    if args.model is not None and not _is_json(args.model):
        import jkr_jax as jj

        relax = io.read_prony(
            args.model,
            modulus=args.modulus,
            poisson=args.poisson,
            E_inf=args.long_term,
            E_0=args.instantaneous,
        )
        model = jj.relaxation_to_creep(relax)
        print(
            f"{args.model}: {relax.E.size}-term relaxation Prony series ({relax.modulus} "
            f"modulus, poisson {relax.poisson}, M_inf {float(relax.E_inf):.6g} Pa) -> creep "
            f"Prony, E_inf* {float(model.E_inf):.6g} Pa, k {float(model.k):.4g}"
        )
        return model, {}
    if args.model is not None:
        spec = io.read_json(args.model)
        model = io.model_from_dict(spec, where=args.model)  # checks every field
        fitted = {}
        if spec.get("format") == io.FIT_FORMAT:
            fitted = {"w": float(spec["w"]), "eps_inf": float(spec["eps_inf"])}
            fitted["zone"] = io.zone_of(spec, where=args.model)
        return model, fitted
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
    files = contextlib.nullcontext()
    if args.out:
        png = os.path.splitext(args.out)[0] + ".png"
        files = _outputs([args.out, png], args.force)
    model, fitted = _model_from_args(args)
    if args.eps0 is None and args.eps_inf is None and "eps_inf" in fitted:
        args.eps_inf = fitted["eps_inf"]  # a fit result knows its length scale
    length = {"eps_inf": args.eps_inf} if args.eps_inf is not None else {"eps0": args.eps0 or 1.0}
    zone = args.zone or fitted.get("zone", "double-hertz")  # a fit result knows its zone
    V = np.logspace(math.log10(args.vmin), math.log10(args.vmax), args.points)
    table = {"velocity": V}
    chunk = 4096
    with _progress(args, total=2 * V.size, desc="sweep", unit="V") as bar:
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
        with files:
            io.write_table(
                args.out,
                table,
                comments=[units, f"model: {io.model_to_dict(model)}", f"zone: {zone}"],
                force=args.force,
            )
            plot.sweep(table, path=png, force=args.force)
        print(f"\nwrote {args.out}, {png}")
    return 0


# ---------------------------------------------------------------------- reduce
def reduce_command(args) -> int:
    import numpy as np

    import jkr_jax as jj
    from jkr_jax import io

    files = _outputs([args.out], args.force)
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
                with _notes():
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
                raise UserError(_at_line(path, error, t["_lines"][moving])) from None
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
            raise UserError(_at_line(path, error, t["_lines"])) from None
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


def _at_line(path, error, lines):
    """A library error about sample ``i`` of a column, as the file line it came from."""
    index = getattr(error, "index", None)
    name = getattr(error, "name", None)
    if index is not None and name is not None and len(index) == 1 and index[0] < len(lines):
        value = getattr(error, "value", None)
        detail = str(error).split("; ", 1)[0]  # the rule, without "got name[i] = ..."
        shown = "" if value is None else f": got {value!r}"
        return f"{path}, line {lines[index[0]]}, column {name!r}: {detail}{shown}"
    return f"{path}: {error}"


# ---------------------------------------------------------------------- simulate
def simulate(args) -> int:
    _setup_jax()
    import numpy as np

    import jkr_jax as jj
    from jkr_jax import io, plot

    png = os.path.splitext(args.out)[0] + ".png"
    files = _outputs([args.out, png], args.force)
    if args.E_inf is None:
        args.E_inf = 1e6
    model, fitted = _model_from_args(args)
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
    with _progress(args, total=1, desc="simulate", unit="cycle") as bar:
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
    _setup_jax()
    from jkr_jax import io, paper, plot

    if not 0 < args.k <= 1:
        raise UserError(f"--k must lie in (0, 1], got {args.k}")
    names = {n: os.path.join(args.out, f"figure_{n}") for n in paper.FIGURES}
    paths = [p + ext for p in names.values() for ext in (".png", ".csv")]
    written = []
    with _outputs(paths, args.force, folder=args.out):
        for number in _progress(args, iterable=list(paper.FIGURES), desc="figures", unit="fig"):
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
