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
from ltplan.obstacles import TrajectoryObstacle  # noqa: E402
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
        parked = [(ob, ob.initial_state) for ob in cr_scenario.static_obstacles]
        for ob, o in parked + [(ob, ob.state_at_time(k)) for ob in cr_scenario.dynamic_obstacles]:
            if o is None:
                continue
            shape = ob.obstacle_shape  # rectangles centred on the state's position in these files
            assert np.allclose(shape.center, 0.0) and shape.orientation == 0.0
            car = _rect(o.position[0], o.position[1], o.orientation, shape.length, shape.width)
            clearance[ob.obstacle_id] = min(clearance.get(ob.obstacle_id, np.inf), ego.distance(car))
            if ego.intersects(car):
                first_hit.setdefault(ob.obstacle_id, k)
        if not road.contains(ego):
            off.append(k)
        heading = float(np.arctan2(np.sin(st["heading"]), np.cos(st["heading"])))
        conditions = [_in(k, goal.time_step), goal_area.contains(Point(st["x"], st["y"]))]
        if getattr(goal, "velocity", None) is not None:
            conditions.append(_in(st["speed"], goal.velocity))
        if getattr(goal, "orientation", None) is not None:
            conditions.append(_in(heading, goal.orientation))
        if all(conditions):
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


# ------------------------------------------------------------------------------------------------
# ZAM_Tutorial-1_2_T-1: a parked car and two moving cars on a straight three-lane road
# ------------------------------------------------------------------------------------------------

def _opposite_flags_text() -> str:
    """The tutorial file with lanelets 1 and 2 marked as opposite-direction neighbours (as an
    older upstream version marks them), although their bounds run the same way."""
    text = ZAM.read_text(encoding="utf-8")
    for same in ('<adjacentLeft ref="2" drivingDir="same"/>', '<adjacentRight ref="1" drivingDir="same"/>'):
        assert text.count(same) == 1
        text = text.replace(same, same.replace('"same"', '"opposite"'))
    return text


@pytest.fixture(scope="module")
def zam():
    """The tutorial file as commonroad-io reads it: (scenario, planning problem)."""
    from commonroad.common.file_reader import CommonRoadFileReader

    scenario, pps = CommonRoadFileReader(str(ZAM)).open()
    (pp,) = pps.planning_problem_dict.values()
    return scenario, pp


def _goal_along_the_route(scenario, pp) -> bool:
    """Whether the goal lanelet is the start's lanelet or one of its successors (the reader's
    route), from the file alone."""
    net = scenario.lanelet_network
    (start,) = net.find_lanelet_by_position([pp.initial_state.position])[0]
    route, todo = set(), [start]
    while todo:
        lid = todo.pop()
        if lid not in route:
            route.add(lid)
            todo.extend(net.find_lanelet_by_id(lid).successor)
    goal = {lid for ids in pp.goal.lanelets_of_goal_position.values() for lid in ids}
    return bool(goal & route)


def test_zam_is_read_with_its_parked_car_and_two_moving_cars(zam, caplog):
    scenario, pp = zam
    assert len(scenario.lanelet_network.lanelets) == 3 and pp.planning_problem_id == 100
    with caplog.at_level(logging.WARNING, logger="ltplan.commonroad"):
        sc = ltplan.load_scenario(str(ZAM))
    assert not [r for r in caplog.records if r.name == "ltplan.commonroad"]  # nothing left out, no flag repaired
    static = [o for o in sc.obstacles if not isinstance(o, TrajectoryObstacle)]
    moving = [o for o in sc.obstacles if isinstance(o, TrajectoryObstacle)]
    assert len(static) == len(scenario.static_obstacles) == 1
    assert len(moving) == len(scenario.dynamic_obstacles) == 2
    assert [o.name for o in static] == [f"static obstacle {ob.obstacle_id} ({ob.obstacle_type.value})"
                                        for ob in scenario.static_obstacles]
    assert [o.name for o in moving] == [f"dynamic obstacle {ob.obstacle_id} ({ob.obstacle_type.value})"
                                        for ob in scenario.dynamic_obstacles]
    for ob, mine in zip([*scenario.static_obstacles, *scenario.dynamic_obstacles], [*static, *moving]):
        x, y, _ = sc.road.to_cartesian(mine.s0_m, mine.y0_m, 0.0)
        assert np.hypot(x - ob.initial_state.position[0], y - ob.initial_state.position[1]) < 1e-3
    # the parked car stands at 0.02 rad to the (straight, x-aligned) lane: ltplan's box covers
    # its turned rectangle, no more (shapely's bounds of the turned rectangle)
    (parked,) = scenario.static_obstacles
    st, shape = parked.initial_state, parked.obstacle_shape
    xmin, ymin, xmax, ymax = _rect(*st.position, st.orientation, shape.length, shape.width).bounds
    assert static[0].length_m == pytest.approx(xmax - xmin, abs=1e-6)
    assert static[0].width_m == pytest.approx(ymax - ymin, abs=1e-6) and static[0].width_m > shape.width + 0.08
    # the moving cars disappear when their recordings end
    for ob, mine in zip(scenario.dynamic_obstacles, moving):
        last = ob.prediction.final_time_step * scenario.dt
        assert mine.at(last).present and not mine.at(last + scenario.dt).present
    # three 3.5 m lanes, the ego in the rightmost; the goal is its own lanelet
    assert sc.y_right_edge_m == pytest.approx(-1.75, abs=1e-6) and sc.y_left_edge_m == pytest.approx(8.75, abs=1e-6)
    assert sc.goal.notes["route_lanelets"] == [1] and sc.y_ref_m == 0.0
    assert sc.duration_s == pytest.approx((pp.goal.state_list[0].time_step.end + 1) * scenario.dt)


def test_ltplan_run_drives_the_zam_tutorial_past_the_parked_car_to_the_goal(zam, tmp_path, capsys):
    """``ltplan run ZAM_Tutorial-1_2_T-1.xml`` with the default (double-track) planner: the
    checker's collision and goal verdicts are ltplan's and the independent check's."""
    scenario, pp = zam
    assert main(["run", str(ZAM), "--out", str(tmp_path), "--no-plots"]) == 0
    printed = capsys.readouterr().out
    (summary_path,) = tmp_path.glob("*_summary.json")
    summary = json.loads(summary_path.read_text())
    verdict = summary["commonroad"]
    cr_v = verdict["drivability_checker"]
    (traj_csv,) = tmp_path.glob("*_commonroad.csv")
    states = _csv_states(traj_csv)
    veh = ltplan.load_scenario(str(ZAM)).vehicle
    mine = independent_verdicts(states, scenario, pp, veh.length_m, veh.width_m)
    assert verdict["warnings"] == [] and verdict["agree"]
    assert cr_v["collision"] is verdict["ltplan"]["collision"] is bool(mine["first_hit"]) is False
    assert cr_v["off_road"] is bool(mine["off_road_steps"]) is verdict["ltplan"]["off_map"] is False
    assert cr_v["road_boundary"].startswith("built") and cr_v["adjacency_repaired"] == []
    along = _goal_along_the_route(scenario, pp)
    assert along  # this file's goal is the start's own lanelet
    assert summary["outcome"] == (OUTCOME_GOAL if along else summary["outcome"])
    assert cr_v["goal_reached"] is verdict["ltplan"]["goal_reached"] is bool(mine["goal_steps"]) is along
    assert "outcome: goal reached" in printed
    assert mine["goal_steps"] == [states[-1]["time_step"]] == [pp.goal.state_list[0].time_step.start]
    # clearances: ltplan's (continuous time, the parked car's box, up to the end of the last
    # step: one step past the last logged state) against the rectangles' distances at the logged
    # states: never larger, and smaller by at most what the relative speed covers in one step
    v_ego = np.array([st["speed"] for st in states])
    bounds = [(ob, 0.0) for ob in scenario.static_obstacles]  # passed sideways: a constant lateral gap
    for ob in scenario.dynamic_obstacles:
        v_ob = np.array([st.velocity for st in [ob.initial_state, *ob.prediction.trajectory.state_list]])
        bounds.append((ob, max(v_ego.max() - v_ob.min(), v_ob.max() - v_ego.min()) * scenario.dt))
    for (ob, slack), theirs in zip(bounds, summary["min_clearance_m"]):
        assert mine["clearance"][ob.obstacle_id] - slack - 0.02 <= theirs <= mine["clearance"][ob.obstacle_id] + 0.02


def test_sent_into_the_parked_cars_lane_the_planner_keeps_clear_and_a_blind_one_hits_it(zam):
    """Reference lane = the parked car's lane: the planner passes the car before it moves over;
    told there are no obstacles it drives into the car, at the time step the independent check
    names, and only the checker (judging the real scenario) sees it."""
    scenario, pp = zam
    sc = ltplan.load_scenario(str(ZAM))
    (parked,) = scenario.static_obstacles
    _, y_parked = (float(v) for v in sc.road.to_frenet(*parked.initial_state.position))
    lane = dataclasses.replace(sc, y_ref_m=y_parked, goal=None)
    log = simulate(lane)
    v = checker_verdicts(log, sc)
    mine = independent_verdicts(_log_states(log, scenario.dt), scenario, pp, sc.vehicle.length_m, sc.vehicle.width_m)
    assert log.outcome == OUTCOME_COMPLETED and not log.collided
    assert v["drivability_checker"]["collision"] is v["ltplan"]["collision"] is bool(mine["first_hit"]) is False
    assert not v["drivability_checker"]["off_road"] and not mine["off_road_steps"]
    assert 0.0 < mine["clearance"][parked.obstacle_id] < 1.0  # it passed close by
    assert log.rows[-1]["y_e"] == pytest.approx(y_parked, abs=0.3)  # and then took the lane
    blind = dataclasses.replace(lane, obstacles=(), planner=dataclasses.replace(sc.planner, model="particle",
                                                                                max_obstacles=0))
    log = simulate(blind)
    v = checker_verdicts(log, sc)
    mine = independent_verdicts(_log_states(log, scenario.dt), scenario, pp, sc.vehicle.length_m, sc.vehicle.width_m)
    assert set(mine["first_hit"]) == {parked.obstacle_id} and v["drivability_checker"]["collision"]
    assert v["drivability_checker"]["first_collision_time_s"] == pytest.approx(
        mine["first_hit"][parked.obstacle_id] * scenario.dt)


def test_contradicted_direction_flags_are_found_and_repaired_in_a_copy(tmp_path):
    from commonroad.common.file_reader import CommonRoadFileReader

    from ltplan.commonroad.adjacency import adjacency_contradictions, repaired_copy, repair_warning

    path = tmp_path / "opposite.xml"
    path.write_text(_opposite_flags_text(), encoding="utf-8")
    scenario, _ = CommonRoadFileReader(str(path)).open()
    found = adjacency_contradictions(scenario.lanelet_network)
    assert {(c.lanelet_id, c.side, c.neighbour_id, c.marked_same) for c in found} == {(1, "left", 2, False),
                                                                                     (2, "right", 1, False)}
    assert all(c.mean_cosine == pytest.approx(1.0) for c in found)
    line = repair_warning(found)
    assert "\n" not in line and "lanelet 1's left neighbour 2" in line and "lanelet 2's right neighbour 1" in line
    fixed = repaired_copy(scenario, found)
    assert fixed is not scenario and adjacency_contradictions(fixed.lanelet_network) == []
    assert fixed.lanelet_network.find_lanelet_by_id(1).adj_left_same_direction is True
    assert scenario.lanelet_network.find_lanelet_by_id(1).adj_left_same_direction is False  # original kept
    # the shipped file, US 101 and an exported genuine opposite lane are left alone
    for clean in (ZAM, US101):
        sc, _ = CommonRoadFileReader(str(clean)).open()
        assert adjacency_contradictions(sc.lanelet_network) == [] and repaired_copy(sc) is sc
    from ltplan.commonroad import export_scenario

    exported = export_scenario(ltplan.load_scenario("paper"), tmp_path / "paper.xml", left_direction="opposite")
    sc, _ = CommonRoadFileReader(str(exported)).open()
    assert adjacency_contradictions(sc.lanelet_network) == []
    ego_lane = next(ll for ll in sc.lanelet_network.lanelets if ll.adj_left is not None and ll.adj_right is None)
    ego_lane.adj_left_same_direction = True  # now wrongly "same"
    (c,) = [c for c in adjacency_contradictions(sc.lanelet_network) if c.lanelet_id == ego_lane.lanelet_id]
    assert c.marked_same and c.mean_cosine == pytest.approx(-1.0)


def test_ltplan_run_repairs_contradicted_flags_and_says_so(tmp_path):
    """With the flags that made the checker's road boundary run without end, ``ltplan run``
    finishes: one warning line (stderr and summary) names the repaired flags; the verdicts are
    those of the unmodified file."""
    import os
    import subprocess
    import sys

    path = tmp_path / "ZAM_opposite.xml"
    path.write_text(_opposite_flags_text(), encoding="utf-8")
    src = Path(ltplan.__file__).resolve().parents[1]  # the ltplan under test, in a fresh interpreter
    res = subprocess.run([sys.executable, "-m", "ltplan.cli", "run", str(path), "--out", str(tmp_path / "out"),
                          "--no-plots", "--planner", "particle"], capture_output=True, text=True, timeout=120,
                         env={**os.environ, "PYTHONPATH": str(src)})
    assert res.returncode == 0, res.stderr[-2000:]
    err = res.stderr
    (summary_path,) = (tmp_path / "out").glob("*_summary.json")
    verdict = json.loads(summary_path.read_text())["commonroad"]
    (line,) = [w for w in verdict["warnings"] if "direction flags" in w]
    assert "lanelet 1's left neighbour 2 is marked opposite-direction" in line and line in err
    cr_v = verdict["drivability_checker"]
    assert len(cr_v["adjacency_repaired"]) == 2 and cr_v["road_boundary"].startswith("built")
    assert cr_v["off_road"] is False and cr_v["collision"] is False and cr_v["goal_reached"] is True


def test_the_time_limit_ends_a_road_boundary_construction_that_does_not_return(tmp_path):
    import multiprocessing
    import time

    from commonroad.common.file_reader import CommonRoadFileReader

    from ltplan.commonroad.check import off_road_within

    path = tmp_path / "opposite.xml"
    path.write_text(_opposite_flags_text(), encoding="utf-8")
    scenario, _ = CommonRoadFileReader(str(path)).open()  # not repaired: the construction does not end
    t0 = time.perf_counter()
    off, note = off_road_within(scenario, np.array([[15.0, 0.0, 0.0]]), 4.5, 1.8, timeout_s=1.0)
    assert off is None and note == "unavailable: road boundary construction exceeded 1 s"
    assert time.perf_counter() - t0 < 5.0 and multiprocessing.active_children() == []


def test_past_the_time_limit_the_off_road_verdict_is_unavailable_and_the_run_still_ends(tmp_path, monkeypatch,
                                                                                        caplog, capsys):
    import time

    from ltplan.commonroad import check

    monkeypatch.setattr(check, "_off_road_indices", lambda *args: time.sleep(60))  # a construction that hangs
    monkeypatch.setenv(check.TIMEOUT_ENV, "0.5")
    with caplog.at_level(logging.WARNING, logger="ltplan.commonroad"):  # (stderr outside pytest)
        assert main(["run", str(ZAM), "--out", str(tmp_path), "--no-plots", "--planner", "particle"]) == 0
    logged = [r.getMessage() for r in caplog.records if r.name == "ltplan.commonroad"]
    summary = json.loads(next(tmp_path.glob("*_summary.json")).read_text())
    cr_v = summary["commonroad"]["drivability_checker"]
    assert cr_v["off_road"] is None
    assert cr_v["road_boundary"] == "unavailable: road boundary construction exceeded 0.5 s"
    assert cr_v["collision"] is False and cr_v["goal_reached"] is True and summary["outcome"] == OUTCOME_GOAL
    line = "the drivability checker's off-road verdict is unavailable: road boundary construction exceeded 0.5 s"
    assert line in summary["commonroad"]["warnings"] and logged == [f"{ZAM}: {line}"]
    assert "CommonRoad drivability checker: collision no, off road unavailable, goal reached yes" in capsys.readouterr().out


@pytest.mark.parametrize("value", ["0", "-3", "soon", "inf"])
def test_a_bad_time_limit_is_one_clear_message(value, tmp_path, monkeypatch, capsys):
    from ltplan.commonroad.check import TIMEOUT_ENV

    monkeypatch.setenv(TIMEOUT_ENV, value)
    assert main(["run", str(ZAM), "--out", str(tmp_path), "--no-plots"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and TIMEOUT_ENV in err and "must be a number of seconds > 0" in err
    assert not list(tmp_path.glob("*_summary.json"))  # refused before the run


@pytest.mark.slow
@pytest.mark.parametrize("args", [["--planner", "particle"], ["--planner", "kinematic"], ["--plant", "8dof"]])
def test_every_planner_and_the_closed_loop_drive_the_zam_tutorial(zam, args, tmp_path):
    scenario, pp = zam
    assert main(["run", str(ZAM), "--out", str(tmp_path), "--no-plots", *args]) == 0
    summary = json.loads(next(tmp_path.glob("*_summary.json")).read_text())
    veh = ltplan.load_scenario(str(ZAM)).vehicle
    mine = independent_verdicts(_csv_states(next(tmp_path.glob("*_commonroad.csv"))), scenario, pp,
                                veh.length_m, veh.width_m)
    cr_v = summary["commonroad"]["drivability_checker"]
    assert cr_v["collision"] is summary["commonroad"]["ltplan"]["collision"] is bool(mine["first_hit"]) is False
    assert cr_v["off_road"] is bool(mine["off_road_steps"]) is False
    assert summary["outcome"] == OUTCOME_GOAL and cr_v["goal_reached"] and mine["goal_steps"]
