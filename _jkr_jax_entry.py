"""The ``jkr-jax`` console script.

It lives outside the package so that a Ctrl-C while ``jkr_jax`` (and with it JAX) is
being imported, in the first seconds, prints one line and exits with status 130
instead of a traceback; `jkr_jax.cli.main` handles every later moment itself.
"""

import sys


def main() -> None:
    try:
        from jkr_jax.cli import main as run

        code = run()
    except KeyboardInterrupt:
        print("jkr-jax: interrupted (nothing written)", file=sys.stderr)
        code = 130
    sys.exit(code)


if __name__ == "__main__":  # pragma: no cover
    main()
