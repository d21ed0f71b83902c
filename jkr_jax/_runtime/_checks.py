"""Input checks that name the offending value."""

import contextlib

import jax.numpy as jnp
import numpy as np

from ._arrays import host_or_traced, is_concrete


def show(value) -> str:
    """``repr`` of a user's value for an error message: NumPy/JAX scalars shown as the
    plain Python value (``-0.05``, ``'sliding'``), not ``np.float64(-0.05)``."""
    if isinstance(value, np.generic) or (
        hasattr(value, "shape") and hasattr(value, "item") and value.shape == ()
    ):
        with contextlib.suppress(Exception):
            value = value.item()
    return repr(value)


def positive_finite(name: str, x, allow_zero: bool = False) -> tuple:
    """The constraint ``(name, x, ok, rule)`` that ``x`` is positive (or non-negative)
    and finite, computed on the host when ``x`` is concrete."""
    xp, v = host_or_traced(x)
    if allow_zero:
        return (name, x, (v >= 0) & xp.isfinite(v), "must be non-negative and finite")
    return (name, x, (v > 0) & xp.isfinite(v), "must be positive and finite")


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


def check_increasing(name: str, values, *, owner: str = "", hint: str = ""):
    """Raise `BadValueError` naming the first entry of the 1-D ``values`` that does not
    exceed the one before it (times, grids: strictly increasing); the message begins
    with ``owner: `` and ends with `` (hint)`` when given."""
    values = np.asarray(values, dtype=np.float64)
    bad = ~(np.diff(values) > 0)
    if np.any(bad):
        i = int(np.argmax(bad)) + 1
        raise BadValueError(
            (f"{owner}: " if owner else "")
            + f"{name} must be strictly increasing; {name}[{i}] = {float(values[i])!r} "
            f"follows {name}[{i - 1}] = {float(values[i - 1])!r}" + (f" ({hint})" if hint else ""),
            name=name,
            index=(i,),
            value=float(values[i]),
        )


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
