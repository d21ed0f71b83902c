"""DMA tables as instruments write them: storage and loss moduli (or |M*| with δ or
tan δ) against frequency, at one or several temperatures, read into SI columns.

Three layouts, told apart by their content: a delimited table with a header row (comma,
semicolon, tab or whitespace; an optional units row under the header, as pyvisco and
TRIOS's CSV write), or without one (pyReSpect's ``ω G′ G″``, read with ``columns``);
the TA Instruments TRIOS text export (``[step]`` blocks with ``Variables`` and
``Units`` rows); and the Anton Paar RheoCompass export (``Interval data:`` rows).
Each reader gives the same `_Raw` table; `_assemble` makes the DMA data of it.
"""

import csv
import dataclasses
import io as _text_io
import math
import os
import re

import numpy as np

from .._rheometer._fit import OMEGA_RANGE
from .._runtime._checks import show
from ._columns import (
    ANGULAR,
    COMPLEX,
    FREQUENCY,
    LOSS,
    PHASE,
    SIGMA_LOSS,
    SIGMA_STORAGE,
    STORAGE,
    SWEEP,
    TAN_DELTA,
    TEMPERATURE,
    Column,
    column_meaning,
    unit_factor,
)
from ._csv import finite_cell, is_number, read_text, require

KELVIN_OFFSET = 273.15
# readings of one sweep wander by a few 0.01 K: temperatures closer than this (sorted,
# neighbour to neighbour) are one sweep unless the file names its sweeps
TEMPERATURE_TOLERANCE = 0.5
# frequencies of one sweep within this relative distance are one point, repeated
REPEAT_TOLERANCE = 1e-3


@dataclasses.dataclass
class _Raw:
    """A table as a reader found it: column names, the units row (None where there is
    none), data rows as ``(file line, cells)`` and each row's sweep label (a step or
    interval name; None: the file names none)."""

    format: str
    names: list
    units: list | None
    units_line: int | None
    rows: list
    steps: list | None = None


def _delimiter(line: str) -> str | None:
    """The delimiter of a table's line: the most frequent of , ; tab, else whitespace."""
    counts = {d: line.count(d) for d in (",", ";", "\t")}
    best = max(counts, key=counts.get)
    return best if counts[best] else None


def _split(line: str, delimiter: str | None) -> list[str]:
    if delimiter is None:
        return line.split()
    return next(csv.reader(_text_io.StringIO(line), delimiter=delimiter), [])


def _content_lines(text: str):
    """``(line number, text)`` of the lines that are neither blank nor ``#`` comments."""
    for number, line in enumerate(text.splitlines(), start=1):
        if line.strip() and not line.lstrip().startswith("#"):
            yield number, line


def _numeric_row(cells) -> bool:
    filled = [c.strip() for c in cells if c.strip()]
    return bool(filled) and all(is_number(c) for c in filled)


def _has_number(cells) -> bool:
    return any(is_number(c.strip()) for c in cells if c.strip())


def _read_delimited(path, text, columns):
    lines = list(_content_lines(text))
    if not lines:
        raise ValueError(f"{path}: no data rows")
    delimiter = _delimiter(lines[0][1])
    rows = [(n, _split(line, delimiter)) for n, line in lines]
    if columns is not None:
        if not _numeric_row(rows[0][1]):
            raise ValueError(
                f"{path}, line {rows[0][0]}: the file has a header row "
                f"({', '.join(c.strip() for c in rows[0][1])}); drop columns= (--columns)"
            )
        return _Raw("headerless", list(columns), None, None, rows)
    header_line, header = rows[0]
    if _numeric_row(header):
        raise ValueError(
            f"{path}, line {header_line}: no header row, the file starts with numbers; "
            "name its columns with columns= (--columns), e.g. omega,Gp,Gpp for "
            "pyReSpect's ω G′ G″ layout (rad/s, Pa, Pa)"
        )
    body = rows[1:]
    units = units_line = None
    if body and not _has_number(body[0][1]):  # a units row: Hz, MPa, C, -
        units_line, units = body[0]
        body = body[1:]
    return _Raw("table", [h.strip() for h in header], units, units_line, body)


def _block_names(path, number, names, cells, block):
    """A block's column names, which must be the first block's (one table per file)."""
    found = [c.strip() for c in cells]
    if names is not None and found != names:
        raise ValueError(
            f"{path}, line {number}: {block} has other columns than the first; export the "
            "steps one file each"
        )
    return found


_STEP = re.compile(r"^\s*\[step\]\s*$", re.I)


def _read_trios(path, text):
    """TRIOS's text export: header lines, then per step ``[step]``, the step's name,
    ``Number of points``, ``Variables`` (names) and ``Units`` rows, and the data points
    (a leading ``Data point`` label or not), all tab separated."""
    names = units = units_line = None
    rows, steps, step = [], [], None
    for number, line in enumerate(text.splitlines(), start=1):
        if _STEP.match(line):
            step, expect_name = "", True
            continue
        if step is None or not line.strip():
            continue
        cells = line.split("\t")
        head = cells[0].strip().lower()
        if expect_name and len(cells) == 1:
            step, expect_name = line.strip(), False
            continue
        expect_name = False
        if head == "variables":
            names = _block_names(path, number, names, cells[1:], f"the step {step!r}")
        elif head == "units":
            units, units_line = cells[1:], number
        elif head == "number of points" or head.startswith(("filename", "instrument")):
            continue
        elif names is not None:
            if not is_number(cells[0].strip()):  # "data point 3"
                cells = cells[1:]
            if cells and is_number(cells[0].strip()):
                rows.append((number, cells))
                steps.append(step)
    if names is None:
        raise ValueError(f"{path}: a TRIOS export without a 'Variables' row")
    return _Raw("TRIOS text", names, units, units_line, rows, steps)


_INTERVAL = re.compile(r"^\s*interval data:?\s*$", re.I)


def _read_rheocompass(path, text):
    """Anton Paar RheoCompass's export: per interval a row ``Interval data:`` and the
    names, a row of bracketed units, then data rows with an empty first cell; the
    ``Test:`` or ``Interval and data points:`` rows before it name the interval."""
    first = next(_content_lines(text))[1]
    delimiter = _delimiter(first) or "\t"
    names = units = units_line = None
    rows, steps, step = [], [], None
    for number, line in enumerate(text.splitlines(), start=1):
        cells = _split(line, delimiter) if line.strip() else []
        if not cells:
            continue
        head = cells[0].strip().lower().rstrip(":")
        if head in ("test", "result", "interval and data points"):
            if head == "test":  # the test's name carries its set point
                step = " ".join(c.strip() for c in cells[1:] if c.strip())
            continue
        if _INTERVAL.match(cells[0]):
            names = _block_names(path, number, names, cells[1:], "an interval")
            units = None
            continue
        if names is not None and units is None and not _has_number(cells[1:]):
            units, units_line = [c.strip().strip("[]") for c in cells[1:]], number
            continue
        if names is not None and len(cells) > 1 and is_number(cells[1].strip()):
            rows.append((number, cells[1:]))
            steps.append(step)
    if names is None:
        raise ValueError(f"{path}: a RheoCompass export without an 'Interval data:' row")
    return _Raw("RheoCompass", names, units, units_line, rows, steps)


def _layout(text: str) -> str:
    for _, line in _content_lines(text):
        if _STEP.match(line):
            return "trios"
        if _INTERVAL.match(re.split(r"[;,\t]", line.strip(), maxsplit=1)[0] + ""):
            return "rheocompass"
    return "table"


def _columns_of(path, raw: _Raw):
    """The one column of each quantity (two of one are refused, naming both)."""
    found = {}
    for j, name in enumerate(raw.names):
        meaning = column_meaning(name)
        if meaning is None:
            continue
        if meaning.quantity in found:
            other = raw.names[found[meaning.quantity][0]]
            raise ValueError(
                f"{path}: two {meaning.quantity} columns ({other!r} and {name!r}); keep one"
            )
        found[meaning.quantity] = (j, meaning)
    return found


def _values(path, raw: _Raw, j: int, column: Column):
    """Column ``j`` as floats in SI (finite; errors name file, line and column)."""
    unit = None
    if raw.units is not None:
        unit = raw.units[j] if j < len(raw.units) else ""
    where = f"{path}, line {raw.units_line or 1}"
    factor, offset, written = unit_factor(column, unit, where)
    out = np.empty(len(raw.rows))
    for i, (line, cells) in enumerate(raw.rows):
        cell = cells[j].strip() if j < len(cells) else ""
        if not cell:
            raise ValueError(f"{path}, line {line}: no value in column {show(column.name)}")
        out[i] = finite_cell(path, line, column.name, cell)
    return out * factor + offset, written


def _require(path, raw, name, values, ok, rule):
    require(path, [line for line, _ in raw.rows], name, values, ok, rule)


_SET_POINT = re.compile(r"(-?\d+(?:\.\d*)?)\s*(?:°\s*C|℃|deg\s*C|C\b)", re.I)


def _sweeps(path, raw, T, labels, tolerance):
    """Group index of each point, and each group's ``(set point or None, rows)``.

    Sweeps the file names (a step, an interval, a ``Set`` column) are groups; a set
    point in a step's name (``Frequency sweep (150.0 °C)``) is its temperature.
    Otherwise points whose temperatures lie within ``tolerance`` of a neighbour (sorted)
    are one sweep."""
    n = len(raw.rows)
    if labels is not None:
        keys = list(dict.fromkeys(labels))
        group = np.asarray([keys.index(x) for x in labels])
        points = []
        for key in keys:
            match = _SET_POINT.search(str(key)) if isinstance(key, str) else None
            points.append(float(match.group(1)) if match else None)
        return group, points
    if T is None:
        return np.zeros(n, int), [None]
    order = np.argsort(T, kind="stable")
    breaks = np.flatnonzero(np.diff(T[order]) > tolerance)
    group = np.empty(n, int)
    group[order] = np.searchsorted(breaks, np.arange(n), side="left")
    _, first = np.unique(group, return_index=True)  # number the sweeps in file order
    rank = np.empty(first.size, int)
    rank[np.argsort(first)] = np.arange(first.size)
    return rank[group], [None] * first.size


def read_dma(path, *, modulus=None, columns=None, temperature_tolerance=None) -> dict:
    """DMA data from an instrument's file, in SI units.

    Parameters
    ----------
    path
        A delimited table with a header row (comma, semicolon, tab or whitespace; an
        optional units row under it), a TRIOS text export or a RheoCompass export:
        told apart by content.  Column names as instruments write them: ``f``,
        ``frequency``, ``omega``, ``Angular frequency``; ``E_stor``, ``G'``, ``Gp``,
        ``Storage modulus``; ``E_loss``, ``G''``, ``Gpp``, ``Loss modulus``; or
        ``|G*|`` / ``Complex modulus`` with ``delta`` / ``Phase angle`` (degrees) or
        ``tan(delta)``; ``T`` / ``Temperature``; ``Set`` / ``step`` (which sweep);
        ``sigma_storage``, ``sigma_loss``.  Units in the name (``omega_rad_s``,
        ``Gp_MPa``, ``E_stor [MPa]``, ``Temperature (°C)``) or in the units row: Pa …
        GPa, psi, Hz, rad/s, °C, K.  Other columns are ignored; two columns of one
        quantity are refused.
    modulus
        ``"E"`` or ``"G"`` where the names do not say (``Storage modulus``); default
        Young's, said in the notes.
    columns
        Names of the columns of a file without a header row (pyReSpect's layout is
        ``("omega", "Gp", "Gpp")``); such a file is refused without them.
    temperature_tolerance
        Temperatures (°C) within this of a neighbour are one sweep when the file does
        not name its sweeps (default `TEMPERATURE_TOLERANCE`, 0.5).

    Returns
    -------
    dict
        ``omega`` (rad/s), ``storage``, ``loss`` (Pa), ``temperature`` (°C per point:
        its sweep's set point, else the sweep's mean; None without temperatures),
        ``temperature_measured`` (the readings), ``modulus``, ``sigma_storage``,
        ``sigma_loss`` (or None), ``lines`` (file line of each point), ``sweeps`` (one
        dict per sweep: ``T``, ``mean``, ``spread``, ``points``), ``units`` (quantity ->
        unit as written), ``format`` and ``notes`` (what was assumed, sorted or merged).
        Within a sweep the points are sorted by frequency and repeated frequencies
        (within `REPEAT_TOLERANCE`) merged into their mean.  Errors name the file, line
        and column.
    """
    path = os.fspath(path)
    text = read_text(path)
    layout = "table" if columns is not None else _layout(text)
    if layout == "trios":
        raw = _read_trios(path, text)
    elif layout == "rheocompass":
        raw = _read_rheocompass(path, text)
    else:
        raw = _read_delimited(path, text, columns)
    if not raw.rows:
        raise ValueError(f"{path}: no data rows")
    tolerance = TEMPERATURE_TOLERANCE if temperature_tolerance is None else temperature_tolerance
    if not (isinstance(tolerance, int | float) and math.isfinite(tolerance) and tolerance >= 0):
        raise ValueError(f"temperature_tolerance must be a number >= 0, got {show(tolerance)}")
    return _assemble(path, raw, modulus, float(tolerance))


# the pairs of columns that give storage and loss, in the order they are preferred
_MODULUS_PAIRS = (
    (STORAGE, LOSS),
    (COMPLEX, PHASE),
    (STORAGE, TAN_DELTA),
    (COMPLEX, TAN_DELTA),
    (LOSS, TAN_DELTA),
)
# what an instrument writes where it has no value (EPLEXOR: ---)
NO_VALUE = ("---", "--", "n/a", "N/A")


def _used(found: dict) -> dict:
    """The columns the data are taken from: the frequencies, the first pair of moduli
    the file has, temperature, sweep and sigma; other recognised columns (a tan δ
    beside E′ and E″) are not read, so that their gaps do not matter."""
    pair = next((p for p in _MODULUS_PAIRS if all(q in found for q in p)), ())
    keep = {ANGULAR, FREQUENCY, TEMPERATURE, SWEEP, SIGMA_STORAGE, SIGMA_LOSS, *pair}
    if not pair:  # the error names what is missing
        keep |= {STORAGE, LOSS, COMPLEX}
    return {q: v for q, v in found.items() if q in keep}


def _drop_empty_points(raw: _Raw, found: dict, notes: list) -> _Raw:
    """``raw`` without the points whose used cells say `NO_VALUE`, said in the notes."""
    empty = [
        any(j < len(cells) and cells[j].strip() in NO_VALUE for j, _ in found.values())
        for _, cells in raw.rows
    ]
    if not any(empty):
        return raw
    lines = [line for (line, _), e in zip(raw.rows, empty) if e]
    notes.append(
        f"{len(lines)} point{'s' if len(lines) > 1 else ''} without a value ("
        f"{'/'.join(NO_VALUE[:1])}) left out: line{'s' if len(lines) > 1 else ''} "
        + ", ".join(map(str, lines[:5]))
        + (" ..." if len(lines) > 5 else "")
    )
    keep = [not e for e in empty]
    rows = [r for r, k in zip(raw.rows, keep) if k]
    steps = None if raw.steps is None else [x for x, k in zip(raw.steps, keep) if k]
    return dataclasses.replace(raw, rows=rows, steps=steps)


def _assemble(path, raw: _Raw, modulus, tolerance):
    notes = []
    found = _used(_columns_of(path, raw))
    raw = _drop_empty_points(raw, found, notes)
    if not raw.rows:
        raise ValueError(f"{path}: no data rows with values")
    header = ", ".join(raw.names)
    values, units = {}, {}
    for quantity, (j, column) in found.items():
        values[quantity], units[quantity] = _values(path, raw, j, column)
    name = {q: c.name for q, (_, c) in found.items()}

    if ANGULAR in values and FREQUENCY in values:  # TRIOS writes both: they must agree
        off = np.abs(values[FREQUENCY] / values[ANGULAR] - 1.0) > 1e-3
        if np.any(off):
            i = int(np.argmax(off))
            raise ValueError(
                f"{path}, line {raw.rows[i][0]}: columns {name[FREQUENCY]!r} and "
                f"{name[ANGULAR]!r} disagree ({values[FREQUENCY][i] / (2 * math.pi):.6g} Hz "
                f"vs {values[ANGULAR][i]:.6g} rad/s); keep one"
            )
    freq = ANGULAR if ANGULAR in values else FREQUENCY if FREQUENCY in values else None
    if freq is None:
        raise ValueError(
            f"{path}: no frequency column (f, frequency or omega, with a unit or not); the "
            f"header has {header}"
        )
    omega = values[freq]
    _require(path, raw, name[freq], omega, lambda x: x > 0, "must be positive")
    lo, hi = OMEGA_RANGE
    _require(path, raw, name[freq], omega, lambda x: (x >= lo) & (x <= hi),
             f"outside {lo:g}..{hi:g} rad/s (a unit mistake?)")  # fmt: skip

    kinds = {found[q][1].kind for q in (STORAGE, LOSS, COMPLEX) if q in found} - {None}
    if len(kinds) > 1:
        moduli = ", ".join(name[q] for q in (STORAGE, LOSS, COMPLEX) if q in found)
        raise ValueError(f"{path}: columns {moduli} are of different moduli")
    kind = kinds.pop() if kinds else None
    if modulus is not None and kind is not None and modulus != kind:
        moduli = ", ".join(name[q] for q in (STORAGE, LOSS, COMPLEX) if q in found)
        raise ValueError(f"{path}: columns {moduli} hold {kind} moduli, not {modulus!r}")
    if kind is None and modulus is None:
        notes.append(
            "the column names do not say shear or Young's: taken as Young's moduli (E); "
            "pass modulus='G' (--modulus G) for a shear rheometer"
        )
    modulus = modulus or kind or "E"

    for q in (STORAGE, LOSS, COMPLEX, TAN_DELTA, SIGMA_STORAGE, SIGMA_LOSS):
        if q in values:
            _require(path, raw, name[q], values[q], lambda x: x > 0, "must be positive")
    if STORAGE in values and LOSS in values:
        storage, loss = values[STORAGE], values[LOSS]
    elif COMPLEX in values and PHASE in values:
        delta = values[PHASE]
        _require(path, raw, name[PHASE], delta, lambda x: (x > 0) & (x < 90),
                 "a phase angle must lie in (0, 90) degrees")  # fmt: skip
        storage = values[COMPLEX] * np.cos(np.radians(delta))
        loss = values[COMPLEX] * np.sin(np.radians(delta))
        notes.append(f"storage and loss from {name[COMPLEX]} and {name[PHASE]} (degrees)")
    elif TAN_DELTA in values and (STORAGE in values or COMPLEX in values or LOSS in values):
        t = values[TAN_DELTA]
        if STORAGE in values:
            storage = values[STORAGE]
            loss, given = storage * t, name[STORAGE]
        elif COMPLEX in values:
            storage = values[COMPLEX] / np.sqrt(1.0 + t * t)
            loss, given = storage * t, name[COMPLEX]
        else:
            loss = values[LOSS]
            storage, given = loss / t, name[LOSS]
        notes.append(f"storage and loss from {given} and {name[TAN_DELTA]}")
    else:
        missing = "loss modulus" if STORAGE in values else "storage modulus"
        raise ValueError(
            f"{path}: no {missing} column (E_stor/G'/Storage modulus and E_loss/G''/Loss "
            f"modulus, or |G*| with delta or tan(delta)); the header has {header}"
        )
    if (SIGMA_STORAGE in values) != (SIGMA_LOSS in values):
        raise ValueError(f"{path}: give both sigma_storage and sigma_loss columns, or neither")
    sigma_s, sigma_l = values.get(SIGMA_STORAGE), values.get(SIGMA_LOSS)

    T = values.get(TEMPERATURE)
    if T is not None:
        _require(path, raw, name[TEMPERATURE], T, lambda x: x > -KELVIN_OFFSET,
                 "below absolute zero (°C; a units row may say K)")  # fmt: skip
    labels = raw.steps
    if SWEEP in values:
        labels = [float(x) for x in values[SWEEP]]
    group, set_points = _sweeps(path, raw, T, labels, tolerance)
    if T is None and any(p is not None for p in set_points):
        T = np.asarray([set_points[g] for g in group], np.float64)
        notes.append("temperatures from the steps' set points (no temperature column)")

    # per sweep: sort by frequency, merge repeats, set the sweep's temperature
    lines = np.asarray([line for line, _ in raw.rows])
    keep_omega, keep_s, keep_l, keep_T, keep_Tm, keep_lines = [], [], [], [], [], []
    keep_ss, keep_sl, sweeps = [], [], []
    resorted, merged = [], 0
    for g in range(len(set_points)):
        idx = np.flatnonzero(group == g)
        if idx.size == 0:
            continue
        unsorted = bool(np.any(np.diff(omega[idx]) < 0))
        idx = idx[np.argsort(omega[idx], kind="stable")]
        w = omega[idx]
        starts = np.concatenate([[0], np.flatnonzero(w[1:] > w[:-1] * (1 + REPEAT_TOLERANCE)) + 1])
        merged += idx.size - starts.size
        parts = np.split(idx, starts[1:])
        mean_T = None if T is None else float(np.mean(T[idx]))
        if T is not None:
            spread = float(np.ptp(values[TEMPERATURE][idx])) if TEMPERATURE in values else 0.0
            T_g = set_points[g] if set_points[g] is not None else mean_T
            sweeps.append({"T": T_g, "mean": mean_T, "spread": spread, "points": len(parts)})
        if unsorted:
            resorted.append("" if T is None else f"{sweeps[-1]['T']:g}")
        for part in parts:
            keep_omega.append(float(np.exp(np.mean(np.log(omega[part])))))
            keep_s.append(float(np.mean(storage[part])))
            keep_l.append(float(np.mean(loss[part])))
            keep_lines.append(int(lines[part[0]]))
            if sigma_s is not None:  # the standard error of a mean of independent readings
                keep_ss.append(float(np.sqrt(np.sum(sigma_s[part] ** 2)) / part.size))
                keep_sl.append(float(np.sqrt(np.sum(sigma_l[part] ** 2)) / part.size))
            if T is not None:
                keep_T.append(sweeps[-1]["T"])
                keep_Tm.append(float(np.mean(T[part])))
    if resorted:
        where = "" if T is None else f" (T = {', '.join(resorted)} °C)"
        notes.append(
            f"{len(resorted)} sweep{'s' if len(resorted) > 1 else ''}{where} not in increasing "
            "frequency (recorded high to low?): sorted by frequency"
        )
    if merged:
        notes.append(
            f"{merged} repeated frequenc{'ies' if merged > 1 else 'y'} (within "
            f"{REPEAT_TOLERANCE:g} relative) merged into the mean of the repeats"
        )
    if T is not None and TEMPERATURE in values and len(sweeps) > 1 and labels is None:
        notes.append(
            f"{len(sweeps)} sweeps, grouped by temperatures within {tolerance:g} °C of a "
            "neighbour (temperature_tolerance)"
        )
    notes.append("units: " + ", ".join(f"{name[q]} {units[q]}" for q in units if q != SWEEP))
    return {
        "omega": np.asarray(keep_omega),
        "storage": np.asarray(keep_s),
        "loss": np.asarray(keep_l),
        "temperature": None if T is None else np.asarray(keep_T),
        "temperature_measured": None if T is None else np.asarray(keep_Tm),
        "modulus": modulus,
        "sigma_storage": None if sigma_s is None else np.asarray(keep_ss),
        "sigma_loss": None if sigma_l is None else np.asarray(keep_sl),
        "lines": np.asarray(keep_lines),
        "sweeps": sweeps,
        "units": {q: units[q] for q in units},
        "format": raw.format,
        "notes": notes,
    }


def dma_table_text(columns: dict, comments=()) -> str:
    """CSV of DMA data with a units row (pyvisco's layout): f Hz, moduli Pa, T C."""
    names = list(columns)
    units = {"f": "Hz", "omega": "rad/s", "T": "C", "Set": "-", "T_measured": "C"}
    rows = [f"# {c}" for c in comments]
    rows += [",".join(names), ",".join(units.get(n, "Pa") for n in names)]
    for i in range(len(columns[names[0]])):
        rows.append(",".join(repr(float(columns[n][i])) for n in names))
    return "\n".join(rows) + "\n"
