"""Tabulated functionals: any creep law at the speed of a few exponential modes.

A sweep of many velocities for one material evaluates ψ1 (and ψ0) a few times per
velocity inside the dwell-time solve; for a quadrature law (`PowerLaw`) or a
finely discretised spectrum (`LogNormalSpectrum`, hundreds of modes) each
evaluation costs a full rule.  `tabulate` evaluates the normalised functionals
once, on Chebyshev nodes of equal panels in ``ln t``, and represents each
``ln ψ_F(ln t)`` by its piecewise Chebyshev interpolant; the result is a creep
model (`Tabulated`) that every function of the library accepts, whose functionals
cost one small polynomial per evaluation.

Accuracy: ``ln ψ_F`` is smooth (ψ_F is a sigmoid in ln t between k and 1), so the
interpolant converges geometrically in the order; the table's error estimate is
the size of the last two Chebyshev coefficients on each panel (the next ones are
smaller still), and `tabulate` doubles the number of panels until it is below the
requested ``rtol`` — a bound on the relative error of every ψ_F, hence of t_r and
G_eff up to a factor of order one.  Outside ``[t_min, t_max]`` the table holds its
end values: give the range of dwell times the sweep needs (`dwell_time_range`).

Derivatives: the coefficients are a fixed linear map of the node values, which are
the exact functionals of the material, so ``jax.grad`` of anything computed on a
table built inside the differentiated function flows to the material's
parameters (give ``panels`` then: the adaptive choice needs concrete values).
"""

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array

from ._chebyshev import clenshaw, derivative_matrix
from ._creep import AbstractCreep, modulus_ratio_constraint
from ._zone import DOUBLE_HERTZ, AbstractZone

KINDS = ("creep", "coupling", "opening", "closing")


class Tabulated(AbstractCreep):
    """A creep model whose functionals come from a table (see `tabulate`).

    ``coeffs[i, p]`` are the Chebyshev coefficients of ``ln ψ_F`` (F = `KINDS[i]`:
    creep, coupling, opening, closing) on panel p of width ``panel_width`` starting
    at ``log_t_lo + p · panel_width``; ``k`` and ``E_inf`` are the material's;
    ``zone`` is the cohesive zone whose functionals the table holds.
    """

    coeffs: Array
    log_t_lo: Array
    panel_width: Array
    k: Array
    E_inf: Array
    zone: AbstractZone = eqx.field(static=True, default=DOUBLE_HERTZ)

    def constraints(self):
        return (*super().constraints(), modulus_ratio_constraint(self.k))

    def _parameters(self):
        return {**super()._parameters(), "k": (0, 0.5)}

    def _panel(self, log_t):
        """Panel index and local coordinate ``x ∈ [-1, 1]`` of ``ln t`` (clamped)."""
        panels = self.coeffs.shape[1]
        s = (log_t - self.log_t_lo) / self.panel_width
        s = jnp.clip(jnp.where(jnp.isfinite(s), s, jnp.where(s > 0, panels, 0.0)), 0.0, panels)
        start = jnp.minimum(jnp.floor(s), panels - 1)
        return start.astype(jnp.int32), 2.0 * (s - start) - 1.0

    def log_functional(self, log_t, kind: str, derivatives: int = 0):
        """``ln ψ_F`` at ``ln t`` and, with ``derivatives``, its first (and second)
        derivative with respect to ``ln t``; zero slopes outside the table."""
        a = self.coeffs[KINDS.index(kind)]  # (panels, order)
        index, x = self._panel(log_t)
        out = [clenshaw(a[index], x)]
        if derivatives:
            D = jnp.asarray(derivative_matrix(a.shape[-1]), a.dtype)
            end = self.log_t_lo + self.coeffs.shape[1] * self.panel_width
            inside = (log_t >= self.log_t_lo) & (log_t <= end)
            scale = 2.0 / self.panel_width
            for _ in range(derivatives):
                a = a @ D  # per panel, before the gather: cheap
                value = (scale ** len(out)) * clenshaw(a[index], x)
                out.append(jnp.where(inside, value, 0.0))
        return out[0] if not derivatives else tuple(out)

    def normalised(self, t):
        t = jnp.asarray(t)
        log_t = jnp.log(jnp.where(t > 0, t, 1.0))
        return jnp.where(t > 0, jnp.exp(self.log_functional(log_t, "creep")), self.k)


def tabulated_functional(model: Tabulated, log_t, kind, derivatives=0):
    """``ψ_F`` (and ``D ψ_F``, ``D² ψ_F`` with ``D = t d/dt``) from the table."""
    if not derivatives:
        return jnp.exp(model.log_functional(log_t, kind))
    f, *d = model.log_functional(log_t, kind, derivatives)
    psi = jnp.exp(f)
    if derivatives == 1:
        return psi, psi * d[0]
    return psi, psi * d[0], psi * (d[1] + d[0] * d[0])
