"""The paper's experiments 1-5, run from one function (:func:`run_paper`).

:func:`run_paper` runs experiment 1 (sine steer, Fig. 4; :mod:`.validation`), experiments 2 and 3
(the paper scenario at N = 25 with ``|a_y| <= 0.3 g`` and at N = 13 without it; particle,
kinematic and the new planner with the SUV at 0.95 and 1.05 ``h_cg``), collects experiment 4
(solve times) from the runs of 2 and 3 plus repeated, interleaved timing passes of the N = 13
planners (:mod:`.timing`, for finding 5), and runs experiment 5 (closed loop; :mod:`.closed_loop`).
Every run's CSV is written as it goes; a Ctrl-C leaves the finished runs on disk. The design
(which runs, which criteria) is in :mod:`.design`, the findings in :mod:`.findings`.
"""

from __future__ import annotations

import dataclasses
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Callable

from ..constants import G
from ..interrupts import InterruptLatch
from ..runner import build_planner, compiled_library, run_to_dir
from ..scenario import load_scenario
from ..vehicle import load_vehicle
from .closed_loop import closed_loop_plan, closed_loop_scenario, run_closed_loop
from .design import CRITERIA, EXPERIMENTS, PAPER_TABLE1, PLANNER_RUNS, TIMING_REPEATS
from .findings import TIMED_NEW, TIMED_REFERENCES, check_findings
from .results import PaperResults, PlannerRun
from .timing import interleaved_timing, recording, time_paper_style, timing_table
from .validation import default_plan, run_validation

__all__ = ["CRITERIA", "EXPERIMENTS", "PAPER_TABLE1", "PLANNER_RUNS", "PaperResults", "PlannerRun",
           "PAPER_TIME_BUDGET_S", "check_findings", "paper_mode", "run_paper", "timing_table"]

Progress = Callable[[str], None]


#: Time budget of a planner step in the paper's runs [s]: IPOPT's former CPU-time limit, so that
#: every run converges at every step as before, also without generated code.
PAPER_TIME_BUDGET_S = 5.0


def paper_mode(scenario):
    """``scenario`` with the paper's planner: the load transfer from ``a_y = v_x r`` (F2) and no
    wheel-load rows (``formulation="paper"``), the paper's collision ellipse (F9), its lane bound
    on the centre (8j), hard constraints, the warm start alone (no passing restart), and a time
    budget of PAPER_TIME_BUDGET_S."""
    return scenario.with_planner(formulation="paper", collision="ellipse", road_bound="centre", constraints="hard",
                                 passing_restart=False).with_solver(time_budget_s=PAPER_TIME_BUDGET_S)


def run_paper(out_dir: Path, quick: bool = False, codegen: bool = True, progress: Progress = print,
              step_progress: Callable[[int, int, dict], None] | None = None,
              baseline_steps: int = 0, closed_loop: bool = True,
              timing_repeats: int = TIMING_REPEATS, workers: int = 1,
              closed_loop_constraints: str = "hard") -> PaperResults:
    """Run experiments 1-4 (and 5, the closed loop, unless ``closed_loop`` is false) into ``out_dir``.

    ``quick``: shorter runs (11 s scenario, one sine-steer amplitude) for tests. ``codegen``:
    compile the planners' NLPs to C (as a real-time planner would run). ``baseline_steps``: also
    time the paper-style baseline on that many of each run's solves, spread over the run. ``timing_repeats``: interleaved
    timing passes of the N = 13 planners behind finding 5 (0: none; the finding is then not checked).
    ``workers``: processes for experiment 5's closed-loop runs (no timing of them enters a
    finding); experiments 1-4 always run in this process, one at a time, so their solve times are
    measured without a neighbour. ``closed_loop_constraints``: ``hard`` (the paper's) or ``soft``
    for experiment 5's planners (:func:`.closed_loop.closed_loop_scenario`).
    """
    res = PaperResults(out_dir=out_dir, quick=quick, codegen=codegen)
    t_start = time.perf_counter()
    scenario = paper_mode(load_scenario("paper"))
    if quick:
        scenario = dataclasses.replace(scenario, duration_s=11.0)
    res.scenario = scenario
    cl_scenario = closed_loop_scenario(scenario, closed_loop_constraints)
    res.closed_loop_constraints = closed_loop_constraints
    cl_plan = closed_loop_plan(quick) if closed_loop else []
    n_runs = 1 + len(EXPERIMENTS) * len(PLANNER_RUNS) + (1 if timing_repeats else 0) + len(cl_plan)
    index = 0
    timed: dict[str, tuple] = {}
    # signals during CasADi calls outside a simulation (NLP builds, compiles) would be lost:
    # the latch notes them and the loop re-raises at the next run boundary
    latch = InterruptLatch(defer=True)
    try:
        latch.__enter__()
        if codegen:
            _compile_planners(scenario, cl_scenario, cl_plan, progress, res)
            latch.check()
        index += 1
        progress(f"[{index}/{n_runs}] experiment 1: sine steer, planner model vs 8-DOF model (Fig. 4)")
        _experiment1(res, quick, progress)
        for exp, horizon, ay_g in EXPERIMENTS:
            for label, model, cg in PLANNER_RUNS:
                latch.check()
                index += 1
                sc = scenario.with_vehicle("suv", cg).with_planner(model=model, horizon=horizon,
                                                                  a_y_max_mps2=None if ay_g is None else ay_g * G)
                vehicle = sc.vehicle
                progress(f"[{index}/{n_runs}] {exp}: {label} planner, N = {horizon}"
                         + (f", |a_y| <= {ay_g:g} g" if ay_g else ""))
                t0 = time.perf_counter()
                planner = build_planner(sc, codegen=codegen)
                latch.check()
                compiled = compiled_library(planner)
                if compiled is not None and not compiled.cached and not res.compile_time_s:  # not prebuilt
                    res.compile_time_s += compiled.compile_time_s
                    progress(f"      compiled the NLP to C in {compiled.compile_time_s:.1f} s (cached for next time)")
                elif time.perf_counter() - t0 > 2:
                    progress(f"      NLP built in {time.perf_counter() - t0:.1f} s")
                csv_label = f"{exp}_{model}_N{horizon}_{vehicle.name}".replace("@", "_")
                with recording(planner) as recorder:  # the solver calls, replayed by the timing below
                    out = run_to_dir(sc, out_dir, csv_label, progress=step_progress, plots=False,
                                     planner=planner)
                res.runs.append(PlannerRun(exp, label, model, cg, horizon, ay_g, vehicle, out.log,
                                           out.summary, out.csv_path.name))
                sm = out.summary
                progress(f"      {sm['steps']} steps, median solve {sm['solve_time_ms']['median']:.1f} ms, "
                         f"{sm['non_converged_steps']} non-converged, collision {'YES' if sm['collision'] else 'no'}")
                if exp == "exp3" and label in TIMED_NEW + TIMED_REFERENCES:
                    timed[label] = (recorder.backend, recorder.calls, sm["steps"])
                if baseline_steps and cg != 1.05:  # one run per planner and horizon
                    latch.check()
                    progress(f"      timing the paper-style baseline on {min(baseline_steps, len(recorder.calls))} "
                             f"of the run's {len(recorder.calls)} solves (the same problems and warm starts) ...")
                    base = time_paper_style(sc, recorder.calls, baseline_steps)
                    res.baseline[(model, horizon, cg)] = base
                    progress(f"      paper-style: median {base['median_ms']:.1f} ms, mean {base['mean_ms']:.1f} ms")
        if timing_repeats and len(timed) == len(TIMED_NEW + TIMED_REFERENCES):
            index += 1
            progress(f"[{index}/{n_runs}] finding 5: {timing_repeats} interleaved timing passes of the N = 13 "
                     f"planners ({', '.join(timed)})")
            t0 = time.perf_counter()
            res.timing_repeats = interleaved_timing(timed, timing_repeats, check=latch.check)
            progress(f"      done in {time.perf_counter() - t0:.0f} s")
        timed.clear()
        run_closed_loop(cl_scenario, out_dir, codegen, progress, cl_plan, res.closed_loop, step_progress,
                        index_offset=index, n_total=n_runs, check=latch.check, workers=workers)
        latch.check()
    except KeyboardInterrupt:
        res.interrupted = True
    finally:
        latch.__exit__(None, None, None)
    res.wall_time_s = time.perf_counter() - t_start
    return res


def _compile_planners(scenario, cl_scenario, cl_plan: list, progress: Progress, res: PaperResults) -> None:
    """Build every planner configuration of the experiments once (experiments 2 and 3 on
    ``scenario``, experiment 5 on ``cl_scenario``), their C compiles two at a time
    (:func:`ltplan.solvers.prebuild`); the runs then find them built. One compiled solver serves
    both CG variants of a configuration (vehicle numbers are NLP parameters)."""
    from ..problem import PlannerProblem
    from ..solvers import prebuild
    from ..tracking import built_tracker

    def config(model, horizon, ay_g, base=scenario):
        return base.with_planner(model=model, horizon=horizon,
                                     a_y_max_mps2=None if ay_g is None else ay_g * G).planner

    configs = [config(model, horizon, ay_g) for _, horizon, ay_g in EXPERIMENTS for _, model, _ in PLANNER_RUNS]
    configs += [config(model, horizon, ay_g, cl_scenario) for _, horizon, ay_g, _, model, _ in cl_plan]
    configs = sorted(set(configs), key=lambda c: (c.model != "double_track", -c.horizon))  # longest first
    options = dataclasses.replace(scenario.solver, codegen=True)
    t0 = time.perf_counter()
    progress(f"      building the {len(configs)} planner NLPs" + (" and the tracking NMPC" if cl_plan else "")
             + " (C compiles two at a time; cached after the first run)")
    with ThreadPoolExecutor(max_workers=1) as side:  # the tracker's compile beside the planners'
        tracker = side.submit(built_tracker, None, True) if cl_plan else None
        backends = prebuild([(PlannerProblem.for_config(c), options) for c in configs], workers=2)
        compiled = [b.compiled for b in backends if b.compiled is not None and not b.compiled.cached]
        if tracker is not None and not tracker.result().compiled.cached:
            compiled.append(tracker.result().compiled)
    if compiled:
        res.compile_time_s = time.perf_counter() - t0
        progress(f"      compiled {len(compiled)} of them in {res.compile_time_s:.0f} s")


def _experiment1(res: PaperResults, quick: bool, progress: Progress) -> None:
    """Experiment 1 on the SUV preset (:func:`ltplan.experiments.validation.run_validation`)."""
    runs = run_validation(load_vehicle("suv"), default_plan(quick=quick), res.out_dir, prefix="exp1_sine_steer_",
                          plots=False)
    for run in runs:
        if run.failed:
            progress(f"      {run.label}: FAILED: {run.error}")
            continue
        res.sine_steer.append(run.row())
        res.sine_steer_results.append(run.result)
        progress(f"      {run.label}: A = {run.amplitude_rad:.4f} rad, peak {run.peak_lat_acc_g_8dof:.2f} g, "
                 f"yaw-rate NRMSE {100 * run.nrmse_yaw_rate:.1f} % (goal <= {100 * run.goal_nrmse_yaw_rate:g} %: "
                 f"{'met' if run.goal_met else 'MISSED'})")
