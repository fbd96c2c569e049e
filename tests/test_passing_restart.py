"""The passing restart: a warm start that brakes behind a car it could pass gets a second solve
from a guess that drives on, and the cheaper plan is kept (PlannerConfig.passing_restart)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ltplan.experiments.paper import paper_mode
from ltplan.runner import build_planner
from ltplan.scenario import load_scenario
from ltplan.simulation import simulate
from ltplan.suite import suite_dir


def _curve(restart: bool):
    """The suite's stopped car in the ego lane of a 100 m left curve (left lane free), new planner
    at N = 25 with six circles (the model whose warm start brakes there; the rectangle model's
    does not), cut off 2 s after the ego has passed the car's position at the reference speed."""
    sc = load_scenario(suite_dir() / "curve_r100_left.toml").with_planner(model="double_track", horizon=25,
                                                                         passing_restart=restart,
                                                                         collision="circles", collision_circles=6)
    return dataclasses.replace(sc, duration_s=11.0)


@pytest.mark.parametrize("restart", [True, False])
def test_the_restart_passes_the_car_the_warm_start_brakes_behind(restart):
    sc = _curve(restart)
    planner = build_planner(sc, codegen=False)
    log = simulate(sc, planner)
    speed = np.asarray(log.column("speed"))
    v_ref = sc.v_ref_mps
    if restart:
        assert planner.passing_restarts_taken >= 1
        assert log.outcome == "completed" and speed.min() > 0.8 * v_ref
        assert max(np.asarray(log.column("y_e"))) > 1.5  # it changed lanes
    else:  # the warm start alone brakes hard behind the car (to a stop when solves hit the budget)
        assert planner.passing_restarts == 0 and speed.min() < 0.7 * v_ref


def test_the_paper_mode_keeps_the_warm_start_alone():
    sc = paper_mode(load_scenario("paper"))
    assert sc.planner.passing_restart is False
    assert load_scenario("paper").planner.passing_restart is True
