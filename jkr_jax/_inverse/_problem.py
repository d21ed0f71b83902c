"""The inverse problem's data and settings: `Problem` (the points, the grid, the
scanned λ and the optimiser's tolerances, all arrays) and `FitConfig` (its static shape)."""

import contextlib
from collections.abc import Callable

import equinox as eqx
import jax
import numpy as np
from jaxtyping import Array, Bool, Float

from .._zone import DOUBLE_HERTZ, AbstractZone

CONTACT_CODES = {"receding": False, "growing": True}


class IdentifiabilityWarning(UserWarning):
    """The data cannot fix a fitted quantity (k or w); see ``FitResult.identified``."""


class FitConfig(eqx.Module):
    """Static settings of the fit (hashable: one compilation per configuration).

    Only what changes the program's structure is here; the numbers a user tunes
    (tolerances, iteration limits, λ and how it is chosen, the material's scales) are
    arrays of the `Problem`, so changing them reuses the compiled fit.
    """

    # which cracks the adhesion model solves (both: the points' growing flags select);
    # `prepare` sets both for the double-Hertz zone whatever the data
    receding: bool
    growing: bool
    length: str  # "eps_inf" (known) or "sigma0" (eps_inf = w x a known factor)
    free_tau: bool
    memory: int  # L-BFGS pairs (a shape: static)
    # progress: None, or `report_progress` (which calls the running fit's own callback)
    callback: Callable | None = None
    adhesion: bool = True  # adhesion points are fitted (else ln w is pinned by a unit prior)
    rheology: bool = False  # rheometer points too: θ gains ln E∞* as its last entry
    zone: AbstractZone = DOUBLE_HERTZ  # the cohesive zone of the adhesion model


# A progress callback is not part of the compiled fit: the program calls
# `report_progress`, which forwards to the callback of the fit running now
# (`reporting`), so fits with different callbacks (a fresh lambda each time) share one
# compiled program instead of compiling the fit again (seconds) for each.
_REPORTS_TO: list = [None]


def report_progress(iteration, value, grad_norm):
    """The compiled fit's progress report: ``callback(iteration, objective, grad_norm)``
    of the fit in `reporting`."""
    callback = _REPORTS_TO[0]
    if callback is not None:
        callback(iteration, value, grad_norm)


def progress_setting(callback) -> Callable | None:
    """`FitConfig.callback` for a user's ``callback`` (checked: callable or None)."""
    if callback is None:
        return None
    if not callable(callback):
        raise TypeError(f"callback must be callable, got {type(callback).__name__}")
    return report_progress


@contextlib.contextmanager
def reporting(callback):
    """Within it, the compiled fit reports its progress to ``callback`` (None: to
    nobody); on leaving, every report of the programs run in it has been delivered."""
    previous, _REPORTS_TO[0] = _REPORTS_TO[0], callback
    try:
        yield
        if callback is not None:
            jax.effects_barrier()
    finally:
        _REPORTS_TO[0] = previous


class Problem(eqx.Module):
    """The arrays of one specimen (padded points carry ``weight = 0``)."""

    log_V: Float[Array, " N"]
    log_G: Float[Array, " N"]
    inv_s: Float[Array, " N"]  # 1/(relative uncertainty); 0 on padding
    growing: Array  # bool (N,)
    log_tau: Float[Array, " M"]
    log_length: Float[Array, ""]  # ln eps_inf, or ln(E_inf/(2 c sigma0^2)) (zone's c)
    E_inf: Float[Array, ""]
    starts: Float[Array, "S P"]
    lams: Float[Array, " L"]  # descending; padded to `lam_bucket` with copies of the last
    n_lams: Array  # int: how many of ``lams`` are scanned (the rest are never fitted)
    rule: Array  # int: how λ is chosen, an index into `RULES`
    ridge: Float[Array, ""]  # μ: weak prior pulling z (and u) to 0
    gtol: Float[Array, ""]  # stopping: Newton step in standard deviations
    ftol: Float[Array, ""]  # stopping: relative change of f (with patience)
    max_iter: Array  # int: L-BFGS iterations per round
    patience: Array  # int
    max_rounds: Array  # int: Gauss–Newton preconditioner updates
    n_data: Float[Array, ""]  # degrees of freedom of the data: points, less one per binned line
    rss_within: Float[Array, ""]  # Σ s⁻² (ln G − bin mean)²: the scatter binning folds away
    # σ given (residuals in units of it) or not (one relative noise level, estimated and
    # marginalised): data of the program, so fits with and without σ share it
    known_noise: Bool[Array, ""]
    # rheometer points (cfg.rheology): ln ω, (ln M′, ln M″) and their 1/s; M = E*/e^{log_factor}
    log_omega: Float[Array, " R"] | None = None
    log_M: Float[Array, "R 2"] | None = None
    inv_s_M: Float[Array, "R 2"] | None = None
    log_factor: Float[Array, ""] | None = None


# How λ is chosen: the largest log evidence, the smallest GCV, or the one λ given.  The
# rule and the scanned grid are data of the `Problem` (its λ padded to a bucket), so a
# fit with a fixed λ, with GCV or on another grid reuses the compiled default fit
# instead of compiling the solve again.
RULES = ("evidence", "gcv", "fixed")
LAM_BUCKET = 21  # the length of `DEFAULT_LAM_GRID` (`_inverse._host`)


def lam_bucket(n: int) -> int:
    """Scan length for ``n`` λ: the default grid's 21 up to 21, else the next power of two."""
    return LAM_BUCKET if n <= LAM_BUCKET else 1 << (n - 1).bit_length()


def lam_fields(rule: str, lams) -> dict:
    """The λ fields of a `Problem` (NumPy): ``lams`` (descending) padded with copies of
    the last to `lam_bucket`, how many were given (``n_lams``) and the ``rule``'s code."""
    lams = np.asarray(lams, np.float64).reshape(-1)
    pad = np.full(lam_bucket(lams.size) - lams.size, lams[-1])
    return {
        "lams": np.concatenate([lams, pad]),
        "n_lams": np.int32(lams.size),
        "rule": np.int32(RULES.index(rule)),
    }


def setting_fields(rule, lams, ridge, gtol, ftol, max_iter, patience, max_rounds) -> dict:
    """The λ and optimiser fields of a `Problem`, as NumPy values (a problem is built on
    the host and moved to the device in one transfer)."""
    return {
        **lam_fields(rule, lams),
        "ridge": np.float64(ridge),
        "gtol": np.float64(gtol),
        "ftol": np.float64(ftol),
        "max_iter": np.int32(max_iter),
        "patience": np.int32(patience),
        "max_rounds": np.int32(max_rounds),
    }


def rule_of(problem: Problem) -> str:
    """The name of the problem's λ rule (of the first specimen of a batch)."""
    return RULES[int(np.asarray(problem.rule).reshape(-1)[0])]


def scanned_lams(problem: Problem) -> int:
    """How many of the problem's ``lams`` the scan fits (the rest pad it to a bucket)."""
    return int(np.asarray(problem.n_lams).reshape(-1)[0])
