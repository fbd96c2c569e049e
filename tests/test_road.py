"""Tests for ltplan.road: closed-form geometry, Frenet round trips, spline curvature."""

import math

import numpy as np
import pytest

from ltplan.errors import InputError
from ltplan.road import Segment, SegmentRoad, SplineRoad, StraightRoad


@pytest.fixture(scope="module")
def curve150():
    return SegmentRoad.curve(150.0, 200.0, 50.0, 50.0, left=True)


def test_straight_point_and_heading():
    road = StraightRoad(100.0, x0_m=1.0, y0_m=2.0, heading_rad=math.pi / 6)
    x, y = road.point(10.0)
    assert x == pytest.approx(1.0 + 10.0 * math.sqrt(3) / 2, abs=1e-12)
    assert y == pytest.approx(2.0 + 5.0, abs=1e-12)
    assert road.heading(40.0) == pytest.approx(math.pi / 6)
    assert road.kappa(40.0) == 0.0
    assert road.length_m == 100.0
    # lateral offset 2 m to the left of s = 0 -> (1 - 2 sin30, 2 + 2 cos30)
    x, y = road.to_cartesian(0.0, 2.0)
    assert (x, y) == pytest.approx((0.0, 2.0 + math.sqrt(3)), abs=1e-12)


def test_quarter_circle_end_point():
    r = 40.0
    road = SegmentRoad([Segment(math.pi / 2 * r, 1.0 / r)])
    assert road.point(road.length_m) == pytest.approx((r, r), abs=1e-9)
    assert road.heading(road.length_m) == pytest.approx(math.pi / 2)
    # half-way: (R sin45, R (1 - cos45)); right turn mirrors y
    assert road.point(math.pi / 4 * r) == pytest.approx(
        (r / math.sqrt(2), r * (1 - 1 / math.sqrt(2))), abs=1e-9)
    # past the ends of the arc: straight along the end tangents, zero curvature
    assert road.point(road.length_m + 5.0) == pytest.approx((r, r + 5.0), abs=1e-9)
    assert road.point(-5.0) == pytest.approx((-5.0, 0.0), abs=1e-12)
    np.testing.assert_array_equal(road.kappa([-5.0, 0.0, road.length_m, road.length_m + 5.0]),
                                  [0.0, 1.0 / r, 1.0 / r, 0.0])
    assert road.to_frenet(r + 2.0, r + 5.0) == pytest.approx((road.length_m + 5.0, -2.0))
    right = SegmentRoad([Segment(math.pi / 2 * r, -1.0 / r)])
    assert right.point(right.length_m) == pytest.approx((r, -r), abs=1e-9)


def test_segments_chain_and_extrapolate(curve150):
    r, arc = 150.0, 200.0
    assert curve150.length_m == pytest.approx(300.0)
    phi = arc / r
    # arc end (from centre (50, 150)), then 50 m straight along heading phi
    xe, ye = 50.0 + r * math.sin(phi), r * (1 - math.cos(phi))
    assert curve150.point(250.0) == pytest.approx((xe, ye), abs=1e-9)
    assert curve150.point(300.0) == pytest.approx(
        (xe + 50 * math.cos(phi), ye + 50 * math.sin(phi)), abs=1e-9)
    # beyond the ends: straight along the end tangents, zero curvature
    assert curve150.point(-10.0) == pytest.approx((-10.0, 0.0), abs=1e-12)
    assert curve150.point(320.0) == pytest.approx(
        (xe + 70 * math.cos(phi), ye + 70 * math.sin(phi)), abs=1e-9)
    assert curve150.kappa(320.0) == 0.0 and curve150.heading(320.0) == pytest.approx(phi)


def test_arc_curvature(curve150):
    s = np.array([0.0, 49.0, 51.0, 150.0, 249.0, 251.0, 300.0])
    expected = np.array([0, 0, 1 / 150, 1 / 150, 1 / 150, 0, 0])
    np.testing.assert_allclose(curve150.kappa(s), expected, rtol=0, atol=1e-15)
    assert curve150.kappa_max_abs == pytest.approx(1 / 150)
    right = SegmentRoad.curve(150.0, 100.0, 0.0, 0.0, left=False)
    assert right.kappa(50.0) == pytest.approx(-1 / 150)
    assert len(right.segments) == 1


def _round_trips(road, s, y_e):
    x, y = road.to_cartesian(s, y_e)
    s2, y2 = road.to_frenet(x, y)
    assert np.max(np.abs(s2 - s)) < 1e-6
    assert np.max(np.abs(y2 - y_e)) < 1e-6
    # and Cartesian -> Frenet -> Cartesian
    x2, y2c = road.to_cartesian(s2, y2)
    assert np.max(np.hypot(x2 - x, y2c - y)) < 1e-6


def test_frenet_round_trip_curve(curve150):
    rng = np.random.default_rng(0)
    s = rng.uniform(0.0, curve150.length_m, 500)
    y_e = rng.uniform(-5.0, 5.0, 500)
    _round_trips(curve150, s, y_e)
    # joins, ends and past the ends
    s = np.array([0.0, 50.0, 250.0, 300.0, -20.0, 330.0])
    _round_trips(curve150, s, np.array([5.0, -5.0, 5.0, -5.0, 3.0, -3.0]))


def test_frenet_scalar_and_shape(curve150):
    s, y_e = curve150.to_frenet(*curve150.to_cartesian(123.0, -2.5))
    assert isinstance(s, float) and s == pytest.approx(123.0, abs=1e-9)
    assert y_e == pytest.approx(-2.5, abs=1e-9)
    grid_s, grid_y = np.meshgrid(np.linspace(10, 290, 4), np.linspace(-5, 5, 3))
    out_s, out_y = curve150.to_frenet(*curve150.to_cartesian(grid_s, grid_y))
    assert out_s.shape == (3, 4)
    np.testing.assert_allclose(out_s, grid_s, atol=1e-6)
    x, y, h = curve150.to_cartesian(100.0, 0.0, 0.1)
    assert h == pytest.approx(50.0 / 150.0 + 0.1)


def test_frenet_point_on_circle_centre_side():
    # a point 5 m inside a 150 m arc: s from the angle, y_e = +5 m
    road = SegmentRoad([Segment(300.0, 1 / 150)])
    ang = 1.0
    x, y = 145.0 * math.sin(ang), 150.0 - 145.0 * math.cos(ang)
    s, y_e = road.to_frenet(x, y)
    assert s == pytest.approx(150.0 * ang, abs=1e-9)
    assert y_e == pytest.approx(5.0, abs=1e-9)


@pytest.fixture(scope="module")
def circle_spline():
    ang = np.linspace(-0.5, math.pi + 0.5, 30)  # a bit over half a circle, R = 100 m
    return SplineRoad(100.0 * np.sin(ang), 100.0 * (1 - np.cos(ang)))


def test_spline_circle_curvature(circle_spline):
    road = circle_spline
    assert road.length_m == pytest.approx(100.0 * (math.pi + 1.0), rel=1e-3)
    s = np.linspace(0.1 * road.length_m, 0.9 * road.length_m, 400)
    np.testing.assert_allclose(road.kappa(s), 0.01, rtol=0.02)
    # s is arc length: |dp/ds| = 1
    x, y = road.point(s)
    step = np.hypot(np.diff(x), np.diff(y)) / np.diff(s)
    np.testing.assert_allclose(step, 1.0, atol=1e-4)
    # heading agrees with the circle tangent (point at angle a has heading a)
    x, y = road.point(road.length_m / 2)
    a = math.atan2(x, 100.0 - y)
    assert road.heading(road.length_m / 2) == pytest.approx(a, abs=1e-3)


def test_spline_round_trip(circle_spline):
    rng = np.random.default_rng(1)
    s = rng.uniform(0.0, circle_spline.length_m, 300)
    y_e = rng.uniform(-5.0, 5.0, 300)
    _round_trips(circle_spline, s, y_e)


def test_spline_kappa_continuous():
    # irregular, curvy points. Halving the sample spacing must halve the largest jump of
    # kappa between adjacent samples (continuous kappa; a jump would not shrink), quarter
    # the largest second difference (continuous dkappa/ds) and divide the third by 8 (C2).
    rng = np.random.default_rng(2)
    x = np.cumsum(rng.uniform(15.0, 30.0, 12))
    y = 10.0 * np.sin(x / 40.0) + rng.uniform(-2.0, 2.0, 12)
    road = SplineRoad(x, y)
    diffs = []
    for n in (20001, 40001):
        k = road.kappa(np.linspace(0.0, road.length_m, n))
        diffs.append([np.max(np.abs(np.diff(k, order))) for order in (1, 2, 3)])
    assert np.ptp(k) > 0.02  # the test path really curves
    (d1, d2, d3), (f1, f2, f3) = diffs
    assert d1 < 1e-3 * np.ptp(k)
    assert f1 / d1 == pytest.approx(0.5, abs=0.05)
    assert f2 / d2 == pytest.approx(0.25, abs=0.05)
    assert f3 / d3 < 0.2
    # heading is continuous (unwrapped), also through +-pi
    ang = np.linspace(0.0, 1.8 * math.pi, 40)
    loop = SplineRoad(50 * np.sin(ang), 50 * (1 - np.cos(ang)))
    h = loop.heading(np.linspace(0, loop.length_m, 5000))
    assert np.max(np.abs(np.diff(h))) < 0.01 and h[-1] > 4.0


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda: StraightRoad(0.0), "length_m"),
        (lambda: StraightRoad(-1.0), "length_m"),
        (lambda: StraightRoad(10.0, x0_m=float("nan")), "x0_m"),
        (lambda: Segment(5.0, float("inf")), "curvature_1pm"),
        (lambda: SegmentRoad([]), "segments"),
        (lambda: SegmentRoad.curve(0.0, 10.0, 1.0, 1.0), "radius_m"),
        (lambda: SegmentRoad.curve(10.0, -10.0, 1.0, 1.0), "arc_length_m"),
        (lambda: SegmentRoad.curve(10.0, 10.0, -1.0, 1.0), "lead_in_m"),
        (lambda: SegmentRoad.curve(10.0, 10.0, 1.0, float("nan")), "lead_out_m"),
        (lambda: SplineRoad([0, 1, 2, 3, 4], [0, 0, 0, 0, 0]), "x_points"),
        (lambda: SplineRoad([0, 1, 2, 3, 4, 5], [0, 0, 0, 0, 0]), "y_points"),
        (lambda: SplineRoad([0, 1, 2, 3, 4, np.nan], [0] * 6), "x_points"),
        (lambda: SplineRoad([0, 1, 1, 3, 4, 5], [0, 0, 0, 1, 1, 1]), "x_points"),
        (lambda: SplineRoad(range(6), [0] * 6, smoothing=-1.0), "smoothing"),
    ],
)
def test_invalid_arguments(make, field):
    with pytest.raises(InputError) as info:
        make()
    assert info.value.field == field
    assert field in str(info.value)
