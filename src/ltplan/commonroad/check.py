"""The CommonRoad drivability checker's verdicts on a driven trajectory, beside ltplan's own.

The ego is the vehicle's rectangle (length x width, centred on the logged position, along the
logged heading) at every CommonRoad time step of the run (:func:`.writer.solution_trajectory`).

- ``collision``: the ego against every obstacle of the scenario as read (static obstacles and
  the dynamic obstacles' trajectory predictions, also those the importer filtered out), with
  commonroad-drivability-checker's collision checker (``pycrcc``) at each time step;
- ``off_road``: the ego against the road boundary of the whole lanelet network
  (``create_road_boundary_obstacle``, oriented rectangles along the network's outer contour):
  a touch means the footprint leaves the drivable area. The boundary is built from the
  scenario with contradicted lanelet direction flags corrected (:mod:`.adjacency`; with such
  flags the construction can run without end), in a child process under a time limit
  (:func:`boundary_timeout_s`: :data:`BOUNDARY_TIMEOUT_S`, or the environment variable
  :data:`TIMEOUT_ENV`): past it the child is ended and ``off_road`` is ``None``, with
  ``road_boundary`` = "unavailable: road boundary construction exceeded N s" (ltplan's own
  checks still decide the run's outcome). A child process, not a thread, because the
  construction is C++ code that can neither be interrupted nor left running;
- ``goal_reached``: commonroad-io's ``PlanningProblem.goal_reached`` on the trajectory.

ltplan's own checks of the same run: ``collision`` = any logged clearance <= 0 (exact rectangle
distance at the planner's steps, :mod:`ltplan.obstacles`), ``off_road`` = a footprint corner
outside the scenario's road edges, ``off_map`` = the footprint (at the CommonRoad time steps, as
above) not inside the union of the file's lanelets, widened by :data:`MAP_GAP_M` to close the
seams between neighbours digitised separately: it sees the ego drive past the open end of the
mapped road, which the checker's road boundary (a contour, open where lanelets end without a
successor) does not; ``goal_reached`` = a logged state in the goal region
(:meth:`.reader.CommonRoadProblem.reached`). ``agree`` says whether the collision verdicts match.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import time

import numpy as np

from ..errors import InputError
from ..obstacles import footprint
from .adjacency import repaired_copy
from .writer import solution_trajectory

#: Widening of the lanelets' union for ``off_map`` [m]: neighbouring lanelets' shared boundaries
#: are digitised separately (up to 3 cm apart in the NGSIM US 101 scenarios).
MAP_GAP_M = 0.05

#: Default time limit of the checker's road-boundary construction and test [s].
BOUNDARY_TIMEOUT_S = 20.0
#: Environment variable that overrides :data:`BOUNDARY_TIMEOUT_S` (a number of seconds > 0).
TIMEOUT_ENV = "LTPLAN_CR_BOUNDARY_TIMEOUT_S"


def boundary_timeout_s() -> float:
    """The road-boundary time limit [s]: :data:`TIMEOUT_ENV` if set, else :data:`BOUNDARY_TIMEOUT_S`."""
    raw = os.environ.get(TIMEOUT_ENV, "").strip()
    if not raw:
        return BOUNDARY_TIMEOUT_S
    try:
        value = float(raw)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0.0):
        raise InputError("", TIMEOUT_ENV, "must be a number of seconds > 0", raw)
    return value


def _ego_boxes(cols: dict, length: float, width: float):
    import commonroad_dc.pycrcc as pycrcc

    return [pycrcc.RectOBB(0.5 * length, 0.5 * width, float(h), float(x), float(y))
            for x, y, h in zip(cols["x"], cols["y"], cols["heading"])]


def _off_road_indices(cr_scenario, poses: np.ndarray, length: float, width: float) -> list[int]:
    """Indices of the ``poses`` (rows x, y, heading [m, m, rad]) whose rectangle touches the
    checker's road boundary of ``cr_scenario``."""
    from commonroad_dc.boundary.boundary import create_road_boundary_obstacle

    _, boundary = create_road_boundary_obstacle(cr_scenario, method="obb_rectangles")
    boxes = _ego_boxes({"x": poses[:, 0], "y": poses[:, 1], "heading": poses[:, 2]}, length, width)
    return [k for k, box in enumerate(boxes) if boundary.collide(box)]


def _boundary_child(conn, cr_scenario, poses, length, width) -> None:
    try:
        conn.send(("ok", _off_road_indices(cr_scenario, poses, length, width)))
    except Exception as exc:  # reported to the parent as the verdict's reason
        conn.send(("error", f"{type(exc).__name__}: {' '.join(str(exc).split())[:200]}"))
    finally:
        conn.close()


def off_road_within(cr_scenario, poses: np.ndarray, length: float, width: float,
                    timeout_s: float) -> tuple[list[int] | None, str]:
    """:func:`_off_road_indices` in a child process given ``timeout_s`` [s]: (the indices, "built
    in X s") or (``None``, "unavailable: ..." saying why). The child is forked where the platform
    can (no copy of the scenario is sent), else spawned."""
    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
    recv, send = ctx.Pipe(duplex=False)
    child = ctx.Process(target=_boundary_child, args=(send, cr_scenario, np.asarray(poses, float), length, width),
                        daemon=True)
    t0 = time.perf_counter()
    child.start()
    send.close()
    try:
        if not recv.poll(timeout_s):
            return None, f"unavailable: road boundary construction exceeded {timeout_s:g} s"
        try:
            status, value = recv.recv()
        except EOFError:
            status, value = "error", "its process ended without a verdict"
        if status != "ok":
            return None, f"unavailable: road boundary construction failed ({value})"
        return value, f"built and checked in {time.perf_counter() - t0:.2f} s"
    finally:
        recv.close()
        if child.is_alive():
            child.kill()
        child.join()


def checker_verdicts(log, scenario, boundary_timeout: float | None = None) -> dict:
    """The drivability checker's verdicts and ltplan's own on the run ``log`` of ``scenario``
    (an imported CommonRoad scenario: ``scenario.goal`` is its :class:`.reader.CommonRoadProblem`).
    ``boundary_timeout`` [s]: the road boundary's time limit (default :func:`boundary_timeout_s`)."""
    from commonroad.scenario.state import CustomState
    from commonroad.scenario.trajectory import Trajectory
    from commonroad_dc.collision.collision_detection.pycrcc_collision_dispatch import create_collision_checker

    problem = scenario.goal
    veh = scenario.vehicle
    _, cols = solution_trajectory(log, problem)
    steps = [problem.time_step(t) for t in cols["t"]]
    boxes = _ego_boxes(cols, veh.length_m, veh.width_m)
    cc = create_collision_checker(problem.cr_scenario)
    hits = [k for k, (step, box) in enumerate(zip(steps, boxes)) if cc.time_slice(step).collide(box)]
    repairs = list(problem.adjacency_contradictions)
    poses = np.column_stack([cols["x"], cols["y"], cols["heading"]])
    timeout = boundary_timeout_s() if boundary_timeout is None else float(boundary_timeout)
    off, boundary_note = off_road_within(repaired_copy(problem.cr_scenario, repairs), poses, veh.length_m,
                                         veh.width_m, timeout)
    states = [CustomState(position=np.array([x, y]), orientation=float(np.arctan2(np.sin(h), np.cos(h))),
                          velocity=float(v), time_step=step)
              for x, y, h, v, step in zip(cols["x"], cols["y"], cols["heading"], cols["speed"], steps)]
    reached, _ = problem.planning_problem.goal_reached(Trajectory(steps[0], states))
    own = own_verdicts(log, scenario)
    off_map = _off_map(cols, problem.cr_scenario, veh.length_m, veh.width_m)
    own.update(off_map=bool(off_map), first_off_map_time_s=float(cols["t"][off_map[0]]) if off_map else None)
    cr = {"collision": bool(hits), "first_collision_time_s": float(cols["t"][hits[0]]) if hits else None,
          "off_road": None if off is None else bool(off),
          "first_off_road_time_s": float(cols["t"][off[0]]) if off else None,
          "road_boundary": boundary_note, "adjacency_repaired": [c.describe() for c in repairs],
          "goal_reached": bool(reached), "time_steps_checked": len(steps)}
    return {"drivability_checker": cr, "ltplan": own, "agree": cr["collision"] == own["collision"]}


def _off_map(cols: dict, cr_scenario, length: float, width: float) -> list[int]:
    """Indices of the states in ``cols`` whose footprint leaves the file's lanelets."""
    from shapely.geometry import Polygon
    from shapely.ops import unary_union

    area = unary_union([ll.polygon.shapely_object for ll in cr_scenario.lanelet_network.lanelets]).buffer(MAP_GAP_M)
    half = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]]) * [0.5 * length, 0.5 * width]
    out = []
    for k, (x, y, h) in enumerate(zip(cols["x"], cols["y"], cols["heading"])):
        c, s = np.cos(h), np.sin(h)
        corners = half @ np.array([[c, s], [-s, c]]) + [x, y]
        if not area.contains(Polygon(corners)):
            out.append(k)
    return out


def own_verdicts(log, scenario) -> dict:
    """ltplan's own collision, road-edge and goal verdicts of a run (the off-map verdict needs
    the CommonRoad time steps: :func:`checker_verdicts`)."""
    road, veh = scenario.road, scenario.vehicle
    off = False
    for r in log.rows:
        corners = footprint(r["s"], r["y_e"], veh.length_m, veh.width_m, road, r["psi_e"])
        _, y = road.to_frenet(corners[:, 0], corners[:, 1])
        y = np.asarray(y)
        if np.any(y < scenario.y_right_edge_m - 1e-6) or np.any(y > scenario.y_left_edge_m + 1e-6):
            off = True
            break
    goal = scenario.goal
    reached = goal is not None and any(goal.reached(r) for r in log.rows)
    return {"collision": bool(log.collided), "off_road": off, "goal_reached": bool(reached)}
