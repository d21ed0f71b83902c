"""An independent reference for the displacement-controlled JKR cycle (scipy, float64).

Written from ``docs/theory.md`` (edge kinetics) without the library: the Prony
functionals in closed form (series at small x), the dwell time by Brent's method and the
edge's ODE by scipy's Radau, with the same modes as `jkr_jax.jkr_cycle`:

* out of contact while δ < 0; contact at δ = 0 on the fast growing branch;
* a fast branch holds ρ = (d/d_eq)² at its band end (``k(1+f)`` growing, ``(1−f)/k``
  receding) while its own speed exceeds the edge speed there;
* between, ``da/dt = ±V(ρ)`` with ``G_eff(V)/w = ρ``;
* the receding branch separates at its fold (at once when entered inside it).
"""

import math

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

QUICK = 1e6  # an edge faster than this many radii per history piece moves in ln a, not t
_SERIES_BELOW = 0.1  # x below which the kernels are summed as series (no cancellation)
_M = np.arange(14.0)
_FACT = np.array([math.factorial(m) for m in range(17)], float)
_SERIES = {  # K(x) = Σ_m s_m (−x)^m
    "coupling": 1 / _FACT[1:15],
    "opening": 2 / _FACT[2:16],
    "closing": 2 * (_M + 1) / _FACT[2:16],
}


def _direct(kind, x, xp):
    """K(x) in closed form (``xp``: `math` for a scalar, NumPy for an array)."""
    em = xp.expm1(-x)
    if kind == "coupling":
        return -em / x
    if kind == "opening":
        return 2 * (x + em) / x**2
    return 2 * (-em - x * xp.exp(-x)) / x**2


def kernel(kind, x):
    """K(x) of exponential modes (array x): ``coupling``, ``opening`` or ``closing``."""
    x = np.asarray(x, float)
    small = x < _SERIES_BELOW
    series = np.polynomial.polynomial.polyval(-np.where(small, x, 0.0), _SERIES[kind])
    return np.where(small, series, _direct(kind, np.where(small, 1.0, x), np))


def _kernel_scalar(kind, x):
    if x < _SERIES_BELOW:
        return math.fsum(s * (-x) ** m for m, s in enumerate(_SERIES[kind]))
    return _direct(kind, x, math)


def psi(kind, c, tau, t):
    """Normalised functional ``k + Σ c_i (1 − K(t/τ_i))`` of a Prony series."""
    if len(c) <= 8:  # a Python loop beats NumPy's call overhead on a few modes
        return 1.0 - math.fsum(ci * _kernel_scalar(kind, t / ti) for ci, ti in zip(c, tau))
    return float(1.0 - np.sum(np.asarray(c) * kernel(kind, t / np.asarray(tau, float))))


def edge_speed(c, tau, eps_inf, rho):
    """|da/dt| of an edge with ``G_eff/w = rho`` inside the band (0 at rest).

    Receding ``ρ = 1/ψ1,op(t_r)``, growing ``ρ = ψ0(t_r)²/ψ1,cl(t_r)``; then
    ``V = ε_inf/(ψ1(t_r) t_r)``.
    """
    if rho == 1.0:
        return 0.0
    growing = rho < 1

    def log_g(s):
        t = math.exp(s)
        if growing:
            return 2 * math.log(psi("coupling", c, tau, t)) - math.log(psi("closing", c, tau, t))
        return -math.log(psi("opening", c, tau, t))

    lo, hi = math.log(min(tau)) - 80, math.log(max(tau)) + 80
    s = brentq(lambda s: log_g(s) - math.log(rho), lo, hi, xtol=1e-12, rtol=1e-13, maxiter=500)
    t = math.exp(s)
    return eps_inf / (psi("closing" if growing else "opening", c, tau, t) * t)


def _solve(rhs, span, y0, events):
    sol = solve_ivp(
        rhs, span, y0, method="Radau", rtol=1e-9, atol=1e-12, events=events, dense_output=True
    )
    if sol.status < 0:
        raise RuntimeError(f"Radau failed from {span[0]}: {sol.message}")
    return sol


def cycle_reference(c, tau, *, E, R, w, eps_inf, times, values, f, sample_times):
    """Radius and force at ``sample_times``, the pull-off and the separation.

    Returns a dict: ``radius``, ``force`` (arrays; 0 out of contact), ``pull_off``
    (most tensile force: the samples, a fast branch's minimum, the separation),
    ``separation`` (``(time, force)`` or None), ``segments`` (``(mode, t0, t1)``).
    """
    k = 1.0 - math.fsum(c)
    times, values = np.asarray(times, float), np.asarray(values, float)
    rates = np.diff(values) / np.diff(times)

    def delta(t):
        return float(np.interp(t, times, values))

    def rate(t):
        return float(rates[min(np.searchsorted(times, t, "right") - 1, rates.size - 1)])

    def rho(a, t):
        d = a * a / R - delta(t)
        return math.copysign(d * d / (2 * math.pi * a * w / E), d)

    def force(a, t):
        return E * (4 * a**3 / (3 * R) - 2 * a * (a * a / R - delta(t)))

    def branch(r_star):
        """x = √a on ρ = r_star: ``x⁴/R − b x = δ``, stable above the fold x_f."""
        b = math.sqrt(r_star * 2 * math.pi * w / E)
        return b, (b * R / 4) ** (1 / 3)

    def branch_radius(r_star, t):
        b, x_fold = branch(r_star)

        def g(x):
            return x**4 / R - b * x - delta(t)

        hi = 2 * x_fold
        while g(hi) < 0:
            hi *= 2
        return brentq(g, x_fold, hi, xtol=1e-300, rtol=1e-15) ** 2

    def branch_speed(r_star, t):
        a = branch_radius(r_star, t)
        d = a * a / R - delta(t)
        return rate(t) * 2 * d / (4 * d * a / R - r_star * 2 * math.pi * w / E)

    def speed(a, t):  # signed da/dt, ρ clamped into the band
        r = min(max(rho(a, t), rho_grow), rho_recede)
        return math.copysign(edge_speed(c, tau, eps_inf, r), 1 - r)

    def _quick(a, t, span):  # the edge's time scale a/|V| is far below the history's
        return abs(speed(a, t)) * span > QUICK * a

    def band_end(a, t):
        return rho(a, t) - rho_recede

    def _in_time(a, t, end, span):
        """Radau on ln a(t), until the knot, the band's end or a quick edge."""

        def rhs(s, y):
            return [speed(math.exp(y[0]), s) / math.exp(y[0])]

        def at_end(s, y):
            return band_end(math.exp(y[0]), s)

        def too_quick(s, y):
            a_ = math.exp(y[0])
            return abs(speed(a_, s)) * span - 10 * QUICK * a_

        at_end.terminal, at_end.direction = True, 1
        too_quick.terminal, too_quick.direction = True, 1
        sol = _solve(rhs, (t, end), [math.log(a)], [at_end, too_quick])
        t_end = float(sol.t[-1])
        radius = lambda s: math.exp(sol.sol(s)[0])  # noqa: E731
        return ("slow", t, t_end, None, radius), t_end, sol.t_events[0].size > 0

    def _in_radius(a, t, end, span):
        """Radau on t(ln a) while the edge is quick: it moves in ln a at almost fixed t."""
        sign = math.copysign(1.0, speed(a, t))

        def rhs(y, z):
            a_ = math.exp(y)
            return [a_ / speed(a_, z[0])]

        def at_end(y, z):
            return band_end(math.exp(y), z[0])

        def slow_again(y, z):
            a_ = math.exp(y)
            return 10 * abs(speed(a_, z[0])) * span - QUICK * a_

        def at_knot(y, z):
            return z[0] - end

        at_end.terminal, slow_again.terminal, at_knot.terminal = True, True, True
        at_end.direction, slow_again.direction, at_knot.direction = 1, -1, 1
        y0 = math.log(a)
        sol = _solve(rhs, (y0, y0 + 5 * sign), [t], [at_end, slow_again, at_knot])
        y1 = float(sol.t[-1])
        t_end = min(float(sol.y[0, -1]), end)

        def radius(s):  # t(ln a) is monotone: invert it
            if s >= t_end:
                return math.exp(y1)
            return math.exp(brentq(lambda y: sol.sol(y)[0] - s, y0, y1, xtol=1e-15))

        return ("slow", t, t_end, None, radius), t_end, sol.t_events[0].size > 0

    rho_grow, rho_recede = k * (1 + f), (1 - f) / k
    v_grow = edge_speed(c, tau, eps_inf, rho_grow)
    segments, pulls, separation = [], [], None
    if values[0] >= 0:
        raise ValueError("the reference starts out of contact (δ(0) < 0)")
    i = int(np.nonzero(values >= 0)[0][0])
    t = times[i - 1] - values[i - 1] / rates[i - 1]  # δ rises through 0
    segments.append(("separated", times[0], t, None))
    mode, a = "fast growing", branch_radius(rho_grow, t)
    while t < times[-1] and separation is None:
        end = float(times[np.searchsorted(times, t, "right")])  # the next knot
        if mode == "fast growing":
            inside = end * (1 - 1e-15)
            if branch_speed(rho_grow, inside) > v_grow:
                segments.append((mode, t, end, rho_grow))
                t, a = end, branch_radius(rho_grow, end)
                continue
            if branch_speed(rho_grow, t) > v_grow:
                t_exit = brentq(lambda s: branch_speed(rho_grow, s) - v_grow, t, inside, xtol=1e-15)
            else:
                t_exit = t
            segments.append((mode, t, t_exit, rho_grow))
            t, a, mode = t_exit, branch_radius(rho_grow, t_exit), "slow"
        elif mode == "slow":
            span = end - times[np.searchsorted(times, t, "right") - 1]  # this knot piece
            seg, t_end, hit = (_in_radius if _quick(a, t, span) else _in_time)(a, t, end, span)
            segments.append(seg)
            t, a = t_end, seg[4](t_end)
            if end - t < 1e-12 * span:  # at the knot, up to the integrator's rounding
                t = end
            mode = "fast receding" if hit else mode
        else:  # fast receding, down to the fold
            b, x_fold = branch(rho_recede)
            if a <= x_fold**2 * (1 + 1e-12):
                separation = (t, force(a, t))
                break
            delta_fold = x_fold**4 / R - b * x_fold
            if delta(end) > delta_fold:
                segments.append((mode, t, end, rho_recede))
                t, a = end, branch_radius(rho_recede, end)
                continue
            t_fold = t + (delta_fold - delta(t)) / rate(t)
            segments.append((mode, t, t_fold, rho_recede))
            if a > (3 * R * b / 4) ** (2 / 3):  # passes the branch's most tensile force
                pulls.append(-1.5 * math.pi * rho_recede * w * R)
            separation = (t_fold, force(x_fold**2, t_fold))
            t = t_fold
    radius, forces = [], []
    for s in sample_times:
        seg = next((g for g in segments if g[1] <= s <= g[2]), None)
        if seg is None or seg[0] == "separated":
            radius.append(0.0)
            forces.append(0.0)
            continue
        a_ = seg[4](s) if seg[0] == "slow" else branch_radius(seg[3], s)
        radius.append(a_)
        forces.append(force(a_, s))
    forces = np.asarray(forces)
    pulls.append(float(forces.min()))
    if separation is not None:
        pulls.append(separation[1])
    return {
        "radius": np.asarray(radius),
        "force": forces,
        "pull_off": min(pulls),
        "separation": separation,
        "segments": [g[:3] for g in segments],
    }
