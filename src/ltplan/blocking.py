"""A road blocked ahead: static obstacles side by side that leave the ego no lateral room under
the planner's own collision model.

The NLP sees an obstacle only once its horizon reaches it (N T_s v: 39 m for N = 13 at 30 m/s),
which can be shorter than the stopping distance (46 m at 1 g from 30 m/s). :func:`blocked_distance`
looks further: it takes the obstacles that are at rest, or that their prediction brings to rest
within :data:`REST_WITHIN_S` (a braking lead car, at the place it stops), groups those ahead into
clusters (longitudinal gaps shorter than the ego's length), and calls a cluster blocking when the lateral room the collision model leaves
beside its members (:meth:`~ltplan.collision.EllipseCollision.reach`, heading 0) does not
contain any ego-centre position within the road bounds; the ego must stop in front of the member
that closes the last room (the members before it leave room beside them). The planner then brakes to a stop in
front of it (:meth:`ltplan.planner.Planner.blocked_braking`).
"""

from __future__ import annotations

import math

import numpy as np

#: An obstacle is at rest at time t when its predicted centre moves less than this [m] ...
STATIC_TOLERANCE_M = 0.1
#: ... over the next this many seconds [s] ...
STATIC_WINDOW_S = 1.0
#: ... and it counts when that happens within this time from now [s] (sampled every REST_STEP_S).
REST_WITHIN_S = 5.0
REST_STEP_S = 0.1
#: The smallest free lateral interval of ego-centre positions that counts as room to pass [m].
MIN_FREE_WIDTH_M = 1e-3


def rest_position(obstacle) -> tuple[float, float] | None:
    """Where ``obstacle`` (at the current time) comes to rest by its own prediction: the centre
    ``(s, y)`` [m] at the first sampled time within :data:`REST_WITHIN_S` from which it moves less
    than :data:`STATIC_TOLERANCE_M` over :data:`STATIC_WINDOW_S` (present all the while), else
    ``None`` (it keeps moving, or disappears)."""
    t = np.arange(0.0, REST_WITHIN_S + 0.5 * REST_STEP_S, REST_STEP_S)
    both = np.concatenate([t, t + STATIC_WINDOW_S])
    s, y = obstacle.predict(both)
    s, y = np.asarray(s, float) * np.ones_like(both), np.asarray(y, float) * np.ones_like(both)
    present = np.asarray(obstacle.active(both), dtype=float) * np.ones_like(both) > 0.5
    n = t.size
    still = np.hypot(s[n:] - s[:n], y[n:] - y[:n]) < STATIC_TOLERANCE_M
    for i in range(n):
        if still[i] and present[:i + 1].all() and present[n:n + i + 1].all():
            return float(s[n + i]), float(y[n + i])
    return None


def free_width(intervals, y_bounds: tuple[float, float]) -> float:
    """The widest sub-interval [m] of ``y_bounds`` outside every ``(lo, hi)`` of ``intervals``."""
    lo, hi = float(y_bounds[0]), float(y_bounds[1])
    best, y = 0.0, lo
    for a, b in sorted(intervals):
        if a > y:
            best = max(best, min(a, hi) - y)
        y = max(y, b)
        if y >= hi:
            return best
    return max(best, hi - y)


def blocked_distance(obstacles, slots, collision, s_ego_m: float, ego_length_m: float,
                     y_bounds: tuple[float, float]) -> float:
    """How far [m] the ego centre (at ``s_ego_m``) can move along the road before the nearest
    blocking cluster of static obstacles (module docstring) reaches it under ``collision``'s
    rows (negative: already closer), or ``inf`` when nothing ahead blocks the road.

    ``obstacles``: at the current time (each taken where it comes to rest, :func:`rest_position`); ``slots``: their numeric collision slots (one row each,
    :meth:`ltplan.planner.Planner.obstacle_parameters`); ``y_bounds``: the ego centre's lateral
    bounds [m]."""
    members = []
    for obstacle, p in zip(obstacles, slots):
        rest = rest_position(obstacle)
        if rest is None:
            continue
        s, y = rest
        if s <= s_ego_m:  # beside or behind the ego
            continue
        ahead, beside = collision.reach(p)
        half = 0.5 * obstacle.length_m
        members.append((s - half, s + half, s - ahead, (y - beside, y + beside)))
    members.sort()
    best = math.inf
    i = 0
    while i < len(members):  # clusters: rectangles less than the ego's length apart
        cluster, end = [members[i]], members[i][1]
        i += 1
        while i < len(members) and members[i][0] - end < ego_length_m:
            cluster.append(members[i])
            end = max(end, members[i][1])
            i += 1
        for k in range(len(cluster)):  # the member (by its rear) that closes the last room
            if free_width([m[3] for m in cluster[:k + 1]], y_bounds) < MIN_FREE_WIDTH_M:
                best = min(best, cluster[k][2] - s_ego_m)
                break
    return best
