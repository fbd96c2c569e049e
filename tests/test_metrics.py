"""ltplan.analysis.metrics on hand-made logs: each metric against a hand calculation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ltplan.analysis.metrics import (equivalent_steer, inside_wheels, load_transfer_ratio, nrmse, passing_window,
                                     planned_paths, plans_every, slip_ratio)


class Log:
    """The two things the metrics use of a SimLog: ``rows`` and ``column(name)``."""

    def __init__(self, **columns):
        n = len(next(iter(columns.values())))
        self.rows = [{k: v[i] for k, v in columns.items()} for i in range(n)]

    def column(self, name):
        return np.array([r[name] for r in self.rows], dtype=float)


def test_load_transfer_ratio_is_the_larger_axle():
    log = Log(Fz_fl=[4000.0, 5000.0], Fz_fr=[6000.0, 5000.0], Fz_rl=[3000.0, 1000.0], Fz_rr=[3000.0, 5000.0])
    np.testing.assert_allclose(load_transfer_ratio(log), [2000 / 10000, 4000 / 6000])


def test_slip_ratio_and_inside_wheels():
    log = Log(a_y=[1.0, -1.0], **{f"alpha_{w}": [-0.02, 0.04] for w in ("fl", "fr", "rl", "rr")},
              **{f"alpha0_{w}": [0.04, 0.04] for w in ("fl", "fr", "rl", "rr")})
    np.testing.assert_allclose(slip_ratio(log)["fr"], [0.5, 1.0])
    # left turn: left wheels inside; right turn: right wheels inside
    assert inside_wheels(log).tolist() == [[True, False, True, False], [False, True, False, True]]


def test_equivalent_steer_of_the_particle_planner():
    log = Log(psidot=[0.2, 0.0], speed=[20.0, 0.1])
    np.testing.assert_allclose(equivalent_steer(log, 2.95), [math.atan(2.95 * 0.2 / 20.0), 0.0])
    assert equivalent_steer(Log(delta=[0.1], psidot=[9.0], speed=[1.0]), 2.95).tolist() == [0.1]


def test_nrmse():
    ref = np.array([1.0, -1.0, 1.0, -1.0])
    assert nrmse(ref * 1.1, ref) == pytest.approx(0.1)
    assert math.isnan(nrmse(ref, np.zeros(4)))


def test_passing_window_spans_the_obstacles_passed():
    s = np.arange(0.0, 400.0, 2.0)
    log = Log(s=s, obs0_s=np.full_like(s, 180.0), obs1_s=600.0 - 1.5 * s, obs2_s=np.full_like(s, 900.0))
    lo, hi = passing_window(log, 3)
    assert lo == pytest.approx(130.0)                  # 50 m before the static car
    assert hi == pytest.approx(240.0 + 30.0, abs=2.0)  # 30 m after meeting the oncoming car at s = 240 m
    assert passing_window(Log(s=s, obs0_s=np.full_like(s, 900.0)), 1) is None


def test_plans_every_second_and_planned_paths():
    assert plans_every(25, 0.1) == [0, 10, 20]
    plan = np.arange(12.0).reshape(3, 4)   # 3 nodes, 4 states
    (path,) = planned_paths([plan], s_index=3, y_e_index=2)
    np.testing.assert_array_equal(path, [[3.0, 2.0], [7.0, 6.0], [11.0, 10.0]])
