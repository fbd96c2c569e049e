"""Obstacles in Frenet coordinates, their prediction, and footprint geometry.

An obstacle is a rectangle aligned with the reference path, moving with constant
acceleration in Frenet coordinates (tangential ``s`` [m] and lateral ``y`` [m], left
positive); one that brakes along the path comes to rest and stays there. The planners keep the ego vehicle outside an ellipse around each predicted
obstacle position ``(s_o, y_o)``::

    ((y_e - y_o) / Dw)^2 + ((s - s_o) / Dl)^2 >= 1,   Dl = dl_ss + T_s * zeta_CA,

with the steady semi-axes ``(dl_ss, Dw)`` from :func:`ellipse_semi_axes` (``T_s`` is a
time gap and ``zeta_CA`` the relevant speed; both belong to the planner).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .errors import InputError

__all__ = ["Obstacle", "TrajectoryObstacle", "ellipse_semi_axes", "ellipse_value", "footprint", "predict_centre", "rectangle_clearance",
           "stop_time"]


def stop_time(v, a):
    """Time [s] at which constant acceleration ``a`` brings velocity ``v`` to rest: ``-v / a``
    when ``a`` opposes ``v``, else infinite (numbers or numpy arrays)."""
    v, a = np.asarray(v, dtype=float), np.asarray(a, dtype=float)
    opposed = v * a < 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(opposed, -v / np.where(opposed, a, 1.0), np.inf)
    return float(out) if out.ndim == 0 else out


def _until(t, t_stop):
    """``min(t, t_stop)`` for a number, a numpy array or a casadi expression ``t``."""
    if isinstance(t, (ca.SX, ca.MX, ca.DM)):
        return t if not np.isfinite(t_stop) else ca.fmin(t, t_stop)
    return np.minimum(t, t_stop) if isinstance(t, np.ndarray) else min(t, t_stop)


def predict_centre(s0, y0, v_t, v_n, a_t, a_n, t):
    """Predicted centre ``(s, y)`` [m] at time ``t`` [s] (paper eqs. 10-11, braking to rest).

    ``s = s0 + v_t tau + a_t tau^2 / 2`` with ``tau = min(t, t_stop)``: a tangential
    acceleration that opposes ``v_t`` brakes the obstacle to rest at ``t_stop = -v_t / a_t``
    (:func:`stop_time`) and it stays there (a braking car does not drive backwards). The lateral
    motion is eqs. 10-11 as they stand, ``y = y0 + v_n t + a_n t^2 / 2``: a lateral acceleration
    against the lateral velocity is how a lane change turns back, so it is not stopped.
    ``v_t``, ``a_t`` are numbers; ``t`` (and the rest) may be numbers, numpy arrays or casadi
    SX/MX expressions: the NLP, the planner's guesses and the log all predict with this one
    function.
    """
    tau = _until(t, stop_time(v_t, a_t))
    return s0 + v_t * tau + 0.5 * a_t * (tau * tau), y0 + v_n * t + 0.5 * a_n * (t * t)


def ellipse_value(s, y, s_o, y_o, dl, dw):
    """Collision-ellipse value ``((y - y_o) / dw)^2 + ((s - s_o) / dl)^2`` (>= 1: outside, eq. 8e).

    Arithmetic only (floats, arrays or casadi expressions); products instead of powers, so that
    huge floats give ``inf`` instead of an OverflowError.
    """
    ds, dy = (s - s_o) / dl, (y - y_o) / dw
    return dy * dy + ds * ds


def _finite(field: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError("", field, "must be a number", value) from None
    if not math.isfinite(v):
        raise InputError("", field, "must be finite", value)
    return v


def _positive(field: str, value) -> float:
    v = _finite(field, value)
    if v <= 0.0:
        raise InputError("", field, "must be positive", value)
    return v


@dataclass(frozen=True)
class Obstacle:
    """A rectangular obstacle moving with constant acceleration in the Frenet frame.

    Parameters
    ----------
    name : identifier used in reports.
    length_m, width_m : rectangle size along / across the path [m], positive.
    s0_m, y0_m : centre position at ``t = 0`` [m].
    v_t_mps, v_n_mps : tangential / lateral velocity [m/s].
    a_t_mps2, a_n_mps2 : tangential / lateral acceleration [m/s^2].
    """

    name: str
    length_m: float
    width_m: float
    s0_m: float
    y0_m: float
    v_t_mps: float = 0.0
    v_n_mps: float = 0.0
    a_t_mps2: float = 0.0
    a_n_mps2: float = 0.0

    def __post_init__(self):
        if not isinstance(self.name, str):
            raise InputError("", "name", "must be a string", self.name)
        for f in dataclasses.fields(self)[1:]:
            check = _positive if f.name in ("length_m", "width_m") else _finite
            object.__setattr__(self, f.name, check(f.name, getattr(self, f.name)))

    def predict(self, t):
        """Predicted centre ``(s, y)`` [m] at time ``t`` [s]: :func:`predict_centre` (eqs. 10-11,
        braking to rest along the path); ``t`` may be a float, a numpy array or a casadi
        SX/MX expression.
        """
        if isinstance(t, (list, tuple)):
            t = np.asarray(t, float)
        return predict_centre(self.s0_m, self.y0_m, self.v_t_mps, self.v_n_mps, self.a_t_mps2, self.a_n_mps2, t)

    def active(self, t):
        """1 at every time ``t`` [s]: a constant-acceleration obstacle never disappears."""
        return np.ones_like(np.asarray(t, dtype=float))

    #: Always present (a :class:`TrajectoryObstacle` disappears when its prediction ends).
    present = True
    #: Its rectangle is aligned with the path.
    heading_offset_rad = 0.0

    def at(self, t: float) -> "Obstacle":
        """This obstacle advanced by ``t`` [s]: new position and velocity, same acceleration;
        once braked to rest along the path (:func:`predict_centre`) it stays at rest there
        (``v_t = a_t = 0``)."""
        t = _finite("t", t)
        s, y = self.predict(t)
        stopped = t >= stop_time(self.v_t_mps, self.a_t_mps2)
        return dataclasses.replace(self, s0_m=s, y0_m=y,
                                   v_t_mps=0.0 if stopped else self.v_t_mps + self.a_t_mps2 * t,
                                   a_t_mps2=0.0 if stopped else self.a_t_mps2,
                                   v_n_mps=self.v_n_mps + self.a_n_mps2 * t)


@dataclass(frozen=True, eq=False)
class TrajectoryObstacle:
    """A rectangular obstacle following a given (predicted) trajectory in the Frenet frame.

    The centre ``(s, y)`` [m] is interpolated linearly in time between the samples; outside the
    sampled times the obstacle is absent (:meth:`active` is 0, e.g. once its prediction has
    ended). Times are on the scenario's clock; :meth:`at` moves the obstacle's "now".

    Parameters
    ----------
    name : identifier used in reports.
    length_m, width_m : rectangle size [m], positive.
    times_s : sample times [s], strictly increasing, at least one.
    s_m, y_m : Frenet centre at the samples [m].
    heading_offset : heading relative to the path at the samples [rad] (for the footprint; default 0).
    t_now_s : the time this view of the obstacle is at [s].
    """

    name: str
    length_m: float
    width_m: float
    times_s: np.ndarray
    s_m: np.ndarray
    y_m: np.ndarray
    heading_offset: np.ndarray | None = None
    t_now_s: float = 0.0

    def __post_init__(self):
        if not isinstance(self.name, str):
            raise InputError("", "name", "must be a string", self.name)
        for f in ("length_m", "width_m"):
            object.__setattr__(self, f, _positive(f, getattr(self, f)))
        object.__setattr__(self, "t_now_s", _finite("t_now_s", self.t_now_s))
        t = np.asarray(self.times_s, dtype=float).ravel()
        if t.size < 1 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise InputError("", "times_s", "must be finite and strictly increasing, with at least one sample")
        arrays = {"times_s": t}
        for f in ("s_m", "y_m", "heading_offset"):
            v = getattr(self, f)
            v = np.zeros_like(t) if v is None else np.asarray(v, dtype=float).ravel()
            if v.shape != t.shape or not np.all(np.isfinite(v)):
                raise InputError("", f, f"must hold {t.size} finite values (one per sample time)")
            arrays[f] = v
        for f, v in arrays.items():
            v.setflags(write=False)
            object.__setattr__(self, f, v)

    def _interp(self, values: np.ndarray, t):
        return np.interp(self.t_now_s + np.asarray(t, dtype=float), self.times_s, values)

    def predict(self, t):
        """Centre ``(s, y)`` [m] at ``t`` [s] from now, interpolated (held at the ends)."""
        return self._interp(self.s_m, t), self._interp(self.y_m, t)

    def active(self, t):
        """1 where ``t`` [s] from now lies within the sampled times (1 ns tolerance), else 0."""
        tt = self.t_now_s + np.asarray(t, dtype=float)
        return ((tt >= self.times_s[0] - 1e-9) & (tt <= self.times_s[-1] + 1e-9)).astype(float)

    def at(self, t: float) -> "TrajectoryObstacle":
        """This obstacle ``t`` [s] later."""
        return dataclasses.replace(self, t_now_s=self.t_now_s + _finite("t", t))

    @property
    def present(self) -> bool:
        """Whether the obstacle exists now."""
        return bool(self.active(0.0))

    @property
    def s0_m(self) -> float:
        return float(self.predict(0.0)[0])

    @property
    def y0_m(self) -> float:
        return float(self.predict(0.0)[1])

    @property
    def heading_offset_rad(self) -> float:
        return float(self._interp(self.heading_offset, 0.0))

    def _rate(self, values: np.ndarray) -> float:
        if self.times_s.size < 2:
            return 0.0
        i = int(np.clip(np.searchsorted(self.times_s, self.t_now_s) - 1, 0, self.times_s.size - 2))
        return float((values[i + 1] - values[i]) / (self.times_s[i + 1] - self.times_s[i]))

    @property
    def v_t_mps(self) -> float:
        """Tangential speed now [m/s] (finite difference of the samples)."""
        return self._rate(self.s_m)

    @property
    def v_n_mps(self) -> float:
        return self._rate(self.y_m)

    a_t_mps2 = 0.0
    a_n_mps2 = 0.0


def ellipse_semi_axes(ego_length_m: float, ego_width_m: float, obs_length_m: float,
                      obs_width_m: float, y_buffer_m: float = 0.15) -> tuple[float, float]:
    """Semi-axes of the collision ellipse around an obstacle (docs/model.md §3.5, F9).

    The ego centre must stay outside the rectangle of half-sizes
    ``Dl = (L_ego + L_obs) / 2`` and ``Dw = (W_ego + W_obs) / 2 + y_buffer``; the
    minimum-area ellipse enclosing it has semi-axes ``sqrt(2) Dl`` and ``sqrt(2) Dw``.

    Parameters
    ----------
    ego_length_m, ego_width_m, obs_length_m, obs_width_m : vehicle sizes [m], positive.
    y_buffer_m : extra lateral margin [m], non-negative.

    Returns
    -------
    ``(dl_ss, dw_o)`` [m]: longitudinal and lateral semi-axes.
    """
    le = _positive("ego_length_m", ego_length_m)
    we = _positive("ego_width_m", ego_width_m)
    lo = _positive("obs_length_m", obs_length_m)
    wo = _positive("obs_width_m", obs_width_m)
    buf = _finite("y_buffer_m", y_buffer_m)
    if buf < 0.0:
        raise InputError("", "y_buffer_m", "must be non-negative", y_buffer_m)
    return math.sqrt(2.0) * 0.5 * (le + lo), math.sqrt(2.0) * (0.5 * (we + wo) + buf)


def footprint(s_c: float, y_c: float, length_m: float, width_m: float, road,
              heading_offset: float = 0.0) -> np.ndarray:
    """Cartesian corners of a rectangle centred at Frenet ``(s_c, y_c)`` [m].

    The rectangle is aligned with ``road.heading(s_c) + heading_offset`` [rad].

    Returns
    -------
    (4, 2) array of ``(x, y)`` [m], counter-clockwise from the front-right corner
    (front-right, front-left, rear-left, rear-right).
    """
    length = _positive("length_m", length_m)
    width = _positive("width_m", width_m)
    xc, yc, th = road.to_cartesian(float(s_c), float(y_c), float(heading_offset))
    local = 0.5 * np.array([[length, -width], [length, width], [-length, width],
                            [-length, -width]])
    c, s = math.cos(th), math.sin(th)
    return np.column_stack([xc + c * local[:, 0] - s * local[:, 1],
                            yc + s * local[:, 0] + c * local[:, 1]])


def _polygon(name: str, corners) -> np.ndarray:
    p = np.asarray(corners, float)
    if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 3:
        raise InputError("", name, "must be an (n, 2) array of corners with n >= 3")
    if not np.all(np.isfinite(p)):
        raise InputError("", name, "must be finite")
    return p


def _separated(a: np.ndarray, b: np.ndarray) -> bool:
    """Separating-axis test: True if an edge normal of ``a`` or ``b`` separates them."""
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        normals = np.column_stack([-edges[:, 1], edges[:, 0]])
        pa, pb = a @ normals.T, b @ normals.T
        if np.any((pa.max(axis=0) < pb.min(axis=0)) | (pb.max(axis=0) < pa.min(axis=0))):
            return True
    return False


def _point_segment_distances(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Distances from every point to every edge of ``poly`` -> (n_points, n_edges)."""
    a = poly
    d = np.roll(poly, -1, axis=0) - poly
    rel = points[:, None, :] - a[None, :, :]
    len2 = np.maximum(np.sum(d * d, axis=1), np.finfo(float).tiny)
    t = np.clip(np.sum(rel * d[None], axis=2) / len2, 0.0, 1.0)
    return np.linalg.norm(rel - t[..., None] * d[None], axis=2)


def rectangle_clearance(corners_a, corners_b) -> float:
    """Minimum distance [m] between two convex polygons given by their corners; 0 if they overlap.

    Parameters
    ----------
    corners_a, corners_b : (n, 2) corner arrays [m] in boundary order (either orientation),
        e.g. from :func:`footprint`.
    """
    a = _polygon("corners_a", corners_a)
    b = _polygon("corners_b", corners_b)
    if not _separated(a, b):
        return 0.0
    return float(min(_point_segment_distances(a, b).min(), _point_segment_distances(b, a).min()))
