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

* ``x < 1``: a Taylor series.  All three are built on one series,
  ``φ3(x) = Σ_j (−x)^j/(j+3)!`` (Horner form, `_SERIES_TERMS` terms; truncation
  error below float64 rounding on ``[0, 1)``), with ``φ2 = 1/2 − x φ3``:
  ``1 − K0 = x φ2``, ``1 − Kop = 2x φ3``, ``1 − Kcl = 2x (φ2 − φ3)``.  Neither
  difference cancels on ``[0, 1)`` (``φ2 ≥ 1/3``, ``φ2 − φ3 ≥ 0.23``), and the kernels
  of one ``x`` share the series: a mixed batch's two kernels cost one series, not two,
  and XLA can merge the series of functionals evaluated at the same times;
* ``x >= 1``: the closed form rearranged as ``(2/x)(...)`` so that ``x**2`` is never
  formed (no overflow up to the largest float), clamped at ``1/eps**2`` beyond which
  every complement equals 1 to working precision.
"""

import math

import jax.numpy as jnp

from ._runtime._checks import show

_SERIES_TERMS = 18  # alternating series on [0, 1): term 18 is < 1e-17 of the sum


def _phi3_coefficients() -> tuple[float, ...]:
    """Coefficients of ``φ3(x) = Σ_j a_j x^j``, ``a_j = (−1)^j/(j+3)!`` (host float64)."""
    return tuple((-1.0) ** j / math.factorial(j + 3) for j in range(_SERIES_TERMS))


_PHI3 = _phi3_coefficients()
KINDS = ("coupling", "opening", "closing")


def _series_terms(dtype) -> int:
    """Terms needed on [0, 1): the j-th is below (j+3)!^-1 of the first term's scale."""
    eps = float(jnp.finfo(dtype).eps)
    for j in range(_SERIES_TERMS):
        if 6.0 / math.factorial(j + 3) < 0.25 * eps:
            return j
    return _SERIES_TERMS


def _phi3(x):
    """``φ3(x) = Σ_j (−x)^j/(j+3)! = (e^−x − 1 + x − x²/2)/(−x³)`` on ``[0, 1)``."""
    acc = jnp.zeros_like(x)
    for a in reversed(_PHI3[: _series_terms(x.dtype)]):
        acc = acc * x + a
    return acc


def _from_phi3(kind: str, x, phi3):
    """``1 − K(x)`` of ``kind`` from ``φ3(x)`` (small ``x``; see the module's notes)."""
    if kind == "opening":
        return 2.0 * x * phi3
    if kind == "coupling":
        return x * (0.5 - x * phi3)
    return 2.0 * x * (0.5 - (1.0 + x) * phi3)  # closing: 2x (φ2 − φ3)


def _series(kind: str, x):
    return _from_phi3(kind, x, _phi3(x))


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
    if kind not in KINDS:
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
    series and closed forms per mode; here all three small-``x`` kernels come from
    one series (`_phi3`), so a mixed batch (the fit's receding and growing points)
    costs one.  Same branches, accuracy and NaN-free derivatives as
    `complement_kernel`.
    """
    x = jnp.asarray(x)
    xmax = 1.0 / float(jnp.finfo(x.dtype).eps) ** 2
    small = x < 1.0
    x_small = jnp.where(small, x, 0.5)
    x_large = jnp.minimum(jnp.where(small, 2.0, x), xmax)
    phi3 = _phi3(x_small)  # one series for every kernel of the lane
    closing, opening = (_from_phi3(kind, x_small, phi3) for kind in ("closing", "opening"))
    crack_small = jnp.where(growing, closing, opening)
    crack_large = jnp.where(growing, _closed("closing", x_large), _closed("opening", x_large))
    crack = jnp.where(small, crack_small, crack_large)
    creep = -jnp.expm1(-jnp.minimum(x, xmax))  # exact for every x
    coupling_small = _from_phi3("coupling", x_small, phi3)
    coupling = jnp.where(small, coupling_small, _closed("coupling", x_large))
    return crack, jnp.where(growing, creep, coupling)


def log_float_max(dtype) -> float:
    """A logarithm safely below overflow: ``exp`` of it is finite in ``dtype``."""
    return 0.9 * math.log(float(jnp.finfo(dtype).max))


def log_x_max(dtype) -> float:
    """Largest ``log(t/tau)`` worth forming: beyond it every complement is 1."""
    return 2.0 * math.log(1.0 / float(jnp.finfo(dtype).eps)) + 1.0
