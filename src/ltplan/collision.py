"""The planner's collision model: the paper's ellipse around each predicted obstacle, written once.

Each obstacle slot of the NLP holds the parameters :data:`ELLIPSE_FIELDS`: an active flag, the
obstacle's Frenet state at the current time (``s0`` relative to the ego [m], ``y0`` [m],
``v_t``, ``v_n`` [m/s], ``a_t``, ``a_n`` [m/s^2]; predicted by eqs. 10-11) and the ellipse's
steady semi-axes ``dl``, ``dw`` [m] (F9). At a node at time ``t`` along the horizon with
collision-avoidance speed ``zeta`` the ego centre must satisfy (eq. 8e with the stretch of F12)::

    ((y_e - y_o(t)) / dw)^2 + ((s - s_o(t)) / (dl + T_s zeta))^2 >= 1.

:class:`EllipseCollision` gives the slot parameters of an :class:`~ltplan.obstacles.Obstacle`,
the NLP row, and the same value numerically, for the planner's guess push-out, the log and the
start check. Everything is arithmetic, so one definition serves CasADi symbols and numpy arrays.
"""

from __future__ import annotations

import numpy as np

from .obstacles import Obstacle, ellipse_semi_axes, ellipse_value, predict_centre

#: Parameters of one obstacle slot, in order.
ELLIPSE_FIELDS = ("active", "s0", "y0", "v_t", "v_n", "a_t", "a_n", "dl", "dw")


class EllipseCollision:
    """The paper's collision ellipse (eq. 8e, F9, F12) as NLP parameters, rows and values."""

    fields = ELLIPSE_FIELDS

    @property
    def n_fields(self) -> int:
        return len(self.fields)

    def parameters(self, obstacle: Obstacle, ego_length_m: float, ego_width_m: float, y_buffer_m: float,
                   s_ego_m: float) -> np.ndarray:
        """The slot parameters of ``obstacle`` (its state now; ``s0`` relative to the ego)."""
        dl, dw = ellipse_semi_axes(ego_length_m, ego_width_m, obstacle.length_m, obstacle.width_m, y_buffer_m)
        o = obstacle
        return np.array([1.0, o.s0_m - s_ego_m, o.y0_m, o.v_t_mps, o.v_n_mps, o.a_t_mps2, o.a_n_mps2, dl, dw])

    def inactive(self) -> np.ndarray:
        """The parameters of a switched-off slot (its row reads ``0 >= 0``)."""
        p = np.zeros(self.n_fields)
        p[self.fields.index("dl")] = p[self.fields.index("dw")] = 1.0
        return p

    def unpack(self, p) -> dict:
        """The slot parameters by name (a vector, or a (n, n_fields) array: columns by name)."""
        if isinstance(p, np.ndarray) and p.ndim == 2:
            return {name: p[:, i] for i, name in enumerate(self.fields)}
        return {name: p[i] for i, name in enumerate(self.fields)}

    def centre(self, p, t):
        """The obstacle's predicted centre ``(s_o, y_o)`` [m] at time ``t`` [s] (eqs. 10-11)."""
        o = self.unpack(p) if not isinstance(p, dict) else p
        return predict_centre(o["s0"], o["y0"], o["v_t"], o["v_n"], o["a_t"], o["a_n"], t)

    def value(self, p, s, y_e, t, zeta, ts: float):
        """The ellipse value (>= 1: outside) of the ego centre ``(s, y_e)`` [m] at time ``t`` [s]
        along the horizon with collision-avoidance speed ``zeta`` [m/s] (``s`` relative to the
        ego, as ``s0``)."""
        o = self.unpack(p) if not isinstance(p, dict) else p
        s_o, y_o = self.centre(o, t)
        return ellipse_value(s, y_e, s_o, y_o, o["dl"] + ts * zeta, o["dw"])

    def row(self, p, s, y_e, t, zeta, ts: float):
        """The NLP row ``active (value - 1) >= 0`` (switched-off slots read ``0 >= 0``)."""
        o = self.unpack(p)
        return o["active"] * (self.value(o, s, y_e, t, zeta, ts) - 1.0)


#: The collision model the planner uses.
COLLISION = EllipseCollision()
