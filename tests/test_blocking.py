"""A blocked road ahead (ltplan.blocking and Planner.blocked_braking): where obstacles come to
rest, when their cluster leaves no room under the collision model, and, in closed loop, a stop
without collision in front of cars across both lanes at 30 m/s that an N = 13 horizon sees only
inside its stopping distance; and the SUV through a 2.5 m gap with a 6-circle cover."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ltplan.blocking import blocked_distance, free_width, rest_position
from ltplan.collision import COLLISION, CircleCollision, RectangleCollision
from ltplan.config import PlannerConfig, SolverOptions
from ltplan.obstacles import Obstacle
from ltplan.road import StraightRoad
from ltplan.scenario import Scenario
from ltplan.simulation import OUTCOME_COMPLETED, OUTCOME_STOPPED, simulate
from ltplan.vehicle import load_vehicle

BUFFER_M = 0.15
#: Road of the suite's scenarios: two 3.5 m lanes [m].
RIGHT_M, LEFT_M = -1.75, 5.25


def _car(name, s, y, **motion):
    return Obstacle(name, 4.8, 1.9, s, y, **motion)


def _slots(col, veh, obstacles, s_ego=0.0, n_nodes=14):
    times = 0.1 * np.arange(n_nodes)
    return np.array([col.parameters(o, veh.length_m, veh.width_m, BUFFER_M, s_ego, times) for o in obstacles])


def _centre_bounds(veh):
    return RIGHT_M + veh.width_m / 2, LEFT_M - veh.width_m / 2


def test_free_width_is_the_widest_uncovered_piece():
    assert free_width([], (0.0, 3.0)) == pytest.approx(3.0)
    assert free_width([(-1.0, 1.0), (1.5, 4.0)], (0.0, 3.0)) == pytest.approx(0.5)
    assert free_width([(1.0, 2.0), (-1.0, 1.2)], (0.0, 3.0)) == pytest.approx(1.0)
    assert free_width([(-1.0, 1.6), (1.5, 4.0)], (0.0, 3.0)) == 0.0


def test_rest_position_of_parked_braking_and_moving_cars():
    assert rest_position(_car("parked", 30.0, 1.0)) == pytest.approx((30.0, 1.0))
    # 20 m/s braking at 6 m/s^2 stops after 3.33 s, 33.3 m on
    s, y = rest_position(_car("lead", 30.0, 0.0, v_t_mps=20.0, a_t_mps2=-6.0))
    assert s == pytest.approx(30.0 + 20.0**2 / 12.0, abs=0.05) and y == 0.0
    assert rest_position(_car("cruising", 30.0, 0.0, v_t_mps=20.0)) is None
    assert rest_position(_car("slow braking", 30.0, 0.0, v_t_mps=20.0, a_t_mps2=-1.0)) is None  # 20 s to stop


def test_three_cars_across_the_road_block_it_and_a_free_lane_does_not(suv):
    col = CircleCollision(6)
    across = [_car(f"car {i}", 140.0, y) for i, y in enumerate((-0.6, 1.75, 4.1))]
    d = blocked_distance(across, _slots(col, suv, across), col, 0.0, suv.length_m, _centre_bounds(suv))
    ahead, _ = col.reach(_slots(col, suv, across[:1])[0])
    assert d == pytest.approx(140.0 - ahead)
    one_lane = across[:1]
    assert math.isinf(blocked_distance(one_lane, _slots(col, suv, one_lane), col, 0.0, suv.length_m,
                                       _centre_bounds(suv)))
    # behind the ego: not ahead
    assert math.isinf(blocked_distance(across, _slots(col, suv, across, 150.0), col, 150.0, suv.length_m,
                                       _centre_bounds(suv)))
    # far apart along the road (a slalom) the same cars leave room
    staggered = [_car(f"car {i}", 40.0 + 30.0 * i, y) for i, y in enumerate((-0.6, 1.75, 4.1))]
    assert math.isinf(blocked_distance(staggered, _slots(col, suv, staggered), col, 0.0, suv.length_m,
                                       _centre_bounds(suv)))


def test_a_25_m_gap_is_room_for_six_circles_but_not_for_four_or_the_ellipse(suv):
    """Two cars leaving 2.5 m: the SUV (1.9 m) with the 0.15 m buffer on each car needs
    1.9 + 2 (0.15 + side over-approximation): 2.46 m with 6 circles, 2.65 m with 4."""
    gap = [_car("right", 80.0, -0.8), _car("left", 80.0, 0.15 + 2.5 + 0.95)]
    bounds = _centre_bounds(suv)
    for col, blocked in ((CircleCollision(6), False), (CircleCollision(4), True), (COLLISION, True)):
        d = blocked_distance(gap, _slots(col, suv, gap), col, 0.0, suv.length_m, bounds)
        assert math.isfinite(d) == blocked, col


def test_a_2_m_gap_is_room_for_the_sedan_under_the_rectangle_model_only():
    """Two cars leaving 2.0 m: the sedan (1.61 m) with the 0.15 m buffers has 4.5 cm a side;
    the rectangle model needs 2.5 cm of it (1.96 m in all), six circles 0.13 m."""
    sedan = load_vehicle("sedan")
    gap = [_car("right", 80.0, -0.8), _car("left", 80.0, 0.15 + 2.0 + 0.95)]
    bounds = _centre_bounds(sedan)
    for col, blocked in ((RectangleCollision(), False), (CircleCollision(6), True), (CircleCollision(12), True)):
        d = blocked_distance(gap, _slots(col, sedan, gap), col, 0.0, sedan.length_m, bounds)
        assert math.isfinite(d) == blocked, col


def test_a_braking_lead_beside_parked_cars_blocks_where_it_stops(suv):
    """The suite's lead_brakes_left_lane_parked: the lead stops at 63.3 m beside the parked row."""
    col = CircleCollision(6)
    cars = [_car("lead", 30.0, 0.0, v_t_mps=20.0, a_t_mps2=-6.0)] + [_car(f"parked {i}", 45.0 + 12.0 * i, 3.5)
                                                                     for i in range(4)]
    d = blocked_distance(cars, _slots(col, suv, cars), col, 0.0, suv.length_m, _centre_bounds(suv))
    ahead, _ = col.reach(_slots(col, suv, cars[:1])[0])
    assert d == pytest.approx(30.0 + 400.0 / 12.0 - ahead, abs=0.1)


def _blocked_30mps(suv, model: str, stop: bool) -> Scenario:
    cars = tuple(_car(f"car {i}", 140.0, y) for i, y in enumerate((-0.6, 1.75, 4.1)))
    return Scenario(name="blocked 30", road=StraightRoad(450.0), y_ref_m=0.0, y_right_edge_m=RIGHT_M,
                    y_left_edge_m=LEFT_M, ego_s0_m=0.0, ego_y0_m=0.0, ego_speed_mps=30.0, v_ref_mps=30.0,
                    obstacles=cars, vehicle=suv, duration_s=10.0,
                    planner=PlannerConfig(model=model, horizon=13, max_obstacles=3, blocked_road_stop=stop),
                    solver=SolverOptions(max_cpu_time_s=0.5))


def test_blocked_road_at_30mps_stops_in_front_without_collision(suv):
    """N = 13 sees 39 m at 30 m/s, less than the stopping distance; the blocked-road braking
    stops the ego in front of the cars (before it, the run collided: the slow test below)."""
    log = simulate(_blocked_30mps(suv, "kinematic", True))
    assert log.outcome == OUTCOME_STOPPED and not log.collided
    assert log.rows[-1]["speed"] < 1.0  # the last row's state; the run ends once it is below 0.5 m/s
    front = log.rows[-1]["s"] + suv.length_m / 2
    assert 0.5 < 137.6 - front < 6.0  # stopped close in front of the cars' rear (137.6 m)
    decel = [-r["a_x"] for r in log.rows if r["status"].startswith("road blocked ahead")]
    assert decel and max(decel) <= 0.8 * suv.mu * 9.81 + 1e-6


@pytest.mark.slow
def test_without_blocked_road_braking_the_30mps_run_collides(suv):
    log = simulate(_blocked_30mps(suv, "kinematic", False))
    assert log.collided


def _gap(suv, n_circles: int) -> Scenario:
    cars = (_car("right", 60.0, -0.8), _car("left", 60.0, 0.15 + 2.5 + 0.95))
    return Scenario(name="gap 2.5", road=StraightRoad(200.0), y_ref_m=0.0, y_right_edge_m=RIGHT_M,
                    y_left_edge_m=LEFT_M, ego_s0_m=0.0, ego_y0_m=0.0, ego_speed_mps=12.0, v_ref_mps=12.0,
                    obstacles=cars, vehicle=suv, duration_s=8.0,
                    planner=PlannerConfig(model="kinematic", horizon=13, max_obstacles=2, collision="circles",
                                          collision_circles=n_circles),
                    solver=SolverOptions(max_cpu_time_s=0.5))


def test_the_suv_passes_a_25_m_gap_with_six_circles_and_stops_in_front_with_four(suv):
    """2.5 m between two cars: passable for the SUV with 6 circles (needs 2.46 m), not with the
    default 4 (needs 2.65 m), where the blocked-road braking stops it in front without failed solves."""
    six = simulate(_gap(suv, 6))
    assert six.outcome == OUTCOME_COMPLETED and not six.collided, six.outcome
    assert six.rows[-1]["s"] > 70.0
    four = simulate(_gap(suv, 4))
    assert four.outcome == OUTCOME_STOPPED and not four.collided, four.outcome
    assert all(r["status"].startswith("road blocked ahead") for r in four.rows if r["fallback"])


def test_blocked_braking_starts_when_the_horizon_reaches_the_stop_point(suv):
    """At 15 m/s stopping in 30 m needs 3.75 m/s^2 < 0.4 mu g: no braking yet with N = 13
    (19.5 m of horizon), but with N = 25 (37.5 m) the NLP would see a road it cannot pass, so
    the planner brakes now (before, the N = 25 planners failed their solves there at the budget)."""
    from ltplan.planner import BLOCKED_MARGIN_M, Planner

    cars = [_car(f"car {i}", 0.0, y) for i, y in enumerate((-0.6, 1.75, 4.1))]
    decel = {}
    for n in (13, 25):
        planner = Planner(suv, PlannerConfig(model="kinematic", horizon=n, max_obstacles=3))
        ahead, _ = planner.problem.collision.reach(planner.obstacle_parameters(cars[:1], 0.0)[0])
        mod = planner.model
        x = np.zeros(mod.nx)
        x[mod.ix("s")] = -(ahead + BLOCKED_MARGIN_M + 30.0)  # 30 m before the stop point
        x[mod.ix("v")] = x[mod.ix("zeta")] = 15.0
        decel[n] = planner.blocked_braking(x, cars, _centre_bounds(suv))
    assert decel[13] is None
    assert decel[25] == pytest.approx(15.0**2 / (2 * 30.0))
