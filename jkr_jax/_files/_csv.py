"""CSV files: columns with a header row (and an optional units row), adhesion data."""

from __future__ import annotations

import csv
import io as _text_io
import math
import os
from collections.abc import Iterable, Mapping

import numpy as np

from .._runtime._checks import show
from ._atomic import write_atomically
from ._columns import UNIT_FACTORS

CONTACT_LABELS = ("receding", "growing")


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


# Units a table's optional units row may give (pyvisco writes one under the header),
# as factors to SI; "-" or an empty cell is a dimensionless column.  Temperatures in
# °C only: K is an offset, which DMA tables handle (`jkr_jax.io.read_dma`).
UNITS = {
    "modulus": UNIT_FACTORS["modulus"],
    "time": UNIT_FACTORS["time"],
    "frequency": UNIT_FACTORS["frequency"],
    "angular frequency": UNIT_FACTORS["angular"],
    "temperature": {u: 1.0 for u, offset in UNIT_FACTORS["temperature"].items() if not offset},
    "dimensionless": UNIT_FACTORS["dimensionless"],
}


def table_header(path) -> list[str]:
    """The names of the header row of a CSV file (comments and blank lines skipped)."""
    path = os.fspath(path)
    header_line, header, _ = csv_rows(path, read_text(path))
    if header_line is None:
        raise ValueError(f"{path}: no header row")
    return header


def csv_rows(path, text_content):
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


def is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def units_row(path, header, body, units: Mapping[str, str]):
    """Factors to SI of the columns in ``units`` (name -> kind) from a units row right
    under the header (then removed from ``body``); all 1 when there is none."""
    if not body or any(is_number(c.strip()) for c in body[0][1] if c.strip()):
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
    text_content = read_text(path)
    header_line, header, body = csv_rows(path, text_content)
    if header_line is None:
        raise ValueError(f"{path}: no header row (expected columns {numeric + text})")
    missing = [c for c in numeric + text if c not in header and c not in optional]
    if missing:
        raise ValueError(
            f"{path}: missing column(s) {', '.join(missing)} (header line {header_line} "
            f"has {', '.join(header)})"
        )
    factors, body = units_row(path, header, body, units or {})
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
            cells.append(cell if name in text else finite_cell(path, line, name, cell))
        out[name] = np.asarray(cells, dtype=str if name in text else np.float64)
        if name in factors:
            out[name] = out[name] * factors[name]
    return out


def finite_cell(path, line, name, cell: str) -> float:
    """A table cell as a finite float; a ValueError names the file, line and column."""
    try:
        value = float(cell)
    except ValueError:
        raise ValueError(
            f"{path}, line {line}, column {show(name)}: not a number: {show(cell)}"
        ) from None
    if not math.isfinite(value):
        raise ValueError(f"{path}, line {line}, column {show(name)}: not finite: {show(cell)}")
    return value


def read_text(path) -> str:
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


def require(path, lines, name, values, ok, rule):
    """Raise a ValueError naming the file, line and column of the first of ``values``
    for which ``ok`` is False (``lines``: the file line of each value)."""
    bad = np.flatnonzero(~ok(values))
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"{path}, line {lines[i]}, column {show(name)}: {rule}, got {show(values[i])}"
        )


def require_positive(path, table, name):
    require(path, table["_lines"], name, table[name], lambda x: x > 0, "must be positive")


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
        require_positive(path, table, name)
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
