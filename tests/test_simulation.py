"""The simulation loop (ltplan.simulation): log columns and units per model, callbacks, the own-
model plant's propagation, the initial state, and the precedence of run outcomes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import ltplan
from ltplan.planner import FALLBACK_EMERGENCY, FALLBACK_NONE
from ltplan.simulation import (OUTCOME_COLLISION, OUTCOME_COMPLETED, OUTCOME_INTERRUPTED, OUTCOME_STOPPED,
                               OwnModelPlant, SimLog, initial_planner_state, log_units)


def _short(model: str, duration: float = 1.0):
    sc = dataclasses.replace(ltplan.load_scenario("paper"), duration_s=duration)
    return sc.with_planner(model=model, horizon=10)


@pytest.mark.parametrize("model", ["particle", "kinematic", "new"])
def test_rows_hold_exactly_the_logged_columns_and_callbacks_see_each(model):
    sc = _short(model)
    seen, progress = [], []
    log = ltplan.simulate(sc, on_row=seen.append, progress=lambda k, n, row: progress.append((k, n, row["t"])))
    planner_model = ltplan.Planner(sc.vehicle, sc.planner).model
    units = log_units(planner_model, len(sc.obstacles))
    assert log.n_steps == 10 and len(log.plans) == 10
    assert all(set(row) == set(units) for row in log.rows)
    assert seen == log.rows
    assert progress == [(k + 1, 10, pytest.approx(0.1 * k)) for k in range(10)]
    extras = {"Fz_fl", "friction_use_f", "roll", "v_y"}
    assert extras <= set(units) if model == "new" else not extras & set(units)
    assert units[planner_model.input_names[1]] == ("N" if model == "new" else "m/s^2")


def test_own_model_plant_integrates_the_first_input_with_finer_rk4(suv):
    sc = _short("kinematic")
    planner = ltplan.Planner(sc.vehicle, sc.planner)
    plant = OwnModelPlant(planner.model, 0.1, substeps=4, road=sc.road)
    x0 = initial_planner_state(planner.model, sc)
    result = planner.step(x0, np.zeros(3), list(sc.obstacles), sc.road, sc.y_ref_m, sc.v_ref_mps,
                          sc.ego_bounds(suv.width_m))
    x1 = plant.advance(x0, result.plan, 0.0, 0.1)
    expected = np.asarray(planner.model.rk4_step(0.1, 4)(x0, result.plan.inputs[0], 0.0)).ravel()
    np.testing.assert_allclose(x1, expected, rtol=1e-12)


def test_initial_state_is_the_scenario_start():
    sc = dataclasses.replace(_short("new"), ego_y0_m=0.4, ego_s0_m=12.0)
    model = ltplan.Planner(sc.vehicle, sc.planner).model
    x = initial_planner_state(model, sc)
    assert (x[model.ix("v")], x[model.ix("zeta")]) == (sc.ego_speed_mps, sc.ego_speed_mps)  # F12: zeta(0) = v(0)
    assert (x[model.ix("y_e")], x[model.ix("s")]) == (0.4, 12.0)
    assert x[model.ix("r")] == 0.0 and x[model.ix("x_t")] == 0.0


def _log(rows) -> SimLog:
    log = SimLog("s", "p", "v", 10, obstacle_names=["o"])
    log.rows = [{"fallback": fb, "clearance_0": c, "converged": 1} for fb, c in rows]
    return log


def test_outcome_precedence():
    assert _log([(FALLBACK_NONE, 1.0)]).outcome == OUTCOME_COMPLETED
    assert _log([(FALLBACK_NONE, 1.0), (FALLBACK_EMERGENCY, 1.0)]).outcome == OUTCOME_STOPPED
    interrupted = _log([(FALLBACK_NONE, 1.0)])
    interrupted.interrupted = True
    assert interrupted.outcome == OUTCOME_INTERRUPTED
    stopped = _log([(FALLBACK_NONE, 1.0)])
    stopped.interrupted, stopped.stop_reason = True, "numerical failure at step 0"
    assert stopped.outcome == "numerical failure at step 0"
    collided = _log([(FALLBACK_NONE, 0.0), (FALLBACK_EMERGENCY, 1.0)])
    collided.interrupted = True
    assert collided.outcome == OUTCOME_COLLISION  # a collision anywhere outranks everything


def test_a_wall_time_limit_stops_between_steps_and_keeps_the_log():
    log = ltplan.simulate(_short("particle"), max_wall_s=0.0)
    assert log.n_steps == 1 and log.interrupted and log.outcome == OUTCOME_INTERRUPTED
