"""CommonRoad in and out (ltplan.commonroad): reading the project's own CommonRoad scenarios
(tests/data/commonroad, made by make_scenarios.py), runs checked by CommonRoad's drivability
checker beside ltplan's own checks (each check firing somewhere), solution files, rendering,
and the TOML -> CommonRoad -> ltplan round trip of ``paper`` and ``curve``."""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import logging
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")  # protobuf descriptors in commonroad-io
pytest.importorskip("commonroad")
pytest.importorskip("commonroad_dc")

import ltplan  # noqa: E402
from ltplan.commonroad import command, export_scenario, load_commonroad, write_outputs  # noqa: E402
from ltplan.commonroad.check import MAP_GAP_M, checker_verdicts, own_verdicts  # noqa: E402
from ltplan.commonroad.reader import MAX_DEVIATION_M  # noqa: E402
from ltplan.errors import InputError  # noqa: E402
from ltplan.obstacles import TrajectoryObstacle  # noqa: E402
from ltplan.simulation import OUTCOME_COLLISION, OUTCOME_COMPLETED, OUTCOME_GOAL, simulate  # noqa: E402

DATA = Path(__file__).parent / "data" / "commonroad"
HIGHWAY = DATA / "ZAM_LtplanHighway-1_1_T-1.xml"
LANE_CHANGE = DATA / "ZAM_LtplanLaneChange-1_1_T-1.xml"
BLOCKED = DATA / "ZAM_LtplanBlocked-1_1_T-1.xml"


def _maker():
    spec = importlib.util.spec_from_file_location("make_scenarios", DATA / "make_scenarios.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


# ------------------------------------------------------------------------------------------------
# reading
# ------------------------------------------------------------------------------------------------

def test_highway_is_read_with_its_lanes_obstacles_and_goal(caplog):
    with caplog.at_level(logging.WARNING, logger="ltplan.commonroad"):
        sc = ltplan.load_scenario(str(HIGHWAY))
    problem = sc.goal
    n = problem.notes
    assert n["route_lanelets"] == [21, 22] and n["side_lanelets"] == [11, 12, 31, 32]
    # three 3.5 m lanes around the middle one; the noisy boundaries and the smoothed reference
    # move the edges by at most the stated deviation plus the 3 cm noise
    tol = MAX_DEVIATION_M + 0.1
    assert sc.y_right_edge_m == pytest.approx(-5.25, abs=tol) and sc.y_left_edge_m == pytest.approx(5.25, abs=tol)
    assert sc.y_right_edge_m >= -5.25 - 0.1 and sc.y_left_edge_m <= 5.25 + 0.1  # never wider than the road
    assert 0.0 < n["reference_max_deviation_m"] <= MAX_DEVIATION_M
    # the 800 m radius survives the smoothing; the raw (noisy) centre line reads far more curved
    assert n["reference_kappa_max_1pm"] == pytest.approx(1 / 800, rel=0.3)
    assert n["centre_line_kappa_max_1pm"] > 2 * n["reference_kappa_max_1pm"]
    assert sc.y_ref_m == 0.0 and sc.v_ref_mps == 20.0 and sc.duration_s == pytest.approx(25.1)
    assert sc.vehicle_spec == "sedan" and problem.vehicle_id == 2
    names = [o.name for o in sc.obstacles]
    assert names == ["static obstacle 200 (parkedVehicle)", "dynamic obstacle 201 (car)", "dynamic obstacle 202 (car)"]
    assert sc.planner.max_obstacles == 3
    assert any("dynamic obstacle 203" in r.getMessage() and "left out" in r.getMessage() for r in caplog.records)
    static, alongside, ahead = sc.obstacles
    assert static.s0_m - sc.ego_s0_m == pytest.approx(130.0, abs=0.3) and abs(static.y0_m) < 0.1
    assert isinstance(alongside, TrajectoryObstacle) and alongside.y0_m == pytest.approx(-3.5, abs=0.1)
    assert alongside.at(5.0).s0_m - alongside.s0_m == pytest.approx(100.0, abs=0.5)  # 20 m/s along the curve
    assert ahead.present and ahead.at(3.0).present and not ahead.at(3.1).present  # prediction of 30 steps


def test_goal_in_the_adjacent_lane_sets_the_reference_lane():
    sc = ltplan.load_scenario(str(LANE_CHANGE))
    assert sc.y_ref_m == pytest.approx(3.5, abs=0.1)
    assert "lanelet 32" in sc.goal.notes["goal"]


def test_unrepresentable_elements_are_named(tmp_path, caplog):
    mk = _maker()
    # a set-based prediction: warned about, named, left out
    sc, pps = mk.build(obstacles=({"kind": "dynamic", "lane": 0, "s": 60.0, "v": 20.0, "steps": 50,
                                   "set_based": True},), set_based=True)
    path = mk.write(sc, pps, tmp_path / "set_based.xml")
    with caplog.at_level(logging.WARNING, logger="ltplan.commonroad"):
        read = load_commonroad(path)
    assert read.obstacles == ()
    assert any("SetBasedPrediction" in r.getMessage() and "dynamic obstacle 200" in r.getMessage()
               for r in caplog.records)
    # a goal in a lane that is not beside the route (adjacency removed): no lane change reaches it
    sc, pps = mk.build(goal={"lane": 0, "s": 250.0, "half_length": 10.0, "time": (0, 200)})
    far = sc.lanelet_network.find_lanelet_by_id(11)
    far._adj_left, far._adj_left_same_direction = None, None  # right lane no longer beside the route
    mid = sc.lanelet_network.find_lanelet_by_id(21)
    mid._adj_right, mid._adj_right_same_direction = None, None
    for lid in (12, 22):
        sc.lanelet_network.find_lanelet_by_id(lid)._adj_right = None
        sc.lanelet_network.find_lanelet_by_id(lid)._adj_right_same_direction = None
    sc.lanelet_network.find_lanelet_by_id(12)._adj_left = None
    sc.lanelet_network.find_lanelet_by_id(12)._adj_left_same_direction = None
    path = mk.write(sc, pps, tmp_path / "unreachable_goal.xml")
    with pytest.raises(InputError, match="goal lanelet 1[12].*neither on the route"):
        load_commonroad(path)
    from commonroad.scenario.intersection import Intersection, IntersectionIncomingElement

    sc, pps = mk.build()
    sc.lanelet_network.add_intersection(Intersection(500, [IntersectionIncomingElement(501, {21}, successors_straight={22})]))
    path = mk.write(sc, pps, tmp_path / "intersection.xml")
    with pytest.raises(InputError, match="lanelet 21: the route crosses an intersection"):
        load_commonroad(path)
    with pytest.raises(InputError, match="no such file"):
        ltplan.load_scenario(str(tmp_path / "missing.xml"))
    bad = tmp_path / "bad.xml"
    bad.write_text("<notCommonRoad/>")
    with pytest.raises(InputError) as exc:
        ltplan.load_scenario(str(bad))
    assert "\n" not in exc.value.message


# ------------------------------------------------------------------------------------------------
# runs, the checker's verdicts and ltplan's own
# ------------------------------------------------------------------------------------------------

# ("double_track" is the same planner as "new": PlannerConfig canonicalises the name, so a
# "double_track" case would repeat the "new" run step for step)
@pytest.mark.parametrize("model", ["particle", "kinematic", "new"])
def test_highway_runs_collision_free_on_road_to_the_goal_with_every_planner(model, tmp_path):
    sc = ltplan.load_scenario(str(HIGHWAY)).with_planner(model=model)
    log = simulate(sc)
    assert log.outcome == OUTCOME_GOAL, log.outcome
    out = write_outputs(log, sc, tmp_path, "hw", render=(model == "new"))
    cr, own = out["drivability_checker"], out["ltplan"]
    assert cr == {**cr, "collision": False, "off_road": False, "goal_reached": True}
    assert own == {"collision": False, "off_road": False, "goal_reached": True, "off_map": False,
                   "first_off_map_time_s": None}
    assert out["agree"]
    # it passed the parked car in its lane: beside it, the bodies were apart by the buffer at least
    s, y = log.column("s"), log.column("y_e")
    car = sc.obstacles[0]
    at_car = np.argmin(np.abs(s - car.s0_m))
    apart = abs(y[at_car] - car.y0_m) - (car.width_m + sc.vehicle.width_m) / 2
    assert apart >= sc.planner.y_buffer_m - 0.01
    if model == "new":
        assert Path(out["files"]["picture"]).stat().st_size > 10_000


def test_lane_change_goal_is_reached_in_the_left_lane():
    sc = ltplan.load_scenario(str(LANE_CHANGE))
    log = simulate(sc)
    assert log.outcome == OUTCOME_GOAL
    assert log.column("y_e")[-1] == pytest.approx(sc.y_ref_m, abs=0.5)
    assert checker_verdicts(log, sc)["drivability_checker"]["goal_reached"]


def test_collision_fires_in_both_checks_when_no_plan_avoids_the_car():
    sc = ltplan.load_scenario(str(BLOCKED))
    log = simulate(sc)
    assert log.outcome == OUTCOME_COLLISION
    v = checker_verdicts(log, sc)
    assert v["drivability_checker"]["collision"] and v["ltplan"]["collision"] and v["agree"]
    assert v["drivability_checker"]["first_collision_time_s"] < 2.0


def test_off_road_and_missed_goal_fire_in_both_checks():
    """Driving a lane beyond the left edge (the planner told the road is wider): both checks see
    the footprint leave the road; stopping the run early misses the goal in both."""
    sc = ltplan.load_scenario(str(LANE_CHANGE))
    wide = dataclasses.replace(sc, y_left_edge_m=sc.y_left_edge_m + 4.0, y_ref_m=sc.y_left_edge_m + 1.5, goal=None,
                               duration_s=8.0)
    log = simulate(wide)
    assert log.outcome == OUTCOME_COMPLETED
    v = checker_verdicts(log, sc)  # judged on the real road
    assert v["drivability_checker"]["off_road"] and v["ltplan"]["off_road"]
    assert not v["drivability_checker"]["goal_reached"] and not v["ltplan"]["goal_reached"]
    assert own_verdicts(log, wide)["off_road"] is False  # on the widened road it would be on-road


def test_solution_file_and_trajectory_csv_in_the_scenarios_time_base(tmp_path):
    from commonroad.common.solution import CommonRoadSolutionReader

    sc = dataclasses.replace(ltplan.load_scenario(str(LANE_CHANGE)), duration_s=3.0, goal=None)
    log = simulate(sc)
    sc = dataclasses.replace(sc, goal=ltplan.load_scenario(str(LANE_CHANGE)).goal)
    out = write_outputs(log, sc, tmp_path, "lc", render=False)
    sol = CommonRoadSolutionReader.open(out["files"]["solution"])
    traj = sol.planning_problem_solutions[0].trajectory
    assert traj.initial_time_step == 0 and len(traj.state_list) == log.n_steps == 30
    np.testing.assert_allclose([st.position[0] for st in traj.state_list], log.column("x"), atol=1e-3)
    rows = np.genfromtxt(out["files"]["trajectory_csv"], delimiter=",", skip_header=1)
    np.testing.assert_allclose(rows[:, 0], np.arange(30))
    np.testing.assert_allclose(rows[:, 2:4], np.column_stack([log.column("x"), log.column("y")]), atol=1e-5)


def test_import_and_first_plan_in_a_fresh_process():
    """A fresh interpreter reads the scenario and solves its first step (the start-up time against
    the 5 s target is measured by benchmarks/bench_commonroad_start.py, not here)."""
    code = ("import time; t = time.perf_counter(); import numpy as np, ltplan\n"
            "from ltplan.simulation import initial_planner_state\n"
            f"sc = ltplan.load_scenario({str(HIGHWAY)!r})\n"
            "pl = ltplan.Planner(sc.vehicle, sc.planner, sc.solver)\n"
            "x = initial_planner_state(pl.model, sc)\n"
            "r = pl.step(x, np.zeros(pl.model.nu), list(sc.obstacles), sc.road, sc.y_ref_m, sc.v_ref_mps,"
            " sc.ego_bounds(sc.vehicle.width_m))\n"
            "print(time.perf_counter() - t, r.plan.success)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         env={**os.environ})
    assert res.returncode == 0, res.stderr[-500:]
    elapsed, ok = res.stdout.split()[-2:]
    assert ok == "True" and float(elapsed) > 0


# ------------------------------------------------------------------------------------------------
# TOML -> CommonRoad -> ltplan
# ------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name, tol_m", [("paper", 0.02), ("curve", 0.25)])
def test_round_trip_gives_the_same_run(name, tol_m, tmp_path, scenario_run):
    """Both runs with the particle planner at the scenario's N = 25: the planner is not part of the
    round trip (the read-back scenario gets the original's settings), and the particle planner's
    runs differ by as much as the new planner's (paper: 5e-11 m both, curve: 0.05 m and 0.04 m)
    in a third of its time; its run of the original is the session's (conftest.scenario_run)."""
    sc, run = scenario_run(name, "particle")
    parser = argparse.ArgumentParser()
    command.add_arguments(parser)
    assert command.run(parser.parse_args([name, str(tmp_path / f"{name}.xml")])) == 0
    back = ltplan.load_scenario(str(tmp_path / f"{name}.xml")).with_vehicle(sc.vehicle_spec)
    back = dataclasses.replace(back, planner=dataclasses.replace(sc.planner, max_obstacles=back.planner.max_obstacles))
    assert back.duration_s == pytest.approx(sc.duration_s) and back.v_ref_mps == sc.v_ref_mps
    assert len(back.obstacles) == len(sc.obstacles)
    a, b = run.log, simulate(back)
    assert a.outcome == OUTCOME_COMPLETED and b.outcome == OUTCOME_GOAL  # the goal is the run's last step
    assert a.n_steps == b.n_steps
    gap = np.hypot(a.column("x") - b.column("x"), a.column("y") - b.column("y"))
    assert gap.max() < tol_m
    assert np.abs(a.column("speed") - b.column("speed")).max() < 0.2
    v = checker_verdicts(b, back)
    assert v["agree"] and not v["drivability_checker"]["collision"] and not v["drivability_checker"]["off_road"]


def test_export_rejects_bad_arguments(tmp_path):
    parser = argparse.ArgumentParser()
    command.add_arguments(parser)
    with pytest.raises(InputError, match="must end in .xml"):
        command.run(parser.parse_args(["paper", str(tmp_path / "x.txt")]))
    with pytest.raises(InputError, match="--dt"):
        command.run(parser.parse_args(["paper", str(tmp_path / "x.xml"), "--dt", "0"]))
    with pytest.raises(InputError, match="unknown scenario"):
        command.run(parser.parse_args(["nosuch", str(tmp_path / "x.xml")]))
    path = export_scenario(ltplan.load_scenario("paper"), tmp_path / "same.xml", left_direction="same")
    assert load_commonroad(path).goal.notes["side_lanelets"] == [2]


def test_vehicle_ids_map_to_presets_and_a_later_initial_time_step_keeps_the_time_base(tmp_path):
    assert load_commonroad(LANE_CHANGE, vehicle_id=3).vehicle_spec == "van"
    assert load_commonroad(LANE_CHANGE, vehicle_id=1).vehicle_spec == "sedan"
    with pytest.raises(InputError, match="vehicle id"):
        load_commonroad(LANE_CHANGE, vehicle_id=4)
    mk = _maker()
    cr, pps = mk.build(obstacles=({"kind": "dynamic", "lane": 0, "s": 40.0, "v": 20.0, "steps": 200},),
                       goal={"lane": 1, "s": 300.0, "half_length": 10.0, "time": (10, 200)})
    pp = pps.planning_problem_dict[1]
    pp.initial_state.time_step = 10
    path = mk.write(cr, pps, tmp_path / "late.xml")
    sc = load_commonroad(path)
    car = sc.obstacles[0]
    # run time 0 is time step 10: the car has driven 10 steps of its prediction (20 m)
    assert car.s0_m - sc.ego_s0_m == pytest.approx(20.0 + 20.0, abs=0.3)
    assert sc.duration_s == pytest.approx((200 - 10 + 1) * 0.1)
    log = simulate(dataclasses.replace(sc, duration_s=2.0))
    out = write_outputs(log, sc, tmp_path, "late", render=False)
    from commonroad.common.solution import CommonRoadSolutionReader

    traj = CommonRoadSolutionReader.open(out["files"]["solution"]).planning_problem_solutions[0].trajectory
    assert traj.initial_time_step == 10 and traj.state_list[-1].time_step == 10 + log.n_steps - 1
    assert not out["drivability_checker"]["collision"] and out["agree"]


def test_goal_in_the_opposite_lane_is_an_error(tmp_path):
    from commonroad.common.file_reader import CommonRoadFileReader
    from commonroad.common.util import Interval
    from commonroad.geometry.shape import Rectangle
    from commonroad.planning.goal import GoalRegion
    from commonroad.scenario.state import CustomState

    path = export_scenario(ltplan.load_scenario("paper"), tmp_path / "paper.xml")
    cr, pps = CommonRoadFileReader(str(path)).open()
    pp = pps.planning_problem_dict[1]
    pp.goal = GoalRegion([CustomState(position=Rectangle(20.0, 3.0, center=np.array([300.0, 3.5])),
                                      time_step=Interval(0, 200))])
    out = _maker().write(cr, pps, tmp_path / "opposite_goal.xml")
    with pytest.raises(InputError, match="goal lanelet 2.*opposite lane"):
        load_commonroad(out)


def test_a_run_past_the_end_of_the_lanelets_is_off_map_and_fails_ltplan_run(tmp_path, capsys):
    """A goal whose time window opens after the ego has passed it: the run goes on past the end of
    the 450 m road. The checker's boundary, open at that end, does not see it; ltplan's off-map
    verdict does, at the step the footprint's front passes the end, and ``ltplan run`` fails."""
    from ltplan.cli import main

    mk = _maker()
    cr, pps = mk.build(goal={"lane": 1, "s": 330.0, "half_length": 10.0, "time": (240, 250)})
    path = mk.write(cr, pps, tmp_path / "late_goal.xml")
    assert main(["run", str(path), "--planner", "particle", "--out", str(tmp_path), "--no-plots"]) == 1
    printed = capsys.readouterr().out
    assert "goal reached NO" in printed and "leaves the scenario's lanelets" in printed
    (summary_path,) = tmp_path.glob("*_summary.json")
    verdict = json.loads(summary_path.read_text())["commonroad"]
    assert not verdict["drivability_checker"]["off_road"] and verdict["ltplan"]["off_map"]
    assert not verdict["ltplan"]["off_road"]  # laterally it stayed within the road edges
    (traj_csv,) = tmp_path.glob("*_commonroad.csv")
    rows = np.genfromtxt(traj_csv, delimiter=",", skip_header=1)
    net = cr.lanelet_network
    end = [ll for ll in net.lanelets if not ll.successor and ll.lanelet_id // 10 == 2][0]  # the ego lane's last lanelet
    end_point, end_dir = end.center_vertices[-1], end.center_vertices[-1] - end.center_vertices[-2]
    ahead = (rows[:, 2:4] - end_point) @ (end_dir / np.linalg.norm(end_dir))  # centre's distance past the end [m]
    k = int(round(verdict["ltplan"]["first_off_map_time_s"] / 0.1))
    half = 0.5 * ltplan.load_scenario(str(path)).vehicle.length_m
    # the first step whose front is past the end (plus the union's widening) is the verdict's
    assert ahead[k - 1] + half <= MAP_GAP_M < ahead[k] + half
