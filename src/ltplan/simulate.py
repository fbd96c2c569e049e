"""Receding-horizon simulation: plan, apply the first input for T_s, propagate, repeat.

The plant is a replaceable part. :class:`OwnModelPlant` propagates the planner's own model (the
paper's set-up) with a finer RK4 than the planner's shooting. Each step is logged as one row of
named values (:data:`SimLog.rows`); :func:`log_units` gives every column's unit.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from .models.base import VehicleModel
from .obstacles import Obstacle, ellipse_semi_axes, footprint, rectangle_clearance
from .planner import Planner
from .scenario import Scenario
from .vehicle import VehicleParams


class Plant(Protocol):
    """A plant advances the planner-state ``x`` by ``dt`` under input ``u``."""

    def step(self, x: np.ndarray, u: np.ndarray, kappa: float, dt: float) -> np.ndarray: ...


class OwnModelPlant:
    """The planner's own model as plant, integrated with RK4 at ``substeps`` per sample."""

    def __init__(self, model: VehicleModel, dt: float, substeps: int = 4):
        self.model = model
        self._step = model.rk4_step(dt, substeps)
        self.dt = dt

    def step(self, x, u, kappa, dt):
        assert abs(dt - self.dt) < 1e-12
        return np.asarray(self._step(x, u, kappa)).ravel()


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
        return any(r[f"clearance_{j}"] <= 0.0 for r in self.rows for j in range(len(self.obstacle_names)))


WHEELS = ("fl", "fr", "rl", "rr")


def log_units(model: VehicleModel, n_obstacles: int) -> dict[str, str]:
    """Column name -> unit of the per-step log of ``model`` with ``n_obstacles`` obstacles."""
    units = {"t": "s", "x": "m", "y": "m", "heading": "rad", "s": "m", "y_e": "m", "psi_e": "rad",
             "speed": "m/s", "yaw_rate": "rad/s", "lat_acc": "m/s^2", "a_y": "m/s^2", "a_x": "m/s^2"}
    for name in model.input_names:
        units[name] = model.units[name]
    if model.name == "double_track":
        units.update({"v_y": "m/s", "roll": "rad", "dFz_f": "N", "dFz_r": "N"})
        for q, unit in (("Fz", "N"), ("alpha", "rad"), ("fy", "N"), ("alpha0", "rad")):
            units.update({f"{q}_{w}": unit for w in WHEELS})
        units.update({"friction_use_f": "-", "friction_use_r": "-"})
    units.update({"solve_time": "s", "iterations": "-", "converged": "-", "fallback": "-", "cost": "-",
                  "status": "-"})
    for j in range(n_obstacles):
        units.update({f"obs{j}_x": "m", f"obs{j}_y": "m", f"obs{j}_s": "m", f"obs{j}_y_e": "m",
                      f"ellipse_{j}": "-", f"clearance_{j}": "m"})
    return units


def simulate(scenario: Scenario, vehicle: VehicleParams, planner: Planner | None = None,
             plant: Plant | None = None, progress: Callable[[int, int, dict], None] | None = None,
             on_row: Callable[[dict], None] | None = None) -> SimLog:
    """Run ``scenario`` for its duration and return the log.

    ``progress(step, n_steps, row)`` is called after every step; ``on_row(row)`` lets a caller
    write each row as it is made (incremental CSV). Ctrl-C stops the run, keeping the log so far
    (``SimLog.interrupted``).
    """
    cfg = scenario.planner
    planner = planner or Planner(vehicle, cfg)
    model = planner.model
    ts = cfg.ts_s
    plant = plant or OwnModelPlant(model, ts)
    road = scenario.road
    n_steps = int(round(scenario.duration_s / ts))
    y_bounds = scenario.ego_bounds(vehicle.width_m)
    log = SimLog(scenario.name, cfg.model, vehicle.name, cfg.horizon,
                 obstacle_names=[o.name for o in scenario.obstacles])
    x = initial_planner_state(model, scenario)
    u_prev = np.zeros(model.nu)
    t_start = time.perf_counter()
    try:
        for k in range(n_steps):
            t = k * ts
            obstacles = [o.at(t) for o in scenario.obstacles]
            result = planner.step(x, u_prev, obstacles, road, scenario.y_ref_m, scenario.v_ref_mps, y_bounds)
            u = result.first_input.copy()
            row = _row(model, vehicle, road, t, x, u, result, obstacles, cfg.y_buffer_m)
            log.rows.append(row)
            log.plans.append(result.plan.states.copy())
            if on_row:
                on_row(row)
            if progress:
                progress(k + 1, n_steps, row)
            kappa = float(road.kappa(x[model.ix("s")]))
            x = plant.step(x, u, kappa, ts)
            x[model.ix("x_t")] = 0.0
            u_prev = u
            if not np.all(np.isfinite(x)):
                log.rows[-1]["status"] = "non-finite state after this step; run stopped"
                break
    except KeyboardInterrupt:
        log.interrupted = True
    log.wall_time_s = time.perf_counter() - t_start
    return log


def initial_planner_state(model: VehicleModel, scenario: Scenario) -> np.ndarray:
    """The ego's start as a state of the planner ``model`` (straight ahead, in steady motion)."""
    x = np.zeros(model.nx)
    x[model.ix("v")] = scenario.ego_speed_mps
    x[model.ix("y_e")] = scenario.ego_y0_m
    x[model.ix("s")] = scenario.ego_s0_m
    x[model.ix("zeta")] = scenario.ego_speed_mps  # F12: zeta_CA(0) = v(0)
    return x


def _row(model, vehicle, road, t, x, u, result, obstacles: list[Obstacle], y_buffer) -> dict:
    kappa = float(road.kappa(x[model.ix("s")]))
    out = model.output_values(x, u, kappa)
    s, y_e, psi_e = x[model.ix("s")], x[model.ix("y_e")], x[model.ix("psi_e")]
    px, py, heading = road.to_cartesian(s, y_e, psi_e)
    row = {"t": t, "x": float(px), "y": float(py), "heading": float(heading), "s": s, "y_e": y_e,
           "psi_e": psi_e, "speed": out["speed"], "yaw_rate": out["yaw_rate"], "lat_acc": out["lat_acc"],
           "a_y": out["a_y"], "a_x": out["a_x"]}
    for name, value in zip(model.input_names, u):
        row[name] = float(value)
    if model.name == "double_track":
        row.update({"v_y": x[model.ix("v_y")], "roll": out["roll"], "dFz_f": out["dFz_f"], "dFz_r": out["dFz_r"]})
        for q in ("Fz", "alpha", "fy", "alpha0"):
            row.update({f"{q}_{w}": float(out[q][i]) for i, w in enumerate(WHEELS)})
        row["friction_use_f"], row["friction_use_r"] = map(float, out["friction_use"])
    solved = result.solved
    row.update({"solve_time": solved.solve_time_s if solved else 0.0,
                "iterations": solved.iterations if solved else 0,
                "converged": int(bool(solved and solved.success)), "fallback": int(result.fallback),
                "cost": solved.cost if solved and solved.success else math.nan,
                "status": solved.status if solved else "not solved"})
    ego_box = footprint(s, y_e, vehicle.length_m, vehicle.width_m, road, psi_e)
    for j, o in enumerate(obstacles):
        ox, oy = road.to_cartesian(o.s0_m, o.y0_m)
        dl, dw = ellipse_semi_axes(vehicle.length_m, vehicle.width_m, o.length_m, o.width_m, y_buffer)
        row.update({f"obs{j}_x": float(ox), f"obs{j}_y": float(oy), f"obs{j}_s": o.s0_m, f"obs{j}_y_e": o.y0_m,
                    f"ellipse_{j}": ((y_e - o.y0_m) / dw) ** 2 + ((s - o.s0_m) / dl) ** 2,
                    f"clearance_{j}": rectangle_clearance(ego_box, footprint(o.s0_m, o.y0_m, o.length_m,
                                                                              o.width_m, road))})
    return row
