"""Arrays: dtypes, concreteness, casts and the float64 context."""

import contextlib

import jax
import jax.numpy as jnp
import numpy as np


def as_array(x, dtype=None):
    """``jnp.asarray(x, dtype)``, moving NumPy and Python scalar input with
    ``jax.device_put``: the same dtype and weak type, without the small copy program
    ``jnp.asarray`` compiles per shape for it (each such program costs a cold process
    20-70 ms of compiling)."""
    if dtype is not None and isinstance(x, (np.ndarray, np.generic, float, int)):
        x = np.asarray(x, dtype)
    if isinstance(x, (np.ndarray, np.generic, float, int, bool)):
        return jax.device_put(x)
    return jnp.asarray(x, dtype)


def is_concrete(*xs) -> bool:
    """True when no leaf of ``xs`` is a tracer (values can be inspected)."""
    return not any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree.leaves(xs))


def tracing() -> bool:
    """True inside a staging trace (`jax.jit`), where a concrete closure's eager-only
    work (host-side mode padding and trimming) must not run: its results are tracers."""
    return isinstance(jnp.zeros(()), jax.core.Tracer)


def host_or_traced(x):
    """``(numpy, x as a NumPy array)`` for a concrete ``x``, else ``(jax.numpy, x)``.

    A check of concrete parameters (a model's constraints, at construction) then runs
    on the host: each eager ``jax.numpy`` operation compiles a program of its own the
    first time it meets a shape and dtype, a few hundredths of a second each.
    """
    if is_concrete(x):
        return np, np.asarray(x)
    return jnp, x


def default_float():
    """JAX's default float dtype (float64 only when x64 is enabled)."""
    return jnp.zeros(()).dtype


def common_float_dtype(*trees):
    """Widest floating dtype among the non-weakly-typed leaves of ``trees``.

    Python scalars and weakly typed arrays do not vote, so ``ThreeElement(0.01, 1.0)``
    evaluated at a float32 array computes in float32.  The result is always a
    floating dtype that JAX can represent (float64 needs x64 enabled).
    """
    best = None
    for leaf in jax.tree.leaves(trees):
        if not hasattr(leaf, "dtype") or getattr(leaf, "weak_type", False):
            continue
        dtype = np.dtype(leaf.dtype)
        if not jnp.issubdtype(dtype, jnp.floating):
            continue
        if best is None or dtype.itemsize > best.itemsize:
            best = dtype
    if best is None:
        return default_float()
    return jax.dtypes.canonicalize_dtype(best)


def traced(*values):
    """Python numbers as (weakly typed) JAX scalars, so that a jitted function traces
    them instead of compiling anew for every value (``eqx.filter_jit`` holds Python
    scalars static).  Weak typing keeps their promotion exactly that of the scalar;
    everything else passes through."""
    out = tuple(
        jnp.asarray(v) if isinstance(v, int | float) and not isinstance(v, bool) else v
        for v in values
    )
    return out[0] if len(out) == 1 else out


def cast_floats(tree, dtype):
    """Cast every floating (or integer) array leaf of ``tree`` to ``dtype``."""

    def cast(leaf):
        if isinstance(leaf, (bool, np.bool_)):
            return leaf
        if not (hasattr(leaf, "dtype") or isinstance(leaf, (int, float))):
            return leaf
        arr = jnp.asarray(leaf)
        if not jnp.issubdtype(arr.dtype, jnp.number):
            return leaf
        return arr.astype(dtype)

    return jax.tree.map(cast, tree)


@contextlib.contextmanager
def x64():
    """Context in which JAX computes in float64 (the global flags are left alone).

    Type promotion is also set to "standard" inside it: optax's L-BFGS mixes
    integer widths, which a caller's "strict" promotion would reject.
    """
    if callable(getattr(jax, "enable_x64", None)):
        enable = jax.enable_x64(True)
    else:  # older JAX
        from jax.experimental import enable_x64

        enable = enable_x64()
    with enable, jax.numpy_dtype_promotion("standard"):
        yield
