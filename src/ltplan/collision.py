"""The planner's collision models: the paper's ellipse (:class:`EllipseCollision`) and a cover of
the ego's body by circles against a super-ellipse around each obstacle (:class:`CircleCollision`).

The model of a planner is ``PlannerConfig.collision`` (:func:`collision_model`). Both share the
slot layout below, so the simulation's log, the start check and the guess's push-out read either.

Paper ellipse
-------------

An obstacle slot of the NLP holds the ellipse's steady semi-axes ``dl``, ``dw`` [m] (F9) and the
obstacle's predicted centre at every planner node ``k = 0..N`` (times ``t_k = k T_s``): an active
flag ``active_k``, ``s_k`` [m] (relative to the ego's current ``s``) and ``y_k`` [m]. The
prediction is the obstacle's own (:meth:`~ltplan.obstacles.Obstacle.predict`): eqs. 10-11 for a
constant-acceleration obstacle, the interpolated trajectory for a
:class:`~ltplan.obstacles.TrajectoryObstacle`, so one row definition serves both kinds. At node
``k`` with collision-avoidance speed ``zeta`` the ego centre must satisfy (eq. 8e with the
stretch of F12)::

    active_k [((y_e - y_k) / dw)^2 + ((s - s_k) / (dl + T_s zeta))^2 - 1] >= 0.

A switched-off node (``active_k = 0``: the prediction has not begun or has ended) reads ``0 >= 0``.

Slot layout (one vector of :meth:`EllipseCollision.slot_size` entries):
``[dl, dw, active_0..active_N, s_0..s_N, y_0..y_N]``; the stage function of node ``k`` gets
:data:`NODE_FIELDS` per slot (:meth:`EllipseCollision.node_indices`). Everything is arithmetic,
so one definition serves CasADi symbols and numpy arrays.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .obstacles import ellipse_semi_axes, ellipse_value

#: The leading (node-independent) parameters of a slot, in order.
ELLIPSE_FIELDS = ("dl", "dw")
#: The parameters of one slot at one node, in the order the stage function receives them.
NODE_FIELDS = ("active", "s", "y", "dl", "dw")


def predicted_nodes(obstacle, s_ego_m: float, node_times_s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per planner node at ``node_times_s`` [s] from now: whether ``obstacle`` is present (1/0),
    and its predicted ``s`` [m] relative to the ego's ``s_ego_m`` and ``y`` [m] (0 where absent)."""
    t = np.asarray(node_times_s, dtype=float).ravel()
    s, y = obstacle.predict(t)
    active = np.asarray(obstacle.active(t), dtype=float) * np.ones_like(t)
    s = np.where(active > 0, np.asarray(s, float) * np.ones_like(t) - s_ego_m, 0.0)
    y = np.where(active > 0, np.asarray(y, float) * np.ones_like(t), 0.0)
    return active, s, y


class EllipseCollision:
    """The paper's collision ellipse (eq. 8e, F9, F12) as NLP parameters, rows and values."""

    @property
    def n_node_fields(self) -> int:
        return len(NODE_FIELDS)

    @staticmethod
    def slot_size(n_nodes: int) -> int:
        """Entries of one slot for ``n_nodes`` planner nodes (N + 1)."""
        return len(ELLIPSE_FIELDS) + 3 * int(n_nodes)

    @staticmethod
    def n_nodes(slot_size: int) -> int:
        return (int(slot_size) - len(ELLIPSE_FIELDS)) // 3

    def parameters(self, obstacle, ego_length_m: float, ego_width_m: float, y_buffer_m: float,
                   s_ego_m: float, node_times_s) -> np.ndarray:
        """The slot of ``obstacle`` (an :class:`~ltplan.obstacles.Obstacle` or
        :class:`~ltplan.obstacles.TrajectoryObstacle` at the current time) for nodes at
        ``node_times_s`` [s] from now; ``s_k`` relative to the ego's ``s_ego_m``."""
        dl, dw = ellipse_semi_axes(ego_length_m, ego_width_m, obstacle.length_m, obstacle.width_m, y_buffer_m)
        return np.concatenate([[dl, dw], *predicted_nodes(obstacle, s_ego_m, node_times_s)])

    def inactive(self, n_nodes: int) -> np.ndarray:
        """The parameters of a switched-off slot (its rows read ``0 >= 0``)."""
        p = np.zeros(self.slot_size(n_nodes))
        p[:2] = 1.0
        return p

    def node_indices(self, n_nodes: int, k: int) -> list[int]:
        """Indices in a slot of its :data:`NODE_FIELDS` at node ``k``."""
        return [2 + k, 2 + n_nodes + k, 2 + 2 * n_nodes + k, 0, 1]

    def unpack(self, p) -> dict:
        """A numeric slot by name: ``dl``, ``dw`` and the per-node arrays ``active``, ``s``, ``y``."""
        p = np.asarray(p, dtype=float).ravel()
        n = self.n_nodes(p.size)
        return {"dl": p[0], "dw": p[1], "active": p[2:2 + n], "s": p[2 + n:2 + 2 * n], "y": p[2 + 2 * n:2 + 3 * n]}

    def node(self, p, k) -> dict:
        """A numeric slot's :data:`NODE_FIELDS` at node ``k`` (an index, or a slice: arrays)."""
        o = self.unpack(p)
        return {"active": o["active"][k], "s": o["s"][k], "y": o["y"][k], "dl": o["dl"], "dw": o["dw"]}

    def value(self, node, s, y_e, zeta, ts: float):
        """The ellipse value (>= 1: outside) of the ego centre ``(s, y_e)`` [m] (``s`` relative
        to the ego) with collision-avoidance speed ``zeta`` [m/s] at one node; ``node``: the
        :data:`NODE_FIELDS` (a vector, or a dict whose entries may be per-node arrays)."""
        o = node if isinstance(node, dict) else dict(zip(NODE_FIELDS, (node[i] for i in range(len(NODE_FIELDS)))))
        return ellipse_value(s, y_e, o["s"], o["y"], o["dl"] + ts * zeta, o["dw"])

    #: NLP rows per slot and node
    n_rows = 1

    def reach(self, p) -> tuple[float, float]:
        """``(ahead, beside)`` [m]: how close the ego centre may come to a numeric slot's obstacle
        centre along the road (at the obstacle's centre line, ``zeta = 0``) and across it (at its
        centre, heading 0) under this model's rows: the ellipse's ``dl`` and ``dw``."""
        o = self.unpack(p)
        return float(o["dl"]), float(o["dw"])

    def rows(self, node, s, y_e, psi, zeta, ts: float) -> list:
        """The slot's NLP rows at one node (``psi``, the body heading, unused: the ego is a point)."""
        return [self.row(node, s, y_e, zeta, ts)]

    def row(self, node, s, y_e, zeta, ts: float):
        """The NLP row ``active (value - 1) >= 0`` (switched-off nodes read ``0 >= 0``)."""
        active = node["active"] if isinstance(node, dict) else node[0]
        return active * (self.value(node, s, y_e, zeta, ts) - 1.0)


#: The paper's collision model (the log's ``ellipse_j`` column and the scenario's start check use it).
COLLISION = EllipseCollision()


#: Exponent p of the longitudinal term of the super-ellipse ``(ds / dl)^p + (dy / dw)^2 = 1`` around
#: an obstacle (even): flat sides with p large; the lateral term stays quadratic so that behind an
#: obstacle a sideways move changes the row to first order, as with the paper's ellipse (with both
#: exponents 8, the planner braked behind a stopped car in the curve scenario instead of passing).
SUPER_ELLIPSE_POWER = 8
#: How far the super-ellipse reaches beyond the rectangle it contains at the obstacle's sides [m].
SIDE_MARGIN_M = 0.05
#: Added under the p-th root so the row stays differentiable at the obstacle's centre [-].
_ROOT_EPS = 1e-12
#: The parameters of one circle-model slot at one node, in the order the stage function receives them.
CIRCLE_NODE_FIELDS = ("active", "s", "y", "dl", "dw", "c")


def circle_cover(length_m: float, width_m: float, n_circles: int) -> tuple[float, float]:
    """The cover of a ``length_m`` x ``width_m`` rectangle [m] by ``n_circles`` equal circles
    centred on its long axis: ``(c, r)``, the half-spacing of the centres (offsets
    ``(2 i - n + 1) c`` from the rectangle's centre, ``i = 0..n-1``) and the radius [m].

    Each circle is the circumcircle of one of ``n`` equal slices ``2c x width`` of the rectangle,
    so their union contains the rectangle; beside the long sides it reaches ``r - width / 2`` further.
    """
    c = 0.5 * float(length_m) / int(n_circles)
    return c, float(np.hypot(c, 0.5 * float(width_m)))


class CircleCollision:
    """The ego's body covered by ``n_circles`` circles, each kept outside a super-ellipse that
    contains the obstacle's rectangle grown by the circle's radius (and the lateral buffer).


    The body's circles (:func:`circle_cover`) have centres ``(s + d_i cos psi, y_e + d_i sin psi)``
    at the node's body heading ``psi`` relative to the road (the model's
    :meth:`~ltplan.models.traits.PlannerTraits.body_heading`). A circle of radius ``r`` misses the
    obstacle's rectangle (half-sizes ``L_o / 2``, ``W_o / 2 + y_buffer``) if its centre lies outside
    the rectangle of half-sizes ``A = L_o / 2 + r``, ``B = W_o / 2 + y_buffer + r``; the convex
    super-ellipse ``(ds / dl)^p + (dy / dw)^2 <= 1`` (p = :data:`SUPER_ELLIPSE_POWER`) with lateral
    semi-axis ``dw = B + SIDE_MARGIN_M`` and longitudinal ``dl = A / (1 - (B / dw)^2)^(1/p)``
    passes through the corners ``(A, B)`` and so contains that rectangle. Row of circle ``i``
    at a node (the p-th root keeps it growing linearly with the distance, as a QP likes)::

        active_k [(((s_i - s_k) / (dl + T_s zeta))^p + ((y_i - y_k) / dw)^2)^(1/p) - 1] >= 0

    (F12's stretch on ``dl`` as in the paper's ellipse). Conservative: the rows hold only if the
    body's rectangle misses the obstacle's grown by the buffer (``tests/test_collision.py`` samples
    it). Its over-approximation beside the obstacle (heading 0): ``r - W / 2 + SIDE_MARGIN_M``
    (for the SUV, 4.8 m x 1.9 m: 0.22 m with 4 circles; 0.13 m with 6, the default). Frenet coordinates as in the ellipse:
    exact on a straight road.

    Slot layout: ``[dl, dw, active_0..active_N, s_0..s_N, y_0..y_N, c]``: the ellipse's entries at
    the same places (so :data:`COLLISION` reads it), the circles' half-spacing ``c`` last.
    """

    def __init__(self, n_circles: int = 4):
        self.n_circles = int(n_circles)
        #: NLP rows per slot and node (one per circle)
        self.n_rows = self.n_circles

    @property
    def n_node_fields(self) -> int:
        return len(CIRCLE_NODE_FIELDS)

    @staticmethod
    def slot_size(n_nodes: int) -> int:
        """Entries of one slot for ``n_nodes`` planner nodes (N + 1)."""
        return EllipseCollision.slot_size(n_nodes) + 1

    @staticmethod
    def n_nodes(slot_size: int) -> int:
        return EllipseCollision.n_nodes(int(slot_size) - 1)

    def semi_axes(self, ego_length_m: float, ego_width_m: float, obs_length_m: float, obs_width_m: float,
                  y_buffer_m: float) -> tuple[float, float, float]:
        """``(dl, dw, c)`` [m]: the super-ellipse's semi-axes and the circles' half-spacing."""
        ellipse_semi_axes(ego_length_m, ego_width_m, obs_length_m, obs_width_m, y_buffer_m)  # checks the sizes
        c, r = circle_cover(ego_length_m, ego_width_m, self.n_circles)
        half_l, half_w = 0.5 * obs_length_m + r, 0.5 * obs_width_m + y_buffer_m + r
        p = SUPER_ELLIPSE_POWER
        dw = half_w + SIDE_MARGIN_M
        dl = half_l / (1.0 - (half_w / dw) ** 2) ** (1.0 / p)
        return float(dl), float(dw), c

    def parameters(self, obstacle, ego_length_m: float, ego_width_m: float, y_buffer_m: float,
                   s_ego_m: float, node_times_s) -> np.ndarray:
        """The slot of ``obstacle`` for nodes at ``node_times_s`` [s] from now (as
        :meth:`EllipseCollision.parameters`)."""
        dl, dw, c = self.semi_axes(ego_length_m, ego_width_m, obstacle.length_m, obstacle.width_m, y_buffer_m)
        return np.concatenate([[dl, dw], *predicted_nodes(obstacle, s_ego_m, node_times_s), [c]])

    # the slot is the ellipse's with c appended: its layout methods extend the ellipse's
    def inactive(self, n_nodes: int) -> np.ndarray:
        """The parameters of a switched-off slot (its rows read ``0 >= 0``)."""
        return np.concatenate([COLLISION.inactive(n_nodes), [0.0]])

    def node_indices(self, n_nodes: int, k: int) -> list[int]:
        """Indices in a slot of its :data:`CIRCLE_NODE_FIELDS` at node ``k``."""
        return COLLISION.node_indices(n_nodes, k) + [2 + 3 * n_nodes]

    def unpack(self, p) -> dict:
        """A numeric slot by name: ``dl``, ``dw``, ``c`` and the per-node ``active``, ``s``, ``y``."""
        p = np.asarray(p, dtype=float).ravel()
        return {**COLLISION.unpack(p[:-1]), "c": p[-1]}

    def node(self, p, k) -> dict:
        """A numeric slot's :data:`CIRCLE_NODE_FIELDS` at node ``k`` (an index, or a slice: arrays)."""
        p = np.asarray(p, dtype=float).ravel()
        return {**COLLISION.node(p[:-1], k), "c": p[-1]}

    def reach(self, p) -> tuple[float, float]:
        """``(ahead, beside)`` [m] as :meth:`EllipseCollision.reach`: ``dl`` plus the outermost
        circle's offset ``(n - 1) c`` along the road, ``dw`` across it (heading 0)."""
        o = self.unpack(p)
        return float(o["dl"] + (self.n_circles - 1) * o["c"]), float(o["dw"])

    def offsets(self, c):
        """The circles' centre offsets along the body [m] for half-spacing ``c``."""
        return [(2 * i - self.n_circles + 1) * c for i in range(self.n_circles)]

    def circle_values(self, node, s, y_e, psi, zeta, ts: float) -> list:
        """Super-ellipse value (>= 1: outside) of every circle centre of the body at ``(s, y_e)``
        [m] with body heading ``psi`` [rad] and collision-avoidance speed ``zeta`` [m/s]."""
        o = node if isinstance(node, dict) else dict(zip(CIRCLE_NODE_FIELDS, (node[i] for i in range(6))))
        p = SUPER_ELLIPSE_POWER
        dl = o["dl"] + ts * zeta
        cos, sin = (ca.cos, ca.sin) if _is_casadi(psi) else (np.cos, np.sin)
        values = []
        for d in self.offsets(o["c"]):
            ds = (s + d * cos(psi) - o["s"]) / dl
            dy = (y_e + d * sin(psi) - o["y"]) / o["dw"]
            values.append((ds ** p + dy ** 2 + _ROOT_EPS) ** (1.0 / p))
        return values

    def value(self, node, s, y_e, zeta, ts: float, psi=0.0):
        """The smallest circle value (>= 1: every circle outside), numeric."""
        return np.minimum.reduce([np.asarray(v, dtype=float) for v in self.circle_values(node, s, y_e, psi, zeta, ts)])

    def rows(self, node, s, y_e, psi, zeta, ts: float) -> list:
        """The NLP rows ``active (value_i - 1) >= 0``, one per circle (switched off: ``0 >= 0``)."""
        active = node["active"] if isinstance(node, dict) else node[0]
        return [active * (v - 1.0) for v in self.circle_values(node, s, y_e, psi, zeta, ts)]


#: The collision models of ``PlannerConfig.collision``.
COLLISION_MODELS = ("circles", "ellipse")


def collision_model(config) -> "EllipseCollision | CircleCollision":
    """The collision model of a :class:`~ltplan.config.PlannerConfig`."""
    if config.collision == "ellipse":
        return COLLISION
    return CircleCollision(config.collision_circles)


def _is_casadi(x) -> bool:
    return isinstance(x, (ca.SX, ca.MX, ca.DM))
