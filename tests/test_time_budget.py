"""A hard time budget per planner step: the budget's default, IPOPT's limits, the fallback when
the solver runs out, and the overrun column and count of the log and summary."""

import dataclasses

import numpy as np
import pytest

from ltplan.config import SolverOptions
from ltplan.errors import InputError
from ltplan.planner import FALLBACK_NONE, FALLBACK_SHIFTED
from ltplan.runner import build_planner, summarise
from ltplan.scenario import load_scenario
from ltplan.simulation import initial_planner_state, log_units, simulate
from ltplan.solvers.ipopt import ipopt_options


def test_budget_default_and_checks():
    assert SolverOptions(codegen=True).budget_s(0.1) == 0.1  # real time: the sample time
    assert SolverOptions().budget_s(0.1) == 5.0  # interpreted NLP: the CPU-time limit
    assert SolverOptions(time_budget_s=0.3).budget_s(0.1) == 0.3
    for bad in (0.0, -1.0, float("nan"), True, "1"):
        with pytest.raises(InputError, match="time_budget_s"):
            SolverOptions(time_budget_s=bad)


def test_ipopt_gets_wall_and_cpu_limits_within_the_budget():
    opts = ipopt_options(SolverOptions(time_budget_s=0.2), 0.1)
    assert opts["max_wall_time"] == 0.2 and opts["max_cpu_time"] == 0.2
    opts = ipopt_options(SolverOptions(codegen=True, max_cpu_time_s=0.05), 0.1)
    assert opts["max_wall_time"] == 0.1 and opts["max_cpu_time"] == 0.05
    assert "max_wall_time" not in ipopt_options(SolverOptions())  # no sample time, no budget given


@pytest.fixture(scope="module")
def tight():
    """The paper scenario with a budget far below one IPOPT solve (10 us: not even one IPOPT iteration fits)."""
    sc = load_scenario("paper").with_planner(horizon=13).with_solver(time_budget_s=1e-5)
    return dataclasses.replace(sc, duration_s=0.5)


def test_solver_out_of_time_hands_over_to_the_fallback(tight):
    planner = build_planner(tight)
    x0 = initial_planner_state(planner.model, tight)
    y_bounds = tight.ego_bounds(planner.vehicle.width_m)
    result = planner.step(x0, np.zeros(planner.model.nu), list(tight.obstacles), tight.road, tight.y_ref_m,
                          tight.v_ref_mps, y_bounds)
    assert result.solved is not None and not result.solved.success
    assert "Time" in result.solved.status  # IPOPT's wall- or CPU-time limit
    assert result.fallback == FALLBACK_SHIFTED
    # the solver stopped near the budget: far below an unlimited cold solve
    assert result.solved.solve_time_s < 0.25
    assert result.budget_overrun == (result.step_time_s > 1e-5) and planner.budget_overruns == int(result.budget_overrun)


def test_overruns_are_logged_and_counted(tight):
    planner = build_planner(tight)
    log = simulate(tight, planner)
    assert {"step_time", "budget_overrun"} <= set(log_units(planner.model, len(tight.obstacles)))
    step, flag = log.column("step_time"), log.column("budget_overrun")
    np.testing.assert_array_equal(flag, (step > 1e-5).astype(float))
    summary = summarise(log, tight, tight.vehicle)
    assert summary["budget_overrun_steps"] == int(flag.sum()) == planner.budget_overruns
    assert summary["step_time_ms"]["max"] == pytest.approx(step.max() * 1e3)
    failed = [r["status"] for r in log.rows if not r["converged"]]
    assert failed and summary["non_converged_steps"] == len(failed)
    assert all("Time" in s for s in failed), failed  # each ran out of time, and a fallback took over


def test_generous_budget_changes_nothing():
    sc = dataclasses.replace(load_scenario("paper").with_planner(horizon=13), duration_s=1.0)
    a = simulate(sc, build_planner(sc))
    b = simulate(sc, build_planner(sc.with_solver(time_budget_s=30.0)))
    assert all(r["fallback"] == FALLBACK_NONE and r["budget_overrun"] == 0 for r in a.rows + b.rows)
    for col in ("s", "y_e", "speed", "delta", "F_X"):
        np.testing.assert_allclose(a.column(col), b.column(col), rtol=0, atol=1e-9)
