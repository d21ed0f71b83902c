"""Contact mechanics of a sphere on a flat: Hertz, elastic JKR and viscoelastic JKR.

Conventions of ``docs/theory.md`` (Contact section): a sphere of radius ``R``,
contact radius ``a``, penetration ``δ``, force ``F`` (positive in compression),
reduced moduli ``E* = E/(1 − ν²)``, adhesion energy ``w``, edge stress intensity
``g(a) < 0`` (the paper's Sneddon form; ``K = −2 g/√(π a)``).

* Hertz:  ``δ_H = a²/R``, ``F_H = E* F̃_H``, ``F̃_H = 4a³/(3R)``.
* Elastic JKR (Eq_Penetration_Elastic, Eq_Force_Elastic, Eq_Cohesive_Zone_Elastic):
  ``w = (2/π) g²/(a E*)``, ``δ = δ_H + (2/E*) g``, ``F = F_H + 4 a g``.
* Viscoelastic (Eq_Cohesive_Zone_Viscolastic, Eq_Penetration_Viscoelastic_Growing/
  _Receding, Eq_Force_Viscoelastic_Growing/_Receding): ``w = g² φ1(t_r)/(π a)`` and

      growing:   δ = δ_H + φ0(t_r) g,        F = E∞* F̃_H + (E∞*/2) φ0(t_r) 4 a g
      receding:  δ = δ_H + (2/E∞*) g,        F = E∞* F̃_H + 4 a g

  with ``t_r`` the dwell time at the edge velocity ``V = |da/dt|``.
"""

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Bool, Float

from ._adhesion import edge_response
from ._creep import AbstractCreep
from ._dwell import DEFAULT_SOLVER, DwellSolver, solver_of
from ._runtime._checks import check_positive, show
from ._zone import DOUBLE_HERTZ, AbstractZone

PI = jnp.pi


def hertz_penetration(
    a: Float[ArrayLike, "..."], R: Float[ArrayLike, "..."]
) -> Float[Array, "..."]:
    """Penetration of an adhesionless (Hertz) contact, ``δ_H(a) = a²/R``."""
    check_positive("a", a, allow_zero=True)
    check_positive("R", R)
    a = jnp.asarray(a)
    return a * a / R


def hertz_force(a, R, E):
    """Hertz force ``F_H(a) = E* F̃_H(a) = 4 E* a³/(3R)`` (``E`` the reduced modulus)."""
    check_positive("a", a, allow_zero=True)
    check_positive("R", R)
    check_positive("E", E)
    a = jnp.asarray(a)
    return 4.0 * E * a**3 / (3.0 * R)


def jkr_stress_intensity(a, E, w):
    """Edge stress intensity of an elastic adhesive contact, ``g = −√(π a E* w / 2)``.

    From ``w = (2/π) g²/(a E*)`` (Eq_Cohesive_Zone_Elastic).
    """
    check_positive("a", a, allow_zero=True)
    check_positive("E", E)
    check_positive("w", w, allow_zero=True)
    return -jnp.sqrt(PI * jnp.asarray(a) * E * w / 2.0)


def jkr_penetration(a, R, E, w):
    """Elastic JKR penetration ``δ = a²/R − √(2π a w/E*)`` (Eq_Penetration_Elastic)."""
    return hertz_penetration(a, R) + (2.0 / E) * jkr_stress_intensity(a, E, w)


def jkr_force(a, R, E, w):
    """Elastic JKR force ``F = 4E* a³/(3R) − √(8π a³ E* w)`` (Eq_Force_Elastic)."""
    return hertz_force(a, R, E) + 4.0 * jnp.asarray(a) * jkr_stress_intensity(a, E, w)


class PullOff(eqx.Module):
    """The elastic JKR pull-off point: force (negative: tensile), radius, penetration."""

    force: Array
    radius: Array
    penetration: Array


def jkr_pull_off(R, E, w, *, control: str = "load") -> PullOff:
    """Elastic JKR pull-off.

    Under load control the contact separates where ``dF/da = 0``:
    ``a = (9π w R²/(8E*))^{1/3}``, ``F = −(3/2) π w R``; under displacement control
    where ``dδ/da = 0``: ``a = (π w R²/(8E*))^{1/3}``, ``F = −(5/6) π w R``.
    """
    check_positive("R", R)
    check_positive("E", E)
    check_positive("w", w)
    if control == "load":
        a = (9.0 * PI * w * jnp.asarray(R) ** 2 / (8.0 * E)) ** (1.0 / 3.0)
    elif control == "displacement":
        a = (PI * w * jnp.asarray(R) ** 2 / (8.0 * E)) ** (1.0 / 3.0)
    else:
        raise ValueError(f"control must be 'load' or 'displacement', got {show(control)}")
    return PullOff(jkr_force(a, R, E, w), a, jkr_penetration(a, R, E, w))


class ContactState(eqx.Module):
    """A viscoelastic JKR contact at radius ``a`` whose edge moves at ``da/dt``.

    Attributes
    ----------
    penetration, force
        ``δ`` and ``F`` (Eq_Penetration_Viscoelastic_*, Eq_Force_Viscoelastic_*).
    stress_intensity
        ``g(a) < 0`` from ``w = g² φ1(t_r)/(π a)``.
    g_eff
        ``G_eff/w`` of the edge (1 at rest).
    dwell_time
        ``t_r`` (``inf`` at rest).
    growing
        True where ``da/dt > 0`` (closing crack), False where receding or at rest.
    converged
        The dwell-time solve's flag (True at rest).
    """

    penetration: Float[Array, "..."]
    force: Float[Array, "..."]
    stress_intensity: Float[Array, "..."]
    g_eff: Float[Array, "..."]
    dwell_time: Float[Array, "..."]
    growing: Bool[Array, "..."]
    converged: Bool[Array, "..."]


def viscoelastic_contact(
    model: AbstractCreep,
    a: Float[ArrayLike, "..."],
    da_dt: Float[ArrayLike, "..."],
    *,
    R: Float[ArrayLike, "..."],
    w: Float[ArrayLike, "..."],
    eps0: Float[ArrayLike, "..."] | None = None,
    eps_inf: Float[ArrayLike, "..."] | None = None,
    zone: AbstractZone | str = DOUBLE_HERTZ,
    solver: DwellSolver = DEFAULT_SOLVER,
    **deprecated,
) -> ContactState:
    """Penetration and force of a viscoelastic JKR contact (the paper's section 3.2).

    Parameters
    ----------
    model
        Creep model; its ``E_inf`` is the reduced relaxed modulus E∞* (Pa).
    a
        Contact radius (> 0).
    da_dt
        Edge velocity with sign: > 0 growing (loading), < 0 receding (unloading),
        0 at rest (relaxed elastic JKR with E∞*).
    R
        Sphere radius.
    w
        Reversible adhesion energy.
    eps0, eps_inf
        Exactly one cohesive-zone length (see `g_eff`).
    zone
        The cohesive zone (`DoubleHertz` default, `Dugdale`; see `g_eff`).
    solver
        The dwell-time solve's knobs, a `DwellSolver`.
    **deprecated
        ``quadrature=``, ``max_steps=``, ``rtol=`` (one release, with a
        DeprecationWarning): `DwellSolver` fields now.

    Returns
    -------
    ContactState
        Penetration, force, stress intensity, G_eff/w, dwell time (``inf`` at rest),
        the direction and ``converged``, of the broadcast shape of ``a`` and ``da_dt``.

    Notes
    -----
    The JKR reduction ``G = (F_H(a) − F)² / (8π E∞* a³)`` with the relaxed modulus
    returns ``g_eff · w`` for both directions (tested), which is the paper's
    definition of the effective adhesion energy.
    """
    solver = solver_of("viscoelastic_contact", solver, deprecated)
    check_positive("a", a)
    check_positive("R", R)
    check_positive("w", w)
    a, da_dt = jnp.broadcast_arrays(jnp.asarray(a), jnp.asarray(da_dt))
    speed = jnp.abs(da_dt)
    moving = speed > 0
    V = jnp.where(moving, speed, 1.0)  # dummy velocity at rest, masked below
    lengths = dict(eps0=eps0, eps_inf=eps_inf)
    kw = dict(zone=zone, solver=solver, **lengths)
    grow = edge_response(model, V, contact="growing", **kw)
    recede = edge_response(model, V, contact="receding", **kw)
    E = model.E_inf
    growing = (da_dt > 0) & moving
    g_eff = jnp.where(moving, jnp.where(growing, grow.g_eff, recede.g_eff), 1.0)
    # phi1(t_r) from the solved edge, exactly: receding psi1op = 1/(G_eff/w); growing
    # psi1cl = psi0^2/(G_eff/w) with psi0 = C E/2; at rest phi1 = phi(inf) = 2/E.
    phi1 = jnp.where(
        moving,
        jnp.where(growing, (grow.coupling * E / 2.0) ** 2 / grow.g_eff, 1.0 / recede.g_eff),
        1.0,
    ) * (2.0 / E)
    g = -jnp.sqrt(PI * a * w / phi1)
    coupling = jnp.where(growing, grow.coupling, 2.0 / E)
    delta_H = a * a / R
    F_tilde = 4.0 * a**3 / (3.0 * R)
    penetration = delta_H + coupling * g
    force = E * F_tilde + (E / 2.0) * coupling * 4.0 * a * g
    return ContactState(
        penetration=penetration,
        force=force,
        stress_intensity=g,
        g_eff=g_eff,
        dwell_time=jnp.where(
            moving, jnp.where(growing, grow.dwell_time, recede.dwell_time), jnp.inf
        ),
        growing=growing,
        converged=jnp.where(moving, jnp.where(growing, grow.converged, recede.converged), True),
    )
