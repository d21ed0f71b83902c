"""`CycleData`: one measured JKR cycle (force and/or contact radius against time) with
the history that was imposed, checked as a fit of raw cycles needs it."""

import dataclasses

import numpy as np

from .._runtime._checks import check_increasing, show
from ._scene import CONTROLS
from ._simulation import check_history


def _record(name, values, n):
    """A recorded column: 1-D float64 of ``n`` finite values, or a ValueError."""
    values = np.asarray(values, np.float64)
    if values.ndim != 1 or values.size != n:
        raise ValueError(
            f"CycleData: {name} has shape {values.shape}; it needs one value per time ({n})"
        )
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"CycleData: {name}[{i}] = {show(values[i])} is not finite")
    return values


def _sigma(name, sigma, n):
    """A standard uncertainty: None (estimated), a positive number or one per time."""
    if sigma is None:
        return None
    values = np.asarray(sigma, np.float64)
    if values.ndim == 0:
        values = np.full(n, float(values))
    if values.shape != (n,):
        raise ValueError(
            f"CycleData: {name} has shape {values.shape}; give one number or one per time ({n})"
        )
    bad = np.flatnonzero(~(np.isfinite(values) & (values > 0)))
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"CycleData: {name}[{i}] = {show(values[i])} must be positive and finite")
    return values


@dataclasses.dataclass(frozen=True, init=False)
class CycleData:
    """One measured JKR cycle and the history imposed on it.

    Parameters
    ----------
    time
        Sample times (s), strictly increasing, inside the history's ``times``.
    force, radius
        The recorded force (N, compressive positive, as `jkr_cycle`'s) and contact
        radius (m, 0 out of contact) at ``time``: at least one of them.
    times, values, control
        The imposed history, as `jkr_cycle` takes it: knots of δ(t) (m) under
        ``"displacement"`` control, of F(t) (N) under ``"load"``.
    sigma_force, sigma_radius
        Standard uncertainties (a number, or one per sample) of the recorded columns;
        None: estimated by the fit.

    Raises
    ------
    ValueError
        One line naming the first offending input: no force and no radius, a column of
        another length than ``time``, a non-finite value, an unsorted time, a history
        that does not cover the record, a bad uncertainty or control.
    """

    time: np.ndarray
    force: np.ndarray | None
    radius: np.ndarray | None
    times: np.ndarray
    values: np.ndarray
    control: str
    sigma_force: np.ndarray | None
    sigma_radius: np.ndarray | None

    def __init__(
        self,
        time,
        force=None,
        radius=None,
        *,
        times,
        values,
        control: str = "displacement",
        sigma_force=None,
        sigma_radius=None,
    ):
        if control not in CONTROLS:
            raise ValueError(
                f"CycleData: control must be 'displacement' or 'load', got {show(control)}"
            )
        if force is None and radius is None:
            raise ValueError("CycleData: give the recorded force, the contact radius or both")
        time = np.asarray(time, np.float64)
        if time.ndim != 1 or time.size < 2:
            raise ValueError(
                f"CycleData: time must be 1-D with 2 or more samples, got {time.shape}"
            )
        time = _record("time", time, time.size)
        check_increasing(
            "time", time, owner="CycleData", hint="sort the record, drop repeated samples"
        )
        try:
            times, values = check_history(times, values)
        except ValueError as error:
            raise ValueError(f"CycleData: the history's {error}") from None
        if time[0] < times[0] or time[-1] > times[-1]:
            raise ValueError(
                f"CycleData: the history covers {times[0]:g} .. {times[-1]:g} s but the "
                f"record runs {time[0]:g} .. {time[-1]:g} s: give the history of the whole "
                "record"
            )
        force = None if force is None else _record("force", force, time.size)
        radius = None if radius is None else _record("radius", radius, time.size)
        if radius is not None and np.any(radius < 0):
            i = int(np.argmax(radius < 0))
            raise ValueError(
                f"CycleData: radius[{i}] = {float(radius[i])!r} is negative (0 out of contact)"
            )
        for name, sigma, column in (
            ("sigma_force", sigma_force, force),
            ("sigma_radius", sigma_radius, radius),
        ):
            if sigma is not None and column is None:
                raise ValueError(f"CycleData: {name} given without its column")
        fields = {
            "time": time,
            "force": force,
            "radius": radius,
            "times": times,
            "values": values,
            "control": control,
            "sigma_force": _sigma("sigma_force", sigma_force, time.size),
            "sigma_radius": _sigma("sigma_radius", sigma_radius, time.size),
        }
        for name, value in fields.items():
            object.__setattr__(self, name, value)

    @property
    def duration(self) -> float:
        """The record's span (s)."""
        return float(self.time[-1] - self.time[0])

    def __repr__(self):
        recorded = [n for n in ("force", "radius") if getattr(self, n) is not None]
        return (
            f"CycleData({self.time.size} samples over {self.duration:.4g} s, "
            f"{' and '.join(recorded)}, {self.control} control, "
            f"{self.times.size}-knot history)"
        )


# the fewest samples a piece of a recorded history spans (`history_from_record`)
MIN_PIECE = 8


def history_from_record(
    time, values, *, tolerance: float | None = None, from_contact: bool = False
) -> tuple:
    """The knots of a piecewise-linear history (δ(t) or F(t)) recorded sample by
    sample, as `jkr_cycle` and `CycleData` take them.

    The record is split where it leaves a straight line by more than ``tolerance``
    (Ramer–Douglas–Peucker), a line is fitted to each piece by least squares and the
    knots are where consecutive lines cross: a corner between two samples is found
    between them, not at the nearer one.

    Parameters
    ----------
    time, values
        The record (s; m or N), time strictly increasing.
    tolerance
        Largest departure from the knots' lines, in the values' unit (default: four
        times the record's noise, estimated from neighbouring samples, and at least
        3e-3 of its range).
    from_contact
        A penetration record that begins in contact (δ > 0, approaching): extend its
        first piece back to just below δ = 0, so that a simulation makes the contact
        as the test did (a jump-in from a = 0) instead of starting at rest in relaxed
        equilibrium, a state the test never had.

    Returns
    -------
    (times, values)
        float64 knots spanning the record.
    """
    time = np.asarray(time, np.float64)
    values = np.asarray(values, np.float64)
    if time.ndim != 1 or time.shape != values.shape or time.size < 2:
        raise ValueError(
            f"history_from_record: time {time.shape} and values {values.shape} must be 1-D "
            "of the same length, 2 or more samples"
        )
    for name, column in (("time", time), ("values", values)):
        bad = np.flatnonzero(~np.isfinite(column))
        if bad.size:
            i = int(bad[0])
            raise ValueError(f"history_from_record: {name}[{i}] = {show(column[i])} is not finite")
    check_increasing("time", time, owner="history_from_record")
    span = float(np.ptp(values)) or 1.0
    if tolerance is None:
        tolerance = max(4.0 * noise_of(values), 3e-3 * span)
    if not tolerance > 0:
        raise ValueError(f"history_from_record: tolerance must be positive, got {show(tolerance)}")
    corners = _simplified(time, values, float(tolerance))
    # a corner between samples leaves the nearest sample off both lines: RDP then keeps
    # a piece of a sample or two there, which the crossing of its neighbours replaces
    kept = [corners[0]]
    for c in corners[1:-1]:
        if c - kept[-1] >= MIN_PIECE:
            kept.append(c)
    if len(kept) > 1 and corners[-1] - kept[-1] < MIN_PIECE:
        kept.pop()
    corners = kept + [corners[-1]]
    lines = []  # (slope, intercept) of each piece, fitted away from its corners
    for i, j in zip(corners[:-1], corners[1:]):
        inner = np.arange(i, j + 1)
        if inner.size >= 7:
            inner = inner[2:-2]
        slope, intercept = np.polyfit(time[inner], values[inner], 1)
        lines.append((slope, intercept))
    knot_t = [time[0]]
    for (s0, c0), (s1, c1), lo, at, hi in zip(
        lines[:-1], lines[1:], corners[:-2], corners[1:-1], corners[2:]
    ):
        crossing = (c1 - c0) / (s0 - s1) if s0 != s1 else np.nan
        inside = time[lo] < crossing < time[hi] and knot_t[-1] < crossing
        knot_t.append(crossing if inside else time[at])
    knot_t.append(time[-1])
    knot_t = np.asarray(knot_t)
    knot_v = np.empty_like(knot_t)
    for k, t in enumerate(knot_t):  # on the piece before the knot (after, for the first)
        slope, intercept = lines[max(k - 1, 0)]
        knot_v[k] = slope * t + intercept
    slope, intercept = lines[0]
    if from_contact and knot_v[0] > 0 and slope > 0:
        below = -1e-3 * span  # out of contact, just
        knot_t = np.concatenate([[(below - intercept) / slope], knot_t])
        knot_v = np.concatenate([[below], knot_v])
    return knot_t, knot_v


def _simplified(time, values, tolerance) -> list:
    """Indices of the corners Ramer–Douglas–Peucker keeps (the ends included)."""
    keep, stack = {0, time.size - 1}, [(0, time.size - 1)]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        t, v = time[i + 1 : j], values[i + 1 : j]
        chord = values[i] + (values[j] - values[i]) * (t - time[i]) / (time[j] - time[i])
        k = int(np.argmax(np.abs(v - chord)))
        if abs(v[k] - chord[k]) > tolerance:
            keep.add(i + 1 + k)
            stack += [(i, i + 1 + k), (i + 1 + k, j)]
    return sorted(keep)


def noise_of(values) -> float:
    """A record's noise level from neighbouring samples' differences, robust to the
    jumps a cycle has (snap-off, separation) and to its slopes: ``1.4826 median|Δ²|/√6``
    of the second differences (a straight or slowly curving record gives none)."""
    values = np.asarray(values, np.float64)
    if values.size < 3:
        return 0.0
    curvature = np.abs(np.diff(values, 2))
    return float(1.4826 * np.median(curvature) / np.sqrt(6.0))
