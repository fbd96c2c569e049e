"""Tests for ltplan.obstacles: prediction (eqs. 10-11), ellipse sizes, footprints, clearance."""

import math

import casadi as ca
import numpy as np
import pytest

from ltplan.errors import InputError
from ltplan.obstacles import Obstacle, ellipse_semi_axes, footprint, rectangle_clearance
from ltplan.road import Segment, SegmentRoad, StraightRoad

OBS = Obstacle("car", 4.8, 1.9, s0_m=10.0, y0_m=-1.0, v_t_mps=5.0, v_n_mps=0.5,
               a_t_mps2=-1.0, a_n_mps2=0.2)
# hand values: s = 10 + 5 t - t^2 / 2, y = -1 + 0.5 t + 0.1 t^2
HAND = [(0.0, 10.0, -1.0), (0.5, 12.375, -0.725), (2.0, 18.0, 0.4), (4.0, 22.0, 2.6)]


@pytest.mark.parametrize("t, s, y", HAND)
def test_predict_hand_values(t, s, y):
    assert OBS.predict(t) == pytest.approx((s, y), abs=1e-12)


def test_predict_numpy_array():
    t = np.array([h[0] for h in HAND])
    s, y = OBS.predict(t)
    np.testing.assert_allclose(s, [h[1] for h in HAND], atol=1e-12)
    np.testing.assert_allclose(y, [h[2] for h in HAND], atol=1e-12)
    s, _ = OBS.predict([0.0, 2.0])
    np.testing.assert_allclose(s, [10.0, 18.0])


@pytest.mark.parametrize("sym", [ca.SX, ca.MX])
def test_predict_casadi(sym):
    t = sym.sym("t")
    s, y = OBS.predict(t)
    f = ca.Function("f", [t], [s, y])
    for t_val, s_val, y_val in HAND:
        s_out, y_out = f(t_val)
        assert float(s_out) == pytest.approx(s_val, abs=1e-12)
        assert float(y_out) == pytest.approx(y_val, abs=1e-12)
    # derivative is the velocity: ds/dt = 5 - t at t = 2 -> 3
    ds = ca.Function("ds", [t], [ca.jacobian(s, t)])
    assert float(ds(2.0)) == pytest.approx(3.0)


def test_at_advances_state():
    o = OBS.at(2.0)
    assert (o.s0_m, o.y0_m) == pytest.approx((18.0, 0.4))
    assert (o.v_t_mps, o.v_n_mps) == pytest.approx((3.0, 0.9))
    assert (o.a_t_mps2, o.a_n_mps2, o.name, o.length_m, o.width_m) == (-1.0, 0.2, "car", 4.8, 1.9)
    assert OBS.s0_m == 10.0  # frozen original unchanged


def test_at_composition():
    a = OBS.at(1.3).at(2.2)
    b = OBS.at(3.5)
    for field in ("s0_m", "y0_m", "v_t_mps", "v_n_mps", "a_t_mps2", "a_n_mps2"):
        assert getattr(a, field) == pytest.approx(getattr(b, field), abs=1e-12)
    assert OBS.at(1.3).predict(2.2) == pytest.approx(OBS.predict(3.5), abs=1e-12)


def test_ellipse_semi_axes_hand_values():
    dl, dw = ellipse_semi_axes(4.8, 1.9, 4.8, 1.9, y_buffer_m=0.15)
    assert dl == pytest.approx(math.sqrt(2) * 4.8) and dl == pytest.approx(6.788, abs=5e-4)
    assert dw == pytest.approx(math.sqrt(2) * 2.05) and dw == pytest.approx(2.899, abs=5e-4)
    dl, dw = ellipse_semi_axes(4.0, 2.0, 6.0, 3.0, y_buffer_m=0.0)
    assert (dl, dw) == pytest.approx((5.0 * math.sqrt(2), 2.5 * math.sqrt(2)))
    # the ellipse encloses the corner (Dl, Dw) of the combined rectangle exactly
    assert (4.8 / 6.788) ** 2 + (2.05 / 2.899) ** 2 == pytest.approx(1.0, abs=1e-3)


def test_footprint_straight_and_curve():
    fp = footprint(10.0, 1.0, 4.0, 2.0, StraightRoad(50.0))
    np.testing.assert_allclose(fp, [[12, 0], [12, 2], [8, 2], [8, 0]], atol=1e-12)
    r = 40.0
    quarter = SegmentRoad([Segment(math.pi / 2 * r, 1 / r)])
    fp = footprint(quarter.length_m, 0.0, 4.0, 2.0, quarter)  # centre (40, 40), heading 90 deg
    np.testing.assert_allclose(fp, [[41, 42], [39, 42], [39, 38], [41, 38]], atol=1e-9)
    fp = footprint(0.0, 0.0, 4.0, 2.0, quarter, heading_offset=math.pi / 2)
    np.testing.assert_allclose(fp, [[1, 2], [-1, 2], [-1, -2], [1, -2]], atol=1e-9)


def _box(cx, cy, length, width, angle=0.0):
    local = 0.5 * np.array([[length, -width], [length, width], [-length, width],
                            [-length, -width]])
    c, s = math.cos(angle), math.sin(angle)
    return np.column_stack([cx + c * local[:, 0] - s * local[:, 1],
                            cy + s * local[:, 0] + c * local[:, 1]])


A = _box(0.0, 0.0, 4.0, 2.0)  # x in [-2, 2], y in [-1, 1]


@pytest.mark.parametrize(
    "other, distance",
    [
        (_box(3.0, 0.5, 4.0, 2.0), 0.0),  # overlapping
        (_box(0.5, 0.0, 1.0, 0.5), 0.0),  # contained
        (_box(4.0, 0.0, 4.0, 2.0), 0.0),  # touching edges
        (_box(7.0, 0.0, 4.0, 2.0), 3.0),  # side by side
        (_box(0.0, 4.0, 4.0, 2.0), 2.0),  # above
        (_box(7.0, 5.0, 4.0, 2.0), math.sqrt(18.0)),  # corner (2, 1) to corner (5, 4)
        (_box(5.0, 0.0, 2.0, 2.0, math.pi / 4), 3.0 - math.sqrt(2.0)),  # vertex to edge
    ],
)
def test_rectangle_clearance(other, distance):
    assert rectangle_clearance(A, other) == pytest.approx(distance, abs=1e-12)
    assert rectangle_clearance(other, A) == pytest.approx(distance, abs=1e-12)


def test_clearance_needs_diagonal_axis():
    # bounding boxes overlap; only the 45 deg edge normal of the diamond separates them
    square = _box(0.0, 0.0, 2.0, 2.0)
    diamond = np.array([[0.7, 2.2], [2.2, 0.7], [3.7, 2.2], [2.2, 3.7]])
    assert rectangle_clearance(square, diamond) == pytest.approx(0.9 / math.sqrt(2.0))
    assert rectangle_clearance(square, diamond - 0.5) == 0.0


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda: Obstacle("x", 0.0, 1.9, 0.0, 0.0), "length_m"),
        (lambda: Obstacle("x", 4.8, -1.0, 0.0, 0.0), "width_m"),
        (lambda: Obstacle("x", 4.8, 1.9, float("nan"), 0.0), "s0_m"),
        (lambda: Obstacle("x", 4.8, 1.9, 0.0, 0.0, v_t_mps=float("inf")), "v_t_mps"),
        (lambda: Obstacle("x", 4.8, 1.9, 0.0, 0.0, a_n_mps2="fast"), "a_n_mps2"),
        (lambda: Obstacle(3, 4.8, 1.9, 0.0, 0.0), "name"),
        (lambda: OBS.at(float("nan")), "t"),
        (lambda: ellipse_semi_axes(4.8, 1.9, 0.0, 1.9), "obs_length_m"),
        (lambda: ellipse_semi_axes(4.8, 1.9, 4.8, 1.9, y_buffer_m=-0.1), "y_buffer_m"),
        (lambda: rectangle_clearance(np.zeros((4, 3)), A), "corners_a"),
        (lambda: rectangle_clearance(A, [[0, 0], [1, np.nan], [1, 1]]), "corners_b"),
    ],
)
def test_invalid_arguments(make, field):
    with pytest.raises(InputError) as info:
        make()
    assert info.value.field == field
