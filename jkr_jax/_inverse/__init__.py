"""The inverse problem, below every fit: the retardation spectrum and w from data.

The data are points ``(V, G, contact)``; the model is ``G = w · g_eff(V)`` with
``g_eff`` the paper's effective adhesion (Eq_Effective_Adhesion_Receding /
_Growing) of a Prony spectrum on a fixed log-spaced grid of retardation times.

Parameterisation (physics valid by construction)
    ``θ = (ln w, z_1 … z_M [, u_1 … u_M])``: softmax-with-slack weights
    ``c_i = e^{z_i} / (1 + Σ e^{z_j})`` and ``k = 1 / (1 + Σ e^{z_j})``, so every
    ``c_i > 0`` and ``Σ c_i = 1 − k < 1``; ``w = e^{ln w} > 0``.  With free times,
    ``ln τ_i = ln τ_i⁰ + (h/2) tanh u_i`` keeps each time inside its own grid cell
    of width h (ordered, never colliding).

Objective
    ``½ Σ_j r_j² + ½ λ Σ (Δ² z)² + ½ μ (|z|² + |u|²)`` with ``r_j = (ln G_model − ln G_j)/s_j`` and
    ``s_j = σ_j/G_j`` the relative uncertainty (1 when none is given).  ``Δ²`` is
    the second difference along the ln τ grid: Tikhonov smoothness of the
    log-spectrum ``ln c_i = z_i − const`` (pyReSpect's choice); it leaves a constant
    and a linear trend of z free, so modes outside the probed window could drift
    (taking k to 0): the weak ridge μ (default 1e-6, far below the curvature any
    data point gives) pulls what the data do not fix towards ``c_i = k``.

Rheometer data (`fit_rheology`, the joint `fit(..., rheology=)`)
    Storage and loss moduli add residuals ``(ln M′_model − ln M′)/s′`` and
    ``(ln M″_model − ln M″)/s″`` (`log_moduli`: exact from the modes) and θ gains
    ``ln E∞*`` as its last entry (flat prior); without adhesion data a unit prior pins
    the unused ln w.  ``docs/theory.md`` §11.

Regularisation weight
    A descending scan of λ, each fit warm-started from the previous one, scored
    by the Bayesian evidence of the linearised problem (the noise variance
    marginalised when σ is not given), or by generalised cross-validation, and
    stopped once the score is clearly past its peak (`SCAN_DROP`); the user can
    fix λ.

Large datasets
    Points are padded to size buckets (one compilation serves nearby sizes), the
    Jacobian is accumulated as normal equations over chunks (`normal_equations`:
    no N × P matrix), and beyond ``BIN_ABOVE`` points `fit` folds them into
    weighted bin means (`bin_points`, ``docs/theory.md`` §10).

Optimiser
    L-BFGS (optax's direction, a strong-Wolfe line search of our own: `_linesearch`)
    inside ``lax.while_loop``s, preconditioned by the Gauss–Newton Hessian (see
    `minimise`), jit-compiled end to end; several starts at the first λ.  Every
    dwell-time solve starts from the dwell times of the previous evaluation (the
    solver's warm start, `solve_log_dwell`).  It stops when the Newton step is below
    ``gtol`` standard deviations in every direction (``max |C⁻¹∇f| ≤ gtol``,
    ``H = CCᵀ``).

Uncertainty
    Gauss–Newton/Laplace: ``Cov θ = s² (JᵀJ + λ ΔᵀΔ)⁻¹`` at the optimum (J the
    Jacobian of the residuals, by JAX); ``s² = 1`` with given σ, else the residual
    variance ``RSS/(N − γ)`` with γ the effective number of parameters.  Bands on
    ψ(t) and G(V) follow by the delta method in log space (so they stay positive),
    with the smoothing bias estimated from the minimum at an undersmoothed λ
    (`UNDERSMOOTH`, ``Solution.theta_under``; ``docs/theory.md`` §14).

Modules (one idea each): `_problem` (the data and settings as arrays), `_objective`
(θ → spectrum, residuals, prior), `_optimiser` (normal equations, linearisation,
L-BFGS at one λ), `_path` (the λ scan and `solve`), `_host` (checks and set-up on the
host), `_knobs` (`SpectrumGrid`, `Optimiser`), `_results` (bands and notes),
`_linesearch`, `_sample` (NUTS).  This ``__init__`` re-exports their public names
(``from jkr_jax import _inverse as inv``).
"""

from ._host import DEFAULT_LAM_GRID as DEFAULT_LAM_GRID
from ._host import MODES_PER_DECADE as MODES_PER_DECADE
from ._host import NOISE_GUESS as NOISE_GUESS
from ._host import bin_points as bin_points
from ._host import check_optimiser_knobs as check_optimiser_knobs
from ._host import column as column
from ._host import default_window as default_window
from ._host import initial_guess as initial_guess
from ._host import length_setting as length_setting
from ._host import parse_contact as parse_contact
from ._host import rule_and_lams as rule_and_lams
from ._host import solve_scaled as solve_scaled
from ._host import theta_from as theta_from
from ._knobs import GRID_FIELDS as GRID_FIELDS
from ._knobs import OPTIMISER_FIELDS as OPTIMISER_FIELDS
from ._knobs import Optimiser as Optimiser
from ._knobs import SpectrumGrid as SpectrumGrid
from ._knobs import knob_options as knob_options
from ._linesearch import CURVATURE as CURVATURE
from ._linesearch import DECREASE as DECREASE
from ._linesearch import MAX_STEPS as MAX_STEPS
from ._linesearch import wolfe_step as wolfe_step
from ._objective import K_FLOOR as K_FLOOR
from ._objective import PRESOLVE_FROM as PRESOLVE_FROM
from ._objective import adhesion_residuals as adhesion_residuals
from ._objective import edge as edge
from ._objective import log_moduli as log_moduli
from ._objective import log_modulus as log_modulus
from ._objective import log_odds as log_odds
from ._objective import model_of as model_of
from ._objective import n_parameters as n_parameters
from ._objective import objective as objective
from ._objective import objective_and_dwell as objective_and_dwell
from ._objective import prior_precision as prior_precision
from ._objective import residuals as residuals
from ._objective import residuals_and_dwell as residuals_and_dwell
from ._objective import rheology_residuals as rheology_residuals
from ._objective import smoothness_eigenvalues as smoothness_eigenvalues
from ._objective import smoothness_matrix as smoothness_matrix
from ._objective import spectrum as spectrum
from ._objective import spectrum_block as spectrum_block
from ._objective import weighted_residuals as weighted_residuals
from ._optimiser import CHUNK as CHUNK
from ._optimiser import PRECONDITIONER_RIDGE as PRECONDITIONER_RIDGE
from ._optimiser import AtData as AtData
from ._optimiser import Linearised as Linearised
from ._optimiser import Minimum as Minimum
from ._optimiser import Normal as Normal
from ._optimiser import blank_linearised as blank_linearised
from ._optimiser import bucketed as bucketed
from ._optimiser import chunk_size as chunk_size
from ._optimiser import linearise as linearise
from ._optimiser import map_chunks as map_chunks
from ._optimiser import minimise as minimise
from ._optimiser import no_data as no_data
from ._optimiser import normal_equations as normal_equations
from ._optimiser import pad_points as pad_points
from ._optimiser import pad_rheometer as pad_rheometer
from ._optimiser import rheometer_rows as rheometer_rows
from ._optimiser import size_bucket as size_bucket
from ._optimiser import with_ridge as with_ridge
from ._path import SCAN_DROP as SCAN_DROP
from ._path import UNDERSMOOTH as UNDERSMOOTH
from ._path import Solution as Solution
from ._path import solve as solve
from ._path import solve_jit as solve_jit
from ._path import undersmoothed_index as undersmoothed_index
from ._problem import CONTACT_CODES as CONTACT_CODES
from ._problem import LAM_BUCKET as LAM_BUCKET
from ._problem import RULES as RULES
from ._problem import FitConfig as FitConfig
from ._problem import IdentifiabilityWarning as IdentifiabilityWarning
from ._problem import Problem as Problem
from ._problem import lam_bucket as lam_bucket
from ._problem import lam_fields as lam_fields
from ._problem import progress_setting as progress_setting
from ._problem import report_progress as report_progress
from ._problem import reporting as reporting
from ._problem import rule_of as rule_of
from ._problem import scanned_lams as scanned_lams
from ._problem import setting_fields as setting_fields
from ._results import BAND_DRAWS as BAND_DRAWS
from ._results import SUP_DRAWS as SUP_DRAWS
from ._results import Band as Band
from ._results import bias_of as bias_of
from ._results import creep_band as creep_band
from ._results import fitted_prony as fitted_prony
from ._results import issue_warnings as issue_warnings
from ._results import log_band as log_band
from ._results import log_psi_and_jacobian as log_psi_and_jacobian
from ._results import log_psi_draws as log_psi_draws
from ._results import normal_quantile as normal_quantile
from ._results import optimiser_note as optimiser_note
from ._results import posterior_curve as posterior_curve
from ._results import sample_band as sample_band
from ._results import scan_table as scan_table
from ._results import sup_multiplier as sup_multiplier
from ._results import value_and_jacobian as value_and_jacobian
from ._sample import DIRECTIONS as DIRECTIONS
from ._sample import ESS_MIN as ESS_MIN
from ._sample import LAM_SUPPORT as LAM_SUPPORT
from ._sample import PER_CELL as PER_CELL
from ._sample import RHAT_LIMIT as RHAT_LIMIT
from ._sample import Chain as Chain
from ._sample import Path as Path
from ._sample import Posterior as Posterior
from ._sample import Sampling as Sampling
from ._sample import Target as Target
from ._sample import chain_nodes as chain_nodes
from ._sample import chains_at as chains_at
from ._sample import conditional as conditional
from ._sample import convergence_warnings as convergence_warnings
from ._sample import coordinate_diagnostics as coordinate_diagnostics
from ._sample import diagnostics as diagnostics
from ._sample import hessian as hessian
from ._sample import lam_nodes as lam_nodes
from ._sample import lam_range as lam_range
from ._sample import log_posterior as log_posterior
from ._sample import marginal as marginal
from ._sample import node_diagnostics as node_diagnostics
from ._sample import path_of as path_of
from ._sample import run_nuts as run_nuts
from ._sample import sample_posterior as sample_posterior
from ._sample import sampling_setting as sampling_setting
from ._sample import stratified_ess as stratified_ess
from ._sample import target_of as target_of
