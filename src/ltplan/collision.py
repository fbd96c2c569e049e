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


def _power(x, p: int):
    """``x^p`` for the even exponent ``p``: by repeated squaring when ``p`` is a power of two (in
    generated C a few multiplications instead of a ``pow`` call), else ``x ** p``."""
    if p & (p - 1):
        return x ** p
    while p > 1:
        x, p = x * x, p // 2
    return x


def _root(x, p: int):
    """``x^(1/p)`` (``x >= 0``): by repeated square roots when ``p`` is a power of two, else
    ``x ** (1 / p)``."""
    if p & (p - 1):
        return x ** (1.0 / p)
    sqrt = ca.sqrt if _is_casadi(x) else np.sqrt
    while p > 1:
        x, p = sqrt(x), p // 2
    return x


def body_point_values(s, y_e, psi, offsets, node: dict, dl, dw) -> list:
    """Value ``((ds / dl)^p + (dy / dw)^2)^(1/p)`` (>= 1: outside; p = :data:`SUPER_ELLIPSE_POWER`)
    of each body point at ``offsets`` [m] along the body from the ego centre ``(s, y_e)`` [m] at
    body heading ``psi`` [rad], against the super-ellipse with semi-axes ``dl``, ``dw`` [m]
    around ``node["s"]``, ``node["y"]`` (numbers or CasADi symbols)."""
    p = SUPER_ELLIPSE_POWER
    cos, sin = (ca.cos, ca.sin) if _is_casadi(psi) else (np.cos, np.sin)
    values = []
    for d in offsets:
        ds = (s + d * cos(psi) - node["s"]) / dl
        dy = (y_e + d * sin(psi) - node["y"]) / dw
        values.append(_root(_power(ds, p) + dy * dy + _ROOT_EPS, p))
    return values


def super_ellipse_through(half_l, half_w, side_margin_m):
    """``(dl, dw)`` [m] of the super-ellipse ``(ds / dl)^p + (dy / dw)^2 = 1`` (p =
    :data:`SUPER_ELLIPSE_POWER`) through the corners ``(half_l, half_w)`` [m] of a rectangle, with
    ``dw = half_w + side_margin_m``: ``dl = half_l / (1 - (half_w / dw)^2)^(1/p)`` (numbers or
    CasADi symbols)."""
    dw = half_w + side_margin_m
    ratio = half_w / dw
    return half_l / _root(1.0 - ratio * ratio, SUPER_ELLIPSE_POWER), dw


class _BodyPointSlots:
    """A collision model whose slot is the ellipse's with :attr:`EXTRA_FIELDS` appended (so
    :data:`COLLISION` and :mod:`ltplan.blocking` read its first entries) and whose body points each
    keep outside a super-ellipse (:meth:`point_values`, one row per point)."""

    #: the slot's entries after the ellipse's, in order
    EXTRA_FIELDS: tuple[str, ...] = ()
    #: their values in a switched-off slot
    INACTIVE_EXTRAS: tuple[float, ...] = ()

    @property
    def node_fields(self) -> tuple[str, ...]:
        """The parameters of one slot at one node, in the order the stage function receives them."""
        return NODE_FIELDS + self.EXTRA_FIELDS

    @property
    def n_node_fields(self) -> int:
        return len(self.node_fields)

    @classmethod
    def slot_size(cls, n_nodes: int) -> int:
        """Entries of one slot for ``n_nodes`` planner nodes (N + 1)."""
        return EllipseCollision.slot_size(n_nodes) + len(cls.EXTRA_FIELDS)

    @classmethod
    def n_nodes(cls, slot_size: int) -> int:
        return EllipseCollision.n_nodes(int(slot_size) - len(cls.EXTRA_FIELDS))

    def inactive(self, n_nodes: int) -> np.ndarray:
        """The parameters of a switched-off slot (its rows read ``0 >= 0``)."""
        return np.concatenate([COLLISION.inactive(n_nodes), self.INACTIVE_EXTRAS])

    def node_indices(self, n_nodes: int, k: int) -> list[int]:
        """Indices in a slot of its :attr:`node_fields` at node ``k``."""
        first = EllipseCollision.slot_size(n_nodes)
        return COLLISION.node_indices(n_nodes, k) + list(range(first, first + len(self.EXTRA_FIELDS)))

    def unpack(self, p) -> dict:
        """A numeric slot by name: the ellipse's entries and the extra ones."""
        p, n = np.asarray(p, dtype=float).ravel(), len(self.EXTRA_FIELDS)
        return {**COLLISION.unpack(p[:-n]), **dict(zip(self.EXTRA_FIELDS, p[-n:]))}

    def node(self, p, k) -> dict:
        """A numeric slot's :attr:`node_fields` at node ``k`` (an index, or a slice: arrays)."""
        p, n = np.asarray(p, dtype=float).ravel(), len(self.EXTRA_FIELDS)
        return {**COLLISION.node(p[:-n], k), **dict(zip(self.EXTRA_FIELDS, p[-n:]))}

    def _named(self, node) -> dict:
        """A node's fields by name (``node``: a dict, or a vector in :attr:`node_fields` order)."""
        return node if isinstance(node, dict) else {f: node[i] for i, f in enumerate(self.node_fields)}

    def value(self, node, s, y_e, zeta, ts: float, psi=0.0):
        """The smallest point value (>= 1: every point outside), numeric."""
        return np.minimum.reduce([np.asarray(v, dtype=float) for v in self.point_values(node, s, y_e, psi, zeta, ts)])

    def rows(self, node, s, y_e, psi, zeta, ts: float) -> list:
        """The NLP rows ``active (value_i - 1) >= 0``, one per point (switched off: ``0 >= 0``)."""
        active = node["active"] if isinstance(node, dict) else node[0]
        return [active * (v - 1.0) for v in self.point_values(node, s, y_e, psi, zeta, ts)]


def circle_cover(length_m: float, width_m: float, n_circles: int) -> tuple[float, float]:
    """The cover of a ``length_m`` x ``width_m`` rectangle [m] by ``n_circles`` equal circles
    centred on its long axis: ``(c, r)``, the half-spacing of the centres (offsets
    ``(2 i - n + 1) c`` from the rectangle's centre, ``i = 0..n-1``) and the radius [m].

    Each circle is the circumcircle of one of ``n`` equal slices ``2c x width`` of the rectangle,
    so their union contains the rectangle; beside the long sides it reaches ``r - width / 2`` further.
    """
    c = 0.5 * float(length_m) / int(n_circles)
    return c, float(np.hypot(c, 0.5 * float(width_m)))


class CircleCollision(_BodyPointSlots):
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

    EXTRA_FIELDS = ("c",)
    INACTIVE_EXTRAS = (0.0,)

    def __init__(self, n_circles: int = 4):
        self.n_circles = int(n_circles)
        #: NLP rows per slot and node (one per circle)
        self.n_rows = self.n_circles

    def semi_axes(self, ego_length_m: float, ego_width_m: float, obs_length_m: float, obs_width_m: float,
                  y_buffer_m: float) -> tuple[float, float, float]:
        """``(dl, dw, c)`` [m]: the super-ellipse's semi-axes and the circles' half-spacing."""
        ellipse_semi_axes(ego_length_m, ego_width_m, obs_length_m, obs_width_m, y_buffer_m)  # checks the sizes
        c, r = circle_cover(ego_length_m, ego_width_m, self.n_circles)
        dl, dw = super_ellipse_through(0.5 * obs_length_m + r, 0.5 * obs_width_m + y_buffer_m + r, SIDE_MARGIN_M)
        return float(dl), float(dw), c

    def parameters(self, obstacle, ego_length_m: float, ego_width_m: float, y_buffer_m: float,
                   s_ego_m: float, node_times_s) -> np.ndarray:
        """The slot of ``obstacle`` for nodes at ``node_times_s`` [s] from now (as
        :meth:`EllipseCollision.parameters`)."""
        dl, dw, c = self.semi_axes(ego_length_m, ego_width_m, obstacle.length_m, obstacle.width_m, y_buffer_m)
        return np.concatenate([[dl, dw], *predicted_nodes(obstacle, s_ego_m, node_times_s), [c]])

    def reach(self, p) -> tuple[float, float]:
        """``(ahead, beside)`` [m] as :meth:`EllipseCollision.reach`: ``dl`` plus the outermost
        circle's offset ``(n - 1) c`` along the road, ``dw`` across it (heading 0)."""
        o = self.unpack(p)
        return float(o["dl"] + (self.n_circles - 1) * o["c"]), float(o["dw"])

    def offsets(self, c):
        """The circles' centre offsets along the body [m] for half-spacing ``c``."""
        return [(2 * i - self.n_circles + 1) * c for i in range(self.n_circles)]

    def point_values(self, node, s, y_e, psi, zeta, ts: float) -> list:
        """Super-ellipse value (>= 1: outside) of every circle centre of the body at ``(s, y_e)``
        [m] with body heading ``psi`` [rad] and collision-avoidance speed ``zeta`` [m/s]."""
        o = self._named(node)
        return body_point_values(s, y_e, psi, self.offsets(o["c"]), o, o["dl"] + ts * zeta, o["dw"])


#: How far the rectangle model's super-ellipse reaches beyond the exact Minkowski rectangle at the
#: obstacle's sides, heading 0 [m] (smaller stretches the super-ellipse further along the road,
#: ``dl`` below).
RECTANGLE_SIDE_MARGIN_M = 0.015
#: Smoothing of ``|sin psi|`` in the rectangle model: ``sqrt(sin^2 psi + eps^2)`` >= ``|sin psi|``
#: [-]; it adds ``eps`` times a slice's half-length at heading 0 (6 mm for the SUV's slices).
_ABS_EPS = 1e-2
#: Slices of the ego's body in the rectangle model (one NLP row each per obstacle and node).
RECTANGLE_SLICES = 4


class RectangleCollision(_BodyPointSlots):
    """The ego's body rectangle at its heading against the obstacle's rectangle (grown by the
    lateral buffer), exact at heading 0 up to about 2 cm: the body cut into ``n_slices`` equal
    slices across its length, one row per slice.

    Separating-axis argument: two rectangles are disjoint if their projections on one axis are. On
    the obstacle's two axes (along and across the road) a slice (half-sizes ``c = ae / n`` along
    the body, ``be`` across; ``ae``, ``be`` the body's half-sizes; heading ``psi`` relative to the
    road; centre ``d_i = (2 i - n + 1) c`` along the body from the ego's centre) reaches
    ``c |cos psi| + be |sin psi|`` along and ``be |cos psi| + c |sin psi|`` across, so it misses the
    obstacle if its centre ``(s + d_i cos psi, y_e + d_i sin psi)`` lies outside the rectangle of
    half-sizes::

        A(psi) = ao + c cos psi + be |sin psi|,   B(psi) = bo + be cos psi + c |sin psi|

    around the obstacle's centre (``ao = L_o / 2``, ``bo = W_o / 2 + y_buffer``; ``|psi| < 90 deg``,
    ``|sin psi|`` smoothed from above, :data:`_ABS_EPS`). The slices tile the body, so the body
    misses the obstacle if every slice does; at ``psi = 0`` the union of the slices' rectangles is
    the exact Minkowski sum of the two bodies. As in :class:`CircleCollision`, each rectangle is
    replaced by the smooth convex super-ellipse through its corners with lateral semi-axis
    ``dw = B + m`` (``m`` = :data:`RECTANGLE_SIDE_MARGIN_M`), ``dl = A / (1 - (B / dw)^2)^(1/p)``;
    row of slice ``i`` at a node::

        active_k [(((s_i - s_k) / (dl + T_s zeta))^p + ((y_i - y_k) / dw)^2)^(1/p) - 1] >= 0.

    Slices rather than one rectangle for the whole body: the ``|sin psi|`` terms carry a slice's
    half-length instead of the body's, so the rows bend less with the heading near 0 and the
    smoothing costs ``c eps`` instead of ``ae eps``; the slice centres turn with the body, as
    the circles do.

    Conservative for any heading (``tests/test_collision.py`` samples it); the side
    over-approximation at heading 0 is ``m + c eps``: 0.021 m for the SUV (4.8 m x 1.9 m), against
    0.13 m for six circles. Frenet coordinates: exact on a straight road.

    Slot layout: ``[dl, dw, active_0..active_N, s_0..s_N, y_0..y_N, ao, bo, ae, be]``: a slice's
    heading-0 semi-axes and the ellipse's per-node entries at the ellipse's places (so
    :data:`COLLISION` and :mod:`ltplan.blocking` read it), the half-sizes last.
    """

    EXTRA_FIELDS = ("ao", "bo", "ae", "be")
    INACTIVE_EXTRAS = (1.0, 1.0, 1.0, 1.0)

    def __init__(self, n_slices: int = RECTANGLE_SLICES):
        self.n_slices = int(n_slices)
        #: NLP rows per slot and node (one per slice)
        self.n_rows = self.n_slices

    @staticmethod
    def semi_axes_at(ao, bo, ae, be, psi=0.0):
        """``(dl, dw)`` [m] of the super-ellipse for half-sizes ``ao, bo`` (obstacle, buffer
        included) and ``ae, be`` (ego) at body heading ``psi`` [rad] (numbers or CasADi symbols)."""
        cos, sin, sqrt = (ca.cos, ca.sin, ca.sqrt) if _is_casadi(psi) else (np.cos, np.sin, np.sqrt)
        abs_sin = sqrt(sin(psi) ** 2 + _ABS_EPS ** 2)
        return super_ellipse_through(ao + ae * cos(psi) + be * abs_sin, bo + be * cos(psi) + ae * abs_sin,
                                     RECTANGLE_SIDE_MARGIN_M)

    def parameters(self, obstacle, ego_length_m: float, ego_width_m: float, y_buffer_m: float,
                   s_ego_m: float, node_times_s) -> np.ndarray:
        """The slot of ``obstacle`` for nodes at ``node_times_s`` [s] from now (as
        :meth:`EllipseCollision.parameters`)."""
        ellipse_semi_axes(ego_length_m, ego_width_m, obstacle.length_m, obstacle.width_m, y_buffer_m)  # checks
        sizes = [0.5 * obstacle.length_m, 0.5 * obstacle.width_m + y_buffer_m, 0.5 * ego_length_m, 0.5 * ego_width_m]
        dl, dw = self.semi_axes_at(sizes[0], sizes[1], sizes[2] / self.n_slices, sizes[3])  # a slice, heading 0
        return np.concatenate([[dl, dw], *predicted_nodes(obstacle, s_ego_m, node_times_s), sizes])

    def reach(self, p) -> tuple[float, float]:
        """``(ahead, beside)`` [m] as :meth:`EllipseCollision.reach` at heading 0: a slice's ``dl``
        plus the outermost slice's offset ``(n - 1) ae / n`` along the road, ``dw`` across it."""
        o = self.unpack(p)
        return float(o["dl"] + (self.n_slices - 1) * o["ae"] / self.n_slices), float(o["dw"])

    def point_values(self, node, s, y_e, psi, zeta, ts: float) -> list:
        """Super-ellipse value (>= 1: outside) of every body slice at ego centre ``(s, y_e)`` [m],
        body heading ``psi`` [rad] and collision-avoidance speed ``zeta`` [m/s] at one node."""
        o = self._named(node)
        c = o["ae"] / self.n_slices  # the slices' half-length
        dl, dw = self.semi_axes_at(o["ao"], o["bo"], c, o["be"], psi)
        offsets = [(2 * i - self.n_slices + 1) * c for i in range(self.n_slices)]
        return body_point_values(s, y_e, psi, offsets, o, dl + ts * zeta, dw)


#: The collision models of ``PlannerConfig.collision``.
COLLISION_MODELS = ("circles", "rectangle", "ellipse")


def collision_model(config) -> "EllipseCollision | CircleCollision | RectangleCollision":
    """The collision model of a :class:`~ltplan.config.PlannerConfig`."""
    if config.collision == "ellipse":
        return COLLISION
    if config.collision == "rectangle":
        return RectangleCollision()
    return CircleCollision(config.collision_circles)


def _is_casadi(x) -> bool:
    return isinstance(x, (ca.SX, ca.MX, ca.DM))
