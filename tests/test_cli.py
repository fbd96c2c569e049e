"""Tests for the ``ltplan`` command line (ltplan.cli) and the CSV log format (ltplan.csvlog)."""

import json
import math
import re

import numpy as np
import pytest

from ltplan.cli import main
from ltplan.csvlog import CsvAppender, read_csv, read_csv_units, write_csv
from ltplan.vehicle import preset_path


def run(capsys, *argv):
    """main(argv) -> (exit status, stdout, stderr)."""
    status = main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


def assert_one_line_error(status, err, *fragments):
    assert status == 2
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("ltplan: error: ")
    for frag in fragments:
        assert frag in lines[0]


# -- ltplan vehicles --------------------------------------------------------------------------

def test_vehicles_lists_presets(capsys):
    status, out, err = run(capsys, "vehicles")
    assert status == 0 and err == ""
    for name in ("suv", "sedan", "van"):
        assert re.search(rf"^{name}\s", out, re.M), out
    assert "mass [kg]" in out and "h_cg [m]" in out and "source" in out
    assert "1860" in out  # SUV mass


def test_vehicles_describe_prints_mass_with_unit(capsys):
    status, out, _ = run(capsys, "vehicles", "suv")
    assert status == 0
    assert re.search(r"total mass\s+1860\s+kg", out), out


def test_vehicles_cg_factor_scales_cg_height(capsys):
    status, out, _ = run(capsys, "vehicles", "suv", "--cg-factor", "1.05")
    assert status == 0
    h = float(re.search(r"CG height h_cg\s+(\S+)\s+m", out).group(1))
    assert h == pytest.approx(1.05 * 0.67, rel=1e-6)


# -- ltplan validate --------------------------------------------------------------------------

def test_validate_single_amplitude_writes_csv_png_json(tmp_path, capsys):
    out_dir = tmp_path / "val"
    status, out, err = run(capsys, "validate", "--out", str(out_dir), "--amplitudes", "0.02")
    assert status == 0, err
    assert "[1/1]" in out and "Summary" in out and "NRMSE" in out

    csv_path = out_dir / "sine_steer_A0.0200.csv"
    png_path = out_dir / "sine_steer_A0.0200.png"
    assert csv_path.is_file() and png_path.is_file()
    assert png_path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    header = csv_path.read_text().splitlines()[0].split(",")
    for col in ("t [s]", "delta [rad]", "yaw_rate_8dof [rad/s]", "yaw_rate_planner [rad/s]",
                "lat_acc_8dof [m/s^2]", "v_y_planner [m/s]", "roll_8dof [rad]", "speed_8dof [m/s]",
                "F_X_planner [N]", "Fz_fl_planner [N]", "Fz_rr_8dof [N]"):
        assert col in header
    data = read_csv(csv_path)
    assert data["t"][0] == 0.0 and data["t"][-1] == pytest.approx(4.0)   # 1 period at 0.5 Hz + 2 s
    assert np.max(np.abs(data["delta"])) == pytest.approx(0.02, rel=1e-6)
    # static load sums to the weight in both models
    total = sum(data[f"Fz_{w}_8dof"][0] for w in ("fl", "fr", "rl", "rr"))
    assert total == pytest.approx(1860 * 9.81, rel=1e-6)

    summary = json.loads((out_dir / "validate_summary.json").read_text())
    assert "RMS(planner - 8dof) / RMS(8dof)" in summary["definitions"]["nrmse"]
    (r,) = summary["runs"]
    assert r["amplitude_rad"] == pytest.approx(0.02)
    assert r["csv"] == csv_path.name and r["png"] == png_path.name
    # the NRMSE in the JSON is the one of the CSV data
    e = data["yaw_rate_planner"] - data["yaw_rate_8dof"]
    expected = math.sqrt(np.mean(e**2)) / math.sqrt(np.mean(data["yaw_rate_8dof"] ** 2))
    assert r["nrmse_yaw_rate"] == pytest.approx(expected, rel=1e-5)
    assert 0.1 < r["peak_lat_acc_g_8dof"] < 0.3          # 0.02 rad is in the linear range
    assert r["goal_nrmse_yaw_rate"] == 0.05
    assert r["goal_met"] == (r["nrmse_yaw_rate"] <= 0.05)
    assert ("met" if r["goal_met"] else "goal missed") in out


def test_validate_help_exits_zero(capsys):
    status, out, _ = run(capsys, "validate", "--help")
    assert status == 0
    for opt in ("--vehicle", "--cg-factor", "--out", "--speed", "--frequency", "--small-g", "--large-g",
                "--amplitudes"):
        assert opt in out


# -- bad input: one line on stderr, status 2, no traceback ---------------------------------------

def test_unknown_vehicle_preset(capsys):
    status, out, err = run(capsys, "vehicles", "lorry")
    assert_one_line_error(status, err, "'lorry'", "unknown preset")
    status, _, err = run(capsys, "validate", "--vehicle", "lorry")
    assert_one_line_error(status, err, "--vehicle", "'lorry'")


def test_malformed_vehicle_file(tmp_path, capsys):
    bad = tmp_path / "broken.toml"
    bad.write_text("[mass\ntotal_kg = \n")
    status, _, err = run(capsys, "vehicles", str(bad))
    assert_one_line_error(status, err, "broken.toml", "malformed TOML")
    status, _, err = run(capsys, "validate", "--vehicle", str(bad), "--out", str(tmp_path / "o"))
    assert_one_line_error(status, err, "broken.toml")


def test_vehicle_file_with_bad_value(tmp_path, capsys):
    text = preset_path("suv").read_text().replace("total_kg = 1860.0", "total_kg = -5.0")
    bad = tmp_path / "neg.toml"
    bad.write_text(text)
    # the preset names its tyre file relative to itself; keep it resolvable
    (tmp_path / "passenger_car.tir").write_text((preset_path("suv").parent.parent / "tyres" /
                                                  "passenger_car.tir").read_text())
    status, _, err = run(capsys, "vehicles", str(bad))
    assert_one_line_error(status, err, "neg.toml", "mass.total_kg = -5", "must be positive")


@pytest.mark.parametrize("argv, fragments", [
    (["--speed", "-3"], ["--speed = -3: must be positive"]),
    (["--speed", "abc"], ["--speed", "abc"]),
    (["--speed", "nan"], ["--speed", "finite"]),
    (["--frequency", "0"], ["--frequency = 0: must be positive"]),
    (["--small-g", "1.5"], ["--small-g = 1.5"]),
    (["--large-g", "0"], ["--large-g = 0"]),
    (["--amplitudes", "0.6"], ["--amplitudes = 0.6", "max_steer"]),
    (["--amplitudes", "-0.01"], ["--amplitudes = -0.01"]),
    (["--cg-factor", "-1"], ["--cg-factor = -1: must be positive"]),
    (["--no-such-option"], ["--no-such-option"]),
])
def test_validate_bad_options(tmp_path, capsys, argv, fragments):
    out_dir = tmp_path / "never"
    status, out, err = run(capsys, "validate", "--out", str(out_dir), *argv)
    assert_one_line_error(status, err, *fragments)
    assert not out_dir.exists()  # nothing is written before the inputs are checked


def test_unknown_and_missing_command(capsys):
    status, _, err = run(capsys, "frobnicate")
    assert_one_line_error(status, err, "frobnicate")
    status, _, err = run(capsys)
    assert_one_line_error(status, err, "no command")


# -- csvlog ------------------------------------------------------------------------------------

def test_csv_round_trip(tmp_path):
    t = np.linspace(0.0, 1.0, 11)
    cols = {"t": t, "yaw_rate_8dof": np.sin(t) * 1e-3, "Fz_fl_planner": 5000.0 + t,
            "n": np.arange(11), "flag": t > 0.5}
    path = write_csv(tmp_path / "sub" / "log.csv", cols, {"t": "s", "yaw_rate_8dof": "rad/s", "Fz_fl_planner": "N"})
    header = path.read_text().splitlines()[0]
    assert header == "t [s],yaw_rate_8dof [rad/s],Fz_fl_planner [N],n [-],flag [-]"
    back = read_csv(path)
    assert list(back) == list(cols)
    for name in ("t", "yaw_rate_8dof", "Fz_fl_planner"):
        np.testing.assert_allclose(back[name], cols[name], rtol=5e-9, atol=0)  # %.9g
    np.testing.assert_array_equal(back["n"], np.arange(11))
    np.testing.assert_array_equal(back["flag"], (t > 0.5).astype(float))
    assert read_csv_units(path) == {"t": "s", "yaw_rate_8dof": "rad/s", "Fz_fl_planner": "N", "n": "-", "flag": "-"}


def test_csv_exact_round_trip_with_17_digits(tmp_path):
    x = np.random.default_rng(1).normal(size=50) * 1e3
    back = read_csv(write_csv(tmp_path / "x.csv", {"x": x}, {"x": "m"}, float_format="%.17g"))
    np.testing.assert_array_equal(back["x"], x)


def test_csv_rejects_ragged_columns(tmp_path):
    with pytest.raises(ValueError, match="differ in length"):
        write_csv(tmp_path / "x.csv", {"a": [1.0, 2.0], "b": [1.0]})


def test_csv_appender_flushes_each_row(tmp_path):
    path = tmp_path / "inc" / "log.csv"
    with CsvAppender(path, ["t [s]", "v [m/s]", "status"]) as log:
        log.append({"t": 0.0, "v": 20.0, "status": "ok"})
        # on disk already, before close
        assert read_csv(path)["v"].tolist() == [20.0]
        log.append({"t": 0.1, "status": "solver failed, fallback"})  # missing v -> nan
        with pytest.raises(KeyError, match="vv"):
            log.append({"t": 0.2, "vv": 1.0})
    assert log.closed
    back = read_csv(path)
    assert back["t"].tolist() == [0.0, 0.1]
    assert back["v"][0] == 20.0 and math.isnan(back["v"][1])
    assert back["status"].tolist() == ["ok", "solver failed, fallback"]
    assert read_csv_units(path) == {"t": "s", "v": "m/s", "status": "-"}
