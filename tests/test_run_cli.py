"""``ltplan run``: outputs of a short run, and bad options as one-line errors (exit status 2)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from ltplan.cli import main
from ltplan.csvlog import read_csv
from ltplan.scenario import scenario_path


def run(capsys, *argv):
    """main(argv) -> (exit status, stdout, stderr)."""
    status = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return status, out, err


def assert_one_line_error(status, out, err, *fragments):
    assert status == 2, (status, out, err)
    assert "Traceback" not in err and "Traceback" not in out
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("ltplan: error: "), lines[0]
    for fragment in fragments:
        assert fragment in lines[0], f"{fragment!r} not in {lines[0]!r}"


def _header(path) -> list[str]:
    with path.open(newline="", encoding="utf-8") as fh:
        return next(csv.reader(fh))


def test_run_particle_writes_csv_plots_and_summary(tmp_path, capsys):
    out_dir = tmp_path / "out"
    status, out, err = run(capsys, "run", "paper", "--planner", "particle", "--horizon", "13",
                           "--duration", "3", "--out", out_dir)
    assert status == 0, err
    assert "Traceback" not in err
    label = "paper_particle_N13_suv"
    csv_path = out_dir / f"{label}.csv"
    pngs = [out_dir / f"{label}_trajectory.png", out_dir / f"{label}_states.png"]
    summary_path = out_dir / f"{label}_summary.json"
    for path in [csv_path, *pngs, summary_path]:
        assert path.is_file() and path.stat().st_size > 0, path
    for png in pngs:
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    header = _header(csv_path)
    for col in ("t [s]", "s [m]", "y_e [m]", "speed [m/s]", "psidot [rad/s]", "solve_time [s]",
                "converged [-]", "fallback [-]", "obs0_x [m]", "obs1_x [m]", "ellipse_0 [-]", "clearance_1 [m]"):
        assert col in header, col
    assert "Fz_fl [N]" not in header  # double-track columns only for the new planner
    data = read_csv(csv_path)
    assert len(data["t"]) == 30
    np.testing.assert_allclose(data["t"], 0.1 * np.arange(30), atol=1e-9)
    np.testing.assert_allclose(np.diff(data["s"]), 2.0, atol=0.05)  # 20 m/s, 0.1 s
    assert np.all(data["converged"] == 1) and np.all(data["solve_time"] > 0)
    assert data["obs0_x"][0] == pytest.approx(180.0) and data["obs1_x"][-1] == pytest.approx(400.0 - 15.0 * 2.9)
    summary = json.loads(summary_path.read_text())
    assert summary["steps"] == 30 and summary["planner"] == "particle" and summary["horizon"] == 13
    assert summary["collision"] is False and summary["within_road"] is True
    assert summary["non_converged_steps"] == 0
    assert summary["final_s_m"] == pytest.approx(data["s"][-1])
    assert "planner particle, N = 13" in out and "Wrote" in out


def test_run_new_planner_logs_wheel_columns(tmp_path, capsys):
    out_dir = tmp_path / "new"
    status, out, err = run(capsys, "run", "paper", "--planner", "new", "--horizon", "13",
                           "--duration", "1", "--no-plots", "--out", out_dir)
    assert status == 0, err
    assert "planner new, N = 13" in out  # the console uses the CLI's name of the model
    label = "paper_double_track_N13_suv"
    header = _header(out_dir / f"{label}.csv")
    for q, unit in (("Fz", "N"), ("alpha", "rad"), ("fy", "N"), ("alpha0", "rad")):
        for wheel in ("fl", "fr", "rl", "rr"):
            assert f"{q}_{wheel} [{unit}]" in header
    assert "delta [rad]" in header and "F_X [N]" in header
    data = read_csv(out_dir / f"{label}.csv")
    assert len(data["t"]) == 10
    # straight ahead at 20 m/s: the static wheel loads carry the weight
    total = data["Fz_fl"] + data["Fz_fr"] + data["Fz_rl"] + data["Fz_rr"]
    np.testing.assert_allclose(total, 1860.0 * 9.81, rtol=1e-3)
    assert not list(out_dir.glob("*.png"))  # --no-plots
    assert (out_dir / f"{label}_summary.json").is_file()


@pytest.fixture
def malformed_scenario(tmp_path):
    path = tmp_path / "broken_scenario.toml"
    path.write_text(scenario_path("paper").read_text().replace("[road]", "[road"), encoding="utf-8")
    return path


@pytest.fixture
def misspelt_scenario(tmp_path):
    path = tmp_path / "typo.toml"
    path.write_text(scenario_path("paper").read_text().replace("\nspeed_mps", "\nsped_mps"), encoding="utf-8")
    return path


@pytest.mark.parametrize("argv, fragments", [
    (["paper", "--planner", "quantum"], ["--planner = 'quantum'", "unknown planner"]),
    (["papr"], ["'papr'", "unknown scenario"]),
    (["paper", "--horizon", "0"], ["--horizon = 0", "from 1 to 200"]),
    (["paper", "--horizon", "500"], ["--horizon = 500"]),
    (["paper", "--horizon", "ten"], ["--horizon", "'ten'"]),
    (["paper", "--duration", "-1"], ["--duration = -1"]),
    (["paper", "--a-y-max-g", "0"], ["--a-y-max-g = 0"]),
    (["paper", "--vehicle", "lorry"], ["--vehicle = 'lorry'"]),
    (["paper", "--cg-factor", "-1"], ["--cg-factor = -1", "must be positive"]),
    (["paper", "--no-such-option"], ["--no-such-option"]),
    (["MALFORMED"], ["broken_scenario.toml", "malformed TOML"]),
    (["MISSPELT"], ["typo.toml", "ego.sped_mps", "unknown key", "did you mean 'speed_mps'"]),
    (["NOFILE"], ["missing.toml", "file not found"]),
], ids=["unknown-planner", "unknown-scenario", "horizon-0", "horizon-500", "horizon-not-int",
        "negative-duration", "a-y-max-0", "unknown-vehicle", "negative-cg", "unknown-option",
        "malformed-file", "misspelt-key", "missing-file"])
def test_run_bad_options(tmp_path, capsys, malformed_scenario, misspelt_scenario, argv, fragments):
    argv = [{"MALFORMED": str(malformed_scenario), "MISSPELT": str(misspelt_scenario),
             "NOFILE": str(tmp_path / "missing.toml")}.get(a, a) for a in argv]
    out_dir = tmp_path / "never"
    status, out, err = run(capsys, "run", *argv, "--out", out_dir)
    assert_one_line_error(status, out, err, *fragments)
    assert not out_dir.exists()  # inputs are checked before anything is written


def test_run_rejects_a_start_inside_an_obstacle(tmp_path, capsys):
    path = tmp_path / "overlap.toml"
    path.write_text(scenario_path("paper").read_text().replace("s0_m = 180.0", "s0_m = 1.0"), encoding="utf-8")
    status, out, err = run(capsys, "run", path, "--out", tmp_path / "o", "--duration", "1")
    assert_one_line_error(status, out, err, "overlap.toml", "obstacle[0]", "overlaps the ego's start")
    assert not any((tmp_path / "o").glob("*.csv"))
