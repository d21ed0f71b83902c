"""The scene of a JKR cycle on the device: the imposed history, the contact's
algebra at a radius, and the edge's rate and end conditions in each mode (traced, so
that one compiled program serves every cycle of the same shape)."""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._creep import AbstractCreep
from .._kinetics import edge_kinetics
from .._runtime._arrays import as_array, host_or_traced
from .._runtime._buckets import lane_bucket, mode_bucket
from .._runtime._xla import fast_jit
from .._zone import DOUBLE_HERTZ, AbstractZone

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
# a slow edge faster than this fraction of the history (its time scale a/|V|) is
# integrated in r, not in t: a runaway that would reach its band end within that
# time, to the band end; a start that fast and slowing down, until half as fast
RUNAWAY = 1e-6
# a slaved edge stops at a fold of r: where ∂ln r/∂ln a falls below this
SLAVE_FOLD = 1e-2


def equilibrium_displacement(xp, a, w, E_inf):
    """The flat-punch displacement of a JKR edge at rest, ``√(2π a w/E∞*)``."""
    return xp.sqrt(2.0 * xp.pi * a * w / E_inf)


# The contact's algebra at radius a under the imposed value f (δ or F), for the device
# (`Scene`, traced) and the host (`HostScene`, NumPy) alike.
def flat_punch(control, a, f, E, R):
    """Flat-punch displacement at radius ``a`` under the imposed far field ``f``."""
    if control == "displacement":
        return a * a / R - f
    return (4.0 * E * a**3 / (3.0 * R) - f) / (2.0 * E * a)


def contact_force(control, a, f, E, R):
    if control == "load":
        return f
    return 4.0 * E * a**3 / (3.0 * R) - 2.0 * E * a * flat_punch(control, a, f, E, R)


def contact_penetration(control, a, f, E, R):
    if control == "displacement":
        return f
    return a * a / R - flat_punch(control, a, f, E, R)


class Scene(eqx.Module):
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
        return flat_punch(self.control, a, self.imposed(t), self.model.E_inf, self.R)

    def d_eq(self, a):
        return equilibrium_displacement(jnp, a, self.w, self.model.E_inf)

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
        return contact_force(self.control, a, self.imposed(t), self.model.E_inf, self.R)

    def penetration(self, a, t):
        return contact_penetration(self.control, a, self.imposed(t), self.model.E_inf, self.R)


def event_conditions(scene: Scene, mode: str):
    """Event conditions of a segment in ``mode`` (each fires on a downcrossing)."""

    def below_grow(t, y, args, **kw):
        return scene.ratio(y, t) - scene.r_grow

    def above_recede(t, y, args, **kw):
        return scene.r_recede - scene.ratio(y, t)

    def fold(t, y, args, **kw):
        return scene.slopes(y, t)[0] - FOLD_SLOPE * scene.ratio(y, t)

    def slowed_receding(t, y, args, **kw):  # args: the hand-back margin (`integrate_segment`)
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


def mode_rate(scene, mode):
    """``d ln a/dt`` of an edge in ``mode``."""
    return scene.slow_rate if mode in (SLOW, SLAVED) else scene.branch_rate


SPEED_CHUNK = 64  # lanes of one kinetics solve in `_edge_speeds`' loop


@fast_jit
def _edge_speeds(model, a, d, n, w, eps_inf, zone):
    """``da/dt`` of edges of radii ``a`` under flat-punch displacements ``d`` (the
    kinetics' root solve), for the first ``n`` lanes, `SPEED_CHUNK` at a time: one
    compiled program for the slow rates at the simulation's samples, at single points
    and the band's edge speeds of its scene (`scene_for`), whose cost follows ``n``, not
    the padded size (a single point of a many-mode law used to cost the samples' lanes)."""
    a, d = (x.reshape(-1, SPEED_CHUNK) for x in (a, d))

    def chunk(i, v):
        return v.at[i].set(
            edge_kinetics(model, a[i], d[i], w=w, eps_inf=eps_inf, zone=zone).velocity
        )

    return jax.lax.fori_loop(0, -(-n // SPEED_CHUNK), chunk, jnp.zeros_like(a)).reshape(-1)


def edge_speeds(model, w, eps_inf, zone, a, d, size):
    """`_edge_speeds` at host arrays padded to ``size`` lanes (rounded up to a whole
    number of chunks; one compilation serves a cycle's samples, its segments' steps and
    its band speeds), as NumPy."""
    n = len(a)
    size = -(-max(size, n) // SPEED_CHUNK) * SPEED_CHUNK

    def pad(x):
        return as_array(np.pad(np.asarray(x, np.float64), (0, size - n), mode="edge"))

    v = _edge_speeds(model, pad(a), pad(d), as_array(np.int32(n)), w, eps_inf, zone)
    return np.asarray(v)[:n]


def _band_speed(model, R, w, eps, r, zone):
    """|V| of an edge running at ratio r (independent of a)."""
    a = jnp.asarray(R)
    d = r * equilibrium_displacement(jnp, a, w, model.E_inf)
    return jnp.abs(edge_kinetics(model, a, d, w=w, eps_inf=eps, zone=zone).velocity)


@dataclasses.dataclass(frozen=True)
class Setting:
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


def scene_for(model, setting: Setting, lanes=None) -> Scene:
    """The scene for ``model`` (traceable in the model's parameters).  ``lanes``: for
    the eager simulation, whose numbers are computed on the host and whose band speeds
    come from `edge_speeds` at that many lanes, the samples' program (compiled once for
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
            d = np.array([r_grow, r_recede]) * equilibrium_displacement(
                np, setting.R, setting.w, float(model.E_inf)
            )
            v_grow, v_recede = np.abs(
                edge_speeds(model, w, eps, setting.zone, np.full(2, setting.R), d, lanes)
            )
        else:
            v_grow = _band_speed(model, R, w, eps, r_grow, setting.zone)
            v_recede = _band_speed(model, R, w, eps, r_recede, setting.zone)
    knots = (setting.times, setting.values)  # tuples, or the replay's traced arrays
    if eager:
        knots = _padded_history(*(np.asarray(x, np.float64) for x in knots))
    return Scene(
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


def sample_lanes(ts):
    """The sample times padded to a lane bucket with copies of the last, so that the
    segments (and the replay) of a nearby n_save reuse their compiled programs."""
    return np.concatenate([ts, np.full(lane_bucket(ts.size) - ts.size, ts[-1])])


def in_float64(model):
    def cast(x):
        floating = isinstance(x, jax.Array | np.ndarray | float | np.floating)
        if floating and jnp.issubdtype(jnp.result_type(x), jnp.inexact):
            concrete = not isinstance(x, jax.core.Tracer)  # host values: no compiled cast
            return as_array(np.asarray(x) if concrete else x, np.float64)
        return x

    return jax.tree.map(cast, model)


def branch_targets(scene):
    """The ratio each edge-following mode holds."""
    return {
        FAST_RECEDING: scene.r_recede,
        FAST_GROWING: scene.r_grow,
        QUASI_STATIC: host_or_traced(scene.r_grow)[0].ones_like(scene.r_grow),
    }


def on_branch(scene, y, t, target):
    """One Newton step onto ``r(y, t) = target`` from a point (nearly) on it.

    From the simulated root its value is that root; its derivative is the implicit
    one, ``−(∂r − ∂target)/∂_y r`` (also in t when t is traced).
    """
    r_y = jax.lax.stop_gradient(scene.slopes(y, t)[0])
    return y - (scene.ratio(y, t) - target) / r_y


def fold_on(scene, y, t, target):
    """One Newton step in (y, t) onto the fold ``r = target``, ``∂_y r = 0``.

    From the simulated fold its value is that fold; its derivative is the implicit one.
    """

    def residual(x):
        return jnp.stack([scene.ratio(x[0], x[1]) - target, scene.slopes(x[0], x[1])[0]])

    x = jnp.stack([jnp.asarray(y), jnp.asarray(t)])
    J = jax.lax.stop_gradient(jax.jacfwd(residual)(x))
    x = x - jnp.linalg.solve(J, residual(x))
    return x[0], x[1]


def on_slaved(scene, y, t, h_y):
    """One Newton step onto ``h = 0`` (`Scene.slaved_gap`) from a point on it, with
    the slope ``h_y = ∂h/∂ln a`` the simulation found there: its value is that point,
    its derivative the implicit one (``−∂h/∂h_y``; the slope a number, so the replay
    never differentiates through a derivative of the kinetics)."""
    return y - scene.slaved_gap(y, t) / h_y
