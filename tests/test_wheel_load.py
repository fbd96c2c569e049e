"""No wheel lift by construction: the consistent load-transfer formulation and the wheel-load rows
of the new planner (docs/model.md §2.3), the paper mode that keeps a_y = v r, and the summary's
wheel-load numbers."""

import dataclasses
import tomllib
from importlib import resources

import numpy as np
import pytest

from ltplan.closedloop import planner_state_from_plant
from ltplan.config import PlannerConfig
from ltplan.errors import InputError
from ltplan.experiments.paper import PAPER_TIME_BUDGET_S, paper_mode
from ltplan.models import build_model
from ltplan.models.double_track import LOAD_TRANSFER_TAU_S, load_transfer, static_loads
from ltplan.models.eight_dof import STATES as EIGHT_DOF_STATES
from ltplan.problem import PlannerProblem
from ltplan.runner import build_planner, summarise
from ltplan.scenario import load_scenario, parse_scenario
from ltplan.simulation import simulate

WHEELS = ("fl", "fr", "rl", "rr")


def test_config_defaults_and_checks():
    cfg = PlannerConfig()
    assert (cfg.formulation, cfg.min_wheel_load_fraction) == ("consistent", 0.1)
    for bad in ({"formulation": "tum"}, {"min_wheel_load_fraction": 1.0}, {"min_wheel_load_fraction": -0.1},
                {"min_wheel_load_fraction": True}):
        with pytest.raises(InputError):
            PlannerConfig(**bad)


def test_consistent_model_lags_the_tyre_lateral_acceleration(suv):
    paper = build_model("double_track", suv, formulation="paper")
    cons = build_model("double_track", suv, formulation="consistent")
    assert paper.nx == 8 and cons.state_names == paper.state_names + ("a_y_lt",)
    x = np.zeros(cons.nx)
    x[cons.ix("v")], x[cons.ix("r")], x[cons.ix("a_y_lt")] = 20.0, 0.3, 1.0  # v r = 6 m/s^2
    u = np.array([0.02, 0.0, 0.0])
    out = cons.output_values(x, u, 0.0)
    # the loads follow a_y_lt (1 m/s^2), not v r
    fz_expected = [float(f) for f in load_transfer(suv, 0.0, 1.0)[3]]
    np.testing.assert_allclose(np.asarray(out["Fz"], float).ravel(), fz_expected, rtol=1e-12)
    assert out["a_y"] == pytest.approx(6.0) and out["a_y_load"] == pytest.approx(1.0)
    xdot = np.asarray(cons.dynamics(x, u, 0.0), float).ravel()
    assert xdot[cons.ix("a_y_lt")] == pytest.approx((out["lat_acc"] - 1.0) / LOAD_TRANSFER_TAU_S)
    # the paper model at the same motion loads the wheels with v r
    out_p = paper.output_values(x[:8], u, 0.0)
    np.testing.assert_allclose(np.asarray(out_p["Fz"], float).ravel(),
                               [float(f) for f in load_transfer(suv, 0.0, 6.0)[3]], rtol=1e-12)


def test_wheel_load_rows_only_in_the_consistent_formulation():
    cons = PlannerProblem(PlannerConfig(horizon=3, max_obstacles=0, formulation="consistent"))
    paper = PlannerProblem(PlannerConfig(horizon=3, max_obstacles=0, formulation="paper"))
    none = PlannerProblem(PlannerConfig(horizon=3, max_obstacles=0, formulation="consistent",
                                        min_wheel_load_fraction=0.0))
    assert cons.block_size == none.block_size + 4  # four wheel-load rows
    assert paper.block_size == none.block_size - 1  # one defect row less (eight states)
    assert np.count_nonzero(cons.lbg == 0.1) == 4 * 3 and np.count_nonzero(paper.lbg == 0.1) == 0


def test_eight_dof_state_feeds_a_y_lt(suv):
    model = build_model("double_track", suv, formulation="consistent")
    x8 = np.zeros(len(EIGHT_DOF_STATES))
    x8[EIGHT_DOF_STATES.index("u")] = 20.0
    x8[EIGHT_DOF_STATES.index("a_y_lt")] = 2.5
    x = planner_state_from_plant(model, x8, 20.0, 0.0)
    assert x[model.ix("a_y_lt")] == 2.5 and x[model.ix("v")] == 20.0


def test_scenario_file_keys():
    text = resources.files("ltplan.data.scenarios").joinpath("paper.toml").read_text(encoding="utf-8")
    data = tomllib.loads(text)
    data["planner"].update(formulation="paper", min_wheel_load_fraction=0.2, time_budget_s=0.5)
    sc = parse_scenario(data, "x.toml")
    assert (sc.planner.formulation, sc.planner.min_wheel_load_fraction, sc.solver.time_budget_s) == ("paper", 0.2, 0.5)
    for key, bad in (("formulation", "tum"), ("min_wheel_load_fraction", 1.5), ("time_budget_s", 0.0)):
        broken = tomllib.loads(text)
        broken["planner"][key] = bad
        with pytest.raises(InputError, match=key):
            parse_scenario(broken, "x.toml")


def test_paper_mode():
    sc = paper_mode(load_scenario("paper"))
    assert sc.planner.formulation == "paper" and sc.solver.time_budget_s == PAPER_TIME_BUDGET_S


@pytest.fixture(scope="module")
def van_runs():
    """The van on the paper scenario at N = 13, through the evasive manoeuvre (wheel lift in the
    paper mode at t = 8-9 s), in both formulations."""
    base = load_scenario("paper").with_vehicle("van").with_planner(horizon=13).with_solver(time_budget_s=5.0)
    base = dataclasses.replace(base, duration_s=10.5)
    runs = {}
    for form in ("paper", "consistent"):
        sc = base.with_planner(formulation=form)
        planner = build_planner(sc)
        log = simulate(sc, planner)
        runs[form] = (sc, planner, log, summarise(log, sc, sc.vehicle))
    return runs


def _least(log, prefix="Fz_"):
    return np.min(np.column_stack([log.column(f"{prefix}{w}") for w in WHEELS]), axis=1)


def test_paper_mode_plans_and_drives_wheel_lift(van_runs):
    _, _, log, summary = van_runs["paper"]
    assert summary["outcome"] == "completed" and summary["non_converged_steps"] == 0
    assert summary["planned_min_wheel_load_N"] < 0 and summary["planned_wheel_lift_steps"] > 0
    assert summary["min_wheel_load_N"] < 0 and summary["wheel_lift_steps"] > 0
    least = _least(log)
    assert summary["min_wheel_load_N"] == pytest.approx(least.min())
    assert summary["wheel_lift_steps"] == int(np.count_nonzero(least <= 0))


def test_consistent_mode_keeps_every_wheel_loaded(van_runs):
    sc, planner, log, summary = van_runs["consistent"]
    assert summary["outcome"] == "completed" and not summary["collision"] and summary["non_converged_steps"] == 0
    assert summary["wheel_lift_steps"] == 0 and summary["planned_wheel_lift_steps"] == 0
    floor = 0.1 * min(static_loads(sc.vehicle))
    assert summary["planned_min_wheel_load_N"] >= floor - 1.0 and summary["min_wheel_load_N"] >= floor - 1.0
    f0 = np.array(static_loads(sc.vehicle))
    model = planner.model
    np.testing.assert_allclose(log.column("plan_min_Fz").min(), summary["planned_min_wheel_load_N"])
    fz = np.column_stack([log.column(f"Fz_{w}") for w in WHEELS])
    assert np.all(fz >= 0.1 * f0 - 1.0)
    assert model.nx == 9
