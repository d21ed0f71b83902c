"""Padding buckets: sizes rounded up so that one compiled program serves nearby shapes,
and the padding modes and lanes that fill them."""

import math

import jax
import numpy as np

from ._arrays import as_array, is_concrete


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
