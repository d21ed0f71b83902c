"""What the commands of ``jkr-jax`` share: one-line user errors, JAX's set-up for a
command's process, outputs written together, progress, notes, printed tables, the
argument types and argument groups, and the inputs several commands read (models,
shift laws, DMA tables).

Heavy imports (jax, the library, matplotlib) happen inside the functions, so
``jkr-jax --help`` is instant.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import re
import sys
import threading
import warnings

from .._runtime._checks import show
from .._runtime._xla import fast_options

DEMO_DATA = "adhesion.csv"


class UserError(ValueError):
    """A mistake in the command line or its files: reported in one line."""


def compile_flags(flags: str, jaxlib_version: str, setting: str) -> str | None:
    """``XLA_FLAGS`` for a command's process, or None to leave them as they are: each
    fast-compiling CPU flag (`jkr_jax._runtime._xla.FAST_CPU_COMPILE`, measured there) that the
    user's flags do not set, unless ``setting`` (``$JKR_JAX_XLA``) is ``default`` or this
    jaxlib is not known to have them.  The command line is a process of its own, so it
    sets them for the whole process; library calls get them per program."""
    added = [f"--{name}={value}" for name, value in fast_options(flags, jaxlib_version, setting)]
    return " ".join([flags.strip(), *added]).strip() if added else None


def fast_compile():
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


def setup_jax():
    fast_compile()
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


def output_set(paths, force, folder=None):
    """The command's files, checked before any work; written together or not at all."""
    from jkr_jax import io

    return io.OutputSet(paths, force=force, folder=folder)


def progress_bar(args, **kwargs):
    from tqdm.auto import tqdm

    return tqdm(disable=args.quiet, file=sys.stderr, leave=False, **kwargs)


@contextlib.contextmanager
def stage_progress(args, names):
    """A progress bar over the named stages of a job, its clock ticking while one runs.

    (A per-iteration bar would need a host callback inside the compiled fit, and JAX
    does not cache such a computation on disk: reruns would compile again.)
    """
    bar = progress_bar(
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
def printed_notes(reported=()):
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


def text_table(rows, header):
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]
    lines = ["  ".join(h.rjust(n) for h, n in zip(header, widths))]
    lines += ["  ".join(c.rjust(n) for c, n in zip(r, widths)) for r in rows]
    return "\n".join(lines)


def is_json(path) -> bool:
    """A JSON model (by extension, or by content when the name says nothing)."""
    if path.lower().endswith(".json"):
        return True
    if os.path.splitext(path)[1].lower() in (".csv", ".inp", ".mac", ".cdb", ".txt", ".dat"):
        return False
    with contextlib.suppress(OSError):
        with open(path, "rb") as handle:
            return handle.read(64).lstrip(b"\xef\xbb\xbf \t\r\n").startswith(b"{")
    return True  # missing: the JSON reader names the file


def model_from_args(args):
    """The creep model, and ``w``, ``eps_inf`` when the JSON is a saved fit result."""
    from jkr_jax import io

    if args.model is not None and not is_json(args.model):
        import jkr_jax as jj

        with printed_notes():  # an implausible modulus is read, with a note
            relax = io.read_prony(
                args.model,
                modulus=args.modulus,
                poisson=args.poisson,
                E_inf=args.long_term,
                E_0=args.instantaneous,
                material=args.material,
                temperature=args.card_temperature,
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


def require_length(args, model, fitted) -> None:
    """Refuse a model in physical units (E_inf* not 1) with no length scale: ``eps0 = 1``
    would then mean a cohesive zone of one metre (a fit result brings its own)."""
    given = getattr(args, "eps_inf", None) is not None or getattr(args, "eps0", None) is not None
    E_inf = float(model.E_inf)
    if not given and "eps_inf" not in fitted and E_inf != 1.0:
        raise UserError(
            f"the model's E_inf* = {E_inf:.4g} Pa is in physical units: give --eps-inf M "
            "(the cohesive-zone size at E_inf*, e.g. 1e-6); without it eps0 = 1 would be a "
            "zone of one metre"
        )


def at_line(path, error, lines):
    """A library error about sample ``i`` of a column, as the file line it came from."""
    index = getattr(error, "index", None)
    name = getattr(error, "name", None)
    if index is not None and name is not None and len(index) == 1 and index[0] < len(lines):
        value = getattr(error, "value", None)
        detail = str(error).split("; ", 1)[0]  # the rule, without "got name[i] = ..."
        shown = "" if value is None else f": got {value!r}"
        return f"{path}, line {lines[index[0]]}, column {name!r}: {detail}{shown}"
    return f"{path}: {error}"


def output_stem(out, suffix, example):
    stem = out[: -len(suffix)] if out.lower().endswith(suffix) else out
    if out.endswith(("/", os.sep)) or os.path.isdir(out) or not os.path.basename(stem):
        raise UserError(f"--out {out} is a folder or has no file name; give e.g. {example}")
    return stem


def read_dma_for(path, args, *, sweeps: str = "one"):
    """DMA data of a command (``--modulus``, ``--columns``, ``--temperature-tolerance``):
    what was read is said on stdout, what was assumed, sorted or merged as notes.
    ``sweeps="one"``: a file of several temperatures is refused (shift it first);
    ``"many"``: a temperature column is required (``master``)."""
    from jkr_jax import io

    columns = getattr(args, "columns", None)
    table = io.read_dma(
        path,
        modulus=args.modulus,
        columns=None if columns is None else [c.strip() for c in columns.split(",")],
        temperature_tolerance=getattr(args, "temperature_tolerance", None),
    )
    T = table["temperature"]
    n_sweeps = len(table["sweeps"])
    if sweeps == "one" and T is not None and n_sweeps > 1:
        raise UserError(
            f"{path} holds sweeps at {n_sweeps} temperatures: shift them onto "
            "one master curve first (jkr-jax master DATA --T-ref T --out MASTER.csv)"
        )
    if sweeps == "many" and T is None:
        raise UserError(f"{path}: no temperature column (T or temperature, °C)")
    if not getattr(args, "quiet", False):
        kind = {"E": "Young's", "G": "shear"}[table["modulus"]]
        print(
            f"read {path} ({table['format']}): {table['omega'].size} points, {kind} moduli"
            + (f", {n_sweeps} sweep(s)" if T is not None else "")
        )
        for sweep in table["sweeps"] if n_sweeps > 1 or sweeps == "many" else ():
            print(
                f"  sweep at {sweep['T']:g} °C: {sweep['points']} points, measured "
                f"{sweep['mean']:.6g} ± {sweep['spread'] / 2:.2g} °C"
            )
    for note in table["notes"]:
        print(f"note: {path}: {note}", file=sys.stderr)
    return table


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


def parse_positive_float(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {show(text)}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be positive and finite, got {text}")
    return value


def parse_float(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {show(text)}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text}")
    return value


def parse_float_list(text):
    return [parse_float(part) for part in text.split(",") if part.strip()]


def parse_fraction(text):
    value = parse_positive_float(text)
    if not value < 1:
        raise argparse.ArgumentTypeError(f"must lie in (0, 1), got {text}")
    return value


def parse_integer(text):
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {show(text)}") from None


def parse_steps(text):
    value = parse_integer(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {value}")
    return value


def parse_points(text):
    value = parse_integer(text)
    if value < 2:
        raise argparse.ArgumentTypeError(f"need at least 2 points, got {value}")
    return value


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors and negative numbers in any notation as values."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # `--eps-inf -1e-6` is a (bad) value, not an unknown option: argparse's own
        # pattern knows only -1 and -1.5.  (Our option names never look like numbers.)
        self._negative_number_matcher = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")

    def error(self, message):
        """``PROG: error: MESSAGE (see PROG --help)`` on one line, status 2 (no usage)."""
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def write_creep_csv(path, psi: dict, force: bool) -> None:
    """The ψ(t) band of a saved fit (its ``"psi"`` entry) as a CSV table."""
    from jkr_jax import io

    creep = {
        "t": psi["t"],
        "psi": psi["value"],
        "psi_lower": psi["lower"],
        "psi_upper": psi["upper"],
    }
    io.write_table(path, creep, comments=["t s, psi = phi(t)/phi(inf)"], force=force)


def history_arguments(p, prefix: str = "") -> None:
    """--control, --times and --values: an imposed history (``prefix`` starts each help,
    e.g. the option they go with)."""
    p.add_argument(
        "--control",
        choices=["displacement", "load"],
        default="displacement",
        help=f"{prefix}what the history imposes (displacement)",
    )
    p.add_argument(
        "--times", type=parse_float_list, help=f"{prefix}history knots, s, comma separated"
    )
    p.add_argument(
        "--values",
        type=parse_float_list,
        help=f"{prefix}penetration (m) or force (N) at the knots, comma separated; write "
        "--values=-1e-6,... when the first is negative",
    )


def zone_argument(p, default_note="double-hertz"):
    """--zone: the cohesive zone of the adhesion model."""
    p.add_argument(
        "--zone",
        choices=["double-hertz", "dugdale"],
        help=f"cohesive zone: double-hertz (the paper's) or dugdale (default {default_note})",
    )


def model_arguments(p, *, k, E_inf):
    """--model FILE (JSON, or a relaxation Prony table or FE card), or a three-element
    solid from --k, --T, --E-inf."""
    p.add_argument(
        "--model",
        metavar="FILE",
        help="creep model or saved fit result (JSON), or a relaxation Prony series: CSV "
        "table (tau, E_i|G_i|g_i), ANSYS TB,PRONY or Abaqus *VISCOELASTIC card",
    )
    p.add_argument(
        "--modulus",
        choices=["E", "G"],
        help="Prony file: kind of its moduli when the file does not say (E)",
    )
    p.add_argument(
        "--poisson", type=float, help="Prony file: Poisson ratio when the file gives none (0.5)"
    )
    p.add_argument(
        "--instantaneous",
        type=parse_positive_float,
        metavar="PA",
        help="Prony file with normalised terms: instantaneous modulus, Pa",
    )
    p.add_argument(
        "--long-term",
        dest="long_term",
        type=parse_positive_float,
        metavar="PA",
        help="Prony file with normalised terms: long-term modulus, Pa",
    )
    p.add_argument(
        "--material",
        help="FE card holding several materials: which (ANSYS number, Abaqus NAME)",
    )
    p.add_argument(
        "--card-temperature",
        dest="card_temperature",
        type=float,
        help="ANSYS table given at several temperatures (TBTEMP): which, °C",
    )
    p.add_argument(
        "--k", type=parse_positive_float, default=k, help=f"three-element E_inf/E_0 ({k})"
    )
    p.add_argument(
        "--T", type=parse_positive_float, default=1.0, help="three-element creep time, s (1)"
    )
    p.add_argument("--E-inf", dest="E_inf", type=parse_positive_float, help=E_inf)


def rheometer_arguments(p):
    """--modulus, --poisson, --columns and --temperature-tolerance of rheometer data."""
    p.add_argument(
        "--modulus",
        choices=["E", "G"],
        help="kind of the moduli when the columns do not say (E: Young's; G: shear)",
    )
    p.add_argument("--poisson", type=float, help="Poisson ratio (0.5)")
    p.add_argument(
        "--columns",
        help="names of the columns of a DMA file without a header row, comma separated "
        "(pyReSpect's omega G' G'': omega,Gp,Gpp)",
    )
    p.add_argument(
        "--temperature-tolerance",
        dest="temperature_tolerance",
        type=float,
        help="temperatures (°C) this close to a neighbour are one sweep, where the file "
        "does not name its sweeps (0.5)",
    )


def parse_lam(value):
    if value in ("auto", "gcv", "evidence"):
        return value
    try:
        lam = float(value)
    except ValueError:
        raise UserError(
            f"--lam must be auto, gcv, evidence or a number >= 0, got {show(value)}"
        ) from None
    if not lam >= 0 or not math.isfinite(lam):
        raise UserError(f"--lam must be >= 0 and finite, got {value}")
    return lam


def fit_knobs(p, modes_per_decade, *, sampling: bool = True):
    """--lam, --modes-per-decade and, where the fit can draw from its posterior
    (``sampling``), --uncertainty and --seed of a fitting command."""
    p.add_argument(
        "--lam",
        default="auto",
        help="smoothness weight: auto (evidence), gcv or a number (default auto)",
    )
    p.add_argument(
        "--modes-per-decade",
        type=parse_positive_float,
        default=modes_per_decade,
        help=f"retardation-time grid density (default {modes_per_decade:g})",
    )
    if not sampling:  # rheology's bands are Laplace's: no option that would be ignored
        return
    p.add_argument(
        "--uncertainty",
        choices=["laplace", "sample"],
        default="laplace",
        help="bands from the Laplace approximation with the smoothing bias (default) "
        "or from NUTS posterior draws, lambda integrated over its posterior (slower; "
        "R-hat and ESS are printed)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the posterior sampler (0)")


def adhesion_unit_arguments(p) -> None:
    """``--w`` and ``--angle``: G_eff in J/m² and the peel force per width."""
    p.add_argument(
        "--w",
        type=parse_positive_float,
        help="adhesion energy w, J/m^2 (a fit result's by default): adds G_eff in J/m^2",
    )
    p.add_argument(
        "--angle",
        type=float,
        help="peel angle, degrees (needs a w): adds the peel force per width G/(1 - cos angle)",
    )


def adhesion_w(args, fitted) -> float | None:
    """The w of ``--w`` or of a fit result, checked with ``--angle`` (None without one)."""
    w = args.w if args.w is not None else fitted.get("w")
    if args.angle is not None:
        if w is None:
            raise UserError("--angle needs --w (J/m^2) or a fit result's w: G = w g_eff")
        if not 0.0 < args.angle <= 180.0:
            raise UserError(f"--angle must lie in (0, 180] degrees, got {args.angle:g}")
    return w


def peel_force_per_width(G, angle: float):
    """``F/b = G/(1 − cos θ)`` (N/m) of a peel at ``angle`` degrees (Rivlin)."""
    return G / (1.0 - math.cos(math.radians(angle)))


def length_label(length: dict, given: bool) -> str:
    """What the plots say of the length scale: ``eps_inf = 1e-06 m`` (or the
    dimensionless default's ``eps0 = 1``)."""
    ((name, value),) = length.items()
    return f"{name} = {value:.3g} m" if given else f"{name} = {value:g} (V in {name}/T units)"
