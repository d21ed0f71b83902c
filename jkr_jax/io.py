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

import contextlib
import contextvars
import csv
import dataclasses
import io as _text_io
import json
import math
import os
import tempfile
from collections.abc import Iterable, Mapping

import numpy as np

from ._creep import LogNormalSpectrum, PowerLaw, Prony, ThreeElement
from ._misc import show

FIT_FORMAT = "jkr_jax.fit/1"
RHEOLOGY_FORMAT = "jkr_jax.rheology/1"
CONTACT_LABELS = ("receding", "growing")


# ---------------------------------------------------------------------- writing
_ACTIVE_SET = contextvars.ContextVar("jkr_jax_output_set", default=None)


def _check_target(path, force):
    """Refuse, before any work, an output that cannot or must not be written."""
    if path.endswith(("/", os.sep)) or os.path.isdir(path):
        raise IsADirectoryError(f"{path} is a folder; give a file name (e.g. {path}/result.json)")
    if os.path.exists(path) and not force:
        raise FileExistsError(f"{path} exists; pass --force (force=True) to overwrite it")
    directory = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(directory):
        raise FileNotFoundError(f"cannot write {path}: folder {directory} does not exist")
    return directory


def _temporary(directory, name):
    """A new empty file beside the target (same file system: renames are atomic)."""
    try:
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{name}.", suffix=".jkr-jax.tmp")
    except OSError as error:
        raise PermissionError(
            f"cannot write to folder {directory}: {error.strerror or error}"
        ) from None
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; a new file gets the usual mode
    return fd, tmp


def _write_temporary(path, content):
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = _temporary(directory, os.path.basename(path))
    try:
        with os.fdopen(fd, "wb" if isinstance(content, bytes) else "w", encoding=None) as f:
            f.write(content)
    except BaseException:
        _remove(tmp)
        raise
    return tmp


def _remove(path):
    with contextlib.suppress(OSError):
        os.unlink(path)


def write_atomically(path, content: str | bytes, *, force: bool = False) -> None:
    """Write ``content`` to ``path`` atomically; refuse to overwrite unless ``force``.

    Inside an `OutputSet` that names ``path`` the file is staged instead, and appears
    with the set's other files when the set closes without error.
    """
    path = os.fspath(path)
    active = _ACTIVE_SET.get()
    if active is not None and os.path.abspath(path) in active.targets:
        active.stage(path, content)
        return
    _check_target(path, force)
    tmp = _write_temporary(path, content)
    try:
        os.replace(tmp, path)
    except BaseException:
        _remove(tmp)
        raise


class OutputSet:
    """The files of one job: they appear together, or not at all.

    ``with OutputSet(paths, force=...)``: every path is checked first (not a folder,
    its folder exists and is writable, and it does not exist unless ``force``);
    inside the block `write_atomically` (so every writer of `jkr_jax.io` and
    `jkr_jax.plot`) stages these paths in temporary files beside them.  On a clean
    exit the staged files replace the targets (files they replace are kept aside
    until all are in place, and put back if any rename fails); on an error or an
    interrupt the temporaries are deleted and nothing the user had is touched.
    ``folder``: created for the set if missing, and removed again if it stays empty.
    """

    def __init__(self, paths, *, force: bool = False, folder=None):
        self.force = force
        self.folder = None if folder is None else os.fspath(folder)
        self._made_folder = False
        if self.folder is not None and not os.path.isdir(self.folder):
            if os.path.exists(self.folder):
                raise NotADirectoryError(f"{self.folder} exists and is not a folder")
            parent = os.path.dirname(os.path.abspath(self.folder))
            if not os.path.isdir(parent):
                raise FileNotFoundError(f"cannot create {self.folder}: {parent} does not exist")
            os.makedirs(self.folder)
            self._made_folder = True
        self.paths = [os.fspath(p) for p in paths]
        self.targets = {os.path.abspath(p): p for p in self.paths}
        self._staged = {}  # absolute target -> temporary
        try:
            folders = {_check_target(path, force) for path in self.paths}
            for directory in folders:  # writable? (a real file: os.access lies for root)
                fd, probe = _temporary(directory, "probe")
                os.close(fd)
                _remove(probe)
        except BaseException:
            self._cleanup_folder()
            raise

    def stage(self, path, content):
        target = os.path.abspath(path)
        if target in self._staged:
            _remove(self._staged.pop(target))
        self._staged[target] = _write_temporary(path, content)

    def __enter__(self):
        self._token = _ACTIVE_SET.set(self)
        return self

    def __exit__(self, kind, error, traceback):
        _ACTIVE_SET.reset(self._token)
        if kind is None:
            try:
                self._commit()
            except BaseException:
                self._discard()
                raise
        else:
            self._discard()
        return False

    def _commit(self):
        for target in self._staged:  # nothing may have appeared meanwhile
            if os.path.exists(target) and not self.force:
                raise FileExistsError(
                    f"{self.targets[target]} exists; pass --force to overwrite it"
                )
        kept, placed = {}, []
        try:
            for target in self._staged:
                if os.path.exists(target):
                    fd, aside = _temporary(os.path.dirname(target), os.path.basename(target))
                    os.close(fd)
                    os.replace(target, aside)
                    kept[target] = aside
            for target, tmp in self._staged.items():
                os.replace(tmp, target)
                placed.append(target)
        except BaseException:
            for target in placed:
                _remove(target)
            for target, aside in kept.items():
                with contextlib.suppress(OSError):
                    os.replace(aside, target)
            raise
        for aside in kept.values():
            _remove(aside)
        self._staged = {}

    def _discard(self):
        for tmp in self._staged.values():
            _remove(tmp)
        self._staged = {}
        self._cleanup_folder()

    def _cleanup_folder(self):
        if self._made_folder:
            with contextlib.suppress(OSError):
                os.rmdir(self.folder)  # only if still empty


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
# Units a table's optional units row may give (pyvisco writes one under the header),
# as factors to SI; "-" or an empty cell is a dimensionless column.
UNITS = {
    "modulus": {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "GPa": 1e9},
    "time": {"s": 1.0, "ms": 1e-3, "min": 60.0, "h": 3600.0},
    "frequency": {"Hz": 1.0, "1/s": 1.0, "kHz": 1e3},
    "angular frequency": {"rad/s": 1.0},
    "temperature": {"C": 1.0, "°C": 1.0, "degC": 1.0},
    "dimensionless": {"-": 1.0, "": 1.0, "1": 1.0},
}


def table_header(path) -> list[str]:
    """The names of the header row of a CSV file (comments and blank lines skipped)."""
    path = os.fspath(path)
    header_line, header, _ = _csv_rows(path, _read_text(path))
    if header_line is None:
        raise ValueError(f"{path}: no header row")
    return header


def _csv_rows(path, text_content):
    """``(header line, header names, [(line, row), ...])`` of a CSV text."""
    rows = []
    reader = csv.reader(_text_io.StringIO(text_content, newline=""))
    while True:
        try:
            row = next(reader)
        except StopIteration:
            break
        except csv.Error as error:  # e.g. a cell over csv.field_size_limit() characters
            raise ValueError(
                f"{path}, line {reader.line_num}: not a valid CSV row ({error})"
            ) from None
        if row and not row[0].lstrip().startswith("#") and any(c.strip() for c in row):
            rows.append((reader.line_num, row))
    if not rows:
        return None, [], []
    header_line, header = rows[0]
    return header_line, [h.strip() for h in header], rows[1:]


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def _units_row(path, header, body, units: Mapping[str, str]):
    """Factors to SI of the columns in ``units`` (name -> kind) from a units row right
    under the header (then removed from ``body``); all 1 when there is none."""
    if not body or any(_is_number(c.strip()) for c in body[0][1] if c.strip()):
        return {name: 1.0 for name in units}, body
    line, row = body[0]
    factors = {}
    for name, kind in units.items():
        if name not in header:
            continue
        j = header.index(name)
        unit = row[j].strip() if j < len(row) else ""
        table = UNITS[kind]
        if unit not in table:
            raise ValueError(
                f"{path}, line {line}, column {show(name)}: unknown unit {show(unit)} for a "
                f"{kind} (use one of {', '.join(repr(u) for u in table if u)})"
            )
        factors[name] = table[unit]
    return factors, body[1:]


def read_table(
    path,
    numeric: Iterable[str],
    *,
    text: Iterable[str] = (),
    optional=(),
    units: Mapping[str, str] | None = None,
):
    """Read named columns of a CSV file with a header row.

    ``numeric`` and ``text`` columns are required unless also in ``optional`` (then
    absent ones are returned as None).  Numeric cells must parse as finite floats.
    With ``units`` (column -> kind of `UNITS`), a units row under the header (as
    pyvisco writes) is accepted and those columns are converted to SI; without a
    units row they are taken as SI.  Raises ValueError naming the file, line and
    column of the first bad cell (or unknown unit).
    """
    path = os.fspath(path)
    numeric, text, optional = list(numeric), list(text), set(optional)
    text_content = _read_text(path)
    header_line, header, body = _csv_rows(path, text_content)
    if header_line is None:
        raise ValueError(f"{path}: no header row (expected columns {numeric + text})")
    missing = [c for c in numeric + text if c not in header and c not in optional]
    if missing:
        raise ValueError(
            f"{path}: missing column(s) {', '.join(missing)} (header line {header_line} "
            f"has {', '.join(header)})"
        )
    factors, body = _units_row(path, header, body, units or {})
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
        if name in factors:
            out[name] = out[name] * factors[name]
    return out


def _read_text(path) -> str:
    """The file's text: UTF-8, with or without a byte-order mark (Excel's "CSV UTF-8")."""
    if not os.path.exists(path):
        raise FileNotFoundError(f"no such file: {path}")
    if os.path.isdir(path):
        raise IsADirectoryError(f"{path} is a folder, not a file")
    with open(path, "rb") as handle:
        raw = handle.read()
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        line = raw[: error.start].count(b"\n") + 1
        raise ValueError(
            f"{path}, line {line}: not UTF-8 text (byte 0x{raw[error.start]:02x}); save the "
            'file as UTF-8 (e.g. Excel\'s "CSV UTF-8")'
        ) from None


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
    surrounding spaces ignored), optional ``sigma`` (J/m²) and ``temperature`` (°C: the
    points are then shifted to a reference temperature, ``jkr-jax fit --shift``).
    """
    table = read_table(
        path,
        ["velocity", "G", "sigma", "temperature"],
        text=["contact"],
        optional={"sigma", "temperature"},
    )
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
        "temperature": table["temperature"],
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
    from ._zone import ZONES

    zone = spec.get("zone", "double-hertz")
    if not isinstance(zone, str) or zone not in ZONES:
        raise ValueError(f"{where}: unknown 'zone' {show(zone)} (one of {tuple(ZONES)})")
    return zone


def model_from_dict(spec: Mapping, *, where: str = "model"):
    """Build a creep model from `model_to_dict`'s form, a saved fit result or a saved
    rheology fit (`save_rheology`: its creep spectrum)."""
    if spec.get("format") == RHEOLOGY_FORMAT:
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
    text = _read_text(path)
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


# ---------------------------------------------------------------------- Prony series
from ._rheometer._files import (  # noqa: E402, F401  (they use the helpers above)
    dma_table_text,
    prony_format,
    read_dma,
    read_prony,
    write_prony,
)


# ---------------------------------------------------------------------- rheology results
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
    for ``jkr-jax sweep --model`` / ``simulate --model`` and `load_model`.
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
        "model": model_to_dict(result.model),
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
