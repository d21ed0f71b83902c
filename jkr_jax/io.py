"""Files: CSV tables, creep models and fit results as JSON (SI units throughout).

Formats (all documented in the README):

* adhesion data — CSV with a header row, columns ``velocity`` (m/s, > 0), ``G``
  (J/m², > 0), ``contact`` (``receding`` | ``growing``) and optionally ``sigma``
  (J/m², > 0: standard uncertainty of G); other columns are ignored, lines starting
  with ``#`` are comments.
* creep model — JSON ``{"model": "ThreeElement", "k": 0.01, "T": 1.0, "E_inf": 1.0}``
  (or ``Prony`` with lists ``c``, ``tau``; ``LogNormalSpectrum`` with ``c``, ``tau``,
  ``sigma``; ``PowerLaw`` with ``k``, ``T``, ``n``).  A saved fit result is a model too.
* fit result — JSON (``"format": "jkr_jax.fit/1"``) with ``w``, ``k``, ``c``, ``tau``,
  their standard deviations and the fit's diagnostics; `load_fit` reads it back and
  its ``.model`` is the fitted `Prony` spectrum.

Every writer here is atomic (a temporary file in the target folder, then a rename) and
refuses to replace an existing file unless ``force=True``.  This module is not imported
by the core of `jkr_jax`.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import tempfile
from collections.abc import Iterable, Mapping

import numpy as np

from ._creep import LogNormalSpectrum, PowerLaw, Prony, ThreeElement
from ._misc import show

FIT_FORMAT = "jkr_jax.fit/1"
CONTACT_LABELS = ("receding", "growing")


# ---------------------------------------------------------------------- writing
def write_atomically(path, content: str | bytes, *, force: bool = False) -> None:
    """Write ``content`` to ``path`` atomically; refuse to overwrite unless ``force``."""
    path = os.fspath(path)
    if os.path.exists(path) and not force:
        raise FileExistsError(f"{path} exists; pass --force (force=True) to overwrite it")
    directory = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(directory):
        raise FileNotFoundError(f"folder {directory} does not exist")
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=".jkr-jax-", suffix=".tmp")
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; a new file gets the usual mode
        with os.fdopen(fd, "wb" if isinstance(content, bytes) else "w") as handle:
            handle.write(content)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def table_text(columns: Mapping[str, Iterable], comments: Iterable[str] = ()) -> str:
    """CSV text of equal-length columns (floats to 17 significant digits)."""
    names = list(columns)
    cols = [np.asarray(columns[n]) for n in names]
    n = {len(c) for c in cols}
    if len(n) > 1:
        raise ValueError(f"columns of unequal length: {dict(zip(names, map(len, cols)))}")

    def cell(x):
        return f"{x:.17g}" if isinstance(x, float | np.floating) else str(x)

    lines = [f"# {c}" for c in comments] + [",".join(names)]
    lines += [",".join(cell(c[i]) for c in cols) for i in range(len(cols[0]) if cols else 0)]
    return "\n".join(lines) + "\n"


def write_table(path, columns, *, comments=(), force: bool = False) -> None:
    """Write columns (a mapping name -> 1-D sequence) as a CSV file, atomically."""
    write_atomically(path, table_text(columns, comments), force=force)


# ---------------------------------------------------------------------- reading
def read_table(path, numeric: Iterable[str], *, text: Iterable[str] = (), optional=()):
    """Read named columns of a CSV file with a header row.

    ``numeric`` and ``text`` columns are required unless also in ``optional`` (then
    absent ones are returned as None).  Numeric cells must parse as finite floats.
    Raises ValueError naming the file, line and column of the first bad cell.
    """
    path = os.fspath(path)
    numeric, text, optional = list(numeric), list(text), set(optional)
    if not os.path.exists(path):
        raise FileNotFoundError(f"no such file: {path}")
    with open(path, newline="") as handle:
        rows = [
            (i + 1, row)
            for i, row in enumerate(csv.reader(handle))
            if row and not row[0].lstrip().startswith("#") and any(c.strip() for c in row)
        ]
    if not rows:
        raise ValueError(f"{path}: no header row (expected columns {numeric + text})")
    header_line, header = rows[0]
    header = [h.strip() for h in header]
    missing = [c for c in numeric + text if c not in header and c not in optional]
    if missing:
        raise ValueError(
            f"{path}: missing column(s) {', '.join(missing)} (header line {header_line} "
            f"has {', '.join(header)})"
        )
    body = rows[1:]
    if not body:
        raise ValueError(f"{path}: no data rows")
    out = {"_lines": np.asarray([line for line, _ in body])}  # file line of each row
    for name in numeric + text:
        if name not in header:
            out[name] = None
            continue
        j = header.index(name)
        cells = []
        for line, row in body:
            if j >= len(row):
                raise ValueError(f"{path}, line {line}: no value in column {show(name)}")
            cell = row[j].strip()
            if name in text:
                cells.append(cell)
                continue
            try:
                value = float(cell)
            except ValueError:
                raise ValueError(
                    f"{path}, line {line}, column {show(name)}: not a number: {show(cell)}"
                ) from None
            if not math.isfinite(value):
                raise ValueError(
                    f"{path}, line {line}, column {show(name)}: not finite: {show(cell)}"
                )
            cells.append(value)
        out[name] = np.asarray(cells, dtype=str if name in text else np.float64)
    return out


def _require_positive(path, table, name):
    values = table[name]
    bad = np.flatnonzero(~(values > 0))
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"{path}, line {table['_lines'][i]}, column {show(name)}: must be positive, "
            f"got {show(values[i])}"
        )


def read_adhesion(path) -> dict:
    """Adhesion data from CSV: ``{"velocity", "G", "contact", "sigma"}`` (sigma may be None).

    Columns ``velocity`` (m/s), ``G`` (J/m²), ``contact`` (receding | growing; case and
    surrounding spaces ignored), optional ``sigma`` (J/m²).
    """
    table = read_table(path, ["velocity", "G", "sigma"], text=["contact"], optional={"sigma"})
    for name in ("velocity", "G") + (("sigma",) if table["sigma"] is not None else ()):
        _require_positive(path, table, name)
    contact = np.char.lower(table["contact"])
    bad = np.flatnonzero(~np.isin(contact, CONTACT_LABELS))
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"{path}, line {table['_lines'][i]}, column 'contact': unknown label "
            f"{show(table['contact'][i])} (use receding or growing)"
        )
    return {
        "velocity": table["velocity"],
        "G": table["G"],
        "contact": contact,
        "sigma": table["sigma"],
    }


# ---------------------------------------------------------------------- models
_MODEL_FIELDS = {
    "ThreeElement": (ThreeElement, ("k", "T"), ()),
    "Prony": (Prony, (), ("c", "tau")),
    "LogNormalSpectrum": (LogNormalSpectrum, (), ("c", "tau", "sigma")),
    "PowerLaw": (PowerLaw, ("k", "T", "n"), ()),
}


def model_to_dict(model) -> dict:
    """JSON-able description of a `ThreeElement`, `Prony`, `LogNormalSpectrum` or `PowerLaw`."""
    name = type(model).__name__
    if name not in _MODEL_FIELDS:
        raise ValueError(f"cannot save a {name} (only {', '.join(_MODEL_FIELDS)})")
    _, scalars, vectors = _MODEL_FIELDS[name]
    out = {"model": name}
    out.update({f: float(getattr(model, f)) for f in scalars})
    out.update({f: np.asarray(getattr(model, f), dtype=float).tolist() for f in vectors})
    out["E_inf"] = float(model.E_inf)
    return out


def model_from_dict(spec: Mapping, *, where: str = "model"):
    """Build a creep model from `model_to_dict`'s form, or from a saved fit result."""
    if spec.get("format") == FIT_FORMAT:
        return Prony(c=np.asarray(spec["c"]), tau=np.asarray(spec["tau"]), E_inf=spec["E_inf"])
    name = spec.get("model")
    if name not in _MODEL_FIELDS:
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
        kwargs[f] = np.asarray([_number(v, f"{where}.{f}") for v in values])
    return cls(**kwargs)  # the model's own checks name any bad value


def _number(value, where):
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{where} must be a number, got {show(value)}")
    return float(value)


def read_json(path) -> dict:
    path = os.fspath(path)
    if not os.path.exists(path):
        raise FileNotFoundError(f"no such file: {path}")
    try:
        with open(path) as handle:
            data = json.load(handle)
    except json.JSONDecodeError as error:
        raise ValueError(f"{path}: not valid JSON ({error})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a JSON object, got {type(data).__name__}")
    return data


def load_model(path):
    """A creep model from a JSON file (a model description or a saved fit result)."""
    return model_from_dict(read_json(path), where=os.fspath(path))


def save_model(model, path, *, force: bool = False) -> None:
    write_atomically(path, json.dumps(model_to_dict(model), indent=2) + "\n", force=force)


# ---------------------------------------------------------------------- fit results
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
        "creep_time_half": result.creep_time(0.5),
        "dwell_window": list(result.dwell_window),
        "identified": dict(result.identified),
        "warnings": list(result.warnings),
        "converged": result.converged,
        "chi2": result.chi2,
        "dof": result.dof,
        "n_points": int(result.residuals.size),
        "reduced_chi2": result.reduced_chi2,
        "relative_noise": result.relative_noise,
        "lam": result.lam,
        "lam_rule": result.lam_rule,
        "iterations": result.iterations,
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


def save_fit(result, path, *, force: bool = False, t=None, settings=None) -> dict:
    """Write `fit_to_dict` of ``result`` to ``path`` as JSON (atomically); return the dict."""
    data = fit_to_dict(result, t=t, settings=settings)
    write_atomically(path, json.dumps(data, indent=2) + "\n", force=force)
    return data


def load_fit(path) -> SavedFit:
    """Read a fit result written by `save_fit` (or ``jkr-jax fit``)."""
    data = read_json(path)
    if data.get("format") != FIT_FORMAT:
        raise ValueError(f"{os.fspath(path)}: not a jkr_jax fit result (no 'format': {FIT_FORMAT})")
    return SavedFit(
        w=float(data["w"]),
        w_sd=float(data["w_sd"]),
        k=float(data["k"]),
        k_sd=float(data["k_sd"]),
        c=np.asarray(data["c"], dtype=float),
        c_sd=np.asarray(data["c_sd"], dtype=float),
        tau=np.asarray(data["tau"], dtype=float),
        E_inf=float(data["E_inf"]),
        eps_inf=float(data["eps_inf"]),
        data=data,
    )
