"""The planner's optimal-control problem (paper eqs. 8-9, spec section 5, fixes F7-F12).

One formulation serves all three planner models. The NLP is built **once** per
:class:`PlannerConfig` as a parametric problem (initial state, previous input, road curvature at
the nodes, references, lane bounds and obstacle states are parameters) and solved with IPOPT
through CasADi. Decision variables are scaled to O(1) (``x = D_x x_bar``).

Layout of the decision vector ``w`` (scaled): ``[x_0, u_0, x_1, u_1, ..., x_{N-1}, u_{N-1}, x_N]``.
Layout of the constraints ``g``: the initial-state block ``x_0 - x_init`` followed by ``N`` stage
blocks of equal size, stage ``k`` holding (in this order) the shooting defect
``x_{k+1} - F(x_k, u_k)``, the steering-rate limit (8i, F11), the traction limit (friction
circle, or the per-axle friction ellipse 8h/F10 for the double-track model), the power limit
(8d, F8), the optional ``|a_y| <= a_y,max`` limit, the curvature condition (8f) at ``x_{k+1}``
and one collision ellipse (8e, F9, F12) per obstacle slot at ``x_{k+1}``. Equal blocks make the
primal-dual warm start a plain shift.

The longitudinal coordinate inside the NLP is measured from the ego's current position
(``s_rel = s - s_ego``), so the variables stay O(1) however far the vehicle has driven.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .errors import InputError
from .models import VehicleModel, build_model, planner_name
from .models.base import rk4
from .vehicle import G, VehicleParams


@dataclass(frozen=True)
class Weights:
    """Cost weights of eq. 8 (spec section 6), in the new planner's units.

    ``q``: outputs ``[y_e (m), v (m/s), v - zeta (m/s)]``; ``r``: input rates and ``s``: inputs,
    both for ``[delta (rad), F_X (N), u_CA (m/s^2)]``; ``t``: slip-excess weight of J_alpha
    [1/rad^2]. The reference planners' inputs are converted through the nominal relations
    ``psidot = v_ref delta / L`` and ``a = F_X / m`` so that all planners weigh the same motion
    alike.
    """

    q: tuple[float, float, float] = (4.0, 1.0, 0.25)
    r: tuple[float, float, float] = (2500.0, 1e-6, 1.0)
    s: tuple[float, float, float] = (25.0, 4e-8, 0.1)
    t: float = 1e4


@dataclass(frozen=True)
class PlannerConfig:
    """Everything that fixes the structure of one planner's NLP.

    Attributes
    ----------
    model: ``particle``, ``kinematic`` or ``double_track`` (``new``).
    horizon: number of shooting intervals N.
    ts_s: sample time T_s [s].
    weights: :class:`Weights`.
    a_y_max_mps2: optional lateral-acceleration limit [m/s^2] (linear-region experiment).
    max_obstacles: number of obstacle slots in the NLP (unused slots are switched off).
    y_buffer_m: lateral buffer added to the ellipse half-width (F9).
    tyre: ``smooth`` or ``exact`` eq. 7 tyre inside the optimiser (double track only).
    rk4_substeps: RK4 steps per shooting interval.
    v_min_power_mps: speed below which the power limit is evaluated at this speed (F8).
    max_iter, tol, max_cpu_time_s: IPOPT settings.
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
    max_iter: int = 200
    tol: float = 1e-6
    max_cpu_time_s: float = 5.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "model", planner_name(self.model))
        if not isinstance(self.horizon, int) or not (1 <= self.horizon <= 200):
            raise InputError("", "horizon", "must be an integer from 1 to 200", self.horizon)
        if not (isinstance(self.ts_s, (int, float)) and math.isfinite(self.ts_s) and 0 < self.ts_s <= 1.0):
            raise InputError("", "ts_s", "must be in (0, 1] s", self.ts_s)
        if self.a_y_max_mps2 is not None and not (self.a_y_max_mps2 > 0):
            raise InputError("", "a_y_max_mps2", "must be positive", self.a_y_max_mps2)
        if self.max_obstacles < 0:
            raise InputError("", "max_obstacles", "must not be negative", self.max_obstacles)


#: Parameters per obstacle slot: active flag, s0 relative to ego [m], y0 [m], v_t, v_n [m/s],
#: a_t, a_n [m/s^2], ellipse semi-axes Dl_ss, Dw_o [m].
OBSTACLE_FIELDS = ("active", "s0", "y0", "v_t", "v_n", "a_t", "a_n", "dl", "dw")


@dataclass
class Plan:
    """Result of one planner solve (SI units, absolute s)."""

    success: bool
    status: str
    iterations: int
    solve_time_s: float
    cost: float
    states: np.ndarray   # (N+1, nx)
    inputs: np.ndarray   # (N, nu)


class PlannerOCP:
    """The parametric NLP of one planner configuration, built once and solved repeatedly."""

    def __init__(self, vehicle: VehicleParams, config: PlannerConfig):
        self.vehicle = vehicle
        self.config = config
        opts = {"tyre": config.tyre} if config.model == "double_track" else {}
        self.model: VehicleModel = build_model(config.model, vehicle, **opts)
        self._build()
        self._warm: dict | None = None

    # ------------------------------------------------------------------------------------
    # construction
    # ------------------------------------------------------------------------------------
    def _scales(self) -> tuple[np.ndarray, np.ndarray]:
        v = self.vehicle
        lookahead = max(10.0, self.config.horizon * self.config.ts_s * 25.0)
        x_scale = {"v": 20.0, "psi_e": 0.2, "y_e": 2.0, "s": lookahead, "v_y": 1.0, "r": 0.3,
                   "x_t": self.config.horizon * self.config.ts_s, "zeta": 20.0}
        u_scale = {"psidot": 0.3, "delta": 0.1, "a": 5.0, "F_X": v.mass_kg * 5.0, "u_ca": 5.0}
        return (np.array([x_scale[n] for n in self.model.state_names]),
                np.array([u_scale[n] for n in self.model.input_names]))

    def _input_weights(self, w: tuple[float, float, float]) -> np.ndarray:
        """Weights in this model's input units, converted from the new planner's (see Weights)."""
        m, L, v_ref = self.vehicle.mass_kg, self.vehicle.wheelbase_m, 20.0
        lat, lon, ca_w = w
        if self.config.model == "particle":
            lat = lat * (L / v_ref) ** 2
        if self.config.model in ("particle", "kinematic"):
            lon = lon * m**2
        return np.array([lat, lon, ca_w])

    def _build(self) -> None:
        cfg, veh, mod = self.config, self.vehicle, self.model
        N, nx, nu, ts = cfg.horizon, mod.nx, mod.nu, cfg.ts_s
        self.x_scale, self.u_scale = self._scales()
        dx, du = ca.DM(self.x_scale), ca.DM(self.u_scale)
        ix = {name: mod.ix(name) for name in ("v", "psi_e", "y_e", "s", "x_t", "zeta")}
        i_lat, i_lon, i_ca = 0, 1, 2
        n_obs = cfg.max_obstacles

        # parameters
        p_x0 = ca.SX.sym("x0", nx)
        p_uprev = ca.SX.sym("u_prev", nu)
        p_kappa = ca.SX.sym("kappa", N + 1)
        p_ref = ca.SX.sym("ref", 2)  # y_ref [m], v_ref [m/s]
        p_obs = ca.SX.sym("obs", len(OBSTACLE_FIELDS), max(n_obs, 1))
        params = ca.vertcat(p_x0, p_uprev, p_kappa, p_ref, ca.vec(p_obs))
        self._p_sizes = (nx, nu, N + 1, 2, len(OBSTACLE_FIELDS) * max(n_obs, 1))

        xs_bar = [ca.SX.sym(f"x{k}", nx) for k in range(N + 1)]
        us_bar = [ca.SX.sym(f"u{k}", nu) for k in range(N)]
        xs = [dx * x for x in xs_bar]
        us = [du * u for u in us_bar]
        w_list = []
        for k in range(N):
            w_list += [xs_bar[k], us_bar[k]]
        w_list.append(xs_bar[N])
        w = ca.vertcat(*w_list)

        wq = np.array(cfg.weights.q)
        wr = self._input_weights(cfg.weights.r)
        ws = self._input_weights(cfg.weights.s)
        is_dt = cfg.model == "double_track"
        m, mu = veh.mass_kg, veh.mu
        L = veh.wheelbase_m

        cost = 0
        g_init = xs[0] - p_x0
        g_blocks, lbg_blocks, ubg_blocks = [], [], []
        for k in range(N):
            xk, uk, xn = xs[k], us[k], xs[k + 1]
            # dynamics (8a): multiple shooting, RK4
            defect = xn - rk4(mod.dynamics, xk, uk, p_kappa[k], ts, cfg.rk4_substeps)
            g, lb, ub = [defect / dx], [0.0] * nx, [0.0] * nx
            # input-rate cost and steering-rate limit (8i, F11)
            u_before = p_uprev if k == 0 else us[k - 1]
            du_k = uk - u_before
            cost += ca.sumsqr(ca.sqrt(wr) * du_k) + ca.sumsqr(ca.sqrt(ws) * uk)
            rate_max = veh.max_steer_rate_radps * ts
            if cfg.model == "particle":
                # psidot = v delta / L: the steering-rate limit in this model's input
                g.append(du_k[i_lat] * L / ca.fmax(xk[ix["v"]], 1.0) / rate_max)
            else:
                g.append(du_k[i_lat] / rate_max)
            lb.append(-1.0)
            ub.append(1.0)
            outs = dict(zip(mod.output_names, mod.outputs(xk, uk, p_kappa[k])))
            # traction: friction circle (reference planners) or per-axle ellipse (8h, F10)
            if is_dt:
                g.append(outs["friction_use"])
                lb += [-ca.inf, -ca.inf]
                ub += [1.0, 1.0]
                cost += cfg.weights.t * ca.sumsqr(outs["slip_excess"])  # J_alpha, eq. 9, F7
            else:
                g.append((outs["a_x"] ** 2 + outs["a_y"] ** 2) / (mu * G) ** 2)
                lb.append(-ca.inf)
                ub.append(1.0)
            # power and braking limit (8d, F8): F_X max(v, v_min) <= P_max
            f_x = uk[i_lon] if is_dt else m * uk[i_lon]
            v_pow = 0.5 * (xk[ix["v"]] + cfg.v_min_power_mps
                           + ca.sqrt((xk[ix["v"]] - cfg.v_min_power_mps) ** 2 + 0.01))
            g.append(f_x * v_pow / veh.max_power_W)
            lb.append(-ca.inf)
            ub.append(1.0)
            # particle: the road-wheel angle limit mapped to psidot = v tan(delta_max) / L
            if cfg.model == "particle":
                g.append(uk[i_lat] * L / (ca.fmax(xk[ix["v"]], 1.0) * math.tan(veh.max_steer_rad)))
                lb.append(-1.0)
                ub.append(1.0)
            # optional |a_y| <= a_y,max; for the double track a_y = v r is state-only, so it is
            # imposed from stage 1 on (the initial state is given)
            if cfg.a_y_max_mps2 is not None:
                g.append(outs["a_y"] / cfg.a_y_max_mps2)
                off = is_dt and k == 0
                lb.append(-ca.inf if off else -1.0)
                ub.append(ca.inf if off else 1.0)
            # curvature condition (8f) at the next node: 1 - kappa y_e > 0
            g.append(1 - p_kappa[k + 1] * xn[ix["y_e"]])
            lb.append(0.05)
            ub.append(ca.inf)
            # collision ellipses (8e, F9, F12) at the next node
            for j in range(n_obs):
                o = dict(zip(OBSTACLE_FIELDS, [p_obs[i, j] for i in range(len(OBSTACLE_FIELDS))]))
                t_k = xn[ix["x_t"]]
                s_o = o["s0"] + o["v_t"] * t_k + 0.5 * o["a_t"] * t_k**2  # eq. 10
                y_o = o["y0"] + o["v_n"] * t_k + 0.5 * o["a_n"] * t_k**2  # eq. 11
                dl = o["dl"] + ts * xn[ix["zeta"]]  # F12
                ell = ((xn[ix["y_e"]] - y_o) / o["dw"]) ** 2 + ((xn[ix["s"]] - s_o) / dl) ** 2
                g.append(o["active"] * (ell - 1.0))
                lb.append(0.0)
                ub.append(ca.inf)
            # output tracking (8): y = [y_e, v, v - zeta] at nodes 1..N
            y = ca.vertcat(xn[ix["y_e"]] - p_ref[0], xn[ix["v"]] - p_ref[1], xn[ix["v"]] - xn[ix["zeta"]])
            cost += ca.sumsqr(ca.sqrt(wq) * y)
            g_blocks.append(ca.vertcat(*g))
            lbg_blocks.append(lb)
            ubg_blocks.append(ub)

        self.block_size = int(g_blocks[0].numel())
        g_all = ca.vertcat(g_init / dx, *g_blocks)
        self.lbg = np.concatenate([np.zeros(nx)] + [np.array(b, dtype=float) for b in lbg_blocks])
        self.ubg = np.concatenate([np.zeros(nx)] + [np.array(b, dtype=float) for b in ubg_blocks])
        self.n_w = int(w.numel())
        self.nlp = {"x": w, "p": params, "f": cost, "g": g_all}
        ipopt = {
            "print_level": 0, "sb": "yes", "max_iter": cfg.max_iter, "tol": cfg.tol,
            "acceptable_tol": 1e-4, "acceptable_iter": 5, "max_cpu_time": cfg.max_cpu_time_s,
            "mu_strategy": "adaptive", "nlp_scaling_method": "gradient-based",
            # warm start from the shifted primal-dual solution (ignored without multipliers)
            "warm_start_init_point": "yes", "warm_start_bound_push": 1e-6,
            "warm_start_mult_bound_push": 1e-6, "warm_start_slack_bound_push": 1e-6,
        }
        self._ipopt_cold = dict(ipopt)
        self.solver = ca.nlpsol("planner", "ipopt", self.nlp,
                                {"ipopt": ipopt, "print_time": False, "error_on_fail": False})
        self.ix = ix
        self._lbx_template, self._ubx_template = self._variable_bounds()

    def _variable_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        veh, mod, cfg = self.vehicle, self.model, self.config
        lbx_x = np.full(mod.nx, -np.inf)
        ubx_x = np.full(mod.nx, np.inf)
        lbx_x[mod.ix("v")] = 0.5  # the models need forward motion
        lbx_x[mod.ix("zeta")] = 0.0  # 8g
        lbx_u = np.full(mod.nu, -np.inf)
        ubx_u = np.full(mod.nu, np.inf)
        lat = mod.input_names[0]
        if lat == "delta":  # 8c
            lbx_u[0], ubx_u[0] = -veh.max_steer_rad, veh.max_steer_rad
        if mod.input_names[1] == "F_X":  # braking limit (F8)
            lbx_u[1] = -veh.mu * veh.mass_kg * G
        else:
            lbx_u[1] = -veh.mu * G
        lbx_u[2], ubx_u[2] = -50.0, 50.0
        lb, ub = [], []
        for _ in range(cfg.horizon):
            lb += [lbx_x / self.x_scale, lbx_u / self.u_scale]
            ub += [ubx_x / self.x_scale, ubx_u / self.u_scale]
        lb.append(lbx_x / self.x_scale)
        ub.append(ubx_x / self.x_scale)
        return np.concatenate(lb), np.concatenate(ub)

    # ------------------------------------------------------------------------------------
    # solving
    # ------------------------------------------------------------------------------------
    @property
    def stage_width(self) -> int:
        return self.model.nx + self.model.nu

    def pack(self, states: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """Scaled decision vector from unscaled (N+1, nx) states and (N, nu) inputs."""
        parts = []
        for k in range(self.config.horizon):
            parts += [states[k] / self.x_scale, inputs[k] / self.u_scale]
        parts.append(states[-1] / self.x_scale)
        return np.concatenate(parts)

    def unpack(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        nx, nu, N = self.model.nx, self.model.nu, self.config.horizon
        w = np.asarray(w).ravel()
        body = w[: N * (nx + nu)].reshape(N, nx + nu)
        states = np.vstack([body[:, :nx] * self.x_scale, w[N * (nx + nu):] * self.x_scale])
        inputs = body[:, nx:] * self.u_scale
        return states, inputs

    def parameters(self, x0_rel: np.ndarray, u_prev: np.ndarray, kappa_nodes: np.ndarray,
                   y_ref: float, v_ref: float, obstacles: np.ndarray) -> np.ndarray:
        """Parameter vector; ``obstacles`` is (n_slots, len(OBSTACLE_FIELDS)), s0 relative to ego."""
        obs = np.zeros((max(self.config.max_obstacles, 1), len(OBSTACLE_FIELDS)))
        obs[:, OBSTACLE_FIELDS.index("dl")] = 1.0
        obs[:, OBSTACLE_FIELDS.index("dw")] = 1.0
        n = min(len(obstacles), self.config.max_obstacles)
        if len(obstacles) > self.config.max_obstacles:
            raise InputError("", "obstacles", f"more obstacles than the planner's {self.config.max_obstacles} slots",
                             len(obstacles))
        if n:
            obs[:n] = obstacles[:n]
        # the NLP stacks slot columns (casadi vec is column-major): slot by slot, fields inside
        return np.concatenate([x0_rel, u_prev, kappa_nodes, [y_ref, v_ref], obs.ravel()])

    def solve(self, p: np.ndarray, guess_states: np.ndarray, guess_inputs: np.ndarray,
              y_bounds: tuple[float, float], lam_x: np.ndarray | None = None,
              lam_g: np.ndarray | None = None) -> tuple[Plan, dict]:
        """Solve once. Returns the plan (states with *relative* s) and the raw primal-dual result."""
        lbx, ubx = self._lbx_template.copy(), self._ubx_template.copy()
        iy, nx = self.model.ix("y_e"), self.model.nx
        for k in range(self.config.horizon + 1):
            lbx[k * self.stage_width + iy] = y_bounds[0] / self.x_scale[iy]
            ubx[k * self.stage_width + iy] = y_bounds[1] / self.x_scale[iy]
        w0 = np.clip(self.pack(guess_states, guess_inputs), lbx, ubx)
        args = dict(x0=w0, p=p, lbx=lbx, ubx=ubx, lbg=self.lbg, ubg=self.ubg)
        if lam_x is not None and lam_g is not None:
            args.update(lam_x0=lam_x, lam_g0=lam_g)
        t0 = time.perf_counter()
        sol = self.solver(**args)
        elapsed = time.perf_counter() - t0
        stats = self.solver.stats()
        w_opt = np.asarray(sol["x"]).ravel()
        states, inputs = self.unpack(w_opt)
        finite = bool(np.all(np.isfinite(w_opt)))
        success = bool(stats.get("success", False)) and finite
        plan = Plan(success=success, status=str(stats.get("return_status", "unknown")),
                    iterations=int(stats.get("iter_count", -1)), solve_time_s=elapsed,
                    cost=float(sol["f"]), states=states, inputs=inputs)
        raw = {"w": w_opt, "lam_x": np.asarray(sol["lam_x"]).ravel(), "lam_g": np.asarray(sol["lam_g"]).ravel()}
        return plan, raw

    def shift_duals(self, lam_x: np.ndarray, lam_g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Shift the multipliers by one stage (the last stage is repeated)."""
        sw, nx, b = self.stage_width, self.model.nx, self.block_size
        N = self.config.horizon
        lx = lam_x.copy()
        lx[: (N - 1) * sw] = lam_x[sw: N * sw]
        lg = lam_g.copy()
        body = lam_g[nx:].reshape(N, b)
        lg[nx:] = np.vstack([body[1:], body[-1:]]).ravel()
        return lx, lg

