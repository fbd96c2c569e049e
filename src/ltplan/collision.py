"""The planner's collision model: the paper's ellipse around each predicted obstacle, written once.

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

import numpy as np

from .obstacles import ellipse_semi_axes, ellipse_value

#: The leading (node-independent) parameters of a slot, in order.
ELLIPSE_FIELDS = ("dl", "dw")
#: The parameters of one slot at one node, in the order the stage function receives them.
NODE_FIELDS = ("active", "s", "y", "dl", "dw")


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
        t = np.asarray(node_times_s, dtype=float).ravel()
        dl, dw = ellipse_semi_axes(ego_length_m, ego_width_m, obstacle.length_m, obstacle.width_m, y_buffer_m)
        s, y = obstacle.predict(t)
        active = np.asarray(obstacle.active(t), dtype=float) * np.ones_like(t)
        s = np.where(active > 0, np.asarray(s, float) * np.ones_like(t) - s_ego_m, 0.0)
        y = np.where(active > 0, np.asarray(y, float) * np.ones_like(t), 0.0)
        return np.concatenate([[dl, dw], active, s, y])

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

    def row(self, node, s, y_e, zeta, ts: float):
        """The NLP row ``active (value - 1) >= 0`` (switched-off nodes read ``0 >= 0``)."""
        active = node["active"] if isinstance(node, dict) else node[0]
        return active * (self.value(node, s, y_e, zeta, ts) - 1.0)


#: The collision model the planner uses.
COLLISION = EllipseCollision()
