"""Verdict logic of the paper's findings 1-5 and of experiment 5's claim, on numbers just either
side of every threshold (no planner runs: the judges take the measured numbers)."""

from __future__ import annotations

import copy

import pytest

from ltplan.experiments.closed_loop import verdict as closed_loop_verdict
from ltplan.experiments.design import CRITERIA, FOLLOW_CRITERIA
from ltplan.experiments.findings import (judge_finding1, judge_finding2, judge_finding3, judge_finding4,
                                         judge_finding5, finding)
from ltplan.experiments.results import ClosedLoopRun
from ltplan.experiments.verdicts import (NOT_CHECKED, NOT_REPRODUCED, REPRODUCED, UNDECIDED, Check, SpreadCheck,
                                         judge)


def verdict_of(checks):
    return judge(checks)[0]


# -- Check and SpreadCheck -----------------------------------------------------------------------

def test_check_decides_on_the_rounded_value_it_reports():
    at = Check("ratio", 2.004, "<=", 2.0, "x", 2)       # shown as 2.00x: meets <= 2.00x
    over = Check("ratio", 2.006, "<=", 2.0, "x", 2)     # shown as 2.01x: misses
    assert at.passed and not over.passed
    assert at.text() == "ratio 2.00x against <= 2.00x (margin 0.00x): met"
    assert over.text() == "ratio 2.01x against <= 2.00x (margin -0.01x): missed"
    assert Check("a_y", 0.29, "<=", 0.3, "g").text() == "a_y 0.29 g against <= 0.30 g (margin +0.01 g): met"


@pytest.mark.parametrize("op, value, limit, passed", [
    ("<", 0.194, 0.2, True), ("<", 0.196, 0.2, False), (">", 0.006, 0.0, True), (">", 0.004, 0.0, False),
    (">=", 0.246, 0.25, True), (">=", 0.244, 0.25, False), ("is", False, False, True), ("is", True, False, False),
])
def test_check_comparisons(op, value, limit, passed):
    assert Check("x", value, op, limit).passed is passed


def test_non_finite_measurement_misses():
    assert Check("x", float("nan"), "<=", 1.0).passed is False


def test_spread_check_met_missed_undecided():
    crit = CRITERIA["little_more_compute"]
    assert SpreadCheck("r", (1.80, 1.90, 1.95, 1.97, 2.30), "<=", crit, "x").passed is True  # middle half <= 1.97
    assert SpreadCheck("r", (1.7, 2.02, 2.05, 2.1, 2.2), "<=", crit, "x").passed is False    # middle half >= 2.02
    straddle = SpreadCheck("r", (1.9, 1.95, 2.0, 2.05, 2.1), "<=", crit, "x")
    assert straddle.passed is None
    assert "undecided" in straddle.text() and "median 2.00x" in straddle.text() and "1.95x to 2.05x" in straddle.text()
    few = SpreadCheck("r", (1.5, 1.5), "<=", crit, "x")
    assert few.passed is None and "2 of the 5 repeats" in few.text()


def test_judge_combines_checks():
    ok, bad = Check("a", 1.0, "<=", 2.0), Check("b", 3.0, "<=", 2.0)
    open_ = SpreadCheck("c", (1.9, 1.95, 2.0, 2.05, 2.1), "<=", 2.0)
    assert verdict_of([ok, ok]) == REPRODUCED
    assert verdict_of([ok, bad, open_]) == NOT_REPRODUCED
    assert verdict_of([ok, open_]) == UNDECIDED
    assert verdict_of([]) == NOT_CHECKED
    assert "b 3.00 against <= 2.00" in judge([ok, bad])[1]
    assert finding(3, None)["verdict"] == NOT_CHECKED


# -- finding 1 -----------------------------------------------------------------------------------

def finding1_numbers():
    runs = {label: dict(collision=False, min_ellipse_value=1.0, max_abs_lat_acc_g=0.29)
            for label in ("particle", "kinematic", "new 0.95 h_cg", "new 1.05 h_cg")}
    for label in ("new 0.95 h_cg", "new 1.05 h_cg"):
        runs[label].update(max_alpha_over_alpha0=0.6, max_load_transfer_ratio=0.3)
    runs["SUV variants"] = dict(max_y_difference_m=0.05, max_yaw_rate_difference_rel=0.05)
    return runs


@pytest.mark.parametrize("label, key, passing, failing", [
    ("particle", "max_abs_lat_acc_g", 0.3004, 0.3006),                       # <= 0.300 g
    ("kinematic", "min_ellipse_value", 0.9990, 0.9984),                      # >= 0.999
    ("new 0.95 h_cg", "max_alpha_over_alpha0", 0.854, 0.856),                # <= 0.85
    ("new 1.05 h_cg", "max_load_transfer_ratio", 0.354, 0.356),              # <= 0.35
    ("SUV variants", "max_y_difference_m", 0.104, 0.106),                    # <= 0.10 m
    ("SUV variants", "max_yaw_rate_difference_rel", 0.104, 0.106),           # <= 0.10
    ("particle", "collision", False, True),
])
def test_finding1_thresholds(label, key, passing, failing):
    numbers = finding1_numbers()
    numbers[label][key] = passing
    assert verdict_of(judge_finding1(numbers)) == REPRODUCED
    numbers[label][key] = failing
    verdict, reason = judge(judge_finding1(numbers))
    assert verdict == NOT_REPRODUCED and label in reason


# -- finding 2 -----------------------------------------------------------------------------------

@pytest.mark.parametrize("label", ["particle", "kinematic"])
def test_finding2_threshold(label):
    numbers = {lab: dict(max_yaw_rate_difference_rel=0.5) for lab in ("particle", "kinematic")}
    numbers[label]["max_yaw_rate_difference_rel"] = CRITERIA["strong_difference"] - 0.004   # shown 0.25
    assert verdict_of(judge_finding2(numbers)) == REPRODUCED
    numbers[label]["max_yaw_rate_difference_rel"] = CRITERIA["strong_difference"] - 0.006   # shown 0.24
    assert verdict_of(judge_finding2(numbers)) == NOT_REPRODUCED


# -- finding 3 -----------------------------------------------------------------------------------

@pytest.mark.parametrize("key, limit", [("max_load_transfer_ratio", CRITERIA["large_ltr"]),
                                        ("max_inside_alpha_over_alpha0", CRITERIA["saturation_ratio"])])
def test_finding3_thresholds(key, limit):
    numbers = {lab: dict(max_load_transfer_ratio=0.7, max_inside_alpha_over_alpha0=2.0)
               for lab in ("new 0.95 h_cg", "new 1.05 h_cg")}
    numbers["new 1.05 h_cg"][key] = limit - 0.004
    assert verdict_of(judge_finding3(numbers)) == REPRODUCED
    numbers["new 1.05 h_cg"][key] = limit - 0.006
    assert verdict_of(judge_finding3(numbers)) == NOT_REPRODUCED


# -- finding 4 -----------------------------------------------------------------------------------

def finding4_numbers(d_ltr=0.05, d_steer_rad=0.01, d_yaw_radps=0.01):
    a = dict(max_load_transfer_ratio=0.6, peak_steer_rad=0.05, peak_yaw_rate_radps=0.3)
    b = dict(max_load_transfer_ratio=0.6 + d_ltr, peak_steer_rad=0.05 + d_steer_rad,
             peak_yaw_rate_radps=0.3 + d_yaw_radps)
    return {"0.95 h_cg": a, "1.05 h_cg": b, "max_path_difference_m": 0.1}


DEG = 57.29577951308232


@pytest.mark.parametrize("key, passing, failing", [
    ("d_ltr", 0.0006, 0.0004),                       # > 0 at 3 decimals
    ("d_steer_rad", 0.006 / DEG, 0.004 / DEG),       # > 0 deg at 2 decimals
    ("d_yaw_radps", 0.006 / DEG, -0.01),             # > 0 deg/s at 2 decimals
])
def test_finding4_thresholds(key, passing, failing):
    assert verdict_of(judge_finding4(finding4_numbers(**{key: passing}))) == REPRODUCED
    assert verdict_of(judge_finding4(finding4_numbers(**{key: failing}))) == NOT_REPRODUCED


# -- finding 5 -----------------------------------------------------------------------------------

def test_finding5_thresholds():
    crit = CRITERIA["little_more_compute"]
    below = {"ratios": [crit - 0.3, crit - 0.2, crit - 0.004, crit - 0.1, crit + 0.5]}
    above = {"ratios": [crit + 0.006, crit + 0.1, crit + 0.2, crit - 0.5, crit + 0.3]}
    straddle = {"ratios": [crit - 0.1, crit - 0.05, crit, crit + 0.05, crit + 0.1]}
    assert verdict_of(judge_finding5(below)) == REPRODUCED
    assert verdict_of(judge_finding5(above)) == NOT_REPRODUCED
    verdict, reason = judge(judge_finding5(straddle))
    assert verdict == UNDECIDED and "2.00x" in reason and "<= 2.00x" in reason
    assert verdict_of(judge_finding5({"ratios": [1.0] * 4})) == UNDECIDED   # 4 < 5 repeats


# -- experiment 5 --------------------------------------------------------------------------------

def cl_run(label, cg, horizon=13, saturation=0.0, yaw_error=0.02, outcome="completed", collision=False,
           within_road=True):
    metrics = dict(saturation_time_s=saturation, yaw_rate_error_max_radps=yaw_error, collision=collision)
    summary = dict(outcome=outcome, within_road=within_road, max_abs_y_e_m=30.0)
    return ClosedLoopRun("exp3", label, label, cg, horizon, metrics, summary, "x.csv", None)


def runs_with(**bad):
    """Both SUV variants of particle, kinematic and new at N = 13; the reference planners' 1.05
    h_cg runs get ``bad`` (e.g. saturation=0.21)."""
    runs = [cl_run(lab, cg) for lab in ("particle", "kinematic", "new") for cg in (0.95, 1.05)]
    return [cl_run(r.planner_label, r.cg_factor, **bad) if r.planner_label != "new" and r.cg_factor == 1.05 else r
            for r in runs]


@pytest.mark.parametrize("key, passing, failing", [
    ("saturation", FOLLOW_CRITERIA["saturation_time_s"] - 0.006, FOLLOW_CRITERIA["saturation_time_s"] - 0.004),
    ("yaw_error", FOLLOW_CRITERIA["yaw_rate_error_max_radps"] - 0.006,
     FOLLOW_CRITERIA["yaw_rate_error_max_radps"] - 0.004),
    ("outcome", "completed", "collision"),
    ("collision", False, True),
    ("within_road", True, False),
])
def test_experiment5_thresholds(key, passing, failing):
    # reference planners' plans followed -> no more not-followed runs than the new planner: not supported
    assert closed_loop_verdict(runs_with(**{key: passing}))["verdict"] == "not supported"
    v = closed_loop_verdict(runs_with(**{key: failing}))
    assert v["verdict"] == "supported"
    assert v["per_horizon"]["N=13"]["particle"]["not_followed"] == 1
    assert "followed 1 of 2 plans" in v["statements"][0] and "not followed: 1.05 h_cg" in v["statements"][0]


def test_experiment5_not_checked_without_the_new_planner():
    runs = [r for r in runs_with(saturation=1.0) if r.planner_label != "new"]
    assert closed_loop_verdict(runs)["verdict"] == "not checked"


def test_experiment5_new_planner_failing_too_is_not_supported():
    runs = runs_with(saturation=1.0)
    runs = [cl_run("new", 1.05, saturation=1.0) if (r.planner_label, r.cg_factor) == ("new", 1.05) else r
            for r in runs]
    v = closed_loop_verdict(copy.deepcopy(runs))
    assert v["verdict"] == "not supported" and "does not hold" in v["reason"]
