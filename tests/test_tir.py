"""Tests for ltplan.tir: reading and writing Magic Formula tyre property files."""

from __future__ import annotations

from pathlib import Path

import pytest

from ltplan import tir
from ltplan.errors import InputError
from ltplan.tir import TirData, describe_unmodelled, read_tir, write_tir

SHIPPED = Path(tir.__file__).parent / "data" / "tyres" / "passenger_car.tir"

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
    assert data.coefficients == PASSENGER_CAR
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
    assert back.coefficients == PASSENGER_CAR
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
    assert data.unmodelled["PHY1"] == 0.003
    assert data.unmodelled["PEY3"] == 0.1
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
    assert data.unmodelled["PHY1"] == -0.003
    assert data.unmodelled["PEY3"] == -0.1
    assert data.unmodelled["QSX1"] == -0.01
    assert data.unmodelled["LMX"] == 0.8
    assert data.coefficients["PKY1"] == 21.9  # symmetric terms unchanged
    assert any("RIGHT" in note and "PHY1" in note for note in data.notes)


def test_describe_unmodelled(tmp_path):
    text = describe_unmodelled(_adams(tmp_path))
    assert "sample.tir" in text
    assert "PHY1 = 0.003" in text and "QSX1 = 0.01" in text and "LMX = 0.8" in text
    assert "overturning moment Mx" in text and "shift terms" in text
    assert "\n" not in text
    assert "no further non-zero coefficients" in describe_unmodelled(read_tir(SHIPPED))


def test_mf61_format_and_kilonewton(tmp_path):
    text = (SHIPPED.read_text()
            .replace("'MF_05'", "'MF_61'")
            .replace("'newton'", "'kN'")
            .replace("FNOMIN               = 4500 ", "FNOMIN               = 4.5  "))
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
    with pytest.raises(InputError, match=r"MODEL\.TYRESIDE = 'UP': must be"):
        _adams(tmp_path, side="UP")
    with pytest.raises(InputError, match=r"absent\.tir: cannot read file"):
        read_tir(tmp_path / "absent.tir")


def test_partial_combined_slip_set(tmp_path):
    text = _text() + "RBY1 = 7.1\n"
    with pytest.raises(InputError, match=r"LATERAL_COEFFICIENTS\.RBY2: missing combined-slip"):
        read_tir(_write(tmp_path, text))
