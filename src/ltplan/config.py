"""Settings of a planner: the problem (:class:`PlannerConfig`) and the solver (:class:`SolverOptions`).

The two are kept apart as acados keeps its OCP description apart from its solver options: a
:class:`PlannerConfig` fixes the structure of the NLP (model, horizon, sample time, weights,
limits, obstacle slots), so one compiled NLP serves every vehicle for it; :class:`SolverOptions`
says how that NLP is solved (back end, iteration and time limits, tolerance, code generation,
warm start, QP solver). Neither builds anything.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .errors import InputError

#: Load-transfer formulations of PlannerConfig.formulation (see ltplan.models.double_track).
FORMULATIONS = ("consistent", "paper")
#: Collision models of PlannerConfig.collision (see ltplan.collision).
COLLISIONS = ("circles", "rectangle", "ellipse")
#: Road bounds of PlannerConfig.road_bound: on the body's corners or on its centre (8j).
ROAD_BOUNDS = ("corners", "centre")
#: Constraint handling of PlannerConfig.constraints.
CONSTRAINT_MODES = ("soft", "hard")
#: Largest number of circles covering the ego's body (PlannerConfig.collision_circles).
MAX_COLLISION_CIRCLES = 12
#: QP solvers of the ``rti`` back end (SolverOptions.qp_solver; CasADi conic plugins).
QP_SOLVERS = ("osqp", "hpipm", "qpoases", "qrqp", "proxqp", "daqp")
#: QP Hessians of the ``sqp`` back end (:attr:`SolverOptions.hessian`).
HESSIANS = ("gauss-newton", "exact", "auto")
#: Largest horizon N a planner accepts (the one place this bound is checked).
MAX_HORIZON = 200


@dataclass(frozen=True)
class Weights:
    """Cost weights of eq. 8 (docs/model.md, "Cost weights"), in the new planner's units.

    ``q``: outputs ``[y_e (m), v (m/s), v - zeta (m/s)]``; ``r``: input rates and ``s``: inputs,
    both for ``[delta (rad), F_X (N), u_CA (m/s^2)]``; ``t``: slip-excess weight of J_alpha
    [1/rad^2]. Each planner model converts the input weights to its own inputs (for the
    reference planners through ``psidot = v_ref delta / L`` and ``a = F_X / m``), so that all
    planners weigh the same motion alike.
    """

    q: tuple[float, float, float] = (4.0, 1.0, 0.25)
    r: tuple[float, float, float] = (2500.0, 1e-6, 1.0)
    s: tuple[float, float, float] = (25.0, 4e-8, 0.1)
    t: float = 1e4


@dataclass(frozen=True)
class PlannerConfig:
    """Everything that fixes the structure of one planner's NLP (no vehicle numbers: those are
    NLP parameters, see :mod:`ltplan.models.parameters`).

    Attributes
    ----------
    model: a registered planner model (``particle``, ``kinematic``, ``double_track`` = ``new``).
    horizon: number of shooting intervals N (1 to :data:`MAX_HORIZON`).
    ts_s: sample time T_s [s], in (0, 1].
    weights: :class:`Weights`.
    a_y_max_mps2: optional lateral-acceleration limit [m/s^2] (linear-region experiment).
    max_obstacles: number of obstacle slots in the NLP (unused slots are switched off).
    y_buffer_m: lateral buffer added to the ellipse half-width (F9) [m].
    tyre: ``smooth`` or ``exact`` eq. 7 tyre inside the optimiser (double track only).
    rk4_substeps: RK4 steps per shooting interval.
    v_min_power_mps: speed below which the power limit is evaluated at this speed (F8) [m/s].
    formulation: the lateral acceleration of the double track's load transfer: ``consistent``
        (default: a lag of sum(F_y)/m, with the wheel-load rows: no planned wheel lift) or
        ``paper`` (``a_y = v_x r``, F2, no wheel-load rows: the paper's NLP, which ``ltplan
        paper`` uses); docs/model.md §2.3, "Load-transfer formulation", for the measurements.
    min_wheel_load_fraction: in the consistent formulation every planned wheel load is at
        least this fraction of the wheel's static load [-], in [0, 1) (0: no rows).
    collision: ``rectangle`` (default: the body's rectangle at its heading against the
        obstacle's, one super-ellipse row per body slice and obstacle, exact at heading 0 up to 0.021 m; the
        only model that passes every suite scenario, docs/model.md, "Collision models"),
        ``circles`` (the body covered by ``collision_circles`` circles at its heading, each
        outside a super-ellipse that contains the obstacle's rectangle) or ``ellipse`` (the
        paper's: the ego a point outside an ellipse enlarged by sqrt(2), F9); :mod:`ltplan.collision`.
    collision_circles: number of circles covering the ego's body (``circles`` only), 1 to
        :data:`MAX_COLLISION_CIRCLES`; default 6 (side over-approximation 0.13 m for the SUV,
        0.22 m with 4): the fewest that lets the SUV through a 2.5 m gap between two cars with
        the 0.15 m buffer on each.
    road_bound: ``centre`` (the paper's 8j: the centre's y_e within the road less half the
        width) or ``corners`` (the body's four corners at its heading within the road edges).
    constraints: ``hard`` or ``soft``: the road-corner, collision, ``|a_y|`` and wheel-load rows
        relaxed by non-negative slacks (one per stage and group) with the exact L1 penalty
        ``slack_weight`` x slack in the cost, so the NLP is feasible from any measured state
        (the centre bound of ``road_bound="centre"`` stays a hard variable bound).
    slack_weight: the L1 penalty per unit slack (rows in their scaled units: m for the road
        corners, the collision value, ``a_y / a_y,max``, ``F_z / F_z,static``) [-]; exact (the
        soft NLP has the hard one's solution whenever that exists) when above the largest
        multiplier of those rows (docs/model.md, "Soft constraints", for how it was chosen).
    blocked_road_stop: brake to a stop in front of static obstacles that leave no lateral room
        under the collision model, also beyond the horizon (:mod:`ltplan.blocking`,
        :meth:`ltplan.planner.Planner.blocked_braking`); off: only the NLP and its fallbacks act.
    passing_restart: when the warm-started solution brakes below a fraction of the reference
        speed with an obstacle in the horizon, solve once more from a guess that drives on at
        the reference speed past the obstacles, and keep the cheaper solution
        (:meth:`ltplan.planner.Planner._passing_restart`): the warm start can hold the NLP in the
        local optimum of braking behind a car it could pass. Off in the paper's mode.
    """

    model: str = "double_track"
    horizon: int = 25
    ts_s: float = 0.1
    weights: Weights = field(default_factory=Weights)
    a_y_max_mps2: float | None = None
    max_obstacles: int = 4
    y_buffer_m: float = 0.15
    tyre: str = "smooth"
    rk4_substeps: int = 1
    v_min_power_mps: float = 5.0
    formulation: str = "consistent"
    min_wheel_load_fraction: float = 0.1
    collision: str = "rectangle"
    collision_circles: int = 6
    road_bound: str = "corners"
    constraints: str = "hard"
    slack_weight: float = 1e5
    blocked_road_stop: bool = True
    passing_restart: bool = True

    def __post_init__(self) -> None:
        from .models import planner_name  # the registry knows the model names and aliases

        object.__setattr__(self, "model", planner_name(self.model))
        if isinstance(self.horizon, bool) or not isinstance(self.horizon, int) or not (1 <= self.horizon <= MAX_HORIZON):
            raise InputError("", "horizon", f"must be an integer from 1 to {MAX_HORIZON}", self.horizon)
        if not (isinstance(self.ts_s, (int, float)) and math.isfinite(self.ts_s) and 0 < self.ts_s <= 1.0):
            raise InputError("", "ts_s", "must be in (0, 1] s", self.ts_s)
        if self.horizon * self.ts_s > 20.0 + 1e-9:
            raise InputError("", "horizon", f"horizon x ts_s = {self.horizon * self.ts_s:g} s is absurdly long "
                             "(max 20 s)", self.horizon)
        if self.a_y_max_mps2 is not None and not (self.a_y_max_mps2 > 0):
            raise InputError("", "a_y_max_mps2", "must be positive", self.a_y_max_mps2)
        if not isinstance(self.max_obstacles, int) or self.max_obstacles < 0:
            raise InputError("", "max_obstacles", "must be a non-negative integer", self.max_obstacles)
        if self.tyre not in ("smooth", "exact"):
            raise InputError("", "tyre", "must be 'smooth' or 'exact'", self.tyre)
        if self.formulation not in FORMULATIONS:
            raise InputError("", "formulation", f"must be one of {', '.join(FORMULATIONS)}", self.formulation)
        frac = self.min_wheel_load_fraction
        if isinstance(frac, bool) or not isinstance(frac, (int, float)) or not (0.0 <= frac < 1.0):
            raise InputError("", "min_wheel_load_fraction", "must be a number in [0, 1)", frac)
        if self.collision not in COLLISIONS:
            raise InputError("", "collision", f"must be one of {', '.join(COLLISIONS)}", self.collision)
        n = self.collision_circles
        if isinstance(n, bool) or not isinstance(n, int) or not (1 <= n <= MAX_COLLISION_CIRCLES):
            raise InputError("", "collision_circles", f"must be an integer from 1 to {MAX_COLLISION_CIRCLES}", n)
        if self.road_bound not in ROAD_BOUNDS:
            raise InputError("", "road_bound", f"must be one of {', '.join(ROAD_BOUNDS)}", self.road_bound)
        if self.constraints not in CONSTRAINT_MODES:
            raise InputError("", "constraints", f"must be one of {', '.join(CONSTRAINT_MODES)}", self.constraints)
        w = self.slack_weight
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not (math.isfinite(w) and w > 0):
            raise InputError("", "slack_weight", "must be a positive number", w)
        for name in ("blocked_road_stop", "passing_restart"):
            if not isinstance(getattr(self, name), bool):
                raise InputError("", name, "must be true or false", getattr(self, name))


@dataclass(frozen=True)
class SolverOptions:
    """How a planner's NLP is solved.

    Attributes
    ----------
    solver: a registered back end (:func:`ltplan.available_solvers`): ``ipopt`` (default),
        ``fatrop`` (the same NLP in stage-wise form), ``rti`` (real-time iteration: one
        Gauss-Newton SQP step per planner step), ``sqp`` (Gauss-Newton SQP to convergence on the
        stage-wise NLP, HPIPM QPs), ``opti`` (the paper-style CasADi Opti formulation, for
        comparison).
    max_iter: NLP iterations per step.
    tol: KKT tolerance of the scaled NLP.
    max_cpu_time_s: IPOPT's CPU-time limit per step [s] (FATROP has none); never above the
        time budget.
    time_budget_s: the hard time budget of one planner step [s]; ``None``: the sample time T_s
        with generated code, else ``max_cpu_time_s`` (:meth:`budget_s`; the NLP in CasADi's
        virtual machine is not real-time at T_s on a small machine). IPOPT gets it as
        ``max_wall_time`` (and ``max_cpu_time`` no larger), also for the real-time iteration's
        cold steps; FATROP has no time option and CasADi's OSQP interface does not take OSQP's
        ``time_limit``, so those are bounded by ``max_iter`` only; the ``sqp`` back end (and
        the HPIPM real-time iteration's cold steps) checks it before each QP. A solve that runs out fails
        and the planner's fallback chain takes over at once (the ``sqp`` back end's last iterate
        counts as a plan only when it violates no constraint by more than ``tol``); a step over
        the budget is logged (``budget_overrun``).
    codegen: compile the NLP's functions to C (cached on disk, :mod:`ltplan.codegen`).
    warm_start: start each step from the shifted previous solution (primal and dual).
    qp_solver: the CasADi conic plugin of the ``rti`` back end (:data:`QP_SOLVERS`): ``hpipm``
        (the stage-wise QP with its structure, cold steps by the ``sqp`` back end) or one of
        ``osqp``, ``qpoases``, ``qrqp``, ``proxqp``, ``daqp`` (the QP of the problem's own layout,
        cold steps by IPOPT). The ``sqp`` back end always uses HPIPM.
    fused_step: with ``codegen``, the ``sqp`` back end and the HPIPM real-time iteration run each
        SQP iteration as one compiled C function (linearisation and HPIPM together,
        :mod:`ltplan.solvers.fused`); ``False``, or no C build possible: the linearisation and
        CasADi's QP call separately.
    hessian: the QP Hessian of the ``sqp`` back end (:data:`HESSIANS`): ``gauss-newton``
        (``2 J_r^T J_r``, always convex), ``exact`` (the Lagrangian's Hessian, with the
        Gauss-Newton one for the rest of a solve once an exact QP fails, its step has negative
        curvature or is not accepted in full) or ``auto`` (default: Gauss-Newton, switching to
        ``exact`` within a solve once it converges slowly). The exact one needs the fused step and
        a second, larger compiled function (built unoptimised, :data:`ltplan.solvers.fused.UNOPTIMISED`).
        ``auto`` is the default: where Gauss-Newton alone cycles (a node jumping from one side of
        an obstacle to the other and back: its Hessian lacks the collision rows' curvature), the
        exact Hessian converges in a few iterations (measurements in ``benchmarks/README.md``).
        The real-time iteration always uses Gauss-Newton.
    hpipm_dir: the HPIPM + BLASFEO pair the fused step links (:mod:`ltplan.solvers.fused`):
        ``None`` (default): ``$LTPLAN_HPIPM_DIR`` if set, else the CasADi wheel's; ``"wheel"``:
        the wheel's; else a directory holding ``libltplan_hpipm.so`` and ``libltplan_blasfeo.so``.
    """

    solver: str = "ipopt"
    max_iter: int = 200
    tol: float = 1e-5
    max_cpu_time_s: float = 5.0
    codegen: bool = False
    warm_start: bool = True
    qp_solver: str = "osqp"
    time_budget_s: float | None = None
    fused_step: bool = True
    hessian: str = "auto"
    hpipm_dir: str | None = None

    def budget_s(self, ts_s: float) -> float:
        """The time budget of one step [s] for a planner of sample time ``ts_s`` [s]:
        ``time_budget_s``, or by default ``ts_s`` with code generation and ``max_cpu_time_s``
        without it."""
        if self.time_budget_s is not None:
            return float(self.time_budget_s)
        return float(ts_s if self.codegen else self.max_cpu_time_s)

    def __post_init__(self) -> None:
        from .solvers import available_solvers  # the registry knows the back ends

        if self.solver not in available_solvers():
            raise InputError("", "solver", f"unknown solver; choose one of {', '.join(available_solvers())}",
                             self.solver)
        if isinstance(self.max_iter, bool) or not isinstance(self.max_iter, int) or self.max_iter < 1:
            raise InputError("", "max_iter", "must be a positive integer", self.max_iter)
        for name in ("tol", "max_cpu_time_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise InputError("", name, "must be a positive number", value)
        if self.qp_solver not in QP_SOLVERS:
            raise InputError("", "qp_solver", f"unknown QP solver; choose one of {', '.join(QP_SOLVERS)}",
                             self.qp_solver)
        if self.hessian not in HESSIANS:
            raise InputError("", "hessian", f"unknown Hessian; choose one of {', '.join(HESSIANS)}", self.hessian)
        if self.hpipm_dir is not None and not (isinstance(self.hpipm_dir, str) and self.hpipm_dir.strip()):
            raise InputError("", "hpipm_dir", "must be a directory, \"wheel\" or unset", self.hpipm_dir)
        budget = self.time_budget_s
        if budget is not None and not (isinstance(budget, (int, float)) and not isinstance(budget, bool)
                                       and math.isfinite(budget) and budget > 0):
            raise InputError("", "time_budget_s", "must be a positive number of seconds (or unset)", budget)
