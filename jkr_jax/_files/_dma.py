"""DMA tables: storage and loss moduli against frequency (and temperature) in CSV,
read into SI columns with the modulus kind taken from the header or given."""

import math
import os

import numpy as np

from .._runtime._checks import show
from ._csv import (
    csv_rows,
    is_number,
    read_table,
    read_text,
    require_positive,
    table_header,
)

_DMA_FREQUENCY = {"f": "frequency", "frequency": "frequency", "omega": "angular frequency"}


_DMA_STORAGE = {"E_stor": "E", "G_stor": "G", "storage": None, "E'": "E", "G'": "G"}


_DMA_LOSS = {"E_loss": "E", "G_loss": "G", "loss": None, "E''": "E", "G''": "G"}


_DMA_TEMPERATURE = ("T", "temperature")


def _dma_column(path, header, names, what):
    found = [n for n in names if n in header]
    if not found:
        raise ValueError(
            f"{path}: no {what} column (one of {', '.join(names)}); the header has "
            f"{', '.join(header)}"
        )
    if len(found) > 1:
        raise ValueError(f"{path}: two {what} columns ({', '.join(found)}); keep one")
    return found[0]


def read_dma(path, *, modulus=None) -> dict:
    """DMA data from a CSV table: ``{"omega", "storage", "loss", "temperature", "modulus",
    "sigma_storage", "sigma_loss", "lines"}`` (SI units; temperature in °C or None).

    Columns: a frequency ``f`` / ``frequency`` (Hz) or ``omega`` (rad/s); storage
    ``E_stor`` / ``G_stor`` / ``E'`` / ``G'`` / ``storage`` and loss ``E_loss`` /
    ``G_loss`` / ``E''`` / ``G''`` / ``loss`` (Pa; the name sets the kind of modulus,
    else ``modulus``, default ``"E"``); optional ``T`` / ``temperature`` (°C; a units
    row may say ``K``), ``sigma_storage``, ``sigma_loss``; other columns (pyvisco's
    ``Set``) are ignored.  An optional units row under the header as pyvisco writes
    (``Hz``, ``rad/s``, ``Pa`` … ``GPa``, ``C``).  Within one temperature the
    frequencies must increase.  Errors name the file, line and column.
    """
    path = os.fspath(path)
    header = table_header(path)
    freq = _dma_column(path, header, list(_DMA_FREQUENCY), "frequency")
    storage = _dma_column(path, header, list(_DMA_STORAGE), "storage modulus")
    loss = _dma_column(path, header, list(_DMA_LOSS), "loss modulus")
    temperature = next((n for n in _DMA_TEMPERATURE if n in header), None)
    kinds = {_DMA_STORAGE[storage], _DMA_LOSS[loss]} - {None}
    if len(kinds) > 1:
        raise ValueError(f"{path}: columns {storage} and {loss} are of different moduli")
    kind = kinds.pop() if kinds else None
    if modulus is not None and kind is not None and modulus != kind:
        raise ValueError(f"{path}: columns {storage}, {loss} hold {kind} moduli, not {modulus!r}")
    modulus = modulus or kind or "E"
    units = {freq: _DMA_FREQUENCY[freq], storage: "modulus", loss: "modulus"}
    for name in ("sigma_storage", "sigma_loss"):
        units[name] = "modulus"
    kelvin = False
    if temperature is not None:
        _, _, body = csv_rows(path, read_text(path))
        if body and not any(is_number(c.strip()) for c in body[0][1] if c.strip()):
            j = header.index(temperature)
            kelvin = j < len(body[0][1]) and body[0][1][j].strip() == "K"
        if not kelvin:
            units[temperature] = "temperature"
    numeric = [freq, storage, loss] + ([temperature] if temperature else [])
    numeric += ["sigma_storage", "sigma_loss"]
    table = read_table(
        path, numeric, optional={"sigma_storage", "sigma_loss"},
        units={n: u for n, u in units.items() if n in header and not (kelvin and n == temperature)},
    )  # fmt: skip
    lines = table["_lines"]
    for name in (freq, storage, loss, "sigma_storage", "sigma_loss"):
        if table.get(name) is not None:
            require_positive(path, table, name)
    omega = table[freq] * (2 * math.pi if _DMA_FREQUENCY[freq] == "frequency" else 1.0)
    T = None
    if temperature is not None:
        T = table[temperature] - (KELVIN_OFFSET if kelvin else 0.0)
    groups = np.zeros(omega.size) if T is None else T
    for value in np.unique(groups):
        idx = np.flatnonzero(groups == value)
        bad = np.flatnonzero(np.diff(omega[idx]) <= 0)
        if bad.size:
            i = int(idx[bad[0] + 1])
            where = "" if T is None else f" at T = {value:g}"
            raise ValueError(
                f"{path}, line {lines[i]}, column {show(freq)}: frequencies must increase"
                f"{where}; {table[freq][i]:.6g} follows {table[freq][idx[bad[0]]]:.6g} "
                "(sort each sweep by frequency)"
            )
    if (table["sigma_storage"] is None) != (table["sigma_loss"] is None):
        raise ValueError(f"{path}: give both sigma_storage and sigma_loss columns, or neither")
    return {
        "omega": omega,
        "storage": table[storage],
        "loss": table[loss],
        "temperature": T,
        "modulus": modulus,
        "sigma_storage": table["sigma_storage"],
        "sigma_loss": table["sigma_loss"],
        "lines": lines,
    }


KELVIN_OFFSET = 273.15


def dma_table_text(columns: dict, comments=()) -> str:
    """CSV of DMA data with a units row (pyvisco's layout): f Hz, moduli Pa, T C."""
    names = list(columns)
    units = {"f": "Hz", "omega": "rad/s", "T": "C", "Set": "-", "T_measured": "C"}
    rows = [f"# {c}" for c in comments]
    rows += [",".join(names), ",".join(units.get(n, "Pa") for n in names)]
    for i in range(len(columns[names[0]])):
        rows.append(",".join(repr(float(columns[n][i])) for n in names))
    return "\n".join(rows) + "\n"
