"""The paper's experiments 1-4 (spec ``experiments.md``), run from one function.

:func:`run_paper` runs experiment 1 (sine steer, Fig. 4), experiments 2 and 3 (the paper
scenario at N = 25 with ``|a_y| <= 0.3 g`` and at N = 13 without it; particle, kinematic and the
new planner with the SUV at 0.95 and 1.05 ``h_cg``) and collects experiment 4 (solve times) from
the runs of 2 and 3. Every run's CSV is written as it goes; a Ctrl-C leaves the finished runs on
disk. :func:`check_findings` states for each of the paper's findings whether it reproduced,
with the numbers behind the verdict.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..interrupts import InterruptLatch
from ..scenario import Scenario, load_scenario
from ..simulation import SimLog
from ..constants import G
from ..vehicle import VehicleParams, load_vehicle

#: The runs of experiments 2 and 3: (label, planner model, CG-height factor).
PLANNER_RUNS = (
    ("particle", "particle", 1.0),
    ("kinematic", "kinematic", 1.0),
    ("new 0.95 h_cg", "double_track", 0.95),
    ("new 1.05 h_cg", "double_track", 1.05),
)

#: The two horizons: experiment 2 (linear region, with the 0.3 g limit) and 3 (nonlinear).
EXPERIMENTS = (
    ("exp2", 25, 0.3),
    ("exp3", 13, None),
)

#: The paper's Table 1 [s]: (planner, N) -> average computation time (i7-6700, MATLAB, no codegen).
PAPER_TABLE1 = {("particle", 13): 0.092, ("kinematic", 13): 0.11, ("double_track", 13): 0.11,
                ("particle", 25): 0.11, ("kinematic", 25): 0.13, ("double_track", 25): 0.16}

#: Thresholds used to judge the findings (chosen; stated in the report).
CRITERIA = {
    "linear_alpha_ratio": 0.85,      # finding 1: max |alpha|/alpha0 stays in eq. 7's linear branch
    "small_ltr": 0.35,               # finding 1: max lateral load-transfer ratio of an axle
    "coincide_y_m": 0.10,            # finding 1: max |y_e(0.95) - y_e(1.05)| over s [m]
    "coincide_yaw": 0.10,            # finding 1: max |r(0.95) - r(1.05)| / max |r|
    "strong_difference": 0.25,       # finding 2: max |r_new - r_ref| / max |r_new| in the manoeuvre
    "large_ltr": 0.5,                # finding 3: max lateral load-transfer ratio
    "saturation_ratio": 1.75,        # finding 3: inside tyre reaches |alpha| >= 1.75 alpha0
    "little_more_compute": 2.0,      # finding 5: mean solve time new / slowest reference at N = 13
}


@dataclass
class PlannerRun:
    """One run of experiment 2 or 3."""

    experiment: str
    label: str
    model: str
    cg_factor: float
    horizon: int
    a_y_max_g: float | None
    vehicle: VehicleParams
    log: SimLog
    summary: dict
    csv: str


@dataclass
class PaperResults:
    """Everything the report needs."""

    out_dir: Path
    quick: bool
    codegen: bool
    sine_steer: list[dict] = field(default_factory=list)        # experiment 1 rows
    sine_steer_results: list = field(default_factory=list)      # SineSteerResult objects
    runs: list[PlannerRun] = field(default_factory=list)        # experiments 2 and 3
    baseline: dict = field(default_factory=dict)                # paper-style solve times, if run
    closed_loop: list = field(default_factory=list)             # experiment 5 (ClosedLoopRun)
    scenario: Scenario | None = None
    wall_time_s: float = 0.0
    compile_time_s: float = 0.0
    interrupted: bool = False

    def run(self, experiment: str, label: str) -> PlannerRun | None:
        return next((r for r in self.runs if r.experiment == experiment and r.label == label), None)


Progress = Callable[[str], None]


def run_paper(out_dir: Path, quick: bool = False, codegen: bool = True, progress: Progress = print,
              step_progress: Callable[[int, int, dict], None] | None = None,
              baseline_steps: int = 0, closed_loop: bool = True) -> PaperResults:
    """Run experiments 1-4 (and 5, the closed loop, unless ``closed_loop`` is false) into ``out_dir``.

    ``quick``: shorter runs (11 s scenario, one sine-steer amplitude) for tests. ``codegen``:
    compile the planners' NLPs to C (as a real-time planner would run). ``baseline_steps``: also
    time the paper-style baseline (:mod:`ltplan.baseline`) on the first steps of each run.
    """
    from ..runner import run_to_dir

    res = PaperResults(out_dir=out_dir, quick=quick, codegen=codegen)
    t_start = time.perf_counter()
    scenario = load_scenario("paper")
    if quick:
        import dataclasses

        scenario = dataclasses.replace(scenario, duration_s=11.0)
    res.scenario = scenario
    from .closed_loop import closed_loop_plan, run_closed_loop

    cl_plan = closed_loop_plan(quick) if closed_loop else []
    n_runs = 1 + len(EXPERIMENTS) * len(PLANNER_RUNS) + len(cl_plan)
    index = 0
    # signals during CasADi calls outside a simulation (NLP builds, compiles) would be lost:
    # the latch notes them and the loop re-raises at the next run boundary
    latch = InterruptLatch(defer=True)
    try:
        latch.__enter__()
        index += 1
        progress(f"[{index}/{n_runs}] experiment 1: sine steer, planner model vs 8-DOF model (Fig. 4)")
        _experiment1(res, load_vehicle("suv"), quick, progress)
        for exp, horizon, ay_g in EXPERIMENTS:
            for label, model, cg in PLANNER_RUNS:
                latch.check()
                index += 1
                sc = scenario.with_vehicle("suv", cg).with_planner(model=model, horizon=horizon,
                                                                  a_y_max_mps2=None if ay_g is None else ay_g * G)
                vehicle = sc.vehicle
                progress(f"[{index}/{n_runs}] {exp}: {label} planner, N = {horizon}"
                         + (f", |a_y| <= {ay_g:g} g" if ay_g else ""))
                from ..config import SolverOptions
                from ..planner import Planner

                t0 = time.perf_counter()
                planner = Planner(vehicle, sc.planner, SolverOptions(codegen=codegen))
                latch.check()
                compiled = planner.backend.compiled
                if compiled is not None and not compiled.cached:
                    res.compile_time_s += compiled.compile_time_s
                    progress(f"      compiled the NLP to C in {compiled.compile_time_s:.1f} s (cached for next time)")
                elif time.perf_counter() - t0 > 2:
                    progress(f"      NLP built in {time.perf_counter() - t0:.1f} s")
                csv_label = f"{exp}_{model}_N{horizon}_{vehicle.name}".replace("@", "_")
                out = run_to_dir(sc, out_dir, csv_label, progress=step_progress, plots=False,
                                 planner=planner)
                res.runs.append(PlannerRun(exp, label, model, cg, horizon, ay_g, vehicle, out.log,
                                           out.summary, out.csv_path.name))
                sm = out.summary
                progress(f"      {sm['steps']} steps, median solve {sm['solve_time_ms']['median']:.1f} ms, "
                         f"{sm['non_converged_steps']} non-converged, collision {'YES' if sm['collision'] else 'no'}")
                if baseline_steps and cg != 1.05:  # one run per planner and horizon
                    latch.check()
                    progress(f"      timing the paper-style baseline on the first {baseline_steps} steps ...")
                    base = _time_baseline(vehicle, sc, out.log, baseline_steps)
                    res.baseline[(model, horizon, cg)] = base
                    progress(f"      paper-style: median {base['median_ms']:.1f} ms, mean {base['mean_ms']:.1f} ms")
        run_closed_loop(scenario, out_dir, codegen, progress, cl_plan, res.closed_loop, step_progress,
                        index_offset=index, n_total=n_runs, check=latch.check)
        latch.check()
    except KeyboardInterrupt:
        res.interrupted = True
    finally:
        latch.__exit__(None, None, None)
    res.wall_time_s = time.perf_counter() - t_start
    return res


def _experiment1(res: PaperResults, vehicle: VehicleParams, quick: bool, progress: Progress) -> None:
    from ..csvlog import write_csv
    from ..plots.validation import peak_lat_acc_g
    from .sine_steer import amplitude_for_peak, run_sine_steer, sine_steer_columns

    targets = (("small", 0.25, 0.05),) if quick else (("small", 0.25, 0.05), ("large", 0.7, 0.10))
    for label, target_g, goal in targets:
        a = amplitude_for_peak(vehicle, target_g)
        result = run_sine_steer(vehicle, a)
        cols, units = sine_steer_columns(result)
        csv = f"exp1_sine_steer_{label}.csv"
        write_csv(res.out_dir / csv, cols, units)
        g8, gp = peak_lat_acc_g(result)
        row = dict(label=label, target_g=target_g, amplitude_rad=a, peak_lat_acc_g_8dof=g8,
                   peak_lat_acc_g_planner=gp, nrmse_yaw_rate=result.nrmse["yaw_rate"],
                   nrmse_lat_acc=result.nrmse["lat_acc"], nrmse_v_y=result.nrmse["v_y"],
                   goal_nrmse_yaw_rate=goal, goal_met=result.nrmse["yaw_rate"] <= goal, csv=csv)
        res.sine_steer.append(row)
        res.sine_steer_results.append(result)
        progress(f"      {label}: A = {a:.4f} rad, peak {g8:.2f} g, yaw-rate NRMSE {100 * row['nrmse_yaw_rate']:.1f} % "
                 f"(goal <= {100 * goal:g} %: {'met' if row['goal_met'] else 'MISSED'})")


def _time_baseline(vehicle: VehicleParams, scenario: Scenario, log: SimLog, n_steps: int) -> dict:
    """Solve times of the paper-style formulation on the first ``n_steps`` of a run."""
    from .timing import time_paper_style

    return time_paper_style(scenario, n_steps)


# ------------------------------------------------------------------------------------------
# derived quantities
# ------------------------------------------------------------------------------------------

WHEELS = ("fl", "fr", "rl", "rr")


def load_transfer_ratio(log: SimLog) -> np.ndarray:
    """Per step, the larger axle lateral load-transfer ratio |Fz_r - Fz_l| / (Fz_r + Fz_l) [-]."""
    fz = {w: log.column(f"Fz_{w}") for w in WHEELS}
    front = np.abs(fz["fr"] - fz["fl"]) / (fz["fr"] + fz["fl"])
    rear = np.abs(fz["rr"] - fz["rl"]) / (fz["rr"] + fz["rl"])
    return np.maximum(front, rear)


def slip_ratio(log: SimLog) -> dict[str, np.ndarray]:
    """Per wheel, |alpha| / alpha0 per step [-] (eq. 7 corners at 0.85 and 1.75)."""
    return {w: np.abs(log.column(f"alpha_{w}")) / log.column(f"alpha0_{w}") for w in WHEELS}


def inside_wheels(log: SimLog) -> np.ndarray:
    """Per step, a boolean mask over ``WHEELS`` of the wheels on the inside of the turn."""
    left_turn = log.column("a_y") > 0
    return np.column_stack([left_turn, ~left_turn, left_turn, ~left_turn])


def equivalent_steer(log: SimLog, vehicle: VehicleParams) -> np.ndarray:
    """Road-wheel angle [rad]: the input of kinematic/new planners; for the particle planner the
    kinematically equivalent ``atan(L psidot / v)``."""
    if log.rows and "delta" in log.rows[0]:
        return log.column("delta")
    return np.arctan(vehicle.wheelbase_m * log.column("psidot") / np.maximum(log.column("speed"), 0.5))


def _on_grid(log: SimLog, name: str, s_grid: np.ndarray, values: np.ndarray | None = None) -> np.ndarray:
    return np.interp(s_grid, log.column("s"), log.column(name) if values is None else values)


# ------------------------------------------------------------------------------------------
# findings
# ------------------------------------------------------------------------------------------

def check_findings(res: PaperResults) -> list[dict]:
    """The paper's five findings, each with the numbers behind it and a verdict.

    Verdicts: ``reproduced``, ``not reproduced`` or ``not checked`` (a run is missing).
    """
    return [_finding1(res), _finding2(res), _finding3(res), _finding4(res), _finding5(res)]


def _verdict(ok: bool | None) -> str:
    return "not checked" if ok is None else ("reproduced" if ok else "not reproduced")


def _manoeuvre_window(res: PaperResults) -> tuple[float, float]:
    """The evasive manoeuvre around the static car [m]: 50 m before it to 30 m after it."""
    s_static = min(o.s0_m for o in res.scenario.obstacles if o.v_t_mps == 0)
    return s_static - 50.0, s_static + 30.0


def _finding1(res: PaperResults) -> dict:
    runs = [r for r in res.runs if r.experiment == "exp2"]
    text = ("N = 25: every planner avoids both obstacles, within 0.3 g, tyres in their linear region, "
            "small load transfer; the two SUV variants' references nearly coincide.")
    if len(runs) < len(PLANNER_RUNS):
        return dict(id=1, claim=text, verdict=_verdict(None), numbers={})
    numbers = {}
    ok = True
    for r in runs:
        sm = r.summary
        avoided = not sm["collision"] and min(sm["min_ellipse_value"]) >= 1 - 1e-3
        within = sm["max_abs_lat_acc_g"] <= 0.3 + 1e-3
        numbers[r.label] = dict(collision=sm["collision"], min_ellipse_value=min(sm["min_ellipse_value"]),
                                max_abs_lat_acc_g=sm["max_abs_lat_acc_g"], passed_both=sm["final_s_m"] > 390)
        ok &= avoided and within
        if r.model == "double_track":
            ratio = max(float(v.max()) for v in slip_ratio(r.log).values())
            ltr = float(load_transfer_ratio(r.log).max())
            numbers[r.label].update(max_alpha_over_alpha0=ratio, max_load_transfer_ratio=ltr)
            ok &= ratio <= CRITERIA["linear_alpha_ratio"] and ltr <= CRITERIA["small_ltr"]
    a, b = res.run("exp2", "new 0.95 h_cg"), res.run("exp2", "new 1.05 h_cg")
    grid = np.linspace(0, min(a.log.column("s")[-1], b.log.column("s")[-1]), 800)
    dy = float(np.max(np.abs(_on_grid(a.log, "y_e", grid) - _on_grid(b.log, "y_e", grid))))
    r_a, r_b = _on_grid(a.log, "yaw_rate", grid), _on_grid(b.log, "yaw_rate", grid)
    dr = float(np.max(np.abs(r_a - r_b)) / max(np.max(np.abs(r_a)), 1e-9))
    numbers["SUV variants"] = dict(max_y_difference_m=dy, max_yaw_rate_difference_rel=dr)
    ok &= dy <= CRITERIA["coincide_y_m"] and dr <= CRITERIA["coincide_yaw"]
    return dict(id=1, claim=text, verdict=_verdict(ok), numbers=numbers,
                criteria=f"no collision, min ellipse >= 1, max |a_y| <= 0.3 g; new planner max |alpha|/alpha0 <= "
                         f"{CRITERIA['linear_alpha_ratio']}, load-transfer ratio <= {CRITERIA['small_ltr']}; "
                         f"variants: max |dy| <= {CRITERIA['coincide_y_m']} m, max |dr|/max|r| <= "
                         f"{CRITERIA['coincide_yaw']}")


def _finding2(res: PaperResults) -> dict:
    text = ("N = 13: the new planner's yaw rate (and steering) in the evasive manoeuvre differ strongly from "
            "the particle and kinematic planners'.")
    new = res.run("exp3", "new 0.95 h_cg")
    refs = [res.run("exp3", "particle"), res.run("exp3", "kinematic")]
    if new is None or None in refs:
        return dict(id=2, claim=text, verdict=_verdict(None), numbers={})
    lo, hi = _manoeuvre_window(res)
    grid = np.linspace(lo, hi, 400)
    r_new = _on_grid(new.log, "yaw_rate", grid)
    d_new = _on_grid(new.log, "delta", grid)
    numbers = {"peak_yaw_rate_new_radps": float(np.abs(r_new).max()),
               "peak_steer_new_rad": float(np.abs(d_new).max())}
    ok = True
    for ref in refs:
        r_ref = _on_grid(ref.log, "yaw_rate", grid)
        d_ref = np.interp(grid, ref.log.column("s"), equivalent_steer(ref.log, ref.vehicle))
        diff = float(np.abs(r_new - r_ref).max() / np.abs(r_new).max())
        numbers[ref.label] = dict(peak_yaw_rate_radps=float(np.abs(r_ref).max()),
                                  max_yaw_rate_difference_rel=diff,
                                  rms_yaw_rate_difference_rel=float(np.sqrt(np.mean((r_new - r_ref) ** 2))
                                                                    / np.sqrt(np.mean(r_new**2))),
                                  peak_steer_rad=float(np.abs(d_ref).max()),
                                  max_steer_difference_rel=float(np.abs(d_new - d_ref).max() / np.abs(d_new).max()))
        ok &= diff >= CRITERIA["strong_difference"]
    return dict(id=2, claim=text, verdict=_verdict(ok), numbers=numbers,
                criteria=f"max |r_new - r_ref| / max |r_new| >= {CRITERIA['strong_difference']} for both reference "
                         f"planners over s in [{lo:.0f}, {hi:.0f}] m (new planner: SUV at 0.95 h_cg)")


def _finding3(res: PaperResults) -> dict:
    text = "N = 13: large lateral and roll load transfer; the inside tyres reach saturation."
    runs = [res.run("exp3", "new 0.95 h_cg"), res.run("exp3", "new 1.05 h_cg")]
    if None in runs:
        return dict(id=3, claim=text, verdict=_verdict(None), numbers={})
    numbers = {}
    ok = True
    for r in runs:
        ltr = float(load_transfer_ratio(r.log).max())
        ratios = np.column_stack([v for v in slip_ratio(r.log).values()])
        inside = inside_wheels(r.log)
        inside_max = float(np.max(np.where(inside, ratios, 0.0)))
        outside_max = float(np.max(np.where(~inside, ratios, 0.0)))
        numbers[r.label] = dict(max_load_transfer_ratio=ltr, max_roll_deg=float(np.degrees(np.abs(r.log.column("roll")).max())),
                                max_inside_alpha_over_alpha0=inside_max, max_outside_alpha_over_alpha0=outside_max,
                                max_abs_lat_acc_g=r.summary["max_abs_lat_acc_g"])
        ok &= ltr >= CRITERIA["large_ltr"] and inside_max >= CRITERIA["saturation_ratio"]
    return dict(id=3, claim=text, verdict=_verdict(ok), numbers=numbers,
                criteria=f"load-transfer ratio >= {CRITERIA['large_ltr']} and an inside tyre at |alpha| >= "
                         f"{CRITERIA['saturation_ratio']} alpha0 (eq. 7 saturation) for both SUV variants")


def _finding4(res: PaperResults) -> dict:
    text = ("N = 13: the loaded SUV (1.05 h_cg) transfers more load and needs more steering and yaw rate for the "
            "same path than the 0.95 h_cg SUV.")
    a, b = res.run("exp3", "new 0.95 h_cg"), res.run("exp3", "new 1.05 h_cg")
    if a is None or b is None:
        return dict(id=4, claim=text, verdict=_verdict(None), numbers={})
    lo, hi = _manoeuvre_window(res)
    grid = np.linspace(lo, hi, 400)

    def peaks(r):
        return dict(max_load_transfer_ratio=float(load_transfer_ratio(r.log).max()),
                    max_dFz_f_N=float(np.abs(r.log.column("dFz_f")).max()),
                    peak_steer_rad=float(np.abs(_on_grid(r.log, "delta", grid)).max()),
                    peak_yaw_rate_radps=float(np.abs(_on_grid(r.log, "yaw_rate", grid)).max()),
                    peak_y_e_m=float(_on_grid(r.log, "y_e", grid).max()))

    pa, pb = peaks(a), peaks(b)
    more_lt = pb["max_load_transfer_ratio"] > pa["max_load_transfer_ratio"]
    more_steer = pb["peak_steer_rad"] > pa["peak_steer_rad"]
    more_yaw = pb["peak_yaw_rate_radps"] > pa["peak_yaw_rate_radps"]
    ok = more_lt and more_steer and more_yaw
    dy = float(np.abs(_on_grid(a.log, "y_e", grid) - _on_grid(b.log, "y_e", grid)).max())
    return dict(id=4, claim=text, verdict=_verdict(ok),
                numbers={"0.95 h_cg": pa, "1.05 h_cg": pb, "max_path_difference_m": dy,
                         "more_load_transfer": more_lt, "more_steering": more_steer, "more_yaw_rate": more_yaw},
                criteria=f"1.05 h_cg has the larger load-transfer ratio, peak steering and peak yaw rate over s in "
                         f"[{lo:.0f}, {hi:.0f}] m")


def _finding5(res: PaperResults) -> dict:
    text = "The new planner costs little more computation than the reference planners at N = 13."
    new = [r for r in res.runs if r.experiment == "exp3" and r.model == "double_track"]
    refs = [r for r in res.runs if r.experiment == "exp3" and r.model != "double_track"]
    if not new or len(refs) < 2:
        return dict(id=5, claim=text, verdict=_verdict(None), numbers={})
    mean_new = float(np.mean([r.summary["solve_time_ms"]["mean"] for r in new]))
    mean_ref = max(r.summary["solve_time_ms"]["mean"] for r in refs)
    ratio = mean_new / mean_ref
    paper_ratio = PAPER_TABLE1[("double_track", 13)] / max(PAPER_TABLE1[("particle", 13)], PAPER_TABLE1[("kinematic", 13)])
    return dict(id=5, claim=text, verdict=_verdict(ratio <= CRITERIA["little_more_compute"]),
                numbers={"mean_solve_ms_new": mean_new, "mean_solve_ms_slowest_reference": mean_ref,
                         "ratio": ratio, "paper_ratio": paper_ratio},
                criteria=f"mean solve time of the new planner <= {CRITERIA['little_more_compute']} x that of the "
                         f"slower reference planner at N = 13 (paper: {paper_ratio:.2f} x)")


def timing_table(res: PaperResults) -> list[dict]:
    """Experiment 4: per planner and horizon, ltplan's solve times beside the paper's Table 1."""
    rows = []
    for exp, horizon, _ in EXPERIMENTS:
        for model in ("particle", "kinematic", "double_track"):
            runs = [r for r in res.runs if r.experiment == exp and r.model == model]
            if not runs:
                continue
            times = np.concatenate([r.log.column("solve_time") for r in runs]) * 1e3
            row = dict(planner=model, horizon=horizon, runs=len(runs), steps=int(times.size),
                       mean_ms=float(times.mean()), median_ms=float(np.median(times)),
                       p95_ms=float(np.percentile(times, 95)), max_ms=float(times.max()),
                       paper_mean_ms=1e3 * PAPER_TABLE1[(model, horizon)],
                       converged_pct=100.0 * float(np.mean([r.summary["non_converged_steps"] == 0 for r in runs])))
            row["speedup_vs_paper"] = row["paper_mean_ms"] / row["mean_ms"]
            base = [v for (m, n, _), v in res.baseline.items() if m == model and n == horizon]
            if base:
                row["paper_style_mean_ms"] = float(np.mean([b["mean_ms"] for b in base]))
                row["paper_style_median_ms"] = float(np.mean([b["median_ms"] for b in base]))
                row["paper_style_ratio"] = row["paper_style_mean_ms"] / row["mean_ms"]
            rows.append(row)
    return rows

