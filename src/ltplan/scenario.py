"""Scenarios: road, lane bounds, ego start, obstacles, vehicle, planner and duration.

Scenario files are TOML (format in the README, "Scenario files"); the built-in scenarios ship as
files in ``ltplan/data/scenarios`` (``paper``: static car + oncoming car, paper Fig. 6 with the
numbers of ``docs/model.md`` §5.0; ``curve``: a stopped car in a 150 m radius curve).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path

from .collision import COLLISION
from .config import (COLLISIONS, CONSTRAINT_MODES, FORMULATIONS, MAX_COLLISION_CIRCLES, ROAD_BOUNDS, PlannerConfig,
                     SolverOptions, Weights)
from .constants import G
from .errors import InputError
from .fields import Table, load_toml
from .models import planner_name
from .obstacles import Obstacle
from .road import Road, Segment, SegmentRoad, SplineRoad, StraightRoad
from .vehicle import PRESETS, VehicleParams, load_vehicle

BUILT_IN = ("paper", "curve")


@dataclass(frozen=True)
class Scenario:
    """One planning scenario (SI units; lateral positions in the road's Frenet frame).

    ``y_right_edge_m``/``y_left_edge_m`` are the road edges; the ego's centre stays half its
    width inside them (8j). ``y_ref_m`` is the lane centre the planner tracks. ``vehicle`` is
    the resolved vehicle (``vehicle_spec`` and ``cg_height_factor`` say where it came from:
    a preset name or a file, and the CG-height factor applied). ``planner`` fixes the problem,
    ``solver`` how it is solved. A scenario checks its start when it is made
    (:meth:`check_start`), so every Scenario can be run.
    """

    name: str
    road: Road
    y_ref_m: float
    y_right_edge_m: float
    y_left_edge_m: float
    ego_s0_m: float
    ego_y0_m: float
    ego_speed_mps: float
    v_ref_mps: float
    obstacles: tuple[Obstacle, ...]
    vehicle: VehicleParams
    vehicle_spec: str = "suv"
    cg_height_factor: float = 1.0
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    solver: SolverOptions = field(default_factory=SolverOptions)
    duration_s: float = 20.0
    description: str = ""
    source: str = ""
    #: What a correct planner does here (suite scenarios): ``"pass"`` (drives through without
    #: collision) or ``"stop"`` (stops without collision); "" if the file does not say.
    expected: str = ""
    #: A free label grouping suite scenarios (e.g. ``"cut-in"``); "" if none.
    category: str = ""
    #: A goal region (``goal.reached(row) -> bool`` on a log row: ``t``, ``x``, ``y``, ``heading``,
    #: ``speed``), or None; the run stops with outcome ``goal reached`` once it holds.
    goal: object | None = None

    def __post_init__(self) -> None:
        self.check_start()

    def ego_bounds(self, width_m: float) -> tuple[float, float]:
        """Bounds on the ego centre's y_e (8j) for a vehicle of ``width_m``."""
        return (self.y_right_edge_m + width_m / 2, self.y_left_edge_m - width_m / 2)

    def with_planner(self, **changes) -> "Scenario":
        """A copy with planner settings changed (model, horizon, a_y_max_mps2, ...)."""
        return replace(self, planner=replace(self.planner, **changes))

    def with_solver(self, **changes) -> "Scenario":
        """A copy with solver options changed (solver, codegen, max_iter, ...)."""
        return replace(self, solver=replace(self.solver, **changes))

    def with_vehicle(self, spec: str | VehicleParams | None = None, cg_height_factor: float | None = None) -> "Scenario":
        """A copy with another vehicle: a preset name, a vehicle file or a VehicleParams, and/or
        another CG-height factor (applied to the preset or file, not on top of the old factor)."""
        factor = self.cg_height_factor if cg_height_factor is None else cg_height_factor
        if isinstance(spec, VehicleParams):
            vehicle = spec if cg_height_factor is None else spec.with_cg_height_factor(factor)
            return replace(self, vehicle=vehicle, vehicle_spec=spec.name, cg_height_factor=factor)
        spec = self.vehicle_spec if spec is None else spec
        return replace(self, vehicle=load_vehicle(spec, factor), vehicle_spec=spec, cg_height_factor=factor)

    def check_start(self) -> None:
        """Reject a start outside the road or inside an obstacle's collision ellipse."""
        width_m = self.vehicle.width_m
        lo, hi = self.ego_bounds(width_m)
        if lo >= hi:
            raise InputError(self.source, "road", "the road is narrower than the vehicle")
        if not (lo <= self.ego_y0_m <= hi):
            raise InputError(self.source, "ego.y0_m",
                             f"ego starts outside the road (its centre must lie in [{lo:.2f}, {hi:.2f}] m)",
                             self.ego_y0_m)
        for i, o in enumerate(self.obstacles):
            if not o.present:
                continue
            now = COLLISION.node(COLLISION.parameters(o, self.vehicle.length_m, width_m, self.planner.y_buffer_m,
                                                      self.ego_s0_m, [0.0]), 0)
            if now["active"] > 0 and COLLISION.value(now, 0.0, self.ego_y0_m, 0.0, self.planner.ts_s) < 1.0:
                raise InputError(self.source, f"obstacle[{i}]",
                                 f"obstacle '{o.name}' overlaps the ego's start (inside its collision ellipse)")
        if self.road.kappa_max_abs * max(abs(self.y_left_edge_m), abs(self.y_right_edge_m)) >= 0.95:
            raise InputError(self.source, "road", "road too curved for its width (kappa y_e must stay below 1)")


def scenario_path(name: str) -> Path:
    return Path(str(resources.files("ltplan") / "data" / "scenarios" / f"{name}.toml"))


def load_scenario(spec: str | Path) -> Scenario:
    """A built-in scenario by name (``paper``, ``curve``) or a TOML scenario file (for every
    format, CommonRoad XML included, use :func:`ltplan.loading.load_scenario`)."""
    text = str(spec)
    if text in BUILT_IN:
        path = scenario_path(text)
    else:
        path = Path(text)
        if not path.suffix and not path.exists():
            raise InputError("", "scenario", f"unknown scenario; built in: {', '.join(BUILT_IN)}, or give a .toml file",
                             text)
    return parse_scenario(load_toml(path), path.name)


#: The keys of every table of a scenario file, checked before reading (see ``Table.expect``), so
#: that a misspelt required key is reported as unknown ("did you mean"), not as missing.
FILE_KEYS = {
    "scenario": ("name", "description", "duration_s", "expected", "category"),
    "road": ("kind", "length_m", "radius_m", "arc_length_m", "lead_in_m", "lead_out_m", "direction",
             "x_m", "y_m", "smoothing", "lengths_m", "curvatures_1pm", "lane_centre_m", "right_edge_m",
             "left_edge_m"),
    "ego": ("s0_m", "y0_m", "speed_mps", "reference_speed_mps"),
    "vehicle": ("preset", "file", "cg_height_factor"),
    "planner": ("model", "horizon", "ts_s", "a_y_max_g", "tyre", "y_buffer_m", "max_iter", "max_cpu_time_s",
                "solver", "weights", "formulation", "min_wheel_load_fraction", "time_budget_s", "collision",
                "collision_circles", "road_bound", "constraints", "slack_weight", "blocked_road_stop",
                "passing_restart"),
    "obstacle": ("name", "length_m", "width_m", "s0_m", "y0_m", "v_t_mps", "v_n_mps", "a_t_mps2", "a_n_mps2"),
}
WEIGHT_KEYS = ("q", "r", "s", "t")
#: The values of ``scenario.expected``: drive through without collision, or stop without collision.
EXPECTED_OUTCOMES = ("pass", "stop")


def parse_scenario(data: dict, src: str) -> Scenario:
    """Build a :class:`Scenario` from parsed TOML (``src`` names the file in messages)."""
    top = Table(data, src).expect(tuple(FILE_KEYS))
    meta = top.table("scenario", keys=FILE_KEYS["scenario"])
    road_t, ego_t = top.table("road", keys=FILE_KEYS["road"]), top.table("ego", keys=FILE_KEYS["ego"])
    veh_t = top.table("vehicle", required=False, keys=FILE_KEYS["vehicle"]) or Table({}, src, "vehicle")
    plan_t = top.table("planner", required=False, keys=FILE_KEYS["planner"]) or Table({}, src, "planner")
    obstacle_ts = [t.expect(FILE_KEYS["obstacle"]) for t in top.tables("obstacle")]
    top.finish()

    name = meta.string("name")
    description = meta.string("description", "")
    duration = meta.number("duration_s", positive=True, hi=600.0)
    expected = meta.string("expected", "", choices=EXPECTED_OUTCOMES)
    category = meta.string("category", "")
    meta.finish()

    road = _parse_road(road_t)
    y_ref = road_t.number("lane_centre_m", 0.0)
    right = road_t.number("right_edge_m")
    left = road_t.number("left_edge_m")
    road_t.finish()
    if left <= right:
        raise road_t.error("left_edge_m", f"must exceed right_edge_m = {right:g}", left)
    if not (right < y_ref < left):
        raise road_t.error("lane_centre_m", "must lie between the road edges", y_ref)

    ego = dict(
        s0=ego_t.number("s0_m", 0.0),
        y0=ego_t.number("y0_m", y_ref),
        speed=ego_t.number("speed_mps", positive=True, hi=80.0),
    )
    ego["v_ref"] = ego_t.number("reference_speed_mps", ego["speed"], positive=True, hi=80.0)
    ego_t.finish()

    vehicle_spec = veh_t.string("preset", "suv", choices=PRESETS)
    if veh_t.has("file"):
        vehicle_spec = str((Path(src).parent / veh_t.string("file")))
    cg = veh_t.number("cg_height_factor", 1.0, positive=True, lo=0.5, hi=2.0)
    veh_t.finish()
    vehicle = load_vehicle(vehicle_spec, cg)

    planner, solver = _parse_planner(plan_t)
    obstacles = []
    for t in obstacle_ts:
        obstacles.append(Obstacle(
            name=t.string("name", f"obstacle {len(obstacles) + 1}"),
            length_m=t.number("length_m", positive=True), width_m=t.number("width_m", positive=True),
            s0_m=t.number("s0_m"), y0_m=t.number("y0_m"),
            v_t_mps=t.number("v_t_mps", 0.0), v_n_mps=t.number("v_n_mps", 0.0),
            a_t_mps2=t.number("a_t_mps2", 0.0), a_n_mps2=t.number("a_n_mps2", 0.0),
        ))
        t.finish()
    # one obstacle slot per obstacle: the NLP carries no switched-off ellipse rows (paper eq. 8e
    # has one constraint per obstacle)
    planner = replace(planner, max_obstacles=len(obstacles))
    return Scenario(name=name, road=road, y_ref_m=y_ref, y_right_edge_m=right, y_left_edge_m=left,
                    ego_s0_m=ego["s0"], ego_y0_m=ego["y0"], ego_speed_mps=ego["speed"], v_ref_mps=ego["v_ref"],
                    obstacles=tuple(obstacles), vehicle=vehicle, vehicle_spec=vehicle_spec, cg_height_factor=cg,
                    planner=planner, solver=solver, duration_s=duration, description=description, source=src,
                    expected=expected, category=category)


def _parse_road(t: Table) -> Road:
    kind = t.string("kind", choices=("straight", "curve", "segments", "points"))
    try:
        if kind == "straight":
            return StraightRoad(t.number("length_m", positive=True))
        if kind == "curve":
            radius = t.number("radius_m", positive=True)
            return SegmentRoad.curve(radius, t.number("arc_length_m", positive=True),
                                     t.number("lead_in_m", 0.0, nonnegative=True),
                                     t.number("lead_out_m", 0.0, nonnegative=True),
                                     left=t.string("direction", "left", choices=("left", "right")) == "left")
        if kind == "segments":  # straights and arcs in order: lengths [m], curvatures [1/m] (left +)
            lengths, kappas = t.numbers("lengths_m"), t.numbers("curvatures_1pm")
            if len(kappas) != len(lengths):
                raise t.error("curvatures_1pm", f"must have as many entries as lengths_m ({len(lengths)})",
                              len(kappas))
            if any(v <= 0 for v in lengths):
                raise t.error("lengths_m", "every length must be positive", list(lengths))
            return SegmentRoad([Segment(a, k) for a, k in zip(lengths, kappas)])
        xs, ys = t.numbers("x_m"), t.numbers("y_m")
        if len(xs) != len(ys):
            raise t.error("y_m", f"must have as many entries as x_m ({len(xs)})", len(ys))
        return SplineRoad(xs, ys, t.number("smoothing", 0.0, nonnegative=True))
    except InputError as exc:
        if exc.source:
            raise
        # SplineRoad names its arguments; report the file's keys
        key = {"x_points": "x_m", "y_points": "y_m"}.get(exc.field, exc.field)
        raise t.error(key, exc.reason, exc.value) from None


def _parse_planner(t: Table) -> tuple[PlannerConfig, SolverOptions]:
    from .solvers import available_solvers

    model = planner_name(t.string("model", "new"), t.source, t.field("model"))
    horizon = t.integer("horizon", 25, lo=1, hi=1_000_000)  # PlannerConfig checks the range
    ts = t.number("ts_s", 0.1, positive=True, hi=1.0)
    a_y_max_g = t.number("a_y_max_g", 0.0, nonnegative=True, hi=2.0)
    tyre = t.string("tyre", "smooth", choices=("smooth", "exact"))
    y_buffer = t.number("y_buffer_m", 0.15, nonnegative=True, hi=5.0)
    max_iter = t.integer("max_iter", 200, lo=1, hi=100000)
    cpu = t.number("max_cpu_time_s", 5.0, positive=True)
    solver = t.string("solver", "ipopt", choices=available_solvers())
    # the double track's load transfer: "consistent" (lagged sum F_y / m, wheel loads >=
    # min_wheel_load_fraction x static) or "paper" (a_y = v r, F2); time_budget_s: per step [s],
    # default T_s with generated code (SolverOptions.budget_s)
    defaults = PlannerConfig()
    formulation = t.string("formulation", defaults.formulation, choices=FORMULATIONS)
    min_load = t.number("min_wheel_load_fraction", defaults.min_wheel_load_fraction, nonnegative=True, hi=0.99)
    budget = t.number("time_budget_s", None, positive=True, hi=600.0)
    # the collision model, the road bound and hard or soft constraints (ltplan.collision, PlannerConfig)
    geometry = dict(collision=t.string("collision", defaults.collision, choices=COLLISIONS),
                    collision_circles=t.integer("collision_circles", defaults.collision_circles, lo=1,
                                                hi=MAX_COLLISION_CIRCLES),
                    road_bound=t.string("road_bound", defaults.road_bound, choices=ROAD_BOUNDS),
                    constraints=t.string("constraints", defaults.constraints, choices=CONSTRAINT_MODES),
                    slack_weight=t.number("slack_weight", defaults.slack_weight, positive=True))
    # braking before a blocked road and the passing restart (ltplan.blocking, Planner._passing_restart)
    behaviour = dict(blocked_road_stop=t.boolean("blocked_road_stop", defaults.blocked_road_stop),
                     passing_restart=t.boolean("passing_restart", defaults.passing_restart))
    wt = t.table("weights", required=False, keys=WEIGHT_KEYS)
    weights = Weights()
    if wt is not None:
        weights = Weights(
            q=wt.numbers("q", weights.q, length=3), r=wt.numbers("r", weights.r, length=3),
            s=wt.numbers("s", weights.s, length=3), t=wt.number("t", weights.t, nonnegative=True))
        for key in ("q", "r", "s"):
            if any(v < 0 for v in getattr(weights, key)):
                raise wt.error(key, "weights must not be negative", list(getattr(weights, key)))
        wt.finish()
    t.finish()
    try:
        config = PlannerConfig(model=model, horizon=horizon, ts_s=ts, weights=weights,
                               a_y_max_mps2=a_y_max_g * G if a_y_max_g > 0 else None, tyre=tyre,
                               y_buffer_m=y_buffer, formulation=formulation, min_wheel_load_fraction=min_load,
                               **geometry, **behaviour)
    except InputError as exc:  # name the file's key
        raise t.error(exc.field, exc.reason, exc.value) from None
    return config, SolverOptions(solver=solver, max_iter=max_iter, max_cpu_time_s=cpu,
                                 time_budget_s=budget)
