"""One segment of a cycle: the kinetics integrated in time by diffrax, with
events at the band's ends and folds; and the runaway tails, integrated in the ratio
``r`` where the edge would reach its band's end faster than time steps can follow."""

import dataclasses

import diffrax as dfx
import jax
import jax.numpy as jnp
import optimistix as optx

from .._runtime._xla import fast_jit
from ._scene import RUNAWAY, Scene, event_conditions, mode_rate

R_FIRST_STEP = 1e-3  # the first step of an integration in r moves ln a by this much


@fast_jit
def integrate_segment(
    scene: Scene, mode: str, t0, y0, t1, ts, rtol, atol, max_steps: int, events=True, at=None,
    adjoint=None, margin=0.0,
):  # fmt: skip
    """Integrate one segment from ``(t0, y0)`` until ``t1`` or (with events) the first
    event.  Without events it is the differentiable replay of a known segment; ``at``
    (a time) adds the solution there as a third output (dense output of the same
    solve).  The tolerances are arrays (traced), so that changing them does not
    recompile.  ``adjoint``: diffrax's (`dfx.ForwardMode` for the replay, which is
    differentiated in forward mode only).  ``margin`` (traced): a fast branch ends below
    (1 − margin) of the band's end speed (`SLAVED_MARGIN`)."""
    rate = mode_rate(scene, mode)
    conditions = event_conditions(scene, mode)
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


def tail_in_r(scene, y_x, t_x, target, rtol, atol, max_steps):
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


runaway_tail = fast_jit(tail_in_r)  # the simulation's run of a runaway edge (eager)


@fast_jit
def settle(scene, y_x, t_x, rtol, atol, max_steps: int):
    """A slow edge that starts faster than the history's time can resolve (a contact
    or jump placed where the band's speed is astronomical) and slows down: its motion
    integrated in r, as `tail_in_r`'s, from (t_x, y_x) until its rate falls to half the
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
