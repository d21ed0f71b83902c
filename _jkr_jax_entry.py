"""The ``jkr-jax`` console script.

It lives outside the package so that a Ctrl-C while ``jkr_jax`` (and with it JAX) is
being imported, in the first seconds, prints one line and exits with status 130
instead of a traceback; `jkr_jax.cli.main` handles every later moment itself.
"""

import gc
import sys


def main() -> None:
    try:
        from jkr_jax.cli import main as run

        code = run()
    except KeyboardInterrupt:
        print("jkr-jax: interrupted (nothing written)", file=sys.stderr)
        code = 130
    exit_quickly(code)


def exit_quickly(code) -> None:
    """Exit, sparing the interpreter's last garbage collection over JAX's and
    matplotlib's objects: ``gc.freeze()`` moves them out of its reach.  That pass was
    0.5 s of a 4.5 s warm ``jkr-jax demo`` (0.26 s after a bare ``import jax``, 0.04 s
    frozen).  The command's files are closed and written by then; the exit handlers
    and module teardown still run."""
    gc.freeze()
    sys.exit(code)


if __name__ == "__main__":  # pragma: no cover
    main()
