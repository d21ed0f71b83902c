"""Helpers to read back what the command line writes."""

import os

import numpy as np

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def columns(path):
    """Every column of a CSV written by jkr_jax (numbers as float arrays, else strings)."""
    with open(path) as handle:
        lines = [line.strip() for line in handle if not line.startswith("#")]
    header, rows = lines[0].split(","), [line.split(",") for line in lines[1:]]
    out = {}
    for j, name in enumerate(header):
        cells = [r[j] for r in rows]
        try:
            out[name] = np.array([float(c) for c in cells])
        except ValueError:
            out[name] = np.array(cells)
    return out


def assert_png(path):
    with open(path, "rb") as handle:
        assert handle.read(8) == PNG_MAGIC, path
    assert os.path.getsize(path) > 10_000, path
