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
`jkr_jax._commands._shared.compile_flags`).  User mistakes print one line
``jkr-jax CMD: error: ...`` and exit with status 2; outputs are written atomically and
never replace a file unless ``--force``.
"""

from __future__ import annotations

import argparse
import os
import sys

from ._commands import _adhesion as adhesion
from ._commands import _rheometer as rheometer
from ._commands import _theories as theories
from ._commands._shared import Parser, parse_lam


def build_parser() -> argparse.ArgumentParser:
    """The ``jkr-jax`` parser: each module of `jkr_jax._commands` adds its commands."""
    parser = Parser(
        prog="jkr-jax",
        description="Effective adhesion of elastomer contacts from their creep function "
        "(Barthel & Fretigny 2009): forward model, fits, JKR cycles, the paper's figures.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--force", action="store_true", help="overwrite existing output files")
    common.add_argument("--quiet", action="store_true", help="no progress bars")

    for commands in (adhesion, rheometer, theories):
        commands.add_commands(sub, common)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if hasattr(args, "lam"):
            args.lam = parse_lam(args.lam)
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
