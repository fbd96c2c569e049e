"""Receding-horizon simulation: plan, apply the first input for T_s, propagate, repeat.

The plant is a replaceable part. :class:`OwnModelPlant` propagates the planner's own model (the
paper's set-up) with a finer RK4 than the planner's shooting. Each step is logged as one row of
named values (:data:`SimLog.rows`); :func:`log_units` gives every column's unit.

Safety checks made every step (the outcome of a run is :attr:`SimLog.outcome`):

- the input and the propagated state must be finite; otherwise the run stops at once, the
  non-finite state is never used, and the outcome is ``"numerical failure at step k"`` (``k``
  counts planner steps from 0, i.e. the row of the CSV whose propagation failed);
- the speed is clipped at 0 (the plant must not reverse under emergency braking);
- a run whose planner is on its emergency plan (no collision-free plan) stops once the speed is
  below the planner's minimum (0.5 m/s): outcome ``"stopped: no collision-free plan"``;
- a planner that only crawls (the NLP's speed floor of 0.5 m/s keeps it creeping towards
  whatever blocks the road) is taken off and the ego brakes to a stop on the emergency plan,
  with the same outcome: once the ego is below :data:`V_CRAWL_MPS` (with a reference speed above
  it) and either its whole converged plan stays below it too or it has been below it for
  :data:`CRAWL_LIMIT_S`;
- the ego's footprint is checked between the logged steps too (:mod:`ltplan.footprint_check`):
  the first contact with an obstacle ends the run at the first logged state at or after it
  (the log shows the contact), outcome ``"collision"``;
- the run stops when the ego's front reaches the road's end (``road.length_m``): outcome
  ``"end of road"`` (beyond it the road is only a straight extrapolation);
- a scenario with a goal region (:attr:`Scenario.goal`, e.g. a CommonRoad planning problem) stops
  at the first logged state inside it: outcome ``"goal reached"``.

Each row also logs the planner step's wall time (``step_time``) and whether it exceeded the
step's time budget (``budget_overrun``, 0/1; :attr:`ltplan.planner.Planner.budget_s`).

An obstacle that is absent at a step (a predicted trajectory that has not begun or has ended)
logs a NaN position and an infinite ellipse value and clearance.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from .collision import COLLISION
from .footprint_check import FootprintCheck
from .interrupts import InterruptLatch
from .models import PlannerTraits, planner_traits
from .models.base import VehicleModel
from .obstacles import Obstacle, footprint, rectangle_clearance
from .planner import FALLBACK_EMERGENCY, FALLBACK_KINDS, Planner, PlanResult
from .problem import V_MIN_NLP_MPS, Plan
from .scenario import Scenario


#: Outcomes of a run (:attr:`SimLog.outcome`; ``numerical failure at step k`` is formatted).
OUTCOME_COMPLETED = "completed"
OUTCOME_COLLISION = "collision"
OUTCOME_STOPPED = "stopped: no collision-free plan"
OUTCOME_INTERRUPTED = "interrupted"
OUTCOME_NUMERICAL = "numerical failure at step {k}"
OUTCOME_GOAL = "goal reached"
OUTCOME_ROAD_END = "end of road"
#: Outcomes of a run that ended as it should (``ltplan run`` exits 0).
OUTCOMES_OK = (OUTCOME_COMPLETED, OUTCOME_GOAL, OUTCOME_ROAD_END)

#: A speed [m/s] at which a planner whose whole plan stays below it only crawls (twice the NLP's
#: speed floor V_MIN_NLP_MPS): the run brakes to a stop instead.
V_CRAWL_MPS = 2.0 * V_MIN_NLP_MPS
#: The longest time [s] the ego may crawl below V_CRAWL_MPS before the run brakes it to a stop.
CRAWL_LIMIT_S = 0.5


class Plant(Protocol):
    """What the simulation drives: it takes the planner's plan and returns the measured state.

    ``units``: extra log columns (name -> unit) that :meth:`row` fills for each step.
    """

    units: dict[str, str]

    def reset(self, x0: np.ndarray, obstacles: tuple[Obstacle, ...]) -> np.ndarray:
        """Start at planner state ``x0``; return the measured planner state."""
        ...

    def advance(self, x: np.ndarray, plan: Plan, t: float, dt: float) -> np.ndarray:
        """Carry out ``plan`` (made at time ``t`` from ``x``) for ``dt``; return the next state."""
        ...

    def row(self) -> dict:
        """The extra columns for the step just taken."""
        ...


class OwnModelPlant:
    """The planner's own model as plant (the paper's set-up): the plan's first input is held for
    the sample and integrated with RK4 at ``substeps`` per sample."""

    units: dict[str, str] = {}

    def __init__(self, model: VehicleModel, dt: float, substeps: int = 4, road=None):
        self.model = model
        self._step = model.rk4_step(dt, substeps)
        self.dt = dt
        self.road = road

    def reset(self, x0, obstacles=()):
        return x0

    def advance(self, x, plan, t, dt):
        kappa = float(self.road.kappa(x[self.model.ix("s")])) if self.road is not None else 0.0
        return self.step(x, plan.inputs[0], kappa, dt)

    def step(self, x, u, kappa, dt):
        assert abs(dt - self.dt) < 1e-12
        return np.asarray(self._step(x, u, kappa)).ravel()

    def row(self) -> dict:
        return {}


@dataclass
class SimLog:
    """The per-step log of a run, plus what the run was.

    ``rows`` is a list of dicts with the columns of :func:`log_units`; ``plans`` keeps the
    predicted state trajectories (absolute s) for plotting.
    """

    scenario: str
    planner: str
    vehicle: str
    horizon: int
    rows: list[dict] = field(default_factory=list)
    plans: list[np.ndarray] = field(default_factory=list)
    obstacle_names: list[str] = field(default_factory=list)
    wall_time_s: float = 0.0
    interrupted: bool = False
    #: Why the run ended before its duration ("" if it did not): OUTCOME_COLLISION,
    #: OUTCOME_STOPPED, OUTCOME_GOAL, OUTCOME_ROAD_END or a formatted OUTCOME_NUMERICAL.
    stop_reason: str = ""
    #: Continuous-time footprint checks (:class:`ltplan.footprint_check.FootprintCheck`) over
    #: the logged steps and between them: least clearance [m] per obstacle, least margin [m] of
    #: the body's corners inside the road edges, and the first contact time [s] (None: none).
    min_clearance_m: list[float] = field(default_factory=list)
    min_road_margin_m: float = math.nan
    first_contact_s: float | None = None
    #: The time [s] the planner was taken off because it could only crawl (None: it was not).
    crawl_stop_s: float | None = None

    @property
    def outcome(self) -> str:
        """``completed``, ``collision``, ``stopped: no collision-free plan``, ``goal reached``,
        ``end of road``, ``interrupted`` or ``numerical failure at step k``; a collision anywhere
        in the run (at or between logged steps) takes precedence, then a numerical failure, a
        stop, the goal or the road's end, then an interruption. A run whose duration ends while it
        is on the emergency plan counts as stopped: it had no collision-free plan."""
        if self.collided:
            return OUTCOME_COLLISION
        if self.stop_reason:
            return self.stop_reason
        if self.interrupted:
            return OUTCOME_INTERRUPTED
        if self.rows and self.rows[-1]["fallback"] == FALLBACK_EMERGENCY:
            return OUTCOME_STOPPED
        return OUTCOME_COMPLETED

    @property
    def fallback_counts(self) -> dict[str, int]:
        """Steps per fallback kind other than ``none``: ``{"shifted": n, "emergency": m}``."""
        codes = [int(r["fallback"]) for r in self.rows]
        return {kind: codes.count(code) for code, kind in enumerate(FALLBACK_KINDS) if code}

    def column(self, name: str) -> np.ndarray:
        return np.array([r[name] for r in self.rows], dtype=float)

    @property
    def n_steps(self) -> int:
        return len(self.rows)

    @property
    def n_failed(self) -> int:
        return int(sum(1 for r in self.rows if not r["converged"]))

    @property
    def collided(self) -> bool:
        """Contact with an obstacle at a logged step or between steps."""
        return self.first_contact_s is not None or any(
            r[f"clearance_{j}"] <= 0.0 for r in self.rows for j in range(len(self.obstacle_names)))


def log_units(model: VehicleModel, n_obstacles: int, traits: PlannerTraits | None = None) -> dict[str, str]:
    """Column name -> unit of the per-step log of planner ``model`` and ``n_obstacles`` obstacles;
    the model's ``traits`` (default: the registered model's) add its own columns."""
    traits = traits or planner_traits(model.name)
    units = {"t": "s", "x": "m", "y": "m", "heading": "rad", "s": "m", "y_e": "m", "psi_e": "rad",
             "speed": "m/s", "yaw_rate": "rad/s", "lat_acc": "m/s^2", "a_y": "m/s^2", "a_x": "m/s^2"}
    for name in model.input_names:
        units[name] = model.units[name]
    units.update(traits.log_units(model))
    units.update({"solve_time": "s", "step_time": "s", "budget_overrun": "-", "iterations": "-",
                  "converged": "-", "fallback": "-", "cost": "-", "max_slack": "-", "status": "-"})
    for j in range(n_obstacles):
        units.update({f"obs{j}_x": "m", f"obs{j}_y": "m", f"obs{j}_s": "m", f"obs{j}_y_e": "m",
                      f"ellipse_{j}": "-", f"clearance_{j}": "m"})
    return units


def simulate(scenario: Scenario, planner: Planner | None = None, plant: Plant | None = None,
             progress: Callable[[int, int, dict], None] | None = None,
             on_row: Callable[[dict], None] | None = None, max_wall_s: float | None = None) -> SimLog:
    """Run ``scenario`` for its duration and return the log.

    ``planner``: default ``Planner(scenario.vehicle, scenario.planner, scenario.solver)``; the
    vehicle's footprint and lane bounds are the planner's vehicle's. ``plant``: default the
    planner's own model (:class:`OwnModelPlant`).

    ``progress(step, n_steps, row)`` is called after every step; ``on_row(row)`` lets a caller
    write each row as it is made (incremental CSV). Ctrl-C stops the run, keeping the log so far
    (``SimLog.interrupted``). The run also stops early on a numerical failure or once the ego
    has braked to a stop on the emergency plan (module docstring; ``SimLog.outcome``).
    ``max_wall_s``: stop between steps once the run has taken this many seconds of wall time; the
    log so far is kept and counts as interrupted.
    """
    planner = planner or Planner(scenario.vehicle, scenario.planner, scenario.solver)
    cfg, vehicle = planner.config, planner.vehicle
    model = planner.model
    ts = cfg.ts_s
    plant = plant or OwnModelPlant(model, ts, road=scenario.road)
    n_steps = int(round(scenario.duration_s / ts))
    y_bounds = scenario.ego_bounds(vehicle.width_m)
    log = SimLog(scenario.name, cfg.model, vehicle.name, cfg.horizon,
                 obstacle_names=[o.name for o in scenario.obstacles])
    x = plant.reset(initial_planner_state(model, scenario), scenario.obstacles)
    u_prev = np.zeros(model.nu)
    iv = model.ix("v")
    pose = [model.ix(n) for n in ("s", "y_e", "psi_e")]
    check = FootprintCheck(scenario.road, vehicle.length_m, vehicle.width_m, scenario.obstacles,
                           scenario.y_right_edge_m, scenario.y_left_edge_m)
    crawl = slow_since = None
    t_start = time.perf_counter()
    # Ctrl-C / SIGTERM: noted, and acted on between steps (a step's row is logged and written
    # whole, or not at all; CasADi cannot swallow it); a second one interrupts at once
    latch = InterruptLatch(defer=True)
    try:
        with latch:
            for k in range(n_steps):
                latch.check()
                row, result, u, x_next, failure = _one_step(planner, plant, scenario, k, x, u_prev, y_bounds,
                                                            crawl is not None)
                latch.check()
                check.add(k * ts, ts, x[pose], None if failure else x_next[pose])
                slow = scenario.v_ref_mps > V_CRAWL_MPS and x_next[iv] < V_CRAWL_MPS
                slow_since = (slow_since if slow_since is not None else (k + 1) * ts) if slow else None
                if crawl is None and slow and (_whole_plan_slow(result, iv)
                                               or (k + 1) * ts - slow_since >= CRAWL_LIMIT_S - 1e-9):
                    crawl = log.crawl_stop_s = (k + 1) * ts
                if check.collided and check.first_contact_s <= k * ts + 1e-9:  # at this logged state
                    log.stop_reason = OUTCOME_COLLISION
                elif failure:
                    row["status"] = f"{failure}; run stopped ({row['status']})"
                    log.stop_reason = OUTCOME_NUMERICAL.format(k=k)
                elif result.fallback == FALLBACK_EMERGENCY and x_next[iv] < V_MIN_NLP_MPS:
                    log.stop_reason = OUTCOME_STOPPED
                elif scenario.goal is not None and scenario.goal.reached(row):
                    log.stop_reason = OUTCOME_GOAL
                elif x_next[pose[0]] + 0.5 * vehicle.length_m >= scenario.road.length_m:
                    log.stop_reason = OUTCOME_ROAD_END
                log.rows.append(row)
                log.plans.append(result.plan.states.copy())
                if on_row:
                    on_row(row)
                if progress:
                    progress(k + 1, n_steps, row)
                if failure or log.stop_reason:
                    break
                if max_wall_s is not None and time.perf_counter() - t_start >= max_wall_s:
                    log.interrupted = True
                    break
                x = x_next
                u_prev = u
            latch.check()
    except KeyboardInterrupt:
        log.interrupted = True
    log.wall_time_s = time.perf_counter() - t_start
    log.min_clearance_m = list(check.min_clearance_m)
    log.min_road_margin_m = check.min_road_margin_m
    log.first_contact_s = check.first_contact_s
    return log


def _whole_plan_slow(result, iv: int) -> bool:
    """Whether the step's plan converged and its speed stays below :data:`V_CRAWL_MPS`."""
    return not result.fallback and bool(np.max(result.plan.states[:, iv]) < V_CRAWL_MPS)


def _one_step(planner, plant, scenario, k, x, u_prev, y_bounds, braking: bool = False):
    """Plan and propagate step ``k``: ``(row, result, u, x_next, failure)``; ``braking``: the
    planner was taken off (it could only crawl) and the emergency plan brakes to a stop."""
    road, ts = scenario.road, planner.config.ts_s
    t = k * ts
    obstacles = [o.at(t) for o in scenario.obstacles]
    if braking:
        t0 = time.perf_counter()
        plan = planner.emergency_plan(x, u_prev, road, scenario.y_ref_m,
                                      status="road blocked: the planner could only crawl; braking to a stop")
        result = PlanResult(plan=plan, solved=None, fallback=FALLBACK_EMERGENCY,
                            step_time_s=time.perf_counter() - t0)
    else:
        result = planner.step(x, u_prev, obstacles, road, scenario.y_ref_m, scenario.v_ref_mps, y_bounds)
    u = np.asarray(result.first_input, dtype=float).copy()
    row = _row(planner, road, t, x, u, result, obstacles)
    x_next, failure = _propagate(plant, planner.model, x, result.plan, t, ts)
    row.update(plant.row())
    return row, result, u, x_next, failure


def _propagate(plant: Plant, model: VehicleModel, x: np.ndarray, plan, t: float,
               ts: float) -> tuple[np.ndarray, str]:
    """The plant's next state with the speed clipped at 0, or ``(x, reason)`` if it (or the
    input) is not finite; a non-finite state is never handed on."""
    if not np.all(np.isfinite(plan.inputs[0])):
        return x, "non-finite input"
    try:
        x_next = np.asarray(plant.advance(x, plan, t, ts), dtype=float).ravel().copy()
    except (RuntimeError, ValueError, ArithmeticError) as exc:  # e.g. a CasADi evaluation error
        return x, "plant step failed: " + " ".join(str(exc).split())[:200]
    if x_next.shape != x.shape or not np.all(np.isfinite(x_next)):
        return x, "non-finite state after this step"
    x_next[model.ix("x_t")] = 0.0
    iv = model.ix("v")
    x_next[iv] = max(x_next[iv], 0.0)
    return x_next, ""


def initial_planner_state(model: VehicleModel, scenario: Scenario) -> np.ndarray:
    """The ego's start as a state of the planner ``model`` (straight ahead, in steady motion)."""
    x = np.zeros(model.nx)
    x[model.ix("v")] = scenario.ego_speed_mps
    x[model.ix("y_e")] = scenario.ego_y0_m
    x[model.ix("s")] = scenario.ego_s0_m
    x[model.ix("zeta")] = scenario.ego_speed_mps  # F12: zeta_CA(0) = v(0)
    return x


def _row(planner: Planner, road, t, x, u, result, obstacles: list[Obstacle]) -> dict:
    model, vehicle = planner.model, planner.vehicle
    kappa = float(road.kappa(x[model.ix("s")]))
    out = model.output_values(x, u, kappa)
    s, y_e, psi_e = x[model.ix("s")], x[model.ix("y_e")], x[model.ix("psi_e")]
    px, py, heading = road.to_cartesian(s, y_e, psi_e)
    row = {"t": t, "x": float(px), "y": float(py), "heading": float(heading), "s": s, "y_e": y_e,
           "psi_e": psi_e, "speed": out["speed"], "yaw_rate": out["yaw_rate"], "lat_acc": out["lat_acc"],
           "a_y": out["a_y"], "a_x": out["a_x"]}
    for name, value in zip(model.input_names, u):
        row[name] = float(value)
    row.update(planner.traits.log_values(model, x, out))
    row.update(planner.traits.plan_log_values(model, result.plan.states, result.plan.inputs))
    solved = result.solved
    row.update({"solve_time": solved.solve_time_s if solved else 0.0,
                "step_time": result.step_time_s, "budget_overrun": int(result.budget_overrun),
                "iterations": solved.iterations if solved else 0,
                "converged": int(bool(solved and solved.success)), "fallback": int(result.fallback),
                "cost": solved.cost if solved and solved.success else math.nan,
                "max_slack": solved.max_slack if solved else 0.0,
                "status": result.plan.status if result.fallback else solved.status})
    ego_box = footprint(s, y_e, vehicle.length_m, vehicle.width_m, road, psi_e)
    obs_p = planner.obstacle_parameters(obstacles, s)
    for j, o in enumerate(obstacles):
        if not o.present:  # its prediction has not begun or has ended
            row.update({f"obs{j}_x": math.nan, f"obs{j}_y": math.nan, f"obs{j}_s": math.nan, f"obs{j}_y_e": math.nan,
                        f"ellipse_{j}": math.inf, f"clearance_{j}": math.inf})
            continue
        ox, oy = road.to_cartesian(o.s0_m, o.y0_m)
        now = COLLISION.node(obs_p[j], 0)
        ellipse = COLLISION.value(now, 0.0, y_e, 0.0, planner.config.ts_s)  # now, steady semi-axes
        box = footprint(o.s0_m, o.y0_m, o.length_m, o.width_m, road, o.heading_offset_rad)
        row.update({f"obs{j}_x": float(ox), f"obs{j}_y": float(oy), f"obs{j}_s": o.s0_m, f"obs{j}_y_e": o.y0_m,
                    f"ellipse_{j}": float(ellipse), f"clearance_{j}": rectangle_clearance(ego_box, box)})
    return row
