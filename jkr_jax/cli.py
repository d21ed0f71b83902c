"""The ``jkr-jax`` command line (``jkr-jax COMMAND --help`` for each command).

* ``demo``      fit the bundled G(V) dataset: summary, JSON, CSV curves and PNG plots;
* ``sweep``     forward model: G_eff, dwell time, zone size, coupling versus V;
* ``fit``       a G(V) CSV -> fitted w, k and spectrum with uncertainties (JSON + plots);
* ``reduce``    a raw JKR record (t, a, F) or peel forces -> the G(V) CSV ``fit`` reads;
* ``simulate``  a viscoelastic JKR loading-unloading cycle -> CSV and hysteresis plot;
* ``figures``   the seed paper's figures 3-7 (three-element model, k = 0.01);
* ``rheology``  DMA storage and loss moduli -> a spectrum with bands (JSON, plots, FE card);
* ``master``    DMA sweeps at several temperatures -> shift factors and a master curve;
* ``compare``   one material's G_eff(V) under each crack-tip theory (CSV and plot).

The command line computes in float64 (it enables JAX's x64 mode for its own process; the
library never changes JAX's configuration) and keeps JAX's compilation cache in
``~/.cache/jkr_jax`` (or ``$JKR_JAX_CACHE``; ``JKR_JAX_CACHE=off`` disables it) so a second
run skips most compilation; on CPU it compiles with XLA's classic emitters and LLVM's
optimisation level 1, which build the library's programs 40-50 % faster than XLA's
defaults at the same run times (``JKR_JAX_XLA=default`` keeps XLA's defaults; see
`jkr_jax._commands.compile_flags`).  User mistakes print one line
``jkr-jax CMD: error: ...`` and exit with status 2; outputs are written atomically and
never replace a file unless ``--force``.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys

from ._commands import (
    UserError,
    demo,
    figures,
    fit_command,
    reduce_command,
    simulate,
    sweep,
)
from ._commands_rheometer import master_command, rheology_command
from ._commands_theories import compare
from ._inverse import MODES_PER_DECADE
from ._runtime._checks import show


# ---------------------------------------------------------------------- argument types
def _positive_float(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {show(text)}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be positive and finite, got {text}")
    return value


def _float(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {show(text)}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text}")
    return value


def _float_list(text):
    return [_float(part) for part in text.split(",") if part.strip()]


def _fraction(text):
    value = _positive_float(text)
    if not value < 1:
        raise argparse.ArgumentTypeError(f"must lie in (0, 1), got {text}")
    return value


def _integer(text):
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {show(text)}") from None


def _steps(text):
    value = _integer(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {value}")
    return value


def _points(text):
    value = _integer(text)
    if value < 2:
        raise argparse.ArgumentTypeError(f"need at least 2 points, got {value}")
    return value


# ---------------------------------------------------------------------- the parser
class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and negative numbers in any notation as values."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # `--eps-inf -1e-6` is a (bad) value, not an unknown option: argparse's own
        # pattern knows only -1 and -1.5.  (Our option names never look like numbers.)
        self._negative_number_matcher = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")

    def error(self, message):
        """``PROG: error: MESSAGE (see PROG --help)`` on one line, status 2 (no usage)."""
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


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
        type=_positive_float,
        metavar="PA",
        help="Prony file with normalised terms: instantaneous modulus, Pa",
    )
    p.add_argument(
        "--long-term",
        dest="long_term",
        type=_positive_float,
        metavar="PA",
        help="Prony file with normalised terms: long-term modulus, Pa",
    )
    p.add_argument("--k", type=_positive_float, default=k, help=f"three-element E_inf/E_0 ({k})")
    p.add_argument("--T", type=_positive_float, default=1.0, help="three-element creep time, s (1)")
    p.add_argument("--E-inf", dest="E_inf", type=_positive_float, help=E_inf)


def rheometer_arguments(p):
    """--modulus and --poisson of the rheometer data."""
    p.add_argument(
        "--modulus",
        choices=["E", "G"],
        help="kind of the moduli when the columns do not say (E: Young's; G: shear)",
    )
    p.add_argument("--poisson", type=float, help="Poisson ratio (0.5)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="jkr-jax",
        description="Effective adhesion of elastomer contacts from their creep function "
        "(Barthel & Fretigny 2009): forward model, fits, JKR cycles, the paper's figures.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--force", action="store_true", help="overwrite existing output files")
    common.add_argument("--quiet", action="store_true", help="no progress bars")

    def fit_knobs(p, modes_per_decade):
        p.add_argument(
            "--lam",
            default="auto",
            help="smoothness weight: auto (evidence), gcv or a number (default auto)",
        )
        p.add_argument(
            "--modes-per-decade",
            type=_positive_float,
            default=modes_per_decade,
            help=f"retardation-time grid density (default {modes_per_decade:g})",
        )
        p.add_argument(
            "--uncertainty",
            choices=["laplace", "sample"],
            default="laplace",
            help="bands from the Laplace approximation with the smoothing bias (default) "
            "or from NUTS posterior draws, lambda integrated over its posterior (slower; "
            "R-hat and ESS are printed)",
        )
        p.add_argument("--seed", type=int, default=0, help="seed of the posterior sampler (0)")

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
    zone_argument(p, "a fit result's, else double-hertz")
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
        type=_positive_float,
        default=1.0,
        help="weight of the rheometer residuals in the joint fit (1)",
    )
    rheometer_arguments(p)
    zone_argument(p)
    fit_knobs(p, MODES_PER_DECADE)
    p.set_defaults(func=fit_command)

    p = sub.add_parser(
        "rheology",
        parents=[common],
        help="a spectrum from DMA data -> JSON + plots",
        description="Fit a retardation spectrum (and the relaxed modulus) to storage and "
        "loss moduli: DATA.csv with columns f [Hz] or omega [rad/s], E_stor/E_loss (or "
        "G_stor/G_loss, or storage/loss) [Pa], optional sigma_storage, sigma_loss; a units "
        "row as pyvisco writes is accepted.  Writes R.json (a model for sweep/simulate "
        "--model), R.png and, with --card, the relaxation series as an FE card.",
    )
    p.add_argument("data", help="the DMA CSV file (one temperature)")
    p.add_argument("--out", required=True, metavar="R.json", help="result file")
    p.add_argument(
        "--card", metavar="FILE", help="also write the relaxation series: .inp, .mac or .csv"
    )
    rheometer_arguments(p)
    fit_knobs(p, 3.0)
    p.set_defaults(func=rheology_command)

    p = sub.add_parser(
        "master",
        parents=[common],
        help="time-temperature superposition of DMA sweeps -> master curve",
        description="Shift DMA sweeps at several temperatures (DATA.csv as for rheology, "
        "with a column T [C]) onto one master curve at --T-ref.  Writes MASTER.csv (reduced "
        "frequencies: an input of rheology and fit --rheology), MASTER_shift.csv (log10 "
        "a_T and sd per temperature) and MASTER.png.",
    )
    p.add_argument("data", help="the DMA CSV file (sweeps at several temperatures)")
    p.add_argument("--T-ref", dest="T_ref", type=float, required=True, help="reference T, C")
    p.add_argument("--shift", choices=["wlf", "arrhenius", "free"], default="wlf")
    p.add_argument("--out", required=True, metavar="MASTER.csv", help="master curve file")
    rheometer_arguments(p)
    p.set_defaults(func=master_command)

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
    model_arguments(p, k=0.1, E_inf="reduced relaxed modulus, Pa (1e6)")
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
    p.add_argument(
        "--fast-tolerance",
        dest="fast_tolerance",
        type=_fraction,
        default=1e-4,
        help="G within this fraction of its fast limit puts the edge on its fast branch (1e-4)",
    )
    p.add_argument(
        "--rtol",
        type=_fraction,
        default=1e-8,
        help="relative step tolerance on ln a (1e-8; atol is 1e-2 rtol)",
    )
    p.add_argument(
        "--max-steps",
        dest="max_steps",
        type=_steps,
        default=20_000,
        help="ODE step budget per segment (20000)",
    )
    zone_argument(p, "a fit result's, else double-hertz")
    p.add_argument("--out", default="cycle.csv", help="CSV to write (and a .png beside it)")
    p.set_defaults(func=simulate)

    p = sub.add_parser(
        "compare",
        parents=[common],
        help="one material's G_eff(V) under each crack-tip theory",
        description="G_eff/w versus V for receding and growing contacts under the "
        "double-Hertz zone (the paper), the Dugdale zone, Persson-Brener (receding) and "
        "the creep-function approximation (p = 1/3, 1/4), for a JSON model or fit result "
        "(--model) or a three-element solid (--k, --T).  Writes DIR/compare.csv and "
        "DIR/compare.png.",
    )
    model_arguments(p, k=0.01, E_inf="reduced relaxed modulus, Pa (1)")
    p.add_argument(
        "--eps-inf",
        dest="eps_inf",
        type=_positive_float,
        help="cohesive-zone size at E_inf, m (a fit result's, else k: eps0 = 1)",
    )
    p.add_argument(
        "--a0",
        type=_positive_float,
        help="Persson-Brener's slow crack-tip size, m (default 2 pi eps_inf: the same "
        "length in the dwell-time equation)",
    )
    p.add_argument("--vmin", type=_positive_float, default=1e-4, help="lowest V (1e-4)")
    p.add_argument("--vmax", type=_positive_float, default=1e4, help="highest V (1e4)")
    p.add_argument("--points", type=_points, default=61, help="number of velocities (61)")
    p.add_argument("--out", default="jkr-jax-compare", help="output folder")
    p.set_defaults(func=compare)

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
            f"--lam must be auto, gcv, evidence or a number >= 0, got {show(value)}"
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
        print(f"jkr-jax {args.command}: error: {_one_line(error)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"jkr-jax {args.command}: interrupted (nothing written)", file=sys.stderr)
        return 130


def _one_line(error) -> str:
    """The first meaningful line of an error (Equinox's runtime errors put a note about
    the stack first; a user needs the message)."""
    lines = [line.strip() for line in str(error).strip().splitlines() if line.strip()]
    lines = [line for line in lines if not line.startswith(("Above is the stack", "-----"))]
    noise = ("equinox", "eqx.", "JAX_TRACEBACK", "EQX_ON_ERROR", "jax.", "traceback")
    useful = [line for line in lines if not any(word in line for word in noise)]
    text = (useful or lines or [type(error).__name__])[0]
    return text if len(text) <= 400 else text[:397] + "..."


if __name__ == "__main__":  # pragma: no cover
    from _jkr_jax_entry import exit_quickly

    exit_quickly(main())
