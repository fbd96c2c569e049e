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

from ..closedloop import EightDofPlant
from ..scenario import Scenario
from ..constants import G
from ..vehicle import load_vehicle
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


def closed_loop_plan(quick: bool = False) -> list[tuple[str, int, float | None, str, str, float]]:
    """The runs of experiment 5: (experiment, N, a_y limit [g], planner label, model, CG factor).

    Quick mode keeps the particle and the new planner at N = 13 with the loaded SUV.
    """
    plan = [(exp, horizon, ay, label, model, cg) for exp, horizon, ay in EXPERIMENTS
            for label, model in CLOSED_LOOP_PLANNERS for cg in CG_FACTORS]
    if quick:
        plan = [p for p in plan if p[1] == 13 and p[5] == 1.05 and p[3] in ("particle", "new")]
    return plan


def run_closed_loop(scenario: Scenario, out_dir: Path, codegen: bool, progress: Callable[[str], None],
                    plan: list, runs: list, step_progress=None, index_offset: int = 0,
                    n_total: int | None = None, check: Callable[[], None] = lambda: None) -> list[ClosedLoopRun]:
    """The closed-loop runs of ``plan`` (:func:`closed_loop_plan`), appended to ``runs`` as each
    finishes (so an interrupted experiment keeps the finished runs); CSVs written as they go."""
    from ..config import SolverOptions
    from ..planner import Planner
    from ..runner import run_to_dir

    n_total = n_total or len(plan)
    for index, (exp, horizon, ay, label, model, cg) in enumerate(plan, index_offset + 1):
        check()  # a noted Ctrl-C / SIGTERM ends the experiment here
        sc = scenario.with_vehicle("suv", cg).with_planner(model=model, horizon=horizon,
                                                          a_y_max_mps2=None if ay is None else ay * G)
        vehicle = sc.vehicle
        progress(f"[{index}/{n_total}] exp5 closed loop: {label} planner, N = {horizon}, SUV {cg:g} h_cg, "
                 "8-DOF vehicle + tracking NMPC")
        t0 = time.perf_counter()
        planner = Planner(vehicle, sc.planner, SolverOptions(codegen=codegen))
        plant = EightDofPlant(vehicle, planner.model, sc.road)
        check()
        csv_label = f"exp5_{model}_N{horizon}_{vehicle.name}_closed_loop".replace("@", "_")
        out = run_to_dir(sc, out_dir, csv_label, progress=step_progress, plots=False,
                         planner=planner, plant=plant)
        metrics = plant.metrics()
        runs.append(ClosedLoopRun(exp, label, model, cg, horizon, metrics, out.summary, out.csv_path.name, out.log))
        progress(f"      {out.summary['outcome']}; lateral error max {metrics['lateral_error_max_m']:.2f} m, "
                 f"yaw-rate error max {metrics['yaw_rate_error_max_radps']:.2f} rad/s, peak {metrics['peak_lat_acc_g']:.2f} g, "
                 f"LTR {metrics['peak_load_transfer_ratio']:.2f}, min clearance "
                 f"{min(metrics['min_clearance_m']):.2f} m, collision {'YES' if metrics['collision'] else 'no'}, "
                 f"tracker saturated {metrics['saturation_time_s']:.2f} s ({time.perf_counter() - t0:.0f} s)")
    return runs


#: A closed-loop run counts as "not followed" if (chosen criteria, stated in the report):
FOLLOW_CRITERIA = {
    "saturation_time_s": 0.2,        # the tracking controller at a limit for this long or longer
    "yaw_rate_error_max_radps": 0.1,  # or the yaw rate misses the reference by this much
}


def not_followed(run: ClosedLoopRun) -> list[str]:
    """Why the 8-DOF vehicle did not follow the run's plan (empty: it did)."""
    m, reasons = run.metrics, []
    if run.summary.get("outcome") != "completed":
        reasons.append(run.summary.get("outcome", "incomplete"))
    if m["collision"]:
        reasons.append("footprint collision")
    if not run.summary.get("within_road", True):
        reasons.append(f"left the road (|y_e| up to {run.summary['max_abs_y_e_m']:.1f} m)")
    if m["saturation_time_s"] >= FOLLOW_CRITERIA["saturation_time_s"]:
        reasons.append(f"tracker saturated {m['saturation_time_s']:.2f} s")
    if m["yaw_rate_error_max_radps"] >= FOLLOW_CRITERIA["yaw_rate_error_max_radps"]:
        reasons.append(f"yaw-rate error {m['yaw_rate_error_max_radps']:.2f} rad/s")
    return reasons


def verdict(runs: list[ClosedLoopRun]) -> dict:
    """The paper's claim in closed loop: particle and kinematic planners hand the high-CG SUV
    trajectories it cannot follow near the limit (N = 13), the new planner's it can follow.

    Supported if at N = 13 every reference planner has more not-followed runs (of the two SUV
    variants) than the new planner.
    """
    per = {}
    for run in runs:
        entry = per.setdefault(f"N={run.horizon}", {}).setdefault(run.planner_label, {"runs": 0, "not_followed": 0,
                                                                                     "reasons": []})
        entry["runs"] += 1
        why = not_followed(run)
        entry["not_followed"] += int(bool(why))
        entry["reasons"] += [f"{run.cg_factor:g} h_cg: {', '.join(why)}"] if why else []
    supported = None
    near = per.get("N=13", {})
    if "new" in near and len(near) > 1:
        refs = [k for k in near if k != "new"]
        supported = all(near[k]["not_followed"] > near["new"]["not_followed"] for k in refs)
    statements = [f"{hz}: " + "; ".join(f"{k}: {v['not_followed']}/{v['runs']} not followed"
                                       + (f" ({' | '.join(v['reasons'])})" if v["reasons"] else "")
                                       for k, v in table.items()) for hz, table in per.items()]
    text = {True: "supported", False: "not supported", None: "not checked"}[supported]
    return {"verdict": text, "supported": supported, "per_horizon": per, "statements": statements,
            "criteria": "a run is not followed if it did not complete (collision, or stopped with no collision-free "
                        f"plan), or the vehicle left the road, or the tracking controller was at a limit for >= {FOLLOW_CRITERIA['saturation_time_s']} s, "
                        f"or the yaw-rate error reached {FOLLOW_CRITERIA['yaw_rate_error_max_radps']} rad/s; the claim is "
                        "supported if at N = 13 each reference planner has more not-followed runs than the new planner"}
