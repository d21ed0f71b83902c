"""Stable per-mode kernels of the Barthel–Frétigny functionals.

For one exponential retardation mode ``exp(-t/tau)`` and ``x = t/tau`` the three
functionals (Eq_Phi_0, Eq_Effective_Compliance_Opening, Eq_Effective_Compliance_Closing)
reduce to

    K0(x)  = (1 - e^-x) / x
    Kop(x) = 2 (x - 1 + e^-x) / x^2
    Kcl(x) = 2 (1 - (1 + x) e^-x) / x^2

We evaluate their *complements* ``1 - K``.  All three complements are positive and
vanish like ``x`` at small ``x``, so a functional assembled as
``k + sum_i c_i (1 - K(x_i))`` is a sum of positive terms, each with full relative
accuracy: no cancellation survives even for ``k = 1e-6``.

Each complement has two branches selected with the double-``where`` idiom, so the
branch that is not taken is evaluated on a harmless dummy argument and never poisons
gradients with NaN or inf:

* ``x < 1``: a Taylor series (Horner form, `_SERIES_TERMS` terms; truncation error
  below float64 rounding on ``[0, 1)``);
* ``x >= 1``: the closed form rearranged as ``(2/x)(...)`` so that ``x**2`` is never
  formed (no overflow up to the largest float), clamped at ``1/eps**2`` beyond which
  every complement equals 1 to working precision.
"""

import math

import jax.numpy as jnp
import numpy as np

from ._misc import show

_SERIES_TERMS = 18  # alternating series on [0, 1): term 18 is < 1e-17 of the sum


def _series_coefficients(kind: str) -> tuple[float, ...]:
    """Coefficients a_j of ``1 - K(x) = x * sum_j a_j (-x)^j`` (host float64)."""
    j = np.arange(_SERIES_TERMS, dtype=np.float64)
    fact = np.array([math.factorial(int(m)) for m in j + 3], dtype=np.float64)
    if kind == "coupling":  # 1 - K0 = x sum (-x)^j / (j+2)!
        a = (j + 3) / fact
    elif kind == "opening":  # 1 - Kop = 2x sum (-x)^j / (j+3)!
        a = 2.0 / fact
    elif kind == "closing":  # 1 - Kcl = 2x sum (-x)^j (j+2) / (j+3)!
        a = 2.0 * (j + 2) / fact
    else:  # pragma: no cover - guarded by callers
        raise ValueError(kind)
    return tuple(float(v) * (-1.0) ** int(m) for m, v in zip(j, a))


_COEFFS = {kind: _series_coefficients(kind) for kind in ("coupling", "opening", "closing")}
KINDS = tuple(_COEFFS)


def _series_terms(dtype) -> int:
    """Terms needed on [0, 1): the j-th is below (j+3)!^-1 of the first term's scale."""
    eps = float(jnp.finfo(dtype).eps)
    for j in range(_SERIES_TERMS):
        if 6.0 / math.factorial(j + 3) < 0.25 * eps:
            return j
    return _SERIES_TERMS


def _series(kind: str, x):
    acc = jnp.zeros_like(x)
    for a in reversed(_COEFFS[kind][: _series_terms(x.dtype)]):
        acc = acc * x + a
    return x * acc


def _closed(kind: str, x):
    e = jnp.expm1(-x)
    inv = 1.0 / x  # one division, shared (by XLA) between kernels of the same x
    k0 = -e * inv  # (1 - e^-x)/x, exact to rounding for every x > 0
    if kind == "coupling":
        return 1.0 - k0
    if kind == "opening":
        return 1.0 - 2.0 * inv * (1.0 - k0)
    # closing; e^-x = 1 + expm1(-x) is accurate enough for x >= 1 (one exp fewer)
    return 1.0 - 2.0 * inv * (k0 - (1.0 + e))


def complement_kernel(kind: str, x):
    """``1 - K(x)`` for ``kind`` in ``{"coupling", "opening", "closing"}``.

    Parameters
    ----------
    kind
        ``"coupling"`` (φ0, Eq_Phi_0), ``"opening"`` (φ1,op,
        Eq_Effective_Compliance_Opening) or ``"closing"`` (φ1,cl,
        Eq_Effective_Compliance_Closing).
    x
        ``t / tau >= 0``, any floating dtype; ``inf`` is allowed.

    Returns
    -------
    Array of the dtype of ``x``: relative accuracy of a few ulp for all ``x`` in
    ``[0, inf]``, NaN-free values and derivatives.
    """
    if kind not in _COEFFS:
        raise ValueError(f"kernel kind must be one of {KINDS}, got {show(kind)}")
    x = jnp.asarray(x)
    xmax = 1.0 / float(jnp.finfo(x.dtype).eps) ** 2
    small = x < 1.0
    x_small = jnp.where(small, x, 0.5)
    x_large = jnp.minimum(jnp.where(small, 2.0, x), xmax)
    return jnp.where(small, _series(kind, x_small), _closed(kind, x_large))


def crack_complements(x, growing):
    """The crack-tip complement and its slope partner, per lane's crack, in one pass.

    Where ``growing`` (broadcast against ``x``) is set: ``1 - Kcl(x)`` and the creep
    complement ``1 - e^-x``; elsewhere ``1 - Kop(x)`` and ``1 - K0(x)``: the two
    kernels `jkr_jax._functionals.normalised_with_slope` needs for a closing or an
    opening crack.  Evaluating both cracks and selecting afterwards would cost four
    series and closed forms per mode; here the crack's series takes its
    coefficients per lane (selected on the lane, not per mode), so a mixed batch
    (the fit's receding and growing points) costs two.  Same branches, accuracy and
    NaN-free derivatives as `complement_kernel`.
    """
    x = jnp.asarray(x)
    xmax = 1.0 / float(jnp.finfo(x.dtype).eps) ** 2
    small = x < 1.0
    x_small = jnp.where(small, x, 0.5)
    x_large = jnp.minimum(jnp.where(small, 2.0, x), xmax)
    n = _series_terms(x.dtype)
    acc = jnp.zeros_like(x_small)
    for a_op, a_cl in reversed(list(zip(_COEFFS["opening"][:n], _COEFFS["closing"][:n]))):
        acc = acc * x_small + jnp.where(growing, a_cl, a_op)
    crack_small = x_small * acc
    crack_large = jnp.where(growing, _closed("closing", x_large), _closed("opening", x_large))
    crack = jnp.where(small, crack_small, crack_large)
    creep = -jnp.expm1(-jnp.minimum(x, xmax))  # exact for every x
    coupling = jnp.where(small, _series("coupling", x_small), _closed("coupling", x_large))
    return crack, jnp.where(growing, creep, coupling)


def log_float_max(dtype) -> float:
    """A logarithm safely below overflow: ``exp`` of it is finite in ``dtype``."""
    return 0.9 * math.log(float(jnp.finfo(dtype).max))


def log_x_max(dtype) -> float:
    """Largest ``log(t/tau)`` worth forming: beyond it every complement is 1."""
    return 2.0 * math.log(1.0 / float(jnp.finfo(dtype).eps)) + 1.0
