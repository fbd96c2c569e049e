"""Tests for ltplan.vehicle: presets, static and transferred wheel loads, CG variants, validation."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import pytest

from ltplan.errors import InputError
from ltplan.models.double_track import load_transfer
from ltplan.vehicle import G, PRESETS, load_vehicle, preset_path

WHEELS = ("fl", "fr", "rl", "rr")


# -- static loads -----------------------------------------------------------------------------

def test_suv_static_wheel_loads(suv):
    """Per-wheel static load m g l_r / (2L) front, m g l_f / (2L) rear (docs/model.md §6.4: 5268 N / 3855 N)."""
    m, l_f, l_r = 1860.0, 1.2466, 1.7034  # suv.toml
    L = l_f + l_r
    front, rear = suv.static_wheel_loads_N()
    assert front == pytest.approx(m * G * l_r / (2 * L), rel=1e-12)
    assert rear == pytest.approx(m * G * l_f / (2 * L), rel=1e-12)
    assert round(front) == 5268
    assert round(rear) == 3855
    assert 2 * (front + rear) == pytest.approx(m * G, rel=1e-12)


# -- lateral load transfer (F3, F4) -------------------------------------------------------------

def hand_load_transfer(v, a_y):
    """F3 written out by hand from the parameter values: (phi, dFz_f, dFz_r)."""
    m, L = v.mass_kg, v.l_f_m + v.l_r_m
    h_ra = (v.h_rc_front_m * v.l_r_m + v.h_rc_rear_m * v.l_f_m) / L
    h_p = v.h_cg_m - h_ra
    k_f, k_r = v.roll_stiffness_front_Nm_per_rad, v.roll_stiffness_rear_Nm_per_rad
    phi = m * h_p * a_y / (k_f + k_r - m * G * h_p)
    dfz_f = (k_f * phi + m * (v.l_r_m / L) * v.h_rc_front_m * a_y) / v.track_front_m
    dfz_r = (k_r * phi + m * (v.l_f_m / L) * v.h_rc_rear_m * a_y) / v.track_rear_m
    return phi, dfz_f, dfz_r


def test_no_lateral_transfer_when_driving_straight(suv):
    """At a_y = 0 there is no roll and no lateral transfer; the loads are the static ones."""
    phi, dfz_f, dfz_r, fz = load_transfer(suv, 0.0, 0.0)
    assert (phi, dfz_f, dfz_r) == (0.0, 0.0, 0.0)
    front, rear = suv.static_wheel_loads_N()
    assert fz == pytest.approx([front, front, rear, rear], rel=1e-12)


@pytest.mark.parametrize("a_y_g", [0.3, 0.7])
def test_lateral_load_transfer_matches_hand_calculation(suv, a_y_g):
    """Roll angle and per-axle transfer equal F3; loads sum to m g; right wheels gain in a left turn."""
    a_y = a_y_g * G
    phi, dfz_f, dfz_r, fz = load_transfer(suv, 0.0, a_y)
    phi_h, dfz_f_h, dfz_r_h = hand_load_transfer(suv, a_y)
    assert phi == pytest.approx(phi_h, rel=1e-12)
    assert dfz_f == pytest.approx(dfz_f_h, rel=1e-12)
    assert dfz_r == pytest.approx(dfz_r_h, rel=1e-12)
    front, rear = suv.static_wheel_loads_N()
    assert fz == pytest.approx([front - dfz_f, front + dfz_f, rear - dfz_r, rear + dfz_r], rel=1e-12)
    assert sum(fz) == pytest.approx(suv.mass_kg * G, rel=1e-12)
    fl, fr, rl, rr = fz
    assert fr > fl and rr > rl


def test_lateral_load_transfer_numbers_at_0p3g(suv):
    """Hand numbers for the SUV at 0.3 g: h_ra = 0.1454 m, phi = 1.215 deg, dFz_f = 1390 N, dFz_r = 1029 N."""
    assert suv.h_roll_axis_m == pytest.approx(0.428796 / 2.95, rel=1e-6)
    phi, dfz_f, dfz_r, _ = load_transfer(suv, 0.0, 0.3 * G)
    assert math.degrees(phi) == pytest.approx(1.215, abs=1e-3)
    assert dfz_f == pytest.approx(1390.2, abs=0.5)
    assert dfz_r == pytest.approx(1029.0, abs=0.5)


def test_longitudinal_transfer_keeps_total_load(suv):
    """Braking (a_x < 0) moves m h_cg |a_x| / (2L) per wheel to the front; the total stays m g."""
    a_x = -0.5 * G
    *_, fz = load_transfer(suv, a_x, 0.0)
    front, rear = suv.static_wheel_loads_N()
    shift = suv.mass_kg * suv.h_cg_m * -a_x / (2 * suv.wheelbase_m)
    assert fz == pytest.approx([front + shift, front + shift, rear - shift, rear - shift], rel=1e-12)
    assert sum(fz) == pytest.approx(suv.mass_kg * G, rel=1e-12)


# -- CG-height variants -------------------------------------------------------------------------

@pytest.mark.parametrize("factor", [1.05, 0.95])
def test_cg_height_variant_changes_only_cg_height(suv, factor):
    """h_cg scales by the factor; only the sprung CG (and name/description) change with it.

    The sprung CG moves so that the unsprung-mass CG height stays put:
    h_u = (m h_cg - m_s h_s) / m_u is the same before and after.
    """
    var = suv.with_cg_height_factor(factor)
    assert var.h_cg_m == pytest.approx(factor * suv.h_cg_m, rel=1e-14)
    changed = {f.name for f in dataclasses.fields(suv) if getattr(var, f.name) != getattr(suv, f.name)}
    assert changed == {"h_cg_m", "h_cg_sprung_m", "name", "description"}
    for attr in ("mass_kg", "sprung_mass_kg", "yaw_inertia_kgm2", "roll_inertia_sprung_kgm2",
                 "h_rc_front_m", "h_rc_rear_m"):
        assert getattr(var, attr) == getattr(suv, attr)

    def h_unsprung(v):
        return (v.mass_kg * v.h_cg_m - v.sprung_mass_kg * v.h_cg_sprung_m) / v.unsprung_mass_kg

    assert h_unsprung(var) == pytest.approx(h_unsprung(suv), abs=1e-12)
    assert (var.h_cg_sprung_m > suv.h_cg_sprung_m) == (factor > 1)


def test_cg_height_variant_via_loader(suv):
    """load_vehicle(..., cg_height_factor) gives the same variant as with_cg_height_factor."""
    assert load_vehicle("suv", cg_height_factor=1.05).h_cg_m == suv.with_cg_height_factor(1.05).h_cg_m


# -- presets ------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", PRESETS)
def test_presets_load_and_cite_their_source(name):
    """Every preset loads and its file keeps a source line (docs/model.md §6)."""
    vehicle = load_vehicle(name)
    text = preset_path(name).read_text(encoding="utf-8")
    assert re.search(r"^#\s*Source:\s*\S", text, re.MULTILINE), f"{name}.toml has no '# Source:' line"
    assert vehicle.source.strip()
    assert re.search(r'^source\s*=\s*"[^"]+"', text, re.MULTILINE)


@pytest.mark.parametrize("name, total, sprung", [("suv", 1860.0, 1590.0), ("sedan", 1093.3, 965.7),
                                                 ("van", 1478.9, 1316.6)])
def test_preset_masses_match_documented_values(name, total, sprung):
    """Masses are the values tabulated in docs/model.md §6.1 and §6.2."""
    vehicle = load_vehicle(name)
    assert (vehicle.mass_kg, vehicle.sprung_mass_kg) == (total, sprung)


def test_suv_understeer_gradient(suv):
    """The SUV is slightly understeering: K_us about 0.6 deg/g (docs/model.md §6.4)."""
    k_us_deg_per_g = math.degrees(suv.understeer_gradient_rad_per_mps2()) * G
    assert 0.55 <= k_us_deg_per_g <= 0.65


def test_understeer_gradient_hand_calculation(suv):
    """K_us = m/L (l_r/C_f - l_f/C_r) with axle stiffnesses 2 K_y(Fz_static) of the Magic Formula."""
    fz_f, fz_r = suv.static_wheel_loads_N()

    def k_y(fz):  # p_Ky1 Fz0 sin(2 atan(Fz / (p_Ky2 Fz0))), Fz0 = 4500 N
        return 15.0 * 4500.0 * math.sin(2 * math.atan(fz / (2.0 * 4500.0)))

    c_f, c_r = 2 * k_y(fz_f), 2 * k_y(fz_r)
    expected = suv.mass_kg / suv.wheelbase_m * (suv.l_r_m / c_f - suv.l_f_m / c_r)
    assert suv.understeer_gradient_rad_per_mps2() == pytest.approx(expected, rel=1e-10)


# -- invalid vehicle files ----------------------------------------------------------------------

def _replace(old, new):
    def mutate(text):
        assert old in text, f"mutation target {old!r} not in suv.toml"
        return text.replace(old, new, 1)
    return mutate


def _set(key, value):
    """Set ``key = value`` (regex on the line start, keeps the comment)."""
    def mutate(text):
        out, n = re.subn(rf"^{key}\s*=\s*[^#\n]*", f"{key} = {value} ", text, count=1, flags=re.MULTILINE)
        assert n == 1, f"key {key} not in suv.toml"
        return out
    return mutate


def _drop_line(key):
    def mutate(text):
        out, n = re.subn(rf"^{key}\s*=.*\n", "", text, count=1, flags=re.MULTILINE)
        assert n == 1
        return out
    return mutate


BAD_FILES = [
    ("misspelt key", _replace("total_kg =", "totl_kg ="), ["mass.totl_kg", "unknown key", "did you mean 'total_kg'"]),
    ("misspelt table", _replace("[mass]\n", "[mas]\n"), ["mas", "unknown key", "did you mean 'mass'"]),
    ("extra key", _replace("[mass]\n", "[mass]\nballast_kg = 10.0\n"), ["mass.ballast_kg", "unknown key"]),
    ("negative mass", _set("total_kg", "-5.0"), ["mass.total_kg = -5", "must be positive"]),
    ("wheelbase not positive", _set("cg_to_front_axle_m", "-2.0"), ["cg_to_front_axle_m", "wheelbase"]),
    ("CG below roll axis", _set("cg_height_m", "0.1"), ["geometry.cg_height_m = 0.1", "roll axis"]),
    ("roll stiffness too low",
     lambda t: _set("roll_stiffness_rear_Nm_per_rad", "2000.0")(_set("roll_stiffness_front_Nm_per_rad", "2000.0")(t)),
     ["roll_stiffness", "cannot hold the body"]),
    ("malformed TOML", _replace("[mass]", "[mass"), ["suv.toml", "malformed TOML"]),
    ("missing field", _drop_line("sprung_kg"), ["mass.sprung_kg", "missing required field"]),
    ("string for a number", _set("total_kg", '"heavy"'), ["mass.total_kg = 'heavy'", "must be a number"]),
    ("NaN", _set("total_kg", "nan"), ["mass.total_kg = nan", "finite"]),
    ("sprung mass above total", _set("sprung_kg", "2000.0"), ["mass.sprung_kg = 2000", "less than"]),
    ("missing tyre file", _set("file", '"no_such_tyre.tir"'), ["tyre.file = 'no_such_tyre.tir'"]),
]


@pytest.mark.parametrize("mutate, fragments", [b[1:] for b in BAD_FILES], ids=[b[0] for b in BAD_FILES])
def test_bad_vehicle_file_gives_input_error(tmp_path, mutate, fragments):
    """A faulty copy of suv.toml raises InputError 'suv.toml: field = value: reason' naming the problem."""
    path = tmp_path / "suv.toml"
    path.write_text(mutate(preset_path("suv").read_text(encoding="utf-8")), encoding="utf-8")
    with pytest.raises(InputError) as info:
        load_vehicle(path)
    message = str(info.value)
    assert message.startswith("suv.toml: ")
    for fragment in fragments:
        assert fragment in message


def test_unmodified_copy_loads(tmp_path, suv):
    """The control case for the table above: an unmodified copy in tmp_path loads (tyre preset resolves)."""
    path = tmp_path / "suv.toml"
    path.write_text(preset_path("suv").read_text(encoding="utf-8"), encoding="utf-8")
    copy = load_vehicle(path)
    assert dataclasses.replace(copy, source_file=suv.source_file) == suv


def test_bad_cg_height_factor(suv):
    """A non-positive CG-height factor is an InputError, not a silently inverted vehicle."""
    with pytest.raises(InputError, match="must be a positive number"):
        suv.with_cg_height_factor(0.0)


# -- tyres of the presets -------------------------------------------------------------------------

@pytest.mark.parametrize("name, tyre", [("suv", "passenger_car"), ("sedan", "commonroad"), ("van", "commonroad")])
def test_preset_tyres(name, tyre):
    """The SUV keeps passenger_car.tir; sedan and van use the tyre of the CommonRoad vehicles they cite."""
    vehicle = load_vehicle(name)
    assert vehicle.tyre.name == tyre
    text = preset_path(name).read_text(encoding="utf-8")
    assert re.search(rf'^file\s*=\s*"{tyre}\.tir"', text, re.MULTILINE)


def test_describe_shows_tyre_notes_and_unmodelled(tmp_path):
    """Loading a vehicle surfaces what its tyre file needed (notes) and what ltplan ignores in it."""
    tyre = tmp_path / "bus.tir"
    tyre.write_text((Path(__file__).parent / "data" / "tyres" / "mf_185_80R14.tir").read_text())
    path = tmp_path / "car.toml"
    path.write_text(preset_path("suv").read_text(encoding="utf-8")
                    .replace('file = "passenger_car.tir"', 'file = "bus.tir"'), encoding="utf-8")
    vehicle = load_vehicle(path)
    assert any("ISO W-axis" in note for note in vehicle.tyre.notes)
    text = vehicle.describe()
    assert "tyre file notes (bus):" in text and "ISO W-axis" in text
    assert "tyre coefficients: ltplan models Magic Formula 5.2" in text
    assert "camber terms (PDX3" in text and "aligning moment Mz" in text
    plain = load_vehicle("suv").describe()
    assert "tyre file notes" not in plain  # passenger_car.tir needs no conversion
    assert "passenger_car.tir has no further non-zero coefficients" in plain


def test_vehicle_format_says_what_roll_stiffness_includes():
    """The format documentation states that roll stiffness/damping exclude tyre compliance."""
    import ltplan.vehicle as module

    doc = " ".join(module.__doc__.split())
    assert "Roll stiffness and damping are the suspension's" in doc
    assert "do not include the tyres' vertical or lateral compliance" in doc
