"""Receding-horizon planner: one OCP, warm-started from the shifted previous solution.

:meth:`Planner.step` takes the measured planner state (absolute ``s``), the previously applied
input, the obstacles at the current time and the road, and returns a :class:`PlanResult`. It
never raises on a failed solve: it returns the shifted previous plan, flagged, so that the caller
can go on (the run records every fallback).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .obstacles import Obstacle, ellipse_semi_axes
from .ocp import OBSTACLE_FIELDS, Plan, PlannerConfig, PlannerOCP
from .road import Road
from .vehicle import VehicleParams


@dataclass
class PlanResult:
    """What one planner step hands back.

    ``plan`` holds the states (absolute s) and inputs actually used; ``solved`` is the raw solve
    (``None`` if the step did not solve); ``fallback`` says whether the shifted previous plan
    replaced a failed solve.
    """

    plan: Plan
    solved: Plan | None
    fallback: bool

    @property
    def first_input(self) -> np.ndarray:
        return self.plan.inputs[0]


class Planner:
    """Receding-horizon wrapper around :class:`PlannerOCP` with primal-dual warm start."""

    def __init__(self, vehicle: VehicleParams, config: PlannerConfig, warm_start: bool = True,
                 codegen: bool = False):
        self.vehicle = vehicle
        self.config = config
        self.ocp = PlannerOCP(vehicle, config, codegen=codegen)
        self.model = self.ocp.model
        self.warm_start = warm_start
        self._step_fn = self.model.rk4_step(config.ts_s, config.rk4_substeps)
        self._prev: Plan | None = None  # last plan (absolute s)
        self._duals: tuple[np.ndarray, np.ndarray] | None = None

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
        states[-1] = np.asarray(self._step_fn(last, inputs[-1], kappa)).ravel()
        states[:, mod.ix("x_t")] -= ts
        states[0] = x0
        return states, inputs

    def _push_out_of_obstacles(self, states: np.ndarray, obstacles: np.ndarray, s_ego: float,
                               y_bounds: tuple[float, float]) -> np.ndarray:
        """Move guess nodes that lie inside an obstacle ellipse to the side with more room.

        Gradient-based solvers cannot pick a side when the guess sits on the obstacle's centre
        line (the ellipse gradient in y vanishes there); this decides it from the lane bounds.
        """
        mod = self.model
        iy, is_, it = mod.ix("y_e"), mod.ix("s"), mod.ix("x_t")
        f = {name: i for i, name in enumerate(OBSTACLE_FIELDS)}
        out = states.copy()
        for o in obstacles:
            if o[f["active"]] < 0.5:
                continue
            t = out[1:, it]
            s_o = s_ego + o[f["s0"]] + o[f["v_t"]] * t + 0.5 * o[f["a_t"]] * t**2
            y_o = o[f["y0"]] + o[f["v_n"]] * t + 0.5 * o[f["a_n"]] * t**2
            ell = ((out[1:, iy] - y_o) / o[f["dw"]]) ** 2 + ((out[1:, is_] - s_o) / o[f["dl"]]) ** 2
            inside = ell < 1.05
            if not inside.any():
                continue
            room_left = y_bounds[1] - (y_o + o[f["dw"]])
            room_right = (y_o - o[f["dw"]]) - y_bounds[0]
            side = np.where(room_left >= room_right, 1.0, -1.0)
            target = np.clip(y_o + side * 1.05 * o[f["dw"]], y_bounds[0], y_bounds[1])
            out[1:, iy] = np.where(inside, target, out[1:, iy])
        return out

    # -- one step -----------------------------------------------------------------------------
    def obstacle_parameters(self, obstacles: list[Obstacle], s_ego: float) -> np.ndarray:
        """Obstacle slot parameters (s relative to the ego) for the NLP."""
        veh = self.vehicle
        rows = []
        for o in obstacles:
            dl, dw = ellipse_semi_axes(veh.length_m, veh.width_m, o.length_m, o.width_m, self.config.y_buffer_m)
            rows.append([1.0, o.s0_m - s_ego, o.y0_m, o.v_t_mps, o.v_n_mps, o.a_t_mps2, o.a_n_mps2, dl, dw])
        return np.array(rows, dtype=float).reshape(-1, len(OBSTACLE_FIELDS))

    def step(self, x: np.ndarray, u_prev: np.ndarray, obstacles: list[Obstacle], road: Road,
             y_ref: float, v_ref: float, y_bounds: tuple[float, float]) -> PlanResult:
        """Plan from state ``x`` (absolute s, x_t is reset to 0 here)."""
        mod = self.model
        x0 = np.asarray(x, dtype=float).copy()
        x0[mod.ix("x_t")] = 0.0
        s_ego = x0[mod.ix("s")]
        use_warm = self.warm_start and self._prev is not None
        if use_warm:
            states, inputs = self._shifted(self._prev, x0, road)
        else:
            states, inputs = self._cold_guess(x0)
            inputs[0] = u_prev
        obs = self.obstacle_parameters(obstacles, s_ego)
        states = self._push_out_of_obstacles(states, obs, s_ego, y_bounds)
        kappa_nodes = np.asarray(road.kappa(states[:, mod.ix("s")]), dtype=float)
        rel_states = states.copy()
        rel_states[:, mod.ix("s")] -= s_ego
        x0_rel = x0.copy()
        x0_rel[mod.ix("s")] = 0.0
        p = self.ocp.parameters(x0_rel, np.asarray(u_prev, float), kappa_nodes, y_ref, v_ref, obs)
        lam_x = lam_g = None
        if use_warm and self._duals is not None:
            lam_x, lam_g = self.ocp.shift_duals(*self._duals)
        plan, raw = self.ocp.solve(p, rel_states, inputs, y_bounds, lam_x, lam_g)
        plan.states[:, mod.ix("s")] += s_ego
        if plan.success:
            self._prev = plan
            self._duals = (raw["lam_x"], raw["lam_g"])
            return PlanResult(plan=plan, solved=plan, fallback=False)
        # fallback: the shifted previous plan (or the cold guess when there is none)
        shifted = Plan(success=False, status=f"fallback ({plan.status})", iterations=plan.iterations,
                       solve_time_s=plan.solve_time_s, cost=float("nan"), states=states, inputs=inputs)
        self._prev = shifted
        self._duals = None
        return PlanResult(plan=shifted, solved=plan, fallback=True)
