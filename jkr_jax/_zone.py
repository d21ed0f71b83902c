"""Cohesive zones: how the crack tip weighs the creep it has seen.

A zone enters the theory only through three weight functions of the lag ``u = τ/t_r``
(the fraction of the dwell time since a load increment), applied to φ(t_r u):

    F(t) = ∫_0^1 W_F(u) φ(t u) du,      F = coupling φ0, opening φ1,op, closing φ1,cl,

and through the constant of its energy balance ``w = c σ0² ε(t_r) φ1(t_r)``.  Every
zone's weights integrate to 1 (so each functional runs from φ(0) to φ(∞)) and obey
``W_cl = 2 W_0 − W_op``; the receding coupling ``2/E_inf*``, the relation
``w = g² φ1/(π a)`` (Eq_Cohesive_Zone_Viscolastic) and the effective-adhesion
formulas do not depend on the zone (``docs/theory.md`` §12).

* `DoubleHertz` (the seed paper's zone): ``W_0 = 1``, ``W_op = 2(1 − u)``,
  ``W_cl = 2u``; ``c = π/8``.
* `Dugdale` (Dugdale–Maugis, uniform stress σ0; Schapery 1975, Greenwood 2004):
  ``W_0 = 1/(2√(1−u))``, ``W_op = artanh √(1−u)``; ``c = 2/π``.  ``W_op`` is the
  slope of the elastic Dugdale opening profile, ``W_0`` that of the stress-intensity
  profile ``√(distance)``.

Per exponential mode ``e^{-t/τ}`` the Dugdale kernels are confluent hypergeometric
functions of ``x = t/τ``: ``K_0(x) = ₁F₁(1; 3/2; −x) = D(√x)/√x`` (D: Dawson's
integral) and ``K_op(x) = ₂F₂(1, 1; 3/2, 2; −x)``.  Their complements ``1 − K``
(positive, like the double-Hertz ones in `jkr_jax._kernels`) are evaluated by a
Taylor series below ``x = 1``, piecewise Chebyshev interpolants in ``ln x`` on
``[1, 40]`` (built once on the host in float64 from the integral
``K_op(x) = ∫_0^1 K_0^DH(x(1 − s²)) ds``, exact to rounding), and the asymptotic
series above 40::

    K_0  ~ (1/2x) Σ_n (2n−1)!!/(2x)^n,
    K_op ~ (ln 4x + γ)/(2x) − Σ_{n≥1} (2n−1)!!/(n 2^{n+1} x^{n+1}).

All branches are selected with double ``where`` so that derivatives stay finite.
"""

import abc
import dataclasses
import functools
import math
from typing import ClassVar

import jax
import jax.numpy as jnp
import numpy as np

from ._chebyshev import chebyshev_matrices, clenshaw
from ._kernels import complement_kernel
from ._runtime._checks import show

ZONE_KINDS = ("coupling", "opening", "closing")


@dataclasses.dataclass(frozen=True)
class AbstractZone(abc.ABC):
    """A cohesive-zone model: the weights of the crack-tip functionals.

    Zones are static (hashable, no array fields): they select kernels and quadrature
    weights at trace time, like `TimeQuadrature`.
    """

    name: ClassVar[str]
    #: ``c`` of the energy balance ``w = c σ0² ε φ1`` (so ``ε_inf = w/(c σ0² φ(∞))``)
    energy_constant: ClassVar[float]

    @abc.abstractmethod
    def weight(self, kind: str, u: np.ndarray) -> np.ndarray:
        """``W_F(u)`` on the host (float64), for ``u`` in ``(0, 1)``."""

    @abc.abstractmethod
    def weight_integral(self, kind: str, a: float) -> float:
        """``∫_0^a W_F(u) du`` on the host (the sliver of a time rule next to u = 0)."""

    @abc.abstractmethod
    def complement(self, kind: str, x):
        """Per-mode complement ``1 − K_F(x)``, ``K_F(x) = ∫_0^1 W_F(u) e^{−x u} du``."""

    def complement_and_slope(self, kind: str, x):
        """``(1 − K_F(x), x d(1 − K_F)/dx)`` per mode (the slope by forward mode unless a
        zone knows it in closed form)."""
        return jax.jvp(lambda v: self.complement(kind, v), (x,), (x,))

    @property
    def singular_at_one(self) -> bool:
        """Whether a weight has an integrable singularity at ``u = 1``."""
        return False

    @property
    def overshoot(self) -> float:
        """``∫ max(−W_cl, 0) du``: a closing compliance can exceed φ(∞) by this fraction.

        Zero for positive weights; where ``W_cl`` is negative near ``u = 0`` (Dugdale),
        ``ψ1,cl ≤ 1 + overshoot`` for every creep law with ψ between k and 1, so the
        dwell-time solve brackets ``ln(t_r/L)`` from ``−ln(1 + overshoot)``.
        """
        return 0.0

    def eps_inf(self, w, E_inf, sigma0):
        """Relaxed zone size ``ε_inf = w E_inf* / (2 c σ0²)`` from the energy balance."""
        return w * E_inf / (2.0 * self.energy_constant * sigma0 * sigma0)


@dataclasses.dataclass(frozen=True)
class DoubleHertz(AbstractZone):
    """Greenwood's double-Hertz zone, the seed paper's (Eq_Cohesive_Zone_Size_Elastic).

    Weights ``1``, ``2(1 − u)``, ``2u`` (Eq_Phi_0, Eq_Effective_Compliance_Opening,
    Eq_Effective_Compliance_Closing); ``w = (π/8) σ0² ε φ1``
    (Eq_Cohesive_Zone_Size_Viscoelastic), so ``ε_inf = 4 w E_inf*/(π σ0²)``.
    """

    name: ClassVar[str] = "double-hertz"
    energy_constant: ClassVar[float] = math.pi / 8.0

    def weight(self, kind, u):
        u = np.asarray(u, np.float64)
        return {"coupling": np.ones_like(u), "opening": 2.0 * (1.0 - u), "closing": 2.0 * u}[kind]

    def weight_integral(self, kind, a):
        return {"coupling": a, "opening": 2.0 * a - a * a, "closing": a * a}[kind]

    def complement(self, kind, x):
        return complement_kernel(kind, x)


@dataclasses.dataclass(frozen=True)
class Dugdale(AbstractZone):
    """The Dugdale–Maugis zone: a uniform cohesive stress σ0 over the zone.

    Weights (lag ``u``): coupling ``1/(2√(1−u))``, opening ``artanh √(1−u)``,
    closing ``1/√(1−u) − artanh √(1−u)``; ``w = (2/π) σ0² ε φ1``, so
    ``ε_inf = π w E_inf*/(4 σ0²)`` (the Dugdale ``ε = (π/8)(K/σ0)²`` with
    ``K² = 2 E* w`` for a rigid counter-face).  Short times: ``φ0 ≈ φ(2t/3)``,
    ``φ1,op ≈ φ(t/3)``, ``φ1,cl ≈ φ(t)``.  Derivation in ``docs/theory.md`` §12.
    """

    name: ClassVar[str] = "dugdale"
    energy_constant: ClassVar[float] = 2.0 / math.pi

    def weight(self, kind, u):
        u = np.asarray(u, np.float64)
        root = np.sqrt(1.0 - u)
        coupling = 0.5 / root
        opening = np.log((1.0 + root) / np.sqrt(u))  # artanh(root), exact for u -> 0
        return {"coupling": coupling, "opening": opening, "closing": 2.0 * coupling - opening}[kind]

    def weight_integral(self, kind, a):
        root = math.sqrt(1.0 - a)
        coupling = a / (1.0 + root)  # 1 - sqrt(1 - a), without cancellation
        # artanh(root) = ln((1 + root)/sqrt(a)), exact for a -> 0 as well
        opening = coupling + a * math.log((1.0 + root) / math.sqrt(a))
        return {"coupling": coupling, "opening": opening, "closing": 2.0 * coupling - opening}[kind]

    @property
    def singular_at_one(self):
        return True

    @property
    def overshoot(self):
        return _dugdale_overshoot()

    def complement(self, kind, x):
        return dugdale_complement(kind, x)

    def complement_and_slope(self, kind, x):
        return dugdale_complement_and_slope(kind, x)


DOUBLE_HERTZ = DoubleHertz()
ZONES = {"double-hertz": DoubleHertz, "dugdale": Dugdale}


def check_zone(zone) -> AbstractZone:
    """``zone`` if it is a zone; a zone from its name; else a ValueError naming it."""
    if isinstance(zone, AbstractZone):
        return zone
    if isinstance(zone, str) and zone.lower() in ZONES:
        return ZONES[zone.lower()]()
    raise ValueError(
        f"zone must be DoubleHertz(), Dugdale() or one of {tuple(ZONES)}, got {show(zone)}"
    )


@functools.cache
def _dugdale_overshoot() -> float:
    """``−∫_0^{u*} W_cl du`` with ``W_cl(u*) = 0`` (bisection on the host): 0.19968."""
    zone = Dugdale()
    lo, hi = 1e-6, 0.9  # W_cl < 0 at lo, > 0 at hi
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if zone.weight("closing", mid) < 0 else (lo, mid)
    return -zone.weight_integral("closing", 0.5 * (lo + hi))


# --- Dugdale per-mode kernels -------------------------------------------------------

_SERIES_TERMS = 18
_CHEB_LO, _CHEB_HI = 1.0, 40.0  # Chebyshev range in x; series below, asymptotics above
_CHEB_PANELS, _CHEB_ORDER = 8, 22
_ASYMPTOTIC_TERMS = 30
_EULER_GAMMA = 0.5772156649015329


def _series_coefficients(kind):
    """``a_j`` with ``1 − K(x) = x Σ_j a_j (−x)^j`` (host float64)."""
    j = np.arange(_SERIES_TERMS, dtype=np.float64)
    poch = np.cumprod(1.5 + j)  # (3/2)_{j+1}
    coupling = 1.0 / poch
    opening = 1.0 / (poch * (j + 2.0))
    a = {"coupling": coupling, "opening": opening}[kind]  # closing: 2 C_0 − C_op
    return tuple(float(v) * (-1.0) ** int(m) for m, v in zip(j, a))


def _host_kernels(x):
    """``(K_0, K_op)`` of the Dugdale zone on the host, for ``x`` in ``[1, 40]``.

    ``K_0 = ∫_0^1 e^{−x(1−s²)} ds`` and ``K_op = ∫_0^1 K_0^DH(x(1−s²)) ds``, with
    ``K_0^DH(y) = (1 − e^{−y})/y``: smooth positive integrands, integrated by
    Gauss–Legendre on panels graded towards ``s = 1`` (boundary layer of width 1/x).
    """
    nodes, weights = np.polynomial.legendre.leggauss(40)
    edges = np.array([0.0, 0.5, 0.8, 0.9, 0.95, 0.98, 0.99, 0.995, 0.998, 1.0])
    left, right = edges[:-1, None], edges[1:, None]
    s = (0.5 * (left + right) + 0.5 * (right - left) * nodes).ravel()
    ws = (0.5 * (right - left) * weights).ravel()
    y = np.asarray(x, np.float64)[..., None] * (1.0 - s * s)
    k0 = ws @ np.exp(-y).T
    k0_dh = -np.expm1(-y) / y
    kop = ws @ k0_dh.T
    return k0, kop


@functools.cache
def _chebyshev_tables():
    """Chebyshev coefficients ``(kind, panel, order)`` of ``1 − K`` in ``ln x``."""
    nodes, C = chebyshev_matrices(_CHEB_ORDER)
    lo, hi = math.log(_CHEB_LO), math.log(_CHEB_HI)
    width = (hi - lo) / _CHEB_PANELS
    centres = lo + width * (np.arange(_CHEB_PANELS) + 0.5)
    log_x = centres[:, None] + 0.5 * width * nodes[None, :]
    k0, kop = _host_kernels(np.exp(log_x.ravel()))
    k0, kop = k0.reshape(log_x.shape), kop.reshape(log_x.shape)
    values = {"coupling": 1.0 - k0, "opening": 1.0 - kop}  # closing: 2 C_0 − C_op
    return {kind: v @ C for kind, v in values.items()}, lo, width


def _asymptotic_coefficients():
    """``b_n`` of the large-x series of ``K``, in powers of ``1/x`` (see module doc)."""
    n = np.arange(_ASYMPTOTIC_TERMS, dtype=np.float64)
    double_factorial = np.concatenate([[1.0], np.cumprod(2.0 * n[1:] - 1.0)])  # (2n-1)!!
    coupling = double_factorial / 2.0 ** (n + 1)  # K_0 = Σ b_n / x^(n+1)
    opening = np.where(n > 0, -double_factorial / (np.maximum(n, 1) * 2.0 ** (n + 1)), 0.0)
    return coupling, opening


def _horner(coeffs, z):
    acc = jnp.zeros_like(z)
    for a in reversed(coeffs):
        acc = acc * z + a
    return acc


def _asymptotic_kernels(x):
    """``(K_0, K_op, x K_0 − 1/2)`` for ``x >= 40`` (the last without cancellation)."""
    b0, bop = _asymptotic_coefficients()
    z = 1.0 / x
    x_k0_minus_half = z * _horner(tuple(float(v) for v in b0[1:]), z)
    k0 = z * (float(b0[0]) + x_k0_minus_half)
    kop = 0.5 * z * (jnp.log(4.0 * x) + _EULER_GAMMA) + z * _horner(tuple(float(v) for v in bop), z)
    return k0, kop, x_k0_minus_half


def _dugdale_modes(x):
    """``(1 − K_0, 1 − K_op, t d(1 − K_0)/dt)`` per mode in one pass over the branches.

    The slope follows from the differential equation of ₁F₁: ``x K_0′ = −x K_0 +
    (1 − K_0)/2``, so ``D(1 − K_0) = x K_0 − (1 − K_0)/2``, with ``x K_0 − 1/2`` taken
    from the asymptotic series at large x (no cancellation).
    """
    x = jnp.asarray(x)
    dtype = x.dtype
    xmax = 1.0 / float(jnp.finfo(dtype).eps) ** 2
    small = x < _CHEB_LO
    large = x >= _CHEB_HI
    middle = ~small & ~large
    x_small = jnp.where(small, x, 0.5)
    x_mid = jnp.where(middle, x, 2.0)
    x_large = jnp.minimum(jnp.where(large, x, 2.0 * _CHEB_HI), xmax)

    series = [x_small * _horner(_series_coefficients(k), x_small) for k in ("coupling", "opening")]

    tables, lo, width = _chebyshev_tables()
    a = jnp.asarray(np.stack([tables["coupling"], tables["opening"]]), dtype)
    s = (jnp.log(x_mid) - lo) / width
    index = jnp.clip(jnp.floor(s), 0, _CHEB_PANELS - 1)
    local = 2.0 * (s - index) - 1.0
    i = index.astype(jnp.int32)
    chebyshev = [clenshaw(a[j][i], local) for j in range(2)]

    k0, kop, x_k0_minus_half = _asymptotic_kernels(x_large)

    def pick(lo_value, mid_value, hi_value):
        return jnp.where(small, lo_value, jnp.where(large, hi_value, mid_value))

    c0 = pick(series[0], chebyshev[0], 1.0 - k0)
    cop = pick(series[1], chebyshev[1], 1.0 - kop)
    x_lo = jnp.where(large, 2.0, x)  # below 40: x K_0 = x (1 − C_0) is accurate
    slope_low = x_lo * (1.0 - c0) - 0.5 * c0
    d0 = jnp.where(large, x_k0_minus_half + 0.5 * k0, slope_low)
    return c0, cop, d0


def dugdale_complement(kind: str, x):
    """``1 − K_F(x)`` of the Dugdale zone for one exponential mode, ``x = t/τ``.

    Parameters
    ----------
    kind
        ``"coupling"``, ``"opening"`` or ``"closing"``.
    x
        ``t/τ >= 0``, any floating dtype (``inf`` allowed).

    Returns
    -------
    Array of ``x``'s dtype: relative error about 1e-15 (float64) / 1e-7 (float32)
    against mpmath for every ``x`` (``tests/test_zone.py``), finite derivatives.
    """
    return dugdale_complement_and_slope(kind, x)[0]


def dugdale_complement_and_slope(kind: str, x):
    """``(1 − K_F, t d(1 − K_F)/dt)`` per mode: the slopes in closed form,
    ``D C_op = C_0 − C_op`` (``K_op`` is ``K_0^DH`` averaged over ``x(1 − s²)``) and
    ``D C_cl = 2 D C_0 − D C_op``."""
    if kind not in ZONE_KINDS:
        raise ValueError(f"kernel kind must be one of {ZONE_KINDS}, got {show(kind)}")
    c0, cop, d0 = _dugdale_modes(x)
    if kind == "coupling":
        return c0, d0
    if kind == "opening":
        return cop, c0 - cop
    return 2.0 * c0 - cop, 2.0 * d0 - (c0 - cop)
