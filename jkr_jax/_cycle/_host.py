"""The cycle's event logic on the host: the scene's algebra in NumPy float64 at
single points, the scans for stable radii after a jump, and the slaved march along
``h = 0`` where the edge relaxes far faster than its drive changes."""

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from .._runtime._arrays import as_array
from .._runtime._xla import fast_jit
from ._scene import (
    FAST_GROWING,
    FAST_RECEDING,
    FOLD_SLOPE,
    QUASI_STATIC,
    SLAVED,
    SLOW,
    Scene,
    contact_force,
    contact_penetration,
    edge_speeds,
    equilibrium_displacement,
    flat_punch,
    fold_on,
)

# a slow edge whose stiffness (`Scene.stiffness`) is at least SLAVE_ENTER follows h = 0
# (``slaved``) until it falls below SLAVE_EXIT: the lag it neglects is ~1/stiffness
SLAVE_ENTER, SLAVE_EXIT = 1e5, 1e4
# a fast branch entered from slaved (where h = 0 reaches the band's end) returns to the
# band below (1 − SLAVED_MARGIN) of its end speed: there the two agree within rounding
SLAVED_MARGIN = 1e-6


def sampled(scene, y, t, size):
    """What the host reads of a run of points (``a = e^y``): both rates, the ratio and
    its slopes, force and penetration, as NumPy arrays (`HostScene.samples`; the slow
    rates' kinetics by `edge_speeds` at ``size`` lanes)."""
    host = host_of(scene)
    y, t = np.asarray(y, np.float64), np.asarray(t, np.float64)
    out = host.samples(y, t)
    a, d = host.slow_drive(y, t)
    v = edge_speeds(scene.model, scene.w, scene.eps_inf, scene.zone, a, d, size)
    return out | {"slow_rate": v / a}


@dataclasses.dataclass(frozen=True)
class HostScene:
    """`Scene`'s algebra on the host, in NumPy float64: what the simulation's event
    logic reads at single points (`point_at`, about 85 calls in a simple cycle), along the
    root scans (`stable_root`) and at the samples (`sampled`, whose slow rates take
    the kinetics' root solve from `_edge_speeds`).  The formulas are `Scene`'s, with
    the slopes written out instead of taken by `jax.grad` (tests compare the two): as
    compiled programs (a point's, the scans', the samples') they cost 0.7, 0.2 and
    0.8 s to compile in every process's first cycle, and a point 0.1-0.2 ms per call."""

    E: float
    R: float
    w: float
    knots_t: np.ndarray
    knots_v: np.ndarray
    r_grow: float
    r_recede: float
    v_grow: float
    v_recede: float
    control: str

    @classmethod
    def of(cls, scene: Scene) -> "HostScene":
        scalar = lambda x: float(np.asarray(x))  # noqa: E731
        knots = (np.asarray(x, np.float64) for x in (scene.knots_t, scene.knots_v))
        return cls(
            scalar(scene.model.E_inf), scalar(scene.R), scalar(scene.w), *knots,
            *(scalar(x) for x in (scene.r_grow, scene.r_recede, scene.v_grow, scene.v_recede)),
            scene.control,
        )  # fmt: skip

    def imposed(self, t):
        """The history and its slope at t: `jnp.interp`'s formula, and the slope its
        gradient takes (the segment to the right at a knot, 0 outside the knots)."""
        xp, fp = self.knots_t, self.knots_v
        i = np.clip(np.searchsorted(xp, t, side="right"), 1, len(xp) - 1)
        df, dx = fp[i] - fp[i - 1], xp[i] - xp[i - 1]
        flat = np.abs(dx) <= np.spacing(np.finfo(np.float64).eps)
        slope = np.where(flat, 0.0, df / np.where(flat, 1.0, dx))
        value = np.where(flat, fp[i - 1], fp[i - 1] + (t - xp[i - 1]) * slope)
        outside = (t < xp[0]) | (t > xp[-1])
        value = np.where(t < xp[0], fp[0], np.where(t > xp[-1], fp[-1], value))
        return value, np.where(outside, 0.0, slope)

    def ratio_and_slopes(self, y, t):
        """``(r, ∂r/∂ln a, ∂r/∂t, a)`` at ``a = e^y`` (y clipped as in `Scene.radius`)."""
        E, R = self.E, self.R
        ln_scale = math.log(self.w * R * R / E) / 3
        inside = (y >= ln_scale - 60.0) & (y <= ln_scale + 60.0)
        a = np.exp(np.clip(y, ln_scale - 60.0, ln_scale + 60.0))
        f, f_t = self.imposed(t)
        d_eq = equilibrium_displacement(np, a, self.w, E)
        if self.control == "displacement":  # ∂d/∂a and ∂d/∂t of `flat_punch`
            d_a, d_t = 2.0 * a / R, -f_t
        else:
            d_a, d_t = 4.0 * a / (3.0 * R) + f / (2.0 * E * a * a), -f_t / (2.0 * E * a)
        r = flat_punch(self.control, a, f, E, R) / d_eq
        # d_eq ∝ √a: ∂r/∂ln a = a ∂d/∂a / d_eq − r/2 (0 where the radius is clipped)
        r_y = np.where(inside, a * d_a / d_eq - 0.5 * r, 0.0)
        return r, r_y, d_t / d_eq, a

    def ratio(self, y, t):
        return self.ratio_and_slopes(y, t)[0]

    def samples(self, y, t) -> dict:
        """Ratio, its slopes, the fast-branch rate, force and penetration at ``a = e^y``
        (force and penetration at e^y itself, unclipped, as `Scene`'s at the samples)."""
        r, r_y, r_t, _ = self.ratio_and_slopes(y, t)
        f = self.imposed(t)[0]
        with np.errstate(over="ignore", invalid="ignore"):  # inf far off, as on the device
            a = np.exp(y)
            force = contact_force(self.control, a, f, self.E, self.R)
            penetration = contact_penetration(self.control, a, f, self.E, self.R)
            rate = -r_t / np.maximum(r_y, 0.1 * FOLD_SLOPE * np.abs(r))
            speed = rate * a
        return dict(ratio=r, r_y=r_y, r_t=r_t, branch_rate=rate, force=force,
                    penetration=penetration, speed=speed)  # fmt: skip

    def slow_drive(self, y, t):
        """``(a, d)`` the kinetics takes for the slow rate (`Scene.slow_rate`): the
        clipped radius and the displacement at r clipped into the slow band."""
        r, _, _, a = self.ratio_and_slopes(y, t)
        return a, np.clip(r, self.r_grow, self.r_recede) * equilibrium_displacement(
            np, a, self.w, self.E
        )

    def point(self, y, t) -> dict:
        """`samples` at one point as floats, with every mode's event conditions
        (`event_conditions`) as arrays."""
        p = {name: float(v) for name, v in self.samples(np.float64(y), np.float64(t)).items()}
        r, speed = p["ratio"], p.pop("speed")
        fold = p["r_y"] - FOLD_SLOPE * r
        p.pop("penetration")
        return p | {
            "conditions": {
                SLOW: np.array([r - self.r_grow, self.r_recede - r]),
                FAST_RECEDING: np.array([fold, -speed - self.v_recede]),
                FAST_GROWING: np.array([fold, speed - self.v_grow]),
                QUASI_STATIC: np.array([fold]),
            }
        }


_HOST = None  # (scene, its HostScene): the last cycle's scene, converted once


def host_of(scene: Scene) -> HostScene:
    global _HOST
    entry = _HOST
    if entry is None or entry[0] is not scene:
        entry = _HOST = (scene, HostScene.of(scene))
    return entry[1]


def point_at(scene, y, t) -> dict:
    """What the host-side logic reads at one point (`HostScene.point`)."""
    return host_of(scene).point(float(y), float(t))


def project(scene, y, t, target, iterations=8):
    """Newton in ln a onto ``r(a, t) = target`` from ``y``; ``(y, ∂r/∂ln a, |r − target|)``."""
    for _ in range(iterations):
        p = point_at(scene, y, t)
        if p["r_y"] <= 0:
            break
        y = y - (p["ratio"] - target) / p["r_y"]
    p = point_at(scene, y, t)
    return y, p["r_y"], abs(p["ratio"] - target)


def stable_root(scene, t, target, y_from, outward):
    """Nearest stable radius (``∂r/∂ln a > 0``) with ``r = target`` beyond ``y_from``.

    Outward the ratio must rise through the target, inward fall through it.  Returns
    ``ln a`` or None (inward: the contact separates).
    """
    offsets = np.linspace(0.0, 20.0, 8001)
    grid = y_from + offsets if outward else y_from - offsets
    h = host_of(scene).ratio(grid, np.full_like(grid, t)) - target
    cross = (h[:-1] < 0) & (h[1:] >= 0) if outward else (h[:-1] > 0) & (h[1:] <= 0)
    hits = np.nonzero(cross)[0]
    if hits.size == 0:
        return None
    i = hits[0]
    lo, hi = grid[i], grid[i + 1]
    for _ in range(60):  # bisection between the bracketing grid points
        mid = 0.5 * (lo + hi)
        h_mid = point_at(scene, mid, t)["ratio"] - target
        if (h_mid < 0) == outward:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def tail_start(scene, t_steps, y_steps, target, size):
    """Where the last, monotone run of a slow segment towards its event begins.

    Near a band end the edge speed diverges, so the sensitivity of ln a to the
    material blows up as the event nears; `replay` integrates that last run with r as
    the independent variable instead (regular there).  Returns the time of the
    earliest step point of the run within half the band of the event, or NaN.
    """
    keep = np.isfinite(t_steps)
    t_steps, y_steps = t_steps[keep], y_steps[keep]
    n = len(t_steps)
    if n > size:  # more steps than samples: a power of two (few compilations)
        size = 1 << (n - 1).bit_length()
    p = sampled(scene, y_steps, t_steps, size)
    r, r_y, r_t, rate = p["ratio"], p["r_y"], p["r_t"], p["slow_rate"]
    toward = np.sign(target - 1.0) * (r_y * rate + r_t) > 0  # r runs toward the end
    near = np.abs(target - r) < 0.5 * abs(target - 1.0)
    ok = toward & near
    j = len(ok) - 1
    while j > 0 and ok[j - 1]:
        j -= 1
    return float(t_steps[j]) if ok[j] and j < len(ok) - 1 else math.nan


def slow_pace(scene, y, t, size):
    """``(|d ln a/dt|, approach rate)`` of a slow edge at one point, on the host."""
    p = sampled(scene, np.array([y]), np.array([t]), size)
    r, r_y, r_t, rate = (float(p[name][0]) for name in ("ratio", "r_y", "r_t", "slow_rate"))
    host = host_of(scene)
    left = (host.r_recede if r > 1.0 else host.r_grow) - r
    r_dot = r_y * rate + r_t
    return abs(rate), (r_dot / left if r_dot * left > 0 else 0.0)


@fast_jit
def _slaved_point(scene, y, t):
    """``(h, ∂h/∂ln a, ∂h/∂t, stiffness)`` of a slow edge at one point
    (`Scene.slaved_gap`), stacked (one transfer)."""
    h, (h_y, h_t) = jax.value_and_grad(scene.slaved_gap, argnums=(0, 1))(y, t)
    return jnp.stack([h, h_y, h_t, scene.stiffness(y, t, h_y)])


def slaved_values(scene, y, t):
    return np.asarray(_slaved_point(scene, as_array(y), as_array(t))).tolist()


def slaved_root(scene, y, t):
    """Damped Newton in ln a onto ``h = 0`` (`Scene.slaved_gap`) at fixed t, from y,
    strictly inside the slow band: ``(ln a, stiffness, d ln a/dt along h = 0, ∂h/∂ln a)``
    there, or None (no root in the band, or h does not fall with ln a)."""
    host = host_of(scene)
    lo, hi = host.r_grow * (1 + 1e-12), host.r_recede * (1 - 1e-12)
    r = host.ratio(np.float64(y), np.float64(t))
    inner = host.r_grow * (1 + 1e-10), host.r_recede * (1 - 1e-10)
    if not inner[0] < r < inner[1]:  # a start outside the band (a predictor's overshoot)
        y = project(scene, y, t, min(max(r, inner[0]), inner[1]))[0]
    h, h_y, h_t, stiffness = slaved_values(scene, y, t)
    span = host.knots_t[-1] - host.knots_t[0]
    for _ in range(40):
        if not h_y < 0:
            return None
        step = -h / h_y
        if abs(step) <= 4 * np.spacing(abs(y)):  # converged: h at its rounding floor,
            rate = -h_t / h_y  # and a root (not one the damping pinned at the band's end)
            found = abs(h) <= SLAVED_MARGIN * abs(rate) + 1e-9 / span
            return (y, stiffness, rate, h_y) if found else None
        for _ in range(60):  # halve the step until it stays in the band and h shrinks
            y_new = y + step
            if lo < host.ratio(np.float64(y_new), np.float64(t)) < hi:
                new = slaved_values(scene, y_new, t)
                if abs(new[0]) < abs(h) or abs(step) <= 1e-12 * max(1.0, abs(y)):
                    break
            step *= 0.5
        else:
            return None
        y, (h, h_y, h_t, stiffness) = y_new, new
    return None


def slaved_start(scene, y, t):
    """``(SLAVED, ln a on h = 0, "slaved")`` for a slow edge at (t, y) whose stiffness
    is at least `SLAVE_ENTER` and whose h = 0 has a root in the band, else None."""
    if slaved_values(scene, y, t)[3] < SLAVE_ENTER:
        return None
    slaved = slaved_root(scene, y, t)
    return None if slaved is None else (SLAVED, slaved[0], "slaved")


def slaved_run(scene, t0, y0, t_to, ts, tolerance):
    """March a slaved edge along ``h = 0`` from ``(t0, y0)`` (on it) to ``t_to``:
    an Euler predictor along ``−∂_t h/∂_y h``, Newton back onto h = 0, steps sized so
    that the two differ by ``tolerance`` in ln a, and every sample time in
    ``(t0, t_to]`` a point of the march.  Where the root leaves the band, or its
    stiffness falls below `SLAVE_EXIT`, the crossing is bisected.

    Returns ``(t_stop, y_stop, which, samples, steps)``: which is None at t_to, 0 or 1
    where h = 0 reaches the growing or receding end of the band, 2 where the edge
    stops being stiff; samples maps sample indices to ``(ln a, ∂h/∂ln a)``.
    """
    span = float(scene.knots_t[-1] - scene.knots_t[0])
    host = host_of(scene)
    found = slaved_root(scene, y0, t0)
    if found is None:  # (placed on h = 0 by `place`: only rounding separates them)
        h, h_y, _, stiffness = slaved_values(scene, y0, t0)
        found = (y0, stiffness, 0.0, h_y)
    t, (y, _, rate, _) = t0, found
    later = np.nonzero((ts > t0) & (ts <= t_to))[0]
    samples, steps, j = {}, 0, 0
    dt = min(t_to - t0, math.sqrt(2 * tolerance) / max(abs(rate), 1e-300))

    def at(t_new):  # the root at t_new from the predictor, or why there is none
        guess = y + rate * (t_new - t)
        found = slaved_root(scene, guess, t_new)
        if found is not None:
            return (found, guess, None) if found[1] >= SLAVE_EXIT else (None, guess, 2)
        r = host.ratio(np.float64(guess), np.float64(t_new))
        inside = host.r_grow < r < host.r_recede
        if inside and slaved_values(scene, guess, t_new)[3] < SLAVE_EXIT:
            return None, guess, 2
        return None, guess, 0 if r < 1 else 1

    while t < t_to:
        t_next = min(t + max(dt, 1e-13 * span), t_to)
        if j < len(later) and ts[later[j]] <= t_next:
            t_next = float(ts[later[j]])
        # a kink's own values are those of the history's next segment: t_to is reached
        # from its left (h = 0 moves there; `place` solves it anew on the right)
        left = t_next == t_to and t_to < float(scene.knots_t[-1])
        found, guess, which = at(np.nextafter(t_to, -np.inf) if left else t_next)
        short = (t_next - t) * abs(rate) <= tolerance or t_next - t <= 1e-13 * span
        if found is None and not short:  # the predictor may have led Newton astray
            dt = 0.25 * (t_next - t)
            continue
        if found is None:  # bisect the crossing between t (on h = 0) and t_next
            lo, hi = t, t_next
            while hi - lo > 1e-13 * span:
                mid = 0.5 * (lo + hi)
                found, _, why = at(mid)
                if found is None:
                    hi, which = mid, why
                else:
                    lo, (y, _, rate, _), t = mid, found, mid
            return lo, y, which, samples, steps
        err = abs(found[0] - guess)
        if err > 4 * tolerance and t_next - t > 1e-13 * span:
            dt = 0.25 * (t_next - t)  # rejected: too long for the Newton start
            continue
        if j < len(later) and t_next == ts[later[j]]:
            samples[int(later[j])] = found[0], found[3]
            j += 1
        t, (y, _, rate, _) = t_next, found
        steps += 1
        grow = 0.9 * math.sqrt(tolerance / max(err, 1e-300))  # the predictor's error ∝ dt²
        dt = max(dt, 1e-13 * span) * min(4.0, max(0.25, grow))
    return t, y, None, samples, steps


def fold_point(scene, y, t, target):
    """Newton in (ln a, t) for ``r = target``, ``∂r/∂ln a = 0`` near ``(y, t)``."""
    y, t = jnp.asarray(y), jnp.asarray(t)
    for _ in range(20):
        y_new, t_new = _fold_step(scene, y, t, jnp.asarray(target))
        if not bool(jnp.isfinite(y_new) & jnp.isfinite(t_new)):
            break
        done = abs(float(t_new - t)) <= 1e-14 * max(1.0, abs(float(t)))
        y, t = y_new, t_new
        if done:
            break
    return float(y), float(t)


_fold_step = fast_jit(fold_on)
