"""Small helpers shared by the modules: dtypes, concreteness, input checks."""

import contextlib
import math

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


def show(value) -> str:
    """``repr`` of a user's value for an error message: NumPy/JAX scalars shown as the
    plain Python value (``-0.05``, ``'sliding'``), not ``np.float64(-0.05)``."""
    if isinstance(value, np.generic) or (
        hasattr(value, "shape") and hasattr(value, "item") and value.shape == ()
    ):
        with contextlib.suppress(Exception):
            value = value.item()
    return repr(value)


def is_concrete(*xs) -> bool:
    """True when no leaf of ``xs`` is a tracer (values can be inspected)."""
    return not any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree.leaves(xs))


def host_or_traced(x):
    """``(numpy, x as a NumPy array)`` for a concrete ``x``, else ``(jax.numpy, x)``.

    A check of concrete parameters (a model's constraints, at construction) then runs
    on the host: each eager ``jax.numpy`` operation compiles a program of its own the
    first time it meets a shape and dtype, a few hundredths of a second each.
    """
    if is_concrete(x):
        return np, np.asarray(x)
    return jnp, x


def positive_finite(name: str, x, allow_zero: bool = False) -> tuple:
    """The constraint ``(name, x, ok, rule)`` that ``x`` is positive (or non-negative)
    and finite, computed on the host when ``x`` is concrete."""
    xp, v = host_or_traced(x)
    if allow_zero:
        return (name, x, (v >= 0) & xp.isfinite(v), "must be non-negative and finite")
    return (name, x, (v > 0) & xp.isfinite(v), "must be positive and finite")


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


def lane_bucket(n: int) -> int:
    """Lanes an eager call of n velocities is padded to: 64 up to 64 lanes, beyond that
    the next multiple of an eighth of the next power of two (padding at most a quarter
    of n), so that calls of nearby sizes share one compiled solve (a compilation costs
    about a second; a padded lane, 0.1 µs for an exponential law and up to 20 µs for a
    quadrature law).  One bucket for every small call: a scalar-like call, a few
    points and a 50-point sweep of one material compile the solve once, not once for
    each of 8, 16, 32 and 64 lanes."""
    top = 1 << (max(n, 1) - 1).bit_length()
    if top <= 64:
        return 64
    step = top // 8
    return -(-n // step) * step


def mode_bucket(n: int) -> int:
    """Modes that n are padded (or a default grid widened) to: the next multiple of 4
    up to 64, of 8 up to 128, of 16 beyond (at 4 per decade at most 0.5, 1 and 2
    decades more on a side).  The mode count is a shape of the compiled programs:
    without buckets a specimen measured over a slightly wider range of V than the last
    recompiled the fit (seconds, against a fraction of a second to run), and a Prony
    of one mode more recompiled `g_eff`.  An extra mode costs the fit run time (the
    bundled 40-point fit, 45 -> 48 modes: about 15 % more), so the buckets stay narrow."""
    step = 4 if n <= 64 else 8 if n <= 128 else 16
    return -(-n // step) * step


def zero_padded_modes(weights, times):
    """Concrete mode arrays padded to `mode_bucket` modes by zero-weight copies of the
    last mode (on the host), as ``(weights, times)``; None when there is
    nothing to pad (no modes, or already a bucket's count).  A mode of weight 0 adds
    exactly 0 to every sum over modes, so the padded material is the same one."""
    w, t = np.asarray(weights), np.asarray(times)
    n = w.shape[0]
    extra = mode_bucket(n) - n
    if n == 0 or extra == 0:
        return None
    return (
        np.concatenate([w, np.zeros(extra, w.dtype)]),
        np.concatenate([t, np.full(extra, t[-1], t.dtype)]),
    )


def without_padded_modes(strengths, times, extra, pad_time):
    """Mode arrays of a computation on `zero_padded_modes` with the ``extra`` slots the
    padding made removed, on the host: the zero-strength slots nearest (in log time) to
    the padding's time ``pad_time``, which is where the exact interconversion puts a
    zero-weight mode (`jkr_jax._rheometer._interconvert`).  A zero-weight mode of the
    user's own at that very time is indistinguishable from a padded one; which of them
    is dropped changes nothing."""
    s, t = np.asarray(strengths), np.asarray(times)
    empty = np.flatnonzero(s == 0)
    with np.errstate(divide="ignore", invalid="ignore"):  # a time that under/overflowed
        distance = np.abs(np.log(t[empty]) - np.log(pad_time))
    distance = np.where(np.isnan(distance), np.inf, distance)
    drop = empty[np.argsort(distance, kind="stable")[:extra]]
    keep = np.ones(s.shape[0], bool)
    keep[drop] = False
    return s[keep], t[keep]


def padded_lanes(*xs):
    """``(xs, n, shape)``: the array inputs of an eager elementwise call broadcast,
    flattened and padded to `lane_bucket` lanes (copies of the first lane); scalars
    pass through untouched (their weak typing decides the dtype).  ``n`` is None
    (and ``xs`` unchanged) when there is nothing to pad."""
    arrays = [np.ndim(x) > 0 for x in xs]
    if not any(arrays):
        return xs, None, None
    shape = np.broadcast_shapes(*(np.shape(x) for x, a in zip(xs, arrays) if a))
    n = math.prod(shape)
    if n == 0:
        return xs, None, None

    def pad(x):
        flat = np.broadcast_to(np.asarray(x), shape).reshape(-1)
        return np.concatenate([flat, np.full(lane_bucket(n) - n, flat[0], flat.dtype)])

    return tuple(pad(x) if a else x for x, a in zip(xs, arrays)), n, shape


def unpadded(tree, n, shape):
    """The first n lanes of every leaf of ``tree``, in ``shape`` (on the host: slicing
    on the device would compile a program per size).  Traced leaves (a program whose
    inputs were all constants, staged inside the caller's ``jit``) are sliced in that
    program."""
    if not is_concrete(tree):
        return jax.tree.map(lambda x: x[:n].reshape(shape), tree)
    return jax.tree.map(lambda x: as_array(np.asarray(x)[:n].reshape(shape)), tree)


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


class BadValueError(ValueError):
    """A ValueError about one entry of a named input: ``name``, ``index`` (a tuple, or
    None for a scalar) and ``value``, so that callers reading files can name the line."""

    def __init__(self, message, *, name, index=None, value=None):
        super().__init__(message)
        self.name, self.index, self.value = name, index, value


def _first_bad(name, arr, bad):
    """``(index, where, value)`` of the first True entry of ``bad``; ``where`` reads
    ``name[i, j]`` (``name`` for a scalar) and index is None for a scalar."""
    idx = tuple(int(i) for i in np.argwhere(bad)[0])
    if not arr.ndim:
        return None, name, float(arr)
    return idx, f"{name}[{', '.join(map(str, idx))}]", float(arr[idx])


def _raise_first_bad(name, arr, bad, need):
    if np.any(bad):
        idx, where, value = _first_bad(name, arr, bad)
        raise BadValueError(
            f"{name} must be {need}; got {where} = {show(value)}",
            name=name,
            index=idx,
            value=value,
        )


def check_positive(name: str, value, *, allow_zero: bool = False, allow_inf: bool = False):
    """Raise ``ValueError`` naming the first bad entry of ``value`` (if concrete).

    Bad means NaN, negative, zero (unless ``allow_zero``) or infinite (unless
    ``allow_inf``).
    """
    if not is_concrete(value):
        return
    arr = np.asarray(value, dtype=np.float64)
    bad = np.isnan(arr) | (arr < 0)
    if not allow_zero:
        bad |= arr == 0
    if not allow_inf:
        bad |= np.isinf(arr)
    need = "non-negative" if allow_zero else "positive"
    need += "" if allow_inf else " and finite"
    _raise_first_bad(name, arr, bad, need)


def check_representable(name: str, value, dtype):
    """``value`` (concrete) must lie in the normal range of the computing ``dtype``.

    XLA flushes subnormal numbers to zero, so e.g. V = 1e-38 (or 1e-300 rounded to
    float32) would silently become 0.
    """
    if not is_concrete(value):
        return
    arr = np.asarray(value, dtype=np.float64)
    info = jnp.finfo(dtype)
    bad = (arr < float(info.tiny)) | (arr > float(info.max))
    if np.any(bad):
        idx, where, value = _first_bad(name, arr, bad)
        hint = (
            "enable float64 (jax.config.update('jax_enable_x64', True)) or rescale the units"
            if np.dtype(dtype) != np.float64
            else "rescale the units"
        )
        raise BadValueError(
            f"{where} = {value!r} is not representable in {np.dtype(dtype).name} "
            f"(normal range {float(info.tiny):.3g} .. {float(info.max):.3g}; XLA flushes "
            f"smaller numbers to 0): {hint}",
            name=name,
            index=idx,
            value=value,
        )


def check_finite(name: str, value):
    """Raise ``ValueError`` naming the first NaN or infinite entry of ``value``."""
    if not is_concrete(value):
        return
    arr = np.asarray(value, dtype=np.float64)
    _raise_first_bad(name, arr, ~np.isfinite(arr), "finite")


def broadcast_or_raise(**arrays):
    """Broadcast named arrays together, raising a ValueError that names their shapes."""
    shapes = {name: jnp.shape(a) for name, a in arrays.items()}
    try:
        shape = jnp.broadcast_shapes(*shapes.values())
    except ValueError:
        described = ", ".join(f"{n} {s}" for n, s in shapes.items())
        raise ValueError(f"shapes do not broadcast together: {described}") from None
    return shape


def check_constraints(owner: str, constraints):
    """Raise ``ValueError`` for the first violated ``(name, value, ok, rule)`` whose
    value is concrete (traced ones are left to the owner's ``is_valid()``)."""
    for name, value, cond, rule in constraints:
        if not is_concrete(value, cond):
            continue
        cond = np.asarray(cond)
        if not np.all(cond):
            value = np.asarray(value)
            if value.ndim:
                idx = tuple(int(i) for i in np.argwhere(~np.broadcast_to(cond, value.shape))[0])
                shown = f"{name}[{', '.join(map(str, idx))}] = {float(value[idx])!r}"
            else:
                shown = f"{name} = {float(value)!r}"
            raise ValueError(f"{owner}: {name} {rule}; got {shown}")
