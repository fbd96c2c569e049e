"""Receding-horizon planner: one OCP, warm-started from the shifted previous solution.

:meth:`Planner.step` takes the measured planner state (absolute ``s``), the previously applied
input, the obstacles at the current time and the road, and returns a :class:`PlanResult`. It
never raises on a failed solve (an IPOPT error, the iteration or CPU-time limit, a NaN, or a
start the NLP cannot represent). It falls back, in order, to

1. the shifted previous plan (the cold guess, i.e. the previous input held, when there is none),
   for up to ``max_fallback_steps`` consecutive failures, then
2. an emergency plan (:meth:`Planner.emergency_plan`): brake at ``EMERGENCY_DECEL_MU`` x mu g
   while a simple feedback holds the lane centre, simulated with the planner's own model over
   the horizon; the warm start is reset, so the next step solves cold.

Before solving, the planner looks beyond its horizon for a blocked road (:mod:`ltplan.blocking`:
static obstacles side by side leaving no room under its collision model). Once stopping in front
of one needs ``BLOCKED_BRAKE_MU`` x mu g, or the horizon reaches it, it brakes to a stop there
with the emergency law at the deceleration that stops it in front (:meth:`Planner.blocked_braking`),
flagged as an emergency plan with its own status; the NLP alone would see the cars only once its
horizon reaches them, too late from high speed (39 m for N = 13 at 30 m/s).

Every fallback is counted (:attr:`Planner.fallback_counts`), flagged in the result
(:attr:`PlanResult.fallback`: 0 none, 1 shifted plan, 2 emergency plan) and logged (logger
``ltplan.planner``, level INFO). A successful solve ends the fallback chain.

Every step has a hard time budget (:meth:`ltplan.config.SolverOptions.budget_s`; T_s with
generated code): the solver is stopped there (IPOPT's wall-time limit), which is a failed solve,
so the fallback chain takes over at once (the ``sqp`` back end hands back its last iterate as a
solve only when it satisfies every constraint to ``tol``). Steps over the budget are flagged (:attr:`PlanResult.budget_overrun`).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from dataclasses import dataclass

import numpy as np

from .blocking import blocked_distance
from .config import PlannerConfig, SolverOptions
from .constants import G
from .interrupts import InterruptLatch
from .models import planner_traits
from .models.parameters import vehicle_vector
from .obstacles import Obstacle
from .problem import V_MIN_NLP_MPS, Plan, PlannerProblem
from .road import Road
from .solvers import make_backend
from .vehicle import VehicleParams

log = logging.getLogger(__name__)

#: Fallback codes of :attr:`PlanResult.fallback` (the ``fallback`` log column) and their names.
FALLBACK_NONE, FALLBACK_SHIFTED, FALLBACK_EMERGENCY = 0, 1, 2
FALLBACK_KINDS = ("none", "shifted", "emergency")
#: Emergency plan: braking deceleration as a fraction of mu g ...
EMERGENCY_DECEL_MU = 0.8
#: ... and the total friction use it may reach with the lateral acceleration of lane keeping.
EMERGENCY_FRICTION_USE = 0.95
#: Lane-keeping feedback of the emergency plan: desired heading error -atan(K_Y e_y / v)
#: (``K_Y`` [1/s]), tracked by a yaw-rate command K_PSI (psi_d - psi_e) [1/s] plus the road's
#: curvature feed-forward; each model maps it to its lateral input (PlannerTraits.lateral_input).
EMERGENCY_K_Y = 0.6
EMERGENCY_K_PSI = 2.5
EMERGENCY_MAX_HEADING_RAD = 0.3
#: A blocked road ahead (ltplan.blocking): braking starts once stopping in front of it needs this
#: fraction of mu g ...
BLOCKED_BRAKE_MU = 0.4
#: ... and stops the ego centre this far [m] before the collision model's reach.
BLOCKED_MARGIN_M = 1.0
#: A measured speed this little below V_MIN_NLP_MPS (integration round-off) is raised to it.
V_MIN_TOLERANCE_MPS = 1e-3
#: Guess nodes inside an obstacle ellipse and closer than this fraction of its half-width ``dw``
#: to its centre line are moved this fraction of ``dw`` off the centre line (see
#: :meth:`Planner._push_out_of_obstacles`).
PUSH_OUT_BAND = 0.25
#: Passing restart (PlannerConfig.passing_restart): tried when the warm-started plan ends below
#: this fraction of the reference speed with an obstacle in the horizon ...
PASSING_RESTART_SPEED_FRACTION = 0.9
#: ... and the step so far used less than this fraction of its time budget.
PASSING_RESTART_BUDGET_FRACTION = 0.3
#: A solve whose largest slack exceeds this [row units] counts as using slack (soft constraints).
SLACK_TOL = 1e-4


@dataclass
class PlanResult:
    """What one planner step hands back.

    ``plan`` holds the states (absolute s) and inputs actually used; ``solved`` is the raw solve
    (``None`` if no solve was attempted, e.g. a start below the NLP's minimum speed);
    ``fallback`` is the fallback code (:data:`FALLBACK_NONE`, :data:`FALLBACK_SHIFTED`,
    :data:`FALLBACK_EMERGENCY`), ``fallback_kind`` its name (``"none"``, ``"shifted"``,
    ``"emergency"``); ``step_time_s`` the wall time of the whole step [s] and ``budget_overrun``
    whether it exceeded the step's time budget (:meth:`~ltplan.config.SolverOptions.budget_s`).
    """

    plan: Plan
    solved: Plan | None
    fallback: int = FALLBACK_NONE
    step_time_s: float = 0.0
    budget_overrun: bool = False

    @property
    def fallback_kind(self) -> str:
        return FALLBACK_KINDS[int(self.fallback)]

    @property
    def first_input(self) -> np.ndarray:
        return self.plan.inputs[0]


class Planner:
    """Receding-horizon planner: one :class:`~ltplan.problem.PlannerProblem`, solved each step by
    a solver back end (:mod:`ltplan.solvers`) warm-started from the shifted previous solution.

    ``vehicle``: the vehicle planned for (its numbers are NLP parameters, so planners of other
    vehicles with the same ``config`` and ``options`` share one built, compiled solver);
    ``config``: the problem; ``options``: the solver (default :class:`SolverOptions`);
    ``max_fallback_steps``: consecutive failed solves served by the shifted previous plan; the
    next consecutive failure (and any after it) gets the emergency plan.

    Attributes: ``problem``, ``backend`` (the solver back end), ``model`` (the planner model
    with this vehicle's numbers, for simulation and logging), ``traits``, ``budget_s`` (the time
    budget of one step [s]: the solver stops there and the fallback chain takes over),
    ``budget_overruns`` (steps over it so far) and ``slack_steps`` (successful solves whose
    largest slack exceeded :data:`SLACK_TOL`, soft constraints; each plan's is ``max_slack``).
    """

    def __init__(self, vehicle: VehicleParams, config: PlannerConfig | None = None,
                 options: SolverOptions | None = None, max_fallback_steps: int = 3):
        if isinstance(max_fallback_steps, bool) or not isinstance(max_fallback_steps, int) or max_fallback_steps < 0:
            raise ValueError(f"max_fallback_steps must be a non-negative integer, not {max_fallback_steps!r}")
        self.vehicle = vehicle
        self.config = config = config or PlannerConfig()
        self.options = options = options or SolverOptions()
        self.problem = PlannerProblem.for_config(config)
        self.backend = make_backend(self.problem, options)
        self.traits = planner_traits(config.model)
        self.model = self.traits.build(vehicle, config)
        self.vehicle_p = vehicle_vector(vehicle)
        self.warm_start = options.warm_start
        self.max_fallback_steps = max_fallback_steps
        self._step_fn = self.model.rk4_step(config.ts_s, config.rk4_substeps)
        self._prev: Plan | None = None  # last plan (absolute s)
        self._duals: tuple[np.ndarray, np.ndarray] | None = None
        self.consecutive_failures = 0
        self.fallback_counts = {"shifted": 0, "emergency": 0}
        self.n_steps = 0
        self.budget_s = options.budget_s(config.ts_s)
        self.budget_overruns = 0
        #: solves whose plan relaxed a soft constraint by more than SLACK_TOL
        self.slack_steps = 0
        self.passing_restarts = 0        # passing restarts tried ...
        self.passing_restarts_taken = 0  # ... and the steps whose plan came from one
        self._step_start = 0.0
        #: steps that braked for a blocked road ahead (blocked_braking), and whether it is braking
        self.blocked_steps = 0
        self._braking_for_block = False

    def reset(self) -> None:
        """Forget the warm start (next step starts cold)."""
        self._prev = None
        self._duals = None

    # -- guesses ------------------------------------------------------------------------------
    def _cold_guess(self, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        mod, N, ts = self.model, self.config.horizon, self.config.ts_s
        states = np.tile(x0, (N + 1, 1)).astype(float)
        v = max(x0[mod.ix("v")], 0.5)
        for k in range(N + 1):
            states[k, mod.ix("s")] = x0[mod.ix("s")] + v * k * ts
            states[k, mod.ix("x_t")] = k * ts
            states[k, mod.ix("psi_e")] = 0.0
        states[:, mod.ix("zeta")] = v
        inputs = np.zeros((N, mod.nu))
        return states, inputs

    def _shifted(self, prev: Plan, x0: np.ndarray, road: Road) -> tuple[np.ndarray, np.ndarray]:
        """Previous plan shifted by one stage, its tail extended with the last input."""
        mod, ts = self.model, self.config.ts_s
        states = np.vstack([prev.states[1:], prev.states[-1:]])
        inputs = np.vstack([prev.inputs[1:], prev.inputs[-1:]])
        last = states[-2]
        kappa = float(road.kappa(last[mod.ix("s")]))
        tail = np.asarray(self._step_fn(last, inputs[-1], kappa)).ravel()
        states[-1] = tail if np.all(np.isfinite(tail)) else last
        states[:, mod.ix("x_t")] -= ts
        states[0] = x0
        return states, inputs

    def _push_out_of_obstacles(self, states: np.ndarray, obstacles: np.ndarray, s_ego: float,
                               y_bounds: tuple[float, float]) -> np.ndarray:
        """Nudge guess nodes that sit inside an obstacle ellipse on its centre line to one side.

        On the centre line the ellipse's lateral gradient vanishes, so a gradient-based solver
        cannot pick a side there (it would brake instead). Nodes inside the NLP's stretched
        ellipse and within ``PUSH_OUT_BAND * dw`` of its centre line are moved to
        ``PUSH_OUT_BAND * dw`` off it, on the side with more room to the lane bounds. Nodes
        already off the centre line are left alone: the solver moves them out along the
        gradient, and a large jump here would only leave shooting defects for it to undo (with a
        jump to the ellipse's edge, the steps where the static car enters the horizon needed up
        to 17 IPOPT iterations instead of up to 14).
        """
        mod, col = self.model, self.problem.collision
        iy, is_, iz = mod.ix("y_e"), mod.ix("s"), mod.ix("zeta")
        out = states.copy()
        for p in obstacles:
            node = col.node(p, slice(1, None))  # nodes 1..N
            if not np.any(node["active"] > 0.5):
                continue
            ell = col.value(node, out[1:, is_] - s_ego, out[1:, iy], out[1:, iz], self.config.ts_s)
            y_o, dw = node["y"], node["dw"]
            on_centre = (node["active"] > 0.5) & (ell < 1.0) & (np.abs(out[1:, iy] - y_o) < PUSH_OUT_BAND * dw)
            if not on_centre.any():
                continue
            room_left = y_bounds[1] - (y_o + dw)
            room_right = (y_o - dw) - y_bounds[0]
            side = np.where(room_left >= room_right, 1.0, -1.0)
            target = np.clip(y_o + side * PUSH_OUT_BAND * dw, y_bounds[0], y_bounds[1])
            out[1:, iy] = np.where(on_centre, target, out[1:, iy])
        return out

    def _guess_parameters(self, states: np.ndarray, x0_rel: np.ndarray, u_prev: np.ndarray, road: Road,
                          s_ego: float, y_ref: float, v_ref: float, obstacles: np.ndarray,
                          y_bounds: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
        """The solver's guess from ``states`` (absolute s): pushed off the obstacles' centre lines
        (:meth:`_push_out_of_obstacles`), s relative to ``s_ego``; and the NLP parameters for it
        (the road's curvature taken at the guess's nodes, ``obstacles`` the numeric slots)."""
        is_ = self.model.ix("s")
        states = self._push_out_of_obstacles(states, obstacles, s_ego, y_bounds)  # a copy
        kappa_nodes = np.asarray(road.kappa(states[:, is_]), dtype=float)
        states[:, is_] -= s_ego
        p = self.problem.parameters(self.vehicle_p, x0_rel, u_prev, kappa_nodes, y_ref, v_ref, obstacles, y_bounds,
                                    (self.vehicle.length_m, self.vehicle.width_m))
        return states, p

    def _wants_passing_restart(self, solved: Plan, obstacles: np.ndarray, v_ref: float) -> bool:
        """Whether to try :meth:`_passing_restart` after the warm-started solve ``solved``: on,
        solved, ending below PASSING_RESTART_SPEED_FRACTION x ``v_ref`` [m/s] with an obstacle
        slot active in the horizon, and time left (PASSING_RESTART_BUDGET_FRACTION of the budget)."""
        if not (self.config.passing_restart and solved.success and v_ref > 0):
            return False
        if solved.states[-1, self.model.ix("v")] >= PASSING_RESTART_SPEED_FRACTION * v_ref:
            return False
        col = self.problem.collision
        if not any(np.any(col.node(o, slice(1, None))["active"] > 0.5) for o in obstacles):
            return False
        return time.perf_counter() - self._step_start < PASSING_RESTART_BUDGET_FRACTION * self.budget_s

    def _passing_restart(self, solved: Plan, raw: dict, x0_rel: np.ndarray, u_prev: np.ndarray, road: Road,
                         s_ego: float, y_ref: float, v_ref: float, obstacles: np.ndarray,
                         y_bounds: tuple[float, float], bounds) -> tuple[Plan, dict]:
        """Solve once more from a guess that drives on at the reference speed (pushed off the
        obstacles' centre lines as every guess is) and return the cheaper of that solution and
        the warm-started one (``solved``, ``raw``); the returned plan's solve time is both solves'.

        Warm-started from a plan that brakes behind a car, the NLP stays in that local optimum
        even where the next lane is free; a guess that passes lets it find the other one."""
        mod = self.model
        x_guess = x0_rel.copy()
        x_guess[mod.ix("v")] = max(float(x0_rel[mod.ix("v")]), v_ref)
        states, inputs = self._cold_guess(x_guess)
        states[0], inputs[0] = x0_rel, u_prev
        states[:, mod.ix("s")] += s_ego
        states, p = self._guess_parameters(states, x0_rel, u_prev, road, s_ego, y_ref, v_ref, obstacles, y_bounds)
        raw = {k: v.copy() if isinstance(v, np.ndarray) else v for k, v in raw.items()}  # a back end may reuse buffers
        solved = dataclasses.replace(solved, states=solved.states.copy(), inputs=solved.inputs.copy())
        alt, alt_raw = self.backend.solve(p, states, inputs, bounds, None)
        total = solved.solve_time_s + alt.solve_time_s
        self.passing_restarts += 1
        better = alt.success and np.isfinite(alt.cost) and alt.cost < solved.cost
        if better:
            self.passing_restarts_taken += 1
            log.info("step %d: the passing restart's plan is cheaper (%.4g < %.4g)", self.n_steps, alt.cost,
                     solved.cost)
        chosen, chosen_raw = (alt, alt_raw) if better else (solved, raw)
        chosen.solve_time_s = total
        return chosen, chosen_raw

    # -- emergency plan -----------------------------------------------------------------------
    def emergency_input(self, x: np.ndarray, u_prev: np.ndarray, kappa: float, y_ref: float,
                        decel_mps2: float | None = None) -> np.ndarray:
        """One input of the emergency law at state ``x``: brake, hold the lane centre ``y_ref``.

        Longitudinal: decelerate at ``decel_mps2`` [m/s^2] (default ``EMERGENCY_DECEL_MU`` mu g,
        never more), less near standstill so that the
        speed reaches 0 at the end of a sample instead of going negative. Lateral: a yaw-rate
        command from the heading and lane errors (plus the road curvature), limited so that
        braking and lateral acceleration together use at most ``EMERGENCY_FRICTION_USE`` of the
        friction, mapped to this model's lateral input and held within its angle and rate limits.
        """
        mod, veh, ts = self.model, self.vehicle, self.config.ts_s
        mu_g = veh.mu * G
        v = max(float(x[mod.ix("v")]), 0.0)
        psi_e, y_e, zeta = float(x[mod.ix("psi_e")]), float(x[mod.ix("y_e")]), float(x[mod.ix("zeta")])
        decel = EMERGENCY_DECEL_MU * mu_g
        if decel_mps2 is not None:
            decel = min(max(float(decel_mps2), 0.0), decel)
        a_brake = min(decel, v / ts)
        a_lat_max = math.sqrt(max(EMERGENCY_FRICTION_USE**2 - (decel / mu_g)**2, 0.0)) * mu_g
        u = np.zeros(mod.nu)
        # lateral: desired yaw rate, mapped to the model's lateral input within its limits
        v_fb = max(v, 1.0)
        psi_d = -math.atan(EMERGENCY_K_Y * (y_e - y_ref) / v_fb)
        psi_d = min(max(psi_d, -EMERGENCY_MAX_HEADING_RAD), EMERGENCY_MAX_HEADING_RAD)
        psidot = kappa * v + EMERGENCY_K_PSI * (psi_d - psi_e)
        if v > 1e-6:
            psidot = min(max(psidot, -a_lat_max / v), a_lat_max / v)
        u[0] = self.traits.lateral_input(psidot, x, u_prev, mod, veh, ts, V_MIN_NLP_MPS)
        u[1] = self.traits.longitudinal_input(-a_brake, veh)
        # u_CA: keep the collision-avoidance speed zeta with the speed, never below 0
        u_ca = -a_brake + (v - zeta) / (2 * ts)
        u[2] = min(max(u_ca, -zeta / ts, -50.0), 50.0)
        return u

    def emergency_plan(self, x0: np.ndarray, u_prev: np.ndarray, road: Road, y_ref: float,
                       status: str = "emergency plan", decel_mps2: float | None = None) -> Plan:
        """The emergency plan from ``x0`` (absolute s): :meth:`emergency_input` (braking at
        ``decel_mps2`` [m/s^2], default its own) applied in closed loop to the planner's own
        model over the horizon (speed clipped at 0)."""
        mod, N = self.model, self.config.horizon
        iv, izeta = mod.ix("v"), mod.ix("zeta")
        states = np.zeros((N + 1, mod.nx))
        inputs = np.zeros((N, mod.nu))
        x = np.asarray(x0, dtype=float).copy()
        x[iv] = max(x[iv], 0.0)
        x[izeta] = max(x[izeta], 0.0)
        states[0] = x
        u_before = np.asarray(u_prev, dtype=float)
        for k in range(N):
            kappa = float(road.kappa(x[mod.ix("s")]))
            u = self.emergency_input(x, u_before, kappa, y_ref, decel_mps2)
            x_next = np.asarray(self._step_fn(x, u, kappa)).ravel()
            if not np.all(np.isfinite(x_next)):  # keep the plan finite: hold the last state
                x_next = x.copy()
                x_next[mod.ix("x_t")] += self.config.ts_s
            x_next[iv] = max(x_next[iv], 0.0)
            x_next[izeta] = max(x_next[izeta], 0.0)
            inputs[k], states[k + 1] = u, x_next
            x, u_before = x_next, u
        return Plan(success=False, status=status, iterations=0, solve_time_s=0.0, cost=float("nan"),
                    states=states, inputs=inputs)

    # -- one step -----------------------------------------------------------------------------
    def obstacle_parameters(self, obstacles: list[Obstacle], s_ego: float) -> np.ndarray:
        """Obstacle slot parameters, one row per obstacle (:mod:`ltplan.collision`: semi-axes,
        then each obstacle's own prediction at the nodes ``t_k = k T_s``, s relative to the ego)."""
        veh, col, cfg = self.vehicle, self.problem.collision, self.config
        times = cfg.ts_s * np.arange(cfg.horizon + 1)
        rows = [col.parameters(o, veh.length_m, veh.width_m, cfg.y_buffer_m, s_ego, times) for o in obstacles]
        return np.array(rows, dtype=float).reshape(-1, col.slot_size(cfg.horizon + 1))

    def blocked_braking(self, x0: np.ndarray, obstacles: list[Obstacle], y_bounds: tuple[float, float],
                        slots: np.ndarray | None = None) -> float | None:
        """The deceleration [m/s^2] that stops the ego (state ``x0``, absolute s) ``BLOCKED_MARGIN_M``
        before a blocked road ahead (:func:`ltplan.blocking.blocked_distance` under this planner's
        collision model), capped at ``EMERGENCY_DECEL_MU`` mu g; ``None`` while no braking is
        needed: nothing blocks, or stopping needs less than ``BLOCKED_BRAKE_MU`` mu g, the stop
        point lies beyond the horizon's reach at the current speed (``N T_s v``; within it the
        NLP, which cannot plan past the blockage, only fails or crawls) and braking has not
        begun (once begun it goes on while the road stays blocked). ``slots``: the obstacles'
        numeric collision slots (:meth:`obstacle_parameters` at ``x0``), computed if not given."""
        if not self.config.blocked_road_stop or not obstacles:
            return None
        mod = self.model
        s_ego = float(x0[mod.ix("s")])
        if slots is None:
            slots = self.obstacle_parameters(obstacles, s_ego)
        d = blocked_distance(obstacles, slots, self.problem.collision, s_ego, self.vehicle.length_m, y_bounds)
        if not math.isfinite(d):
            self._braking_for_block = False
            return None
        d -= BLOCKED_MARGIN_M
        v, mu_g = max(float(x0[mod.ix("v")]), 0.0), self.vehicle.mu * G
        need = v * v / (2.0 * d) if d > 0 else math.inf
        # the NLP cannot plan past it: brake at the latest when the horizon reaches it
        seen = d <= self.config.horizon * self.config.ts_s * max(v, V_MIN_NLP_MPS)
        if need < BLOCKED_BRAKE_MU * mu_g and not seen and not self._braking_for_block:
            return None
        self._braking_for_block = True
        return min(need, EMERGENCY_DECEL_MU * mu_g)

    def step(self, x: np.ndarray, u_prev: np.ndarray, obstacles: list[Obstacle], road: Road,
             y_ref: float, v_ref: float, y_bounds: tuple[float, float]) -> PlanResult:
        """Plan from state ``x`` (absolute s, x_t is reset to 0 here), timed against the budget."""
        t0 = self._step_start = time.perf_counter()
        result = self._step(x, u_prev, obstacles, road, y_ref, v_ref, y_bounds)
        result.step_time_s = time.perf_counter() - t0
        result.budget_overrun = result.step_time_s > self.budget_s
        if result.budget_overrun:
            self.budget_overruns += 1
            log.info("step %d: %.3f s, over the time budget of %.3f s", self.n_steps, result.step_time_s,
                     self.budget_s)
        return result

    def _step(self, x, u_prev, obstacles, road, y_ref, v_ref, y_bounds) -> PlanResult:
        mod = self.model
        self.n_steps += 1
        x0 = np.asarray(x, dtype=float).copy()
        x0[mod.ix("x_t")] = 0.0
        finite_state = bool(np.all(np.isfinite(x0)))
        if not finite_state:  # go on from the previous plan's prediction of the missing entries
            predicted = self._prev.states[1].copy() if self._prev is not None else np.zeros(mod.nx)
            predicted[mod.ix("x_t")] = 0.0
            x0 = np.where(np.isfinite(x0), x0, predicted)
        s_ego = x0[mod.ix("s")]
        u_prev = np.asarray(u_prev, dtype=float)
        if not np.all(np.isfinite(u_prev)):
            u_prev = self._prev.inputs[0].copy() if self._prev is not None else np.zeros(mod.nu)
        # the shifted previous plan: the warm start's guess and the first fallback
        shifted = self._shifted(self._prev, x0, road) if self._prev is not None else None
        use_warm = self.warm_start and shifted is not None
        if use_warm:
            states, inputs = shifted[0].copy(), shifted[1].copy()
        else:
            states, inputs = self._cold_guess(x0)
            inputs[0] = u_prev
        if shifted is None:  # no previous plan: the fallback holds the previous input
            shifted = self._cold_guess(x0)
            shifted[1][:] = u_prev
        obs = self.obstacle_parameters(obstacles, s_ego) if finite_state else None
        decel = self.blocked_braking(x0, obstacles, y_bounds, obs) if finite_state else None
        if decel is not None:  # a blocked road ahead: brake to a stop in front of it
            plan = self.emergency_plan(x0, u_prev, road, y_ref, decel_mps2=decel,
                                       status=f"road blocked ahead: braking to a stop at {decel:.2f} m/s^2")
            self.reset()
            self.consecutive_failures = 0
            self.blocked_steps += 1
            self.fallback_counts["emergency"] += 1
            log.info("step %d: road blocked ahead; braking at %.2f m/s^2", self.n_steps, decel)
            return PlanResult(plan=plan, solved=None, fallback=FALLBACK_EMERGENCY)
        solved: Plan | None = None
        raw: dict | None = None
        if not finite_state:
            reason = "non-finite state"
        elif x0[mod.ix("v")] < V_MIN_NLP_MPS - V_MIN_TOLERANCE_MPS:
            reason = f"speed {x0[mod.ix('v')]:.3f} m/s below the planner's minimum {V_MIN_NLP_MPS:g} m/s"
        else:
            reason = None
            x0[mod.ix("v")] = max(x0[mod.ix("v")], V_MIN_NLP_MPS)  # rounding below the bound
            x0_rel = x0.copy()
            x0_rel[mod.ix("s")] = 0.0
            rel_states, p = self._guess_parameters(states, x0_rel, u_prev, road, s_ego, y_ref, v_ref, obs, y_bounds)
            bounds = self.problem.variable_bounds(self.vehicle, y_bounds)
            duals = None
            if use_warm and self._duals is not None:
                duals = self.backend.shift_duals(*self._duals)
            latch = InterruptLatch()
            try:
                with latch:
                    solved, raw = self.backend.solve(p, rel_states, inputs, bounds, duals)
                    if use_warm and self._wants_passing_restart(solved, obs, v_ref):
                        solved, raw = self._passing_restart(solved, raw, x0_rel, u_prev, road, s_ego, y_ref, v_ref,
                                                            obs, y_bounds, bounds)
            except Exception as exc:
                latch.check()  # an interrupt that surfaced as another error
                if not isinstance(exc, (RuntimeError, ValueError, ArithmeticError)):
                    raise
                reason = "solver error: " + " ".join(str(exc).split())[:200]  # CasADi/IPOPT error
            latch.check()  # Ctrl-C / SIGTERM during the solve, swallowed by CasADi
            if reason is None:
                solved.states[:, mod.ix("s")] += s_ego
                if self.problem.ns:
                    slacks = getattr(self.backend, "slacks", self.problem.slacks)(raw["w"])
                    solved.max_slack = float(np.max(slacks, initial=0.0))
                    if solved.success and solved.max_slack > SLACK_TOL:
                        self.slack_steps += 1
                        log.info("step %d: soft constraints relaxed (largest slack %.3g)", self.n_steps,
                                 solved.max_slack)
                if solved.success and not (np.all(np.isfinite(solved.states)) and np.all(np.isfinite(solved.inputs))):
                    solved.success = False
                    solved.status = f"non-finite solution ({solved.status})"
                if solved.success:
                    self._prev = solved
                    self._duals = (raw["lam_x"], raw["lam_g"])
                    self.consecutive_failures = 0
                    return PlanResult(plan=solved, solved=solved, fallback=FALLBACK_NONE)
                reason = solved.status
        # the solve failed (or could not be attempted)
        self.consecutive_failures += 1
        timing = dict(iterations=solved.iterations if solved else 0,
                      solve_time_s=solved.solve_time_s if solved else 0.0)
        states, inputs = shifted
        if self.consecutive_failures <= self.max_fallback_steps and np.all(np.isfinite(states)) \
                and np.all(np.isfinite(inputs)):
            # fallback 1: the shifted previous plan (without a previous plan: the previous input held)
            plan = Plan(success=False, status=f"fallback: shifted plan ({reason})", cost=float("nan"),
                        states=states, inputs=inputs, **timing)
            self._prev = plan
            self._duals = None
            self.fallback_counts["shifted"] += 1
            log.info("step %d: solve failed (%s); shifted previous plan (%d consecutive failure(s))",
                     self.n_steps, reason, self.consecutive_failures)
            return PlanResult(plan=plan, solved=solved, fallback=FALLBACK_SHIFTED)
        # fallback 2: the emergency plan; the next step starts cold
        plan = self.emergency_plan(x0, u_prev, road, y_ref, status=f"fallback: emergency plan ({reason})")
        plan.iterations, plan.solve_time_s = timing["iterations"], timing["solve_time_s"]
        self.reset()
        self.fallback_counts["emergency"] += 1
        log.info("step %d: solve failed (%s); emergency plan (%d consecutive failure(s))",
                 self.n_steps, reason, self.consecutive_failures)
        return PlanResult(plan=plan, solved=solved, fallback=FALLBACK_EMERGENCY)
