"""XLA's compile settings for this library's programs on the CPU.

Three options (`FAST_CPU_COMPILE`): XLA's classic CPU emitters instead of its fusion
emitters, LLVM's optimisation level 1 instead of 2, and no ``tree_reduction_rewriter``
pass (which splits every reduction of more than 32 elements into two kernels that fuse
with nothing: the sums over a spectrum's modes).  Together they make this library's
programs compile faster at the same run times.  Forward results are the same up to the
order of summation (last bits where more than 32 terms are summed); a fit's optimiser
may take other steps in the last bits and ends within its tolerance.  Why each option
was chosen, with the measurements, is in the bodies of the commits that set them
(``git log -- jkr_jax/_runtime/_xla.py jkr_jax/_xla.py``).

The command line is a process of its own and sets them as ``XLA_FLAGS``
(`jkr_jax._commands._shared.compile_flags`), as do the tests (``tests/conftest.py``).
Library calls get them per program instead (`fast_jit`, and the stored programs of
`jkr_jax._runtime._programs`), through ``jax.jit``'s ``compiler_options``: a user's
process keeps its own XLA flags, and a flag the user's ``XLA_FLAGS`` sets is left as the
user set it.  ``JKR_JAX_XLA=default`` turns them all off.  XLA rejects an option it does
not know, so they are given only to jaxlib releases known to have them
(`FAST_CPU_COMPILE_JAXLIB`), and only on the CPU.
"""

import functools
import os
import re

FAST_CPU_COMPILE = (
    ("xla_cpu_use_fusion_emitters", "false"),
    ("xla_backend_optimization_level", "1"),
    ("xla_disable_hlo_passes", "tree_reduction_rewriter"),
)
FAST_CPU_COMPILE_JAXLIB = ((0, 6), (0, 10))  # first and last (major, minor) checked


def fast_options(flags: str, jaxlib_version: str, setting: str) -> tuple:
    """The fast-compiling CPU settings (`FAST_CPU_COMPILE`) that the XLA flags
    ``flags`` do not set: none if ``setting`` (``$JKR_JAX_XLA``) is ``default`` or this
    jaxlib is not known to have them."""
    if setting.strip().lower() == "default":
        return ()
    match = re.match(r"(\d+)\.(\d+)", jaxlib_version)
    first, last = FAST_CPU_COMPILE_JAXLIB
    if match is None or not first <= (int(match[1]), int(match[2])) <= last:
        return ()
    return tuple((name, value) for name, value in FAST_CPU_COMPILE if name not in flags)


@functools.cache
def compiler_options() -> dict | None:
    """``compiler_options`` for this library's top-level programs in this process (the
    settings `fast_options` gives on the CPU backend), or None.  Read once: XLA reads
    its flags once too, when its backend starts."""
    from importlib.metadata import PackageNotFoundError, version

    import jax

    if jax.default_backend() != "cpu":
        return None
    try:
        jaxlib = version("jaxlib")
    except PackageNotFoundError:
        return None
    options = fast_options(
        os.environ.get("XLA_FLAGS", ""), jaxlib, os.environ.get("JKR_JAX_XLA", "")
    )

    def typed(value):
        return {"true": True, "false": False}.get(value, int(value) if value.isdigit() else value)

    return {name: typed(value) for name, value in options} or None


_NESTED = "`compiler_options` can only be passed to top-level"


@functools.cache
def _staging_tracers() -> tuple:
    """The tracers of a program being staged (inside ``jit``, ``grad``'s linearisation),
    where JAX refuses compiler options; every tracer where this JAX has other names."""
    import jax

    try:
        from jax._src.interpreters.partial_eval import DynamicJaxprTracer, JaxprTracer
    except ImportError:
        return (jax.core.Tracer,)
    return (DynamicJaxprTracer, JaxprTracer)


FALLBACKS = [0]  # calls that were refused the options and traced again (tests read it)


def _staged(x) -> bool:
    """Whether ``x`` is, or wraps, a tracer of a program being staged: under
    ``jit(grad(f))`` an argument is a linearisation (or batching) tracer around one."""
    import jax

    staging = _staging_tracers()
    while isinstance(x, jax.core.Tracer):
        if isinstance(x, staging):
            return True
        x = getattr(x, "primal", getattr(x, "val", None))
    return False


def fast_jit(fn):
    """``eqx.filter_jit(fn)``, compiled with `compiler_options` where it is a top-level
    program: called eagerly, or under ``jax.jvp``/``jacfwd``/``vmap``, which run it as a
    program of its own.  Inside a program being staged (another ``jit``, ``jax.grad``'s
    linearisation) it is the plain ``eqx.filter_jit``, which that program inlines."""
    import equinox as eqx
    import jax

    plain = eqx.filter_jit(fn)
    chosen: list = []

    @functools.wraps(fn)
    def call(*args, **kwargs):
        if not chosen:
            options = compiler_options()
            chosen.append(
                plain if options is None else eqx.filter_jit(fn, compiler_options=options)
            )
        program = chosen[0]
        if program is plain or any(_staged(x) for x in jax.tree.leaves((args, kwargs))):
            return plain(*args, **kwargs)
        try:
            return program(*args, **kwargs)
        except ValueError as error:  # staged with no staged argument: traced twice
            if _NESTED not in str(error):
                raise
        FALLBACKS[0] += 1
        return plain(*args, **kwargs)

    return call
