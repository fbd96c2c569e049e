"""Tests for ltplan.tir: reading and writing Magic Formula tyre property files."""

from __future__ import annotations

from pathlib import Path

import pytest

from ltplan import tir
from ltplan.errors import InputError
from ltplan.tir import MODELLED, TirData, TyreFileWarning, describe_unmodelled, read_tir, write_tir

SHIPPED = Path(tir.__file__).parent / "data" / "tyres" / "passenger_car.tir"
REAL = Path(__file__).parent / "data" / "tyres"  # third-party files, see README.md there

PASSENGER_CAR = {
    "UNLOADED_RADIUS": 0.39,
    "FNOMIN": 4500.0,
    "LFZO": 1.0, "LMUX": 1.0, "LMUY": 1.0, "LKX": 1.0, "LKY": 1.0,
    "PCX1": 1.6411, "PDX1": 1.1739, "PDX2": 0.0, "PEX1": 0.46403, "PEX2": 0.0,
    "PKX1": 22.303, "PKX2": 0.0, "PKX3": 0.0,
    "RBX1": 13.276, "RBX2": -13.778, "RCX1": 1.2568,
    "PCY1": 1.3, "PDY1": 0.9, "PDY2": -0.182, "PEY1": -1.0, "PEY2": 0.0,
    "PKY1": 15.0, "PKY2": 2.0,
    "RBY1": 7.1433, "RBY2": 9.1916, "RBY3": -0.0279, "RCY1": 1.0719,
}
#: Coefficients ltplan models that passenger_car.tir leaves out: scaling factors 1, others 0
#: (the combined-slip refinements default only because both combined-slip sets are given).
DEFAULTS = {key: (1.0 if key.startswith("L") else 0.0) for key in MODELLED
            if key not in PASSENGER_CAR}

ADAMS = """\
[MDI_HEADER]
FILE_TYPE                ='tir'
FILE_VERSION             =3.0
FILE_FORMAT              ='ASCII'
(COMMENTS)
{comment_string}
'Tyre sample from a test rig'
$--------------------------------------------------------------------units
[UNITS]
LENGTH                   ='mm'
FORCE                    ='newton'
ANGLE                    ='radians'
MASS                     ='kg'
TIME                     ='second'
$--------------------------------------------------------------------model
[MODEL]
PROPERTY_FILE_FORMAT     ='MF_05'
FITTYP                   = 6                 $Magic Formula Version number
TYRESIDE                 ='__SIDE__'
LONGVL                   = 16700             $Nominal speed (mm/s)
! an exclamation-mark comment
[DIMENSION]
UNLOADED_RADIUS          = 313               $Free tyre radius
WIDTH                    = 205
[SHAPE]
{radial width}
 1.0    0.0
 1.0    0.4
 0.9    0.9
[VERTICAL]
fnomin                   = 4.0e+03           $Nominal wheel load
[SCALING_COEFFICIENTS]
LFZO                     = 1
LMUY                     = 1
LMX                      = 0.8               $Scale factor of overturning couple
[LONGITUDINAL_COEFFICIENTS]
PCX1                     = 1.6411
PDX1                     = 1.1739
PDX2                     = -0.16395
PKX1                     = 22.303
PKX2                     = 0
[OVERTURNING_COEFFICIENTS]
QSX1                     = 0.01
[LATERAL_COEFFICIENTS]
PCY1                     = 1.3507
PDY1                     = 1.0489
PEY1                     = -0.0074722
PEY3                     = 0.1
PKY1                     = -21.9             $Maximum value of stiffness Kfy/Fznom
PKY2                     = 2.0
PHY1                     = 0.003
PHY2                     = 0
"""


def _write(tmp_path: Path, text: str, name: str = "sample.tir") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _text(side: str = "LEFT") -> str:
    return ADAMS.replace("__SIDE__", side)


def _adams(tmp_path: Path, side: str = "LEFT") -> TirData:
    return read_tir(_write(tmp_path, _text(side)))


# --- shipped preset ------------------------------------------------------------------


def test_shipped_passenger_car_values():
    data = read_tir(SHIPPED)
    assert data.coefficients == {**DEFAULTS, **PASSENGER_CAR}
    assert {"PHY1", "PVY1", "PEX3", "RHX1", "RVY1", "LCX", "LVYKA"} <= DEFAULTS.keys()
    assert data.unmodelled == {}
    assert data.source == "passenger_car.tir"
    assert data.model == {"PROPERTY_FILE_FORMAT": "MF_05", "TYRESIDE": "LEFT", "USE_MODE": 4.0}
    assert data.notes == ()


def test_shipped_file_cites_its_sources():
    text = SHIPPED.read_text()
    for citation in ("Ahmed & Shim", "0.9 - 0.182 dfz", "CommonRoad", "Tab. 7", "BSD-3-Clause"):
        assert citation in text


# --- round trip ----------------------------------------------------------------------


def test_round_trip(tmp_path):
    original = read_tir(SHIPPED)
    out = tmp_path / "copy.tir"
    write_tir(out, original.coefficients, header_comment="copied\nby the test")
    back = read_tir(out)
    assert back.coefficients == original.coefficients
    assert back.unmodelled == original.unmodelled == {}
    assert back.model["PROPERTY_FILE_FORMAT"] == "MF_05"
    assert back.model["USE_MODE"] == 4.0
    text = out.read_text()
    assert text.startswith("$ copied\n$ by the test\n")
    assert "positive magnitudes" in text
    assert "PKY1                 = 15.0" in text


def test_round_trip_right_tyre_mirrors_rby3(tmp_path):
    out = tmp_path / "right.tir"
    write_tir(out, PASSENGER_CAR, tyreside="right")
    assert "RBY3                 = 0.0279" in out.read_text()
    back = read_tir(out)
    assert back.coefficients == {**DEFAULTS, **PASSENGER_CAR}
    assert back.model["TYRESIDE"] == "RIGHT"


def test_write_fills_defaults_and_omits_absent_combined_slip(tmp_path):
    minimal = {"FNOMIN": 3000, "PCY1": 1.3, "PDY1": 1.0, "PKY1": 12.0, "PKY2": 1.5,
               "PCX1": 1.6, "PDX1": 1.1, "PKX1": 20.0}
    out = tmp_path / "minimal.tir"
    write_tir(out, minimal)
    back = read_tir(out)
    assert back.coefficients["PEY1"] == 0.0
    assert back.coefficients["LMUY"] == 1.0
    assert "RBX1" not in back.coefficients and "RBY1" not in back.coefficients
    assert any("friction ellipse" in note for note in back.notes)


def test_write_rejects_iso_signs_and_unknown_keys(tmp_path):
    with pytest.raises(InputError, match=r"bad\.tir: LATERAL_COEFFICIENTS\.PKY1 = -15: "
                                         r"must be positive"):
        write_tir(tmp_path / "bad.tir", {**PASSENGER_CAR, "PKY1": -15.0})
    with pytest.raises(InputError, match=r"bad\.tir: QSX1 = 0\.1: not a coefficient"):
        write_tir(tmp_path / "bad.tir", {**PASSENGER_CAR, "QSX1": 0.1})
    with pytest.raises(InputError, match=r"RBY3: missing combined-slip coefficient"):
        write_tir(tmp_path / "bad.tir", {k: v for k, v in PASSENGER_CAR.items() if k != "RBY3"})
    assert not (tmp_path / "bad.tir").exists()


# --- ADAMS-style file ----------------------------------------------------------------


def test_adams_file_conversions(tmp_path):
    data = _adams(tmp_path)
    c = data.coefficients
    assert c["UNLOADED_RADIUS"] == pytest.approx(0.313)
    assert c["FNOMIN"] == 4000.0
    assert c["PKY1"] == 21.9
    assert c["PDX2"] == -0.16395
    assert c["PEX1"] == 0.0 and c["PKX3"] == 0.0  # defaults
    assert c["LMUX"] == 1.0
    assert "RBX1" not in c and "RBY1" not in c
    # PKY1 < 0 (ISO): ltplan's alpha is minus the file's, so the alpha shift and asymmetry flip
    assert c["PHY1"] == -0.003
    assert c["PEY3"] == -0.1
    assert c["PHY2"] == 0.0
    assert "PHY1" not in data.unmodelled and "PEY3" not in data.unmodelled
    assert data.unmodelled["QSX1"] == 0.01
    assert data.unmodelled["LMX"] == 0.8
    assert data.unmodelled["WIDTH"] == pytest.approx(0.205)  # mm -> m
    assert "PHY2" not in data.unmodelled and "LFZO" not in data.unmodelled
    assert data.model["FITTYP"] == 6.0
    assert data.model["LONGVL"] == pytest.approx(16.7)
    assert data.source == "sample.tir"
    assert any("PKY1" in note and "flipped" in note for note in data.notes)
    assert any("LENGTH='mm'" in note for note in data.notes)
    assert any("friction ellipse" in note and "Fx" in note for note in data.notes)


def test_adams_right_tyre_is_mirrored(tmp_path):
    data = _adams(tmp_path, side="RIGHT")
    # mirrored (RIGHT -> LEFT) and then converted from ISO: the two flips cancel
    assert data.coefficients["PHY1"] == 0.003
    assert data.coefficients["PEY3"] == 0.1
    assert data.unmodelled["QSX1"] == -0.01
    assert data.unmodelled["LMX"] == 0.8
    assert data.coefficients["PKY1"] == 21.9  # symmetric terms unchanged
    assert any("RIGHT" in note and "PHY1" in note for note in data.notes)


def test_describe_unmodelled(tmp_path):
    text = describe_unmodelled(_adams(tmp_path))
    assert "sample.tir" in text
    assert "QSX1 = 0.01" in text and "LMX = 0.8" in text
    assert "PHY1" not in text.split(":", 1)[1]  # modelled now
    assert "overturning moment Mx" in text and "scaling factors (LMX = 0.8)" in text
    assert "\n" not in text
    assert "no further non-zero coefficients" in describe_unmodelled(read_tir(SHIPPED))


def test_mf61_format_and_kilonewton(tmp_path):
    text = (SHIPPED.read_text()
            .replace("'MF_05'", "'MF_61'")
            .replace("'newton'", "'kN'")
            .replace("FNOMIN               = 4500 ", "FNOMIN               = 4.5  "))
    with pytest.warns(TyreFileWarning, match=r"sample\.tir: PROPERTY_FILE_FORMAT = 'MF_61'"):
        data = read_tir(_write(tmp_path, text))
    assert data.coefficients["FNOMIN"] == 4500.0
    assert any("MF_61" in note and "MF 5.2" in note.replace("Magic Formula", "MF")
               for note in data.notes)


# --- errors --------------------------------------------------------------------------


def test_missing_required_coefficient(tmp_path):
    text = "\n".join(l for l in _text().splitlines()
                     if not l.startswith("PKY1"))
    with pytest.raises(InputError, match=r"sample\.tir: LATERAL_COEFFICIENTS\.PKY1: "
                                         r"missing required coefficient"):
        read_tir(_write(tmp_path, text))


def test_non_number_value(tmp_path):
    text = _text().replace("PDX1                     = 1.1739",
                                             "PDX1                     = abc")
    with pytest.raises(InputError, match=r"sample\.tir: LONGITUDINAL_COEFFICIENTS\.PDX1 = "
                                         r"'abc': must be a number"):
        read_tir(_write(tmp_path, text))


@pytest.mark.parametrize("value", ["nan", "inf", "1e999"])
def test_non_finite_value(tmp_path, value):
    text = _text().replace("= 2.0", f"= {value}")
    with pytest.raises(InputError, match=r"LATERAL_COEFFICIENTS\.PKY2 = .*must be finite"):
        read_tir(_write(tmp_path, text))


def test_malformed_line_names_line_number(tmp_path):
    text = _text().replace("PHY1                     = 0.003", "PHY1 0.003")
    line = text.splitlines().index("PHY1 0.003") + 1
    with pytest.raises(InputError, match=rf"sample\.tir: line {line} = 'PHY1 0\.003': "
                                         r"malformed line"):
        read_tir(_write(tmp_path, text))


def test_unknown_unit(tmp_path):
    text = _text().replace("'mm'", "'furlong'")
    with pytest.raises(InputError, match=r"sample\.tir: UNITS\.LENGTH = 'furlong': unknown unit"):
        read_tir(_write(tmp_path, text))


def test_bad_tyreside_and_missing_file(tmp_path):
    with pytest.raises(InputError, match=r"MODEL\.TYRESIDE = 'UP': must be 'LEFT', 'RIGHT', "
                                         r"'SYMMETRIC' or 'UNKNOWN'"):
        _adams(tmp_path, side="UP")
    with pytest.raises(InputError, match=r"absent\.tir: cannot read file"):
        read_tir(tmp_path / "absent.tir")


def test_partial_combined_slip_set(tmp_path):
    text = _text() + "RBY1 = 7.1\n"
    with pytest.raises(InputError, match=r"LATERAL_COEFFICIENTS\.RBY2: missing combined-slip"):
        read_tir(_write(tmp_path, text))


# --- sign convention -----------------------------------------------------------------


def _coefficients_of(tmp_path: Path, text: str) -> dict[str, float]:
    return read_tir(_write(tmp_path, text, "variant.tir")).coefficients


def _negated(text: str, keys: tuple[str, ...]) -> str:
    """``text`` with the values of ``keys`` negated (the test's own edit, not ltplan's)."""
    out = []
    for line in text.splitlines():
        key, sep, rest = line.partition("=")
        if sep and key.strip().upper() in keys:
            value, _, comment = rest.partition("$")
            line = f"{key}= {-float(value):.10g} ${comment}" if comment else f"{key}= {-float(value):.10g}"
        out.append(line)
    return "\n".join(out) + "\n"


def test_iso_friction_polynomial_is_flipped_whole():
    """PDY1 < 0 (Goodyear export, W-axis): PDY1 *and* PDY2 change sign, so a friction that falls
    with load keeps falling (flipping PDY1 alone made it rise by 19-24 % of peak)."""
    data = read_tir(REAL / "335_65R22_5_G275MSA_60psi.tir")
    c = data.coefficients
    assert (c["PDY1"], c["PDY2"]) == (0.73151, -0.10076)  # file: -0.73151, +0.10076
    assert any("PDY1 < 0" in note and "PDY2" in note for note in data.notes)


@pytest.mark.parametrize("keys, changed", [
    # an ltplan-convention file (PKY1 > 0): the alpha-odd terms carry the opposite sign
    (("PKY1", "PHY1", "PHY2", "PEY3", "RBY3", "RHX1"), "slip angle"),
    # the friction polynomial with the other sign (B = K / (C D) flips with it)
    (("PDY1", "PDY2", "RVY1", "RVY2"), "lateral friction"),
    (("PDX1", "PDX2"), "longitudinal friction"),
    # the slip ratio counted the other way: stiffness polynomial and kappa-odd terms
    (("PKX1", "PKX2", "PHX1", "PHX2", "PEX4", "RHY1", "RHY2", "RVY6"), "slip ratio"),
])
def test_equivalent_sign_conventions_give_the_same_coefficients(tmp_path, keys, changed):
    """The same tyre written in another sign convention is read to the same coefficients."""
    original = (REAL / "mf_185_80R14.tir").read_text()
    reference = read_tir(REAL / "mf_185_80R14.tir").coefficients
    variant = _coefficients_of(tmp_path, _negated(original, keys))
    assert variant == pytest.approx(reference, rel=1e-12, abs=0)
    assert variant.keys() == reference.keys()


def test_right_tyre_file_of_the_same_tyre_reads_as_the_left_one(tmp_path):
    """A RIGHT file (the mirror image: Fy_R(a) = -Fy_L(-a)) gives back the LEFT coefficients."""
    original = (REAL / "mf_185_80R14.tir").read_text()
    mirrored = _negated(original.replace("'LEFT'", "'RIGHT'"),
                        ("PHY1", "PHY2", "PVY1", "PVY2", "PEY3", "RBY3", "RHX1", "RVY1", "RVY2"))
    assert _coefficients_of(tmp_path, mirrored) == read_tir(REAL / "mf_185_80R14.tir").coefficients


# --- real exports --------------------------------------------------------------------


def test_goodyear_export_quirks_are_accepted():
    """[SHAPE] rows without a {header}, TYRESIDE 'UNKNOWN', text in [GOODYEAR], FE_METHOD, FITTYP 5."""
    data = read_tir(REAL / "335_65R22_5_G275MSA_60psi.tir")
    notes = " | ".join(data.notes)
    assert "TYRESIDE = 'UNKNOWN': read as a LEFT tyre" in notes
    assert "GOODYEAR.CONSTRUCTION" in notes and "ignored" in notes
    assert "FE_METHOD = 'YES': friction ellipse" in notes
    assert "FITTYP = 5 (MF-Tyre 5.0 fit)" in notes
    assert "RBX1" not in data.coefficients and "RBY1" not in data.coefficients
    assert data.unmodelled["INFLATION_PRESSURE"] == 4.14  # a number in a vendor section
    assert data.coefficients["FNOMIN"] == 21674.0


def test_empty_values_and_vendor_text_are_ignored_with_a_note(tmp_path):
    text = _text().replace("PEY1                     = -0.0074722",
                           "PEY1                     =          $ not fitted") + (
        "[TOOL_INFO]\nOPERATOR = 'someone'\nVERSION = bare_word\n")
    data = read_tir(_write(tmp_path, text))
    assert data.coefficients["PEY1"] == 0.0
    assert any("empty values ignored: LATERAL_COEFFICIENTS.PEY1" in n for n in data.notes)
    assert any("TOOL_INFO.OPERATOR" in n and "TOOL_INFO.VERSION" in n for n in data.notes)


def test_text_in_a_coefficient_section_is_still_an_error(tmp_path):
    text = _text() + "QSX2 = 'abc'\n"  # [LATERAL_COEFFICIENTS] is the last section
    with pytest.raises(InputError, match=r"LATERAL_COEFFICIENTS\.QSX2 = 'abc': must be a number"):
        read_tir(_write(tmp_path, text))


def test_empty_required_coefficient_is_missing(tmp_path):
    text = _text().replace("PDX1                     = 1.1739", "PDX1                     =")
    with pytest.raises(InputError, match=r"LONGITUDINAL_COEFFICIENTS\.PDX1: missing required"):
        read_tir(_write(tmp_path, text))


# --- E <= 1 and versions -------------------------------------------------------------


def test_curvature_above_one_in_the_load_range_warns():
    """Chrono's PAC2002 sedan tyre: E_x = 1.028 at FZMAX (PEX3 > 0, LFZO 0.81); clamped, warned."""
    with pytest.warns(TyreFileWarning, match=r"Sedan_Pac02Tire\.tir: curvature E_x reaches 1\.028 "
                                             r"> 1 at Fz = 10125 N"):
        data = read_tir(REAL / "Sedan_Pac02Tire.tir")
    assert any("clamps it to 1" in note for note in data.notes)


def test_curvature_check_default_load_range(tmp_path, recwarn):
    """Without FZMAX the range is 0..3 Fz0': PEY2 = 0.3 gives E_y = 1.1 at 3 Fz0 (dfz = 2)."""
    text = SHIPPED.read_text().replace("PEY1                 = -1.0", "PEY1                 = 0.5") \
        .replace("PEY2                 = 0 ", "PEY2                 = 0.3 ")
    with pytest.warns(TyreFileWarning, match=r"E_y reaches 1\.1 > 1 at Fz = 13500 N .*no FZMAX"):
        read_tir(_write(tmp_path, text))
    read_tir(SHIPPED)  # E_y = -1, E_x = 0.464: no warning
    assert not [w for w in recwarn if issubclass(w.category, TyreFileWarning)]


@pytest.mark.parametrize("fittyp, loud", [(61, True), (62, True), (5, False), (21, False)])
def test_fittyp_versions(tmp_path, fittyp, loud, recwarn):
    """MF 6.x (FITTYP 61/62) is read with MF 5.2 equations and warns; FITTYP 5 gets a note."""
    text = _text().replace("FITTYP                   = 6 ", f"FITTYP                   = {fittyp} ")
    data = read_tir(_write(tmp_path, text))
    warned = [w for w in recwarn if issubclass(w.category, TyreFileWarning)]
    assert bool(warned) == loud
    notes = " ".join(data.notes)
    if loud:
        assert "MF 6.x" in str(warned[0].message) and "PKY4" in notes
    assert ("MF-Tyre 5.0" in notes) == (fittyp == 5)


def test_describe_unmodelled_groups(tmp_path):
    """LMUY/LMUX are applied (never listed); PKY4 is an MF 6.x term, PKY3 a camber term."""
    text = _text().replace("LMUY                     = 1", "LMUX = 0.7\nLMUY = 0.5") \
        + "PKY3 = -0.9\nPKY4 = 2.0\n"
    data = read_tir(_write(tmp_path, text))
    assert data.coefficients["LMUY"] == 0.5 and data.coefficients["LMUX"] == 0.7
    text = describe_unmodelled(data)
    assert "LMUY" not in text.split(":", 1)[1] and "LMUX" not in text.split(":", 1)[1]
    assert "MF 6.x terms (PKY4 = 2)" in text
    assert "camber terms (PKY3 = -0.9)" in text


def test_round_trip_with_shift_terms(tmp_path):
    """write_tir then read_tir keeps a real file's modelled coefficients, LEFT and RIGHT."""
    with pytest.warns(TyreFileWarning):  # E_x > 1 near FZMAX (and beyond, in the copies)
        original = read_tir(REAL / "CityBus_Pac02Tire.tir").coefficients
        for side in ("LEFT", "RIGHT"):
            out = tmp_path / f"bus_{side}.tir"
            write_tir(out, original, tyreside=side)
            assert read_tir(out).coefficients == original
