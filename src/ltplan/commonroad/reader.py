"""Read a CommonRoad XML scenario (formats 2020a and later) as an ltplan :class:`~ltplan.scenario.Scenario`.

What is read, and how:

- **Reference path**: the centre line of the planning problem's initial lanelet (the one that
  contains the initial position and points most nearly along the initial orientation), extended
  backwards by predecessors (up to :data:`LEAD_BACK_M`) and forwards by successors to the goal
  (or to the end of the network), extended straight by :data:`END_EXTENSION_M` at both ends,
  resampled every :data:`SAMPLE_SPACING_M` and fitted by the
  quintic :class:`~ltplan.road.SplineRoad` (curvature C2). The spline is smoothed (FITPACK factor
  ``n sigma^2`` with ``sigma`` = :data:`SMOOTHING_SIGMA_M`) so that a centre line digitised
  from recorded data does not give a noisy curvature; its largest distance from the lanelets'
  centre lines is held below :data:`MAX_DEVIATION_M` (the smoothing is halved until it is) and
  stated in :attr:`CommonRoadProblem.notes`, beside the curvature of both (a reference that
  bends more than the centre lines, by :data:`KAPPA_CHECK_FACTOR`, is warned about).
- **Lane bounds**: every lanelet reachable sideways from the route (same- and opposite-direction
  neighbours, as in the paper's own overtaking scenario) is projected on the reference path; in
  bins of :data:`SAMPLE_SPACING_M` the leftmost and rightmost boundary are taken, and the road
  edges are the narrowest over the route (ltplan's edges are constant along ``s``), so the body,
  held half its width inside them, stays on the drivable area.
- **Obstacles**: static obstacles become :class:`~ltplan.obstacles.Obstacle` (at rest);
  dynamic obstacles with a trajectory prediction become
  :class:`~ltplan.obstacles.TrajectoryObstacle` (samples from the initial state on, converted to
  the reference path's Frenet frame; absent once the prediction ends). Filter rule: an obstacle
  is kept if at some sample its centre projects within the reference path's length (plus
  :data:`FILTER_MARGIN_M` either end) and within :data:`FILTER_MARGIN_M` of the road edges;
  every obstacle left out is named in a warning. Shapes: a static obstacle as the bounding box,
  in the path's Frenet frame, of its occupancy (the shape turned by its orientation and moved
  to its position: a parked car at an angle to the lane is as wide as it covers); a dynamic
  one's rectangle as it is (its heading is kept per sample), a circle as its enclosing square,
  a polygon or shape group as its bounding box along the path.
- **Planning problem**: the initial state (position, orientation, velocity, time step) is the
  ego's start (straight ahead along the path; an orientation off the path by more than
  :data:`MAX_START_HEADING_RAD` is warned about). The goal region (position, time interval,
  velocity interval) gives the reference speed (middle of its velocity interval; otherwise the
  initial speed), the reference lane (a goal in an adjacent same-direction lane moves
  ``y_ref`` there: a lane change the planner plans), the run's duration (to the end of the
  goal's time interval, else :data:`DEFAULT_DURATION_S`) and the goal check of the run
  (:meth:`CommonRoadProblem.reached`, commonroad-io's own ``GoalRegion.is_reached``).
- **Vehicle**: CommonRoad vehicle ids map to presets (:data:`VEHICLE_PRESETS`; 2 by default).

Not representable, reported as a one-line :class:`~ltplan.errors.InputError`: no planning
problem, an initial position on no lanelet, a goal that needs a turn or an opposite-direction
lane, an intersection on the route, an initial speed below the planner's minimum. Warned about
(logger ``ltplan.commonroad``) and left out: set-based predictions, obstacles far from the route;
warned about and kept: a crosswalk lanelet on or beside the route, a fork on the route (the
branch towards the goal, else the straightest, is taken), a lanelet direction flag that the
centre lines contradict (:mod:`.adjacency`: corrected for the checker's road boundary only).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..config import PlannerConfig, SolverOptions
from ..errors import InputError
from ..obstacles import Obstacle, TrajectoryObstacle
from ..problem import V_MIN_NLP_MPS
from ..road import SplineRoad
from ..scenario import Scenario
from ..vehicle import load_vehicle
from .adjacency import adjacency_contradictions, repair_warning
from .check import boundary_timeout_s

log = logging.getLogger("ltplan.commonroad")

#: CommonRoad vehicle id -> ltplan preset (1 Ford Escort and 2 BMW 320i: the sedan, which is
#: vehicle 2's numbers; 3 VW Vanagon: the van).
VEHICLE_PRESETS = {1: "sedan", 2: "sedan", 3: "van"}
DEFAULT_VEHICLE_ID = 2
#: Resampling step of the centre line [m].
SAMPLE_SPACING_M = 2.0
#: Target rms deviation of the smoothed reference from the centre points [m] ...
SMOOTHING_SIGMA_M = 0.02
#: ... and the largest deviation allowed [m].
MAX_DEVIATION_M = 0.10
#: Reference path kept behind the initial position [m] (room for obstacles behind the ego).
LEAD_BACK_M = 60.0
#: Reference path beyond the goal (or the end of the run at the initial speed) [m].
LEAD_OUT_M = 100.0
#: Curvature check: the reference's largest |kappa| may exceed the centre lines' (three-point
#: circles ~6 m apart, an upper estimate on noisy data) by this factor plus this slack [1/m].
KAPPA_CHECK_FACTOR = 1.5
KAPPA_CHECK_SLACK_1PM = 1e-3
#: Straight extension of the centre line at both ends before the spline fit [m].
END_EXTENSION_M = 20.0
#: Obstacle filter margin, laterally beyond the road edges and along the path [m].
FILTER_MARGIN_M = 5.0
#: Start heading off the path that is warned about (the planner starts straight ahead) [rad].
MAX_START_HEADING_RAD = 0.05
#: Duration of a run whose goal has no time interval [s].
DEFAULT_DURATION_S = 20.0


@dataclass(eq=False)
class CommonRoadProblem:
    """The CommonRoad side of an imported scenario: the scenario and planning problem as read,
    their time base, the vehicle id, what the importer did (:attr:`notes`), and the goal check.

    It is the :attr:`Scenario.goal` of the imported scenario: :meth:`reached` ends the run.
    """

    path: str
    cr_scenario: object
    planning_problem_set: object
    planning_problem: object
    dt_s: float
    t0_step: int
    vehicle_id: int
    route: tuple[int, ...]
    notes: dict = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    #: lanelet direction flags the centre lines contradict (:mod:`.adjacency`), found on reading
    adjacency_contradictions: tuple = ()

    def time_step(self, t_s: float) -> int:
        """The CommonRoad time step of run time ``t_s`` [s] (run time 0 = the initial state)."""
        return self.t0_step + int(round(t_s / self.dt_s))

    def state(self, row: dict):
        """A log row (``t``, ``x``, ``y``, ``heading``, ``speed``) as a CommonRoad state."""
        from commonroad.scenario.state import CustomState

        heading = math.atan2(math.sin(row["heading"]), math.cos(row["heading"]))  # CommonRoad's (-pi, pi]
        return CustomState(position=np.array([row["x"], row["y"]]), orientation=heading,
                           velocity=float(row["speed"]), time_step=self.time_step(row["t"]))

    def reached(self, row: dict) -> bool:
        """Whether the logged state lies in the goal region (commonroad-io's ``is_reached``)."""
        t = row["t"] / self.dt_s
        if abs(t - round(t)) > 1e-6:  # only states at the scenario's own time steps
            return False
        return bool(self.planning_problem.goal.is_reached(self.state(row)))


def _err(path: str, element: str, reason: str) -> InputError:
    return InputError(path, element, reason)


def _warn(problem_warnings: list, path: str, message: str) -> None:
    problem_warnings.append(message)
    log.warning("%s: %s", path, message)


def read_scenario(path, vehicle_id: int | None = None, planning_problem_id: int | None = None) -> Scenario:
    """Read CommonRoad XML file ``path`` as a Scenario (see the module docstring)."""
    from commonroad.common.file_reader import CommonRoadFileReader

    src = str(path)
    p = Path(src)
    if not p.is_file():
        raise _err(src, "file", "no such file")
    try:
        cr, pps = CommonRoadFileReader(src).open()
    except Exception as exc:  # the reader raises assorted errors on malformed XML
        raise _err(src, "file", "not a readable CommonRoad scenario: " + " ".join(str(exc).split())[:160]) from None
    warnings: list[str] = []
    if not pps.planning_problem_dict:
        raise _err(src, "planningProblem", "the scenario has no planning problem")
    ids = sorted(pps.planning_problem_dict)
    if planning_problem_id is None:
        pp_id = ids[0]
        if len(ids) > 1:
            _warn(warnings, src, f"{len(ids)} planning problems; planning problem {pp_id} is used")
    elif planning_problem_id not in pps.planning_problem_dict:
        raise _err(src, "planningProblem", f"no planning problem {planning_problem_id} (there are {ids})")
    else:
        pp_id = planning_problem_id
    pp = pps.planning_problem_dict[pp_id]
    vid = DEFAULT_VEHICLE_ID if vehicle_id is None else int(vehicle_id)
    if vid not in VEHICLE_PRESETS:
        raise _err(src, "vehicle_id", f"CommonRoad vehicle id must be one of {sorted(VEHICLE_PRESETS)}")
    net = cr.lanelet_network
    contradicted = adjacency_contradictions(net)
    if contradicted:  # the checker's road boundary is built from a corrected copy (.check)
        _warn(warnings, src, repair_warning(contradicted))
    boundary_timeout_s()  # a bad time limit is reported before the run, not after it
    dt = float(cr.dt)
    init = pp.initial_state
    t0 = int(init.time_step)
    pos = np.asarray(init.position, dtype=float)
    v0 = float(getattr(init, "velocity", 0.0) or 0.0)
    if v0 < V_MIN_NLP_MPS:
        raise _err(src, f"planningProblem {pp_id}.initialState.velocity",
                   f"{v0:g} m/s is below the planner's minimum speed {V_MIN_NLP_MPS:g} m/s")

    # -- route and reference path -------------------------------------------------------------
    start = _initial_lanelet(net, pos, float(init.orientation), src)
    goal_ids = _goal_lanelets(pp, net)
    route = _route(net, start, goal_ids, src, warnings)
    if net.intersections:
        in_x = {lid for x in net.intersections for inc in x.incomings
                for lid in (set(inc.incoming_lanelets) | set(inc.successors_straight) | set(inc.successors_left)
                            | set(inc.successors_right))}
        hit = [lid for lid in route if lid in in_x]
        if hit:
            raise _err(src, f"lanelet {hit[0]}", "the route crosses an intersection, which ltplan cannot represent")
    centre = _route_centre(net, route)
    road, deviation = _reference(centre, src)
    if road.kappa_max_abs > KAPPA_CHECK_FACTOR * deviation["kappa_centre"] + KAPPA_CHECK_SLACK_1PM:
        _warn(warnings, src, f"the reference path bends more than the lanelets' centre lines (|kappa| up to "
                             f"{road.kappa_max_abs:.4f} 1/m against {deviation['kappa_centre']:.4f} 1/m)")
    s_init, y_init = (float(v) for v in road.to_frenet(pos[0], pos[1]))

    # -- lane bounds -----------------------------------------------------------------------------
    right, left, side_ids = _edges(net, route, road)
    for lid in sorted(set(route) | side_ids):
        types = {t.value for t in (net.find_lanelet_by_id(lid).lanelet_type or ())}
        if "crosswalk" in types:
            _warn(warnings, src, f"lanelet {lid} is a crosswalk: pedestrians are taken only as the obstacles given")

    # -- goal: reference lane, speed, duration ---------------------------------------------------
    y_ref, goal_note = _goal_lane(pp, net, route, road, src)
    v_ref = _goal_speed(pp) or v0
    t_end = _goal_time_end(pp)
    duration = DEFAULT_DURATION_S if t_end is None else (t_end - t0 + 1) * dt
    duration = min(max(duration, dt), 600.0)
    psi0 = float(init.orientation) - float(road.heading(s_init))
    psi0 = math.atan2(math.sin(psi0), math.cos(psi0))
    if abs(psi0) > MAX_START_HEADING_RAD:
        _warn(warnings, src, f"the initial orientation is {psi0:.3f} rad off the reference path; "
                             "the planner starts straight along it")

    # -- obstacles -------------------------------------------------------------------------------
    obstacles = _obstacles(cr, road, right, left, t0, dt, t0 + int(round(duration / dt)), src, warnings)

    vehicle_spec = VEHICLE_PRESETS[vid]
    notes = {"reference_max_deviation_m": deviation["max"], "reference_rms_deviation_m": deviation["rms"],
             "reference_kappa_max_1pm": road.kappa_max_abs, "centre_line_kappa_max_1pm": deviation["kappa_centre"],
             "route_lanelets": list(route), "side_lanelets": sorted(side_ids), "goal": goal_note,
             "obstacles_kept": [o.name for o in obstacles], "vehicle_id": vid, "dt_s": dt, "initial_time_step": t0}
    problem = CommonRoadProblem(path=src, cr_scenario=cr, planning_problem_set=pps, planning_problem=pp, dt_s=dt,
                                t0_step=t0, vehicle_id=vid, route=tuple(route), notes=notes, warnings=warnings,
                                adjacency_contradictions=tuple(contradicted))
    planner = replace(PlannerConfig(), max_obstacles=len(obstacles))
    description = (f"CommonRoad {cr.scenario_id}, planning problem {pp_id}: route lanelets {list(route)}; "
                   f"reference within {deviation['max']:.3f} m of the lanelet centre lines")
    return Scenario(name=str(cr.scenario_id), road=road, y_ref_m=y_ref, y_right_edge_m=right, y_left_edge_m=left,
                    ego_s0_m=s_init, ego_y0_m=y_init, ego_speed_mps=v0, v_ref_mps=float(v_ref),
                    obstacles=tuple(obstacles), vehicle=load_vehicle(vehicle_spec), vehicle_spec=vehicle_spec,
                    planner=planner, solver=SolverOptions(), duration_s=duration, description=description,
                    source=src, goal=problem)


# ------------------------------------------------------------------------------------------------
# road
# ------------------------------------------------------------------------------------------------

def _heading_at(vertices: np.ndarray, point: np.ndarray) -> float:
    d = np.hypot(*(vertices - point).T)
    i = int(np.clip(np.argmin(d), 0, len(vertices) - 2))
    dx, dy = vertices[i + 1] - vertices[i]
    return math.atan2(dy, dx)


def _initial_lanelet(net, pos: np.ndarray, orientation: float, src: str) -> int:
    found = net.find_lanelet_by_position([pos])[0]
    if not found:
        raise _err(src, "planningProblem.initialState.position", "lies on no lanelet")

    def misalign(lid):
        h = _heading_at(np.asarray(net.find_lanelet_by_id(lid).center_vertices), pos)
        return abs(math.atan2(math.sin(h - orientation), math.cos(h - orientation)))

    best = min(found, key=misalign)
    if misalign(best) > math.pi / 2:
        raise _err(src, f"lanelet {best}", "the initial orientation points against every lanelet at the start")
    return best


def _goal_lanelets(pp, net) -> set[int]:
    ids: set[int] = set()
    lanelets = getattr(pp.goal, "lanelets_of_goal_position", None) or {}
    for v in lanelets.values():
        ids.update(v)
    for st in pp.goal.state_list:
        if getattr(st, "position", None) is not None and hasattr(st.position, "center"):
            for lst in net.find_lanelet_by_position([np.asarray(st.position.center, float)]):
                ids.update(lst)
    return ids


def _lateral_family(net, lid: int) -> set[int]:
    """Lanelets reachable sideways (either direction) from ``lid``, itself included."""
    seen, todo = set(), [lid]
    while todo:
        cur = todo.pop()
        if cur is None or cur in seen:
            continue
        seen.add(cur)
        ll = net.find_lanelet_by_id(cur)
        todo.extend([ll.adj_left, ll.adj_right])
    return seen


def _route(net, start: int, goal_ids: set[int], src: str, warnings: list) -> list[int]:
    """Predecessors (one chain, up to LEAD_BACK_M) + start + successors up to the goal and LEAD_OUT_M."""
    route = [start]
    back, cur = 0.0, net.find_lanelet_by_id(start)
    while back < LEAD_BACK_M and cur.predecessor:
        prev = net.find_lanelet_by_id(cur.predecessor[0])
        if prev.lanelet_id in route:
            break
        route.insert(0, prev.lanelet_id)
        back += float(prev.distance[-1])
        cur = prev
    goal_family = set().union(*[_lateral_family(net, g) for g in goal_ids]) if goal_ids else set()
    reached_goal = start in goal_family or not goal_ids
    beyond, cur = 0.0, net.find_lanelet_by_id(start)
    while cur.successor and (not reached_goal or beyond < LEAD_OUT_M):
        options = [s for s in cur.successor if s not in route]
        if not options:
            break
        if len(options) > 1:
            towards = [s for s in options if _leads_to(net, s, goal_family)]
            pick = towards[0] if towards else min(options, key=lambda s: _turn(net, cur, s))
            _warn(warnings, src, f"lanelet {cur.lanelet_id} forks into {options}; the route follows {pick}")
        else:
            pick = options[0]
        route.append(pick)
        cur = net.find_lanelet_by_id(pick)
        if pick in goal_family:
            reached_goal = True
        if reached_goal:
            beyond += float(cur.distance[-1])
    return route


def _leads_to(net, lid: int, targets: set[int], depth: int = 20) -> bool:
    todo, seen = [(lid, 0)], set()
    while todo:
        cur, d = todo.pop()
        if cur in targets:
            return True
        if cur in seen or d > depth:
            continue
        seen.add(cur)
        todo.extend((s, d + 1) for s in net.find_lanelet_by_id(cur).successor)
    return False


def _turn(net, cur, nxt: int) -> float:
    a = np.asarray(cur.center_vertices)
    b = np.asarray(net.find_lanelet_by_id(nxt).center_vertices)
    h1 = math.atan2(*(a[-1] - a[-2])[::-1])
    h2 = math.atan2(*(b[-1] - b[0])[::-1])
    return abs(math.atan2(math.sin(h2 - h1), math.cos(h2 - h1)))


def _route_centre(net, route: list[int]) -> np.ndarray:
    pts = []
    for lid in route:
        c = np.asarray(net.find_lanelet_by_id(lid).center_vertices, float)[:, :2]
        if pts and np.hypot(*(c[0] - pts[-1][-1])) < 1e-6:
            c = c[1:]
        pts.append(c)
    c = np.vstack(pts)
    keep = np.concatenate([[True], np.hypot(*np.diff(c, axis=0).T) > 1e-6])
    return c[keep]


def _resample(c: np.ndarray, spacing: float) -> np.ndarray:
    d = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(c, axis=0).T))])
    n = max(int(math.ceil(d[-1] / spacing)), SplineRoad.DEGREE + 1)
    s = np.linspace(0.0, d[-1], n + 1)
    return np.column_stack([np.interp(s, d, c[:, 0]), np.interp(s, d, c[:, 1])])


def _polyline_curvature(c: np.ndarray) -> float:
    """Largest curvature [1/m] of a polyline by the circle through three points ~6 m apart."""
    r = _resample(c, 2.0)
    if len(r) < 7:
        return 0.0
    a, b, d = r[:-6], r[3:-3], r[6:]
    ab, bd, ad = (np.hypot(*(q - p).T) for p, q in ((a, b), (b, d), (a, d)))
    cross = (b - a)[:, 0] * (d - a)[:, 1] - (b - a)[:, 1] * (d - a)[:, 0]
    return float(np.max(np.abs(2.0 * cross / np.maximum(ab * bd * ad, 1e-12))))


def _extended(c: np.ndarray, length: float) -> np.ndarray:
    """``c`` with straight tangent extensions of ``length`` [m] at both ends (the spline's end
    effects then lie outside the lanelets)."""
    r = _resample(c, SAMPLE_SPACING_M)
    t0 = (r[1] - r[0]) / np.hypot(*(r[1] - r[0]))
    t1 = (r[-1] - r[-2]) / np.hypot(*(r[-1] - r[-2]))
    k = np.arange(int(length / SAMPLE_SPACING_M), 0, -1)[:, None] * SAMPLE_SPACING_M
    return np.vstack([c[0] - k * t0, c, c[-1] + k[::-1] * t1])


def _reference(centre: np.ndarray, src: str) -> tuple[SplineRoad, dict]:
    pts = _resample(_extended(centre, END_EXTENSION_M), SAMPLE_SPACING_M)
    smoothing = len(pts) * SMOOTHING_SIGMA_M**2
    dense = _resample(centre, 0.5)
    while True:
        try:
            road = SplineRoad(pts[:, 0], pts[:, 1], smoothing)
        except InputError as exc:
            raise _err(src, "lanelets", f"no smooth reference path along the route: {exc.reason}") from None
        _, dev = road.to_frenet(dense[:, 0], dense[:, 1])
        dev = np.abs(np.asarray(dev))
        if dev.max() <= MAX_DEVIATION_M or smoothing < 1e-6:
            break
        smoothing *= 0.5
    return road, {"max": float(dev.max()), "rms": float(np.sqrt(np.mean(dev**2))),
                  "kappa_centre": _polyline_curvature(centre), "smoothing": smoothing}


def _edges(net, route: list[int], road) -> tuple[float, float, set[int]]:
    """Constant road edges (right, left) [m] on the reference path, and the side lanelets used."""
    side: set[int] = set()
    lo_bins: dict[int, float] = {}
    hi_bins: dict[int, float] = {}
    for lid in route:
        fam = _lateral_family(net, lid)
        side |= fam - set(route)
        for m in fam:
            ll = net.find_lanelet_by_id(m)
            for verts in (ll.left_vertices, ll.right_vertices):
                v = _resample(np.asarray(verts, float)[:, :2], 1.0)
                s, y = (np.asarray(a) for a in road.to_frenet(v[:, 0], v[:, 1]))
                inside = (s >= 0.0) & (s <= road.length_m)
                for b, yy in zip(np.floor(s[inside] / SAMPLE_SPACING_M).astype(int), y[inside]):
                    lo_bins[b] = min(lo_bins.get(b, np.inf), yy)
                    hi_bins[b] = max(hi_bins.get(b, -np.inf), yy)
    # bins spanning the reference path, away from the ends of the lanelets (where a boundary
    # projects just inside and its neighbour just outside the path's length)
    bins = sorted(b for b in set(lo_bins) & set(hi_bins) if lo_bins[b] < 0.0 < hi_bins[b])
    if not bins:
        raise InputError("", "lanelets", "the route's lanelets do not enclose their own centre line")
    inner = [b for b in bins if bins[0] + 2 <= b <= bins[-1] - 2] or bins
    right = max(lo_bins[b] for b in inner)
    left = min(hi_bins[b] for b in inner)
    return float(right), float(left), side


# ------------------------------------------------------------------------------------------------
# goal
# ------------------------------------------------------------------------------------------------

def _goal_lane(pp, net, route, road, src) -> tuple[float, str]:
    goal_ids = _goal_lanelets(pp, net)
    if not goal_ids:
        return 0.0, "no goal position: the initial lane is kept"
    if goal_ids & set(route):
        return 0.0, f"goal on the route (lanelets {sorted(goal_ids & set(route))})"
    for lid in route:
        cur = net.find_lanelet_by_id(lid)
        for side in ("adj_left", "adj_right"):
            nb, hops = cur, 0
            while True:
                nxt = getattr(nb, side)
                same = getattr(nb, side + "_same_direction")
                if nxt is None or not same:
                    break
                nb, hops = net.find_lanelet_by_id(nxt), hops + 1
                if nb.lanelet_id in goal_ids:
                    c = np.asarray(nb.center_vertices, float)
                    _, y = road.to_frenet(c[:, 0], c[:, 1])
                    y_ref = float(np.median(np.asarray(y)))
                    return y_ref, (f"goal in lanelet {nb.lanelet_id}, {hops} lane(s) {side[4:]} of the route: "
                                   f"reference lane y_ref = {y_ref:.2f} m")
    raise _err(src, f"goal lanelet {sorted(goal_ids)[0]}",
               "the goal is neither on the route nor in a same-direction lane beside it (a turn or an "
               "opposite lane would be needed)")


def _goal_speed(pp) -> float | None:
    for st in pp.goal.state_list:
        v = getattr(st, "velocity", None)
        if v is not None and hasattr(v, "start"):
            return 0.5 * (float(v.start) + float(v.end))
    return None


def _goal_time_end(pp) -> int | None:
    ends = [int(st.time_step.end) for st in pp.goal.state_list
            if getattr(st, "time_step", None) is not None and hasattr(st.time_step, "end")]
    return max(ends) if ends else None


# ------------------------------------------------------------------------------------------------
# obstacles
# ------------------------------------------------------------------------------------------------

def _size(shape, heading: float) -> tuple[float, float]:
    """Length and width [m] of an obstacle's shape along / across ``heading``."""
    name = type(shape).__name__
    if name == "Rectangle":
        return float(shape.length), float(shape.width)
    if name == "Circle":
        return 2.0 * float(shape.radius), 2.0 * float(shape.radius)
    verts = []
    for sh in getattr(shape, "shapes", [shape]):
        if hasattr(sh, "vertices"):
            verts.append(np.asarray(sh.vertices, float))
        elif hasattr(sh, "radius"):
            c = np.asarray(sh.center, float)
            verts.append(c + sh.radius * np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]]))
    v = np.vstack(verts)
    c, s = math.cos(heading), math.sin(heading)
    along, across = v @ np.array([c, s]), v @ np.array([-s, c])
    return float(np.ptp(along)), float(np.ptp(across))


def _outline(shape) -> np.ndarray:
    """Points (rows x, y [m]) whose hull encloses a CommonRoad shape placed in the scenario: a
    polygon's or rectangle's vertices, a circle's circumscribed 16-gon, a group's union."""
    pts = []
    for sh in getattr(shape, "shapes", [shape]):
        if hasattr(sh, "radius"):
            a = np.linspace(0.0, 2.0 * math.pi, 16, endpoint=False)
            r = float(sh.radius) / math.cos(math.pi / 16)
            pts.append(np.asarray(sh.center, float)[:2] + r * np.column_stack([np.cos(a), np.sin(a)]))
        else:
            pts.append(np.asarray(sh.vertices, float)[:, :2])
    return np.vstack(pts)


def _obstacles(cr, road, right, left, t0, dt, t_last, src, warnings) -> list:
    out = []
    L = road.length_m

    def near(s, y) -> bool:
        s, y = np.asarray(s), np.asarray(y)
        return bool(np.any((s >= -FILTER_MARGIN_M) & (s <= L + FILTER_MARGIN_M)
                           & (y >= right - FILTER_MARGIN_M) & (y <= left + FILTER_MARGIN_M)))

    for ob in cr.static_obstacles:
        st = ob.initial_state
        x, y = np.asarray(st.position, float)[:2]
        s0, y0 = (float(v) for v in road.to_frenet(x, y))
        label = f"static obstacle {ob.obstacle_id} ({ob.obstacle_type.value})"
        if not near(s0, y0):
            _warn(warnings, src, f"{label} is away from the route and left out")
            continue
        fs, fy = (np.asarray(v, float) for v in road.to_frenet(*_outline(ob.occupancy_at_time(st.time_step).shape).T))
        out.append(Obstacle(label, float(np.ptp(fs)), float(np.ptp(fy)), 0.5 * float(fs.min() + fs.max()),
                            0.5 * float(fy.min() + fy.max())))
    for ob in cr.dynamic_obstacles:
        label = f"dynamic obstacle {ob.obstacle_id} ({ob.obstacle_type.value})"
        pred = ob.prediction
        if pred is not None and type(pred).__name__ != "TrajectoryPrediction":
            _warn(warnings, src, f"{label} has a {type(pred).__name__}, which ltplan cannot represent; left out")
            continue
        states = [ob.initial_state] + (list(pred.trajectory.state_list) if pred is not None else [])
        steps = np.array([int(st.time_step) for st in states])
        if steps.size == 0 or steps.max() < t0 or steps.min() > t_last:
            _warn(warnings, src, f"{label} exists only outside the run's time steps {t0}-{t_last}; left out")
            continue
        xy = np.array([np.asarray(st.position, float)[:2] for st in states])
        heading = np.unwrap(np.array([float(getattr(st, "orientation", 0.0) or 0.0) for st in states]))
        s, y = (np.asarray(v, float) for v in road.to_frenet(xy[:, 0], xy[:, 1]))
        if not near(s, y):
            _warn(warnings, src, f"{label} is away from the route and left out")
            continue
        rel = heading - np.asarray(road.heading(s), float)
        rel = np.arctan2(np.sin(rel), np.cos(rel))
        length, width = _size(ob.obstacle_shape, 0.0) if type(ob.obstacle_shape).__name__ != "Rectangle" \
            else (float(ob.obstacle_shape.length), float(ob.obstacle_shape.width))
        out.append(TrajectoryObstacle(label, length, width, (steps - t0) * dt, s, y, rel))
    return out
