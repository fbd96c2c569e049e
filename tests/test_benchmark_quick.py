"""Quick check of the planner benchmark's machinery (benchmarks/bench_planners.py).

A 1.5 s run of the particle planner at N = 13 through the paper-style Opti baseline, ltplan's
solver without code generation and the real-time iteration (its C linearisation and IPOPT solver
come from the cache, or are compiled once, ~10 s): the JSON has its fields, the fast variant
computes the same solution as the baseline, and the RTI's quality-loss fields are filled (on this
straight start the RTI iterate is the optimum). No timing assertions.
"""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_planners.py"


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("bench_planners", BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def result(bench, tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "planners.json"
    rc = bench.main(["--planners", "particle", "--horizons", "13", "--duration", "1.5",
                     "--variants", "paper-style", "ltplan-nocodegen", "ltplan-rti", "--out", str(out), "--quiet"])
    assert rc == 0
    return json.loads(out.read_text(encoding="utf-8"))


def test_json_describes_machine_and_versions(result):
    for key in ("platform", "cpu_model", "logical_cores", "usable_cores", "load_average_start"):
        assert key in result["machine"]
    for key in ("python", "casadi", "numpy"):
        assert result["versions"][key]
    assert result["settings"]["duration_s"] == 1.5
    assert result["paper_table1_mean_s"]["particle_N13"] == pytest.approx(0.092)
    assert "report" in result and "paper-style" in result["report"]


def test_json_has_the_numbers_of_every_variant(result):
    assert len(result["runs"]) == 1
    run = result["runs"][0]
    assert (run["model"], run["horizon"], run["a_y_max_mps2"]) == ("particle", 13, None)
    assert set(run["variants"]) == {"paper-style", "ltplan-nocodegen", "ltplan-rti"}
    for name, res in run["variants"].items():
        assert res["steps"] == 15
        assert (res["compiled"] is not None) == (name == "ltplan-rti")
        for key in ("first", "mean", "median", "p95", "max", "mean_all"):
            assert math.isfinite(res["solve_time_ms"][key]) and res["solve_time_ms"][key] > 0
        assert 0.0 <= res["converged_share"] <= 1.0
        assert res["iterations_mean"] >= 0
        per = res["per_step"]
        assert len(per["solve_time_s"]) == len(per["iterations"]) == len(per["cost"]) == 15
        assert np.shape(per["first_input"]) == (15, 3)
        assert len(per["s"]) == len(per["min_ellipse"]) == len(per["min_clearance_m"]) == 15
        assert res["collided"] is False and res["min_clearance_m"] > 0
        if name != "ltplan-rti":
            assert "nlp_functions_ms_per_step" in res["timing"]
    # no ltplan (codegen) variant: no ratios against it, its targets are not evaluated
    assert run["ratios"] == {}
    assert all(t["met"] is None for t in result["targets"])


def test_fast_variant_gives_the_paper_style_solution(result):
    check = result["runs"][0]["same_solution"]["ltplan-nocodegen"]
    assert check["against"] == "paper-style"
    assert check["steps_compared"] == 15
    assert check["passed"], check
    assert result["same_solution_passed"]
    tol = result["same_solution_tolerances"]
    # the costs here are ~1e-5 (straight start), so the absolute tolerance is the one that applies
    assert check["max_cost_tol_ratio"] <= 1.0
    assert check["max_cost_rel_diff"] is not None
    assert check["first_failure"] is None
    assert max(check["max_first_input_dev_over_scale"]) <= tol["first_input_over_scale"]


def test_rti_variant_and_its_quality_loss(result):
    run = result["runs"][0]
    rti = run["variants"]["ltplan-rti"]
    # HPIPM on the stage-wise QP; the shadow solves' IPOPT solver is compiled too
    assert rti["graph"] == "rti-gauss-newton-hpipm" and rti["compiled_ipopt"] is not None
    info = rti["rti"]
    assert info["cold_steps"] >= 1 and info["cold_steps_at"][0] == 0  # the cold first step (by the SQP)
    assert info["ipopt_steps"] == 0 and rti["per_step"]["status"][0] == "rti cold start: sqp converged"
    assert info["rti_steps"] + info["cold_steps"] == 15
    # one compiled C call per RTI step (linearisation and QP fused), and the Python rest
    assert 0 < info["fused_call_ms_median"] < info["rti_step_ms_median"] and info["glue_ms_median"] > 0
    share = rti["solver_share"]
    assert set(share["parts_ms_median"]) >= {"linearisation+qp"} and share["solver_ms_median"] > 0
    assert share["python_rest_ms_median"] > 0
    assert rti["per_step"]["iterations"][1:] == [1] * 14 and rti["per_step"]["status"][1] == "rti"
    assert rti["converged_share"] == pytest.approx(1 - info["qp_failures"] / 15)
    # no same-solution check for the RTI, a quality-loss measurement instead
    assert "ltplan-rti" not in run["same_solution"]
    q = run["rti_quality"]["ltplan-rti"]
    assert q["shadow"] == "separate" and q["identical_closed_loop"] is True
    assert q["steps_compared"] == info["rti_steps"] - info["qp_failures"] and q["shadow_failures"] == 0
    for key in ("cost_rel_excess", "cost_abs_excess", "violation_max", "first_input_diff_over_scale"):
        assert set(q[key]) == {"median", "p95", "max", "min", "n"} and q[key]["n"] == q["steps_compared"]
    assert set(q["violation_max_by_kind"]) == {"dynamics", "ineq", "ellipse", "bounds"}
    assert len(q["first_input_diff_over_scale_max_per_input"]) == 3
    assert "shadow" in q["method"]
    # on the straight start the one SQP step from the shifted optimum is the optimum again
    assert abs(q["cost_rel_excess"]["max"]) < 1e-6 and abs(q["cost_rel_excess"]["min"]) < 1e-6
    assert q["violation_max"]["max"] < 1e-6 and q["first_input_diff_over_scale"]["max"] < 1e-6
    cl = q["closed_loop"]
    assert cl["against"] == "ltplan-nocodegen"  # the converged variant that was run
    assert cl["max_abs_dy_e_over_s_m"] < 1e-6 and cl["collided"] == {"ltplan-rti": False, "ltplan-nocodegen": False}
    assert set(cl["min_clearance_m"]) == {"ltplan-rti", "ltplan-nocodegen"}
    assert set(q["closed_loop_others"]) == {"paper-style"}
    assert q["worst_violation"]["step"] >= 1 and set(q["worst_violation"]["worst_g_row"]) == {"stage", "row", "kind"}
    assert "ltplan-rti vs converged IPOPT" in result["report"]
    assert any(t["variant"] == "ltplan-rti" and t["met"] is None for t in result["targets"])


def test_json_has_one_flat_record_per_variant(result):
    records = result["records"]
    assert {r["variant"] for r in records} == {"paper-style", "ltplan-nocodegen", "ltplan-rti"}
    for r in records:
        assert (r["planner"], r["N"]) == ("particle", 13)
        for key in ("median_ms", "p95_ms", "max_ms"):
            assert r[key] > 0
        assert 0.0 <= r["converged_share"] <= 1.0
    by = {r["variant"]: r for r in records}
    assert by["ltplan-rti"]["same_solution"] is None and by["ltplan-rti"]["qp_failures"] == 0
    assert by["ltplan-nocodegen"]["same_solution"] is True
    assert by["ltplan-nocodegen"]["same_solution_against"] == "paper-style"
    # solver-internal time and the Python-side rest, per variant
    assert by["ltplan-rti"]["solver_ms_median"] > 0 and by["ltplan-rti"]["python_rest_ms_median"] is not None


def test_rti_probe_measures_constraint_violation(bench):
    """The probe's violation of a deliberately broken iterate: a shooting defect and a bound (the
    module run's problem, so that its compiled libraries serve both)."""
    from ltplan.simulation import initial_planner_state
    from ltplan.vehicle import load_vehicle

    veh = load_vehicle("suv")
    sc = bench.paper_scenario("particle", 13, 1.0)
    planner = bench.make_planner("ltplan-rti", veh, sc.planner)
    probe = planner.backend
    x = initial_planner_state(planner.model, sc)
    bounds = sc.ego_bounds(veh.width_m)
    planner.step(x, np.zeros(3), [o.at(0.0) for o in sc.obstacles], sc.road, sc.y_ref_m, sc.v_ref_mps, bounds)
    t = planner.problem
    ix = t.model.ix
    s_ego = x[ix("s")]
    w = t.pack(planner._prev.states - np.eye(1, t.nx, ix("s")) * s_ego, planner._prev.inputs)
    p = t.parameters(planner.vehicle_p, np.where(np.arange(t.nx) == ix("s"), 0.0, x), np.zeros(3),
                     np.asarray(sc.road.kappa(planner._prev.states[:, ix("s")]), dtype=float),
                     sc.y_ref_m, sc.v_ref_mps, planner.obstacle_parameters([o.at(0.0) for o in sc.obstacles], s_ego))
    x_bounds = t.variable_bounds(veh, bounds)
    _, g = probe._fg(w, p)
    ok = probe.violation(w, np.asarray(g).ravel(), x_bounds)
    assert ok["max"] < 1e-6
    bad = w.copy()
    iy = t.stage_width * 3 + ix("y_e")  # node 3's y_e: off by 0.1 (scaled), and beyond the lane
    bad[iy] += 0.1
    _, g_bad = probe._fg(bad, p)
    v = probe.violation(bad, np.asarray(g_bad).ravel(), x_bounds)
    assert v["dynamics"] == pytest.approx(0.1, rel=0.05)
    bad[iy] -= 0.1
    # node 3's first variable with a finite upper bound: 0.2 (scaled) beyond it
    iu = next(i for i in range(t.stage_width * 3, t.stage_width * 4) if np.isfinite(x_bounds[1][i]))
    bad[iu] = x_bounds[1][iu] + 0.2
    _, g_bad = probe._fg(bad, p)
    assert probe.violation(bad, np.asarray(g_bad).ravel(), x_bounds)["bounds"] == pytest.approx(0.2)


def test_paper_style_ocp_solves_the_same_nlp_as_ltplan(bench):
    """One cold solve of the same problem: the Opti formulation vs the ipopt back end (primal and dual)."""
    from ltplan.simulation import initial_planner_state
    from ltplan.vehicle import load_vehicle

    veh = load_vehicle("suv")
    sc = bench.paper_scenario("particle", 13, 1.0).with_planner(road_bound="centre")  # the lane bound: lam_x
    ref = bench.make_planner("ltplan-nocodegen", veh, sc.planner)
    paper = bench.make_planner("paper-style", veh, sc.planner)
    x = initial_planner_state(ref.model, sc)
    x[ref.model.ix("y_e")] = 0.5  # something to correct
    obstacles = [o.at(0.0) for o in sc.obstacles]
    bounds = sc.ego_bounds(veh.width_m)
    a = ref.step(x, np.zeros(3), obstacles, sc.road, sc.y_ref_m, sc.v_ref_mps, bounds)
    b = paper.step(x, np.zeros(3), obstacles, sc.road, sc.y_ref_m, sc.v_ref_mps, bounds)
    assert a.solved.success and b.solved.success
    assert b.solved.cost == pytest.approx(a.solved.cost, rel=1e-5)
    np.testing.assert_allclose(b.plan.inputs / ref.problem.u_scale, a.plan.inputs / ref.problem.u_scale, atol=1e-4)
    # the multipliers come back in the problem's layout, so the planner's dual shift applies
    assert paper._duals[0].shape == ref._duals[0].shape and paper._duals[1].shape == ref._duals[1].shape
    for lam_paper, lam_ref in zip(paper._duals, ref._duals):
        np.testing.assert_allclose(lam_paper, lam_ref, atol=1e-3 * (1 + np.abs(lam_ref).max()))


def test_paper_style_bound_multipliers_map_to_lam_x(bench):
    """With the lane bound active (reference beyond it), the Opti bound rows' multipliers come back
    as the problem's lam_x, same sign and size."""
    from ltplan.simulation import initial_planner_state
    from ltplan.vehicle import load_vehicle

    veh = load_vehicle("suv")
    sc = bench.paper_scenario("particle", 13, 1.0).with_planner(road_bound="centre")  # the lane bound: lam_x
    ref = bench.make_planner("ltplan-nocodegen", veh, sc.planner)
    paper = bench.make_planner("paper-style", veh, sc.planner)
    x = initial_planner_state(ref.model, sc)
    x[ref.model.ix("y_e")] = 4.0
    bounds = sc.ego_bounds(veh.width_m)
    a = ref.step(x, np.zeros(3), [], sc.road, 8.0, sc.v_ref_mps, bounds)  # y_ref = 8 m: off the road
    b = paper.step(x, np.zeros(3), [], sc.road, 8.0, sc.v_ref_mps, bounds)
    assert a.solved.success and b.solved.success
    assert np.abs(ref._duals[0]).max() > 1.0  # the bound is active
    np.testing.assert_allclose(paper._duals[0], ref._duals[0], atol=1e-4 * np.abs(ref._duals[0]).max())


def _step(cost, u, success=True, shadow=None, status="sqp converged"):
    rec = {"success": success, "status": status, "cost": cost, "first_input": list(u)}
    if shadow is not None:
        rec["quality"] = {"shadow_success": shadow[0], "shadow_cost": shadow[1], "shadow_first_input": list(shadow[2])}
    return rec


def test_the_shadow_same_solution_check_judges_each_step_on_its_own(bench):
    u_scale = np.array([1.0, 10.0])
    timed = [_step(1.0, [0.1, 2.0]), _step(2.0, [0.2, 3.0]), _step(3.0, [0.3, 4.0])]
    agree = [dict(r, quality={"shadow_success": True, "shadow_cost": r["cost"] * (1 + 1e-6),
                              "shadow_first_input": list(r["first_input"])}) for r in timed]
    ok = bench.same_solution_shadow(timed, agree, u_scale)
    assert ok["passed"] and ok["steps_compared"] == 3 and ok["identical_closed_loop"]
    # one step with another optimum fails that step only
    other = [dict(q) for q in agree]
    other[1] = dict(other[1], quality=dict(other[1]["quality"], shadow_cost=2.1))
    res = bench.same_solution_shadow(timed, other, u_scale)
    assert not res["passed"] and res["failing_steps"] == [1] and res["first_failure"]["step"] == 1
    # IPOPT failing where the SQP converged (or the reverse) is a mismatch, not a comparison
    miss = [dict(q) for q in agree]
    miss[2] = dict(miss[2], quality=dict(miss[2]["quality"], shadow_success=False))
    res = bench.same_solution_shadow(timed, miss, u_scale)
    assert not res["passed"] and res["converged_mismatch_steps"] == [2] and res["steps_compared"] == 2
    # a budget-cut feasible iterate is not converged
    cut = [dict(q) for q in agree]
    cut[0] = dict(cut[0], status=bench.SQP_FEASIBLE_ITERATE + " (time budget)")
    assert bench.same_solution_shadow(timed, cut, u_scale)["converged_mismatch_steps"] == [0]
    # a repeat that is not the timed closed loop cannot pass
    moved = [dict(q) for q in agree]
    moved[2] = dict(moved[2], first_input=[0.31, 4.0])
    assert not bench.same_solution_shadow(timed, moved, u_scale)["identical_closed_loop"]
    assert not bench.same_solution_shadow(timed, moved, u_scale)["passed"]


def test_a_baseline_cut_by_its_wall_budget_is_compared_over_the_steps_it_made(bench, result):
    """--baseline-budget-s: the paper-style closed loop stops between steps once over its budget
    (here after its first step), says so, and the same-solution check covers the steps it made;
    a baseline that is shorter for another reason still fails the check."""
    from ltplan.vehicle import load_vehicle

    sc = bench.paper_scenario("particle", 13, 1.5)
    cut = bench.run_variant("paper-style", sc, load_vehicle("suv"), baseline_budget_s=1e-9)
    assert cut["steps"] == 1 and cut["cut_by_wall_budget"] and cut["wall_budget_s"] == 1e-9
    run = result["runs"][0]
    full, u_scale = run["variants"]["ltplan-nocodegen"], np.array(run["variants"]["ltplan-nocodegen"]["u_scale"])
    check = bench.same_solution(full, cut, u_scale)
    assert check["steps"] == 1 and check["passed"]
    shorter = dict(cut, cut_by_wall_budget=False)
    assert not bench.same_solution(full, shorter, u_scale)["passed"]
    # the full-length baseline of the module's run was not cut
    assert run["variants"]["paper-style"]["cut_by_wall_budget"] is False
    assert result["settings"]["baseline_budget_s"] == bench.BASELINE_BUDGET_S
