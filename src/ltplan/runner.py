"""Run one scenario to an output folder: per-step CSV (written as the run goes), plots, summary.

Used by ``ltplan run`` and by the paper reproduction. Outputs for a run labelled ``LABEL``:

- ``LABEL.csv``: one row per planner step, columns of :func:`ltplan.simulation.log_units`
  (documented in the README, "Run log columns"), each header ``name [unit]``;
- ``LABEL_trajectory.png`` (x/y path with ego and obstacles to scale at a few instants) and
  ``LABEL_states.png`` (lateral position, yaw rate, speed and steering against s);
- ``LABEL_plans.npz``: the plan of every step and the road's polylines (:mod:`ltplan.planlog`),
  read by ``ltplan view``;
- ``LABEL_summary.json``: the run's key numbers (:func:`summarise`), among them ``outcome``
  (``completed``, ``collision``, ``stopped: no collision-free plan``, ``interrupted`` or
  ``numerical failure at step k``) and ``fallback_counts`` (steps per fallback kind).

An interrupted run (Ctrl-C, SIGTERM via the CLI) keeps its CSV rows so far and writes its summary,
skips the plots, and re-raises :class:`KeyboardInterrupt`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from .analysis.metrics import planned_paths
import dataclasses

from .constants import G
from .csvlog import CsvAppender
from .planlog import write_run_plans
from .planner import Planner
from .scenario import Scenario
from .simulation import SimLog, log_units, simulate
from .vehicle import VehicleParams


@dataclass
class RunOutput:
    log: SimLog
    csv_path: Path
    summary: dict
    figures: list[Path]


def run_label(scenario: Scenario, vehicle: VehicleParams) -> str:
    return f"{scenario.name}_{scenario.planner.model}_N{scenario.planner.horizon}_{vehicle.name}".replace("@", "_")


def build_planner(scenario: Scenario, **solver_changes) -> Planner:
    """The planner of ``scenario``: its vehicle, its planner settings and its solver options with
    ``solver_changes`` applied (e.g. ``codegen=True``, ``solver="fatrop"``).

    The one place in the pipeline layer (CLI, experiments) that constructs a :class:`Planner`.
    """
    return Planner(scenario.vehicle, scenario.planner, dataclasses.replace(scenario.solver, **solver_changes))


def compiled_library(planner: Planner):
    """The planner's compiled NLP (:class:`ltplan.codegen.CompiledLibrary`: ``cached``,
    ``compile_time_s``), or None without code generation."""
    return planner.backend.compiled


def run_to_dir(scenario: Scenario, out_dir: Path, label: str | None = None,
               progress: Callable[[int, int, dict], None] | None = None, plots: bool = True,
               planner: Planner | None = None, plant=None) -> RunOutput:
    """Simulate ``scenario`` and write its CSV (incrementally), plan side file, plots and summary
    into ``out_dir``.

    ``planner``: default :func:`build_planner` of the scenario; the run's vehicle is the
    planner's. ``plant``: what the planner drives (default: its own model, the paper's set-up;
    or :class:`ltplan.closedloop.EightDofPlant`), whose extra columns join the CSV.
    """
    planner = planner or build_planner(scenario)
    vehicle = planner.vehicle
    label = label or run_label(scenario, vehicle)
    out_dir.mkdir(parents=True, exist_ok=True)
    units = log_units(planner.model, len(scenario.obstacles), planner.traits)
    if plant is not None:
        units.update(plant.units)
    csv_path = out_dir / f"{label}.csv"
    with CsvAppender(csv_path, units) as appender:
        log = simulate(scenario, planner, plant, progress=progress, on_row=appender.append)
    write_run_plans(log, planner.model.state_names, scenario, vehicle, csv_path)
    summary = summarise(log, scenario, vehicle)
    if getattr(scenario.goal, "cr_scenario", None) is not None and log.n_steps and not log.interrupted:
        from .commonroad import write_outputs  # CommonRoad's solution, frame and checker verdicts

        summary["commonroad"] = write_outputs(log, scenario, out_dir, label, render=plots)
    (out_dir / f"{label}_summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    figures: list[Path] = []
    if plots and log.n_steps and not log.interrupted:
        from .plots.run import plot_states, plot_trajectory

        figures = [out_dir / f"{label}_trajectory.png", out_dir / f"{label}_states.png"]
        plans = planned_paths(log.plans, planner.model.ix("s"), planner.model.ix("y_e"))
        ts = scenario.planner.ts_s
        plot_trajectory(log, scenario.road, vehicle, figures[0], (scenario.y_right_edge_m, scenario.y_left_edge_m),
                        scenario.y_ref_m, [(o.length_m, o.width_m) for o in scenario.obstacles], plans=plans, ts_s=ts)
        plot_states(log, figures[1], [o.s0_m for o in scenario.obstacles if o.v_t_mps == 0], plans=plans, ts_s=ts)
    if log.interrupted:
        raise KeyboardInterrupt
    return RunOutput(log=log, csv_path=csv_path, summary=summary, figures=figures)


def _budget(log: SimLog) -> dict:
    """Whole-step wall times [ms] and the steps over the step's time budget."""
    if "step_time" not in log.rows[0]:
        return {}
    step = log.column("step_time") * 1e3
    return {"step_time_ms": {"median": float(np.median(step)), "p95": float(np.percentile(step, 95)),
                             "max": float(step.max())},
            "budget_overrun_steps": int(np.count_nonzero(log.column("budget_overrun")))}


#: The logged wheel loads (the planner model's, the 8-DOF plant's) and their summary prefix.
WHEEL_LOAD_COLUMNS = (("", "Fz_"), ("plant_", "plant_Fz_"))


def _wheel_loads(log: SimLog) -> dict:
    """Least wheel load [N] over the run and the steps with a wheel lifted (F_z <= 0): of the
    driven state (planner model: ``min_wheel_load_N``, ``wheel_lift_steps``; 8-DOF plant:
    ``plant_...``) and over each step's plan (``planned_...``), where the log has them."""
    out = {}
    row = log.rows[0]
    for prefix, column in WHEEL_LOAD_COLUMNS:
        names = [f"{column}{w}" for w in ("fl", "fr", "rl", "rr")]
        if all(n in row for n in names):
            least = np.min(np.column_stack([log.column(n) for n in names]), axis=1)
            out[f"{prefix}min_wheel_load_N"] = float(least.min())
            out[f"{prefix}wheel_lift_steps"] = int(np.count_nonzero(least <= 0.0))
    if "plan_min_Fz" in row:
        planned = log.column("plan_min_Fz")
        out["planned_min_wheel_load_N"] = float(planned.min())
        out["planned_wheel_lift_steps"] = int(np.count_nonzero(planned <= 0.0))
    return out


def summarise(log: SimLog, scenario: Scenario, vehicle: VehicleParams) -> dict:
    """Key numbers of a run (SI units; solve times in ms)."""
    if not log.n_steps:
        return {"steps": 0, "interrupted": log.interrupted, "outcome": log.outcome,
                "fallback_counts": log.fallback_counts}
    st = log.column("solve_time") * 1e3
    n_obs = len(scenario.obstacles)
    lo, hi = scenario.ego_bounds(vehicle.width_m)
    y_e = log.column("y_e")
    out = {
        "scenario": scenario.name, "planner": log.planner, "vehicle": vehicle.name, "horizon": log.horizon,
        "steps": log.n_steps, "outcome": log.outcome, "interrupted": log.interrupted,
        "non_converged_steps": log.n_failed, "fallback_steps": int(np.count_nonzero(log.column("fallback"))),
        "fallback_counts": log.fallback_counts,
        "collision": bool(log.collided),
        "min_ellipse_value": [float(log.column(f"ellipse_{j}").min()) for j in range(n_obs)],
        "min_clearance_m": [float(log.column(f"clearance_{j}").min()) for j in range(n_obs)],
        "within_road": bool(np.all((y_e >= lo - 1e-3) & (y_e <= hi + 1e-3))),
        "max_abs_y_e_m": float(np.abs(y_e).max()),
        "max_abs_lat_acc_g": float(np.abs(log.column("lat_acc")).max() / G),  # sum(F_y)/m
        "max_abs_v_r_g": float(np.abs(log.column("a_y")).max() / G),  # speed x yaw rate
        "max_abs_yaw_rate_radps": float(np.abs(log.column("yaw_rate")).max()),
        "final_s_m": float(log.column("s")[-1]), "final_speed_mps": float(log.column("speed")[-1]),
        "solve_time_ms": {"mean": float(st.mean()), "median": float(np.median(st)),
                          "p95": float(np.percentile(st, 95)), "max": float(st.max()), "first": float(st[0])},
        "iterations_mean": float(log.column("iterations").mean()),
        **_budget(log),
        **_wheel_loads(log),
        "wall_time_s": log.wall_time_s,
    }
    if "delta" in log.rows[0]:
        out["max_abs_steer_rad"] = float(np.abs(log.column("delta")).max())
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in out.items()}
