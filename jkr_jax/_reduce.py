"""Reduce raw JKR and peel measurements to effective adhesion versus velocity.

This is the edge of the package (NumPy, not JAX): it turns measured columns into
the ``(V, G, contact)`` points the inverse fit consumes.

* JKR (sphere of radius R, reduced relaxed modulus E∞*): with ``F_H = 4E∞* a³/(3R)``,
  ``G = (F_H(a) − F)² / (8π E∞* a³)`` — exactly the G_eff of both viscoelastic force
  equations (Eq_Force_Viscoelastic_Growing/_Receding; see ``docs/theory.md``) —
  and ``V = |da/dt|`` from a local polynomial (Savitzky–Golay) fit of a(t) that
  accepts non-uniform sampling. Each point is labelled growing (da/dt > 0) or
  receding; points whose slope is not distinguishable from zero (|da/dt| below
  ``rest_sigmas`` standard errors of the local fit) are at rest and dropped.
* Peel (strip of width b at angle θ): ``G = (F/b)(1 − cos θ)`` for an inextensible
  arm, plus Kendall's elastic-arm term ``F²/(2 b² h E)`` when the arm thickness h and
  modulus E are given; the peel front recedes at the given velocity, or at
  ``v/(1 − cos θ + F/(b h E))`` for a load point pulled at ``v``.
"""

import dataclasses
import warnings

import numpy as np

from ._runtime._checks import BadValueError, check_finite, check_increasing, check_positive, show

CONTACT_LABELS = ("receding", "growing")


class ReductionWarning(UserWarning):
    """Samples of a raw record were dropped by a reduction (the message says why)."""


@dataclasses.dataclass(frozen=True)
class AdhesionData:
    """Effective adhesion points: velocity (m/s), G (J/m²), contact label, and origin.

    ``time`` and ``radius`` are the raw samples the points came from (JKR), or
    ``None`` (peel).
    """

    velocity: np.ndarray
    G: np.ndarray
    contact: np.ndarray
    time: np.ndarray | None = None
    radius: np.ndarray | None = None

    def __len__(self):
        return len(self.velocity)


def _column(name, values, *, positive=False, length=None):
    arr = np.asarray(values, dtype=np.float64)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be a 1-D column, got shape {arr.shape}")
    if length is not None and len(arr) != length:
        raise ValueError(f"{name} has {len(arr)} values but the time column has {length}")
    (check_positive if positive else check_finite)(name, arr)
    return arr


def _positive_scalar(name, value):
    check_positive(name, value)
    return float(value)


def local_slope(t, y, *, window: int = 11, order: int = 2):
    """Slope dy/dt and its standard error from local polynomial least squares.

    At each sample a polynomial of degree ``order`` is fitted to the ``window``
    nearest samples (a Savitzky–Golay filter, valid for non-uniform ``t``; the
    window slides inward at the ends).

    Returns
    -------
    slope, stderr : ndarray
    """
    t = np.asarray(t, np.float64)
    y = np.asarray(y, np.float64)
    n = len(t)
    if not isinstance(window, int) or window < order + 2 or window > n:
        raise ValueError(
            f"window must be an integer in [order + 2, len(t)] = [{order + 2}, {n}], "
            f"got {show(window)}"
        )
    start = np.clip(np.arange(n) - window // 2, 0, n - window)
    idx = start[:, None] + np.arange(window)  # (n, window)
    scale = np.maximum(np.ptp(t[idx], axis=1, keepdims=True), np.finfo(float).tiny)
    dt = (t[idx] - t[:, None]) / scale  # centred, scaled abscissae
    X = dt[..., None] ** np.arange(order + 1)  # (n, window, order+1)
    XtX = np.einsum("nwi,nwj->nij", X, X)
    Xty = np.einsum("nwi,nw->ni", X, y[idx])
    coef = np.linalg.solve(XtX, Xty[..., None])[..., 0]
    residual = y[idx] - np.einsum("nwi,ni->nw", X, coef)
    dof = window - (order + 1)
    # The residual variance is never below the rounding of the samples themselves
    # (a few ulp): else a constant record has a rounding-noise slope of ~1e-21 with an
    # even smaller standard error, and would count as moving.
    rounding = 4.0 * np.finfo(np.float64).eps * np.max(np.abs(y[idx]), axis=1)
    s2 = np.maximum(np.sum(residual**2, axis=1) / dof, rounding**2)
    cov11 = np.linalg.inv(XtX)[:, 1, 1]
    slope = coef[:, 1] / scale[:, 0]
    stderr = np.sqrt(s2 * cov11) / scale[:, 0]
    return slope, stderr


def reduce_jkr(
    time,
    radius,
    force,
    *,
    R: float,
    E_inf: float,
    window: int = 11,
    order: int = 2,
    rest_sigmas: float = 3.0,
) -> AdhesionData:
    """G(V) from a JKR test: contact radius a(t) and force F(t) (SI units).

    Parameters
    ----------
    time, radius, force
        Columns of equal length; time strictly increasing, radius > 0, force in N
        (positive in compression).
    R
        Sphere radius (m).
    E_inf
        Reduced relaxed modulus E∞* = E∞/(1 − ν²) (Pa).
    window, order
        Savitzky–Golay window (samples) and polynomial degree for da/dt.
    rest_sigmas
        Points with ``|da/dt|`` below this many standard errors are at rest and dropped.

    Samples with ``F >= F_H(a)`` (a negative flat-punch displacement, which neither
    branch allows) are dropped with a `ReductionWarning` that counts them; a G that
    is not representable (e.g. a radius in the wrong units) raises ValueError.
    """
    t = _column("time", time)
    n = len(t)
    if n < 3:
        raise ValueError(f"need at least 3 samples, got {n}")
    check_increasing("time", t)
    a = _column("radius", radius, positive=True, length=n)
    F = _column("force", force, length=n)
    R = _positive_scalar("R", R)
    E_inf = _positive_scalar("E_inf", E_inf)
    slope, stderr = local_slope(t, a, window=window, order=order)
    moving = np.abs(slope) > rest_sigmas * stderr
    # The flat-punch displacement d = (F_H - F)/(2 E a) is positive on both branches
    # (it spans (sqrt(k) d_eq, d_eq) growing and (d_eq, d_eq/sqrt(k)) receding): G is
    # E d²/(2π a), and a point with d <= 0 (F >= F_H) is on neither branch.  Squaring
    # F_H - F would fold such points (noise at the fast growing limit) into small
    # positive G, so they are dropped and counted instead.
    with np.errstate(over="ignore", under="ignore", divide="ignore", invalid="ignore"):
        d = (4.0 * a * a / (3.0 * R) - F / (E_inf * a)) / 2.0
        G = E_inf * d * d / (2.0 * np.pi * a)
    bad = ~np.isfinite(G) | ~np.isfinite(d)
    if np.any(bad):
        i = int(np.argmax(bad))
        raise BadValueError(
            f"radius[{i}] = {float(a[i])!r} m with force[{i}] = {float(F[i])!r} N gives a G "
            f"that is not representable in float64 (R = {show(R)} m, E_inf = {show(E_inf)} "
            "Pa): are the units SI?",
            name="radius",
            index=(i,),
            value=float(a[i]),
        )
    unphysical = moving & (d <= 0)
    if np.any(unphysical):
        i = int(np.argmax(unphysical))
        warnings.warn(
            f"reduce_jkr dropped {int(unphysical.sum())} of {n} samples with F >= F_H(a) "
            f"(negative flat-punch displacement, on neither branch; first at time[{i}] = "
            f"{float(t[i])!r} s): noise near the fast growing limit, or E_inf or R too small",
            ReductionWarning,
            stacklevel=2,
        )
    keep = moving & (d > 0) & (G > 0)
    contact = np.where(slope > 0, "growing", "receding")
    return AdhesionData(
        velocity=np.abs(slope)[keep],
        G=G[keep],
        contact=contact[keep],
        time=t[keep],
        radius=a[keep],
    )


def _per_force(name, values, n):
    """A scalar or one value per force, as a column of length ``n``."""
    arr = np.asarray(values, dtype=np.float64)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.ndim != 1 or len(arr) != n:
        raise ValueError(
            f"{name} must be a scalar or one value per force: got shape {arr.shape} for "
            f"{n} force value(s)"
        )
    return _column(name, arr, positive=True)


def reduce_peel(
    force,
    *,
    angle: float,
    width: float,
    velocity=None,
    crosshead_speed=None,
    arm_thickness: float | None = None,
    arm_modulus: float | None = None,
) -> AdhesionData:
    """G(V) from a steady peel test.

    Parameters
    ----------
    force
        Peel force(s), N (> 0), one per test or per steady plateau.
    angle
        Peel angle θ in degrees, in (0, 180].
    width
        Strip width b, m.
    velocity, crosshead_speed
        Exactly one: the peel-front (crack) velocity, m/s, or the speed at which the
        load point is pulled along the peel direction.  Per unit of crack advance the
        load point moves ``1 − cos θ`` (inextensible arm) plus the arm's extra stretch
        ``F/(b h E)`` (elastic arm), so ``V = v/(1 − cos θ + F/(b h E))`` (Kendall
        1975's energy balance; ``docs/theory.md``).  Scalars or one per force.
    arm_thickness, arm_modulus
        Both or neither: the elastic arm (thickness h, tensile modulus E), which adds
        Kendall's term ``F²/(2 b² h E)`` to G and its stretch to the load-point travel.
    """
    F = _column("force", np.atleast_1d(force), positive=True)
    theta = float(angle)
    if not 0 < theta <= 180:
        raise ValueError(f"angle must be in (0, 180] degrees, got {show(angle)}")
    b = _positive_scalar("width", width)
    one_minus_cos = 1.0 - np.cos(np.deg2rad(theta))
    if (velocity is None) == (crosshead_speed is None):
        raise ValueError("give exactly one of velocity (peel front) and crosshead_speed")
    if (arm_thickness is None) != (arm_modulus is None):
        raise ValueError("give both arm_thickness and arm_modulus, or neither")
    G = F / b * one_minus_cos
    travel = np.full(F.shape, one_minus_cos)  # load-point travel per unit crack advance
    if arm_thickness is not None:
        h = _positive_scalar("arm_thickness", arm_thickness)
        E = _positive_scalar("arm_modulus", arm_modulus)
        strain = F / (b * h * E)
        G = G + 0.5 * F * strain / b
        travel = travel + strain
    if velocity is not None:
        V = _per_force("velocity", velocity, len(F))
    else:
        V = _per_force("crosshead_speed", crosshead_speed, len(F)) / travel
    return AdhesionData(velocity=V, G=G, contact=np.full(F.shape, "receding"))
