"""A full viscoelastic JKR cycle: integrate the contact-edge kinetics in time.

Given an imposed history of the penetration δ(t) (displacement control) or of the force
F(t) (load control), piecewise linear through ``(times, values)``, the contact radius
obeys ``da/dt = V(a, t)``: the edge velocity that the flat-punch displacement
``d(a, t)`` imposes (`jkr_jax.edge_kinetics`; ``docs/theory.md``, edge
kinetics).  With ``r = d/d_eq`` the edge is at rest at ``r = 1``, grows for
``√k < r < 1`` and recedes for ``1 < r < 1/√k``; the speed diverges at both ends.

Near those ends the ODE is arbitrarily stiff (an edge at ``r → 1/√k`` moves at
``V ∝ 1/(1/√k − r)``), so the integration switches between modes (diffrax, adaptive
Tsit5, the history's kinks as step-size jump points; events end each segment):

* ``slow``: the kinetics ODE in ``ln a`` while ``G/w = r²`` stays inside the band
  ``[k(1 + f), (1 − f)/k]``, ``f = fast_tolerance``;
* ``fast receding`` / ``fast growing``: at the band's ends the edge moves faster than
  the speed ``V_f`` at which ``G_eff`` is within ``f`` of its instantaneous limit
  (``w/k`` receding, ``k w`` growing).  There ``G`` is held at the band's end and the
  radius follows the algebraic branch ``r(a, t) = r*``: ``d ln a/dt = −∂_t r/∂_{ln a} r``
  (non-stiff; samples are projected back onto the branch).  The segment ends when the
  branch's speed falls back to ``V_f`` (return to ``slow``, continuous in a and V) or at
  a fold (``∂_{ln a} r = 0``, located by Newton in (a, t)), where no nearby radius can
  carry the load: the edge jumps, at fixed far field, to the nearest stable radius on
  the branch (inward: snap-off; outward: jump-in) or, when none exists inward, the
  contact separates (pull-off);
* ``slaved``: a slow edge that relaxes onto the rate its drive asks for far faster than
  the drive changes (after `SLAVE_BUDGET` steps, or a run of segments that barely
  advance, where its stiffness is above `SLAVE_ENTER`) sits where
  ``h = (d ln a/dt)_slow − (d ln a/dt)_branch = 0`` (`_Scene.slaved_gap`), to first
  order in 1/stiffness: ln a is then a root at each time, marched by root solves (the
  edge pinned near a band's end, or sliding along it);
* ``quasi-static``: when the whole band lies within ``f`` of ``w`` (``k`` close to 1)
  the edge follows relaxed JKR, ``r = 1``;
* ``separated``: under displacement control contact is made again (jump-in on the fast
  growing branch from ``a = 0``) when δ rises through 0; under load control the history
  ends at separation.

On a fast branch G is within ``f`` of its true value (``1e-4`` by default); forces
that depend on when the edge reaches the branch move by a few ``f`` (the separation
force by 2.2 f in ``benchmarks/cycle.py``).  It is the knob that trades accuracy for
steps.  The jumps are instantaneous: the kinetics has no
finite-speed state there (``docs/theory.md``).
"""

import dataclasses
import functools
import math

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from ._adhesion import validate_model_and_length
from ._creep import AbstractCreep
from ._kinetics import GROWING, RECEDING, REST, edge_kinetics
from ._runtime._arrays import as_array, host_or_traced, x64
from ._runtime._buckets import lane_bucket, mode_bucket, unpadded
from ._runtime._checks import check_finite, check_positive, show
from ._runtime._xla import fast_jit
from ._zone import DOUBLE_HERTZ, AbstractZone, check_zone

CONTROLS = ("displacement", "load")
SLOW, SLAVED, FAST_RECEDING, FAST_GROWING, QUASI_STATIC, SEPARATED = (
    "slow",
    "slaved",
    "fast receding",
    "fast growing",
    "quasi-static",
    "separated",
)
# a fast segment ends when ∂ln r/∂ln a falls to this (then Newton to 0): relative, so
# that a growing branch at r = √k (1e-4 at k = 1e-8, where ∂r/∂ln a ≈ 1.5 r) is a branch
FOLD_SLOPE = 1e-3
MAX_SEGMENTS = 10_000
STALL_LIMIT = 200  # segments in a row that barely advance: the cycle is stuck
# a slow edge faster than this fraction of the history (its time scale a/|V|) is
# integrated in r, not in t: a runaway that would reach its band end within that
# time, to the band end; a start that fast and slowing down, until half as fast
RUNAWAY = 1e-6
R_FIRST_STEP = 1e-3  # the first step of an integration in r moves ln a by this much
# a slow segment pauses after SLAVE_BUDGET steps, or starts after SLAVE_CHATTER segments
# in a row that barely advanced; if there the edge's relaxation rate −∂h/∂ln a
# (`_Scene.slaved_gap`) times the history's segment (`_Scene.stiffness`) is at least
# SLAVE_ENTER, it follows h = 0 (``slaved``) until that falls below SLAVE_EXIT (the lag
# it neglects is ~1/stiffness of r's change), or ∂ln r/∂ln a below SLAVE_FOLD (a fold)
SLAVE_ENTER, SLAVE_EXIT = 1e5, 1e4
SLAVE_BUDGET = 500
SLAVE_CHATTER = 4
SLAVE_FOLD = 1e-2
SLAVED_TOLERANCE = 1e-4  # |predictor − root| in ln a that sizes the slaved march's steps
# a fast branch entered from slaved (where h = 0 reaches the band's end) returns to the
# band below (1 − SLAVED_MARGIN) of its end speed: there the two agree within rounding
SLAVED_MARGIN = 1e-6


def _d_eq(xp, a, w, E_inf):
    """The flat-punch displacement of a JKR edge at rest, ``√(2π a w/E∞*)``."""
    return xp.sqrt(2.0 * xp.pi * a * w / E_inf)


# The contact's algebra at radius a under the imposed value f (δ or F), for the device
# (`_Scene`, traced) and the host (`_HostScene`, NumPy) alike.
def _flat_punch(control, a, f, E, R):
    """Flat-punch displacement at radius ``a`` under the imposed far field ``f``."""
    if control == "displacement":
        return a * a / R - f
    return (4.0 * E * a**3 / (3.0 * R) - f) / (2.0 * E * a)


def _force(control, a, f, E, R):
    if control == "load":
        return f
    return 4.0 * E * a**3 / (3.0 * R) - 2.0 * E * a * _flat_punch(control, a, f, E, R)


def _penetration(control, a, f, E, R):
    if control == "displacement":
        return f
    return a * a / R - _flat_punch(control, a, f, E, R)


class _Scene(eqx.Module):
    """Everything a segment needs: the material, the history, the fast-branch levels."""

    model: AbstractCreep
    knots_t: jax.Array
    knots_v: jax.Array
    R: jax.Array
    w: jax.Array
    eps_inf: jax.Array
    r_grow: jax.Array  # r at the growing end of the slow band (the fast growing branch)
    r_recede: jax.Array  # r at the receding end
    v_grow: jax.Array  # edge speeds there
    v_recede: jax.Array
    control: str = eqx.field(static=True)
    zone: AbstractZone = eqx.field(static=True, default=DOUBLE_HERTZ)

    def imposed(self, t):
        return jnp.interp(t, self.knots_t, self.knots_v)

    def d(self, a, t):
        """Flat-punch displacement at radius ``a`` under the imposed far field."""
        return _flat_punch(self.control, a, self.imposed(t), self.model.E_inf, self.R)

    def d_eq(self, a):
        return _d_eq(jnp, a, self.w, self.model.E_inf)

    def radius(self, y):
        """``a = e^y``, with y held within 60 e-folds of the JKR scale (w R²/E∞*)^(1/3):
        a rejected trial step of the ODE solver may wander far off, and must not
        overflow (its NaN gradients would poison the kept steps' through ``where``)."""
        ln_scale = jax.lax.stop_gradient(jnp.log(self.w * self.R**2 / self.model.E_inf) / 3)
        return jnp.exp(jnp.clip(y, ln_scale - 60.0, ln_scale + 60.0))

    def ratio(self, y, t):
        """``r = d/d_eq`` at ``a = e^y`` (signed; ``G/w = r²`` for a moving edge)."""
        a = self.radius(y)
        return self.d(a, t) / self.d_eq(a)

    def slopes(self, y, t):
        """``(∂r/∂ln a, ∂r/∂t)``."""
        r_y = jax.grad(self.ratio, argnums=0)(y, t)
        r_t = jax.grad(self.ratio, argnums=1)(y, t)
        return r_y, r_t

    def slow_rate(self, y, t):
        """``d ln a/dt`` from the kinetics, with r clipped into the slow band."""
        a = self.radius(y)
        r = jnp.clip(self.ratio(y, t), self.r_grow, self.r_recede)
        kin = edge_kinetics(
            self.model, a, r * self.d_eq(a), w=self.w, eps_inf=self.eps_inf, zone=self.zone
        )
        return kin.velocity / a

    def span(self):
        return self.knots_t[-1] - self.knots_t[0]

    def approach_rate(self, y, t):
        """How fast a slow edge nears the end of the band it moves towards: ``ṙ`` over
        the distance left, ``(r_end − r)``, when positive (its inverse is the time
        the edge needs to get there at its present pace), else 0."""
        r = self.ratio(y, t)
        r_y, r_t = self.slopes(y, t)
        r_dot = r_y * self.slow_rate(y, t) + r_t
        end = jnp.where(r > 1.0, self.r_recede, self.r_grow)
        left = end - r
        toward = r_dot * left > 0
        return jnp.where(toward, r_dot / jnp.where(toward, left, 1.0), 0.0)

    def branch_rate(self, y, t):
        """``d ln a/dt`` along ``r(a, t) = const`` (a fast branch)."""
        r_y, r_t = self.slopes(y, t)
        return -r_t / jnp.maximum(r_y, 0.1 * FOLD_SLOPE * jnp.abs(self.ratio(y, t)))

    def interval(self, t):
        """Length of the history's segment at t (the one to the right at a knot): the
        time over which the far field drives the edge at one pace."""
        i = jnp.clip(jnp.searchsorted(self.knots_t, t, side="right"), 1, self.knots_t.size - 1)
        return jnp.maximum(self.knots_t[i] - self.knots_t[i - 1], 0.0)

    def slaved_gap(self, y, t):
        """``h = (d ln a/dt)_slow − (d ln a/dt)_branch``: the slow kinetics' rate less
        the rate that holds r where it is.  A stiff slow edge sits at ``h = 0``."""
        return self.slow_rate(y, t) - self.branch_rate(y, t)

    def stiffness(self, y, t, h_y=None):
        """``−∂_y h`` (`slaved_gap`) times the history's segment (`interval`): how many
        relaxation times of the slow edge its drive's time holds (≫ 1: slaved).  0 near
        a fold of r (``∂ ln r/∂ ln a < SLAVE_FOLD``), where the rate that holds r
        diverges and the edge cannot follow it."""
        h_y = jax.grad(self.slaved_gap)(y, t) if h_y is None else h_y
        away = self.slopes(y, t)[0] > SLAVE_FOLD * jnp.abs(self.ratio(y, t))
        return jnp.where(away, -h_y * self.interval(t), 0.0)

    def force(self, a, t):
        return _force(self.control, a, self.imposed(t), self.model.E_inf, self.R)

    def penetration(self, a, t):
        return _penetration(self.control, a, self.imposed(t), self.model.E_inf, self.R)


def _events(scene: _Scene, mode: str):
    """Event conditions of a segment in ``mode`` (each fires on a downcrossing)."""

    def below_grow(t, y, args, **kw):
        return scene.ratio(y, t) - scene.r_grow

    def above_recede(t, y, args, **kw):
        return scene.r_recede - scene.ratio(y, t)

    def fold(t, y, args, **kw):
        return scene.slopes(y, t)[0] - FOLD_SLOPE * scene.ratio(y, t)

    def slowed_receding(t, y, args, **kw):  # args: the hand-back margin (`_segment`)
        return -scene.branch_rate(y, t) * jnp.exp(y) - scene.v_recede * (1 - args)

    def slowed_growing(t, y, args, **kw):
        return scene.branch_rate(y, t) * jnp.exp(y) - scene.v_grow * (1 - args)

    def runaway(t, y, args, **kw):  # fast, and at the band's end before the far field moves
        pace = jnp.minimum(jnp.abs(scene.slow_rate(y, t)), scene.approach_rate(y, t))
        return 1.0 - RUNAWAY * scene.span() * pace

    return {
        SLOW: [below_grow, above_recede, runaway],
        FAST_RECEDING: [fold, slowed_receding],
        FAST_GROWING: [fold, slowed_growing],
        QUASI_STATIC: [fold],
    }[mode]


def _rate(scene, mode):
    """``d ln a/dt`` of an edge in ``mode``."""
    return scene.slow_rate if mode in (SLOW, SLAVED) else scene.branch_rate


@fast_jit
def _segment(
    scene: _Scene, mode: str, t0, y0, t1, ts, rtol, atol, max_steps: int, events=True, at=None,
    adjoint=None, margin=0.0,
):  # fmt: skip
    """Integrate one segment from ``(t0, y0)`` until ``t1`` or (with events) the first
    event.  Without events it is the differentiable replay of a known segment; ``at``
    (a time) adds the solution there as a third output (dense output of the same
    solve).  The tolerances are arrays (traced), so that changing them does not
    recompile.  ``adjoint``: diffrax's (`dfx.ForwardMode` for the replay, which is
    differentiated in forward mode only).  ``margin`` (traced): a fast branch ends below
    (1 − margin) of the band's end speed (`SLAVED_MARGIN`)."""
    rate = _rate(scene, mode)
    conditions = _events(scene, mode)
    span = scene.knots_t[-1] - scene.knots_t[0]
    event = None
    if events:  # one scalar condition (the first to fall to 0), so that bisection works
        event = dfx.Event(
            lambda t, y, args, **kw: jnp.min(jnp.stack([c(t, y, args) for c in conditions])),
            # flip=True: the condition falls through 0 inside the step (the event fired
            # on the step's end values).  Optimistix's sign check of the interpolant at
            # the ends would fail at rounding level on very short histories.
            root_finder=optx.Bisection(rtol=1e-12, atol=1e-13 * span, flip=True),
            direction=False,
        )
    # The samples (and ``at``) are read off the dense output, not saved with
    # ``SubSaveAt(ts=...)``: diffrax checks traced save times with `equinox.error_if`,
    # a host callback, and JAX never writes a program with host callbacks to its
    # persistent compilation cache (every process would recompile the segment).  The
    # values are the same: diffrax saves at ``ts`` from the same step interpolant.
    sol = dfx.diffeqsolve(
        dfx.ODETerm(lambda t, y, args: rate(y, t)),
        dfx.Tsit5(),
        t0=t0,
        t1=t1,
        dt0=None,
        y0=y0,
        saveat=dfx.SaveAt(
            subs=[dfx.SubSaveAt(t1=True)] + ([dfx.SubSaveAt(steps=True)] if events else []),
            dense=True,
        ),
        stepsize_controller=dfx.PIDController(rtol=rtol, atol=atol, jump_ts=scene.knots_t),
        event=event,
        args=jnp.asarray(margin),
        max_steps=max_steps,
        throw=False,
        **({} if adjoint is None else {"adjoint": adjoint}),
    )
    # where the solve ended (t1, or the event): later samples are not the solution
    t_end = sol.ts[0][0]
    read = jax.vmap(lambda t: sol.evaluate(jnp.clip(t, t0, t_end)))
    saved_ts, saved = [jnp.clip(ts, t0, t1)], [read(ts)]
    extra_ts, extra = (
        ([jnp.reshape(at, (1,))], [read(jnp.reshape(at, (1,)))]) if at is not None else ([], [])
    )
    return dataclasses.replace(
        sol,
        ts=saved_ts + list(sol.ts) + extra_ts,
        ys=saved + list(sol.ys) + extra,
        interpolation=None,
    )


SPEED_CHUNK = 64  # lanes of one kinetics solve in `_edge_speeds`' loop


@fast_jit
def _edge_speeds(model, a, d, n, w, eps_inf, zone):
    """``da/dt`` of edges of radii ``a`` under flat-punch displacements ``d`` (the
    kinetics' root solve), for the first ``n`` lanes, `SPEED_CHUNK` at a time: one
    compiled program for the slow rates at the simulation's samples, at single points
    and the band's edge speeds of its scene (`_scene`), whose cost follows ``n``, not
    the padded size (a single point of a many-mode law used to cost the samples' lanes)."""
    a, d = (x.reshape(-1, SPEED_CHUNK) for x in (a, d))

    def chunk(i, v):
        return v.at[i].set(
            edge_kinetics(model, a[i], d[i], w=w, eps_inf=eps_inf, zone=zone).velocity
        )

    return jax.lax.fori_loop(0, -(-n // SPEED_CHUNK), chunk, jnp.zeros_like(a)).reshape(-1)


def _speeds(model, w, eps_inf, zone, a, d, size):
    """`_edge_speeds` at host arrays padded to ``size`` lanes (rounded up to a whole
    number of chunks; one compilation serves a cycle's samples, its segments' steps and
    its band speeds), as NumPy."""
    n = len(a)
    size = -(-max(size, n) // SPEED_CHUNK) * SPEED_CHUNK

    def pad(x):
        return as_array(np.pad(np.asarray(x, np.float64), (0, size - n), mode="edge"))

    v = _edge_speeds(model, pad(a), pad(d), as_array(np.int32(n)), w, eps_inf, zone)
    return np.asarray(v)[:n]


def _sampled(scene, y, t, size):
    """What the host reads of a run of points (``a = e^y``): both rates, the ratio and
    its slopes, force and penetration, as NumPy arrays (`_HostScene.samples`; the slow
    rates' kinetics by `_speeds` at ``size`` lanes)."""
    host = _host(scene)
    y, t = np.asarray(y, np.float64), np.asarray(t, np.float64)
    out = host.samples(y, t)
    a, d = host.slow_drive(y, t)
    v = _speeds(scene.model, scene.w, scene.eps_inf, scene.zone, a, d, size)
    return out | {"slow_rate": v / a}


@dataclasses.dataclass(frozen=True)
class _HostScene:
    """`_Scene`'s algebra on the host, in NumPy float64: what the simulation's event
    logic reads at single points (`_at`, about 85 calls in a simple cycle), along the
    root scans (`_stable_root`) and at the samples (`_sampled`, whose slow rates take
    the kinetics' root solve from `_edge_speeds`).  The formulas are `_Scene`'s, with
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
    def of(cls, scene: _Scene) -> "_HostScene":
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
        """``(r, ∂r/∂ln a, ∂r/∂t, a)`` at ``a = e^y`` (y clipped as in `_Scene.radius`)."""
        E, R = self.E, self.R
        ln_scale = math.log(self.w * R * R / E) / 3
        inside = (y >= ln_scale - 60.0) & (y <= ln_scale + 60.0)
        a = np.exp(np.clip(y, ln_scale - 60.0, ln_scale + 60.0))
        f, f_t = self.imposed(t)
        d_eq = _d_eq(np, a, self.w, E)
        if self.control == "displacement":  # ∂d/∂a and ∂d/∂t of `_flat_punch`
            d_a, d_t = 2.0 * a / R, -f_t
        else:
            d_a, d_t = 4.0 * a / (3.0 * R) + f / (2.0 * E * a * a), -f_t / (2.0 * E * a)
        r = _flat_punch(self.control, a, f, E, R) / d_eq
        # d_eq ∝ √a: ∂r/∂ln a = a ∂d/∂a / d_eq − r/2 (0 where the radius is clipped)
        r_y = np.where(inside, a * d_a / d_eq - 0.5 * r, 0.0)
        return r, r_y, d_t / d_eq, a

    def ratio(self, y, t):
        return self.ratio_and_slopes(y, t)[0]

    def samples(self, y, t) -> dict:
        """Ratio, its slopes, the fast-branch rate, force and penetration at ``a = e^y``
        (force and penetration at e^y itself, unclipped, as `_Scene`'s at the samples)."""
        r, r_y, r_t, _ = self.ratio_and_slopes(y, t)
        f = self.imposed(t)[0]
        with np.errstate(over="ignore", invalid="ignore"):  # inf far off, as on the device
            a = np.exp(y)
            force = _force(self.control, a, f, self.E, self.R)
            penetration = _penetration(self.control, a, f, self.E, self.R)
            rate = -r_t / np.maximum(r_y, 0.1 * FOLD_SLOPE * np.abs(r))
            speed = rate * a
        return dict(ratio=r, r_y=r_y, r_t=r_t, branch_rate=rate, force=force,
                    penetration=penetration, speed=speed)  # fmt: skip

    def slow_drive(self, y, t):
        """``(a, d)`` the kinetics takes for the slow rate (`_Scene.slow_rate`): the
        clipped radius and the displacement at r clipped into the slow band."""
        r, _, _, a = self.ratio_and_slopes(y, t)
        return a, np.clip(r, self.r_grow, self.r_recede) * _d_eq(np, a, self.w, self.E)

    def point(self, y, t) -> dict:
        """`samples` at one point as floats, with every mode's event conditions
        (`_events`) as arrays."""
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


_HOST = None  # (scene, its _HostScene): the last cycle's scene, converted once


def _host(scene: _Scene) -> _HostScene:
    global _HOST
    entry = _HOST
    if entry is None or entry[0] is not scene:
        entry = _HOST = (scene, _HostScene.of(scene))
    return entry[1]


def _at(scene, y, t) -> dict:
    """What the host-side logic reads at one point (`_HostScene.point`)."""
    return _host(scene).point(float(y), float(t))


def _project(scene, y, t, target, iterations=8):
    """Newton in ln a onto ``r(a, t) = target`` from ``y``; ``(y, ∂r/∂ln a, |r − target|)``."""
    for _ in range(iterations):
        p = _at(scene, y, t)
        if p["r_y"] <= 0:
            break
        y = y - (p["ratio"] - target) / p["r_y"]
    p = _at(scene, y, t)
    return y, p["r_y"], abs(p["ratio"] - target)


def _stable_root(scene, t, target, y_from, outward):
    """Nearest stable radius (``∂r/∂ln a > 0``) with ``r = target`` beyond ``y_from``.

    Outward the ratio must rise through the target, inward fall through it.  Returns
    ``ln a`` or None (inward: the contact separates).
    """
    offsets = np.linspace(0.0, 20.0, 8001)
    grid = y_from + offsets if outward else y_from - offsets
    h = _host(scene).ratio(grid, np.full_like(grid, t)) - target
    cross = (h[:-1] < 0) & (h[1:] >= 0) if outward else (h[:-1] > 0) & (h[1:] <= 0)
    hits = np.nonzero(cross)[0]
    if hits.size == 0:
        return None
    i = hits[0]
    lo, hi = grid[i], grid[i + 1]
    for _ in range(60):  # bisection between the bracketing grid points
        mid = 0.5 * (lo + hi)
        h_mid = _at(scene, mid, t)["ratio"] - target
        if (h_mid < 0) == outward:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _tail_start(scene, t_steps, y_steps, target, size):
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
    p = _sampled(scene, y_steps, t_steps, size)
    r, r_y, r_t, rate = p["ratio"], p["r_y"], p["r_t"], p["slow_rate"]
    toward = np.sign(target - 1.0) * (r_y * rate + r_t) > 0  # r runs toward the end
    near = np.abs(target - r) < 0.5 * abs(target - 1.0)
    ok = toward & near
    j = len(ok) - 1
    while j > 0 and ok[j - 1]:
        j -= 1
    return float(t_steps[j]) if ok[j] and j < len(ok) - 1 else math.nan


def _in_r(scene):
    """The slow kinetics with r as the independent variable: ``d(t, ln a)/dr``, regular
    where the edge is fast (the tails, runaways and settling starts)."""

    def field(r, state, args):
        t, y = state
        rate = scene.slow_rate(y, t)
        r_y, r_t = scene.slopes(y, t)
        r_dot = r_y * rate + r_t
        return jnp.stack([1.0, rate]) / r_dot

    return dfx.ODETerm(field)


class _RStepController(dfx.PIDController):
    """diffrax's PID controller for an integration in r, whose first step moves ln a by
    `R_FIRST_STEP`.

    diffrax's own first step scales with |t| and |ln a| together: from a start at the
    band's edge it leapt to ln a ≈ 150, where the field overflows and the controller,
    fed an infinite error, never recovered (k = 1e-7).  Chosen here, in the controller,
    rather than as ``dt0``: a traced ``dt0`` makes diffrax check its sign with a host
    callback, and JAX does not cache programs with host callbacks."""

    def init(self, terms, t0, t1, y0, dt0, args, func, error_order):
        if dt0 is None:  # (t0, t1) run forward here: diffrax flips a backward solve
            dy_dr = jnp.abs(func(terms, t0, y0, args)[1])
            dt0 = jnp.minimum(R_FIRST_STEP / jnp.maximum(dy_dr, 1e-300), t1 - t0)
            dt0 = jax.lax.stop_gradient(dt0)
        return super().init(terms, t0, t1, y0, dt0, args, func, error_order)


def _tail(scene, y_x, t_x, target, rtol, atol, max_steps):
    """(t, ln a, solved, steps) where r reaches ``target``, from (t_x, y_x): ODE in r."""
    r_x = scene.ratio(y_x, t_x)
    sol = dfx.diffeqsolve(
        _in_r(scene),
        dfx.Tsit5(),
        t0=r_x,
        t1=target,
        dt0=None,
        y0=jnp.stack([t_x, y_x]),
        stepsize_controller=_RStepController(rtol=rtol, atol=atol),
        max_steps=max_steps,
        adjoint=dfx.ForwardMode(),  # the replay differentiates tails in forward mode
        throw=False,  # a raising check is a host callback: the replay would not be cached
    )
    return (
        sol.ys[0, 0], sol.ys[0, 1], sol.result == dfx.RESULTS.successful,
        sol.stats["num_accepted_steps"],
    )  # fmt: skip


_runaway_tail = fast_jit(_tail)  # the simulation's run of a runaway edge (eager)


@fast_jit
def _settle(scene, y_x, t_x, rtol, atol, max_steps: int):
    """A slow edge that starts faster than the history's time can resolve (a contact
    or jump placed where the band's speed is astronomical) and slows down: its motion
    integrated in r, as `_tail`'s, from (t_x, y_x) until its rate falls to half the
    `RUNAWAY` pace; ``(t, ln a, r, solved, steps)`` there."""

    def resolved(t, y, args, **kw):  # (diffrax's names: t is r here, y the state)
        t, y = y
        return RUNAWAY * scene.span() * jnp.abs(scene.slow_rate(y, t)) - 0.5

    r_x = scene.ratio(y_x, t_x)
    sol = dfx.diffeqsolve(
        _in_r(scene),
        dfx.Tsit5(),
        t0=r_x,
        t1=jnp.ones_like(r_x),  # rest: never reached, the edge is resolved before
        dt0=None,
        y0=jnp.stack([t_x, y_x]),
        stepsize_controller=_RStepController(rtol=rtol, atol=atol),
        event=dfx.Event(
            resolved,
            root_finder=optx.Bisection(rtol=1e-12, atol=1e-14, flip=True),
            direction=False,
        ),  # fmt: skip
        max_steps=max_steps,
        throw=False,
    )
    solved = (sol.result == dfx.RESULTS.successful) | sol.event_mask
    return sol.ys[0, 0], sol.ys[0, 1], sol.ts[0], solved, sol.stats["num_accepted_steps"]


def _pace(scene, y, t, size):
    """``(|d ln a/dt|, approach rate)`` of a slow edge at one point, on the host."""
    p = _sampled(scene, np.array([y]), np.array([t]), size)
    r, r_y, r_t, rate = (float(p[name][0]) for name in ("ratio", "r_y", "r_t", "slow_rate"))
    host = _host(scene)
    left = (host.r_recede if r > 1.0 else host.r_grow) - r
    r_dot = r_y * rate + r_t
    return abs(rate), (r_dot / left if r_dot * left > 0 else 0.0)


@fast_jit
def _slaved_point(scene, y, t):
    """``(h, ∂h/∂ln a, ∂h/∂t, stiffness)`` of a slow edge at one point
    (`_Scene.slaved_gap`), stacked (one transfer)."""
    h, (h_y, h_t) = jax.value_and_grad(scene.slaved_gap, argnums=(0, 1))(y, t)
    return jnp.stack([h, h_y, h_t, scene.stiffness(y, t, h_y)])


def _slaved_values(scene, y, t):
    return np.asarray(_slaved_point(scene, as_array(y), as_array(t))).tolist()


def _slaved_root(scene, y, t):
    """Damped Newton in ln a onto ``h = 0`` (`_Scene.slaved_gap`) at fixed t, from y,
    strictly inside the slow band: ``(ln a, stiffness, d ln a/dt along h = 0, ∂h/∂ln a)``
    there, or None (no root in the band, or h does not fall with ln a)."""
    host = _host(scene)
    lo, hi = host.r_grow * (1 + 1e-12), host.r_recede * (1 - 1e-12)
    r = host.ratio(np.float64(y), np.float64(t))
    inner = host.r_grow * (1 + 1e-10), host.r_recede * (1 - 1e-10)
    if not inner[0] < r < inner[1]:  # a start outside the band (a predictor's overshoot)
        y = _project(scene, y, t, min(max(r, inner[0]), inner[1]))[0]
    h, h_y, h_t, stiffness = _slaved_values(scene, y, t)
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
                new = _slaved_values(scene, y_new, t)
                if abs(new[0]) < abs(h) or abs(step) <= 1e-12 * max(1.0, abs(y)):
                    break
            step *= 0.5
        else:
            return None
        y, (h, h_y, h_t, stiffness) = y_new, new
    return None


def _slaved_start(scene, y, t):
    """``(SLAVED, ln a on h = 0, "slaved")`` for a slow edge at (t, y) whose stiffness
    is at least `SLAVE_ENTER` and whose h = 0 has a root in the band, else None."""
    if _slaved_values(scene, y, t)[3] < SLAVE_ENTER:
        return None
    slaved = _slaved_root(scene, y, t)
    return None if slaved is None else (SLAVED, slaved[0], "slaved")


def _slaved_run(scene, t0, y0, t_to, ts, tolerance):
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
    host = _host(scene)
    found = _slaved_root(scene, y0, t0)
    if found is None:  # (placed on h = 0 by `place`: only rounding separates them)
        h, h_y, _, stiffness = _slaved_values(scene, y0, t0)
        found = (y0, stiffness, 0.0, h_y)
    t, (y, _, rate, _) = t0, found
    later = np.nonzero((ts > t0) & (ts <= t_to))[0]
    samples, steps, j = {}, 0, 0
    dt = min(t_to - t0, math.sqrt(2 * tolerance) / max(abs(rate), 1e-300))

    def at(t_new):  # the root at t_new from the predictor, or why there is none
        guess = y + rate * (t_new - t)
        found = _slaved_root(scene, guess, t_new)
        if found is not None:
            return (found, guess, None) if found[1] >= SLAVE_EXIT else (None, guess, 2)
        r = host.ratio(np.float64(guess), np.float64(t_new))
        inside = host.r_grow < r < host.r_recede
        if inside and _slaved_values(scene, guess, t_new)[3] < SLAVE_EXIT:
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


def _fold_point(scene, y, t, target):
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


class CycleTrace(eqx.Module):
    """Differentiable outputs of a replayed cycle (see `CycleResult.replay`)."""

    radius: jax.Array
    force: jax.Array
    pull_off_force: jax.Array
    separation_force: jax.Array  # NaN if the contact held


@dataclasses.dataclass(frozen=True)
class _Piece:
    """One integrated segment as the simulation took it (what `replay` repeats)."""

    mode: str
    t0: float
    t1: float
    start: str  # "initial" (relaxed JKR root at t0), "root" (on mode's branch), "continue",
    # "slaved" (on h = 0)
    y0: float
    end: str  # "end" of the history, "event" (condition ``which``), "fold" (exact fold),
    # "switch" (to or from slaved, at a time kept in the replay: both rates agree there)
    which: int
    then: str  # what follows: "move" (same edge), "separate"
    t_tail: float  # slow pieces: start of the final run integrated in r (NaN: none)
    t_run: float = math.nan  # where it ran away (`RUNAWAY`): not integrated in time after
    t_settle: float = math.nan  # a slow start too fast to resolve, run in r (`_settle`)
    r_settle: float = math.nan  # to this ratio, reached at t_settle
    y1: float = math.nan  # ln a at t1 (a slaved piece's end, replayed on h = 0 there)
    h_y0: float = 1.0  # a slaved piece's ∂h/∂ln a at its start and end (`_on_slaved`)
    h_y1: float = 1.0
    margin: float = 0.0  # a fast piece's hand-back margin (`SLAVED_MARGIN`)


@dataclasses.dataclass(frozen=True)
class CycleResult:
    """Samples of a simulated JKR cycle (NumPy arrays on ``time``).

    Attributes
    ----------
    time, radius, penetration, force
        ``a = 0`` out of contact, where the force is 0 (displacement control) or NaN
        (load control: the imposed force cannot be carried, the history ends).
    G, velocity
        ``G = w r²`` at the edge (the G_eff the edge runs at, J/m²) and the signed
        ``da/dt``; NaN out of contact.
    regime
        ``GROWING`` (1), ``RECEDING`` (−1) or ``REST`` (0) per sample.
    mode
        The integration mode per sample (see the module docstring).
    events
        ``(time, kind, a_before, a_after)`` for each ``"jump-in"``, ``"snap-off"``,
        ``"separation"`` and ``"contact"`` (contact made from a = 0).
    segments
        ``(mode, t_start, t_end)`` of each segment.
    pull_off_force
        Most tensile force of the cycle (over the samples, refined on fast branches,
        and the force at separation).
    separation_force
        Force just before the first separation (None if the contact held).
    steps
        Accepted ODE steps over all segments.
    control
        ``"displacement"`` or ``"load"``.
    """

    time: np.ndarray
    radius: np.ndarray
    penetration: np.ndarray
    force: np.ndarray
    G: np.ndarray
    velocity: np.ndarray
    regime: np.ndarray
    mode: np.ndarray
    events: tuple
    segments: tuple
    pull_off_force: float
    separation_force: float | None
    steps: int
    control: str
    _setting: "_Setting" = dataclasses.field(repr=False)
    _plan: tuple = dataclasses.field(repr=False)
    _pull_off_at: tuple = dataclasses.field(repr=False)
    _solver: tuple = dataclasses.field(repr=False)
    _slaved_slopes: np.ndarray = dataclasses.field(repr=False)  # ∂h/∂ln a, slaved samples

    def work(self) -> float:
        """The loop integral ``∫ F dδ`` (J) over the samples in contact (trapezoids).

        For a closed loading–unloading loop it is the energy the cycle dissipated;
        out of contact the force is 0 (displacement control) or undefined (load control
        after separation), so only pairs of consecutive samples in contact count.
        """
        inside = (self.radius[1:] > 0) & (self.radius[:-1] > 0)
        F, delta = self.force, self.penetration
        pieces = 0.5 * (F[1:] + F[:-1]) * np.diff(delta)
        return float(np.sum(pieces[inside & np.isfinite(pieces)]))

    def replay(self, model: AbstractCreep) -> CycleTrace:
        """The same cycle for ``model`` as JAX arrays, differentiable in its parameters.

        The sequence of modes, events and jumps is the one this simulation took; event
        times, jump targets and the samples follow ``model`` to first order (implicit
        differentiation at each event).  Valid for models near the simulated one, e.g.
        ``jax.grad(lambda m: result.replay(m).pull_off_force)(model)``, with or
        without x64 enabled: the replay and its Jacobian are computed in float64 (the
        Jacobian in forward mode, one tangent per model parameter), and reverse mode
        only transposes that Jacobian.  The outputs are float64 arrays.
        """
        with x64():
            numbers, key = _replay_numbers(self), _replay_key(self)
        trace = _differentiable_replay(model, numbers, key)
        n = self.time.size  # the samples were padded to a lane bucket (`_replay_numbers`)
        with x64():  # (float64 kept on the host's way back)
            radius, force = unpadded((trace.radius, trace.force), n, (n,))
        trace = CycleTrace(radius, force, trace.pull_off_force, trace.separation_force)
        radius = trace.radius
        if not isinstance(radius, jax.core.Tracer) and not np.any(np.isfinite(radius)):
            raise RuntimeError(
                "the replay's integration failed for this model (a segment or its tail "
                f"needed more than max_steps = {self._solver[2]} steps, or stopped): the "
                "model is too far from the simulated one; run jkr_cycle for it instead"
            )
        return trace


def _check_history(times, values):
    times = np.asarray(times, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    if times.ndim != 1 or times.shape != values.shape or times.size < 2:
        raise ValueError(
            f"times and values must be 1-D of the same length >= 2, got shapes {times.shape} "
            f"and {values.shape}"
        )
    check_finite("times", times)
    check_finite("values", values)
    steps = np.diff(times)
    if np.any(steps <= 0):
        i = int(np.argmax(steps <= 0))
        raise ValueError(
            f"times must be strictly increasing; times[{i + 1}] = {float(times[i + 1])!r} "
            f"follows times[{i}] = {float(times[i])!r}"
        )
    return times, values


def _band_speed(model, R, w, eps, r, zone):
    """|V| of an edge running at ratio r (independent of a)."""
    a = jnp.asarray(R)
    d = r * _d_eq(jnp, a, w, model.E_inf)
    return jnp.abs(edge_kinetics(model, a, d, w=w, eps_inf=eps, zone=zone).velocity)


@dataclasses.dataclass(frozen=True)
class _Setting:
    """What defines a cycle apart from the material (hashable: reused by `replay`)."""

    times: tuple
    values: tuple
    control: str
    R: float
    w: float
    length: float
    relaxed: bool  # the length is eps_inf (else eps0, eps_inf = k eps0)
    fast_tolerance: float
    quasi: bool  # k so close to 1 that the whole band lies within fast_tolerance of w
    zone: AbstractZone = DOUBLE_HERTZ


def _scene(model, setting: _Setting, lanes=None) -> _Scene:
    """The scene for ``model`` (traceable in the model's parameters).  ``lanes``: for
    the eager simulation, whose numbers are computed on the host and whose band speeds
    come from `_speeds` at that many lanes, the samples' program (compiled once for
    both: a program of the scene's own cost 0.5 s in every process's first cycle)."""
    eager = lanes is not None
    xp = np if eager else jnp
    k = float(model.k) if eager else model.k
    f = setting.fast_tolerance
    eps = setting.length if setting.relaxed else setting.length * k
    one = xp.ones_like(k)
    arr = as_array if eager else jnp.asarray  # eager: moved, no copy programs compiled
    R, w, eps = arr(setting.R), arr(setting.w), arr(eps)
    if setting.quasi:
        r_grow = r_recede = one
        v_grow = v_recede = 0.0 * one
    else:
        r_grow, r_recede = xp.sqrt(k * (1.0 + f)), xp.sqrt((1.0 - f) / k)
        if eager:  # the samples' program, with the scene's own w and ε_inf
            d = np.array([r_grow, r_recede]) * _d_eq(np, setting.R, setting.w, float(model.E_inf))
            v_grow, v_recede = np.abs(
                _speeds(model, w, eps, setting.zone, np.full(2, setting.R), d, lanes)
            )
        else:
            v_grow = _band_speed(model, R, w, eps, r_grow, setting.zone)
            v_recede = _band_speed(model, R, w, eps, r_recede, setting.zone)
    knots = (setting.times, setting.values)  # tuples, or the replay's traced arrays
    if eager:
        knots = _padded_history(*(np.asarray(x, np.float64) for x in knots))
    return _Scene(
        model, *(arr(x) for x in knots), R, w, eps,
        *(arr(x) for x in (r_grow, r_recede, v_grow, v_recede)), setting.control, setting.zone,
    )  # fmt: skip


def _padded_history(times, values):
    """An eager history's knots padded at the front with copies of the first knot, to
    ``max(8, mode_bucket(K))`` knots, so that histories of nearby lengths share the
    compiled segment.  The segments it adds have zero length and lie at t0: `jnp.interp`
    and its slope take the segment to the right of t0 as before (bit for bit), the step
    controller has passed jump times at t0, and the first and last knots (the history's
    span) are unchanged."""
    extra = max(8, mode_bucket(times.size)) - times.size
    return tuple(np.concatenate([np.full(extra, x[0]), x]) for x in (times, values))


def _sample_lanes(ts):
    """The sample times padded to a lane bucket with copies of the last, so that the
    segments (and the replay) of a nearby n_save reuse their compiled programs."""
    return np.concatenate([ts, np.full(lane_bucket(ts.size) - ts.size, ts[-1])])


def _in_float64(model):
    def cast(x):
        floating = isinstance(x, jax.Array | np.ndarray | float | np.floating)
        if floating and jnp.issubdtype(jnp.result_type(x), jnp.inexact):
            concrete = not isinstance(x, jax.core.Tracer)  # host values: no compiled cast
            return as_array(np.asarray(x) if concrete else x, np.float64)
        return x

    return jax.tree.map(cast, model)


def _next_contact(times, values, t):
    """First time after ``t`` at which δ rises from below 0 to 0 (None if never)."""
    below = float(np.interp(t, times, values)) < 0
    knots = np.concatenate([[t], times[times > t]])
    vals = np.interp(knots, times, values)
    for t0, t1, v0, v1 in zip(knots[:-1], knots[1:], vals[:-1], vals[1:]):
        below = below or v0 < 0 or v1 < 0
        if below and v1 >= 0 and v1 > v0:
            start = t0 if v0 >= 0 else t0 + (0.0 - v0) / (v1 - v0) * (t1 - t0)
            if v0 < 0 or start > t:
                return start
    return None


def jkr_cycle(
    model: AbstractCreep,
    times,
    values,
    *,
    control: str = "displacement",
    R: float,
    w: float,
    eps0: float | None = None,
    eps_inf: float | None = None,
    zone: AbstractZone | str = DOUBLE_HERTZ,
    n_save: int = 1000,
    fast_tolerance: float = 1e-4,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    max_steps: int = 20_000,
) -> CycleResult:
    """Simulate a viscoelastic JKR contact under an imposed penetration or force history.

    Parameters
    ----------
    model
        Creep model; ``E_inf`` is the reduced relaxed modulus E∞* (Pa).
    times, values
        Knots of the piecewise-linear history: δ(t) (m) for ``control="displacement"``,
        F(t) (N, compressive positive) for ``"load"``; ``times`` strictly increasing.
        The contact starts at rest in relaxed JKR equilibrium with the first value, or,
        under displacement control with δ < 0, out of contact.
    control
        ``"displacement"`` or ``"load"``.
    R, w
        Sphere radius and reversible adhesion energy.
    eps0, eps_inf
        Exactly one cohesive-zone length (see `jkr_jax.g_eff`).
    zone
        The cohesive zone (`DoubleHertz` default, `Dugdale`; see `jkr_jax.g_eff`).
    n_save
        Number of equally spaced output times.
    fast_tolerance
        ``f``: the edge is put on its fast branch (G held at ``w(1 − f)/k`` receding,
        ``k w (1 + f)`` growing) where G_eff is within ``f`` of its instantaneous
        limit; also the width below which k is treated as elastic.  The model error it
        adds is ``f`` in G on the branch and a few ``f`` in the forces; smaller values
        cost stiffer slow segments.
    rtol, atol, max_steps
        diffrax's PID step-size controller tolerances (on ln a) and step budget per
        segment.

    Returns
    -------
    CycleResult

    Notes
    -----
    The edge kinetics comes from Eq_Cohesive_Zone_Viscolastic with
    Eq_Penetration_Viscoelastic_Growing/_Receding (see `jkr_jax.edge_kinetics`); the
    force and penetration are those of Eq_Force_Viscoelastic_*.
    """
    if control not in CONTROLS:
        raise ValueError(f"control must be 'displacement' or 'load', got {show(control)}")
    length_name, length = validate_model_and_length(model, eps0, eps_inf)
    zone = check_zone(zone)
    times, values = _check_history(times, values)
    check_positive("R", R)
    check_positive("w", w)
    if isinstance(n_save, bool) or not isinstance(n_save, int) or n_save < 2:
        raise ValueError(f"n_save must be an integer >= 2, got {show(n_save)}")
    if not 0 < fast_tolerance < 1:
        raise ValueError(f"fast_tolerance must lie in (0, 1), got {show(fast_tolerance)}")
    for name, value, low in (("rtol", rtol, 1e-14), ("atol", atol, 0.0)):
        if isinstance(value, bool) or not (isinstance(value, int | float | np.floating)):
            raise ValueError(f"{name} must be a number, got {show(value)}")
        if not (math.isfinite(value) and low < value < 1):
            raise ValueError(
                f"{name} must be finite and in ({low:g}, 1) (the step controller's tolerance "
                f"on ln a), got {show(value)}"
            )
    if isinstance(max_steps, bool) or not isinstance(max_steps, int | np.integer) or max_steps < 1:
        raise ValueError(f"max_steps must be a positive integer, got {show(max_steps)}")
    with x64():
        model = _in_float64(model)
        k, f = float(model.k), fast_tolerance
        setting = _Setting(
            tuple(times.tolist()), tuple(values.tolist()), control, float(R), float(w),
            float(length), length_name == "eps_inf", f, k * (1 + f) >= 1 or (1 - f) / k <= 1,
            zone,
        )  # fmt: skip
        scene = _scene(model, setting, lanes=lane_bucket(n_save))
        return _simulate(scene, setting, n_save, rtol, atol, max_steps)


def _targets(scene):
    """The ratio each edge-following mode holds."""
    return {
        FAST_RECEDING: scene.r_recede,
        FAST_GROWING: scene.r_grow,
        QUASI_STATIC: host_or_traced(scene.r_grow)[0].ones_like(scene.r_grow),
    }


def _simulate(scene, setting, n_save, rtol, atol, max_steps):
    tolerances = (as_array(rtol), as_array(atol))
    times, values = np.asarray(setting.times), np.asarray(setting.values)
    ts = np.linspace(times[0], times[-1], n_save)
    lanes = lane_bucket(n_save)
    ts_lanes = as_array(_sample_lanes(ts))
    t_end = float(times[-1])
    y_samples = np.full(n_save, np.nan)
    h_y_samples = np.ones(n_save)  # ∂h/∂ln a at the slaved samples (`_on_slaved`)
    mode_samples = np.full(n_save, SEPARATED, dtype=object)
    events, segments, plan = [], [], []
    scale = (setting.w * setting.R**2 / float(scene.model.E_inf)) ** (1 / 3)
    targets = {mode: float(r) for mode, r in _targets(scene).items()}
    separation = None  # (force, time, ln a) at the first separation

    def jump(t, y, branch):
        """The edge cannot stay at (t, y) on ``branch``: jump along it, or separate."""
        nonlocal separation
        rate = _at(scene, y, t)["branch_rate"]
        receding = branch == FAST_RECEDING or (branch == QUASI_STATIC and rate < 0)
        y_new = _stable_root(scene, t, targets[branch], y, outward=not receding)
        a = math.exp(y)
        if y_new is None:
            if separation is None:
                separation = (_at(scene, y, t)["force"], t, y)
            events.append((t, "separation", a, 0.0))
            return SEPARATED, None, None
        if abs(y_new - y) <= 1e-12 * max(1.0, abs(y)):  # jumped nowhere: place() would loop
            raise RuntimeError(
                f"at t = {show(t)} the edge can neither stay on its {branch} branch (r = "
                f"{targets[branch]:.3g}, whose slope in ln a falls below FOLD_SLOPE = "
                f"{FOLD_SLOPE:g} there, or that it cannot be solved for) nor jump off it "
                f"(k = {float(scene.model.k):.3g})"
            )
        events.append((t, "snap-off" if receding else "jump-in", a, math.exp(y_new)))
        return place(t, y_new, branch)

    def place(t, y, mode, margin=0.0):
        """Start ``mode`` at (t, y), or the mode the edge actually takes there.

        Returns ``(mode, y, start)`` with start "root" when y was solved on the mode's
        branch, "continue" when the edge carries on from y.  ``margin``: a fast branch
        entered from slaved hands back only below (1 − margin) of the band's end speed.
        """
        if mode == SLOW:  # strictly inside the band, so that both events can fire
            r = _at(scene, y, t)["ratio"]
            lo, hi = targets[FAST_GROWING] * (1 + 1e-9), targets[FAST_RECEDING] * (1 - 1e-9)
            if not lo < r < hi:
                y = _project(scene, y, t, min(max(r, lo), hi))[0]
            return SLOW, y, "continue"
        if mode == SLAVED:  # onto h = 0 (re-placed at a kink of the history)
            slaved = _slaved_root(scene, y, t)
            if slaved is not None and slaved[1] >= SLAVE_EXIT:
                return SLAVED, slaved[0], "slaved"
            return place(t, y, SLOW)
        y_on, slope, miss = _project(scene, y, t, targets[mode])
        if not (slope > FOLD_SLOPE * targets[mode] and miss < 1e-6 * targets[mode]):
            return jump(t, y, mode)
        # the conditions just after t: at a kink of the history the rates jump, and
        # the segment integrates the right-hand side (evaluated at the kink itself, a
        # branch that stops there would be re-entered for ever)
        t_probe = min(t + 1e-9 * (t_end - float(times[0])), t_end)
        conditions = _at(scene, y_on, t_probe)["conditions"][mode]
        if mode != QUASI_STATIC:
            conditions[1] += margin * (host.v_grow if mode == FAST_GROWING else host.v_recede)
        if not (conditions > 0).all():  # slower than the band's edge speed: the kinetics ODE
            return place(t, y_on, SLOW)
        return mode, y_on, "root"

    host = _host(scene)
    t, steps, stalled, margin, slow_steps = float(times[0]), 0, 0, 0.0, 0
    if setting.control == "displacement" and values[0] < 0:
        mode, y, start = SEPARATED, None, None
    else:
        y = _stable_root(scene, t, 1.0, math.log(1e4 * scale), outward=False)
        if y is None:
            raise ValueError(
                f"no relaxed JKR contact carries the first value {show(values[0])}: start the "
                "history in contact (or, under displacement control, at δ < 0)"
            )
        mode, start = (QUASI_STATIC if setting.quasi else SLOW), "initial"
    for _ in range(MAX_SEGMENTS):
        if t >= t_end:
            break
        if mode == SEPARATED:
            t_contact = None
            if setting.control == "displacement":
                t_contact = _next_contact(times, values, t)
            segments.append((SEPARATED, t, t_end if t_contact is None else t_contact))
            if t_contact is None:
                break
            t = t_contact
            branch = QUASI_STATIC if setting.quasi else FAST_GROWING
            y = _stable_root(scene, t, targets[branch], math.log(1e-6 * scale), outward=True)
            events.append((t, "contact", 0.0, math.exp(y)))
            mode, y, start = place(t, y, branch)
            if start == "continue":  # slow from the contact on: solved on the branch
                start = "root"  # (replay: the contact radius is a root of r = r_grow)
            continue
        history = t_end - float(times[0])
        if mode == SLOW and stalled >= SLAVE_CHATTER:  # bouncing at a band's end: stiff?
            mode, y, start = _slaved_start(scene, y, t) or (mode, y, start)
        piece = dict(mode=mode, t0=t, start=start, y0=y, which=-1, t_tail=math.nan, margin=margin)
        t_from, y_from, immediate, paused = t, y, False, False
        if mode == SLOW:  # faster than the history's time resolves: in r, not in t
            pace, approach = _pace(scene, y, t, lanes)
            immediate = RUNAWAY * history * min(pace, approach) >= 1.0
            if not immediate and RUNAWAY * history * pace > 1.0:
                run = _settle(scene, as_array(y), as_array(t), *tolerances, max_steps)
                t_e, y_e, r_e, solved, run_steps = (np.asarray(x) for x in run)
                if not bool(solved):
                    raise RuntimeError(
                        f"the edge placed at t = {show(t)} moves faster than the history can "
                        f"resolve and did not slow down within max_steps = {max_steps} steps"
                    )
                steps += int(run_steps)
                t_from, y_from = max(float(t_e), t), float(y_e)
                piece.update(t_settle=t_from, r_settle=float(r_e))
        t_to = t_end
        if mode == SLAVED:  # to the next kink of the history, where h = 0 moves at once
            t_to = float(min(times[times > t], default=t_end))
        if mode == SLAVED:  # along h = 0: root solves, no time integration
            t_stop, y_stop, which, on_h, run_steps = _slaved_run(
                scene, t, y, t_to, ts, SLAVED_TOLERANCE
            )
            steps += run_steps
            inside = np.fromiter(on_h, int, len(on_h))
            y_samples[inside], h_y_samples[inside] = np.reshape(list(on_h.values()), (-1, 2)).T
            mode_samples[inside] = mode
            h_y0 = _slaved_values(scene, y, t)[1]
            if t in ts:  # (the start itself is a sample)
                y_samples[ts == t], mode_samples[ts == t], h_y_samples[ts == t] = y, mode, h_y0
            t_h = np.nextafter(t_stop, -np.inf) if which is None and t_stop < t_end else t_stop
            piece.update(h_y0=h_y0, h_y1=_slaved_values(scene, y_stop, t_h)[1])
            segments.append((mode, t, t_stop))
            event = which is not None
        elif immediate:  # a runaway from the start: no time to integrate
            t_stop, y_stop, event = t, y, True
            segments.append((mode, t, t_stop))
        else:
            at = (as_array(t_from), as_array(y_from), as_array(t_to))  # traced: no recompiles
            sol = _segment(
                scene,
                mode,
                *at,
                ts_lanes,
                *tolerances,
                min(max_steps, SLAVE_BUDGET) if mode == SLOW else max_steps,
                margin=as_array(np.float64(margin)),  # traced: no recompiles
            )
            # the outcome's message read on the host: comparing the results on the device
            # compiled two one-operation programs in every process's first cycle
            outcome = dfx.RESULTS[sol.result]
            out_of_steps = outcome == dfx.RESULTS[dfx.RESULTS.max_steps_reached]
            slow_steps = (slow_steps if start == "paused" else 0) + int(
                sol.stats["num_accepted_steps"]
            )
            paused = out_of_steps and mode == SLOW and slow_steps < max_steps
            if out_of_steps and not paused:
                raise RuntimeError(
                    f"a {mode} segment from t = {show(t)} needed more than max_steps = "
                    f"{max_steps} steps; raise max_steps or fast_tolerance"
                )
            failed = outcome != dfx.RESULTS[dfx.RESULTS.successful]
            if failed and not paused and not bool(sol.event_mask):
                raise RuntimeError(
                    f"a {mode} segment from t = {show(t)} failed ({outcome}): the edge "
                    "kinetics could not be integrated there"
                )
            steps += int(sol.stats["num_accepted_steps"])
            (_, t_last, t_steps), (y_saved, y_last, y_steps) = sol.ts, sol.ys
            t_stop, y_stop = float(np.asarray(t_last)[0]), float(np.asarray(y_last)[0])
            span = (ts >= t) & (ts <= t_stop)
            y_samples[span] = np.asarray(y_saved)[:n_save][span]
            mode_samples[span] = mode
            segments.append((mode, t, t_stop))
            event = bool(sol.event_mask)
        piece.update(t1=t_stop, y1=y_stop)
        if paused:  # a slow edge that took SLAVE_BUDGET steps: stiff (slaved), or more
            end, which = "switch", None
            new = _slaved_start(scene, y_stop, t_stop) or (SLOW, y_stop, "paused")
        elif mode == SLAVED and t_stop < t_end:  # continuous handovers (replayed as such)
            end = "switch"
            if which is None:  # at a kink of the history: h = 0 moved, placed anew
                new = place(t_stop, y_stop, SLAVED)
            elif which == 2:  # relaxes slowly enough again: the kinetics ODE
                new = place(t_stop, y_stop, SLOW)
            else:  # h = 0 reached the band's end: the fast branch there
                branch = FAST_GROWING if which == 0 else FAST_RECEDING
                new = place(t_stop, y_stop, branch, margin=SLAVED_MARGIN)
        elif not event or t_stop >= t_end:
            plan.append(_Piece(**piece, end="end", then="move"))
            break
        else:
            stop = _at(scene, y_stop, t_stop)
            at_stop = stop["conditions"][mode]
            if mode == SLOW:
                fastest = min(_pace(scene, y_stop, t_stop, lanes))
                at_stop = np.append(
                    at_stop, 0.0 if immediate else 1.0 - RUNAWAY * history * fastest
                )
            which = int(np.argmin(at_stop))
            end = "event"
            if mode == SLOW:
                runaway = which == 2  # the rest of its run is integrated in r
                if runaway:
                    branch, which = (FAST_GROWING, 0) if stop["ratio"] < 1.0 else (FAST_RECEDING, 1)
                else:
                    branch = FAST_GROWING if which == 0 else FAST_RECEDING
                # where the last, monotone run towards the band's end began (the replay's
                # tail in r starts there)
                t_tail = math.nan
                if not immediate:
                    steps_at = np.asarray(t_steps), np.asarray(y_steps)
                    t_tail = _tail_start(scene, *steps_at, targets[branch], lanes)
                piece.update(t_tail=t_tail)
                if runaway:
                    run = _runaway_tail(
                        scene, as_array(y_stop), as_array(t_stop), as_array(targets[branch]),
                        *tolerances, max_steps,
                    )  # fmt: skip
                    t_e, y_e, solved, run_steps = (np.asarray(x) for x in run)
                    if not bool(solved):
                        raise RuntimeError(
                            f"the edge running away at t = {show(t_stop)} did not reach the end of "
                            f"the slow band within max_steps = {max_steps} steps of its run in r"
                        )
                    steps += int(run_steps)
                    # samples inside the run (about RUNAWAY of the history) keep its start
                    inside = (ts > t_stop) & (ts <= float(t_e))
                    y_samples[inside], mode_samples[inside] = y_stop, mode
                    piece.update(t_tail=t_stop if math.isnan(t_tail) else t_tail, t_run=t_stop)
                    t_stop, y_stop = max(float(t_e), t_stop), float(y_e)
                    segments[-1] = (mode, t, t_stop)
                new = place(t_stop, y_stop, branch)
            elif which == 0:  # fold of a fast branch: locate it exactly, then jump or separate
                y_f, t_f = _fold_point(scene, y_stop, t_stop, targets[mode])
                if abs(t_f - t_stop) < 1e-3 * (t_end - float(times[0])):
                    y_stop, t_stop, end = y_f, t_f, "fold"
                new = jump(t_stop, y_stop, mode)
            else:  # the branch slowed to the band's edge speed: back to the kinetics ODE
                new = place(t_stop, y_stop, SLOW)
        piece.update(t1=t_stop, which=-1 if which is None else which)
        then = "separate" if new[0] == SEPARATED else "move"
        plan.append(_Piece(**piece, end=end, then=then))
        # Bounded work: segments that barely advance (an edge chattering between the
        # slow band and a fast branch, or re-entering a branch at one instant) would
        # otherwise run to MAX_SEGMENTS at eager speed, for hours.
        stalled = stalled + 1 if t_stop - t <= 1e-7 * (t_end - float(times[0])) else 0
        if stalled >= STALL_LIMIT:
            raise RuntimeError(
                f"the cycle stopped making progress at t = {t_stop!r} s: {stalled} segments "
                f"in a row ({', '.join(sorted({p.mode for p in plan[-stalled:]}))}) each "
                "advanced less than 1e-7 of the history; the far field drives the edge at "
                "the end of the slow band and could be neither integrated nor slaved "
                "there (a loading far faster than the kinetics, or a history beyond the "
                "model's range); a larger fast_tolerance may help"
            )
        # a fast branch entered from slaved at the band's end, where the edge speed it
        # asks for is the end's within rounding, hands back to slaved with a margin
        margin = (
            SLAVED_MARGIN if mode == SLAVED and new[0] in (FAST_GROWING, FAST_RECEDING) else 0.0
        )
        (mode, y, start), t = new, t_stop
    else:
        raise RuntimeError(f"the cycle needed more than {MAX_SEGMENTS} segments")
    return _assemble(
        scene, setting, targets, ts, y_samples, mode_samples, events, segments, plan,
        separation, steps, (rtol, atol, max_steps), h_y_samples,
    )  # fmt: skip


def _assemble(scene, setting, targets, ts, y, modes, events, segments, plan, separation,
              steps, solver, h_y):  # fmt: skip
    contact = np.isfinite(y) & (modes != SEPARATED)
    fast = np.isin(modes, list(targets))
    y = np.where(contact, y, 0.0)
    for i in np.nonzero(fast & contact)[0]:  # back onto the algebraic branch, exactly
        y[i] = _project(scene, y[i], ts[i], targets[modes[i]])[0]
    a = np.exp(y)
    p = _sampled(scene, y, ts, lane_bucket(len(ts)))
    r, force, penetration = p["ratio"], p["force"], p["penetration"]
    velocity = a * np.where(fast, p["branch_rate"], p["slow_rate"])
    G = setting.w * np.where(fast, [targets.get(m, 1.0) for m in modes], r) ** 2
    load = setting.control == "load"
    force = np.where(contact, force, np.nan if load else 0)
    # the most tensile force: a sample, a refined point on a fast branch, or separation
    pull_off, pull_off_at = math.inf, ("none",)
    if contact.any():
        i = int(np.argmin(np.where(contact, force, np.inf)))
        pull_off, pull_off_at = float(force[i]), ("sample", i)
        if 0 < i < len(ts) - 1 and fast[i - 1] and fast[i] and fast[i + 1]:
            t_min, y_min, f_min = _refine_minimum(scene, targets[modes[i]], ts, y, i)
            if f_min < pull_off:
                pull_off, pull_off_at = f_min, ("branch", t_min, y_min, modes[i])
    if separation is not None and separation[0] < pull_off:
        pull_off, pull_off_at = separation[0], ("separation",)
    regime = np.where(velocity > 0, GROWING, np.where(velocity < 0, RECEDING, REST))
    return CycleResult(
        time=ts,
        radius=np.where(contact, a, 0.0),
        penetration=np.where(contact | (not load), penetration, np.nan),
        force=force,
        G=np.where(contact, G, np.nan),
        velocity=np.where(contact, velocity, np.nan),
        regime=np.where(contact, regime, REST),
        mode=modes.astype(str),
        events=tuple(events),
        segments=tuple(segments),
        pull_off_force=float(pull_off) if math.isfinite(pull_off) else math.nan,
        separation_force=None if separation is None else separation[0],
        steps=steps,
        control=setting.control,
        _setting=setting,
        _plan=tuple(plan),
        _pull_off_at=pull_off_at,
        _solver=solver,
        _slaved_slopes=h_y,
    )


def _refine_minimum(scene, target, ts, y, i):
    """Golden-section search of the force minimum along a fast branch near sample i;
    returns ``(t, ln a, force)``."""

    def at(t):
        y_t = _project(scene, float(np.interp(t, ts, y)), t, target)[0]
        return y_t, _at(scene, y_t, t)["force"]

    lo, hi = float(ts[i - 1]), float(ts[i + 1])
    g = (math.sqrt(5) - 1) / 2
    c, d = hi - g * (hi - lo), lo + g * (hi - lo)
    fc, fd = at(c)[1], at(d)[1]
    for _ in range(80):
        if fc < fd:
            hi, d, fd = d, c, fc
            c = hi - g * (hi - lo)
            fc = at(c)[1]
        else:
            lo, c, fc = c, d, fd
            d = lo + g * (hi - lo)
            fd = at(d)[1]
        if hi - lo < 1e-13 * max(1.0, abs(hi)):
            break
    t = c if fc < fd else d
    y_t, f_t = at(t)
    return t, y_t, f_t


# --- differentiable replay -------------------------------------------------------------


def _on_branch(scene, y, t, target):
    """One Newton step onto ``r(y, t) = target`` from a point (nearly) on it.

    From the simulated root its value is that root; its derivative is the implicit
    one, ``−(∂r − ∂target)/∂_y r`` (also in t when t is traced).
    """
    r_y = jax.lax.stop_gradient(scene.slopes(y, t)[0])
    return y - (scene.ratio(y, t) - target) / r_y


def _fold_on(scene, y, t, target):
    """One Newton step in (y, t) onto the fold ``r = target``, ``∂_y r = 0``.

    From the simulated fold its value is that fold; its derivative is the implicit one.
    """

    def residual(x):
        return jnp.stack([scene.ratio(x[0], x[1]) - target, scene.slopes(x[0], x[1])[0]])

    x = jnp.stack([jnp.asarray(y), jnp.asarray(t)])
    J = jax.lax.stop_gradient(jax.jacfwd(residual)(x))
    x = x - jnp.linalg.solve(J, residual(x))
    return x[0], x[1]


_fold_step = fast_jit(_fold_on)


def _on_slaved(scene, y, t, h_y):
    """One Newton step onto ``h = 0`` (`_Scene.slaved_gap`) from a point on it, with
    the slope ``h_y = ∂h/∂ln a`` the simulation found there: its value is that point,
    its derivative the implicit one (``−∂h/∂h_y``; the slope a number, so the replay
    never differentiates through a derivative of the kinetics)."""
    return y - scene.slaved_gap(y, t) / h_y


class _ReplayNumbers(eqx.Module):
    """The numbers of a simulated cycle that `replay` repeats (traced: a new cycle of
    the same structure reuses the compiled replay)."""

    times: jax.Array  # the history's knots
    values: jax.Array
    R: jax.Array
    w: jax.Array
    length: jax.Array
    fast_tolerance: jax.Array
    rtol: jax.Array
    atol: jax.Array
    time: jax.Array  # samples
    contact: jax.Array  # bool: radius > 0 at the sample
    ln_radius: jax.Array  # the simulation's ln a at the samples (0 out of contact)
    h_y: jax.Array  # its ∂h/∂ln a at the slaved samples (1 elsewhere)
    t0: jax.Array  # per piece
    t1: jax.Array
    y0: jax.Array
    t_tail: jax.Array
    t_run: jax.Array
    t_settle: jax.Array
    r_settle: jax.Array
    y1: jax.Array
    h_y0: jax.Array
    h_y1: jax.Array
    margin: jax.Array
    pull_index: jax.Array  # "sample": the sample of the pull-off force
    pull_t: jax.Array  # "branch": where the minimum was refined
    pull_y: jax.Array


def _replay_key(result) -> tuple:
    """What fixes the replay's program: modes, starts, ends and jumps of the pieces,
    how the pull-off force was found, the step budget, the control and sizes."""
    plan = tuple(
        (
            p.mode,
            p.start,
            p.end,
            p.which,
            p.then,
            math.isfinite(p.t_tail),
            math.isfinite(p.t_run),
            math.isfinite(p.t_settle),
        )
        for p in result._plan
    )
    pull = result._pull_off_at
    setting = result._setting
    structure = (
        setting.control, setting.relaxed, setting.quasi, len(setting.times), setting.zone
    )  # fmt: skip
    return plan, (pull[0], pull[3] if pull[0] == "branch" else None), result._solver[2], structure


def _replay_numbers(result) -> _ReplayNumbers:
    f64 = functools.partial(jnp.asarray, dtype=jnp.float64)
    plan, setting, pull = result._plan, result._setting, result._pull_off_at
    rtol, atol, _ = result._solver
    per_piece = [
        f64([getattr(p, name) for p in plan])
        for name in (
            "t0",
            "t1",
            "y0",
            "t_tail",
            "t_run",
            "t_settle",
            "r_settle",
            "y1",
            "h_y0",
            "h_y1",
            "margin",
        )  # fmt: skip
    ]
    sample = pull[1] if pull[0] == "sample" else 0
    t_min, y_min = (pull[1], pull[2]) if pull[0] == "branch" else (0.0, 0.0)
    # the samples padded as the simulation's (the padding out of contact), so that a
    # replay of a nearby n_save reuses the compiled one
    time = _sample_lanes(result.time)
    contact = np.concatenate([result.radius > 0, np.zeros(time.size - result.time.size, bool)])
    with np.errstate(divide="ignore"):
        ln_radius = np.where(
            contact, np.log(np.pad(result.radius, (0, contact.size - result.radius.size))), 0.0
        )
    return _ReplayNumbers(
        f64(setting.times), f64(setting.values), f64(setting.R), f64(setting.w),
        f64(setting.length), f64(setting.fast_tolerance), f64(rtol), f64(atol),
        f64(time), jnp.asarray(contact), f64(ln_radius),
        f64(np.pad(result._slaved_slopes, (0, time.size - result.time.size), constant_values=1.0)),
        *per_piece,
        jnp.asarray(sample), f64(t_min), f64(y_min),
    )  # fmt: skip


def _differentiable_replay(model, numbers: _ReplayNumbers, key: tuple) -> CycleTrace:
    """`_replay` in float64 whatever the caller's x64 setting, differentiable in the
    model's floating leaves through a `jax.custom_jvp`: the tangent is the float64
    forward-mode Jacobian applied to the input tangent.  Reverse mode (``jax.grad``
    outside an x64 context) then transposes a matrix product, never diffrax's loop,
    whose transposition would be traced outside the float64 context."""
    dynamic, static = eqx.partition(model, eqx.is_inexact_array)

    def run(leaves):
        return _replay(eqx.combine(leaves, static), numbers, key)

    @jax.custom_jvp
    def replay(leaves):
        with x64():
            return run(_in_float64(leaves))

    @replay.defjvp
    def replay_jvp(primals, tangents):
        (leaves,), (d_leaves,) = primals, tangents
        with x64():
            model64 = eqx.combine(_in_float64(leaves), static)
            jacobian, out = _replay_with_jacobian(model64, numbers, key)

            def apply(jac_of_output):  # Σ over parameters of J · dθ, in dθ's dtype
                products = jax.tree.map(
                    lambda j, t: jnp.tensordot(j.astype(t.dtype), t, axes=t.ndim),
                    jac_of_output,
                    d_leaves,
                )
                return functools.reduce(jnp.add, jax.tree.leaves(products)).astype(jnp.float64)

            d_out = jax.tree.map(apply, jacobian, is_leaf=lambda x: isinstance(x, type(dynamic)))
        return out, d_out

    return replay(dynamic)


@fast_jit
def _replay_with_jacobian(model, numbers: _ReplayNumbers, key: tuple):
    """``(forward-mode Jacobian in the model's floating leaves, replayed cycle)``, the
    primal as jacfwd's aux output: one program, one pass for both.  Compiled whole:
    run eagerly, jacfwd's set-up (the tangent basis, the output's splitting) compiled
    16 one-operation programs of its own, 0.5-1 s of a first replay gradient."""
    dynamic, static = eqx.partition(model, eqx.is_inexact_array)

    def run(leaves):
        return _replay(eqx.combine(leaves, static), numbers, key)

    return jax.jacfwd(lambda x: (run(x),) * 2, has_aux=True)(dynamic)


@fast_jit
def _replay(model, numbers: _ReplayNumbers, key: tuple):
    """The replayed cycle, one compiled program per `_replay_key` (and its gradient:
    one more), instead of segment by segment from Python at every call."""
    plan, (pull_kind, pull_mode), max_steps, (control, relaxed, quasi, _, zone) = key
    n = numbers
    setting = _Setting(
        n.times, n.values, control, n.R, n.w, n.length, relaxed, n.fast_tolerance, quasi, zone
    )
    scene = _scene(_in_float64(model), setting)
    rtol, atol, ts = n.rtol, n.atol, n.time
    targets = _targets(scene)
    y = jnp.zeros_like(ts)
    t_s = y_s = None
    separation, separated, seen = jnp.asarray(jnp.nan), True, False
    ok = jnp.asarray(True)  # every integration of the replay succeeded
    for i, (mode, start, end, which, then, has_tail, runaway, settle) in enumerate(plan):
        rate = _rate(scene, mode)
        t0, t1, y_start = n.t0[i], n.t1[i], n.y0[i]
        if start == "initial":
            y_s = _on_branch(scene, y_start, t0, 1.0)
            t_s = t0
        elif start == "root":  # solved on the branch at the (traced) start time
            if separated:  # contact made from a = 0 at a time the history fixes
                t_s = t0
            branch = FAST_GROWING if mode == SLOW else mode
            y_s = _on_branch(scene, y_start, t_s, targets[branch])
        elif start == "slaved":  # solved on h = 0 where the last piece left the edge
            t_s = t0 if separated else t_s  # (or at a contact, at a time the history fixes)
            y_s = _on_slaved(scene, y_start, t_s, n.h_y0[i])
        if settle:  # the fast start, run in r to where the simulation left it
            t_s, y_s, solved, _ = _tail(scene, y_s, t_s, n.r_settle[i], rtol, atol, max_steps)
            ok = ok & solved
        if mode == SLAVED:  # on h = 0: its samples and end, each a root there
            span = (ts >= t0) & (ts <= t1)
            on_h = jax.vmap(functools.partial(_on_slaved, scene))
            y = jnp.where(span, on_h(jnp.where(span, n.ln_radius, y_s), ts, n.h_y), y)
            # a kink's end is h = 0 of the segment before it (`_slaved_run`)
            t_h = jnp.nextafter(t1, -jnp.inf) if which == -1 and end == "switch" else t1
            t_s, y_s = t1, _on_slaved(scene, n.y1[i], t_h, n.h_y1[i])
            separated = False
            if end != "switch":
                break
            continue
        t_from = n.t_settle[i] if settle else t0
        y0 = y_s - rate(y_s, t_s) * (t_s - t_from)  # the start time's sensitivity
        tail = end == "event" and mode == SLOW and has_tail
        t_x = n.t_tail[i] if tail else None  # where the tail's run in r begins
        sol = _segment(
            scene, mode, t_from, y0, n.t_run[i] if runaway else t1, ts, rtol, atol, max_steps,
            events=False, at=t_x, adjoint=dfx.ForwardMode(),
        )  # fmt: skip
        ok = ok & (sol.result == dfx.RESULTS.successful)
        y_saved, y_last = sol.ys[:2]
        span = (ts >= t0) & (ts <= t1)
        if mode in targets:
            onto = functools.partial(_on_branch, scene, target=targets[mode])
            y_saved = jax.vmap(onto)(y_saved, ts)
        y = jnp.where(span, y_saved, y)
        y1 = y_last[0]
        if tail:
            target = scene.r_grow if which == 0 else scene.r_recede
            t_e, y_e, solved, _ = _tail(scene, sol.ys[2][0], t_x, target, rtol, atol, max_steps)
            ok = ok & solved
        elif end == "event":
            condition = functools.partial(_events(scene, mode)[which], args=n.margin[i])
            c = condition(t1, y1)
            slope = jax.grad(condition, argnums=(0, 1))(t1, y1)
            dc_dt = jax.lax.stop_gradient(slope[0] + slope[1] * rate(y1, t1))
            t_e = t1 - c / dc_dt
            y_e = y1 + jax.lax.stop_gradient(rate(y1, t1)) * (t_e - t1)
        elif end == "fold":
            y_e, t_e = _fold_on(scene, y1, t1, targets[mode])
        elif end == "switch":  # to or from slaved: both rates agree there, t1 is kept
            t_e, y_e = t1, y1
        else:
            break
        separated = then == "separate"
        if separated and not seen:
            separation, seen = scene.force(jnp.exp(y_e), t_e), True
        t_s, y_s = t_e, y_e
    radius = jnp.where(n.contact, jnp.exp(y), 0.0)
    force = jnp.where(n.contact, scene.force(radius, ts), 0.0)
    if pull_kind == "sample":
        pull_off = force[n.pull_index]
    elif pull_kind == "branch":
        a_min = jnp.exp(_on_branch(scene, n.pull_y, n.pull_t, targets[pull_mode]))
        pull_off = scene.force(a_min, n.pull_t)
    elif pull_kind == "separation":
        pull_off = separation
    else:
        pull_off = jnp.asarray(jnp.nan)
    # A failed integration (``throw=False``: no host callback, so the program can be
    # cached) makes every output NaN, and its derivatives too (a product, not a
    # `where`); `CycleResult.replay` turns that into an error outside transformations.
    poison = jnp.where(ok, 1.0, jnp.nan)
    return jax.tree.map(lambda x: x * poison, CycleTrace(radius, force, pull_off, separation))
