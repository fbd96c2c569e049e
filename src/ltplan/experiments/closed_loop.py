"""Experiment 5 (the paper's future work): each planner's trajectory driven by the 8-DOF vehicle.

Every planner (particle, kinematic, new) x both SUV variants (0.95 and 1.05 h_cg) x both
horizons (N = 25 with the 0.3 g limit, N = 13 without) runs the paper scenario in closed loop:
the planner replans every 0.1 s from the 8-DOF vehicle's measured state and the tracking NMPC
(0.05 s) drives the 8-DOF model along its reference. Per run: lateral tracking error (max, RMS),
yaw-rate error, peak lateral acceleration, peak lateral load-transfer ratio, minimum footprint
clearance to each obstacle, collision, controller saturation time. :func:`verdict` judges the
paper's claim from those numbers.
"""

from __future__ import annotations

import multiprocessing
import signal
import time
from pathlib import Path
from typing import Callable

from ..analysis.metrics import planned_paths
from ..closedloop import EightDofPlant
from ..config import CONSTRAINT_MODES
from ..constants import G
from ..runner import build_planner, compiled_library, run_to_dir
from ..scenario import Scenario
from .design import CG_FACTORS, CLOSED_LOOP_PLANNERS, EXPERIMENTS, FOLLOW_CRITERIA
from .results import ClosedLoopRun
from .verdicts import Check

__all__ = ["ClosedLoopRun", "closed_loop_plan", "closed_loop_scenario", "follow_checks", "not_followed",
           "run_closed_loop", "verdict"]


def closed_loop_plan(quick: bool = False) -> list[tuple[str, int, float | None, str, str, float]]:
    """The runs of experiment 5: (experiment, N, a_y limit [g], planner label, model, CG factor).

    Quick mode keeps the particle and the new planner at N = 13 with the loaded SUV.
    """
    plan = [(exp, horizon, ay, label, model, cg) for exp, horizon, ay in EXPERIMENTS
            for label, model in CLOSED_LOOP_PLANNERS for cg in CG_FACTORS]
    if quick:
        plan = [p for p in plan if p[1] == 13 and p[5] == 1.05 and p[3] in ("particle", "new")]
    return plan


def closed_loop_scenario(scenario: Scenario, constraints: str = "hard") -> Scenario:
    """The scenario experiment 5's planners run on: ``scenario`` (the paper's mode) with hard
    constraints, or with ``constraints="soft"``. Soft constraints need the road bound on the
    body's corners (the paper's bound on the centre is a hard variable bound; with it the NLP is
    infeasible once the 8-DOF vehicle has left the lane); everything else stays the paper's."""
    if constraints not in CONSTRAINT_MODES:
        raise ValueError(f"constraints must be one of {CONSTRAINT_MODES}, not {constraints!r}")
    if constraints == "hard":
        return scenario
    return scenario.with_planner(constraints="soft", road_bound="corners")


def run_closed_loop(scenario: Scenario, out_dir: Path, codegen: bool, progress: Callable[[str], None],
                    plan: list, runs: list, step_progress=None, index_offset: int = 0,
                    n_total: int | None = None, check: Callable[[], None] = lambda: None,
                    workers: int = 1) -> list[ClosedLoopRun]:
    """The closed-loop runs of ``plan`` (:func:`closed_loop_plan`), appended to ``runs`` in plan
    order as they finish (so an interrupted experiment keeps the finished runs); CSVs written as
    they go. ``workers`` > 1: the runs go to that many processes (their solve times are not
    used by any finding, so sharing the cores changes no result); ``step_progress`` is then not
    called (runs are reported as they finish)."""
    n_total = n_total or len(plan)
    workers = max(1, min(int(workers), len(plan)))
    if workers == 1:
        for index, entry in enumerate(plan, index_offset + 1):
            check()  # a noted Ctrl-C / SIGTERM ends the experiment here
            progress(_run_title(index, n_total, entry))
            run, elapsed = closed_loop_run(scenario, out_dir, codegen, entry, step_progress)
            runs.append(run)
            progress(_run_result(run, elapsed))
        return runs
    progress(f"      the {len(plan)} closed-loop runs on {workers} processes, reported as they finish")
    finished: dict[int, tuple[ClosedLoopRun, float]] = {}
    context = multiprocessing.get_context("spawn")  # a clean interpreter: no CasADi state forked
    pool = context.Pool(workers, initializer=_worker_ignores_interrupts)
    try:
        # longest first, so that the processes finish together: the reference planners' N = 13
        # runs (failed solves near the limit), then the longer horizon
        order = sorted(range(len(plan)), key=lambda i: (plan[i][1] != 13 or plan[i][4] == "double_track",
                                                        -plan[i][1], i))
        pending = {i: pool.apply_async(closed_loop_run, (scenario, out_dir, codegen, plan[i], None)) for i in order}
        while pending:
            check()
            for i in [i for i, job in pending.items() if job.ready()]:
                finished[i] = pending.pop(i).get()  # a run's error is raised here
                progress(_run_title(index_offset + 1 + i, n_total, plan[i]))
                progress(_run_result(*finished[i]))
            time.sleep(0.05)
        pool.close()
    finally:
        pool.terminate()  # an interrupt or error: stop the runs still going
        pool.join()
        runs.extend(finished[i][0] for i in sorted(finished))
    return runs


def closed_loop_run(scenario: Scenario, out_dir: Path, codegen: bool, entry: tuple,
                    step_progress=None) -> tuple[ClosedLoopRun, float]:
    """One run of :func:`closed_loop_plan` (``entry``); its CSV is written into ``out_dir``.
    Returns the run and its wall time [s]."""
    exp, horizon, ay, label, model, cg = entry
    sc = scenario.with_vehicle("suv", cg).with_planner(model=model, horizon=horizon,
                                                      a_y_max_mps2=None if ay is None else ay * G)
    vehicle = sc.vehicle
    t0 = time.perf_counter()
    planner = build_planner(sc, codegen=codegen)
    compiled_library(planner)
    plant = EightDofPlant(vehicle, planner.model, sc.road, codegen=codegen)
    csv_label = f"exp5_{model}_N{horizon}_{vehicle.name}_closed_loop".replace("@", "_")
    out = run_to_dir(sc, out_dir, csv_label, progress=step_progress, plots=False, planner=planner, plant=plant)
    metrics = plant.metrics()
    paths = planned_paths(out.log.plans, planner.model.ix("s"), planner.model.ix("y_e"))
    run = ClosedLoopRun(exp, label, model, cg, horizon, metrics, out.summary, out.csv_path.name, out.log, paths)
    return run, time.perf_counter() - t0


def _run_title(index: int, n_total: int, entry: tuple) -> str:
    _, horizon, _, label, _, cg = entry
    return (f"[{index}/{n_total}] exp5 closed loop: {label} planner, N = {horizon}, SUV {cg:g} h_cg, "
            "8-DOF vehicle + tracking NMPC")


def _run_result(run: ClosedLoopRun, elapsed: float) -> str:
    m = run.metrics
    return (f"      {run.summary['outcome']}; lateral error max {m['lateral_error_max_m']:.2f} m, "
            f"yaw-rate error max {m['yaw_rate_error_max_radps']:.2f} rad/s, peak {m['peak_lat_acc_g']:.2f} g, "
            f"LTR {m['peak_load_transfer_ratio']:.2f}, min clearance "
            f"{min(m['min_clearance_m']):.2f} m, collision {'YES' if m['collision'] else 'no'}, "
            f"tracker at a limit for {m['saturation_time_s']:.2f} s of simulated time; run took {elapsed:.0f} s")


def _worker_ignores_interrupts() -> None:
    """Ctrl-C reaches the whole process group: the parent alone decides (it ends the pool)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def follow_checks(metrics: dict, summary: dict) -> list[Check]:
    """The checks a closed-loop run must meet for its plan to count as followed."""
    return [Check("run completed", summary.get("outcome") == "completed", "is", True),
            Check("footprint collision", bool(metrics["collision"]), "is", False),
            Check("stayed on the road", bool(summary.get("within_road", True)), "is", True),
            Check("tracker at a limit for", metrics["saturation_time_s"], "<",
                  FOLLOW_CRITERIA["saturation_time_s"], "s"),
            Check("peak yaw-rate error", metrics["yaw_rate_error_max_radps"], "<",
                  FOLLOW_CRITERIA["yaw_rate_error_max_radps"], "rad/s")]


def not_followed(run: ClosedLoopRun) -> list[str]:
    """Why the 8-DOF vehicle did not follow the run's plan (empty: it did), one clause per missed check."""
    reasons = []
    for c in follow_checks(run.metrics, run.summary):
        if c.passed:
            continue
        if c.what == "run completed":
            reasons.append(run.summary.get("outcome", "incomplete"))
        elif c.what == "stayed on the road":
            reasons.append(f"left the road (|y_e| up to {run.summary.get('max_abs_y_e_m', float('nan')):.1f} m)")
        elif c.op == "is":
            reasons.append(c.what)
        else:
            reasons.append(f"{c.what} {c.measured_text()} (criterion {c.criterion_text()})")
    return reasons


def verdict(runs: list[ClosedLoopRun]) -> dict:
    """The paper's claim in closed loop: particle and kinematic planners hand the high-CG SUV
    trajectories it cannot follow near the limit (N = 13), the new planner's it can follow.

    Supported if at N = 13 every reference planner has more runs whose plan was not followed (of
    the two SUV variants) than the new planner; not checked without the new planner and at least
    one reference planner at N = 13.
    """
    per: dict = {}
    for run in runs:
        entry = per.setdefault(f"N={run.horizon}", {}).setdefault(
            run.planner_label, {"runs": 0, "followed": 0, "not_followed": 0, "reasons": []})
        entry["runs"] += 1
        why = not_followed(run)
        entry["not_followed"] += int(bool(why))
        entry["followed"] += int(not why)
        entry["reasons"] += [f"{run.cg_factor:g} h_cg: {', '.join(why)}"] if why else []
    supported = None
    near = per.get("N=13", {})
    if "new" in near and len(near) > 1:
        refs = [k for k in near if k != "new"]
        supported = all(near[k]["not_followed"] > near["new"]["not_followed"] for k in refs)
    statements = []
    for hz, table in per.items():
        parts = []
        for k, v in table.items():
            part = f"{k}: the vehicle followed {v['followed']} of {v['runs']} plans"
            if v["reasons"]:
                part += f" (not followed: {' | '.join(v['reasons'])})"
            parts.append(part)
        statements.append(f"{hz.replace('N=', 'N = ')}: " + "; ".join(parts) + ".")
    text = {True: "supported", False: "not supported", None: "not checked"}[supported]
    if supported is None:
        reason = "Not checked: the new planner and a reference planner at N = 13 are both needed."
    else:
        counts = ", ".join(f"{k} {v['not_followed']} of {v['runs']}" for k, v in near.items())
        reason = (f"At N = 13 the plans not followed were: {counts}; the claim needs every reference planner "
                  f"to have more than the new planner's {near['new']['not_followed']}, which "
                  + ("holds." if supported else "does not hold."))
    return {"verdict": text, "supported": supported, "per_horizon": per, "statements": statements, "reason": reason,
            "criteria": "a plan is not followed if the run did not complete (collision, or stopped with no "
                        "collision-free plan), or the vehicle left the road, or the tracking controller was at a "
                        f"limit for {FOLLOW_CRITERIA['saturation_time_s']:.2f} s or longer, or the yaw-rate error "
                        f"reached {FOLLOW_CRITERIA['yaw_rate_error_max_radps']:.2f} rad/s; the claim is supported if "
                        "at N = 13 each reference planner has more plans not followed than the new planner"}
