"""Read and write Magic Formula tyre property files (``.tir``).

The ``.tir`` format (ADAMS/MF-Tyre, CarSim, MATLAB VDBS) is INI-like text::

    $ comment line                     ! also a comment line
    [UNITS]
    LENGTH = 'meter'
    [LATERAL_COEFFICIENTS]
    PKY1   = -21.92                    $ Maximum value of stiffness Kfy/Fznom

Keys are case-insensitive (normalised to upper case); values are numbers or quoted
strings; ``{...}`` table blocks and ``(...)`` sub-blocks are skipped up to the next
section.

ltplan models Magic Formula 5.2 pure slip (lateral and longitudinal) with the
combined-slip reduction, camber and shift terms taken as zero.  :func:`read_tir`
extracts the coefficients of that subset in ltplan's sign convention (positive slip
gives positive force, so ``PKY1``, ``PKX1``, ``PDY1`` and ``PDX1`` are positive
magnitudes) and for a left tyre; every other non-zero coefficient is reported in
:attr:`TirData.unmodelled`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from .errors import InputError

__all__ = [
    "TirData",
    "read_tir",
    "write_tir",
    "describe_unmodelled",
    "MODELLED",
    "REQUIRED",
]

# --- the subset ltplan models ----------------------------------------------------------

#: Modelled coefficient -> (section it is written to, description used in comments).
_DESCRIPTIONS: dict[str, tuple[str, str]] = {
    "UNLOADED_RADIUS": ("DIMENSION", "Free tyre radius [m]"),
    "FNOMIN": ("VERTICAL", "Nominal wheel load Fz0 [N]"),
    "LFZO": ("SCALING_COEFFICIENTS", "Scale factor of nominal (rated) load"),
    "LMUX": ("SCALING_COEFFICIENTS", "Scale factor of Fx peak friction coefficient"),
    "LMUY": ("SCALING_COEFFICIENTS", "Scale factor of Fy peak friction coefficient"),
    "LKX": ("SCALING_COEFFICIENTS", "Scale factor of Fx slip stiffness"),
    "LKY": ("SCALING_COEFFICIENTS", "Scale factor of Fy cornering stiffness"),
    "PCX1": ("LONGITUDINAL_COEFFICIENTS", "Shape factor Cfx for longitudinal force"),
    "PDX1": ("LONGITUDINAL_COEFFICIENTS", "Longitudinal friction Mux at Fznom"),
    "PDX2": ("LONGITUDINAL_COEFFICIENTS", "Variation of friction Mux with load"),
    "PEX1": ("LONGITUDINAL_COEFFICIENTS", "Longitudinal curvature Efx at Fznom"),
    "PEX2": ("LONGITUDINAL_COEFFICIENTS", "Variation of curvature Efx with load"),
    "PKX1": ("LONGITUDINAL_COEFFICIENTS", "Longitudinal slip stiffness Kfx/Fz at Fznom"),
    "PKX2": ("LONGITUDINAL_COEFFICIENTS", "Variation of slip stiffness Kfx/Fz with load"),
    "PKX3": ("LONGITUDINAL_COEFFICIENTS", "Exponent in slip stiffness Kfx/Fz with load"),
    "RBX1": ("LONGITUDINAL_COEFFICIENTS", "Slope factor for combined slip Fx reduction"),
    "RBX2": ("LONGITUDINAL_COEFFICIENTS", "Variation of slope Fx reduction with kappa"),
    "RCX1": ("LONGITUDINAL_COEFFICIENTS", "Shape factor for combined slip Fx reduction"),
    "PCY1": ("LATERAL_COEFFICIENTS", "Shape factor Cfy for lateral force"),
    "PDY1": ("LATERAL_COEFFICIENTS", "Lateral friction Muy at Fznom"),
    "PDY2": ("LATERAL_COEFFICIENTS", "Variation of friction Muy with load"),
    "PEY1": ("LATERAL_COEFFICIENTS", "Lateral curvature Efy at Fznom"),
    "PEY2": ("LATERAL_COEFFICIENTS", "Variation of curvature Efy with load"),
    "PKY1": ("LATERAL_COEFFICIENTS", "Maximum value of stiffness Kfy/Fznom"),
    "PKY2": ("LATERAL_COEFFICIENTS", "Load at which Kfy reaches maximum value (/Fznom)"),
    "RBY1": ("LATERAL_COEFFICIENTS", "Slope factor for combined Fy reduction"),
    "RBY2": ("LATERAL_COEFFICIENTS", "Variation of slope Fy reduction with alpha"),
    "RBY3": ("LATERAL_COEFFICIENTS", "Shift term for alpha in slope Fy reduction"),
    "RCY1": ("LATERAL_COEFFICIENTS", "Shape factor for combined Fy reduction"),
}

#: Every coefficient ltplan models.
MODELLED: frozenset[str] = frozenset(_DESCRIPTIONS)
#: Coefficients a file must give.
REQUIRED: tuple[str, ...] = ("FNOMIN", "PCY1", "PDY1", "PKY1", "PKY2", "PCX1", "PDX1", "PKX1")
_ZERO_DEFAULT = ("PDY2", "PEY1", "PEY2", "PDX2", "PEX1", "PEX2", "PKX2", "PKX3")
_SCALING = ("LFZO", "LMUX", "LMUY", "LKX", "LKY")
#: Combined-slip sets: given completely or not at all (absent -> friction ellipse).
_COMBINED = {"Fx": ("RBX1", "RBX2", "RCX1"), "Fy": ("RBY1", "RBY2", "RBY3", "RCY1")}
#: Stored as positive magnitudes in ltplan's convention (ISO files often store them < 0).
_MAGNITUDES = ("PKY1", "PDY1", "PDX1", "PKX1")
_NONZERO = ("PKY1", "PDY1", "PDX1", "PKX1", "PKY2")
_POSITIVE = ("FNOMIN", "UNLOADED_RADIUS", "PCY1", "PCX1") + _SCALING

# Sections that are not coefficient sections.
_TEXT_SECTIONS = ("MDI_HEADER", "UNITS", "MODEL")

# Coefficients whose sign flips when a RIGHT tyre is mirrored to LEFT: Fy, Mx and Mz
# change sign and slip angle / camber are mirrored, Fx, Fz, My and kappa are not.
_MIRRORED = frozenset(
    {
        "PHY1", "PHY2", "PVY1", "PVY2", "PEY3",  # lateral shifts and asymmetry
        "RHX1", "RBY3", "RVY1", "RVY2",  # combined-slip alpha shift and kappa-induced Fy
        "QHZ1", "QHZ2", "QBZ4", "QDZ3", "QDZ6", "QDZ7", "QEZ4", "SSZ1",  # Mz
        "QSX1",  # Mx
    }
)

# --- units ---------------------------------------------------------------------------

_UNIT_FACTORS: dict[str, dict[str, float]] = {
    "LENGTH": {"METER": 1.0, "METRE": 1.0, "M": 1.0, "MM": 1e-3, "MILLIMETER": 1e-3,
               "MILLIMETRE": 1e-3, "CM": 1e-2, "CENTIMETER": 1e-2, "CENTIMETRE": 1e-2},
    "FORCE": {"NEWTON": 1.0, "N": 1.0, "KN": 1e3, "KILONEWTON": 1e3},
    "ANGLE": {"RADIANS": 1.0, "RADIAN": 1.0, "RAD": 1.0,
              "DEGREES": math.pi / 180, "DEGREE": math.pi / 180, "DEG": math.pi / 180},
    "MASS": {"KG": 1.0, "KILOGRAM": 1.0, "G": 1e-3, "GRAM": 1e-3, "TONNE": 1e3},
    "TIME": {"SECOND": 1.0, "SECONDS": 1.0, "SEC": 1.0, "S": 1.0,
             "MILLISECOND": 1e-3, "MS": 1e-3},
    "PRESSURE": {"PASCAL": 1.0, "PA": 1.0, "KPA": 1e3, "BAR": 1e5, "PSI": 6894.757293168},
}

# Dimensional entries converted to SI: key -> {quantity: exponent}.  Magic Formula
# coefficients are dimensionless (slip angle in radians) and are never converted.
_DIMENSIONS: dict[str, dict[str, int]] = {
    **{k: {"LENGTH": 1} for k in ("UNLOADED_RADIUS", "WIDTH", "RIM_RADIUS", "RIM_WIDTH",
                                   "BOTTOM_OFFST")},
    **{k: {"FORCE": 1} for k in ("FNOMIN", "FZMIN", "FZMAX")},
    **{k: {"FORCE": 1, "LENGTH": -1} for k in ("VERTICAL_STIFFNESS", "BOTTOM_STIFF")},
    "VERTICAL_DAMPING": {"FORCE": 1, "TIME": 1, "LENGTH": -1},
    **{k: {"LENGTH": 1, "TIME": -1} for k in ("LONGVL", "VXLOW")},
    **{k: {"ANGLE": 1} for k in ("ALPMIN", "ALPMAX", "CAMMIN", "CAMMAX")},
    "MASS": {"MASS": 1},
    **{k: {"MASS": 1, "LENGTH": 2} for k in ("IXX", "IYY")},
    **{k: {"PRESSURE": 1} for k in ("NOMPRES", "INFLPRES", "PRESMIN", "PRESMAX")},
}

# --- formats -------------------------------------------------------------------------

_MF5_FORMATS = frozenset({"MF_05", "MF_52", "MF52", "MF_5", "MF5", "PAC2002"})
_NON_MF_FORMATS = frozenset({"PAC89", "PAC94", "FIALA", "UA", "FTIRE", "5.2.1"})
_MF5_FITTYP = frozenset({5, 6, 21})
_MF6_FITTYP = frozenset({61, 62})
_TYRESIDES = ("LEFT", "RIGHT", "SYMMETRIC")

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eEdD][+-]?\d+)?")
_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_SECTION = re.compile(r"\[\s*([A-Za-z0-9_ ]+?)\s*\]")


@dataclass(frozen=True)
class TirData:
    """Contents of a tyre property file, reduced to what ltplan models.

    Attributes
    ----------
    coefficients:
        Modelled coefficients (SI, ltplan sign convention, LEFT tyre).  Defaults are
        filled in; a combined-slip set is absent when the file has none (friction
        ellipse).
    unmodelled:
        Non-zero coefficients ltplan ignores, and unmodelled scaling factors != 1
        (mirrored to LEFT for a RIGHT tyre).
    model:
        ``[MODEL]`` section entries (``PROPERTY_FILE_FORMAT``, ``TYRESIDE``, ...).
    notes:
        Conversions made: sign flips, units, mirroring, defaults used.
    source:
        File name.
    """

    coefficients: dict[str, float]
    unmodelled: dict[str, float]
    model: dict[str, str | float]
    notes: tuple[str, ...]
    source: str


# --- reading -------------------------------------------------------------------------


def read_tir(path: str | Path) -> TirData:
    """Read a Magic Formula ``.tir`` file.

    Raises
    ------
    InputError
        For any problem with the file, naming the file, the ``SECTION.KEY`` (or line)
        and the reason.
    """
    path = Path(path)
    source = path.name
    sections = _parse(_read_text(path), source)
    notes: list[str] = []

    factors = _unit_factors(sections.get("UNITS", {}), source, notes)
    model = {key: value for key, (value, _) in sections.get("MODEL", {}).items()}
    _check_format(model, source, notes)
    tyreside = _tyreside(model, source, notes)

    # Flatten the coefficient sections, remembering where each key came from.
    values: dict[str, float] = {}
    where: dict[str, str] = {}
    for section, entries in sections.items():
        if section in _TEXT_SECTIONS:
            continue
        for key, (value, _) in entries.items():
            field = f"{section}.{key}"
            if not isinstance(value, float):
                raise InputError(source, field, "must be a number", value)
            if key in where:
                raise InputError(source, field, f"duplicate key (also in [{where[key]}])", value)
            values[key] = value
            where[key] = section

    _convert_units(values, model, factors)

    def field(key: str) -> str:
        return f"{where.get(key, _DESCRIPTIONS[key][0])}.{key}"

    coefficients = _modelled(values, field, source, notes)
    unmodelled = {
        key: value
        for key, value in values.items()
        if key not in MODELLED
        and value != (1.0 if where[key] == "SCALING_COEFFICIENTS" else 0.0)
    }

    if tyreside == "RIGHT":
        flipped = sorted(k for k in _MIRRORED if k in unmodelled or k in coefficients)
        for key in flipped:
            target = coefficients if key in coefficients else unmodelled
            target[key] = -target[key]
        notes.append(
            "TYRESIDE = 'RIGHT': mirrored to a LEFT tyre"
            + (f" (sign flipped: {', '.join(flipped)})" if flipped else "")
        )

    return TirData(
        coefficients=coefficients,
        unmodelled=unmodelled,
        model=model,
        notes=tuple(notes),
        source=source,
    )


def _read_text(path: Path) -> str:
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise InputError(path.name, "", f"cannot read file: {exc.strerror or exc}") from None
    if b"\0" in raw:
        raise InputError(path.name, "", "not a text file")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        return raw.decode("latin-1")  # old property files often carry latin-1 comments


_Entries = dict[str, tuple["str | float", int]]


def _parse(text: str, source: str) -> dict[str, _Entries]:
    """Split ``text`` into ``{SECTION: {KEY: (value, line number)}}``."""
    sections: dict[str, _Entries] = {}
    current: str | None = None
    in_block = False  # inside a {table} or (sub-block): skip until the next section
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped[0] in "$!":
            continue
        if stripped.startswith("["):
            match = _SECTION.match(stripped)
            if not match or _strip_comment(stripped[match.end():]):
                raise InputError(source, f"line {number}", "malformed section header", stripped)
            current = match.group(1).upper().replace(" ", "_")
            sections.setdefault(current, {})
            in_block = False
            continue
        if in_block:
            continue
        if stripped[0] in "{(":
            in_block = True
            continue
        key, sep, rest = stripped.partition("=")
        key = key.strip()
        if not sep or not _KEY.fullmatch(key):
            raise InputError(source, f"line {number}", "malformed line, expected KEY = value",
                             stripped)
        key = key.upper()
        if current is None:
            raise InputError(source, f"line {number}", "entry before any [SECTION]", stripped)
        field = f"{current}.{key}"
        if key in sections[current]:
            raise InputError(source, field, f"duplicate key (first on line "
                             f"{sections[current][key][1]})")
        sections[current][key] = (_parse_value(rest, source, field), number)
    return sections


def _strip_comment(text: str) -> str:
    """Drop a trailing ``$`` or ``!`` comment from an unquoted value."""
    for marker in "$!":
        text = text.split(marker, 1)[0]
    return text.strip()


def _parse_value(text: str, source: str, field: str) -> str | float:
    """Parse one value: a quoted string, a finite number or a bare word."""
    text = text.strip()
    if text[:1] in ("'", '"'):
        end = text.find(text[0], 1)
        if end < 0:
            raise InputError(source, field, "unterminated quoted string", text)
        if _strip_comment(text[end + 1:]):
            raise InputError(source, field, "unexpected text after quoted string", text)
        return text[1:end]
    text = _strip_comment(text)
    if not text:
        raise InputError(source, field, "missing value")
    if _NUMBER.fullmatch(text):
        value = float(text.replace("d", "e").replace("D", "e"))
        if not math.isfinite(value):  # e.g. 1e999
            raise InputError(source, field, "must be finite", text)
        return value
    try:
        finite = math.isfinite(float(text))
    except ValueError:
        finite = True
    if not finite:  # nan, inf, infinity
        raise InputError(source, field, "must be finite", text)
    return text  # a bare word; rejected later where a number is expected


def _unit_factors(units: _Entries, source: str, notes: list[str]) -> dict[str, float]:
    """SI factor for each quantity named in ``[UNITS]`` (missing -> SI)."""
    factors = {quantity: 1.0 for quantity in _UNIT_FACTORS}
    if not units:
        notes.append("no [UNITS] section: SI units assumed")
    for key, (value, _) in units.items():
        field = f"UNITS.{key}"
        if key not in _UNIT_FACTORS:
            raise InputError(source, field, "unknown unit quantity (expected one of "
                             f"{', '.join(_UNIT_FACTORS)})", value)
        table = _UNIT_FACTORS[key]
        name = str(value).strip().upper()
        if name not in table:
            raise InputError(source, field, "unknown unit", value)
        factors[key] = table[name]
    if factors["ANGLE"] != 1.0:
        notes.append("ANGLE in degrees: Magic Formula coefficients are dimensionless "
                     "(slip angle in radians) and were not converted")
    converted = [f"{q}={units[q][0]!r}" for q in units if factors[q] != 1.0]
    if converted:
        notes.append(f"converted to SI from {', '.join(converted)} (FNOMIN in N, "
                     "UNLOADED_RADIUS in m)")
    return factors


def _convert_units(values: dict[str, float], model: dict[str, str | float],
                   factors: dict[str, float]) -> None:
    """Convert dimensional entries in ``values`` and ``model`` to SI in place."""
    for table in (values, model):
        for key, value in table.items():
            if key in _DIMENSIONS and isinstance(value, float):
                scale = 1.0
                for quantity, exponent in _DIMENSIONS[key].items():
                    scale *= factors[quantity] ** exponent
                table[key] = value * scale


def _check_format(model: dict[str, str | float], source: str, notes: list[str]) -> None:
    """Reject non-Magic-Formula files; note when only the MF 5.2 subset is used."""
    fmt = model.get("PROPERTY_FILE_FORMAT")
    if fmt is None:
        notes.append("no PROPERTY_FILE_FORMAT: read as Magic Formula 5.2")
    else:
        name = str(fmt).strip().upper()
        if name in _NON_MF_FORMATS:
            raise InputError(source, "MODEL.PROPERTY_FILE_FORMAT",
                             "not a Magic Formula 5.x/6.x property file", fmt)
        if name not in _MF5_FORMATS:
            notes.append(f"PROPERTY_FILE_FORMAT = {fmt!r}: only the Magic Formula 5.2 "
                         "subset is used")
    fittyp = model.get("FITTYP")
    if fittyp is not None:
        if not isinstance(fittyp, float):
            raise InputError(source, "MODEL.FITTYP", "must be a number", fittyp)
        if fittyp in _MF6_FITTYP:
            notes.append(f"FITTYP = {fittyp:g} (MF 6.x): only the Magic Formula 5.2 "
                         "subset is used")
        elif fittyp not in _MF5_FITTYP:
            notes.append(f"FITTYP = {fittyp:g} (unknown version): read as Magic Formula 5.2")


def _tyreside(model: dict[str, str | float], source: str, notes: list[str]) -> str:
    side = model.get("TYRESIDE")
    if side is None:
        notes.append("no TYRESIDE: LEFT assumed")
        return "LEFT"
    name = str(side).strip().upper()
    if name not in _TYRESIDES:
        raise InputError(source, "MODEL.TYRESIDE", "must be 'LEFT', 'RIGHT' or 'SYMMETRIC'",
                         side)
    if name == "SYMMETRIC":
        notes.append("TYRESIDE = 'SYMMETRIC': used as given (no mirroring)")
    return name


def _modelled(values: dict[str, float], field: Callable[[str], str], source: str,
              notes: list[str]) -> dict[str, float]:
    """Pick the modelled coefficients from ``values``, apply defaults and the sign convention."""
    for key in REQUIRED:
        if key not in values:
            raise InputError(source, field(key), "missing required coefficient")
    coefficients = {key: values[key] for key in REQUIRED}
    if "UNLOADED_RADIUS" in values:
        coefficients["UNLOADED_RADIUS"] = values["UNLOADED_RADIUS"]
    else:
        notes.append("no UNLOADED_RADIUS given")

    defaulted = [key for key in _ZERO_DEFAULT if key not in values]
    for key in _ZERO_DEFAULT:
        coefficients[key] = values.get(key, 0.0)
    if defaulted:
        notes.append(f"defaulted to 0: {', '.join(defaulted)}")
    defaulted = [key for key in _SCALING if key not in values]
    for key in _SCALING:
        coefficients[key] = values.get(key, 1.0)
    if defaulted:
        notes.append(f"scaling factors defaulted to 1: {', '.join(defaulted)}")

    for force, keys in _COMBINED.items():
        given = [key for key in keys if key in values]
        if not given or all(values[key] == 0.0 for key in given):
            notes.append(f"no combined-slip coefficients for {force} "
                         f"({', '.join(keys)}): friction ellipse used")
            continue
        for key in keys:
            if key not in values:
                raise InputError(source, field(key), "missing combined-slip coefficient "
                                 f"(give all of {', '.join(keys)} or none)")
            coefficients[key] = values[key]

    for key in _MAGNITUDES:
        if coefficients[key] < 0:
            coefficients[key] = -coefficients[key]
            notes.append(f"{key} < 0 (ISO sign convention): sign flipped to "
                         f"{coefficients[key]:g}")
    if coefficients["PKY2"] < 0:
        coefficients["PKY2"] = -coefficients["PKY2"]
        notes.append(f"PKY2 < 0: its magnitude {coefficients['PKY2']:g} is used")
    for key in _NONZERO:
        if coefficients[key] == 0:
            raise InputError(source, field(key), "must be non-zero", 0.0)
    for key in _POSITIVE:
        if key in coefficients and coefficients[key] <= 0:
            raise InputError(source, field(key), "must be positive", coefficients[key])
    return {key: coefficients[key] for key in _DESCRIPTIONS if key in coefficients}


# --- writing -------------------------------------------------------------------------


def write_tir(
    path: str | Path,
    coefficients: dict[str, float],
    *,
    header_comment: str = "",
    tyreside: str = "LEFT",
) -> None:
    """Write ``coefficients`` (ltplan convention) as a Magic Formula 5.2 ``.tir`` file.

    Missing optional coefficients are written with their defaults (0, scaling 1); a
    combined-slip set is written only when given.  For ``tyreside='RIGHT'`` the
    asymmetric coefficient ``RBY3`` is mirrored so that :func:`read_tir` gives back
    ``coefficients`` unchanged.

    Raises
    ------
    InputError
        For an unknown or invalid coefficient, or when the file cannot be written.
    """
    path = Path(path)
    source = path.name
    side = str(tyreside).strip().upper()
    if side not in _TYRESIDES:
        raise InputError(source, "MODEL.TYRESIDE", "must be 'LEFT', 'RIGHT' or 'SYMMETRIC'",
                         tyreside)
    values = _checked_for_writing(coefficients, source)
    if side == "RIGHT":
        for key in _MIRRORED & values.keys():
            values[key] = -values[key]

    lines = [f"$ {line}".rstrip() for line in header_comment.splitlines()]
    lines += [
        "$ Magic Formula 5.2 tyre property file written by ltplan.",
        "$ Sign convention: ltplan (positive slip gives positive force), so PKY1, PKX1,",
        "$ PDY1 and PDX1 are positive magnitudes; ISO W-axis tools expect PKY1 < 0.",
        "",
        "[MDI_HEADER]",
        _entry("FILE_TYPE", "'tir'"),
        _entry("FILE_VERSION", "3.0"),
        _entry("FILE_FORMAT", "'ASCII'"),
        "",
        "[UNITS]",
        _entry("LENGTH", "'meter'"),
        _entry("FORCE", "'newton'"),
        _entry("ANGLE", "'radians'"),
        _entry("MASS", "'kg'"),
        _entry("TIME", "'second'"),
        "",
        "[MODEL]",
        _entry("PROPERTY_FILE_FORMAT", "'MF_05'"),
        _entry("TYRESIDE", f"'{side}'", "Side the tyre data applies to"),
        _entry("USE_MODE", "4", "Combined slip"),
    ]
    order = list(_DESCRIPTIONS)
    for section in ("DIMENSION", "VERTICAL", "SCALING_COEFFICIENTS",
                    "LONGITUDINAL_COEFFICIENTS", "LATERAL_COEFFICIENTS"):
        lines += ["", f"[{section}]"]
        for key in order:
            if _DESCRIPTIONS[key][0] == section and key in values:
                lines.append(_entry(key, repr(values[key]), _DESCRIPTIONS[key][1]))
    try:
        path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    except OSError as exc:
        raise InputError(source, "", f"cannot write file: {exc.strerror or exc}") from None


def _checked_for_writing(coefficients: dict[str, float], source: str) -> dict[str, float]:
    """Validate ``coefficients`` for :func:`write_tir` and fill in the defaults."""
    values: dict[str, float] = {}
    for key, value in coefficients.items():
        name = str(key).upper()
        if name not in MODELLED:
            raise InputError(source, str(key), "not a coefficient ltplan models", value)
        field = f"{_DESCRIPTIONS[name][0]}.{name}"
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(source, field, "must be a number", value)
        if not math.isfinite(value):
            raise InputError(source, field, "must be finite", value)
        values[name] = float(value)
    for key in REQUIRED:
        if key not in values:
            raise InputError(source, f"{_DESCRIPTIONS[key][0]}.{key}",
                             "missing required coefficient")
    for key in _ZERO_DEFAULT:
        values.setdefault(key, 0.0)
    for key in _SCALING:
        values.setdefault(key, 1.0)
    for keys in _COMBINED.values():
        given = [key for key in keys if key in values]
        missing = [key for key in keys if key not in values]
        if given and missing:
            raise InputError(source, f"{_DESCRIPTIONS[missing[0]][0]}.{missing[0]}",
                             f"missing combined-slip coefficient (give all of "
                             f"{', '.join(keys)} or none)")
    for key in _MAGNITUDES + ("PKY2",):
        if values[key] <= 0:
            raise InputError(source, f"{_DESCRIPTIONS[key][0]}.{key}",
                             "must be positive (ltplan sign convention)", values[key])
    for key in _POSITIVE:
        if key in values and values[key] <= 0:
            raise InputError(source, f"{_DESCRIPTIONS[key][0]}.{key}", "must be positive",
                             values[key])
    return values


def _entry(key: str, value: str, comment: str = "") -> str:
    line = f"{key:<21}= {value}"
    return f"{line:<43} $ {comment}" if comment else line


# --- description ---------------------------------------------------------------------

_CATEGORIES: tuple[tuple[str, re.Pattern[str]], ...] = (
    ("scaling factors", re.compile(r"L[A-Z0-9]+")),
    ("camber terms", re.compile(r"PDX3|PDY3|PEY4|PEY5|PHY3|PKY[3-7]|PVY[34]|RBX3|RBY4|RVY3")),
    ("shift terms", re.compile(r"(PHX|PVX|PHY|PVY|RHX|RHY|RVY)\d+")),
    ("asymmetry and higher-order terms", re.compile(r"P[CDEK][XY]\d+|R[BCE][XY]\d+")),
    ("inflation-pressure terms", re.compile(r"PP[A-Z]*\d+")),
    ("turn-slip terms", re.compile(r"(PDXP|PDYP|PKYP|PECP|QDTP|QCRP|QBRP|QDRP)\d+")),
    ("aligning moment Mz", re.compile(r"(Q[A-Z]Z|SSZ)\d+")),
    ("overturning moment Mx", re.compile(r"QSX\d+|QPX\d+")),
    ("rolling resistance My", re.compile(r"QSY\d+|QPY\d+")),
    ("relaxation and transient terms", re.compile(r"(PTX|PTY|PCF[XY]|PCMX)\d+")),
)


def describe_unmodelled(data: TirData) -> str:
    """One paragraph listing what ltplan ignores in ``data``."""
    head = ("ltplan models Magic Formula 5.2 pure and combined slip forces with camber and "
            "shift terms taken as zero")
    if not data.unmodelled:
        return f"{head}; {data.source} has no further non-zero coefficients."
    groups: dict[str, list[str]] = {}
    for key, value in data.unmodelled.items():
        label = next((name for name, rule in _CATEGORIES if rule.fullmatch(key)),
                     "other tyre properties")
        groups.setdefault(label, []).append(f"{key} = {value:g}")
    parts = [f"{label} ({', '.join(items)})" for label, items in groups.items()]
    return (f"{head}, so it ignores {len(data.unmodelled)} non-zero "
            f"entr{'y' if len(data.unmodelled) == 1 else 'ies'} of {data.source}: "
            f"{'; '.join(parts)}.")
