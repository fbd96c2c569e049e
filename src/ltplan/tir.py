"""Read and write Magic Formula tyre property files (``.tir``).

The ``.tir`` format (ADAMS/MF-Tyre, PAC2002, CarSim, MATLAB VDBS) is INI-like text::

    $ comment line                     ! also a comment line
    [UNITS]
    LENGTH = 'meter'
    [LATERAL_COEFFICIENTS]
    PKY1   = -21.92                    $ Maximum value of stiffness Kfy/Fznom

Keys are case-insensitive (normalised to upper case); values are numbers or quoted
strings.  ``{...}`` table blocks and ``(...)`` sub-blocks are skipped up to the next
section, and so are rows of bare numbers (``[SHAPE]`` tables exported without a
``{radial width}`` header).  Real exports also carry keys with empty values (ignored,
with a note), text entries in vendor sections such as ``[GOODYEAR]`` (ignored, with a
note) and ``TYRESIDE = 'UNKNOWN'`` (read as LEFT, with a note).

What ltplan models
------------------
Magic Formula 5.2 forces at zero camber and nominal inflation pressure: pure slip
(lateral and longitudinal) with the horizontal and vertical shift terms
(``PHY1/2``, ``PVY1/2``, ``PHX1/2``, ``PVX1/2``), the curvature terms ``PEY1-3`` and
``PEX1-4``, combined slip (``RBX1/2``, ``RCX1``, ``REX1/2``, ``RHX1``; ``RBY1-3``,
``RCY1``, ``REY1/2``, ``RHY1/2``, kappa-induced side force ``RVY1/2/4/5/6``) and the
scaling factors ``LFZO``, ``LCX``, ``LMUX``, ``LEX``, ``LKX``, ``LHX``, ``LVX``,
``LCY``, ``LMUY``, ``LEY``, ``LKY``, ``LHY``, ``LVY``, ``LXAL``, ``LYKA``,
``LVYKA``.  Absent coefficients are 0 and absent scaling factors 1, as in MF-Tyre.
Every other non-zero coefficient is reported in :attr:`TirData.unmodelled` (see
:func:`describe_unmodelled`).  The equations are in :mod:`ltplan.tires`.

Sign convention
---------------
ltplan's tyre is a LEFT tyre whose positive slip angle ``alpha`` and slip ratio
``kappa`` give positive force, with positive stiffness and friction coefficients
(``PKY1``, ``PKY2``, ``PDY1``, ``PKX1``, ``PDX1`` > 0).  A file is converted as follows,
each step recorded in :attr:`TirData.notes`:

1. ``TYRESIDE = 'RIGHT'``: mirrored to a left tyre, ``F_y,L(a, k) = -F_y,R(-a, k)``:
   the alpha-odd terms ``PHY1/2``, ``PVY1/2``, ``PEY3``, ``RBY3``, ``RHX1``,
   ``RVY1/2`` (and the unmodelled Mz/Mx ones) change sign.
2. Lateral slip direction.  The sign of the file's cornering stiffness
   ``K_y ~ PKY1 sin(2 atan(Fz / (PKY2 Fz0)))``, i.e. of ``PKY1 PKY2``, says how its
   slip angle is counted.  ISO W-axis files have ``K_y < 0`` (a positive ISO slip angle
   gives a negative force); ltplan's ``alpha`` is minus the ISO angle, so
   ``F_y,ltplan(a, k) = F_y,file(-a, k)``: ``PKY1`` takes its magnitude and the
   horizontal shifts of alpha ``PHY1/2``, ``RBY3``, ``RHX1`` and the asymmetry
   ``PEY3`` change sign; the vertical shift ``PVY1/2`` keeps its sign (the force axis
   is the same).  ``PKY2 < 0`` is replaced by its magnitude.
3. Longitudinal slip direction: likewise from the sign of ``PKX1`` (ISO files have
   ``PKX1 > 0``, as ltplan).  If negative, ``F_x,ltplan(a, k) = F_x,file(a, -k)``:
   the stiffness polynomial ``PKX1, PKX2`` changes sign, the kappa shifts ``PHX1/2``,
   ``RHY1/2``, the asymmetry ``PEX4`` and ``RVY6`` change sign.
4. Friction polynomials.  ``D sin(C atan(B x ...))`` with ``B = K / (C D)`` is
   unchanged when ``D`` changes sign, so ``PDY1 < 0`` flips the whole polynomial
   ``PDY1, PDY2`` (a friction that falls with load keeps falling) together with
   ``RVY1/2`` (the kappa-induced side force is proportional to ``mu_y``); ``PDX1 < 0``
   flips ``PDX1, PDX2``.

Checks at load time
-------------------
The curvature factors must satisfy ``E <= 1`` (MF 5.2).  ``E_y``, ``E_x``, ``E_xa`` and
``E_yk`` are checked for both slip signs over the load range ``FZMIN..FZMAX`` of the file
(``[VERTICAL_FORCE_RANGE]``), or ``0..3 FNOMIN LFZO`` when absent.  Where ``E > 1`` the
evaluation clamps ``E`` to 1 (:mod:`ltplan.tires` always does), and :func:`read_tir`
warns (:class:`TyreFileWarning`) and adds a note.

Versions: ``PROPERTY_FILE_FORMAT`` ``'MF_05'``/``'PAC2002'`` and ``FITTYP`` 21 are MF 5.2;
``FITTYP`` 5 and 6 (MF-Tyre 5.0 / 5.1 fits) are read with the MF 5.2 equations and get a
note.  MF 6.x files (``FITTYP`` 61/62, formats ``'MF_61'``, ``'MF_62'``, ...) are read with
the MF 5.2 equations as well, which drops their 6.x terms (``PKY4``, pressure terms,
...): :func:`read_tir` warns loudly and says so in the notes.
"""

from __future__ import annotations

import math
import re
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from .errors import InputError

__all__ = [
    "TirData",
    "TyreFileWarning",
    "read_tir",
    "write_tir",
    "describe_unmodelled",
    "MODELLED",
    "REQUIRED",
]


class TyreFileWarning(UserWarning):
    """A tyre file was read with a change that alters its forces (E clamped, MF 6.x read as 5.2)."""


# --- the subset ltplan models ----------------------------------------------------------

_S, _X, _Y = "SCALING_COEFFICIENTS", "LONGITUDINAL_COEFFICIENTS", "LATERAL_COEFFICIENTS"

#: Modelled coefficient -> (section it is written to, description used in comments).
_DESCRIPTIONS: dict[str, tuple[str, str]] = {
    "UNLOADED_RADIUS": ("DIMENSION", "Free tyre radius [m]"),
    "FNOMIN": ("VERTICAL", "Nominal wheel load Fz0 [N]"),
    "LFZO": (_S, "Scale factor of nominal (rated) load"),
    "LCX": (_S, "Scale factor of Fx shape factor"),
    "LMUX": (_S, "Scale factor of Fx peak friction coefficient"),
    "LEX": (_S, "Scale factor of Fx curvature factor"),
    "LKX": (_S, "Scale factor of Fx slip stiffness"),
    "LHX": (_S, "Scale factor of Fx horizontal shift"),
    "LVX": (_S, "Scale factor of Fx vertical shift"),
    "LCY": (_S, "Scale factor of Fy shape factor"),
    "LMUY": (_S, "Scale factor of Fy peak friction coefficient"),
    "LEY": (_S, "Scale factor of Fy curvature factor"),
    "LKY": (_S, "Scale factor of Fy cornering stiffness"),
    "LHY": (_S, "Scale factor of Fy horizontal shift"),
    "LVY": (_S, "Scale factor of Fy vertical shift"),
    "LXAL": (_S, "Scale factor of alpha influence on Fx"),
    "LYKA": (_S, "Scale factor of kappa influence on Fy"),
    "LVYKA": (_S, "Scale factor of kappa induced Fy"),
    "PCX1": (_X, "Shape factor Cfx for longitudinal force"),
    "PDX1": (_X, "Longitudinal friction Mux at Fznom"),
    "PDX2": (_X, "Variation of friction Mux with load"),
    "PEX1": (_X, "Longitudinal curvature Efx at Fznom"),
    "PEX2": (_X, "Variation of curvature Efx with load"),
    "PEX3": (_X, "Variation of curvature Efx with load squared"),
    "PEX4": (_X, "Factor in curvature Efx while driving"),
    "PKX1": (_X, "Longitudinal slip stiffness Kfx/Fz at Fznom"),
    "PKX2": (_X, "Variation of slip stiffness Kfx/Fz with load"),
    "PKX3": (_X, "Exponent in slip stiffness Kfx/Fz with load"),
    "PHX1": (_X, "Horizontal shift Shx at Fznom"),
    "PHX2": (_X, "Variation of shift Shx with load"),
    "PVX1": (_X, "Vertical shift Svx/Fz at Fznom"),
    "PVX2": (_X, "Variation of shift Svx/Fz with load"),
    "RBX1": (_X, "Slope factor for combined slip Fx reduction"),
    "RBX2": (_X, "Variation of slope Fx reduction with kappa"),
    "RCX1": (_X, "Shape factor for combined slip Fx reduction"),
    "REX1": (_X, "Curvature factor of combined Fx"),
    "REX2": (_X, "Curvature factor of combined Fx with load"),
    "RHX1": (_X, "Shift factor for combined slip Fx reduction"),
    "PCY1": (_Y, "Shape factor Cfy for lateral force"),
    "PDY1": (_Y, "Lateral friction Muy at Fznom"),
    "PDY2": (_Y, "Variation of friction Muy with load"),
    "PEY1": (_Y, "Lateral curvature Efy at Fznom"),
    "PEY2": (_Y, "Variation of curvature Efy with load"),
    "PEY3": (_Y, "Zero order camber dependency of curvature Efy"),
    "PKY1": (_Y, "Maximum value of stiffness Kfy/Fznom"),
    "PKY2": (_Y, "Load at which Kfy reaches maximum value (/Fznom)"),
    "PHY1": (_Y, "Horizontal shift Shy at Fznom"),
    "PHY2": (_Y, "Variation of shift Shy with load"),
    "PVY1": (_Y, "Vertical shift in Svy/Fz at Fznom"),
    "PVY2": (_Y, "Variation of shift Svy/Fz with load"),
    "RBY1": (_Y, "Slope factor for combined Fy reduction"),
    "RBY2": (_Y, "Variation of slope Fy reduction with alpha"),
    "RBY3": (_Y, "Shift term for alpha in slope Fy reduction"),
    "RCY1": (_Y, "Shape factor for combined Fy reduction"),
    "REY1": (_Y, "Curvature factor of combined Fy"),
    "REY2": (_Y, "Curvature factor of combined Fy with load"),
    "RHY1": (_Y, "Shift factor for combined Fy reduction"),
    "RHY2": (_Y, "Shift factor for combined Fy reduction with load"),
    "RVY1": (_Y, "Kappa induced side force Svyk/Muy*Fz at Fznom"),
    "RVY2": (_Y, "Variation of Svyk/Muy*Fz with load"),
    "RVY4": (_Y, "Variation of Svyk/Muy*Fz with alpha"),
    "RVY5": (_Y, "Variation of Svyk/Muy*Fz with kappa"),
    "RVY6": (_Y, "Variation of Svyk/Muy*Fz with atan(kappa)"),
}

#: Every coefficient ltplan models.
MODELLED: frozenset[str] = frozenset(_DESCRIPTIONS)
#: Coefficients a file must give.
REQUIRED: tuple[str, ...] = ("FNOMIN", "PCY1", "PDY1", "PKY1", "PKY2", "PCX1", "PDX1", "PKX1")
#: Pure-slip load terms: absent -> 0, with a note (a file without them is unusual).
_ZERO_DEFAULT = ("PDY2", "PEY1", "PEY2", "PDX2", "PEX1", "PEX2", "PKX2", "PKX3")
#: Shift, asymmetry and higher-order terms: absent -> 0 silently (MF-Tyre default).
_ZERO_OPTIONAL = ("PEX3", "PEX4", "PHX1", "PHX2", "PVX1", "PVX2",
                  "PEY3", "PHY1", "PHY2", "PVY1", "PVY2")
_SCALING = tuple(k for k, (section, _) in _DESCRIPTIONS.items() if section == _S)
#: Combined-slip sets: the core given completely or not at all (absent -> friction
#: ellipse); the refinements default to 0 when the core is given.
_COMBINED = {"Fx": ("RBX1", "RBX2", "RCX1"), "Fy": ("RBY1", "RBY2", "RBY3", "RCY1")}
_COMBINED_OPTIONAL = {"Fx": ("REX1", "REX2", "RHX1"),
                      "Fy": ("REY1", "REY2", "RHY1", "RHY2", "RVY1", "RVY2", "RVY4", "RVY5",
                             "RVY6")}
_NONZERO = ("PKY1", "PDY1", "PDX1", "PKX1", "PKY2")
_POSITIVE = ("FNOMIN", "UNLOADED_RADIUS", "PCY1", "PCX1", "LFZO")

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
# Step 2: F_y,ltplan(a, k) = F_y,file(-a, k) -- the alpha-odd terms of the modelled forces.
_ALPHA_ODD = ("PHY1", "PHY2", "PEY3", "RBY3", "RHX1")
# Step 3: F_x,ltplan(a, k) = F_x,file(a, -k) -- the kappa-odd terms of the modelled forces.
_KAPPA_ODD = ("PHX1", "PHX2", "PEX4", "RHY1", "RHY2", "RVY6")

#: Default load range for the E <= 1 check, in units of FNOMIN LFZO.
E_CHECK_LOAD_FACTOR = 3.0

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
_MF6_FORMATS = frozenset({"MF_61", "MF_62", "MF61", "MF62", "MF_6", "MF6", "MF_60", "MF_612",
                          "MF_621", "MF_622"})
_NON_MF_FORMATS = frozenset({"PAC89", "PAC94", "FIALA", "UA", "FTIRE", "5.2.1"})
_FITTYP_NOTES = {5: "MF-Tyre 5.0", 6: "MF-Tyre 5.1"}
_MF52_FITTYP = 21
_MF6_FITTYP = frozenset({60, 61, 62})
_TYRESIDES = ("LEFT", "RIGHT", "SYMMETRIC")

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eEdD][+-]?\d+)?")
_TABLE_ROW = re.compile(rf"{_NUMBER.pattern}(?:[\s,;]+{_NUMBER.pattern})*")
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
        Non-zero coefficients ltplan ignores, and unmodelled scaling factors != 1, as in
        the file (mirrored to LEFT for a RIGHT tyre; the ISO slip-direction conversion is
        applied to modelled coefficients only).
    model:
        ``[MODEL]`` section entries (``PROPERTY_FILE_FORMAT``, ``TYRESIDE``, ...).
    notes:
        Conversions made: sign flips, units, mirroring, defaults used, entries ignored,
        curvature clamps, version caveats.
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

    Warns with :class:`TyreFileWarning` when the forces differ from what the file
    describes (``E > 1`` clamped within the load range; MF 6.x read as MF 5.2).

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
    loud: list[str] = []

    factors = _unit_factors(sections.get("UNITS", {}), source, notes)
    model = {key: value for key, (value, _) in sections.get("MODEL", {}).items()
             if value is not None}
    _check_format(model, source, notes, loud)
    tyreside = _tyreside(model, source, notes)

    # Flatten the coefficient sections, remembering where each key came from.
    values: dict[str, float] = {}
    where: dict[str, str] = {}
    empty: list[str] = []
    text: list[str] = []
    for section, entries in sections.items():
        if section in _TEXT_SECTIONS:
            continue
        for key, (value, _) in entries.items():
            field = f"{section}.{key}"
            if value is None:
                empty.append(field)
                continue
            if not isinstance(value, float):
                if key in MODELLED or section.endswith("_COEFFICIENTS"):
                    raise InputError(source, field, "must be a number", value)
                text.append(field)
                continue
            if key in where:
                raise InputError(source, field, f"duplicate key (also in [{where[key]}])", value)
            values[key] = value
            where[key] = section
    if empty:
        notes.append(f"entries with empty values ignored: {_listing(empty)}")
    if text:
        notes.append(f"text entries outside the coefficient sections ignored: {_listing(text)}")

    _convert_units(values, model, factors)

    if tyreside == "RIGHT":
        flipped = sorted(k for k in _MIRRORED if k in values)
        for key in flipped:
            values[key] = -values[key]
        notes.append(
            "TYRESIDE = 'RIGHT': mirrored to a LEFT tyre"
            + (f" (sign flipped: {', '.join(flipped)})" if flipped else "")
        )

    def field(key: str) -> str:
        return f"{where.get(key, _DESCRIPTIONS.get(key, ('VERTICAL',))[0])}.{key}"

    coefficients = _modelled(values, model, field, source, notes)
    _check_curvature(coefficients, values, notes, loud)
    unmodelled = {
        key: value
        for key, value in values.items()
        if key not in MODELLED
        and value != (1.0 if where[key] == "SCALING_COEFFICIENTS" else 0.0)
    }
    # Combined-slip refinements of a set that is absent (friction ellipse) are not used.
    for force, keys in _COMBINED_OPTIONAL.items():
        if _COMBINED[force][0] not in coefficients:
            unmodelled.update({k: values[k] for k in keys if values.get(k, 0.0) != 0.0})

    for message in loud:
        warnings.warn(f"{source}: {message}", TyreFileWarning, stacklevel=2)
    return TirData(
        coefficients=coefficients,
        unmodelled=unmodelled,
        model=model,
        notes=tuple(notes),
        source=source,
    )


def _listing(items: list[str], limit: int = 6) -> str:
    shown = ", ".join(items[:limit])
    return shown + (f" and {len(items) - limit} more" if len(items) > limit else "")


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


_Entries = dict[str, tuple["str | float | None", int]]


def _parse(text: str, source: str) -> dict[str, _Entries]:
    """Split ``text`` into ``{SECTION: {KEY: (value, line number)}}`` (value None: empty)."""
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
        if current is not None and _TABLE_ROW.fullmatch(_strip_comment(stripped)):
            continue  # a table row without a {header} line, e.g. [SHAPE] in MF-Tool exports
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


def _parse_value(text: str, source: str, field: str) -> str | float | None:
    """Parse one value: a quoted string, a finite number, a bare word or None (empty)."""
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
        return None  # MF-Tool exports write "KEY =" for coefficients they do not fit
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


def _check_format(model: dict[str, str | float], source: str, notes: list[str],
                  loud: list[str]) -> None:
    """Reject non-Magic-Formula files; note or warn when the file is not MF 5.2."""
    mf6 = "read with the Magic Formula 5.2 equations: its MF 6.x terms (PKY4, PKY5, " \
          "pressure terms PPX*/PPY*, ...) are not used and its forces differ from an MF 6.x " \
          "evaluation"
    fmt = model.get("PROPERTY_FILE_FORMAT")
    if fmt is None:
        notes.append("no PROPERTY_FILE_FORMAT: read as Magic Formula 5.2")
    else:
        name = str(fmt).strip().upper()
        if name in _NON_MF_FORMATS:
            raise InputError(source, "MODEL.PROPERTY_FILE_FORMAT",
                             "not a Magic Formula 5.x/6.x property file", fmt)
        if name in _MF6_FORMATS:
            loud.append(f"PROPERTY_FILE_FORMAT = {fmt!r} (MF 6.x) {mf6}")
            notes.append(loud[-1])
        elif name not in _MF5_FORMATS:
            notes.append(f"PROPERTY_FILE_FORMAT = {fmt!r}: read as Magic Formula 5.2")
    fittyp = model.get("FITTYP")
    if fittyp is not None:
        if not isinstance(fittyp, float):
            raise InputError(source, "MODEL.FITTYP", "must be a number", fittyp)
        if fittyp in _MF6_FITTYP:
            if not any("MF 6.x" in note for note in notes):
                loud.append(f"FITTYP = {fittyp:g} (MF 6.x) {mf6}")
                notes.append(loud[-1])
        elif fittyp in _FITTYP_NOTES:
            notes.append(f"FITTYP = {fittyp:g} ({_FITTYP_NOTES[fittyp]} fit): evaluated with "
                         "the Magic Formula 5.2 force equations")
        elif fittyp != _MF52_FITTYP:
            notes.append(f"FITTYP = {fittyp:g} (unknown version): read as Magic Formula 5.2")


def _tyreside(model: dict[str, str | float], source: str, notes: list[str]) -> str:
    side = model.get("TYRESIDE")
    if side is None:
        notes.append("no TYRESIDE: LEFT assumed")
        return "LEFT"
    name = str(side).strip().upper()
    if name == "UNKNOWN":
        notes.append("TYRESIDE = 'UNKNOWN': read as a LEFT tyre")
        return "LEFT"
    if name not in _TYRESIDES:
        raise InputError(source, "MODEL.TYRESIDE",
                         "must be 'LEFT', 'RIGHT', 'SYMMETRIC' or 'UNKNOWN'", side)
    if name == "SYMMETRIC":
        notes.append("TYRESIDE = 'SYMMETRIC': used as given (no mirroring)")
    return name


def _modelled(values: dict[str, float], model: dict[str, str | float],
              field: Callable[[str], str], source: str, notes: list[str]) -> dict[str, float]:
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
    for key in _ZERO_DEFAULT + _ZERO_OPTIONAL:
        coefficients[key] = values.get(key, 0.0)
    if defaulted:
        notes.append(f"defaulted to 0: {', '.join(defaulted)}")
    for key in _SCALING:
        coefficients[key] = values.get(key, 1.0)
    if not any(key in values for key in _SCALING):
        notes.append("no scaling factors given: all 1")

    ellipse = str(model.get("FE_METHOD", "NO")).strip().upper() in ("YES", "1", "TRUE")
    if ellipse:
        notes.append("FE_METHOD = 'YES': friction ellipse used for combined slip")
    for force, keys in _COMBINED.items():
        given = [key for key in keys if key in values]
        if ellipse or not given or all(values[key] == 0.0 for key in given):
            if not ellipse:
                notes.append(f"no combined-slip coefficients for {force} "
                             f"({', '.join(keys)}): friction ellipse used")
            continue
        for key in keys:
            if key not in values:
                raise InputError(source, field(key), "missing combined-slip coefficient "
                                 f"(give all of {', '.join(keys)} or none)")
            coefficients[key] = values[key]
        for key in _COMBINED_OPTIONAL[force]:
            coefficients[key] = values.get(key, 0.0)

    for key in _NONZERO:
        if coefficients[key] == 0:
            raise InputError(source, field(key), "must be non-zero", 0.0)
    _to_ltplan_signs(coefficients, notes)
    for key in _POSITIVE:
        if key in coefficients and coefficients[key] <= 0:
            raise InputError(source, field(key), "must be positive", coefficients[key])
    return {key: coefficients[key] for key in _DESCRIPTIONS if key in coefficients}


def _negate(coefficients: dict[str, float], keys: tuple[str, ...]) -> list[str]:
    """Negate the non-zero ``keys`` present in ``coefficients``; return their names."""
    done = []
    for key in keys:
        if coefficients.get(key, 0.0) != 0.0:
            coefficients[key] = -coefficients[key]
            done.append(key)
    return done


def _to_ltplan_signs(c: dict[str, float], notes: list[str]) -> None:
    """Steps 2-4 of the module docstring, in place."""
    if c["PKY1"] * c["PKY2"] < 0:
        odd = _negate(c, _ALPHA_ODD)
        notes.append(f"lateral slip stiffness PKY1 PKY2 < 0 (ISO W-axis): slip angle "
                     f"direction converted, PKY1 -> {abs(c['PKY1']):g}"
                     + (f", sign flipped: {', '.join(odd)}" if odd else ""))
    c["PKY1"] = abs(c["PKY1"])
    if c["PKY2"] < 0:
        c["PKY2"] = -c["PKY2"]
        notes.append(f"PKY2 < 0: its magnitude {c['PKY2']:g} is used")
    if c["PKX1"] < 0:
        odd = _negate(c, ("PKX1", "PKX2") + _KAPPA_ODD)
        notes.append("longitudinal slip stiffness PKX1 < 0: slip ratio direction converted, "
                     f"sign flipped: {', '.join(odd)}")
    if c["PDY1"] < 0:
        flipped = _negate(c, ("PDY1", "PDY2", "RVY1", "RVY2"))
        notes.append(f"PDY1 < 0: lateral friction polynomial negated ({', '.join(flipped)})")
    if c["PDX1"] < 0:
        flipped = _negate(c, ("PDX1", "PDX2"))
        notes.append(f"PDX1 < 0: longitudinal friction polynomial negated "
                     f"({', '.join(flipped)})")


def _curvatures(c: dict[str, float]) -> dict[str, Callable[[float, float], float]]:
    """The curvature factors E(dfz, sign of slip) of the modelled forces (before clamping)."""
    out = {
        "E_y": lambda d, s: (c["PEY1"] + c["PEY2"] * d) * (1 - c["PEY3"] * s) * c["LEY"],
        "E_x": lambda d, s: ((c["PEX1"] + c["PEX2"] * d + c["PEX3"] * d * d)
                             * (1 - c["PEX4"] * s) * c["LEX"]),
    }
    if "REX1" in c:
        out["E_xa"] = lambda d, s: c["REX1"] + c["REX2"] * d
    if "REY1" in c:
        out["E_yk"] = lambda d, s: c["REY1"] + c["REY2"] * d
    return out


def _check_curvature(c: dict[str, float], values: dict[str, float], notes: list[str],
                     loud: list[str]) -> None:
    """Check E <= 1 over the load range; the evaluation clamps E at 1 (warn where it does)."""
    fz0 = c["FNOMIN"] * c["LFZO"]
    lo = values.get("FZMIN", 0.0)
    hi = values.get("FZMAX", E_CHECK_LOAD_FACTOR * fz0)
    what = ("FZMIN..FZMAX" if "FZMAX" in values
            else f"0..{E_CHECK_LOAD_FACTOR:g} FNOMIN LFZO (no FZMAX given)")
    # E is at most quadratic in dfz: its maximum lies at an end or at the vertex.
    dfz = [(lo - fz0) / fz0, (hi - fz0) / fz0]
    if c["PEX3"] != 0.0:
        vertex = -c["PEX2"] / (2 * c["PEX3"])
        if dfz[0] < vertex < dfz[1]:
            dfz.append(vertex)
    for name, e in _curvatures(c).items():
        worst, at = max((e(d, s), d) for d in dfz for s in (-1.0, 0.0, 1.0))
        if worst > 1.0:
            loud.append(f"curvature {name} reaches {worst:.4g} > 1 at Fz = "
                        f"{(1 + at) * fz0:.0f} N (load range {what}); ltplan clamps it to 1 "
                        "where it exceeds 1")
            notes.append(loud[-1])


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
    combined-slip set is written only when its core (``RBX1, RBX2, RCX1`` or
    ``RBY1, RBY2, RBY3, RCY1``) is given.  For ``tyreside='RIGHT'`` the
    alpha-odd coefficients (``PHY1``, ``PVY1``, ``RBY3``, ...) are mirrored so that :func:`read_tir` gives back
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
    for key in _ZERO_DEFAULT + _ZERO_OPTIONAL:
        values.setdefault(key, 0.0)
    for key in _SCALING:
        values.setdefault(key, 1.0)
    for force, keys in _COMBINED.items():
        given = [key for key in keys if key in values]
        missing = [key for key in keys if key not in values]
        if given and missing:
            raise InputError(source, f"{_DESCRIPTIONS[missing[0]][0]}.{missing[0]}",
                             f"missing combined-slip coefficient (give all of "
                             f"{', '.join(keys)} or none)")
        refinements = [key for key in _COMBINED_OPTIONAL[force] if key in values]
        if refinements and not given:
            raise InputError(source, f"{_DESCRIPTIONS[refinements[0]][0]}.{refinements[0]}",
                             f"combined-slip refinement without its core ({', '.join(keys)})")
        if given:
            for key in _COMBINED_OPTIONAL[force]:
                values.setdefault(key, 0.0)
    for key in ("PKY1", "PDY1", "PDX1", "PKX1", "PKY2"):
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

# First match wins: camber before scaling (LGAX is a camber scaling), MF 6.x before the
# generic coefficient patterns.
_CATEGORIES: tuple[tuple[str, re.Pattern[str]], ...] = (
    ("camber terms", re.compile(r"PDX3|PDY3|PEY4|PEY5|PHY3|PKY3|PKY[5-7]|PVY[34]|RBX3|RBY4|"
                                r"RVY3|LGAX|LGAY|LGAZ|LKYC|LKZC|LKG")),
    ("inflation-pressure terms", re.compile(r"PP[A-Z]*\d+|QP[A-Z]*\d+|LIP")),
    ("MF 6.x terms", re.compile(r"PKY4|LMUV")),
    ("turn-slip terms", re.compile(r"(PDXP|PDYP|PKYP|PECP|QDTP|QCRP|QBRP|QDRP|PHYP)\d+")),
    ("scaling factors", re.compile(r"L[A-Z0-9]+")),
    ("shift terms", re.compile(r"(PHX|PVX|PHY|PVY|RHX|RHY|RVY)\d+")),
    ("higher-order terms", re.compile(r"P[CDEK][XY]\d+|R[BCE][XY]\d+")),
    ("aligning moment Mz", re.compile(r"(Q[A-Z]Z|SSZ)\d+")),
    ("overturning moment Mx", re.compile(r"QSX\d+")),
    ("rolling resistance My", re.compile(r"QSY\d+")),
    ("relaxation and transient terms", re.compile(r"(PTX|PTY|PCF[XY]|PCMX)\d+")),
    ("dimensions, validity ranges and vertical properties",
     re.compile(r"WIDTH|ASPECT_RATIO|RIM_\w+|BOTTOM\w*|VERTICAL_\w+|[BDF]REFF|DYNAMIC_\w+|"
                r"(KPU|ALP|CAM|FZ|PRES|VX)M(IN|AX)|MASS|IXX|IYY|MBELT|Q_\w+")),
)

#: What :func:`describe_unmodelled` says ltplan models.
MODEL_SUMMARY = ("ltplan models Magic Formula 5.2 pure- and combined-slip forces with their "
                 "shift terms and scaling factors (LMUX, LMUY, LKX, LKY, ... applied), at zero "
                 "camber and nominal inflation pressure")


def describe_unmodelled(data: TirData) -> str:
    """One paragraph listing what ltplan ignores in ``data``, grouped by kind."""
    if not data.unmodelled:
        return f"{MODEL_SUMMARY}; {data.source} has no further non-zero coefficients."
    groups: dict[str, list[str]] = {}
    for key, value in data.unmodelled.items():
        label = next((name for name, rule in _CATEGORIES if rule.fullmatch(key)),
                     "other tyre properties")
        groups.setdefault(label, []).append(f"{key} = {value:g}")
    parts = [f"{label} ({', '.join(items)})" for label, items in groups.items()]
    return (f"{MODEL_SUMMARY}, so it ignores {len(data.unmodelled)} non-zero "
            f"entr{'y' if len(data.unmodelled) == 1 else 'ies'} of {data.source}: "
            f"{'; '.join(parts)}.")
