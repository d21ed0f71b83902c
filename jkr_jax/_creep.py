"""Creep models: pytrees whose every floating parameter is differentiable.

A model knows only its creep function and, where it has them, its exponential
retardation modes; the functionals (`jkr_jax.phi0` & co.) decide how to integrate.
All models use the paper's contact-mechanics convention (``docs/theory.md``):

    φ(t) = (2 / E_inf*) ψ(t),     ψ(0) = k = E_inf*/E_0*,   ψ(∞) = 1,

where ψ is the *normalised* creep function returned by `AbstractCreep.normalised`.

Adding a creep law is one class: subclass `AbstractExponentialCreep` and implement
``modes()`` (exact kernels are then used), or subclass `AbstractCreep` and implement
``normalised(t)`` (time quadrature is then used), or wrap a function with
`CreepFunction`.
"""

import abc
import functools
import math
from collections.abc import Callable
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ._quadrature import composite, normal_rule
from ._runtime._arrays import as_array, host_or_traced, is_concrete, tracing
from ._runtime._buckets import zero_padded_modes
from ._runtime._checks import check_constraints, positive_finite

_asarray = as_array


class AbstractCreep(eqx.Module):
    """Base class of creep models.

    Subclasses provide ``E_inf`` (reduced relaxed modulus E_inf*, Pa or any unit),
    ``k`` (ψ(0) = E_inf*/E_0*, in (0, 1]) and ``normalised(t)`` (ψ(t)).
    """

    E_inf: eqx.AbstractVar[Array]
    k: eqx.AbstractVar[Array]  # ψ(0) = E_inf*/E_0*: a field or a property

    @abc.abstractmethod
    def normalised(self, t: Float[ArrayLike, "..."]) -> Float[Array, "..."]:
        """Normalised creep function ``ψ(t) = E_inf* φ(t) / 2`` (from k to 1)."""

    def phi(self, t: Float[ArrayLike, "..."]) -> Float[Array, "..."]:
        """Creep function ``φ(t) = (2/E_inf*) ψ(t)``."""
        return (2.0 / self.E_inf) * self.normalised(t)

    def constraints(self) -> tuple[tuple[str, Any, Any, str], ...]:
        """``(name, value, ok, rule)`` for each physical constraint of the parameters."""
        return (positive_finite("E_inf", self.E_inf),)

    def _parameters(self) -> dict:
        """``{field: (ndim, stand-in)}`` of the floating parameters: the rank a single
        material has, and a valid value (or a function of the field's value giving one)
        that `_sanitised` puts in lanes whose parameters are invalid."""
        return {"E_inf": (0, 1.0)}

    def _sanitised(self, ok) -> "AbstractCreep":
        """The model with every parameter replaced by its stand-in where ``ok`` is False.

        Under ``jit`` invalid parameters cannot raise; computing on stand-ins (and
        masking the result) keeps values *and* gradients finite in those lanes (the
        double-``where`` rule).  Parameters the class does not list (a `CreepFunction`'s
        ``params``) are left as they are.
        """
        model = self
        for name, (_, fill) in self._parameters().items():
            value = jnp.asarray(getattr(self, name))
            stand_in = fill(value) if callable(fill) else fill
            safe = jnp.where(ok, value, jnp.full_like(value, stand_in))
            model = eqx.tree_at(lambda m, name=name: getattr(m, name), model, safe)
        return model

    def is_valid(self) -> Array:
        """Boolean scalar: every constraint holds (usable under ``jit``)."""
        ok = jnp.asarray(True)
        for _, _, cond, _ in self.constraints():
            ok = ok & jnp.all(cond)
        return ok

    def __check_init__(self):
        check_constraints(type(self).__name__, self.constraints())


class AbstractExponentialCreep(AbstractCreep):
    """A creep law that is a (finite or discretised) sum of exponential modes.

    ``ψ(t) = k + Σ_i c_i (1 − exp(−t/τ_i))`` with ``Σ_i c_i = 1 − k``.  The functionals
    use the exact per-mode kernels (appendix A of the paper, generalised).
    """

    @abc.abstractmethod
    def modes(self) -> tuple[Float[Array, " modes"], Float[Array, " modes"]]:
        """Weights ``c_i >= 0`` and log retardation times ``ln τ_i``."""

    def normalised(self, t):
        t = jnp.asarray(t)
        c, log_tau = self.modes()
        x = t[..., None] * jnp.exp(-log_tau)
        return self.k + jnp.sum(c * -jnp.expm1(-x), axis=-1)


def modulus_ratio_constraint(k):
    _, v = host_or_traced(k)
    return ("k", k, (v > 0) & (v <= 1), "must lie in (0, 1]")


def _weights_and_times_constraints(c, tau):
    """Constraints of a spectrum given by weights ``c`` and times ``tau``."""
    xp, v = host_or_traced(c)
    total = xp.sum(v)
    return (
        positive_finite("c", c, allow_zero=True),
        ("sum(c)", total, total < 1, "must be < 1 (k = 1 - sum(c) > 0)"),
        positive_finite("tau", tau),
    )


class ThreeElement(AbstractExponentialCreep):
    """Three-element (standard linear) solid, appendix A of the paper.

    ``φ(t) = (2/E_inf*) (1 − (1 − k) exp(−t/T))``.

    Parameters
    ----------
    k
        Ratio of relaxed to instantaneous modulus, in (0, 1] (k = 1: elastic).
    T
        Retardation (creep) time, > 0.
    E_inf
        Reduced relaxed modulus E_inf* (default 1: compliances in units of 1/E_inf*).
    """

    k: Array = eqx.field(converter=_asarray)
    T: Array = eqx.field(converter=_asarray)
    E_inf: Array = eqx.field(converter=_asarray, default=1.0)

    def modes(self):
        return jnp.reshape(1.0 - self.k, (1,)), jnp.reshape(jnp.log(self.T), (1,))

    def _parameters(self):
        return {**super()._parameters(), "k": (0, 0.5), "T": (0, 1.0)}

    def constraints(self):
        return (
            *super().constraints(),
            modulus_ratio_constraint(self.k),
            positive_finite("T", self.T),
        )


class Prony(AbstractExponentialCreep):
    """Discrete retardation spectrum (Prony series).

    ``φ(t) = (2/E_inf*) (1 − Σ_i c_i exp(−t/τ_i))``, ``c_i >= 0``, ``Σ c_i < 1``, so
    ``k = 1 − Σ c_i``.

    Parameters
    ----------
    c
        Mode weights, shape ``(modes,)``.
    tau
        Retardation times, same shape, > 0. Any spread is fine (tested over 24 decades).
    E_inf
        Reduced relaxed modulus E_inf*.
    """

    c: Array = eqx.field(converter=_asarray)
    tau: Array = eqx.field(converter=_asarray)
    E_inf: Array = eqx.field(converter=_asarray, default=1.0)

    def __check_init__(self):
        if self.c.ndim != 1 or self.c.shape != self.tau.shape:
            raise ValueError(
                "Prony: c and tau must be 1-D arrays of the same length; got shapes "
                f"c {self.c.shape} and tau {self.tau.shape}"
            )

    @property
    def k(self):
        return 1.0 - jnp.sum(self.c)

    def modes(self):
        return self.c, jnp.log(self.tau)

    def _parameters(self):
        half = lambda c: 0.5 / max(c.shape[-1], 1)  # noqa: E731
        return {**super()._parameters(), "c": (1, half), "tau": (1, 1.0)}

    def constraints(self):
        return (*super().constraints(), *_weights_and_times_constraints(self.c, self.tau))


def mode_padded(model):
    """An eager `Prony` with its modes padded to `mode_bucket` by zero-weight copies of
    its last mode (`jkr_jax._runtime._buckets.zero_padded_modes`): the same material (a mode of
    weight 0 adds exactly 0; values agree to 1 ulp), so that eager calls for materials
    of nearby mode counts share one compiled program (a few padded modes run as fast;
    a new mode count would compile `g_eff` anew).  Anything else, or a traced Prony, is
    returned as it is."""
    if type(model) is not Prony or not is_concrete(model) or tracing():
        return model
    padded = zero_padded_modes(model.c, model.tau)
    return model if padded is None else Prony(*padded, model.E_inf)


class LogNormalSpectrum(AbstractExponentialCreep):
    """Continuous retardation spectrum: a sum of log-normal peaks in τ.

    ``φ(t) = (2/E_inf*) (1 − ∫ L(ln τ) e^{−t/τ} d ln τ)`` with
    ``L(s) = Σ_j c_j N(s; ln τ_j, σ_j²)``, so ``k = 1 − Σ_j c_j``.

    The integral over ``ln τ`` is a composite Gauss–Legendre rule of ``panels × order``
    nodes per peak on ``ln τ_j ± half_width σ_j`` applied to the exact per-mode
    kernels, i.e. the peak is replaced by that many effective exponential modes.

    Parameters
    ----------
    c
        Weight (area) of each peak, shape ``(peaks,)``, ``Σ c_j < 1``.
    tau
        Median retardation time of each peak, > 0.
    sigma
        Standard deviation of ``ln τ`` of each peak, > 0 (natural-log units; one
        decade is 2.303).
    E_inf
        Reduced relaxed modulus E_inf*.
    order, panels, half_width
        Quadrature knobs (static): ``panels`` equal panels of ``order`` nodes on
        ``ln τ_j ± half_width σ_j``. The defaults (12 × 16 = 192 modes per peak) give
        1e-12 relative accuracy for σ = 3 (8 × 12 gives 2e-8; 16 × 16, 1e-15); wider
        peaks need more panels (``benchmarks/forward.py`` prints the table).
    """

    c: Array = eqx.field(converter=_asarray)
    tau: Array = eqx.field(converter=_asarray)
    sigma: Array = eqx.field(converter=_asarray)
    E_inf: Array = eqx.field(converter=_asarray, default=1.0)
    order: int = eqx.field(static=True, default=12)
    panels: int = eqx.field(static=True, default=16)
    half_width: float = eqx.field(static=True, default=8.5)

    def __check_init__(self):
        if self.c.ndim != 1 or not (self.c.shape == self.tau.shape == self.sigma.shape):
            raise ValueError(
                "LogNormalSpectrum: c, tau and sigma must be 1-D arrays of the same "
                f"length; got shapes c {self.c.shape}, tau {self.tau.shape}, "
                f"sigma {self.sigma.shape}"
            )
        normal_rule(self.order, self.panels, self.half_width)  # validates the knobs

    @property
    def k(self):
        return 1.0 - jnp.sum(self.c)

    def modes(self):
        z, w = normal_rule(self.order, self.panels, self.half_width)
        dtype = self.c.dtype
        z, w = jnp.asarray(z, dtype), jnp.asarray(w, dtype)
        c = self.c[:, None] * w
        log_tau = jnp.log(self.tau)[:, None] + self.sigma[:, None] * z
        return c.ravel(), log_tau.ravel()

    def _parameters(self):
        half = lambda c: 0.5 / max(c.shape[-1], 1)  # noqa: E731
        return {**super()._parameters(), "c": (1, half), "tau": (1, 1.0), "sigma": (1, 1.0)}

    def constraints(self):
        return (
            *super().constraints(),
            *_weights_and_times_constraints(self.c, self.tau),
            positive_finite("sigma", self.sigma),
        )


class ModifiedPowerLaw(AbstractExponentialCreep):
    """The modified power law of Maghami et al. (2024): Gamma-distributed retardation times.

    ``ψ(t) = k + (1 − k) [1 − E_s e^{−t/(τ0 s)}]`` with ``s = τ/τ0`` Gamma(n)-distributed
    (density ``s^{n−1} e^{−s}/Γ(n)``), i.e.

        ψ(t) = k + (1 − k) [1 − 2 (t/τ0)^{n/2} K_n(2 √(t/τ0)) / Γ(n)],

    a broad spectrum whose short-time creep is a power law ``(t/τ0)^n`` and whose
    long-time approach is stretched, ``exp(−2 √(t/τ0))``.  Its Persson–Brener integral
    is the closed form of Maghami et al.'s eqs. (B.2–B.3) (``tests/test_persson.py``).

    The distribution is replaced by exponential modes (exact per-mode functionals): a
    composite Gauss–Legendre rule of ``order`` nodes per panel of ``ln s`` on
    ``[ln s_min, ln 60]`` (unit panels below s = 1, half-unit panels above, where a
    large n's narrow density peaks; above 60 the mass is below 1e-15 for n <= 10), and
    one mode at the mean ``s_min n/(n + 1)`` of the mass ``s_min^n/Γ(n+1)`` below
    ``s_min``.  With the defaults (``s_min = 1e-23``, 8 nodes: 497 modes) ψ agrees
    with its Bessel form to 1e-13 for ``t/τ0`` in ``[1e-12, 1e12]`` and n in
    [0.1, 10], and `persson_brener` with the Gamma average of its kernel to 1e-13 for
    ``ν̂ = V τ0/a0`` up to 1e20 (``tests/test_persson.py``).  Fast cracks see the
    lower tail, whose mass goes like ``s^n``: the former grid (``s_min = 2.5e-14``,
    the lump at ``s_min/40``) was off by 0.19 at n = 0.1 and 4.6e-3 at n = 0.2 for
    ν̂ = 4e16.  Shapes outside [0.1, 10] are refused.

    Parameters
    ----------
    k
        ψ(0) = E_inf*/E_0*, in (0, 1].
    tau0
        Time scale τ0 of the distribution (> 0).
    n
        Shape (power-law exponent) of the Gamma distribution, in [0.1, 10].
    E_inf
        Reduced relaxed modulus E_inf*.
    order, log_s_min
        Quadrature knobs (static): nodes per unit of ln s and ``ln s_min``.
    """

    k: Array = eqx.field(converter=_asarray)
    tau0: Array = eqx.field(converter=_asarray)
    n: Array = eqx.field(converter=_asarray)
    E_inf: Array = eqx.field(converter=_asarray, default=1.0)
    order: int = eqx.field(static=True, default=8)
    log_s_min: float = eqx.field(static=True, default=-52.96)  # ln 1e-23

    def modes(self):
        y, w = _gamma_rule(self.order, self.log_s_min)
        dtype = jnp.result_type(self.k, self.tau0, self.n)
        y, w = jnp.asarray(y, dtype), jnp.asarray(w, dtype)
        n = self.n
        log_norm = jax.scipy.special.gammaln(n)
        density = w * jnp.exp(n * y - jnp.exp(y) - log_norm)  # s^n e^{-s}/Γ(n) d ln s
        tail = jnp.exp(n * self.log_s_min - jax.scipy.special.gammaln(n + 1.0))
        mass = jnp.concatenate([tail[None], density])
        c = (1.0 - self.k) * mass / jnp.sum(mass)
        # the mass below s_min sits at its mean, s_min n/(n + 1): modes that fast are
        # relaxed at every time the grid resolves, where each kernel's deviation from
        # full relaxation is linear in τ to first order, so the mean makes that exact
        log_lump = self.log_s_min + jnp.log(n / (n + 1.0))
        log_s = jnp.concatenate([jnp.asarray(log_lump, dtype)[None], y])
        return c, jnp.log(self.tau0) + log_s

    def _parameters(self):
        return {**super()._parameters(), "k": (0, 0.5), "tau0": (0, 1.0), "n": (0, 1.0)}

    def constraints(self):
        return (
            *super().constraints(),
            modulus_ratio_constraint(self.k),
            positive_finite("tau0", self.tau0),
            positive_finite("n", self.n),
            _shape_constraint(self.n),
        )


def _shape_constraint(n):
    _, v = host_or_traced(n)
    lo, hi = N_RANGE
    rule = f"must lie in [{lo:g}, {hi:g}], where the mode grid is verified against mpmath"
    return ("n", n, (v >= lo) & (v <= hi), rule)


S_MAX = 60.0  # the Gamma(n) mass above s = 60 is below 1e-15 for n <= 10
FINE_PANEL = 0.5  # ln s panel above s = 1: n = 10's ψ to 3e-14 (unit panels: 4e-9)
N_RANGE = (0.1, 10.0)  # shapes where ψ and Persson–Brener are tested against mpmath


@functools.cache
def _gamma_rule(order: int, log_s_min: float):
    """Nodes ``ln s`` and Gauss–Legendre weights on ``[log_s_min, ln S_MAX]``: unit
    panels below s = 1, panels of `FINE_PANEL` above, where a large n's density
    (width ~1/√n in ln s) peaks (`gauss_legendre` rejects a bad ``order``)."""
    hi = math.log(S_MAX)
    lo = min(log_s_min, -1.0)
    coarse = np.linspace(lo, 0.0, max(1, math.ceil(-lo)) + 1)
    fine = np.linspace(0.0, hi, math.ceil(hi / FINE_PANEL) + 1)
    return composite(order, np.concatenate([coarse, fine[1:]]))


def safe_log(t):
    """``log t`` with ``log 0 = -inf`` and a zero (not NaN) derivative at ``t = 0``."""
    positive = t > 0
    return jnp.where(positive, jnp.log(jnp.where(positive, t, 1.0)), -jnp.inf)


class PowerLaw(AbstractCreep):
    """Power-law creep with plateaus: ``φ(t) = (2/E_inf*)(1 − (1−k)/(1 + (t/T)^n))``.

    Has no exponential form, so its functionals use time quadrature
    (`TimeQuadrature`).

    Parameters
    ----------
    k
        ψ(0) = E_inf*/E_0*, in (0, 1].
    T
        Time of the mid-point of the transition, > 0.
    n
        Exponent, > 0 (the transition spans about ``4/n`` e-folds of time).
    E_inf
        Reduced relaxed modulus E_inf*.
    """

    k: Array = eqx.field(converter=_asarray)
    T: Array = eqx.field(converter=_asarray)
    n: Array = eqx.field(converter=_asarray)
    E_inf: Array = eqx.field(converter=_asarray, default=1.0)

    def normalised(self, t):
        z = self.n * (safe_log(jnp.asarray(t)) - jnp.log(self.T))
        return self.k + (1.0 - self.k) * jax.nn.sigmoid(z)

    def _parameters(self):
        return {**super()._parameters(), "k": (0, 0.5), "T": (0, 1.0), "n": (0, 1.0)}

    def constraints(self):
        return (
            *super().constraints(),
            modulus_ratio_constraint(self.k),
            positive_finite("T", self.T),
            positive_finite("n", self.n),
        )


class CreepFunction(AbstractCreep):
    """Any JAX-traceable creep law given as a function.

    ``fn(t, params)`` must return the *normalised* creep function
    ``ψ(t) = E_inf* φ(t)/2``: non-decreasing, with ``ψ(0) = k`` in (0, 1] and
    ``ψ(∞) = 1``, finite for every ``t >= 0`` (including very large ``t``).
    ``params`` is any pytree of arrays; gradients flow to it and to ``E_inf``.
    Functionals use time quadrature (`TimeQuadrature`), which evaluates ``fn`` only at
    ``t > 0``; ``k = fn(0)`` is used for the bracket of the dwell-time solve and, when
    the length is given as ``eps0``, for ``eps_inf = k eps0``: gradients then need
    ``fn`` to be differentiable at ``t = 0`` (prefer ``eps_inf``).

    Examples
    --------
    >>> def psi(t, p):  # a stretched exponential
    ...     return 1.0 - (1.0 - p["k"]) * jnp.exp(-((t / p["T"]) ** p["beta"]))
    >>> model = CreepFunction(psi, {"k": 0.01, "T": 1.0, "beta": 0.5})
    """

    fn: Callable = eqx.field(static=True)
    params: Any
    E_inf: Array = eqx.field(converter=_asarray, default=1.0)

    @property
    def k(self):
        leaves = [x for x in jax.tree.leaves(self.params) if hasattr(x, "dtype")]
        dtype = leaves[0].dtype if leaves else self.E_inf.dtype
        return jnp.asarray(self.fn(jnp.zeros((), dtype), self.params))

    def normalised(self, t):
        return self.fn(jnp.asarray(t), self.params)

    def constraints(self):
        return (*super().constraints(), modulus_ratio_constraint(self.k))


def mode_response(log_omega, log_time):
    """``(1/(1 + x²), x/(1 + x²))`` of ``x = ωτ`` from the logs, for any magnitudes."""
    y = log_omega[..., None] + log_time
    e = jnp.exp(-jnp.abs(y))
    return jax.nn.sigmoid(-2.0 * y), e / (1.0 + e * e)
