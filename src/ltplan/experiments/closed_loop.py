"""Experiment 5 (the paper's future work): each planner's trajectory driven by the 8-DOF vehicle.

Every planner (particle, kinematic, new) x both SUV variants (0.95 and 1.05 h_cg) x both
horizons (N = 25 with the 0.3 g limit, N = 13 without) runs the paper scenario in closed loop:
the planner replans every 0.1 s from the 8-DOF vehicle's measured state and the tracking NMPC
(0.05 s) drives the 8-DOF model along its reference. Per run: lateral tracking error (max, RMS),
yaw-rate error, peak lateral acceleration, peak lateral load-transfer ratio, minimum footprint
clearance to each obstacle, collision, controller saturation time.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from ..closedloop import EightDofPlant
from ..scenario import Scenario
from ..vehicle import G, load_vehicle
from .paper import EXPERIMENTS

CLOSED_LOOP_PLANNERS = (("particle", "particle"), ("kinematic", "kinematic"), ("new", "double_track"))
CG_FACTORS = (0.95, 1.05)


@dataclass
class ClosedLoopRun:
    experiment: str
    planner_label: str
    model: str
    cg_factor: float
    horizon: int
    metrics: dict
    summary: dict
    csv: str
    log: object


def run_closed_loop(scenario: Scenario, out_dir: Path, codegen: bool, progress: Callable[[str], None],
                    step_progress=None, index_offset: int = 0, n_total: int | None = None) -> list[ClosedLoopRun]:
    """All closed-loop runs of experiment 5; CSVs written as they go."""
    from ..planner import Planner
    from ..runner import run_to_dir

    runs = []
    n_total = n_total or len(EXPERIMENTS) * len(CLOSED_LOOP_PLANNERS) * len(CG_FACTORS)
    index = index_offset
    for exp, horizon, ay in EXPERIMENTS:
        for label, model in CLOSED_LOOP_PLANNERS:
            for cg in CG_FACTORS:
                index += 1
                vehicle = load_vehicle("suv", cg)
                sc = scenario.with_planner(model=model, horizon=horizon, a_y_max_mps2=None if ay is None else ay * G)
                progress(f"[{index}/{n_total}] exp5 closed loop: {label} planner, N = {horizon}, SUV {cg:g} h_cg")
                t0 = time.perf_counter()
                planner = Planner(vehicle, sc.planner, codegen=codegen)
                plant = EightDofPlant(vehicle, planner.model, sc.road)
                csv_label = f"exp5_{model}_N{horizon}_{vehicle.name}".replace("@", "_")
                out = run_to_dir(sc, vehicle, out_dir, csv_label, progress=step_progress, plots=False,
                                 planner=planner, plant=plant)
                metrics = plant.metrics()
                runs.append(ClosedLoopRun(f"exp5_N{horizon}", label, model, cg, horizon, metrics, out.summary,
                                          out.csv_path.name, out.log))
                progress(f"      lateral error max {metrics['lateral_error_max_m']:.2f} m, peak {metrics['peak_lat_acc_g']:.2f} g, "
                         f"LTR {metrics['peak_load_transfer_ratio']:.2f}, min clearance "
                         f"{min(metrics['min_clearance_m']):.2f} m, collision {'YES' if metrics['collision'] else 'no'}, "
                         f"saturated {metrics['saturation_time_s']:.2f} s ({time.perf_counter() - t0:.0f} s)")
    return runs


def verdict(runs: list[ClosedLoopRun]) -> dict:
    """The paper's claim, checked in closed loop: do the particle and kinematic planners hand the
    high-CG vehicle trajectories it cannot follow near the limit, where the new planner's are
    followed?

    Compared per horizon: the worst lateral tracking error, collisions, saturation time and
    minimum clearance of each planner (over both SUV variants).
    """
    table = {}
    for run in runs:
        key = f"N={run.horizon}"
        entry = table.setdefault(key, {}).setdefault(run.planner_label, {
            "lateral_error_max_m": 0.0, "yaw_rate_error_max_radps": 0.0, "collisions": 0,
            "saturation_time_s": 0.0, "min_clearance_m": np.inf, "peak_lat_acc_g": 0.0})
        m = run.metrics
        entry["lateral_error_max_m"] = max(entry["lateral_error_max_m"], m["lateral_error_max_m"])
        entry["yaw_rate_error_max_radps"] = max(entry["yaw_rate_error_max_radps"], m["yaw_rate_error_max_radps"])
        entry["collisions"] += int(m["collision"])
        entry["saturation_time_s"] = max(entry["saturation_time_s"], m["saturation_time_s"])
        entry["min_clearance_m"] = min(entry["min_clearance_m"], min(m["min_clearance_m"]))
        entry["peak_lat_acc_g"] = max(entry["peak_lat_acc_g"], m["peak_lat_acc_g"])
    statements = []
    supported = None
    near_limit = table.get("N=13")
    if near_limit and "new" in near_limit:
        new = near_limit["new"]
        refs = {k: v for k, v in near_limit.items() if k != "new"}
        worse = [k for k, v in refs.items()
                 if v["collisions"] > new["collisions"] or v["lateral_error_max_m"] > 1.5 * new["lateral_error_max_m"]
                 or v["min_clearance_m"] < new["min_clearance_m"] - 0.2]
        supported = len(worse) == len(refs)
        statements.append(
            f"N = 13: new planner worst lateral error {new['lateral_error_max_m']:.2f} m, min clearance "
            f"{new['min_clearance_m']:.2f} m, {new['collisions']} collision(s); "
            + "; ".join(f"{k}: {v['lateral_error_max_m']:.2f} m, {v['min_clearance_m']:.2f} m, {v['collisions']} collision(s)"
                        for k, v in refs.items()))
    linear = table.get("N=25")
    if linear:
        statements.append("N = 25 (0.3 g): " + "; ".join(
            f"{k}: lateral error {v['lateral_error_max_m']:.2f} m, {v['collisions']} collision(s)" for k, v in linear.items()))
    text = ("supported: at N = 13 the reference planners' trajectories are followed worse by the 8-DOF SUV than "
            "the new planner's (more collisions, a lateral error over 1.5x, or 0.2 m less clearance)"
            if supported else
            "not supported: at N = 13 the 8-DOF SUV follows the reference planners' trajectories about as well as "
            "the new planner's (criterion: more collisions, over 1.5x the lateral error, or 0.2 m less clearance)"
            if supported is not None else "not checked")
    return {"verdict": text, "supported": supported, "per_horizon": table, "statements": statements}
