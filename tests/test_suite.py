"""The scenario suite (issue #12, item 7): its coverage, runs checked by the independent checker
(tests/independent_check.py, which imports nothing of ltplan), runs that force each outcome, and
``ltplan suite``. The full suite for every planner is a slow test."""

from __future__ import annotations

import ast
import contextlib
import io
import json
import math
import re
import tomllib
from pathlib import Path

import pytest

import ltplan
from ltplan.cli import main
from ltplan.scenario import scenario_path
from ltplan.suite import run_case, suite_dir, suite_files, verdict

from independent_check import check_run, meets

HERE = Path(__file__).resolve().parent


def _suite() -> dict[str, dict]:
    return {p.stem: tomllib.loads(p.read_text(encoding="utf-8")) for p in suite_files()}


def test_the_checker_imports_nothing_of_ltplan():
    tree = ast.parse((HERE / "independent_check.py").read_text(encoding="utf-8"))
    imported = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    imported |= {(n.module or "").split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert imported <= {"__future__", "csv", "math", "tomllib", "pathlib", "numpy"}, imported


def test_the_suite_covers_the_issue_s_categories():
    suite = _suite()
    assert len(suite) >= 30
    meta = {name: d["scenario"] for name, d in suite.items()}
    assert all(m["name"] == name and m["expected"] in ("pass", "stop") for name, m in meta.items())
    assert {m["expected"] for m in meta.values()} == {"pass", "stop"}
    categories = {m["category"] for m in meta.values()}
    assert {"cut-in", "braking lead", "curve", "narrow gap", "slalom", "S-road", "blocked road", "speed",
            "CG variant"} <= categories
    obstacles = [o for d in suite.values() for o in d.get("obstacle", [])]
    # cut-ins from both sides: lateral velocity towards the ego lane from the left and from the right
    assert any(o.get("v_n_mps", 0) < 0 < o["y0_m"] for o in obstacles)
    assert any(o.get("v_n_mps", 0) > 0 > o["y0_m"] for o in obstacles)
    assert any(o.get("a_t_mps2", 0) <= -6.0 < 0 < o.get("v_t_mps", 0) for o in obstacles)  # a hard-braking lead
    radii = {d["road"]["radius_m"] for d in suite.values() if d["road"]["kind"] == "curve"}
    assert min(radii) == 100 and max(radii) == 300
    speeds = {d["ego"]["speed_mps"] for d in suite.values()}
    assert min(speeds) == 10 and max(speeds) == 30
    assert {d.get("vehicle", {}).get("preset", "suv") for d in suite.values()} == {"suv", "sedan", "van"}
    assert {d.get("vehicle", {}).get("cg_height_factor", 1.0) for d in suite.values()} >= {0.9, 1.0, 1.1}
    # narrow gaps: some just passable, some just not, for the vehicle that drives them with the
    # planner's lateral buffer on each side (a gap of exactly width + 2 buffers leaves no room)
    from ltplan.config import PlannerConfig

    buffer = PlannerConfig().y_buffer_m
    widths = {v: tomllib.loads((HERE.parent / "src/ltplan/data/vehicles" / f"{v}.toml").read_text())["geometry"]["width_m"]
              for v in ("suv", "sedan", "van")}
    gaps = []
    for d in suite.values():
        if d["scenario"]["category"] == "narrow gap" and len(d.get("obstacle", [])) == 2:
            a, b = sorted(d["obstacle"], key=lambda o: o["y0_m"])
            gap = (b["y0_m"] - b["width_m"] / 2) - (a["y0_m"] + a["width_m"] / 2)
            gaps.append((gap - widths[d["vehicle"]["preset"]] - 2 * buffer, d["scenario"]["expected"]))
    assert any(0 < g < 0.5 and e == "pass" for g, e in gaps) and any(-0.5 < g <= 0 and e == "stop" for g, e in gaps)
    assert all((g > 0) == (e == "pass") for g, e in gaps)


def test_every_suite_file_loads_and_ships_as_package_data():
    assert suite_dir().is_dir()
    for path in suite_files():
        sc = ltplan.load_scenario(str(path))
        assert sc.expected in ("pass", "stop") and sc.category
    assert '"data/suite/*.toml"' in (HERE.parent / "pyproject.toml").read_text()


def test_verdict():
    ok = {"outcome": "completed", "collision": False, "within_road": True}
    assert verdict("pass", ok) == (True, "")
    assert verdict("pass", {**ok, "within_road": False}) == (False, "left the road")
    assert verdict("pass", {**ok, "collision": True}) == (False, "collision")
    assert verdict("stop", ok)[0] is False
    assert verdict("stop", {**ok, "outcome": "stopped: no collision-free plan"}) == (True, "")
    assert verdict("pass", {**ok, "outcome": "end of road"}) == (True, "")


def _shortened(tmp_path, name: str, duration: float) -> Path:
    text = (suite_dir() / f"{name}.toml").read_text(encoding="utf-8")
    text = re.sub(r"^duration_s = .*$", f"duration_s = {duration:g}", text, count=1, flags=re.M)
    path = tmp_path / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _agree(row: dict, scenario: Path) -> dict:
    """The independent verdicts on a run agree with the run's own summary; returns them."""
    sm = row["summary"]
    v = check_run(row["csv"], scenario)
    assert v["xy_error_m"] < 1e-3  # the checker's road is ltplan's
    assert v["collision"] == sm["collision"]
    # the summary also covers the motion of the step after the last logged state
    last_move = (v["final_speed_mps"] + v["max_obstacle_speed_mps"]) * v["ts_s"] + 0.01
    for mine, theirs in zip(v["min_clearance_m"], sm["min_clearance_m"]):
        if math.isfinite(mine):
            assert theirs - 0.01 <= mine <= theirs + last_move
    assert sm["min_road_margin_m"] - 0.01 <= v["min_road_margin_m"] <= sm["min_road_margin_m"] + last_move
    assert v["within_road"] == sm["within_road"] or abs(v["min_road_margin_m"]) < last_move
    assert v["budget_overruns"] == sm["budget_overrun_steps"]
    assert v["failed_steps"] == sm["non_converged_steps"] and v["fallback_steps"] == sm["fallback_steps"]
    assert not v["negative_speed"] and v.get("steer_violation_rad", 0.0) < 1e-6
    if "min_wheel_load_N" in v:
        assert v["min_wheel_load_N"] == pytest.approx(sm["min_wheel_load_N"], rel=1e-6)
        assert v["planned_min_wheel_load_N"] == pytest.approx(sm["planned_min_wheel_load_N"], rel=1e-6)
    assert meets(row["expected"], v) == row["met"] or row["why"] == "left the road"
    return v


# a handful of suite scenarios, short: (name, planner, duration [s])
HANDFUL = [("static_car_suv", "particle", 7.0), ("cut_in_left_near", "particle", 5.0),
           ("curve_r100_left", "kinematic", 5.0), ("gap_180cm_suv", "particle", 10.0),
           ("s_road", "particle", 6.0), ("static_car_van", "new", 2.0)]


@pytest.mark.parametrize("name, model, duration", HANDFUL)
def test_suite_runs_pass_the_independent_check(tmp_path, name, model, duration):
    path = _shortened(tmp_path, name, duration)
    row = run_case(path, model, 25 if model != "new" else 13, tmp_path / "out")
    _agree(row, path)
    assert set(row) >= {"outcome", "met", "collision", "min_clearance_m", "min_wheel_load_N", "budget_overruns",
                        "fallbacks", "solve_ms_median", "solve_ms_p95", "solve_ms_max"}


RUSH = (scenario_path("paper").read_text(encoding="utf-8").split("[[obstacle]]")[0]
        .replace('name = "paper"', 'name = "rush"\nexpected = "pass"\ncategory = "forced"')
        .replace("horizon = 25", "horizon = 10\nmax_cpu_time_s = 0.3")
        + '\n[[obstacle]]\nname = "wall"\ns0_m = 70.0\ny0_m = 1.75\nv_t_mps = -40.0\nlength_m = 4.8\nwidth_m = 7.0\n')


def test_a_forced_collision_is_found_by_both(tmp_path):
    path = tmp_path / "rush.toml"
    path.write_text(RUSH, encoding="utf-8")
    row = run_case(path, "particle", 10, tmp_path / "out")
    assert row["outcome"] == "collision" and row["collision"] and not row["met"] and row["why"] == "collision"
    v = _agree(row, path)
    assert abs(v["first_contact_s"] - row["summary"]["first_contact_s"]) <= 0.1 / 20 + 1e-9


def test_a_forced_budget_overrun_is_counted_by_both(tmp_path):
    path = _shortened(tmp_path, "static_car_suv", 1.0)
    row = run_case(path, "particle", 25, tmp_path / "out", time_budget_s=1e-4)
    assert row["budget_overruns"] == row["summary"]["steps"] == 10
    assert any("over the time budget" in w for w in row["summary"]["warnings"])
    _agree(row, path)


def test_forced_wheel_lift_in_paper_mode_is_found_by_both(tmp_path):
    """The van on the paper scenario at N = 13 in the paper's load-transfer formulation lifts a
    wheel in the evasive manoeuvre (tests/test_wheel_load.py); the checker sees it in the log."""
    text = scenario_path("paper").read_text(encoding="utf-8").replace('preset = "suv"', 'preset = "van"').replace(
        "duration_s = 20.0", "duration_s = 10.5").replace("ts_s = 0.1", 'ts_s = 0.1\nformulation = "paper"\n'
                                                          "time_budget_s = 5.0").replace(
        'name = "paper"', 'name = "paper_van_lift"\nexpected = "pass"')
    path = tmp_path / "paper_van_lift.toml"
    path.write_text(text, encoding="utf-8")
    row = run_case(path, "new", 13, tmp_path / "out")
    v = _agree(row, path)
    assert row["wheel_lift"] and v["wheel_lift"] and v["min_wheel_load_N"] < 0


def _cli(*argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(list(argv))
    return status, out.getvalue(), err.getvalue()


def test_ltplan_suite_prints_one_table_and_writes_it(tmp_path):
    status, out, err = _cli("suite", "--scenarios", "static_car_15mps", "gap_150cm_sedan", "--planners", "particle",
                            "--horizons", "10", "--out", str(tmp_path))
    data = json.loads((tmp_path / "suite.json").read_text())
    assert len(data["rows"]) == 2 and status == (0 if all(r["met"] for r in data["rows"]) else 1), out + err
    assert "[1/2] static_car_15mps, particle N = 10" in out and "[2/2] gap_150cm_sedan" in out
    for header in ("outcome", "collision", "min clear. [m]", "min Fz [N]", "overruns", "fallbacks", "solve med [ms]",
                   "p95 [ms]", "max [ms]"):
        assert header in out
    assert "particle N=10:" in out and (tmp_path / "suite.csv").read_text().count("\n") == 3
    for r in data["rows"]:
        assert Path(r["csv"]).exists()
        _agree({**r, "summary": json.loads(Path(r["csv"].replace(".csv", "_summary.json")).read_text())},
               suite_dir() / f"{r['scenario']}.toml")


def test_ltplan_suite_json_and_bad_input(tmp_path):
    status, out, err = _cli("suite", "--scenarios", "static_car_15mps", "--planners", "particle", "--horizons", "8",
                            "--json", "--out", str(tmp_path))
    assert json.loads(out)["rows"][0]["scenario"] == "static_car_15mps" and "[1/1]" in err
    status, out, err = _cli("suite", "--scenarios", "nope", "--out", str(tmp_path))
    assert status == 2 and "unknown suite scenario(s) nope" in err and "Traceback" not in err
    status, out, err = _cli("suite", "--planners", "bogus", "--out", str(tmp_path))
    assert status == 2 and "--planners" in err
    status, out, err = _cli("suite", "--list")
    assert status == 0 and "gap_180cm_suv" in out and f"{len(suite_files())} scenarios" in out


@pytest.mark.slow
def test_full_suite_every_planner_checked_independently(tmp_path):
    """Every suite scenario through every planner (N = 25): each run agrees with the independent
    checker; the table (exit status 1 while some expectation is missed) is the suite's report."""
    status, out, err = _cli("suite", "--out", str(tmp_path))
    assert status in (0, 1) and "Traceback" not in err
    data = json.loads((tmp_path / "suite.json").read_text())
    assert len(data["rows"]) == 3 * len(suite_files())
    for r in data["rows"]:
        _agree({**r, "summary": json.loads(Path(r["csv"].replace(".csv", "_summary.json")).read_text())},
               suite_dir() / f"{r['scenario']}.toml")


@pytest.mark.parametrize("change, fragment", [
    (('expected = "pass"', 'expected = "maybe"'), "scenario.expected = 'maybe': must be one of pass, stop"),
    (("curvatures_1pm = [0.0, 0.006667, -0.006667, 0.0]", "curvatures_1pm = [0.0, 0.006667]"),
     "road.curvatures_1pm = 2: must have as many entries as lengths_m (4)"),
    (("lengths_m = [40.0, 120.0, 120.0, 200.0]", "lengths_m = [40.0, -120.0, 120.0, 200.0]"),
     "road.lengths_m = [40.0, -120.0, 120.0, 200.0]: every length must be positive"),
])
def test_bad_suite_keys_name_the_field(tmp_path, change, fragment):
    from ltplan.errors import InputError

    text = (suite_dir() / "s_road.toml").read_text(encoding="utf-8")
    assert change[0] in text
    path = tmp_path / "s_road.toml"
    path.write_text(text.replace(*change), encoding="utf-8")
    with pytest.raises(InputError) as info:
        ltplan.load_scenario(str(path))
    assert fragment in info.value.message


def test_segments_road_is_the_chain_of_its_pieces():
    sc = ltplan.load_scenario(str(suite_dir() / "s_road.toml"))
    assert sc.road.length_m == pytest.approx(480.0)
    assert sc.road.kappa(100.0) == pytest.approx(0.006667) and sc.road.kappa(250.0) == pytest.approx(-0.006667)
    assert sc.road.kappa(20.0) == 0.0 and sc.road.kappa(400.0) == 0.0


def test_ltplan_suite_takes_the_constraint_handling_and_the_circle_count(tmp_path, monkeypatch):
    """``--constraints`` and ``--collision-circles`` reach the planner that runs (the default: the
    scenario's own settings), and a bad circle count is one message naming the field."""
    import ltplan.runner

    built = []
    real = ltplan.runner.build_planner

    def spy(scenario, **kw):
        built.append(scenario.planner)
        return real(scenario, **kw)

    monkeypatch.setattr(ltplan.runner, "build_planner", spy)
    for extra in (["--constraints", "soft", "--collision-circles", "5"], []):  # (the scenario sets neither)
        status, out, err = _cli("suite", "--scenarios", "static_car_15mps", "--planners", "particle", "--horizons",
                                "8", "--json", "--out", str(tmp_path / str(len(extra))), *extra)
        assert json.loads(out)["rows"][0]["outcome"], err
    from ltplan.config import PlannerConfig

    default = PlannerConfig()
    assert [(c.constraints, c.collision_circles) for c in built] == [("soft", 5), (default.constraints,
                                                                                   default.collision_circles)]
    status, out, err = _cli("suite", "--scenarios", "static_car_15mps", "--collision-circles", "0",
                            "--out", str(tmp_path / "bad"))
    assert status == 2 and "collision_circles" in err and "Traceback" not in err
