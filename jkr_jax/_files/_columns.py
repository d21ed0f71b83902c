"""What a DMA column holds, read off its name as instruments write it.

A column name says a quantity (frequency, storage modulus, phase angle, …), often the
kind of modulus (``G'`` shear, ``E'`` Young's) and sometimes its unit, as a suffix
(``omega_rad_s``, ``Gp_MPa``, ``T_C``) or in brackets (``E_stor [MPa]``,
``Temperature (°C)``).  `column_meaning` turns a name into a `Column`; `unit_factor`
turns a unit into the factor (and offset) to SI.
"""

import dataclasses
import math
import re

# quantities a DMA reader knows, and what their values convert to
FREQUENCY, ANGULAR, STORAGE, LOSS, COMPLEX, PHASE, TAN_DELTA = (
    "frequency",
    "angular frequency",
    "storage",
    "loss",
    "complex modulus",
    "phase angle",
    "tan delta",
)
TEMPERATURE, SIGMA_STORAGE, SIGMA_LOSS, SWEEP = (
    "temperature",
    "sigma_storage",
    "sigma_loss",
    "sweep",
)
MODULI = (STORAGE, LOSS, COMPLEX, SIGMA_STORAGE, SIGMA_LOSS)

# the unit a quantity is in when neither its name nor a units row says one
DEFAULT_UNIT = {
    FREQUENCY: "Hz",
    ANGULAR: "rad/s",
    STORAGE: "Pa",
    LOSS: "Pa",
    COMPLEX: "Pa",
    SIGMA_STORAGE: "Pa",
    SIGMA_LOSS: "Pa",
    PHASE: "deg",
    TAN_DELTA: "-",
    TEMPERATURE: "°C",
    SWEEP: "-",
}

# kind of unit -> {unit as written: factor to SI}; temperatures go to °C by an offset
UNIT_FACTORS = {
    "modulus": {
        "Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "GPa": 1e9, "N/m2": 1.0, "N/m²": 1.0,
        "N/mm2": 1e6, "N/mm²": 1e6, "dyn/cm2": 0.1, "dyn/cm²": 0.1,
        "psi": 6894.757293168361, "ksi": 6894757.293168361,
    },
    "time": {"s": 1.0, "ms": 1e-3, "min": 60.0, "h": 3600.0},
    "frequency": {"Hz": 1.0, "1/s": 1.0, "kHz": 1e3, "mHz": 1e-3, "MHz": 1e6},
    "angular": {
        "rad/s": 1.0, "rad s": 1.0, "rad s-1": 1.0, "rad*s^-1": 1.0, "rads": 1.0,
        "1/s": 1.0, "s-1": 1.0,
    },
    "temperature": {"C": 0.0, "°C": 0.0, "degC": 0.0, "deg C": 0.0, "℃": 0.0, "K": -273.15},
    "angle": {"deg": 1.0, "°": 1.0, "degree": 1.0, "degrees": 1.0, "rad": 180.0 / math.pi},
    "dimensionless": {"-": 1.0, "": 1.0, "1": 1.0},
}  # fmt: skip


def find_unit(text: str, kinds=tuple(UNIT_FACTORS)) -> tuple[str, float] | None:
    """``(kind, factor)`` of a unit as written, looked up in ``kinds`` in order: the exact
    spelling first, then one that differs only in case (``mpa``; but ``mhz`` is neither
    mHz nor MHz).  None: not a unit of those kinds."""
    text = _spaced(text)
    for kind in kinds:
        if text in UNIT_FACTORS[kind]:
            return kind, UNIT_FACTORS[kind][text]
    for kind in kinds:
        alike = [u for u in UNIT_FACTORS[kind] if u.lower() == text.lower()]
        if len(alike) == 1:
            return kind, UNIT_FACTORS[kind][alike[0]]
    return None


# the unit kinds each quantity accepts, in the order "1/s" is looked up
_ACCEPTS = {
    FREQUENCY: ("frequency", "angular"),
    ANGULAR: ("angular", "frequency"),
    STORAGE: ("modulus",),
    LOSS: ("modulus",),
    COMPLEX: ("modulus",),
    SIGMA_STORAGE: ("modulus",),
    SIGMA_LOSS: ("modulus",),
    PHASE: ("angle",),
    TAN_DELTA: ("dimensionless",),
    TEMPERATURE: ("temperature",),
    SWEEP: ("dimensionless",),
}

# normalised names (lower case, "_" as " ", spaces collapsed) -> (quantity, modulus kind)
_NAMES = {}
for _quantity, _kind, _names in (
    (FREQUENCY, None, "f;freq;frequency;osc. frequency;oscillation frequency"),
    (ANGULAR, None, "omega;ω;angular frequency;ang. frequency;angular freq"),
    (STORAGE, None, "storage;storage modulus;m';storage modulus m'"),
    (STORAGE, "E", "e stor;e storage;e';ep;e1;e prime;tensile storage modulus"),
    (STORAGE, "E", "storage modulus e';young's storage modulus;e' storage modulus"),
    (STORAGE, "G", "g stor;g storage;g';gp;g1;g prime;shear storage modulus"),
    (STORAGE, "G", "storage modulus g';g' storage modulus"),
    (LOSS, None, "loss;loss modulus;m'';loss modulus m''"),
    (LOSS, "E", "e loss;e'';e\";epp;e2;e double prime;tensile loss modulus"),
    (LOSS, "E", "loss modulus e'';loss modulus e\";young's loss modulus;e'' loss modulus"),
    (LOSS, "G", "g loss;g'';g\";gpp;g2;g double prime;shear loss modulus"),
    (LOSS, "G", "loss modulus g'';loss modulus g\";g'' loss modulus"),
    (COMPLEX, None, "complex modulus;|m*|;m*"),
    (COMPLEX, "E", "|e*|;e*;estar;e star;complex modulus e*;complex modulus |e*|"),
    (COMPLEX, "G", "|g*|;g*;gstar;g star;complex modulus g*;complex modulus |g*|"),
    (COMPLEX, "G", "complex shear modulus"),
    (PHASE, None, "delta;δ;phase angle;phase;phase shift angle;phase shift"),
    (TAN_DELTA, None, "tan delta;tan δ;tan(delta);tan(δ);tand;tan d;tandelta"),
    (TAN_DELTA, None, "loss factor;damping factor;loss tangent;tanδ"),
    (TEMPERATURE, None, "t;temp;temperature;sample temperature;temperature set"),
    (SIGMA_STORAGE, None, "sigma storage;sigma stor"),
    (SIGMA_LOSS, None, "sigma loss"),
    (SWEEP, None, "set;step;sweep;segment"),
):
    for _name in _names.split(";"):
        _NAMES[_name] = (_quantity, _kind)


@dataclasses.dataclass(frozen=True)
class Column:
    """What a column holds: ``quantity`` (one of the names above), ``kind`` of modulus
    (``"E"``, ``"G"`` or None when the name does not say) and the ``unit`` its name
    gives (None: not in the name)."""

    name: str
    quantity: str
    kind: str | None
    unit: str | None


def _spaced(text: str) -> str:
    """``text`` with "_" as " ", spaces collapsed and typographic primes as ASCII."""
    text = text.strip().replace("’", "'").replace("″", "''").replace("′", "'")
    return re.sub(r"\s+", " ", text.replace("_", " "))


def _normal(text: str) -> str:
    return _spaced(text).lower()


def column_meaning(name: str) -> Column | None:
    """The `Column` a header cell names, or None for a column the DMA readers ignore.

    Recognised: the name itself (``omega``, ``Storage modulus``, ``G''``, ``tan(delta)``),
    or a name and its unit in brackets (``E_stor [MPa]``, ``Temperature (°C)``) or as a
    suffix (``omega_rad_s``, ``f_Hz``, ``Gpp_Pa``, ``T_C``)."""
    spaced = _spaced(name)
    base = spaced.lower()
    match = re.fullmatch(r"(.*?)\s*[\[(]([^\])]*)[\])]", spaced)
    if match and match.group(1) and find_unit(match.group(2)) is not None:
        found = _NAMES.get(match.group(1).strip().lower())
        if found:
            return Column(name, *found, match.group(2).strip())
    if base in _NAMES:
        return Column(name, *_NAMES[base], None)
    # a unit as a suffix (the longest whose rest is a known name): omega_rad_s, Gp_MPa
    for cut in range(1, len(base)):
        if base[cut] == " " and base[:cut] in _NAMES and find_unit(spaced[cut + 1 :]):
            return Column(name, *_NAMES[base[:cut]], spaced[cut + 1 :])
    return None


def unit_factor(column: Column, unit: str | None, where: str) -> tuple[float, float, str]:
    """``(factor, offset, unit)`` that take ``column``'s values to SI (frequencies to
    rad/s, temperatures to °C, angles to degrees): ``value * factor + offset``, and the
    unit as the file wrote it.  ``unit`` is a units row's cell (None: none), and
    must agree with a unit in the name; neither gives `DEFAULT_UNIT`.  A frequency
    column may be in Hz or rad/s whatever its name (``f [rad/s]``).  Raises ValueError
    naming ``where`` for a unit that is not one of the column's quantity."""
    kinds = _ACCEPTS[column.quantity]
    named, given = column.unit, None if unit is None else unit.strip()
    if named is not None and given and find_unit(given, kinds) != find_unit(named, kinds):
        raise ValueError(
            f"{where}: column {column.name!r} says {named!r} in its name and {given!r} in "
            "the units row"
        )
    written = named if named is not None else given or DEFAULT_UNIT[column.quantity]
    found = find_unit(written, kinds)
    if found is None:
        known = ", ".join(u for k in kinds for u in UNIT_FACTORS[k] if u)
        raise ValueError(
            f"{where}, column {column.name!r}: unknown unit {written!r} for a "
            f"{column.quantity} (use one of {known})"
        )
    kind, factor = found
    written = "rad/s" if written == "rad s" else written or "-"  # omega_rad_s
    if kind == "temperature":
        return 1.0, factor, written
    if kind == "frequency":  # frequencies of either kind go to rad/s
        return 2.0 * math.pi * factor, 0.0, written
    return factor, 0.0, written
