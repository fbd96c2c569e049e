"""Write CommonRoad files: an ltplan scenario as a CommonRoad scenario, and a driven trajectory
as a CommonRoad solution.

:func:`export_scenario` (``ltplan export-commonroad SCENARIO.toml OUT.xml``) writes the road as
lanelets (the ego lane centred on ``y_ref`` with its right bound on the right edge; the rest up
to the left edge as a second lanelet, opposite-direction by default as in the paper's overtaking
scenario, same-direction on request; likewise any room right of the ego lane), sampled every
:data:`EXPORT_SPACING_M` along the reference path. Obstacles at rest become static obstacles;
moving ones (constant acceleration, eqs. 10-11) become dynamic obstacles whose trajectory holds
their motion at every time step of the run plus one planner horizon. The planning problem: the
ego's start, and a goal region of the last time step of the run (``round(duration / dt) - 1``)
and the velocity interval ``v_ref +- GOAL_SPEED_TOLERANCE_MPS`` (so that reading it back gives
the same reference speed and duration).

:func:`solution_trajectory` / :func:`write_solution`: the run's logged states at the scenario's
time steps (interpolated if the planner's sample time differs from the scenario's), as a
point-mass (PM) trajectory: position of the vehicle centre, velocity components.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import InputError

#: Lanelet vertex spacing of an export [m].
EXPORT_SPACING_M = 2.0
#: Half-width of the exported goal's velocity interval [m/s].
GOAL_SPEED_TOLERANCE_MPS = 2.0
#: Narrowest side lanelet exported [m] (less room beside the ego lane is left as shoulder).
MIN_LANE_WIDTH_M = 0.5
#: ltplan preset -> CommonRoad vehicle type id (the sedan and van carry vehicles 2 and 3's
#: numbers; any other vehicle is written as vehicle 2, the nearest passenger car).
VEHICLE_TYPE_IDS = {"sedan": 2, "van": 3}


def vehicle_type_id(vehicle_spec: str) -> int:
    return VEHICLE_TYPE_IDS.get(str(vehicle_spec), 2)


def _lanelet(lid, road, s, y_right, y_left, reverse=False, **adj):
    from commonroad.scenario.lanelet import Lanelet, LaneletType

    def line(y):
        x, yy = road.to_cartesian(s, np.full_like(s, y))
        return np.column_stack([x, yy])

    right, left = line(y_right), line(y_left)
    if reverse:  # an opposite-direction lanelet: its own right is our left
        right, left = left[::-1], right[::-1]
    return Lanelet(left_vertices=left, center_vertices=0.5 * (left + right), right_vertices=right, lanelet_id=lid,
                   lanelet_type={LaneletType.UNKNOWN}, **adj)


def export_scenario(scenario, out_path, left_direction: str = "opposite", dt_s: float | None = None,
                    author: str = "ltplan", source: str = "ltplan export") -> Path:
    """Write ``scenario`` (an ltplan Scenario) as a CommonRoad XML file; returns the path.

    ``left_direction``: ``"opposite"`` or ``"same"``, the driving direction of the lanelet left
    of the ego lane; ``dt_s``: the CommonRoad time step (default the planner's ``ts_s``).
    """
    from commonroad.common.file_writer import CommonRoadFileWriter, OverwriteExistingFile
    from commonroad.common.util import Interval
    from commonroad.geometry.shape import Rectangle
    from commonroad.planning.goal import GoalRegion
    from commonroad.planning.planning_problem import PlanningProblem, PlanningProblemSet
    from commonroad.prediction.prediction import TrajectoryPrediction
    from commonroad.scenario.obstacle import DynamicObstacle, ObstacleType, StaticObstacle
    from commonroad.scenario.scenario import Location, Scenario as CrScenario, ScenarioID
    from commonroad.scenario.state import CustomState, InitialState
    from commonroad.scenario.trajectory import Trajectory

    if left_direction not in ("opposite", "same"):
        raise InputError("", "left_direction", "must be 'opposite' or 'same'", left_direction)
    sc, road = scenario, scenario.road
    dt = float(dt_s or sc.planner.ts_s)
    n = max(int(math.ceil(road.length_m / EXPORT_SPACING_M)), 2)
    s = np.linspace(0.0, road.length_m, n + 1)
    half = sc.y_ref_m - sc.y_right_edge_m
    ego_left = min(sc.y_ref_m + half, sc.y_left_edge_m)
    cr = CrScenario(dt=dt, scenario_id=ScenarioID(country_id="ZAM", map_name=_map_name(sc.name), map_id=1),
                    location=Location())
    same = left_direction == "same"
    left_room = sc.y_left_edge_m - ego_left >= MIN_LANE_WIDTH_M
    lanelets = [_lanelet(1, road, s, sc.y_right_edge_m, ego_left,
                         adjacent_left=2 if left_room else None,
                         adjacent_left_same_direction=same if left_room else None)]
    if left_room:
        lanelets.append(_lanelet(2, road, s, ego_left, sc.y_left_edge_m, reverse=not same,
                                 adjacent_left=1 if not same else None,
                                 adjacent_left_same_direction=False if not same else None,
                                 adjacent_right=1 if same else None,
                                 adjacent_right_same_direction=True if same else None))
    for ll in lanelets:
        cr.lanelet_network.add_lanelet(ll)

    n_steps = int(round(sc.duration_s / dt))
    n_pred = n_steps + int(math.ceil(sc.planner.horizon * sc.planner.ts_s / dt)) + 1
    for i, o in enumerate(sc.obstacles):
        oid = 100 + i
        shape = Rectangle(length=o.length_m, width=o.width_m)
        x0, y0, th0 = (float(v) for v in road.to_cartesian(o.s0_m, o.y0_m, 0.0))
        moving = any(abs(getattr(o, a)) > 0 for a in ("v_t_mps", "v_n_mps", "a_t_mps2", "a_n_mps2"))
        init = InitialState(position=np.array([x0, y0]), orientation=th0, velocity=float(o.v_t_mps),
                            acceleration=float(o.a_t_mps2), yaw_rate=0.0, slip_angle=0.0, time_step=0)
        if not moving:
            cr.add_objects(StaticObstacle(oid, ObstacleType.PARKED_VEHICLE, shape, init))
            continue
        t = dt * np.arange(1, n_pred + 1)
        ss, yy = o.predict(t)
        vt = o.v_t_mps + o.a_t_mps2 * t
        vn = o.v_n_mps + o.a_n_mps2 * t
        px, py, th = road.to_cartesian(ss, yy, np.arctan2(vn, np.abs(vt) + 1e-9) * np.sign(vt + 1e-12))
        th = np.where(vt < 0, th + math.pi, th) if np.all(vt < 0) else th
        states = [CustomState(position=np.array([px[k], py[k]]), orientation=float(th[k]),
                              velocity=float(np.hypot(vt[k], vn[k])), time_step=k + 1) for k in range(n_pred)]
        traj = Trajectory(1, states)
        cr.add_objects(DynamicObstacle(oid, ObstacleType.CAR, shape, init, TrajectoryPrediction(traj, shape)))

    ex, ey, eth = (float(v) for v in road.to_cartesian(sc.ego_s0_m, sc.ego_y0_m, 0.0))
    init = InitialState(position=np.array([ex, ey]), orientation=eth, velocity=float(sc.ego_speed_mps),
                        yaw_rate=0.0, slip_angle=0.0, time_step=0, acceleration=0.0)
    goal_state = CustomState(time_step=Interval(n_steps - 1, n_steps - 1),
                             velocity=Interval(max(sc.v_ref_mps - GOAL_SPEED_TOLERANCE_MPS, 0.0),
                                               sc.v_ref_mps + GOAL_SPEED_TOLERANCE_MPS))
    pps = PlanningProblemSet([PlanningProblem(1, init, GoalRegion([goal_state]))])
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    CommonRoadFileWriter(cr, pps, author=author, affiliation="", source=source, tags=set(),
                         location=cr.location).write_to_file(str(out), OverwriteExistingFile.ALWAYS)
    return out


def _map_name(name: str) -> str:
    """A CommonRoad map name (letters and digits only) from a scenario name."""
    word = "".join(ch for ch in str(name).title() if ch.isalnum())
    return word or "Ltplan"


def solution_trajectory(log, problem):
    """The run's logged states at the CommonRoad time steps as a PM trajectory (x, y of the
    centre, velocity components [m/s]) and the matching arrays ``t, x, y, heading, speed``."""
    from commonroad.scenario.state import PMState
    from commonroad.scenario.trajectory import Trajectory

    t = log.column("t")
    if t.size == 0:
        raise InputError("", "log", "the run has no rows to write")
    dt = problem.dt_s
    n = int(math.floor(t[-1] / dt + 1e-9)) + 1
    tc = dt * np.arange(n)
    cols = {name: np.interp(tc, t, log.column(name)) for name in ("x", "y", "speed")}
    cols["heading"] = np.interp(tc, t, np.unwrap(log.column("heading")))
    states = [PMState(time_step=problem.time_step(tc[k]), position=np.array([cols["x"][k], cols["y"][k]]),
                      velocity=float(cols["speed"][k] * math.cos(cols["heading"][k])),
                      velocity_y=float(cols["speed"][k] * math.sin(cols["heading"][k]))) for k in range(n)]
    return Trajectory(problem.time_step(0.0), states), {"t": tc, **cols}


def write_solution(log, scenario, path, computation_time_s: float | None = None) -> Path:
    """Write the run as a CommonRoad solution file (PM model, cost function WX1; one of the cost
    functions commonroad-io accepts for PM)."""
    from commonroad.common.solution import (CommonRoadSolutionWriter, CostFunction, PlanningProblemSolution,
                                            Solution, VehicleModel, VehicleType)

    problem = scenario.goal
    traj, _ = solution_trajectory(log, problem)
    pps = PlanningProblemSolution(planning_problem_id=problem.planning_problem.planning_problem_id,
                                  vehicle_model=VehicleModel.PM, vehicle_type=VehicleType(vehicle_type_id(
                                      scenario.vehicle_spec)), cost_function=CostFunction.WX1, trajectory=traj)
    sol = Solution(problem.cr_scenario.scenario_id, [pps], computation_time=computation_time_s)
    path = Path(path)
    CommonRoadSolutionWriter(sol).write_to_file(output_path=str(path.parent), filename=path.name, overwrite=True)
    return path
