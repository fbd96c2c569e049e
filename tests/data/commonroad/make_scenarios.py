"""Write the project's own CommonRoad test scenarios (run: python tests/data/commonroad/make_scenarios.py).

A three-lane, one-way road in a gentle (800 m radius) left curve, every lane split into two
lanelets; the boundary points carry 3 cm of deterministic noise, like a map digitised from
recorded data. Scenarios:

- ``ZAM_LtplanHighway-1_1_T-1.xml``: the ego in the middle lane at 20 m/s; a parked car ahead in
  its lane, a car alongside in the right lane (trajectory prediction), a faster car ahead in the
  ego lane whose prediction ends after 3 s, and a car on a distant road (left out by the
  importer's filter). Goal: a rectangle on the middle lane ~330 m ahead, time steps 0-250.
- ``ZAM_LtplanLaneChange-1_1_T-1.xml``: the same road without obstacles; the goal lies in the
  left lane (the importer moves the reference lane there).
- ``ZAM_LtplanBlocked-1_1_T-1.xml``: a single lane with a parked car 12 m ahead of the ego at
  20 m/s: no plan avoids it (the checks' collision case).

``build(...)`` is also used by the tests to make variants.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
LANE_W = 3.5
RADIUS = 800.0


def centre_line(y_off: float, s: np.ndarray) -> np.ndarray:
    """Points of the line at lateral offset ``y_off`` [m] (left positive) along the road at
    arc lengths ``s`` [m]: 100 m straight, then an 800 m radius left curve."""
    pts = []
    for si in s:
        if si <= 100.0:
            x, y, th = si, 0.0, 0.0
        else:
            a = (si - 100.0) / RADIUS
            x, y, th = 100.0 + RADIUS * math.sin(a), RADIUS * (1.0 - math.cos(a)), a
        pts.append((x - y_off * math.sin(th), y + y_off * math.cos(th)))
    return np.array(pts)


def _noisy(p: np.ndarray, rng, sigma=0.03) -> np.ndarray:
    return p + rng.normal(0.0, sigma, p.shape)


def build(n_lanes=3, ego_lane=1, obstacles=(), goal=None, length=450.0, split=200.0, seed=1,
          set_based=False, name="LtplanHighway"):
    """A CommonRoad (scenario, planning problem set) on the curved road.

    ``obstacles``: dicts ``kind`` ("static"/"dynamic"), ``lane`` (0 = rightmost), ``s`` [m],
    ``v`` [m/s], ``steps`` (prediction length), optional ``y_extra`` [m] (lateral shift).
    ``goal``: dict ``lane``, ``s`` [m], ``half_length`` [m], ``time`` (start, end) steps.
    """
    from commonroad.common.util import Interval
    from commonroad.geometry.shape import Rectangle
    from commonroad.planning.goal import GoalRegion
    from commonroad.planning.planning_problem import PlanningProblem, PlanningProblemSet
    from commonroad.prediction.prediction import Occupancy, SetBasedPrediction, TrajectoryPrediction
    from commonroad.scenario.lanelet import Lanelet, LaneletType
    from commonroad.scenario.obstacle import DynamicObstacle, ObstacleType, StaticObstacle
    from commonroad.scenario.scenario import Location, Scenario, ScenarioID
    from commonroad.scenario.state import CustomState, InitialState
    from commonroad.scenario.trajectory import Trajectory

    rng = np.random.default_rng(seed)
    dt = 0.1
    sc = Scenario(dt=dt, scenario_id=ScenarioID(country_id="ZAM", map_name=name, map_id=1), location=Location())
    y0 = -LANE_W * (ego_lane + 0.5)  # right edge relative to the ego lane centre
    bounds = [y0 + LANE_W * k for k in range(n_lanes + 1)]
    pieces = [(0.0, split), (split, length)]
    noisy = {}
    for part, (a, b) in enumerate(pieces):
        s = np.arange(a, b + 1e-9, 5.0)
        for k, yb in enumerate(bounds):
            line = _noisy(centre_line(yb, s), rng)
            if part == 1 and (k, 0) in noisy:  # shared joint point with the first part
                line[0] = noisy[(k, 0)][-1]
            noisy[(k, part)] = line
    for part in range(2):
        for lane in range(n_lanes):
            lid = 10 * (lane + 1) + part + 1
            right, left = noisy[(lane, part)], noisy[(lane + 1, part)]
            sc.lanelet_network.add_lanelet(Lanelet(
                left_vertices=left, center_vertices=0.5 * (left + right), right_vertices=right, lanelet_id=lid,
                predecessor=[lid - 1] if part == 1 else None, successor=[lid + 1] if part == 0 else None,
                adjacent_left=lid + 10 if lane < n_lanes - 1 else None,
                adjacent_left_same_direction=True if lane < n_lanes - 1 else None,
                adjacent_right=lid - 10 if lane > 0 else None,
                adjacent_right_same_direction=True if lane > 0 else None,
                lanelet_type={LaneletType.HIGHWAY}))

    def pose(lane, s, y_extra=0.0):
        y = (lane - ego_lane) * LANE_W + y_extra
        p = centre_line(y, [s])[0]
        th = 0.0 if s <= 100.0 else (s - 100.0) / RADIUS
        return p, th

    shape = Rectangle(length=4.5, width=1.8)
    for i, o in enumerate(obstacles):
        oid = 200 + i
        p, th = pose(o["lane"], o["s"], o.get("y_extra", 0.0))
        init = InitialState(position=p, orientation=th, velocity=o.get("v", 0.0), acceleration=0.0, yaw_rate=0.0,
                            slip_angle=0.0, time_step=0)
        if o["kind"] == "static":
            sc.add_objects(StaticObstacle(oid, ObstacleType.PARKED_VEHICLE, shape, init))
            continue
        if set_based and o.get("set_based"):
            occ = [Occupancy(k, Rectangle(4.5, 1.8, center=pose(o["lane"], o["s"] + o["v"] * k * dt)[0]))
                   for k in range(1, o["steps"] + 1)]
            sc.add_objects(DynamicObstacle(oid, ObstacleType.CAR, shape, init, SetBasedPrediction(1, occ)))
            continue
        states = []
        for k in range(1, o["steps"] + 1):
            pk, thk = pose(o["lane"], o["s"] + o["v"] * k * dt, o.get("y_extra", 0.0))
            states.append(CustomState(position=pk, orientation=thk, velocity=o["v"], time_step=k))
        sc.add_objects(DynamicObstacle(oid, ObstacleType.CAR, shape, init,
                                       TrajectoryPrediction(Trajectory(1, states), shape)))
    p, th = pose(ego_lane, 20.0)
    init = InitialState(position=p, orientation=th, velocity=20.0, yaw_rate=0.0, slip_angle=0.0, time_step=0,
                        acceleration=0.0)
    g = goal or {"lane": ego_lane, "s": 330.0, "half_length": 10.0, "time": (0, 250)}
    gp, gth = pose(g["lane"], g["s"])
    region = Rectangle(2 * g["half_length"], 3.0, center=gp, orientation=gth)
    goal_state = CustomState(position=region, time_step=Interval(*g["time"]))
    pps = PlanningProblemSet([PlanningProblem(1, init, GoalRegion([goal_state]))])
    return sc, pps


def write(sc, pps, path: Path) -> Path:
    from commonroad.common.file_writer import CommonRoadFileWriter, OverwriteExistingFile

    CommonRoadFileWriter(sc, pps, author="ltplan", affiliation="ltplan project", source="ltplan tests",
                         tags=set(), location=sc.location).write_to_file(str(path), OverwriteExistingFile.ALWAYS)
    return path


HIGHWAY_OBSTACLES = (
    {"kind": "static", "lane": 1, "s": 150.0},
    {"kind": "dynamic", "lane": 0, "s": 40.0, "v": 20.0, "steps": 200},
    {"kind": "dynamic", "lane": 1, "s": 50.0, "v": 24.0, "steps": 30},
    {"kind": "dynamic", "lane": 1, "s": 60.0, "v": 20.0, "steps": 100, "y_extra": 60.0},
)


def main() -> None:
    write(*build(obstacles=HIGHWAY_OBSTACLES), HERE / "ZAM_LtplanHighway-1_1_T-1.xml")
    write(*build(goal={"lane": 2, "s": 250.0, "half_length": 15.0, "time": (0, 250)}, name="LtplanLaneChange"),
          HERE / "ZAM_LtplanLaneChange-1_1_T-1.xml")
    write(*build(n_lanes=1, ego_lane=0, obstacles=({"kind": "static", "lane": 0, "s": 32.0},),
                 goal={"lane": 0, "s": 200.0, "half_length": 10.0, "time": (0, 150)}, name="LtplanBlocked"),
          HERE / "ZAM_LtplanBlocked-1_1_T-1.xml")


if __name__ == "__main__":
    main()
