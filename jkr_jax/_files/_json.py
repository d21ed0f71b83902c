"""JSON files: creep models, fit results and rheometer-fit results."""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Mapping

import numpy as np

from .._creep import LogNormalSpectrum, PowerLaw, Prony, ThreeElement
from .._runtime._checks import show
from .._zone import ZONES
from ._atomic import write_atomically
from ._csv import read_text

FIT_FORMAT = "jkr_jax.fit/1"


RHEOLOGY_FORMAT = "jkr_jax.rheology/1"


_MODEL_FIELDS = {
    "ThreeElement": (ThreeElement, ("k", "T"), ()),
    "Prony": (Prony, (), ("c", "tau")),
    "LogNormalSpectrum": (LogNormalSpectrum, (), ("c", "tau", "sigma")),
    "PowerLaw": (PowerLaw, ("k", "T", "n"), ()),
}


def model_to_dict(model) -> dict:
    """JSON-able description of a `ThreeElement`, `Prony`, `LogNormalSpectrum` or `PowerLaw`."""
    name = type(model).__name__
    if not isinstance(name, str) or name not in _MODEL_FIELDS:
        raise ValueError(f"cannot save a {name} (only {', '.join(_MODEL_FIELDS)})")
    _, scalars, vectors = _MODEL_FIELDS[name]
    out = {"model": name}
    out.update({f: float(getattr(model, f)) for f in scalars})
    out.update({f: np.asarray(getattr(model, f), dtype=float).tolist() for f in vectors})
    out["E_inf"] = float(model.E_inf)
    return out


def _check_format(spec: Mapping, where: str) -> bool:
    """True for a fit result of this version; an error for another version."""
    fmt = spec.get("format")
    if fmt is None:
        return False
    if fmt == FIT_FORMAT:
        return True
    if isinstance(fmt, str) and fmt.startswith("jkr_jax.fit/"):
        raise ValueError(f"{where}: unsupported format {fmt} (this version reads {FIT_FORMAT})")
    raise ValueError(f"{where}: unknown 'format' {show(fmt)} (a fit result has {FIT_FORMAT})")


def _field(spec, name, where, *, vector=False):
    """A number (or a list of numbers) of a JSON object, or an error naming it."""
    if name not in spec:
        raise ValueError(f"{where}: missing field '{name}'")
    value = spec[name]
    if not vector:
        return _number(value, f"{where}.{name}")
    if not isinstance(value, list):
        raise ValueError(f"{where}.{name} must be a list of numbers, got {_short(value)}")
    return np.asarray([_number(v, f"{where}.{name}[{i}]") for i, v in enumerate(value)])


def _fit_fields(spec: Mapping, where: str) -> dict:
    """The numbers of a saved fit result, each checked (a clear error, never a KeyError)."""
    out = {n: _field(spec, n, where) for n in ("w", "w_sd", "k", "k_sd", "E_inf", "eps_inf")}
    for name in ("c", "c_sd", "tau"):
        out[name] = _field(spec, name, where, vector=True)
    if not (out["c"].shape == out["c_sd"].shape == out["tau"].shape):
        raise ValueError(
            f"{where}: c, c_sd and tau must have the same length, got {out['c'].size}, "
            f"{out['c_sd'].size} and {out['tau'].size}"
        )
    return out


def zone_of(spec: Mapping, *, where: str = "fit result") -> str:
    """The cohesive zone a saved fit was made with (``"double-hertz"`` for files
    written before zones existed), or an error naming the file."""
    zone = spec.get("zone", "double-hertz")
    if not isinstance(zone, str) or zone not in ZONES:
        raise ValueError(f"{where}: unknown 'zone' {show(zone)} (one of {tuple(ZONES)})")
    return zone


def model_from_dict(spec: Mapping, *, where: str = "model"):
    """Build a creep model from `model_to_dict`'s form, a saved fit result or a saved
    rheology fit (`save_rheology`: its creep spectrum)."""
    if spec.get("format") == RHEOLOGY_FORMAT:
        if spec.get("liquid") is True:
            raise ValueError(
                f"{where}: the rheometer data end in a terminal zone (a viscoelastic "
                "liquid): no relaxed modulus, so no creep model for the contact theory"
            )
        inner = spec.get("model")
        if not isinstance(inner, Mapping):
            raise ValueError(f"{where}: a rheology result needs a 'model' object")
        return model_from_dict(inner, where=f"{where}.model")
    if _check_format(spec, where):
        f = _fit_fields(spec, where)
        try:
            return Prony(c=f["c"], tau=f["tau"], E_inf=f["E_inf"])
        except ValueError as error:
            raise ValueError(f"{where}: {error}") from None
    name = spec.get("model")
    if not isinstance(name, str) or name not in _MODEL_FIELDS:
        raise ValueError(
            f"{where}: 'model' must be one of {', '.join(_MODEL_FIELDS)}, got {show(name)}"
        )
    cls, scalars, vectors = _MODEL_FIELDS[name]
    allowed = set(scalars) | set(vectors) | {"model", "E_inf"}
    unknown = sorted(set(spec) - allowed)
    if unknown:
        raise ValueError(f"{where}: unknown field(s) {', '.join(unknown)} for {name}")
    missing = [f for f in scalars + vectors if f not in spec]
    if missing:
        raise ValueError(f"{where}: {name} needs field(s) {', '.join(missing)}")
    kwargs = {}
    for f in scalars + ("E_inf",):
        if f in spec:
            kwargs[f] = _number(spec[f], f"{where}.{f}")
    for f in vectors:
        values = spec[f] if isinstance(spec[f], list) else [spec[f]]
        kwargs[f] = np.asarray([_number(v, f"{where}.{f}[{i}]") for i, v in enumerate(values)])
    try:
        return cls(**kwargs)  # the model's own checks name any bad value
    except ValueError as error:
        raise ValueError(f"{where}: {error}") from None


def _short(value, limit=60):
    text = show(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _number(value, where):
    """A finite JSON number as a float (bool, null, strings and overflowing integers
    are refused with the field's name)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{where} must be a number, got {_short(value)}")
    try:
        number = float(value)
    except OverflowError:
        raise ValueError(f"{where} = {_short(value)} is too large for a float") from None
    if not math.isfinite(number):
        raise ValueError(f"{where} must be finite, got {_short(value)}")
    return number


def read_json(path) -> dict:
    path = os.fspath(path)
    if not os.path.exists(path):
        raise FileNotFoundError(f"no such file: {path}")
    text = read_text(path)
    try:
        data = json.loads(text, parse_constant=_no_constant)
    except json.JSONDecodeError as error:
        raise ValueError(f"{path}: not valid JSON ({error})") from None
    except (ValueError, RecursionError) as error:  # NaN/Infinity, huge digit strings, nesting
        raise ValueError(f"{path}: {str(error).splitlines()[0][:200]}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a JSON object, got {type(data).__name__}")
    return data


def _no_constant(name):
    raise ValueError(f"{name} is not a number JSON allows (use a finite value)")


def load_model(path):
    """A creep model from a JSON file (a model description or a saved fit result)."""
    return model_from_dict(read_json(path), where=os.fspath(path))


def save_model(model, path, *, force: bool = False) -> None:
    write_atomically(path, json.dumps(model_to_dict(model), indent=2) + "\n", force=force)


@dataclasses.dataclass(frozen=True)
class SavedFit:
    """A fit result read back from JSON (`load_fit`).

    ``model`` is the fitted `Prony` (``ψ(t)/ψ(∞) = 1 − Σ c_i exp(−t/τ_i)``); ``data`` is
    the whole JSON object (diagnostics, the ψ(t) band, the settings).
    """

    w: float
    w_sd: float
    k: float
    k_sd: float
    c: np.ndarray
    c_sd: np.ndarray
    tau: np.ndarray
    E_inf: float
    eps_inf: float
    data: dict = dataclasses.field(repr=False)
    zone: str = "double-hertz"  # the cohesive zone of the fit

    @property
    def model(self) -> Prony:
        return Prony(c=self.c, tau=self.tau, E_inf=self.E_inf)


def fit_to_dict(result, *, t=None, settings: Mapping | None = None) -> dict:
    """JSON-able summary of a `FitResult`, with ψ(t) and its 95 % band on ``t``."""
    c, c_sd = result.weights()
    if t is None:
        lo, hi = result.dwell_window
        t = np.geomspace(lo / 100.0, hi * 100.0, 61)
    band = result.creep(t)
    return {
        "format": FIT_FORMAT,
        "w": result.w,
        "w_sd": result.w_sd,
        "k": result.k,
        "k_sd": result.k_sd,
        "c": c.tolist(),
        "c_sd": c_sd.tolist(),
        "tau": np.asarray(result.tau, dtype=float).tolist(),
        "E_inf": float(result.model.E_inf),
        "eps_inf": result.eps_inf,
        "zone": result.zone.name,
        "creep_time_half": result.creep_time(0.5),
        "dwell_window": list(result.dwell_window),
        "identified": dict(result.identified),
        "warnings": list(result.warnings),
        "converged": result.converged,
        "chi2": result.chi2,
        "dof": result.dof,
        "n_points": int(result.residuals.size),
        "rheology_chi2": None
        if result.rheology_residuals is None
        else float((result.rheology_residuals**2).sum()),
        "reduced_chi2": result.reduced_chi2,
        "relative_noise": result.relative_noise,
        "lam": result.lam,
        "lam_rule": result.lam_rule,
        "iterations": result.iterations,
        "posterior": None if getattr(result, "samples", None) is None else result.samples.summary(),
        "psi": {
            "t": np.asarray(t, dtype=float).tolist(),
            "value": band.value.tolist(),
            "lower": band.lower.tolist(),
            "upper": band.upper.tolist(),
            "level": 0.95,
        },
        "settings": dict(settings or {}),
        "units": {"w": "J/m^2", "tau": "s", "E_inf": "Pa", "eps_inf": "m", "t": "s"},
    }


def cycle_fit_to_dict(fit, *, t=None, settings: Mapping | None = None) -> dict:
    """JSON-able summary of a `CycleFit` (`fit_cycles`), in the fit result's format:
    `load_model` reads its spectrum, and the commands its w, ε∞ and zone."""
    c, c_sd = fit.weights()
    if t is None:
        t = np.geomspace(float(fit.tau[0]), float(fit.tau[-1]), 61)
    band = fit.creep(t)
    return {
        "format": FIT_FORMAT,
        "fitted_to": "cycles",
        "w": fit.w,
        "w_sd": fit.w_sd,
        "k": fit.k,
        "k_sd": fit.k_sd,
        "c": c.tolist(),
        "c_sd": c_sd.tolist(),
        "tau": np.asarray(fit.tau, dtype=float).tolist(),
        "E_inf": float(fit.model.E_inf),
        "eps_inf": fit.eps_inf,
        "R": fit.R,
        "zone": fit.zone,
        "converged": fit.converged,
        "decrement": fit.decrement,
        "chi2": fit.chi2,
        "n_points": fit.n_points,
        "reduced_chi2": fit.reduced_chi2,
        "sigma": [dict(s) for s in fit.sigma],
        "lam": fit.lam,
        "iterations": fit.iterations,
        "sequence_changes": fit.sequence_changes,
        "warnings": list(fit.warnings),
        "psi": _band_dict(band, "t", t),
        "settings": dict(settings or {}),
        "units": {"w": "J/m^2", "tau": "s", "E_inf": "Pa", "eps_inf": "m", "R": "m", "t": "s"},
    }


def save_fit(result, path, *, force: bool = False, t=None, settings=None) -> dict:
    """Write `fit_to_dict` of ``result`` to ``path`` as JSON (atomically); return the dict."""
    data = fit_to_dict(result, t=t, settings=settings)
    write_atomically(path, json.dumps(data, indent=2) + "\n", force=force)
    return data


def load_fit(path) -> SavedFit:
    """Read a fit result written by `save_fit` (or ``jkr-jax fit``)."""
    where = os.fspath(path)
    data = read_json(path)
    if not _check_format(data, where):
        raise ValueError(f"{where}: not a jkr_jax fit result (no 'format': {FIT_FORMAT})")
    fields = _fit_fields(data, where)
    saved = SavedFit(**fields, data=data, zone=zone_of(data, where=where))
    try:
        saved.model  # noqa: B018  (the spectrum must be a valid Prony)
    except ValueError as error:
        raise ValueError(f"{where}: {error}") from None
    return saved


def _band_dict(band, x_name, x):
    return {
        x_name: np.asarray(x, dtype=float).tolist(),
        "value": np.asarray(band.value).tolist(),
        "lower": np.asarray(band.lower).tolist(),
        "upper": np.asarray(band.upper).tolist(),
        "level": 0.95,
    }


def rheology_to_dict(result, *, t=None, omega=None, settings: Mapping | None = None) -> dict:
    """JSON-able summary of a `RheologyFit`: moduli, spectrum, relaxation series, bands.

    Its ``model`` entry is the creep `Prony` (reduced moduli), so the file is a model
    for ``jkr-jax sweep --model`` / ``simulate --model`` and `load_model` (None, and
    ``liquid`` true, for a viscoelastic liquid: those refuse it).
    """
    lo, hi = result.frequency_window
    t = np.geomspace(0.01 / hi, 100.0 / lo, 61) if t is None else np.asarray(t)
    omega = np.geomspace(lo / 10.0, hi * 10.0, 61) if omega is None else np.asarray(omega)
    relax = result.relaxation
    return {
        "format": RHEOLOGY_FORMAT,
        "modulus": result.modulus,
        "poisson": result.poisson,
        "E_inf": result.E_inf,
        "E_inf_sd": result.E_inf_sd,
        "E_0": result.E_0,
        "k": result.k,
        "k_sd": result.k_sd,
        "model": None if result.liquid else model_to_dict(result.model),
        "liquid": result.liquid,
        "terminal": None if result.terminal is None else list(result.terminal),
        "relaxation": {
            "E_inf": float(relax.E_inf),
            "E": np.asarray(relax.E, dtype=float).tolist(),
            "rho": np.asarray(relax.rho, dtype=float).tolist(),
        },
        "frequency_window": list(result.frequency_window),
        "identified": dict(result.identified),
        "warnings": list(result.warnings),
        "converged": result.converged,
        "chi2": result.chi2,
        "dof": result.dof,
        "n_points": int(result.residuals.shape[0]),
        "reduced_chi2": result.reduced_chi2,
        "misfit": dict(result.misfit),
        "inconsistent": None if result.inconsistent is None else list(result.inconsistent),
        "relative_noise": result.relative_noise,
        "lam": result.lam,
        "lam_rule": result.lam_rule,
        "psi": _band_dict(result.creep(t), "t", t),
        "storage": _band_dict(result.storage_modulus(omega), "omega", omega),
        "loss": _band_dict(result.loss_modulus(omega), "omega", omega),
        "settings": dict(settings or {}),
        "units": {
            "E_inf": "Pa (the data's modulus)",
            "model.E_inf": "Pa (reduced E* = E/(1 - nu^2))",
            "relaxation": "Pa, s (the data's modulus)",
            "omega": "rad/s",
            "t": "s",
        },
    }


def save_rheology(result, path, *, force: bool = False, settings=None) -> dict:
    """Write `rheology_to_dict` of ``result`` to ``path`` as JSON (atomically)."""
    data = rheology_to_dict(result, settings=settings)
    write_atomically(path, json.dumps(data, indent=2) + "\n", force=force)
    return data
