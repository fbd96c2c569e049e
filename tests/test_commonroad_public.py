"""A public CommonRoad benchmark through ltplan: ``USA_US101-1_1_T-1`` (NGSIM US 101, format
2020a; tests/data/commonroad/public/, origin and licence in its README).

The scenario is a lane change on a six-lane freeway between two recorded cars: the ego starts in
lanelet 536 at 13.7 m/s, the goal is the lane to its left (534) at time steps 45-75, where one
car drives 8.7 m ahead of the ego and another 19.8 m behind it.

The expected values are derived here from the file itself (commonroad-io's objects and shapely
geometry, independent of ltplan's road and Frenet frame), and the drivability checker's verdicts
are compared with an independent check of the same driven trajectory: ego rectangle against the
recorded cars' rectangles (collision), against the lanelets' union (off road) and the goal
conditions one by one (goal).
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import json
import logging
import re
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")  # protobuf descriptors in commonroad-io
pytest.importorskip("commonroad")
pytest.importorskip("commonroad_dc")

from shapely import affinity  # noqa: E402  (a commonroad-io dependency)
from shapely.geometry import LineString, Point, Polygon  # noqa: E402
from shapely.ops import unary_union  # noqa: E402

import ltplan  # noqa: E402
from ltplan.cli import main  # noqa: E402
from ltplan.commonroad.check import checker_verdicts  # noqa: E402
from ltplan.commonroad.reader import MAX_DEVIATION_M  # noqa: E402
from ltplan.simulation import OUTCOME_COMPLETED, OUTCOME_GOAL, OUTCOME_ROAD_END, simulate  # noqa: E402

PUBLIC = Path(__file__).parent / "data" / "commonroad" / "public"
US101 = PUBLIC / "USA_US101-1_1_T-1.xml"
ZAM = PUBLIC / "ZAM_Tutorial-1_2_T-1.xml"
#: Gap allowed between neighbouring lanelets in the lanelets' union (their shared boundaries are
#: digitised separately and differ by up to 3 cm in this file) [m].
UNION_GAP_M = 0.05


@pytest.fixture(scope="module")
def cr():
    """The file as commonroad-io reads it: (scenario, planning problem)."""
    from commonroad.common.file_reader import CommonRoadFileReader

    scenario, pps = CommonRoadFileReader(str(US101)).open()
    (pp,) = pps.planning_problem_dict.values()
    return scenario, pp


# ------------------------------------------------------------------------------------------------
# an independent judge of a driven trajectory
# ------------------------------------------------------------------------------------------------

def _rect(x: float, y: float, heading: float, length: float, width: float) -> Polygon:
    box = Polygon([(-length / 2, -width / 2), (length / 2, -width / 2), (length / 2, width / 2),
                   (-length / 2, width / 2)])
    return affinity.translate(affinity.rotate(box, heading, use_radians=True, origin=(0, 0)), x, y)


def _in(value: float, interval) -> bool:
    return float(interval.start) <= value <= float(interval.end)


def independent_verdicts(states: list[dict], cr_scenario, pp, length: float, width: float) -> dict:
    """Collision, off-road and goal verdicts of ``states`` (``time_step``, ``x``, ``y``,
    ``heading``, ``speed``) by plain geometry on the file's own objects."""
    net = cr_scenario.lanelet_network
    road = unary_union([ll.polygon.shapely_object for ll in net.lanelets]).buffer(UNION_GAP_M)
    goal = pp.goal.state_list[0]
    goal_area = unary_union([net.find_lanelet_by_id(lid).polygon.shapely_object
                             for ids in pp.goal.lanelets_of_goal_position.values() for lid in ids])
    first_hit, off, reached, clearance = {}, [], [], {}
    for st in states:
        k = int(st["time_step"])
        ego = _rect(st["x"], st["y"], st["heading"], length, width)
        for ob in cr_scenario.dynamic_obstacles:
            o = ob.state_at_time(k)
            if o is None:
                continue
            car = _rect(o.position[0], o.position[1], o.orientation, ob.obstacle_shape.length, ob.obstacle_shape.width)
            clearance[ob.obstacle_id] = min(clearance.get(ob.obstacle_id, np.inf), ego.distance(car))
            if ego.intersects(car):
                first_hit.setdefault(ob.obstacle_id, k)
        if not road.contains(ego):
            off.append(k)
        heading = float(np.arctan2(np.sin(st["heading"]), np.cos(st["heading"])))
        if (_in(k, goal.time_step) and _in(st["speed"], goal.velocity) and _in(heading, goal.orientation)
                and goal_area.contains(Point(st["x"], st["y"]))):
            reached.append(k)
    return {"first_hit": first_hit, "off_road_steps": off, "goal_steps": reached, "clearance": clearance}


def _log_states(log, dt: float) -> list[dict]:
    return [{"time_step": int(round(r["t"] / dt)), "x": r["x"], "y": r["y"], "heading": r["heading"],
             "speed": r["speed"]} for r in log.rows]


def _csv_states(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))[1:]
    keys = ("time_step", "t", "x", "y", "heading", "speed")
    return [{k: float(v) for k, v in zip(keys, row)} for row in rows]


# ------------------------------------------------------------------------------------------------
# the file and how it is read
# ------------------------------------------------------------------------------------------------

def _readme_size_and_digest(path: Path) -> tuple[int, str]:
    """The size [bytes] and SHA-256 the folder's README records in the section of ``path``
    (the section that opens with the file's name)."""
    readme = (PUBLIC / "README.md").read_text(encoding="utf-8")
    (section,) = [s for s in re.split(r"^# ", readme, flags=re.M) if f"\n`{path.name}` is " in s]
    ((size, digest),) = re.findall(r"\| size, SHA-256 \| (\d+) bytes, `([0-9a-f]{64})` \|", section)
    return int(size), digest


@pytest.mark.parametrize("path", [US101, ZAM], ids=lambda p: p.stem)
def test_public_files_are_the_unmodified_originals(path):
    size, digest = _readme_size_and_digest(path)
    data = path.read_bytes()
    assert len(data) == size and hashlib.sha256(data).hexdigest() == digest


def test_us101_is_the_benchmark(cr):
    head = US101.read_text(encoding="utf-8")[:600]
    assert 'benchmarkID="USA_US101-1_1_T-1"' in head and 'commonRoadVersion="2020a"' in head
    scenario, pp = cr
    assert len(scenario.lanelet_network.lanelets) == 6 and len(scenario.dynamic_obstacles) == 2
    assert not scenario.static_obstacles and pp.planning_problem_id == 482


def test_us101_is_read_as_a_lane_change_between_two_recorded_cars(cr, caplog):
    scenario, pp = cr
    net = scenario.lanelet_network
    with caplog.at_level(logging.WARNING, logger="ltplan.commonroad"):
        sc = ltplan.load_scenario(str(US101))
    assert not [r for r in caplog.records if r.name == "ltplan.commonroad"]  # nothing left out or guessed
    notes = sc.goal.notes
    # the route is the lanelet the start lies on (no predecessors, no successors in this file)
    (start,) = net.find_lanelet_by_position([pp.initial_state.position])[0]
    assert notes["route_lanelets"] == [start]
    centre = LineString(net.find_lanelet_by_id(start).center_vertices)
    assert 0.0 < notes["reference_max_deviation_m"] <= MAX_DEVIATION_M  # recorded, noisy centre line
    # the goal lanelet is the start's left neighbour: the reference lane is its centre line
    (goal_id,) = {lid for ids in pp.goal.lanelets_of_goal_position.values() for lid in ids}
    assert net.find_lanelet_by_id(start).adj_left == goal_id
    goal_ll = net.find_lanelet_by_id(goal_id)
    offset = np.median([centre.distance(Point(v)) for v in goal_ll.center_vertices])
    assert sc.y_ref_m == pytest.approx(offset, abs=0.05)
    # road edges: the outer boundaries of the leftmost (the goal) and the rightmost lanelet
    rightmost = net.find_lanelet_by_id(start)
    while rightmost.adj_right is not None:
        rightmost = net.find_lanelet_by_id(rightmost.adj_right)
    left = min(centre.distance(Point(v)) for v in goal_ll.left_vertices)
    right = min(centre.distance(Point(v)) for v in rightmost.right_vertices)
    assert sc.y_left_edge_m == pytest.approx(left, abs=MAX_DEVIATION_M)
    assert sc.y_right_edge_m == pytest.approx(-right, abs=MAX_DEVIATION_M)
    # speed and duration from the goal's intervals
    goal = pp.goal.state_list[0]
    assert sc.v_ref_mps == pytest.approx(0.5 * (goal.velocity.start + goal.velocity.end))
    assert sc.duration_s == pytest.approx((goal.time_step.end - pp.initial_state.time_step + 1) * scenario.dt)
    assert sc.ego_speed_mps == pytest.approx(pp.initial_state.velocity)
    x0, y0, _ = sc.road.to_cartesian(sc.ego_s0_m, sc.ego_y0_m, 0.0)
    assert np.hypot(x0 - pp.initial_state.position[0], y0 - pp.initial_state.position[1]) < 1e-3
    # both recorded cars kept, where the file puts them, and gone once their recording ends
    assert [o.name for o in sc.obstacles] == [f"dynamic obstacle {ob.obstacle_id} ({ob.obstacle_type.value})"
                                              for ob in scenario.dynamic_obstacles]
    for ob, mine in zip(scenario.dynamic_obstacles, sc.obstacles):
        x, y, _ = sc.road.to_cartesian(mine.s0_m, mine.y0_m, 0.0)
        assert np.hypot(x - ob.initial_state.position[0], y - ob.initial_state.position[1]) < 1e-3
        last = ob.prediction.final_time_step * scenario.dt
        assert mine.at(last).present and not mine.at(last + scenario.dt).present
    assert sc.planner.max_obstacles == 2


# ------------------------------------------------------------------------------------------------
# ltplan run
# ------------------------------------------------------------------------------------------------

def test_ltplan_run_drives_the_us101_lane_change_to_the_goal(cr, tmp_path, capsys):
    """``ltplan run USA_US101-1_1_T-1.xml`` with the scenario's planner (the double-track "new"
    planner): goal reached, and the checker's verdicts are the independent check's."""
    scenario, pp = cr
    assert main(["run", str(US101), "--out", str(tmp_path), "--no-plots"]) == 0
    printed = capsys.readouterr().out
    assert "outcome: goal reached" in printed
    assert "CommonRoad drivability checker: collision no, off road no, goal reached yes" in printed
    (summary_path,) = tmp_path.glob("*_summary.json")
    summary = json.loads(summary_path.read_text())
    assert summary["outcome"] == OUTCOME_GOAL and summary["planner"] == "double_track"
    verdict = summary["commonroad"]
    assert verdict["warnings"] == [] and verdict["agree"]
    (traj_csv,) = tmp_path.glob("*_commonroad.csv")
    states = _csv_states(traj_csv)
    veh = ltplan.load_scenario(str(US101)).vehicle
    mine = independent_verdicts(states, scenario, pp, veh.length_m, veh.width_m)
    cr_v = verdict["drivability_checker"]
    assert cr_v["collision"] is bool(mine["first_hit"]) is False
    assert cr_v["off_road"] is bool(mine["off_road_steps"]) is verdict["ltplan"]["off_map"] is False
    assert cr_v["goal_reached"] is True and verdict["ltplan"]["goal_reached"] is True
    # the run ends at the first state in the goal region, which the goal's own conditions confirm
    assert mine["goal_steps"] == [states[-1]["time_step"]]
    assert states[-1]["time_step"] >= pp.goal.state_list[0].time_step.start
    assert cr_v["time_steps_checked"] == len(states) == summary["steps"]
    # ltplan's exact clearances are the rectangles' distances
    np.testing.assert_allclose(summary["min_clearance_m"],
                               [mine["clearance"][ob.obstacle_id] for ob in scenario.dynamic_obstacles], atol=0.05)


@pytest.mark.parametrize("v_ref, hit", [(8.0, "behind"), (20.0, "ahead")])
def test_the_checker_sees_the_collision_of_a_planner_blind_to_the_cars(cr, v_ref, hit):
    """Told there are no cars, the planner changes lanes anyway: too slow it is hit by the car
    behind, too fast it hits the car ahead; the checker names the same first time step as the
    independent check. The fast run also drives past the end of the mapped lanelets (164 m
    long): the checker's road boundary, open at that end, does not see it; ltplan's off-map
    check sees it at the independent check's first step."""
    scenario, pp = cr
    sc = ltplan.load_scenario(str(US101))
    blind = dataclasses.replace(sc, obstacles=(), goal=None, v_ref_mps=v_ref,
                                planner=dataclasses.replace(sc.planner, model="particle", max_obstacles=0))
    log = simulate(blind)
    # the fast run reaches the end of the reference path (the mapped road's end) and stops there
    assert log.outcome == (OUTCOME_ROAD_END if hit == "ahead" else OUTCOME_COMPLETED)
    v = checker_verdicts(log, sc)  # judged on the real scenario
    mine = independent_verdicts(_log_states(log, scenario.dt), scenario, pp, sc.vehicle.length_m, sc.vehicle.width_m)
    ego_x = pp.initial_state.position[0]
    culprit = {ob.obstacle_id for ob in scenario.dynamic_obstacles
               if (ob.initial_state.position[0] > ego_x) == (hit == "ahead")}
    assert set(mine["first_hit"]) == culprit
    assert v["drivability_checker"]["collision"]
    first = min(mine["first_hit"].values()) * scenario.dt
    assert v["drivability_checker"]["first_collision_time_s"] == pytest.approx(first)
    assert not v["drivability_checker"]["off_road"]  # a contour, open where the lanelets end
    own = v["ltplan"]
    if mine["off_road_steps"]:
        assert own["off_map"] and own["first_off_map_time_s"] == pytest.approx(mine["off_road_steps"][0] * scenario.dt)
        end_x = max(ll.center_vertices[-1][0] for ll in scenario.lanelet_network.lanelets)
        k = mine["off_road_steps"][0]
        front = [r["x"] + 0.5 * sc.vehicle.length_m for r in log.rows]  # heading ~ 0 here
        assert front[k] > end_x - UNION_GAP_M and front[k - 1] <= end_x + UNION_GAP_M
    else:
        assert not own["off_map"]
    assert bool(mine["off_road_steps"]) == (hit == "ahead")


@pytest.mark.slow
@pytest.mark.parametrize("args", [["--planner", "particle"], ["--planner", "kinematic"], ["--plant", "8dof"],
                                  ["--a-y-max-g", "0.3"]])
def test_every_planner_and_the_closed_loop_reach_the_us101_goal(cr, args, tmp_path):
    scenario, pp = cr
    assert main(["run", str(US101), "--out", str(tmp_path), "--no-plots", *args]) == 0
    (summary_path,) = tmp_path.glob("*_summary.json")
    summary = json.loads(summary_path.read_text())
    assert summary["outcome"] == OUTCOME_GOAL
    (traj_csv,) = tmp_path.glob("*_commonroad.csv")
    veh = ltplan.load_scenario(str(US101)).vehicle
    mine = independent_verdicts(_csv_states(traj_csv), scenario, pp, veh.length_m, veh.width_m)
    cr_v = summary["commonroad"]["drivability_checker"]
    assert cr_v["collision"] is bool(mine["first_hit"]) is False
    assert cr_v["off_road"] is bool(mine["off_road_steps"]) is False
    assert cr_v["goal_reached"] and mine["goal_steps"]
    if "--a-y-max-g" in args:
        assert summary["max_abs_lat_acc_g"] <= 0.3 + 1e-3


@pytest.mark.slow
def test_full_duration_run_passes_through_the_goal_and_outlives_the_recordings(cr):
    """Not stopped at the goal, the run drives all 7.6 s: past the end of both recordings
    (6.0 s), collision-free and on the road, through the goal region."""
    scenario, pp = cr
    sc = ltplan.load_scenario(str(US101))
    log = simulate(dataclasses.replace(sc, goal=None))
    assert log.outcome == OUTCOME_COMPLETED and log.n_steps == round(sc.duration_s / scenario.dt)
    v = checker_verdicts(log, sc)
    mine = independent_verdicts(_log_states(log, scenario.dt), scenario, pp, sc.vehicle.length_m, sc.vehicle.width_m)
    assert not v["drivability_checker"]["collision"] and not mine["first_hit"]
    assert not v["drivability_checker"]["off_road"] and not mine["off_road_steps"] and not v["ltplan"]["off_map"]
    assert v["drivability_checker"]["goal_reached"] and v["ltplan"]["goal_reached"] and mine["goal_steps"]
    assert log.rows[-1]["t"] > max(ob.prediction.final_time_step for ob in scenario.dynamic_obstacles) * scenario.dt
