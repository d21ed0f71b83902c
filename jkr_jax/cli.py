"""The ``jkr-jax`` command line.

``jkr-jax demo`` prints the effective adhesion energy versus contact-edge velocity of
the paper's three-element material (k = 0.01) for receding and growing contacts.
The command line computes in float64 (it enables JAX's x64 mode for its own process;
the library itself never changes JAX's configuration).
"""

import argparse
import os
import sys
import tempfile


def _positive_float(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be positive and finite, got {text}")
    return value


def _points(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 2:
        raise argparse.ArgumentTypeError(f"need at least 2 points, got {value}")
    return value


def _write_atomically(path, text, force):
    if os.path.exists(path) and not force:
        raise FileExistsError(f"{path} exists; pass --force to overwrite it")
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=".jkr-jax-", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as handle:
            handle.write(text)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def demo(args) -> int:
    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import numpy as np

    import jkr_jax as jj

    if not 0 < args.k <= 1:
        raise ValueError(f"--k must lie in (0, 1], got {args.k}")
    if not args.vmin < args.vmax:
        raise ValueError(f"--vmin ({args.vmin}) must be below --vmax ({args.vmax})")
    model = jj.ThreeElement(jnp.asarray(args.k), jnp.asarray(1.0))
    V = jnp.logspace(np.log10(args.vmin), np.log10(args.vmax), args.points)
    rows = {"V T/eps0": np.asarray(V)}
    for contact in ("receding", "growing"):
        r = jj.edge_response(model, V, eps0=1.0, contact=contact)
        if not bool(jnp.all(r.converged)):
            raise RuntimeError("the dwell-time solve did not converge")
        rows[f"G/w {contact}"] = np.asarray(r.g_eff)
        rows[f"t_r/T {contact}"] = np.asarray(r.dwell_time)
        rows[f"eps/eps0 {contact}"] = np.asarray(r.zone_size)
    rows["C E_inf/2 growing"] = np.asarray(
        jj.coupling(model, V, eps0=1.0, contact="growing") * model.E_inf / 2
    )
    names = list(rows)
    print(
        f"Effective adhesion of a three-element solid, k = {args.k:g} "
        "(Barthel & Fretigny 2009, Eq_Effective_Adhesion_Receding/_Growing)"
    )
    print("velocities in units of eps0/T; G/w -> 1 slow, 1/k (receding) or k (growing) fast\n")
    shown = ["V T/eps0", "G/w receding", "G/w growing", "t_r/T receding", "eps/eps0 receding"]
    print("".join(f"{n:>19}" for n in shown))
    for i in range(args.points):
        print("".join(f"{rows[n][i]:19.6g}" for n in shown))
    if args.csv:
        lines = [",".join(n.replace(" ", "_").replace("/", "_over_") for n in names)]
        lines += [",".join(f"{rows[n][i]:.17g}" for n in names) for i in range(args.points)]
        _write_atomically(args.csv, "\n".join(lines) + "\n", args.force)
        print(f"\nwrote {args.csv}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="jkr-jax",
        description="Effective adhesion of elastomer contacts from their creep function.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser(
        "demo",
        help="G_eff versus velocity for the paper's three-element model (k = 0.01)",
        description="Print G_eff/w, dwell time and cohesive-zone size versus V T/eps0 "
        "for a three-element solid, for receding and growing contacts.",
    )
    p.add_argument("--k", type=_positive_float, default=0.01, help="E_inf/E_0 (default 0.01)")
    p.add_argument("--vmin", type=_positive_float, default=1e-4, help="lowest V T/eps0")
    p.add_argument("--vmax", type=_positive_float, default=1e4, help="highest V T/eps0")
    p.add_argument("--points", type=_points, default=17, help="number of velocities")
    p.add_argument("--csv", metavar="PATH", help="also write every column to this CSV file")
    p.add_argument("--force", action="store_true", help="overwrite an existing --csv file")
    p.set_defaults(func=demo)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except BrokenPipeError:  # e.g. `jkr-jax demo | head`: the reader left, not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except (ValueError, FileExistsError, OSError, RuntimeError) as error:
        print(f"jkr-jax {args.command}: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
