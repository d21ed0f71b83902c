"""A strong-Wolfe line search that evaluates the objective's gradient in one place.

optax's zoom line search branches (``lax.cond``) between widening the interval and
zooming into it, and each branch evaluates the value and gradient: the compiled
program holds two copies of the objective's gradient, which for the fit is the
dwell-time solve and its adjoint.  This search is the same algorithm (Nocedal &
Wright, *Numerical Optimization*, Alg. 3.5 and 3.6: bracketing, then safeguarded
cubic interpolation) with its phases folded into one loop whose body evaluates
the value and gradient once, at the step the previous iteration chose.
"""

import jax
import jax.numpy as jnp

# sufficient decrease and curvature constants (optax's and Nocedal & Wright's)
DECREASE = 1e-4
CURVATURE = 0.9
MAX_STEPS = 20  # value-and-gradient evaluations per search (optax's default)
_EXPAND = 2.0  # step growth while the interval is not bracketed
_KEEP = 0.1  # a cubic step stays this fraction of the interval away from its ends


def _cubic(a, fa, da, b, fb, db):
    """Minimiser of the cubic through ``(a, fa, da)`` and ``(b, fb, db)``, kept inside
    ``[a, b]`` away from its ends; the midpoint where the cubic has none (or an end is
    not finite)."""
    width = b - a
    d1 = da + db - 3.0 * (fa - fb) / jnp.where(width == 0, 1.0, -width)
    disc = d1 * d1 - da * db
    d2 = jnp.sign(width) * jnp.sqrt(jnp.maximum(disc, 0.0))
    denom = db - da + 2.0 * d2
    t = b - width * (db + d2 - d1) / jnp.where(denom == 0, 1.0, denom)
    usable = (disc >= 0) & (denom != 0) & jnp.isfinite(t) & jnp.isfinite(fb) & jnp.isfinite(db)
    lo = jnp.minimum(a, b) + _KEEP * jnp.abs(width)
    hi = jnp.maximum(a, b) - _KEEP * jnp.abs(width)
    return jnp.where(usable, jnp.clip(t, lo, hi), 0.5 * (a + b))


def wolfe_step(value_and_grad, x, direction, value, grad, max_steps=MAX_STEPS, aux=None):
    """A step ``t`` along ``direction`` from ``x`` meeting the strong Wolfe conditions.

    Parameters
    ----------
    value_and_grad
        ``x ↦ (f(x), ∇f(x))``; with ``aux``: ``x ↦ ((f(x), aux(x)), ∇f(x))`` (JAX's
        ``value_and_grad(..., has_aux=True)``).
    x, direction
        The point and a descent direction (``∇f·direction < 0``; otherwise the
        search goes along ``−∇f``).
    value, grad
        ``f`` and ``∇f`` at ``x``.
    aux
        A pytree of the objective's by-products at ``x`` (the fit's dwell times), or
        None: the search returns them at the point it accepts.

    Returns
    -------
    ``(step, direction, value, grad)``: the new point is ``x + step · direction`` (the
    direction searched: the one given, or ``−∇f``); ``value`` and ``grad`` are there.
    With ``aux``, ``(step, direction, value, grad, aux)``.  When no step meets both
    conditions in ``max_steps`` evaluations: the best step with sufficient decrease,
    or 0 when none has it (the point does not move, and the caller's stall test ends
    the minimisation).
    """
    if aux is None:

        def with_no_aux(y):
            f, g = value_and_grad(y)
            return (f, ()), g

        return wolfe_step(with_no_aux, x, direction, value, grad, max_steps, aux=())[:4]
    slope0 = grad @ direction
    descent = slope0 < 0
    direction = jnp.where(descent, direction, -grad)
    slope0 = jnp.where(descent, slope0, -(grad @ grad))
    dtype = value.dtype

    def cond(s):
        return (s["count"] < max_steps) & ~s["done"]

    def body(s):
        t = s["t"]
        (f, a), g = value_and_grad(x + t * direction)
        d = g @ direction
        finite = jnp.isfinite(f) & jnp.all(jnp.isfinite(g))
        too_high = ~finite | (f > value + DECREASE * t * slope0) | (f >= s["lo_f"])
        flat = jnp.abs(d) <= -CURVATURE * slope0
        done = ~too_high & flat
        # the new interval [lo, hi]: lo keeps the lowest point with sufficient decrease
        # (the accepted one once both conditions hold: the search ends there)
        new_lo = ~too_high
        up_slope = d * (s["hi_t"] - s["lo_t"]) >= 0
        swap = new_lo & ~flat & jnp.where(s["bracketed"], up_slope, d >= 0)
        hi_t = jnp.where(too_high, t, jnp.where(swap, s["lo_t"], s["hi_t"]))
        hi_f = jnp.where(too_high, f, jnp.where(swap, s["lo_f"], s["hi_f"]))
        hi_d = jnp.where(too_high, d, jnp.where(swap, s["lo_d"], s["hi_d"]))
        bracketed = s["bracketed"] | too_high | swap
        out = {
            "lo_t": jnp.where(new_lo, t, s["lo_t"]),
            "lo_f": jnp.where(new_lo, f, s["lo_f"]),
            "lo_d": jnp.where(new_lo, d, s["lo_d"]),
            "lo_g": jnp.where(new_lo, g, s["lo_g"]),
            "lo_aux": jax.tree.map(lambda n, o: jnp.where(new_lo, n, o), a, s["lo_aux"]),
            "hi_t": hi_t,
            "hi_f": hi_f,
            "hi_d": hi_d,
            "bracketed": bracketed,
            "count": s["count"] + 1,
            "done": done,
        }
        zoom = _cubic(out["lo_t"], out["lo_f"], out["lo_d"], hi_t, hi_f, hi_d)
        out["t"] = jnp.where(bracketed, zoom, _EXPAND * t)
        return out

    init = {
        "lo_t": jnp.zeros((), dtype),
        "lo_f": value,
        "lo_d": slope0,
        "lo_g": grad,
        "lo_aux": aux,
        "hi_t": jnp.zeros((), dtype),
        "hi_f": value,
        "hi_d": slope0,
        "bracketed": jnp.asarray(False),
        "count": jnp.asarray(0),
        "done": jnp.asarray(False),
        "t": jnp.ones((), dtype),
    }
    s = jax.lax.while_loop(cond, body, init)
    # the accepted step, else the best decrease found (0 when none)
    return s["lo_t"], direction, s["lo_f"], s["lo_g"], s["lo_aux"]
