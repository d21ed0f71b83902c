"""`jkr_cycle`: the host loop that chains slow, fast, slaved and quasi-static
segments, folds, jumps and separation along an imposed history."""

import math
import warnings

import diffrax as dfx
import numpy as np

from .._adhesion import validate_model_and_length
from .._creep import AbstractCreep
from .._kinetics import GROWING, RECEDING, REST
from .._runtime._arrays import as_array, x64
from .._runtime._buckets import lane_bucket
from .._runtime._checks import check_finite, check_increasing, check_positive, show
from .._zone import DOUBLE_HERTZ, AbstractZone, check_zone
from ._host import (
    SLAVE_EXIT,
    SLAVED_MARGIN,
    fold_point,
    host_of,
    point_at,
    project,
    sampled,
    slaved_root,
    slaved_run,
    slaved_start,
    slaved_values,
    slow_pace,
    stable_root,
    tail_start,
)
from ._result import CycleResult, Piece
from ._scene import (
    CONTROLS,
    FAST_GROWING,
    FAST_RECEDING,
    FOLD_SLOPE,
    QUASI_STATIC,
    RUNAWAY,
    SEPARATED,
    SLAVED,
    SLOW,
    Setting,
    branch_targets,
    in_float64,
    sample_lanes,
    scene_for,
)
from ._segment import integrate_segment, runaway_tail, settle

MAX_SEGMENTS = 10_000
SMALL_CONTACT = 0.5  # a contact radius beyond this fraction of R is warned of
STALL_LIMIT = 200  # segments in a row that barely advance: the cycle is stuck
# a slow segment pauses after SLAVE_BUDGET steps, or starts after SLAVE_CHATTER segments
# in a row that barely advanced; if there the edge's relaxation rate −∂h/∂ln a
# (`Scene.slaved_gap`) times the history's segment (`Scene.stiffness`) is at least
# SLAVE_ENTER, it follows h = 0 (``slaved``) until that falls below SLAVE_EXIT (the lag
# it neglects is ~1/stiffness of r's change), or ∂ln r/∂ln a below SLAVE_FOLD (a fold)
SLAVE_BUDGET = 500
SLAVE_CHATTER = 4
SLAVED_TOLERANCE = 1e-4  # |predictor − root| in ln a that sizes the slaved march's steps


def check_history(times, values):
    """``(times, values)`` of a piecewise-linear history as float64 arrays: 1-D, the
    same length >= 2, finite, times strictly increasing; else a ValueError."""
    times = np.asarray(times, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    if times.ndim != 1 or times.shape != values.shape or times.size < 2:
        raise ValueError(
            f"times and values must be 1-D of the same length >= 2, got shapes {times.shape} "
            f"and {values.shape}"
        )
    check_finite("times", times)
    check_finite("values", values)
    check_increasing("times", times)
    return times, values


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
    save_at=None,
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
    save_at
        The output times themselves (s: increasing, inside the history), in place of
        ``n_save`` equally spaced ones: a measured record's sample times, for instance.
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
    times, values = check_history(times, values)
    check_positive("R", R)
    check_positive("w", w)
    if isinstance(n_save, bool) or not isinstance(n_save, int) or n_save < 2:
        raise ValueError(f"n_save must be an integer >= 2, got {show(n_save)}")
    ts = (
        np.linspace(times[0], times[-1], n_save) if save_at is None else _save_times(save_at, times)
    )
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
        model = in_float64(model)
        k, f = float(model.k), fast_tolerance
        setting = Setting(
            tuple(times.tolist()), tuple(values.tolist()), control, float(R), float(w),
            float(length), length_name == "eps_inf", f, k * (1 + f) >= 1 or (1 - f) / k <= 1,
            zone,
        )  # fmt: skip
        scene = scene_for(model, setting, lanes=lane_bucket(ts.size))
        result = _simulate(scene, setting, ts, rtol, atol, max_steps)
    _check_small_contact(result, float(R))
    return result


def _save_times(save_at, times) -> np.ndarray:
    """`jkr_cycle`'s ``save_at``, checked: 2 or more increasing times inside the history."""
    ts = np.asarray(save_at, np.float64)
    if ts.ndim != 1 or ts.size < 2 or not np.all(np.isfinite(ts)):
        raise ValueError(f"save_at must be 2 or more finite times, got {show(save_at)}")
    check_increasing("save_at", ts)
    if ts[0] < times[0] or ts[-1] > times[-1]:
        raise ValueError(
            f"save_at runs {ts[0]:g} .. {ts[-1]:g} s, outside the history's "
            f"{times[0]:g} .. {times[-1]:g} s"
        )
    return ts


def _check_small_contact(result, R):
    """Warn where the contact outgrows the sphere: JKR's half-space takes a ≪ R, and a
    radius beyond R is a modulus in the wrong unit (an mm-t-s card's MPa read as Pa)."""
    a = np.nanmax(np.asarray(result.radius, np.float64), initial=0.0)
    if a > SMALL_CONTACT * R:
        warnings.warn(
            f"the contact radius reaches {a:.3g} m, {a / R:.2g} R (R = {R:g} m): the JKR "
            "theory assumes a << R; is the modulus (E_inf*) in Pa?",
            stacklevel=3,
        )


def _simulate(scene, setting, ts, rtol, atol, max_steps):
    tolerances = (as_array(rtol), as_array(atol))
    times, values = np.asarray(setting.times), np.asarray(setting.values)
    n_save = ts.size
    lanes = lane_bucket(n_save)
    ts_lanes = as_array(sample_lanes(ts))
    t_end = float(times[-1])
    y_samples = np.full(n_save, np.nan)
    h_y_samples = np.ones(n_save)  # ∂h/∂ln a at the slaved samples (`on_slaved`)
    mode_samples = np.full(n_save, SEPARATED, dtype=object)
    events, segments, plan = [], [], []
    scale = (setting.w * setting.R**2 / float(scene.model.E_inf)) ** (1 / 3)
    targets = {mode: float(r) for mode, r in branch_targets(scene).items()}
    separation = None  # (force, time, ln a) at the first separation

    def jump(t, y, branch):
        """The edge cannot stay at (t, y) on ``branch``: jump along it, or separate."""
        nonlocal separation
        rate = point_at(scene, y, t)["branch_rate"]
        receding = branch == FAST_RECEDING or (branch == QUASI_STATIC and rate < 0)
        y_new = stable_root(scene, t, targets[branch], y, outward=not receding)
        a = math.exp(y)
        if y_new is None:
            if separation is None:
                separation = (point_at(scene, y, t)["force"], t, y)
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
            r = point_at(scene, y, t)["ratio"]
            lo, hi = targets[FAST_GROWING] * (1 + 1e-9), targets[FAST_RECEDING] * (1 - 1e-9)
            if not lo < r < hi:
                y = project(scene, y, t, min(max(r, lo), hi))[0]
            return SLOW, y, "continue"
        if mode == SLAVED:  # onto h = 0 (re-placed at a kink of the history)
            slaved = slaved_root(scene, y, t)
            if slaved is not None and slaved[1] >= SLAVE_EXIT:
                return SLAVED, slaved[0], "slaved"
            return place(t, y, SLOW)
        y_on, slope, miss = project(scene, y, t, targets[mode])
        if not (slope > FOLD_SLOPE * targets[mode] and miss < 1e-6 * targets[mode]):
            return jump(t, y, mode)
        # the conditions just after t: at a kink of the history the rates jump, and
        # the segment integrates the right-hand side (evaluated at the kink itself, a
        # branch that stops there would be re-entered for ever)
        t_probe = min(t + 1e-9 * (t_end - float(times[0])), t_end)
        conditions = point_at(scene, y_on, t_probe)["conditions"][mode]
        if mode != QUASI_STATIC:
            conditions[1] += margin * (host.v_grow if mode == FAST_GROWING else host.v_recede)
        if not (conditions > 0).all():  # slower than the band's edge speed: the kinetics ODE
            return place(t, y_on, SLOW)
        return mode, y_on, "root"

    host = host_of(scene)
    t, steps, stalled, margin, slow_steps = float(times[0]), 0, 0, 0.0, 0
    if setting.control == "displacement" and values[0] < 0:
        mode, y, start = SEPARATED, None, None
    else:
        y = stable_root(scene, t, 1.0, math.log(1e4 * scale), outward=False)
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
            y = stable_root(scene, t, targets[branch], math.log(1e-6 * scale), outward=True)
            events.append((t, "contact", 0.0, math.exp(y)))
            mode, y, start = place(t, y, branch)
            if start == "continue":  # slow from the contact on: solved on the branch
                start = "root"  # (replay: the contact radius is a root of r = r_grow)
            continue
        history = t_end - float(times[0])
        if mode == SLOW and stalled >= SLAVE_CHATTER:  # bouncing at a band's end: stiff?
            mode, y, start = slaved_start(scene, y, t) or (mode, y, start)
        piece = dict(mode=mode, t0=t, start=start, y0=y, which=-1, t_tail=math.nan, margin=margin)
        t_from, y_from, immediate, paused = t, y, False, False
        if mode == SLOW:  # faster than the history's time resolves: in r, not in t
            pace, approach = slow_pace(scene, y, t, lanes)
            immediate = RUNAWAY * history * min(pace, approach) >= 1.0
            if not immediate and RUNAWAY * history * pace > 1.0:
                run = settle(scene, as_array(y), as_array(t), *tolerances, max_steps)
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
            t_stop, y_stop, which, on_h, run_steps = slaved_run(
                scene, t, y, t_to, ts, SLAVED_TOLERANCE
            )
            steps += run_steps
            inside = np.fromiter(on_h, int, len(on_h))
            y_samples[inside], h_y_samples[inside] = np.reshape(list(on_h.values()), (-1, 2)).T
            mode_samples[inside] = mode
            h_y0 = slaved_values(scene, y, t)[1]
            if t in ts:  # (the start itself is a sample)
                y_samples[ts == t], mode_samples[ts == t], h_y_samples[ts == t] = y, mode, h_y0
            t_h = np.nextafter(t_stop, -np.inf) if which is None and t_stop < t_end else t_stop
            piece.update(h_y0=h_y0, h_y1=slaved_values(scene, y_stop, t_h)[1])
            segments.append((mode, t, t_stop))
            event = which is not None
        elif immediate:  # a runaway from the start: no time to integrate
            t_stop, y_stop, event = t, y, True
            segments.append((mode, t, t_stop))
        else:
            at = (as_array(t_from), as_array(y_from), as_array(t_to))  # traced: no recompiles
            sol = integrate_segment(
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
            new = slaved_start(scene, y_stop, t_stop) or (SLOW, y_stop, "paused")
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
            plan.append(Piece(**piece, end="end", then="move"))
            break
        else:
            stop = point_at(scene, y_stop, t_stop)
            at_stop = stop["conditions"][mode]
            if mode == SLOW:
                fastest = min(slow_pace(scene, y_stop, t_stop, lanes))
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
                    t_tail = tail_start(scene, *steps_at, targets[branch], lanes)
                piece.update(t_tail=t_tail)
                if runaway:
                    run = runaway_tail(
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
                y_f, t_f = fold_point(scene, y_stop, t_stop, targets[mode])
                if abs(t_f - t_stop) < 1e-3 * (t_end - float(times[0])):
                    y_stop, t_stop, end = y_f, t_f, "fold"
                new = jump(t_stop, y_stop, mode)
            else:  # the branch slowed to the band's edge speed: back to the kinetics ODE
                new = place(t_stop, y_stop, SLOW)
        piece.update(t1=t_stop, which=-1 if which is None else which)
        then = "separate" if new[0] == SEPARATED else "move"
        plan.append(Piece(**piece, end=end, then=then))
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
        y[i] = project(scene, y[i], ts[i], targets[modes[i]])[0]
    a = np.exp(y)
    p = sampled(scene, y, ts, lane_bucket(len(ts)))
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
        y_t = project(scene, float(np.interp(t, ts, y)), t, target)[0]
        return y_t, point_at(scene, y_t, t)["force"]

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
