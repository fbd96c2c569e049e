"""The paper's five findings: measured from the runs, then judged against the chosen criteria.

Each finding has two halves: ``measure_findingK(res)`` reads the run logs of a
:class:`~ltplan.experiments.results.PaperResults` and returns plain numbers (``None`` if a run it
needs is missing), and ``judge_findingK(numbers)`` turns those numbers into
:class:`~ltplan.experiments.verdicts.Check` objects. The split lets the verdict logic be tested
on numbers just either side of every threshold, without running a planner. :func:`check_findings`
joins both halves into the entries of ``summary.json``.
"""

from __future__ import annotations

import math

import numpy as np

from ..analysis.metrics import (EQ7_SATURATION_CORNER, equivalent_steer, inside_wheels, load_transfer_ratio,
                                on_grid, slip_ratio)
from .design import CRITERIA, ELLIPSE_MIN, LATERAL_LIMIT_G, PAPER_TABLE1, PLANNER_RUNS, TIMING_REPEATS
from .verdicts import NOT_CHECKED, Check, SpreadCheck, judge

DEG = 180.0 / math.pi

CLAIMS = {
    1: ("N = 25: every planner avoids both obstacles, within 0.3 g, tyres in their linear region, "
        "small load transfer; the two SUV variants' references nearly coincide."),
    2: ("N = 13: the new planner's yaw rate (and steering) in the evasive manoeuvre differ strongly from "
        "the particle and kinematic planners'."),
    3: "N = 13: large lateral and roll load transfer; the inside tyres reach saturation.",
    4: ("N = 13: the loaded SUV (1.05 h_cg) transfers more load and needs more steering and yaw rate for the "
        "same path than the 0.95 h_cg SUV."),
    5: "The new planner costs little more computation than the reference planners at N = 13.",
}

#: The labels of the N = 13 runs timed repeatedly for finding 5.
TIMED_NEW = ("new 0.95 h_cg", "new 1.05 h_cg")
TIMED_REFERENCES = ("particle", "kinematic")


def manoeuvre_window(scenario) -> tuple[float, float]:
    """The evasive manoeuvre around the static car [m]: 50 m before it to 30 m after it."""
    s_static = min(o.s0_m for o in scenario.obstacles if o.v_t_mps == 0)
    return s_static - 50.0, s_static + 30.0


# -- finding 1 -----------------------------------------------------------------------------------

def measure_finding1(res) -> dict | None:
    runs = [r for r in res.runs if r.experiment == "exp2"]
    if len(runs) < len(PLANNER_RUNS):
        return None
    numbers: dict = {}
    for r in runs:
        sm = r.summary
        numbers[r.label] = dict(collision=bool(sm["collision"]), min_ellipse_value=min(sm["min_ellipse_value"]),
                                max_abs_lat_acc_g=sm["max_abs_lat_acc_g"])
        if r.model == "double_track":
            numbers[r.label].update(
                max_alpha_over_alpha0=max(float(v.max()) for v in slip_ratio(r.log).values()),
                max_load_transfer_ratio=float(load_transfer_ratio(r.log).max()))
    a, b = res.run("exp2", "new 0.95 h_cg"), res.run("exp2", "new 1.05 h_cg")
    grid = np.linspace(0, min(a.log.column("s")[-1], b.log.column("s")[-1]), 800)
    r_a, r_b = on_grid(a.log, "yaw_rate", grid), on_grid(b.log, "yaw_rate", grid)
    numbers["SUV variants"] = dict(
        max_y_difference_m=float(np.max(np.abs(on_grid(a.log, "y_e", grid) - on_grid(b.log, "y_e", grid)))),
        max_yaw_rate_difference_rel=float(np.max(np.abs(r_a - r_b)) / max(np.max(np.abs(r_a)), 1e-9)))
    return numbers


def judge_finding1(numbers: dict) -> list[Check]:
    checks = []
    for label, n in numbers.items():
        if label == "SUV variants":
            continue
        checks += [Check(f"{label} collided", n["collision"], "is", False),
                   Check(f"{label}: smallest collision-ellipse value", n["min_ellipse_value"], ">=", ELLIPSE_MIN,
                         digits=3),
                   Check(f"{label}: peak |a_y|", n["max_abs_lat_acc_g"], "<=", LATERAL_LIMIT_G, "g", 3)]
        if "max_alpha_over_alpha0" in n:
            checks += [Check(f"{label}: peak |alpha|/alpha0", n["max_alpha_over_alpha0"], "<=",
                             CRITERIA["linear_alpha_ratio"]),
                       Check(f"{label}: peak load-transfer ratio", n["max_load_transfer_ratio"], "<=",
                             CRITERIA["small_ltr"])]
    v = numbers["SUV variants"]
    checks += [Check("SUV variants: largest lateral-position difference", v["max_y_difference_m"], "<=",
                     CRITERIA["coincide_y_m"], "m"),
               Check("SUV variants: largest yaw-rate difference / peak yaw rate", v["max_yaw_rate_difference_rel"],
                     "<=", CRITERIA["coincide_yaw"])]
    return checks


# -- finding 2 -----------------------------------------------------------------------------------

def measure_finding2(res) -> dict | None:
    new = res.run("exp3", "new 0.95 h_cg")
    refs = [res.run("exp3", "particle"), res.run("exp3", "kinematic")]
    if new is None or None in refs:
        return None
    lo, hi = manoeuvre_window(res.scenario)
    grid = np.linspace(lo, hi, 400)
    r_new = on_grid(new.log, "yaw_rate", grid)
    d_new = on_grid(new.log, "delta", grid)
    numbers = {"window_m": [lo, hi], "peak_yaw_rate_new_radps": float(np.abs(r_new).max()),
               "peak_steer_new_rad": float(np.abs(d_new).max()),
               "peak_lat_acc_new_g": new.summary["max_abs_lat_acc_g"]}
    for ref in refs:
        r_ref = on_grid(ref.log, "yaw_rate", grid)
        d_ref = np.interp(grid, ref.log.column("s"), equivalent_steer(ref.log, ref.vehicle.wheelbase_m))
        numbers[ref.label] = dict(
            peak_yaw_rate_radps=float(np.abs(r_ref).max()),
            max_yaw_rate_difference_rel=float(np.abs(r_new - r_ref).max() / np.abs(r_new).max()),
            rms_yaw_rate_difference_rel=float(np.sqrt(np.mean((r_new - r_ref) ** 2)) / np.sqrt(np.mean(r_new**2))),
            peak_steer_rad=float(np.abs(d_ref).max()),
            max_steer_difference_rel=float(np.abs(d_new - d_ref).max() / np.abs(d_new).max()),
            peak_lat_acc_g=ref.summary["max_abs_lat_acc_g"])
    return numbers


def judge_finding2(numbers: dict) -> list[Check]:
    return [Check(f"largest yaw-rate difference new - {label}, relative to the new planner's peak",
                  numbers[label]["max_yaw_rate_difference_rel"], ">=", CRITERIA["strong_difference"])
            for label in ("particle", "kinematic")]


# -- finding 3 -----------------------------------------------------------------------------------

def measure_finding3(res) -> dict | None:
    runs = [res.run("exp3", "new 0.95 h_cg"), res.run("exp3", "new 1.05 h_cg")]
    if None in runs:
        return None
    numbers = {}
    for r in runs:
        ratios = np.column_stack(list(slip_ratio(r.log).values()))
        inside = inside_wheels(r.log)
        numbers[r.label] = dict(
            max_load_transfer_ratio=float(load_transfer_ratio(r.log).max()),
            max_roll_deg=float(np.degrees(np.abs(r.log.column("roll")).max())),
            max_inside_alpha_over_alpha0=float(np.max(np.where(inside, ratios, 0.0))),
            max_outside_alpha_over_alpha0=float(np.max(np.where(~inside, ratios, 0.0))),
            max_abs_lat_acc_g=r.summary["max_abs_lat_acc_g"])
    return numbers


def judge_finding3(numbers: dict) -> list[Check]:
    checks = []
    for label, n in numbers.items():
        checks += [Check(f"{label}: peak load-transfer ratio", n["max_load_transfer_ratio"], ">=",
                         CRITERIA["large_ltr"]),
                   Check(f"{label}: peak inside-tyre |alpha|/alpha0 (eq. 7 saturates at {EQ7_SATURATION_CORNER:g})",
                         n["max_inside_alpha_over_alpha0"], ">=", CRITERIA["saturation_ratio"])]
    return checks


# -- finding 4 -----------------------------------------------------------------------------------

def measure_finding4(res) -> dict | None:
    a, b = res.run("exp3", "new 0.95 h_cg"), res.run("exp3", "new 1.05 h_cg")
    if a is None or b is None:
        return None
    lo, hi = manoeuvre_window(res.scenario)
    grid = np.linspace(lo, hi, 400)

    def peaks(r):
        return dict(max_load_transfer_ratio=float(load_transfer_ratio(r.log).max()),
                    max_dFz_f_N=float(np.abs(r.log.column("dFz_f")).max()),
                    peak_steer_rad=float(np.abs(on_grid(r.log, "delta", grid)).max()),
                    peak_yaw_rate_radps=float(np.abs(on_grid(r.log, "yaw_rate", grid)).max()),
                    peak_y_e_m=float(on_grid(r.log, "y_e", grid).max()))

    return {"window_m": [lo, hi], "0.95 h_cg": peaks(a), "1.05 h_cg": peaks(b),
            "max_path_difference_m": float(np.abs(on_grid(a.log, "y_e", grid) - on_grid(b.log, "y_e", grid)).max())}


def judge_finding4(numbers: dict) -> list[Check]:
    a, b = numbers["0.95 h_cg"], numbers["1.05 h_cg"]
    return [Check("peak load-transfer ratio, 1.05 minus 0.95 h_cg",
                  b["max_load_transfer_ratio"] - a["max_load_transfer_ratio"], ">", 0.0, digits=3),
            Check("peak steering angle, 1.05 minus 0.95 h_cg",
                  (b["peak_steer_rad"] - a["peak_steer_rad"]) * DEG, ">", 0.0, "deg", 2),
            Check("peak yaw rate, 1.05 minus 0.95 h_cg",
                  (b["peak_yaw_rate_radps"] - a["peak_yaw_rate_radps"]) * DEG, ">", 0.0, "deg/s", 2)]


# -- finding 5 -----------------------------------------------------------------------------------

def measure_finding5(res) -> dict | None:
    """Per repeat, mean solve time of the new planner (mean of both SUV variants) over that of the
    slower reference planner, from :attr:`PaperResults.timing_repeats`."""
    rep = res.timing_repeats
    if not all(label in rep for label in TIMED_NEW + TIMED_REFERENCES):
        return None
    n = min(len(rep[label]) for label in TIMED_NEW + TIMED_REFERENCES)
    new = [float(np.mean([rep[label][k] for label in TIMED_NEW])) for k in range(n)]
    ref = [max(rep[label][k] for label in TIMED_REFERENCES) for k in range(n)]
    paper = PAPER_TABLE1[("double_track", 13)] / max(PAPER_TABLE1[("particle", 13)], PAPER_TABLE1[("kinematic", 13)])
    return {"repeats": n, "mean_solve_ms_new": new, "mean_solve_ms_slowest_reference": ref,
            "ratios": [a / b for a, b in zip(new, ref)], "paper_ratio": paper,
            "per_planner_ms": {label: list(v) for label, v in rep.items()}}


def judge_finding5(numbers: dict) -> list[SpreadCheck]:
    return [SpreadCheck("mean solve time of the new planner / the slower reference planner at N = 13",
                        tuple(numbers["ratios"]), "<=", CRITERIA["little_more_compute"], "x", 2,
                        min_samples=TIMING_REPEATS)]


# -- all -----------------------------------------------------------------------------------------

MEASURE = {1: measure_finding1, 2: measure_finding2, 3: measure_finding3, 4: measure_finding4, 5: measure_finding5}
JUDGE = {1: judge_finding1, 2: judge_finding2, 3: judge_finding3, 4: judge_finding4, 5: judge_finding5}


def finding(fid: int, numbers: dict | None) -> dict:
    """The ``summary.json`` entry of finding ``fid`` from its measured ``numbers`` (None: not checked)."""
    if numbers is None:
        return dict(id=fid, claim=CLAIMS[fid], verdict=NOT_CHECKED, reason="A run it needs is missing.",
                    checks=[], numbers={})
    checks = JUDGE[fid](numbers)
    verdict, reason = judge(checks)
    return dict(id=fid, claim=CLAIMS[fid], verdict=verdict, reason=reason, checks=[c.as_dict() for c in checks],
                numbers=numbers)


def check_findings(res) -> list[dict]:
    """The paper's five findings, each with its checks, the numbers behind them and a verdict
    (``reproduced``, ``not reproduced``, ``undecided`` or ``not checked``)."""
    return [finding(fid, MEASURE[fid](res)) for fid in sorted(MEASURE)]
