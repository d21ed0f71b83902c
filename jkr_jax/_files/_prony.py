"""Relaxation Prony series in the files people have: CSV tables, ANSYS and Abaqus cards.

Readers return a `RelaxationProny` (SI units); writers are atomic and never replace a
file unless asked (``force=True``).  Every error names the file and line (and column
of a table) of the first bad value.  Formats (README, "From the rheometer"):

* **CSV table**: a header row with a time column ``tau`` (or ``tau_i``) and either
  absolute strengths ``E_i`` / ``G_i`` (Young's or shear; the name sets the kind) or
  normalised ones ``g_i`` / ``alpha_i`` (``M_i/M0``).  An optional units row under the
  header (``s``, ``ms``, ``min``, ``h``; ``Pa`` … ``GPa``; ``-``), as pyvisco writes.
  The long-term modulus is a row whose time is ``inf`` (its strength is ``M∞``, or
  ``M∞/M0`` when normalised), or is given to the reader (``E_inf=`` / ``E_0=``).
* **ANSYS**: ``TB,PRONY,mat,,n,SHEAR`` then ``TBDATA,start,a1,t1,a2,t2,…`` (normalised
  shear terms ``a_i`` and times ``t_i``); the instantaneous moduli from ``MP,EX`` (or
  ``MP,GXY``) and ``MP,NUXY``/``MP,PRXY`` when present.
* **Abaqus**: ``*VISCOELASTIC, TIME=PRONY`` then data lines ``g_i, k_i, τ_i``; the
  modulus from ``*ELASTIC`` (``E, ν``; ``MODULI=INSTANTANEOUS``, the default, or
  ``LONG TERM``) when present.

Cards list normalised *shear* terms.  The contact theory assumes a constant Poisson
ratio, for which every modulus relaxes alike (``g_i`` is also the normalised Young's
and bulk term); bulk terms are ignored, which is exact for an incompressible elastomer.
"""

import math
import os
import re

import numpy as np

from .._rheometer._moduli import RelaxationProny, check_modulus
from .._runtime._checks import show
from ._atomic import write_atomically
from ._csv import (
    csv_rows,
    read_text,
    units_row,
)

FORMATS = ("csv", "ansys", "abaqus")


_TIME = ("tau", "tau_i")


_ABSOLUTE = {"E_i": "E", "G_i": "G"}


_NORMALISED = ("g_i", "alpha_i")


def _number(cell, path, line, what):
    try:
        value = float(cell)
    except ValueError:
        raise ValueError(f"{path}, line {line}: {what} is not a number: {show(cell)}") from None
    if math.isnan(value):
        raise ValueError(f"{path}, line {line}: {what} is not a number: {show(cell)}")
    return value


def _series(path, line_of, strengths, times, *, normalised, modulus, poisson, E_inf, E_0):
    """A checked `RelaxationProny` from strengths (absolute or normalised) and times.

    ``line_of[i]`` is the file line of term i (for error messages); ``E_inf`` / ``E_0``
    are the long-term or instantaneous modulus (exactly one needed when normalised).
    """
    strengths, times = np.asarray(strengths, float), np.asarray(times, float)
    if strengths.size == 0:
        raise ValueError(f"{path}: no Prony terms")
    for i in range(strengths.size):
        if not (math.isfinite(times[i]) and times[i] > 0):
            raise ValueError(
                f"{path}, line {line_of[i]}: relaxation time must be positive and finite, "
                f"got {show(times[i])}"
            )
        if not (math.isfinite(strengths[i]) and strengths[i] >= 0):
            raise ValueError(
                f"{path}, line {line_of[i]}: Prony term must be non-negative and finite, "
                f"got {show(strengths[i])}"
            )
    if normalised:
        total = float(np.sum(strengths))
        if not total < 1.0:
            raise ValueError(
                f"{path}: the normalised Prony terms sum to {total:.6g}; they must sum to "
                "less than 1 (the long-term modulus is M0 (1 - sum g_i) > 0)"
            )
        if (E_inf is None) == (E_0 is None):
            raise ValueError(
                f"{path}: normalised Prony terms need the modulus: give exactly one of the "
                "long-term modulus (E_inf=, --long-term) and the instantaneous one "
                "(E_0=, --instantaneous)" + ("" if E_inf is None else "; got both")
            )
        E_0 = E_0 if E_0 is not None else E_inf / (1.0 - total)
        E_inf, strengths = E_0 * (1.0 - total), strengths * E_0
    elif E_inf is None:
        raise ValueError(
            f"{path}: no long-term modulus: add a row with tau = inf, or give E_inf= (--long-term)"
        )
    for name, value in (("long-term modulus", E_inf), ("instantaneous modulus", E_0)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise ValueError(f"{path}: the {name} must be positive and finite, got {show(value)}")
    return RelaxationProny(E_inf, strengths, times, modulus=modulus, poisson=poisson)


def read_prony_table(path, *, modulus=None, poisson=0.5, E_inf=None, E_0=None):
    """A `RelaxationProny` from a CSV table (see the module notes for the columns)."""
    path = os.fspath(path)
    header_line, header, body = csv_rows(path, read_text(path))
    if header_line is None:
        raise ValueError(f"{path}: no header row (expected tau and E_i, G_i or g_i)")
    time = next((n for n in _TIME if n in header), None)
    strength = next((n for n in (*_ABSOLUTE, *_NORMALISED) if n in header), None)
    if time is None or strength is None:
        raise ValueError(
            f"{path}: header line {header_line} needs a time column (tau or tau_i) and a "
            f"strength column (E_i, G_i, g_i or alpha_i); it has {', '.join(header)}"
        )
    normalised = strength in _NORMALISED
    kind = _ABSOLUTE.get(strength, "E")
    if modulus is not None and strength in _ABSOLUTE and modulus != kind:
        raise ValueError(f"{path}: column {strength} holds {kind} moduli, not modulus={modulus!r}")
    modulus = modulus or kind
    check_modulus(modulus, poisson)
    units = {time: "time", strength: "dimensionless" if normalised else "modulus"}
    factors, body = units_row(path, header, body, units)
    j_t, j_s = header.index(time), header.index(strength)
    terms, lines, long_term = [], [], None
    for line, row in body:
        if max(j_t, j_s) >= len(row):
            raise ValueError(f"{path}, line {line}: too few columns")
        t_cell, s_cell = row[j_t].strip(), row[j_s].strip()
        t = _number(t_cell, path, line, f"column {show(time)}")
        s = _number(s_cell, path, line, f"column {show(strength)}") * factors[strength]
        if math.isinf(t) and t > 0:
            if long_term is not None:
                raise ValueError(f"{path}, line {line}: a second row with tau = inf")
            long_term = s
            continue
        terms.append((s, t * factors[time]))
        lines.append(line)
    if long_term is not None:
        if normalised:  # g_inf = M∞/M0 must close the sum
            total = sum(s for s, _ in terms) + long_term
            if abs(total - 1.0) > 1e-6:
                raise ValueError(
                    f"{path}: normalised terms and the tau = inf row sum to {total:.8g}, not 1"
                )
        elif E_inf is not None or E_0 is not None:
            raise ValueError(f"{path}: the file gives the long-term modulus (tau = inf row)")
        else:
            E_inf = long_term
    strengths = [s for s, _ in terms]
    times = [t for _, t in terms]
    return _series(
        path, lines, strengths, times, normalised=normalised, modulus=modulus,
        poisson=poisson, E_inf=E_inf, E_0=E_0,
    )  # fmt: skip


def prony_table_text(relax: RelaxationProny) -> str:
    """CSV of a series: ``tau_i, E_i (or G_i), g_i`` with a units row and a tau = inf row."""
    name = {"E": "E_i", "G": "G_i", "reduced": "E_i"}[relax.modulus]
    E_0 = float(relax.E_0)
    rows = [f"# jkr_jax relaxation Prony series: {relax.modulus} modulus, poisson {relax.poisson}"]
    if relax.modulus == "reduced":
        rows.append("# E_i are reduced moduli E* = E/(1 - nu^2)")
    rows += [f"tau_i,{name},g_i", "s,Pa,-"]
    for E, rho in zip(np.asarray(relax.E, float).tolist(), np.asarray(relax.rho, float).tolist()):
        rows.append(f"{rho!r},{E!r},{E / E_0!r}")
    E_inf = float(relax.E_inf)
    rows.append(f"inf,{E_inf!r},{E_inf / E_0!r}")
    return "\n".join(rows) + "\n"


def _lines(path):
    return read_text(path).splitlines()


def _fields(text):
    return [f.strip() for f in text.split(",")]


def read_ansys(path, *, modulus=None, poisson=None, E_inf=None, E_0=None, material=None):
    """A `RelaxationProny` from an ANSYS ``TB,PRONY`` (SHEAR) card.

    The instantaneous modulus comes from ``MP,EX`` (Young's) or ``MP,GXY`` (shear) of the
    same material when present, else from ``E_inf`` / ``E_0``; ν from ``MP,NUXY`` or
    ``MP,PRXY`` (else ``poisson``, default ½).
    """
    path = os.fspath(path)
    props, data, in_table, table_line, n_terms = {}, {}, False, None, None
    for line_no, raw in enumerate(_lines(path), 1):
        text = raw.split("!", 1)[0].strip()
        if not text:
            continue
        fields = _fields(text)
        command = fields[0].upper()
        if command == "MP" and len(fields) >= 4:
            mat = fields[2] or "1"
            if material is None or mat == str(material):
                props[fields[1].upper()] = (_number(fields[3], path, line_no, "MP value"), line_no)
            continue
        if command == "TB":
            kind = fields[1].upper() if len(fields) > 1 else ""
            option = fields[5].upper() if len(fields) > 5 else ""
            mat = fields[2] if len(fields) > 2 and fields[2] else "1"
            in_table = kind == "PRONY" and option == "SHEAR"
            in_table &= material is None or mat == str(material)
            if in_table:
                if table_line is not None:
                    raise ValueError(f"{path}, line {line_no}: a second TB,PRONY,...,SHEAR table")
                table_line = line_no
                npts = fields[4] if len(fields) > 4 else ""
                n_terms = int(_number(npts, path, line_no, "NPTS")) if npts else None
            continue
        if command == "TBDATA" and in_table:
            start = int(_number(fields[1], path, line_no, "TBDATA start location"))
            for offset, cell in enumerate(fields[2:]):
                if cell:
                    data[start + offset] = (_number(cell, path, line_no, "TBDATA value"), line_no)
            continue
        if command not in ("TBTEMP",):
            in_table = in_table and command.startswith("TB")
    if table_line is None:
        raise ValueError(f"{path}: no TB,PRONY,...,SHEAR table (ANSYS Prony card)")
    count = max(data) if data else 0
    if n_terms is not None and count != 2 * n_terms:
        raise ValueError(
            f"{path}, line {table_line}: TB,PRONY declares {n_terms} terms but TBDATA gives "
            f"{count} values (two per term: a_i, t_i)"
        )
    if count % 2 or any(i not in data for i in range(1, count + 1)):
        raise ValueError(f"{path}, line {table_line}: TBDATA must give a_i, t_i pairs 1..2n")
    a = [data[2 * i + 1][0] for i in range(count // 2)]
    t = [data[2 * i + 2][0] for i in range(count // 2)]
    lines = [data[2 * i + 1][1] for i in range(count // 2)]
    nu_entry = props.get("NUXY", props.get("PRXY"))
    nu = nu_entry[0] if nu_entry is not None else (0.5 if poisson is None else poisson)
    kind = modulus
    if E_inf is None and E_0 is None:
        if "EX" in props:
            E_0, kind = props["EX"][0], modulus or "E"
        elif "GXY" in props:
            E_0, kind = props["GXY"][0], modulus or "G"
    check_modulus(kind or "E", nu)
    return _series(
        path, lines, a, t, normalised=True, modulus=kind or "E", poisson=nu,
        E_inf=E_inf, E_0=E_0,
    )  # fmt: skip


def read_abaqus(path, *, modulus=None, poisson=None, E_inf=None, E_0=None):
    """A `RelaxationProny` from an Abaqus ``*VISCOELASTIC, TIME=PRONY`` block.

    ``*ELASTIC`` (``E, ν``), when present, gives the instantaneous modulus (or the
    long-term one with ``MODULI=LONG TERM``) and ν.
    """
    path = os.fspath(path)
    block, terms, lines, elastic, start = None, [], [], None, None
    for line_no, raw in enumerate(_lines(path), 1):
        text = raw.strip()
        if not text or text.startswith("**"):
            continue
        if text.startswith("*"):
            keyword = _fields(text[1:])
            name = keyword[0].upper()
            options = {}
            for option in keyword[1:]:
                key, _, value = option.partition("=")
                options[key.strip().upper()] = value.strip().upper()
            block = None
            if name == "VISCOELASTIC":
                if options.get("TIME") != "PRONY":
                    raise ValueError(
                        f"{path}, line {line_no}: *VISCOELASTIC needs TIME=PRONY (got "
                        f"{options.get('TIME', 'none')}; frequency-domain tables are not read)"
                    )
                if start is not None:
                    raise ValueError(f"{path}, line {line_no}: a second *VISCOELASTIC block")
                block, start = "prony", line_no
            elif name == "ELASTIC":
                block = "elastic"
                elastic = {"long_term": "LONG TERM" in options.get("MODULI", ""), "line": line_no}
            continue
        fields = [f for f in _fields(text) if f]
        if block == "prony":
            if len(fields) < 3:
                raise ValueError(f"{path}, line {line_no}: expected g_i, k_i, tau_i")
            g = _number(fields[0], path, line_no, "g_i")
            tau = _number(fields[2], path, line_no, "tau_i")
            terms.append((g, tau))
            lines.append(line_no)
        elif block == "elastic" and "E" not in elastic:
            elastic["E"] = _number(fields[0], path, line_no, "*ELASTIC E")
            if len(fields) > 1:
                elastic["nu"] = _number(fields[1], path, line_no, "*ELASTIC nu")
            block = None
    if start is None:
        raise ValueError(f"{path}: no *VISCOELASTIC, TIME=PRONY block (Abaqus Prony card)")
    nu = 0.5 if poisson is None else poisson
    if elastic is not None and "nu" in elastic:
        nu = elastic["nu"]
    if E_inf is None and E_0 is None and elastic is not None and "E" in elastic:
        if elastic["long_term"]:
            E_inf = elastic["E"]
        else:
            E_0 = elastic["E"]
    kind = modulus or "E"
    check_modulus(kind, nu)
    return _series(
        path, lines, [g for g, _ in terms], [t for _, t in terms], normalised=True,
        modulus=kind, poisson=nu, E_inf=E_inf, E_0=E_0,
    )  # fmt: skip


def _as_young(relax: RelaxationProny) -> RelaxationProny:
    return relax if relax.modulus == "E" else relax.in_modulus("E")


def ansys_text(relax: RelaxationProny, material: int = 1) -> str:
    """An ANSYS card: ``MP,EX`` / ``MP,NUXY`` (instantaneous) and ``TB,PRONY`` shear terms."""
    young = _as_young(relax)
    g = np.asarray(young.normalised_weights, float).tolist()
    rho = np.asarray(young.rho, float).tolist()
    values = [v for pair in zip(g, rho) for v in pair]
    out = [
        "! jkr_jax relaxation Prony series (normalised shear terms, instantaneous moduli)",
        f"MP,EX,{material},{float(young.E_0)!r}",
        f"MP,NUXY,{material},{float(young.poisson)!r}",
        f"TB,PRONY,{material},1,{len(g)},SHEAR",
    ]
    for start in range(0, len(values), 6):
        chunk = ",".join(repr(float(v)) for v in values[start : start + 6])
        out.append(f"TBDATA,{start + 1},{chunk}")
    return "\n".join(out) + "\n"


def abaqus_text(relax: RelaxationProny) -> str:
    """An Abaqus card: ``*ELASTIC`` (instantaneous) and ``*VISCOELASTIC, TIME=PRONY``.

    The bulk terms ``k_i`` equal the shear terms (constant Poisson ratio).
    """
    young = _as_young(relax)
    out = [
        "** jkr_jax relaxation Prony series (constant Poisson ratio: k_i = g_i)",
        "*ELASTIC, MODULI=INSTANTANEOUS",
        f"{float(young.E_0)!r}, {float(young.poisson)!r}",
        "*VISCOELASTIC, TIME=PRONY",
    ]
    weights, times = (np.asarray(x, float).tolist() for x in (young.normalised_weights, young.rho))
    for g, rho in zip(weights, times):
        out.append(f"{g!r}, {g!r}, {rho!r}")
    return "\n".join(out) + "\n"


_SNIFF = (
    ("abaqus", re.compile(r"^\s*\*\s*viscoelastic", re.I | re.M)),
    ("ansys", re.compile(r"^\s*tb\s*,\s*prony", re.I | re.M)),
)


def prony_format(path) -> str:
    """``"abaqus"``, ``"ansys"`` or ``"csv"``: what a Prony file is, from its content."""
    text = read_text(os.fspath(path))
    for name, pattern in _SNIFF:
        if pattern.search(text):
            return name
    return "csv"


def read_prony(path, *, modulus=None, poisson=None, E_inf=None, E_0=None) -> RelaxationProny:
    """A relaxation Prony series from a CSV table, an ANSYS or an Abaqus card (detected
    from the content).

    Parameters
    ----------
    path
        The file.
    modulus
        ``"E"`` or ``"G"``: the kind of the moduli when the file does not say (default:
        the file's ``E_i``/``G_i`` column, ``MP,EX``/``MP,GXY``, else Young's).
    poisson
        ν when the file does not give it (default ½).
    E_inf, E_0
        Long-term or instantaneous modulus (Pa) for normalised terms without one in the
        file; at most one.
    """
    kind = prony_format(path)
    kwargs = {"modulus": modulus, "E_inf": E_inf, "E_0": E_0}
    if kind == "csv":
        return read_prony_table(path, poisson=0.5 if poisson is None else poisson, **kwargs)
    reader = read_abaqus if kind == "abaqus" else read_ansys
    return reader(path, poisson=poisson, **kwargs)


_COMMENT = {"csv": "#", "ansys": "!", "abaqus": "**"}


def write_prony(
    relax: RelaxationProny, path, *, format: str = "csv", force: bool = False, comments=()
):
    """Write a series as a CSV table (``format="csv"``), an ANSYS or an Abaqus card,
    atomically; an existing file is replaced only with ``force=True``.  ``comments``
    (lines) go first, behind the format's comment marker (``#``, ``!``, ``**``)."""
    texts = {"csv": prony_table_text, "ansys": ansys_text, "abaqus": abaqus_text}
    if format not in texts:
        raise ValueError(f"format must be one of {', '.join(FORMATS)}; got {show(format)}")
    if not isinstance(relax, RelaxationProny):
        raise TypeError(f"write_prony needs a RelaxationProny, got {type(relax).__name__}")
    head = "".join(f"{_COMMENT[format]} {line}\n" for line in comments)
    write_atomically(os.fspath(path), head + texts[format](relax), force=force)
