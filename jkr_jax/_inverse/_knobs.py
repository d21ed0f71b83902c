"""The fits' knobs as small objects: the retardation-time grid (`SpectrumGrid`) and the
optimiser with its tolerances (`Optimiser`).  `jkr_jax.fit`, `fit_many` and
`fit_rheology` take them; each function has its own defaults (``None``)."""

import dataclasses
import math
import warnings
from collections.abc import Callable, Sequence

import numpy as np

from .._runtime._checks import show


@dataclasses.dataclass(frozen=True)
class SpectrumGrid:
    """The log-spaced grid of retardation times a spectrum is fitted on.

    Parameters
    ----------
    tau
        Explicit retardation times (s, > 0, increasing); the other fields then only
        matter for ``free_tau``.
    n_modes
        Number of modes spanning the probed window (widened by ``margin_decades``).
    modes_per_decade
        Else the grid density: ``fit``'s default 4 per decade, ``fit_rheology``'s 3.
        Coarser grids bias the spectrum of a material with sharp features and make its
        bands overconfident (``benchmarks/uncertainty.py``).
    margin_decades
        Decades added on each side of the probed window (``fit``: 1.5, ``fit_rheology``:
        1.0).  Without ``n_modes`` the grid is then widened at its own spacing to a
        bucketed mode count (a multiple of 4 up to 64 modes), so that datasets whose
        windows differ by less than a decade share one compiled fit.
    free_tau
        Also fit each time within its grid cell (``docs/theory.md``, the inverse fit).
    """

    tau: Sequence[float] | np.ndarray | None = None
    n_modes: int | None = None
    modes_per_decade: float | None = None
    margin_decades: float | None = None
    free_tau: bool = False

    def __post_init__(self):
        for name in ("modes_per_decade", "margin_decades"):
            value = getattr(self, name)
            if value is not None and not (
                isinstance(value, int | float) and math.isfinite(value) and value > 0
            ):
                raise ValueError(f"SpectrumGrid {name} must be positive, got {show(value)}")
        if self.n_modes is not None and (
            not isinstance(self.n_modes, int | np.integer) or self.n_modes < 1
        ):
            raise ValueError(
                f"SpectrumGrid n_modes must be a positive integer, got {show(self.n_modes)}"
            )

    def options(self) -> dict:
        """The set fields, as the fits' keyword options."""
        return {f.name: getattr(self, f.name) for f in _set_fields(self)}


@dataclasses.dataclass(frozen=True)
class Optimiser:
    """The fits' optimiser: starts, stopping rule and budget.

    Converged when the Newton step is below ``gtol`` standard deviations of every
    parameter (``max |C⁻¹∇f| <= gtol``, ``C Cᵀ`` the Gauss–Newton Hessian).  Each of at
    most ``max_rounds`` rounds refactors that Hessian and runs L-BFGS with ``memory``
    pairs in the whitened parameters until their gradient is below ``gtol``, f changes
    by less than ``ftol (1 + f)`` for ``patience`` iterations in a row, or ``max_iter``
    iterations.  ``None`` keeps the fit's own default.

    Parameters
    ----------
    n_starts
        Starts tried at the first λ, the best kept (``fit``: 4, ``fit_rheology``: 2).
    w_init, k_init
        The first start (else a heuristic guess; the others are scaled from it).
        `fit_many` takes one per dataset as well.
    max_iter, max_rounds
        L-BFGS iterations per round and rounds (``fit``: 50 × 80, ``fit_rheology``:
        500 × 8; the commit bodies of their choice hold the measurements).
    gtol, ftol, patience
        Stopping rule (1e-3, 1e-13, 10).
    memory
        L-BFGS pairs (default: as many as there are parameters, which costs nothing per
        iteration at a few dozen parameters and takes fewer iterations).
    callback
        Called as ``callback(iteration, objective, grad_norm)`` from inside the
        compiled loop (``jax.debug.callback``) to report progress.  Every callback
        shares one compiled fit, but a fit with one compiles apart from a fit without,
        and is not kept on disk.
    """

    n_starts: int | None = None
    w_init: float | Sequence[float] | None = None
    k_init: float | Sequence[float] | None = None
    max_iter: int | None = None
    max_rounds: int | None = None
    gtol: float | None = None
    ftol: float | None = None
    patience: int | None = None
    memory: int | None = None
    callback: Callable | None = None

    def options(self) -> dict:
        """The set fields, as the fits' keyword options (the checks are the fit's)."""
        return {f.name: getattr(self, f.name) for f in _set_fields(self)}


def _set_fields(knob):
    """Fields given a value other than their default."""
    return [f for f in dataclasses.fields(knob) if getattr(knob, f.name) is not f.default]


GRID_FIELDS = tuple(f.name for f in dataclasses.fields(SpectrumGrid))
OPTIMISER_FIELDS = tuple(f.name for f in dataclasses.fields(Optimiser))


def knob_options(
    function: str, grid, optimiser, deprecated: dict, accepted, stacklevel: int = 3
) -> dict:
    """The flat keyword options of a fit from its knob objects and, for one release, the
    old keywords ``deprecated`` (each a DeprecationWarning naming its new home; an
    unknown keyword a TypeError, as Python's own)."""
    for name, kind in (("grid", SpectrumGrid), ("optimiser", Optimiser)):
        value = {"grid": grid, "optimiser": optimiser}[name]
        if value is not None and not isinstance(value, kind):
            raise TypeError(f"{function}: {name} must be a {kind.__name__}, got {show(value)}")
    options = {**(grid.options() if grid else {}), **(optimiser.options() if optimiser else {})}
    unknown = sorted(set(deprecated) - set(accepted))
    if unknown:
        raise TypeError(f"{function}() got unexpected keyword argument(s) {unknown}")
    for name, value in deprecated.items():
        home = "SpectrumGrid" if name in GRID_FIELDS else "Optimiser"
        knob = "grid" if name in GRID_FIELDS else "optimiser"
        field = name
        if name not in GRID_FIELDS + OPTIMISER_FIELDS:
            home, knob, field = "RheologyData", "rheology", name.removeprefix("rheology_")
        warnings.warn(
            f"{function}({name}=...) is deprecated: pass {knob}={home}({field}=...)",
            DeprecationWarning,
            stacklevel=stacklevel,
        )
        if name in options:
            raise TypeError(f"{function}: {name} given both as a keyword and in {knob}")
        options[name] = value
    return options
