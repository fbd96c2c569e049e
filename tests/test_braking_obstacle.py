"""A constant-acceleration obstacle that brakes along the path stops and stays stopped."""

import casadi as ca
import numpy as np
import pytest

from ltplan.collision import COLLISION
from ltplan.obstacles import Obstacle, predict_centre, stop_time

# 20 m/s braking at 4 m/s^2: at rest after 5 s, 50 m on
LEAD = Obstacle("lead", 4.8, 1.9, s0_m=100.0, y0_m=0.0, v_t_mps=20.0, a_t_mps2=-4.0)


def test_stop_time():
    assert stop_time(20.0, -4.0) == pytest.approx(5.0)
    assert stop_time(-6.0, 2.0) == pytest.approx(3.0)  # an oncoming car braking
    assert stop_time(20.0, 1.0) == np.inf and stop_time(0.0, -1.0) == np.inf and stop_time(5.0, 0.0) == np.inf
    np.testing.assert_allclose(stop_time(np.array([20.0, 3.0]), np.array([-4.0, 1.0])), [5.0, np.inf])


@pytest.mark.parametrize("t, s", [(0.0, 100.0), (2.0, 132.0), (5.0, 150.0), (6.0, 150.0), (60.0, 150.0)])
def test_braking_obstacle_stops_and_stays(t, s):
    assert LEAD.predict(t)[0] == pytest.approx(s, abs=1e-9)


def test_prediction_never_goes_backwards():
    t = np.linspace(0.0, 30.0, 301)
    s, _ = LEAD.predict(t)
    assert np.all(np.diff(s) >= -1e-12) and s[-1] == pytest.approx(150.0)
    s_back, _ = Obstacle("oncoming", 4.8, 1.9, 80.0, 3.5, v_t_mps=-6.0, a_t_mps2=2.0).predict(t)
    assert np.all(np.diff(s_back) <= 1e-12) and s_back[-1] == pytest.approx(71.0)


def test_lateral_motion_is_not_stopped():
    """Lateral eqs. 10-11 stand as they are: a lateral acceleration against v_n turns back."""
    o = Obstacle("o", 4.8, 1.9, 0.0, 0.0, v_n_mps=1.0, a_n_mps2=-0.5)
    assert o.predict(4.0)[1] == pytest.approx(4.0 - 4.0)


@pytest.mark.parametrize("sym", [ca.SX, ca.MX])
def test_casadi_prediction_stops(sym):
    t = sym.sym("t")
    f = ca.Function("f", [t], list(LEAD.predict(t)))
    for t_val in (1.0, 5.0, 9.0):
        assert float(f(t_val)[0]) == pytest.approx(LEAD.predict(t_val)[0], abs=1e-12)


def test_at_stays_stopped_and_composes():
    later = LEAD.at(7.0)
    assert (later.s0_m, later.v_t_mps, later.a_t_mps2) == (pytest.approx(150.0), 0.0, 0.0)
    assert later.predict(10.0)[0] == pytest.approx(150.0)
    assert LEAD.at(2.0).at(4.0).s0_m == pytest.approx(150.0)
    moving = LEAD.at(2.0)
    assert (moving.v_t_mps, moving.a_t_mps2) == (pytest.approx(12.0), -4.0)
    for tau in (0.5, 3.0, 8.0):
        assert moving.predict(tau)[0] == pytest.approx(LEAD.predict(2.0 + tau)[0], abs=1e-9)


def test_planner_slot_holds_the_stopped_position():
    t = 0.1 * np.arange(26)
    p = COLLISION.unpack(COLLISION.parameters(LEAD.at(4.5), 4.8, 1.9, 0.15, 0.0, t))
    np.testing.assert_allclose(p["s"][t >= 0.5], 150.0, atol=1e-9)
    np.testing.assert_allclose(p["s"], predict_centre(100.0, 0.0, 20.0, 0.0, -4.0, 0.0, 4.5 + t)[0], atol=1e-9)
