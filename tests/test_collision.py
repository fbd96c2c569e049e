"""The planner's collision models (ltplan.collision): the circle cover of the body contains it,
the super-ellipse contains the grown obstacle, the rows are conservative against the exact
rectangles, the side over-approximation is bounded, and in closed loop the circle model passes a
car parked on the lane line that the paper's ellipse stops at, but not a gap narrower than the
vehicle's width plus twice the buffer."""

from __future__ import annotations

import numpy as np
import pytest

from ltplan.collision import (COLLISION, RECTANGLE_SIDE_MARGIN_M, SIDE_MARGIN_M, CircleCollision, RectangleCollision,
                               circle_cover, collision_model)
from ltplan.config import PlannerConfig, SolverOptions
from ltplan.errors import InputError
from ltplan.obstacles import Obstacle, footprint, rectangle_clearance
from ltplan.road import StraightRoad
from ltplan.scenario import Scenario
from ltplan.simulation import OUTCOME_COMPLETED, OUTCOME_STOPPED, simulate

BUFFER_M = 0.15
#: The stated bound on the cover's over-approximation beside the obstacle for the SUV (4.8 m x
#: 1.9 m) with 4 circles [m] (docs/model.md, "Collision models").
SUV_SIDE_BOUND_M = 0.23


@pytest.mark.parametrize("n", [1, 2, 3, 4, 6])
def test_circles_cover_the_body_and_their_side_excess_is_r_minus_half_width(suv, n):
    c, r = circle_cover(suv.length_m, suv.width_m, n)
    centres = np.array(CircleCollision(n).offsets(c))
    # the rectangle's boundary, densely sampled in the body frame
    t = np.linspace(0.0, 1.0, 400)
    hl, hw = suv.length_m / 2, suv.width_m / 2
    edge = np.concatenate([np.column_stack([-hl + 2 * hl * t, np.full_like(t, s * hw)]) for s in (-1, 1)]
                          + [np.column_stack([np.full_like(t, s * hl), -hw + 2 * hw * t]) for s in (-1, 1)])
    dist = np.hypot(edge[:, None, 0] - centres[None, :], edge[:, None, 1])
    assert np.all(dist.min(axis=1) <= r + 1e-12)  # every boundary point is in some circle
    # beside the long sides the union reaches r - W/2 out; further out it is empty
    assert r - hw == pytest.approx(np.hypot(c, hw) - hw)
    assert np.abs(np.linspace(-hl, hl, 101)[:, None] - centres[None, :]).min(axis=1).max() <= c + 1e-12


def test_super_ellipse_contains_the_grown_obstacle_and_reaches_side_margin_beyond(suv):
    col = CircleCollision(4)
    dl, dw, c = col.semi_axes(suv.length_m, suv.width_m, 4.8, 1.9, BUFFER_M)
    _, r = circle_cover(suv.length_m, suv.width_m, 4)
    a, b = 2.4 + r, 0.95 + BUFFER_M + r
    t = np.linspace(-1.0, 1.0, 2001)
    pts = np.concatenate([np.column_stack([a * t, np.full_like(t, b)]), np.column_stack([np.full_like(t, a), b * t])])
    node = {"active": 1.0, "s": 0.0, "y": 0.0, "dl": dl, "dw": dw, "c": 0.0}
    one = CircleCollision(1)  # one circle at the centre: the value of a point
    vals = one.value(node, pts[:, 0], pts[:, 1], 0.0, 0.1)
    assert vals.max() <= 1.0 + 1e-9  # the grown rectangle is inside (its corners on the boundary)
    assert dw - b == pytest.approx(SIDE_MARGIN_M)
    side = r - suv.width_m / 2 + SIDE_MARGIN_M
    assert side <= SUV_SIDE_BOUND_M


def test_rows_are_conservative_against_the_exact_rectangles(suv):
    """Random ego poses around a car: whenever every circle row holds, the body's rectangle
    misses the car's rectangle grown laterally by the buffer (exact polygon test). Also the
    poses that are kept out include none with the body more than the stated bound beside it."""
    rng = np.random.default_rng(12)
    road = StraightRoad(200.0)
    col = CircleCollision(4)
    car = Obstacle("car", 4.8, 1.9, 100.0, 0.0)
    p = col.parameters(car, suv.length_m, suv.width_m, BUFFER_M, 0.0, [0.0])
    node = col.node(p, 0)
    grown = footprint(100.0, 0.0, 4.8, 1.9 + 2 * BUFFER_M, road)
    n_free = 0
    for _ in range(3000):
        s, y, psi = 100.0 + rng.uniform(-12, 12), rng.uniform(-4.5, 4.5), rng.uniform(-0.6, 0.6)
        rows = col.rows(node, s, y, psi, 0.0, 0.1)
        if min(rows) >= 0.0:
            n_free += 1
            assert rectangle_clearance(footprint(s, y, suv.length_m, suv.width_m, road, psi), grown) > 0.0
    assert n_free > 500
    # beside the car at heading 0, the body may come within the stated bound of the buffer
    beside = 0.95 + BUFFER_M + suv.width_m / 2 + SUV_SIDE_BOUND_M
    for ds in np.linspace(-2.0, 2.0, 9):
        assert min(col.rows(node, 100.0 + ds, beside, 0.0, 0.0, 0.1)) >= 0.0
        assert min(col.rows(node, 100.0 + ds, -beside, 0.0, 0.0, 0.1)) >= 0.0


def test_ellipse_slot_reads_a_circle_slot_and_config_checks():
    """The log's ellipse value (COLLISION) reads a circle slot's semi-axes and per-node entries."""
    col = CircleCollision(3)
    car = Obstacle("car", 4.8, 1.9, 30.0, 1.0, -2.0)
    t = 0.1 * np.arange(6)
    slot, ell = col.unpack(col.parameters(car, 4.8, 1.9, 0.15, 5.0, t)), COLLISION.unpack(col.parameters(car, 4.8, 1.9, 0.15, 5.0, t))
    for key in ("dl", "dw", "active", "s", "y"):
        np.testing.assert_array_equal(slot[key], ell[key])
    assert isinstance(collision_model(PlannerConfig(collision="circles", collision_circles=3)), CircleCollision)
    assert collision_model(PlannerConfig(collision="ellipse")) is COLLISION
    for bad in ({"collision": "boxes"}, {"collision_circles": 0}, {"road_bound": "middle"}):
        with pytest.raises(InputError, match=next(iter(bad))):
            PlannerConfig(**bad)


#: The stated bound on the rectangle model's over-approximation beside the obstacle at heading 0
#: [m]: its margin plus the smoothing of |sin psi| on a slice's half-length, 0.021 m for the SUV
#: (docs/model.md, "The rectangle model").
RECTANGLE_SIDE_BOUND_M = 0.0215


def test_rectangle_super_ellipse_contains_the_minkowski_rectangle_at_heading_0(suv):
    """At heading 0 the forbidden set of the ego centre is the Minkowski sum of the two
    rectangles (half-sizes ao + ae, bo + be): its edge lies inside the super-ellipse, and the
    super-ellipse reaches no more than the stated bound beyond its long sides."""
    col = RectangleCollision()
    car = Obstacle("car", 4.8, 1.9, 0.0, 0.0)
    node = col.node(col.parameters(car, suv.length_m, suv.width_m, BUFFER_M, 0.0, [0.0]), 0)
    a, b = 2.4 + suv.length_m / 2, 0.95 + BUFFER_M + suv.width_m / 2
    t = np.linspace(-1.0, 1.0, 2001)
    edge = np.concatenate([np.column_stack([a * t, np.full_like(t, b)]), np.column_stack([np.full_like(t, a), b * t])])
    assert col.value(node, edge[:, 0], edge[:, 1], 0.0, 0.1).max() <= 1.0 + 1e-9
    assert RECTANGLE_SIDE_MARGIN_M <= RECTANGLE_SIDE_BOUND_M
    for ds in np.linspace(-2.0, 2.0, 9):  # beside the car, the bound out: free; well inside it: not
        for sign in (-1, 1):
            assert min(col.rows(node, ds, sign * (b + RECTANGLE_SIDE_BOUND_M), 0.0, 0.0, 0.1)) >= 0.0
            assert min(col.rows(node, ds, sign * (b + 0.5 * RECTANGLE_SIDE_MARGIN_M), 0.0, 0.0, 0.1)) < 0.0


def test_rectangle_rows_are_conservative_against_the_exact_rectangles(suv):
    """Random ego poses (headings up to 0.8 rad) around a car: whenever the rectangle row holds,
    the body's rectangle misses the car's grown laterally by the buffer (exact polygon test)."""
    rng = np.random.default_rng(7)
    road = StraightRoad(200.0)
    col = RectangleCollision()
    car = Obstacle("car", 4.8, 1.9, 100.0, 0.0)
    node = col.node(col.parameters(car, suv.length_m, suv.width_m, BUFFER_M, 0.0, [0.0]), 0)
    grown = footprint(100.0, 0.0, 4.8, 1.9 + 2 * BUFFER_M, road)
    n_free = 0
    for _ in range(4000):
        s, y, psi = 100.0 + rng.uniform(-12, 12), rng.uniform(-4.5, 4.5), rng.uniform(-0.8, 0.8)
        if min(col.rows(node, s, y, psi, 0.0, 0.1)) >= 0.0:
            n_free += 1
            assert rectangle_clearance(footprint(s, y, suv.length_m, suv.width_m, road, psi), grown) > 0.0
    assert n_free > 1000


def test_ellipse_slot_reads_a_rectangle_slot():
    """The log's ellipse value and the blocked-road check read a rectangle slot's heading-0
    semi-axes and per-node entries at the ellipse's places."""
    col = RectangleCollision()
    car = Obstacle("car", 4.8, 1.9, 30.0, 1.0, -2.0)
    t = 0.1 * np.arange(6)
    p = col.parameters(car, 4.5, 1.6, 0.15, 5.0, t)
    slot, ell = col.unpack(p), COLLISION.unpack(p[:COLLISION.slot_size(6)])
    for key in ("dl", "dw", "active", "s", "y"):
        np.testing.assert_array_equal(slot[key], ell[key])
    assert (slot["ao"], slot["bo"], slot["ae"], slot["be"]) == pytest.approx((2.4, 1.1, 2.25, 0.8))
    n = col.n_slices
    assert col.reach(p) == pytest.approx((slot["dl"] + (n - 1) * 2.25 / n, slot["dw"]))
    assert isinstance(collision_model(PlannerConfig(collision="rectangle")), RectangleCollision)
    assert col.inactive(6).size == col.slot_size(6) == p.size


def _lane_line(suv, gap_m: float, collision: str, road_bound: str) -> Scenario:
    """SUV in its lane at 12 m/s; a car (4.8 m x 1.9 m) parked on the lane line (y = 1.75 m)
    leaving ``gap_m`` to the right road edge and 1 m to the left one."""
    car = Obstacle("parked car", 4.8, 1.9, 45.0, 1.75)
    return Scenario(name="lane line", road=StraightRoad(200.0), y_ref_m=0.0, y_right_edge_m=0.8 - gap_m,
                    y_left_edge_m=2.7 + 1.0, ego_s0_m=0.0, ego_y0_m=0.0, ego_speed_mps=12.0, v_ref_mps=12.0,
                    obstacles=(car,), vehicle=suv, duration_s=7.0,
                    planner=PlannerConfig(collision=collision, road_bound=road_bound, max_obstacles=1),
                    solver=SolverOptions(max_cpu_time_s=1.0))


def _passed(log) -> bool:
    return log.outcome == OUTCOME_COMPLETED and log.rows[-1]["s"] > 45.0 + 10.0 and not log.collided


def test_circles_pass_a_car_on_the_lane_line_that_the_ellipse_stops_at(suv):
    circles = simulate(_lane_line(suv, 2.55, "circles", "corners"))
    assert _passed(circles), circles.outcome
    clear = min(r["clearance_0"] for r in circles.rows)
    assert clear >= BUFFER_M - 0.02  # the buffer is kept (to within the plant's tracking)
    y_right = min(r["y_e"] for r in circles.rows) - suv.width_m / 2
    assert y_right >= 0.8 - 2.55 - 0.02  # and the body stayed on the road
    ellipse = simulate(_lane_line(suv, 2.55, "ellipse", "centre"))
    assert ellipse.outcome == OUTCOME_STOPPED


def test_rectangle_passes_4_cm_beyond_the_buffer_where_circles_stop(suv):
    """The SUV between a car on the lane line and the road edge (body corners bounded exactly)
    with 4 cm more than its width and the car's buffer: the rectangle model (0.021 m over)
    drives through keeping the buffer and the road; six circles (0.13 m over) stop."""
    gap = suv.width_m + BUFFER_M + 0.04
    rect = simulate(_lane_line(suv, gap, "rectangle", "corners"))
    assert _passed(rect), rect.outcome
    assert min(r["clearance_0"] for r in rect.rows) >= BUFFER_M
    assert min(r["y_e"] for r in rect.rows) - suv.width_m / 2 >= 0.8 - gap
    circles = simulate(_lane_line(suv, gap, "circles", "corners"))
    assert circles.outcome == OUTCOME_STOPPED and not circles.collided


@pytest.mark.parametrize("gap_m", [1.9 + 2 * BUFFER_M - 0.05])
def test_a_gap_narrower_than_width_plus_two_buffers_is_not_passed(suv, gap_m):
    log = simulate(_lane_line(suv, gap_m, "circles", "corners"))
    assert not _passed(log)
    assert not log.collided
    assert log.outcome == OUTCOME_STOPPED


@pytest.mark.parametrize("collision", ["circles", "rectangle"])
@pytest.mark.parametrize("solver", ["fatrop", "opti", "rti", "sqp"])
def test_every_back_end_reaches_ipopts_optimum_with_body_rows_and_corner_rows(suv, solver, collision):
    """The circle or rectangle rows and the corner rows (hard) on every back end: IPOPT's optimum."""
    from ltplan.solvers import make_backend
    from test_solvers import _one_solve_problem

    prob, p, states, inputs, bounds = _one_solve_problem(suv, collision=collision, road_bound="corners")
    mod = prob.model
    ref, _ = make_backend(prob, SolverOptions()).solve(p, states, inputs, bounds)
    assert ref.success
    assert ref.states[:, mod.ix("y_e")].max() > 1.0  # it swerved round the car
    # (the paper-style MX graph is slow on a loaded machine: no time limit to speak of here)
    plan, _ = make_backend(prob, SolverOptions(solver=solver, max_cpu_time_s=120.0)).solve(p, states, inputs, bounds)
    assert plan.success, plan.status
    assert plan.cost == pytest.approx(ref.cost, rel=1e-5, abs=1e-8)
    np.testing.assert_allclose(plan.inputs[0] / prob.u_scale, ref.inputs[0] / prob.u_scale, atol=1e-4)
