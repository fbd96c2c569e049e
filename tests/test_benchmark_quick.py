"""Quick check of the planner benchmark's machinery (benchmarks/bench_planners.py).

A 1.5 s run of the particle planner at N = 13 through the paper-style Opti baseline and ltplan's
solver without code generation (nothing is compiled): the JSON has its fields and the fast variant
computes the same solution as the baseline. No timing assertions.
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
                     "--variants", "paper-style", "ltplan-nocodegen", "--out", str(out), "--quiet"])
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
    assert set(run["variants"]) == {"paper-style", "ltplan-nocodegen"}
    for res in run["variants"].values():
        assert res["steps"] == 15
        assert res["compiled"] is None
        for key in ("first", "mean", "median", "p95", "max", "mean_all"):
            assert math.isfinite(res["solve_time_ms"][key]) and res["solve_time_ms"][key] > 0
        assert 0.0 <= res["converged_share"] <= 1.0
        assert res["iterations_mean"] >= 0
        per = res["per_step"]
        assert len(per["solve_time_s"]) == len(per["iterations"]) == len(per["cost"]) == 15
        assert np.shape(per["first_input"]) == (15, 3)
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
    assert check["max_cost_rel_diff"] <= tol["cost_rtol"] * 10
    assert max(check["max_first_input_dev_over_scale"]) <= tol["first_input_over_scale"]


def test_paper_style_ocp_solves_the_same_nlp_as_ltplan(bench):
    """One cold solve of the same problem: Opti formulation vs PlannerOCP (primal and dual)."""
    from ltplan.simulate import initial_planner_state
    from ltplan.vehicle import load_vehicle

    veh = load_vehicle("suv")
    sc = bench.paper_scenario("particle", 13, 1.0)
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
    np.testing.assert_allclose(b.plan.inputs / ref.ocp.u_scale, a.plan.inputs / ref.ocp.u_scale, atol=1e-4)
    # the multipliers come back in PlannerOCP's layout, so the planner's dual shift applies
    assert paper._duals[0].shape == ref._duals[0].shape and paper._duals[1].shape == ref._duals[1].shape
    for lam_paper, lam_ref in zip(paper._duals, ref._duals):
        np.testing.assert_allclose(lam_paper, lam_ref, atol=1e-3 * (1 + np.abs(lam_ref).max()))


def test_paper_style_bound_multipliers_map_to_lam_x(bench):
    """With the lane bound active (reference beyond it), the Opti bound rows' multipliers come back
    as PlannerOCP's lam_x, same sign and size."""
    from ltplan.simulate import initial_planner_state
    from ltplan.vehicle import load_vehicle

    veh = load_vehicle("suv")
    sc = bench.paper_scenario("particle", 13, 1.0)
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
