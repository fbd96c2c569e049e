"""Reference paths and the Frenet frame on them.

A :class:`Road` is a planar reference path parametrised by arc length ``s`` [m] on
``[0, length_m]``. Axes follow ISO 8855 (x forward, y left, heading counter-clockwise
positive). The Frenet coordinates of a point are the arc length ``s`` of its foot point on
the path and the lateral offset ``y_e`` [m], positive to the left; the curvature ``kappa(s)``
[1/m] is positive for a left turn. The frame is regular where ``1 - kappa * y_e > 0``.

Beyond its ends a road is extended straight along the end tangent (``kappa = 0`` there),
because the planners look ahead past the end of the path.

All numeric methods accept scalars or numpy arrays of ``s`` (broadcast against the other
arguments) and return numpy values of the broadcast shape (``numpy.float64`` for scalars).

Concrete paths: :class:`StraightRoad`, :class:`SegmentRoad` (constant-curvature pieces in
closed form) and :class:`SplineRoad` (smoothed spline through points).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike
from scipy.interpolate import CubicSpline, splev, splprep
from scipy.spatial import cKDTree

from .errors import InputError

__all__ = ["Road", "Segment", "SegmentRoad", "StraightRoad", "SplineRoad"]


def _out(a: np.ndarray):
    """Return ``a`` unchanged, or a ``numpy.float64`` for a 0-d array."""
    return a[()] if a.ndim == 0 else a


def _finite(field: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError("", field, "must be a number", value) from None
    if not math.isfinite(v):
        raise InputError("", field, "must be finite", value)
    return v


def _positive(field: str, value: float) -> float:
    v = _finite(field, value)
    if v <= 0.0:
        raise InputError("", field, "must be positive", value)
    return v


class Road:
    """Base class of reference paths parametrised by arc length.

    Subclasses set ``self._length`` [m] and ``self._kappa_max`` [1/m] and implement
    :meth:`_eval` for ``s`` inside ``[0, length_m]``; this class adds the straight
    extrapolation beyond the ends and the Frenet transformations.
    """

    _length: float
    _kappa_max: float
    _table: tuple[np.ndarray, float, cKDTree] | None = None

    # -- to be provided by subclasses --------------------------------------------------
    def _eval(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(x, y, heading, kappa)`` for ``s`` in ``[0, length_m]``."""
        raise NotImplementedError

    # -- public API ----------------------------------------------------------------------
    @property
    def length_m(self) -> float:
        """Path length [m]."""
        return self._length

    @property
    def kappa_max_abs(self) -> float:
        """Largest absolute curvature on ``[0, length_m]`` [1/m]."""
        return self._kappa_max

    def kappa(self, s: ArrayLike):
        """Curvature at arc length ``s`` [m] -> [1/m] (left turn positive, 0 beyond the ends)."""
        return _out(self._state(s)[3])

    def heading(self, s: ArrayLike):
        """Path heading at arc length ``s`` [m] -> [rad] (counter-clockwise from the x axis)."""
        return _out(self._state(s)[2])

    def point(self, s: ArrayLike):
        """Path point at arc length ``s`` [m] -> ``(x, y)`` [m]."""
        x, y, _, _ = self._state(s)
        return _out(x), _out(y)

    def to_cartesian(self, s: ArrayLike, y_e: ArrayLike, psi_e: ArrayLike | None = None):
        """Frenet -> Cartesian.

        Parameters
        ----------
        s : arc length of the foot point [m].
        y_e : lateral offset, left positive [m].
        psi_e : optional heading relative to the path [rad].

        Returns
        -------
        ``(x, y)`` [m], or ``(x, y, heading)`` with ``heading = heading(s) + psi_e`` [rad]
        when ``psi_e`` is given.
        """
        s, y_e = np.broadcast_arrays(np.asarray(s, float), np.asarray(y_e, float))
        xc, yc, th, _ = self._state(s)
        x = xc - y_e * np.sin(th)
        y = yc + y_e * np.cos(th)
        if psi_e is None:
            return _out(x), _out(y)
        return _out(x), _out(y), _out(th + np.asarray(psi_e, float))

    def to_frenet(self, x: ArrayLike, y: ArrayLike):
        """Cartesian -> Frenet by nearest-point projection.

        A nearest sample of a table of path points (spacing at most 0.5 m and
        ``0.1 / kappa_max_abs``) is refined by safeguarded Newton iterations on
        ``d/ds |p - c(s)|^2 / 2 = 0``; the step is ``(p - c) . t / (1 - kappa * y_e)``.
        Points past the ends project onto the straight extensions (``s < 0`` or
        ``s > length_m``).

        The projection is unique, and found, only for points within ``1 / |kappa|`` of the
        path (``1 - kappa * y_e > 0``) and nearer to the path there than to any other part
        of it; this is assumed, not checked.

        Parameters
        ----------
        x, y : Cartesian position [m] (scalars or arrays, broadcast).

        Returns
        -------
        ``(s, y_e)`` [m].
        """
        px, py = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        shape = px.shape
        px, py = px.ravel(), py.ravel()
        s_tab, h, tree = self._frenet_table()
        _, idx = tree.query(np.column_stack([px, py]))
        s = s_tab[idx]
        lo = np.where(idx == 0, -np.inf, s - h)
        hi = np.where(idx == len(s_tab) - 1, np.inf, s + h)
        tol = 1e-12 * max(1.0, self._length)
        for _ in range(60):
            xc, yc, th, k = self._state(s)
            dx, dy = px - xc, py - yc
            along = dx * np.cos(th) + dy * np.sin(th)
            y_e = dy * np.cos(th) - dx * np.sin(th)
            s_new = np.clip(s + along / np.maximum(1.0 - k * y_e, 0.1), lo, hi)
            done = np.max(np.abs(s_new - s), initial=0.0) <= tol
            s = s_new
            if done:
                break
        xc, yc, th, _ = self._state(s)
        y_e = (py - yc) * np.cos(th) - (px - xc) * np.sin(th)
        return _out(s.reshape(shape)), _out(y_e.reshape(shape))

    # -- internals -------------------------------------------------------------------------
    def _state(self, s: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(x, y, heading, kappa)`` at any ``s``, extended straight beyond the ends."""
        s = np.asarray(s, float)
        sc = np.clip(s, 0.0, self._length)
        x, y, th, k = self._eval(sc)
        d = s - sc
        return x + d * np.cos(th), y + d * np.sin(th), th, np.where(d == 0.0, k, 0.0)

    def _frenet_table(self) -> tuple[np.ndarray, float, cKDTree]:
        if self._table is None:
            h = 0.5 if self._kappa_max <= 0.0 else min(0.5, 0.1 / self._kappa_max)
            n = int(min(max(math.ceil(self._length / h), 1), 1_000_000)) + 1
            s_tab = np.linspace(0.0, self._length, n)
            x, y, _, _ = self._eval(s_tab)
            self._table = (s_tab, self._length / (n - 1), cKDTree(np.column_stack([x, y])))
        return self._table


@dataclass(frozen=True)
class Segment:
    """A constant-curvature piece of a :class:`SegmentRoad`.

    Parameters
    ----------
    length_m : arc length [m], positive.
    curvature_1pm : curvature [1/m], left turn positive; 0 for a straight.
    """

    length_m: float
    curvature_1pm: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "length_m", _positive("length_m", self.length_m))
        object.__setattr__(self, "curvature_1pm", _finite("curvature_1pm", self.curvature_1pm))


class SegmentRoad(Road):
    """Path made of straights and circular arcs, evaluated in closed form.

    Parameters
    ----------
    segments : the pieces in order (at least one).
    x0_m, y0_m : start point [m].
    heading_rad : start heading [rad].
    """

    def __init__(self, segments: Sequence[Segment], x0_m: float = 0.0, y0_m: float = 0.0,
                 heading_rad: float = 0.0):
        segments = tuple(segments)
        if not segments:
            raise InputError("", "segments", "must contain at least one segment")
        if not all(isinstance(seg, Segment) for seg in segments):
            raise InputError("", "segments", "must all be Segment instances")
        self.segments = segments
        lengths = np.array([seg.length_m for seg in segments])
        self._k = np.array([seg.curvature_1pm for seg in segments])
        self._s0 = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
        self._length = float(np.sum(lengths))
        self._kappa_max = float(np.max(np.abs(self._k)))
        # start pose of every segment, chained in closed form
        x0 = np.empty(len(segments))
        y0 = np.empty(len(segments))
        th0 = np.empty(len(segments))
        x, y, th = (_finite("x0_m", x0_m), _finite("y0_m", y0_m),
                    _finite("heading_rad", heading_rad))
        for i, (length, k) in enumerate(zip(lengths, self._k)):
            x0[i], y0[i], th0[i] = x, y, th
            x, y, th = _arc(x, y, th, k, length)
        self._x0, self._y0, self._th0 = x0, y0, th0

    @classmethod
    def curve(cls, radius_m: float, arc_length_m: float, lead_in_m: float, lead_out_m: float,
              left: bool = True) -> "SegmentRoad":
        """Straight - arc - straight, starting at the origin with heading 0.

        Parameters
        ----------
        radius_m : arc radius [m], positive.
        arc_length_m : arc length of the curve [m], positive.
        lead_in_m, lead_out_m : lengths of the straights before and after [m], >= 0.
        left : turn direction (left = positive curvature).
        """
        r = _positive("radius_m", radius_m)
        arc = _positive("arc_length_m", arc_length_m)
        lead = {}
        for name, value in (("lead_in_m", lead_in_m), ("lead_out_m", lead_out_m)):
            lead[name] = _finite(name, value)
            if lead[name] < 0.0:
                raise InputError("", name, "must be non-negative", value)
        pieces = [Segment(lead["lead_in_m"])] if lead["lead_in_m"] > 0 else []
        pieces.append(Segment(arc, (1.0 if left else -1.0) / r))
        if lead["lead_out_m"] > 0:
            pieces.append(Segment(lead["lead_out_m"]))
        return cls(pieces)

    def _eval(self, s):
        i = np.clip(np.searchsorted(self._s0, s, side="right") - 1, 0, len(self._s0) - 1)
        u = s - self._s0[i]
        x, y, th = _arc(self._x0[i], self._y0[i], self._th0[i], self._k[i], u)
        return x, y, th, self._k[i]


def _arc(x, y, th, k, u):
    """Pose after arc length ``u`` on a constant-curvature arc from pose ``(x, y, th)``.

    Uses the chord form ``chord = u * sinc(k u / 2)`` at angle ``th + k u / 2``, which is
    exact for arcs and reduces to a straight line for ``k = 0`` without cancellation.
    """
    half = 0.5 * k * u
    chord = u * np.sinc(half / np.pi)
    return x + chord * np.cos(th + half), y + chord * np.sin(th + half), th + k * u


class StraightRoad(SegmentRoad):
    """Straight path of ``length_m`` [m] from ``(x0_m, y0_m)`` [m] with heading ``heading_rad``."""

    def __init__(self, length_m: float, x0_m: float = 0.0, y0_m: float = 0.0,
                 heading_rad: float = 0.0):
        super().__init__([Segment(length_m, 0.0)], x0_m, y0_m, heading_rad)


class SplineRoad(Road):
    """Smooth path through points: a parametric quintic spline reparametrised by arc length.

    A quintic (``k = 5``) spline is C4 in its parameter, so the curvature
    ``(x' y'' - y' x'') / |c'|^3`` is C2 (a cubic would give only C0 curvature, with kinks
    in ``dkappa/ds`` at the knots). Smooth curvature matters because the planners
    differentiate the Frenet dynamics, which contain ``kappa(s)``.

    The spline parameter ``u`` is tabulated densely against arc length (5-point
    Gauss-Legendre quadrature of ``|c'(u)|``) and ``u(s)`` is interpolated by a cubic
    spline; position, heading and curvature are then evaluated on the spline itself at
    ``u(s)``, so they are mutually consistent and ``kappa(s)`` is continuous.

    Parameters
    ----------
    x_points, y_points : path points [m], at least 6, finite, no two consecutive equal.
    smoothing : FITPACK smoothing factor ``s`` of :func:`scipy.interpolate.splprep`
        [m^2, sum of squared residuals]; 0 interpolates the points.
    """

    DEGREE = 5

    def __init__(self, x_points: ArrayLike, y_points: ArrayLike, smoothing: float = 0.0):
        x = np.asarray(x_points, float)
        y = np.asarray(y_points, float)
        for name, a in (("x_points", x), ("y_points", y)):
            if a.ndim != 1:
                raise InputError("", name, "must be a 1-D sequence")
            if a.size < self.DEGREE + 1:
                raise InputError("", name, f"needs at least {self.DEGREE + 1} points", a.size)
            if not np.all(np.isfinite(a)):
                raise InputError("", name, "must be finite")
        if x.size != y.size:
            raise InputError("", "y_points", f"must have as many points as x_points ({x.size})",
                             y.size)
        gaps = np.hypot(np.diff(x), np.diff(y))
        if np.any(gaps <= 1e-9 * max(1.0, float(np.max(gaps)))):
            i = int(np.argmin(gaps))
            raise InputError("", "x_points", f"points {i} and {i + 1} coincide")
        smoothing = _finite("smoothing", smoothing)
        if smoothing < 0.0:
            raise InputError("", "smoothing", "must be non-negative", smoothing)
        self._tck, _ = splprep([x, y], s=smoothing, k=self.DEGREE)

        # arc length s(u) on a dense grid, 5-point Gauss-Legendre per interval
        u_nodes = np.linspace(0.0, 1.0, max(2000, 50 * x.size) + 1)
        gx, gw = np.polynomial.legendre.leggauss(5)
        a, b = u_nodes[:-1, None], u_nodes[1:, None]
        uq = (0.5 * (a + b) + 0.5 * (b - a) * gx).ravel()
        speed = np.hypot(*splev(uq, self._tck, der=1)).reshape(-1, 5)
        if np.min(speed) <= 1e-9 * np.max(speed):
            raise InputError("", "smoothing", "spline has a cusp; reduce smoothing", smoothing)
        ds = 0.5 * (b - a).ravel() * (speed @ gw)
        s_nodes = np.concatenate([[0.0], np.cumsum(ds)])
        self._length = float(s_nodes[-1])
        self._u_of_s = CubicSpline(s_nodes, u_nodes)
        self._kappa_max = float(np.max(np.abs(self._curvature(uq))))
        # continuous (unwrapped) heading reference, to remove the 2 pi jumps of arctan2
        self._u_nodes = u_nodes
        self._th_nodes = np.unwrap(np.arctan2(*splev(u_nodes, self._tck, der=1)[::-1]))

    def _curvature(self, u):
        dx, dy = splev(u, self._tck, der=1)
        ddx, ddy = splev(u, self._tck, der=2)
        return (dx * ddy - dy * ddx) / np.hypot(dx, dy) ** 3

    def _eval(self, s):
        u = np.clip(self._u_of_s(s), 0.0, 1.0)
        x, y = splev(u, self._tck)
        dx, dy = splev(u, self._tck, der=1)
        th = np.arctan2(dy, dx)
        th_ref = np.interp(u, self._u_nodes, self._th_nodes)
        th = th + 2.0 * np.pi * np.round((th_ref - th) / (2.0 * np.pi))
        return np.asarray(x), np.asarray(y), th, np.asarray(self._curvature(u))
