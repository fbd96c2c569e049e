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
from .constants import G
from .vehicle import VehicleParams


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
    max_iter, tol: NLP solver settings (IPOPT or FATROP); max_cpu_time_s: IPOPT only.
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
    tol: float = 1e-5  # IPOPT KKT tolerance (scaled); closed-loop cost within 1e-6 of tol = 1e-6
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


def power_speed(v, v_min: float):
    """Smooth max(v, v_min) [m/s] at which the power limit F_X <= P_max / max(v, v_min) is taken (F8)."""
    return 0.5 * (v + v_min + ca.sqrt((v - v_min) ** 2 + 0.01))


def _inlined(fn: ca.Function, single: bool):
    """Call ``fn`` with its expression graph inlined into the caller's (MX) graph."""
    def call(*args):
        out = fn.call(list(args), True, False)
        return out[0] if single else out
    return call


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


def solve_nlp(solver: ca.Function, unpack, w0: np.ndarray, p: np.ndarray, x_bounds, g_bounds,
              lam_x: np.ndarray | None = None, lam_g: np.ndarray | None = None) -> tuple[Plan, dict]:
    """One call of an ``nlpsol`` ``solver`` from the (scaled) guess ``w0``, warm-started with the
    multipliers if both are given. Returns the :class:`Plan` (``unpack(w)`` gives its states and
    inputs; timed around the solver call alone) and the raw primal-dual result ``{w, lam_x, lam_g}``."""
    args = dict(x0=w0, p=p, lbx=x_bounds[0], ubx=x_bounds[1], lbg=g_bounds[0], ubg=g_bounds[1])
    if lam_x is not None and lam_g is not None:
        args.update(lam_x0=lam_x, lam_g0=lam_g)
    t0 = time.perf_counter()
    sol = solver(**args)
    elapsed = time.perf_counter() - t0
    stats = solver.stats()
    w_opt = np.asarray(sol["x"]).ravel()
    states, inputs = unpack(w_opt)
    success = bool(stats.get("success", False)) and bool(np.all(np.isfinite(w_opt)))
    plan = Plan(success=success, status=str(stats.get("return_status", "unknown")),
                iterations=int(stats.get("iter_count", -1)), solve_time_s=elapsed,
                cost=float(sol["f"]), states=states, inputs=inputs)
    raw = {"w": w_opt, "lam_x": np.asarray(sol["lam_x"]).ravel(), "lam_g": np.asarray(sol["lam_g"]).ravel()}
    return plan, raw


class PlannerOCP:
    """The parametric NLP of one planner configuration, built once and solved repeatedly."""

    def __init__(self, vehicle: VehicleParams, config: PlannerConfig, codegen: bool = False,
                 graph: str | None = None):
        """Build the NLP of ``config`` for ``vehicle``.

        ``codegen``: compile the NLP functions to C (cached, :mod:`ltplan.codegen`); the
        library's details are in :attr:`compiled`. ``graph``: ``"sx"`` inlines every stage
        into one expression graph (fastest without code generation), ``"mx"`` keeps one call
        of the stage function per stage (compact generated code); default ``"mx"`` with
        code generation, else ``"sx"``.
        """
        self.vehicle = vehicle
        self.config = config
        self.codegen = codegen
        self.graph = graph or ("mx" if codegen else "sx")
        self.compiled = None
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

    def stage_function(self, sym=ca.SX) -> tuple[ca.Function, list[float], list[float]]:
        """The constraints and cost of one stage as a function, written once for all k.

        ``sym`` is the symbol type of the stage's own expressions (``ca.SX`` for ltplan's
        solvers; ``ca.MX`` gives the MX expression graph of a paper-style Opti formulation).

        Inputs: scaled ``x_k``, ``u_k``, ``x_{k+1}``; the unscaled input of the previous stage
        (the applied input for k = 0); ``kappa_k``, ``kappa_{k+1}``; references
        ``[y_ref, v_ref]``; the obstacle parameters. Outputs: the stage's constraint block and
        residual: the stage cost is ``sum(res^2)`` (every term of eqs. 8-9 is a weighted square,
        which also gives the Gauss-Newton Hessian of the real-time-iteration mode). Also returns
        the block's lower and upper bounds.
        """
        cfg, veh, mod = self.config, self.vehicle, self.model
        nx, nu, ts = mod.nx, mod.nu, cfg.ts_s
        dx, du = ca.DM(self.x_scale), ca.DM(self.u_scale)
        ix = self.ix
        i_lat, i_lon = 0, 1
        n_obs = cfg.max_obstacles
        nf = len(OBSTACLE_FIELDS)
        xk_bar, uk_bar, xn_bar = sym.sym("xk", nx), sym.sym("uk", nu), sym.sym("xn", nx)
        u_before = sym.sym("u_before", nu)
        kap_k, kap_n = sym.sym("kappa_k"), sym.sym("kappa_n")
        ref = sym.sym("ref", 2)  # y_ref [m], v_ref [m/s]
        obs = sym.sym("obs", nf * max(n_obs, 1))
        xk, uk, xn = dx * xk_bar, du * uk_bar, dx * xn_bar
        if sym is ca.MX:  # the model itself as MX expressions, inlined (no SX function calls)
            opts = {"tyre": cfg.tyre} if cfg.model == "double_track" else {}
            mx_model = build_model(cfg.model, veh, sym=ca.MX, **opts)
            dynamics = _inlined(mx_model.dynamics, single=True)
            outputs = _inlined(mx_model.outputs, single=False)
        else:
            dynamics, outputs = mod.dynamics, mod.outputs

        wq = np.array(cfg.weights.q)
        wr = self._input_weights(cfg.weights.r)
        ws = self._input_weights(cfg.weights.s)
        is_dt = cfg.model == "double_track"
        m, mu, L = veh.mass_kg, veh.mu, veh.wheelbase_m
        g, lb, ub = [], [], []

        def add(expr, lo, hi):
            g.append(expr)
            n = int(expr.numel())
            lb.extend([lo] * n)
            ub.extend([hi] * n)

        # dynamics (8a): multiple shooting, RK4
        add((xn - rk4(dynamics, xk, uk, kap_k, ts, cfg.rk4_substeps)) / dx, 0.0, 0.0)
        # input-rate and input cost (8); steering-rate limit (8i, F11)
        du_k = uk - u_before
        res = [ca.sqrt(wr) * du_k, ca.sqrt(ws) * uk]  # the cost is the sum of squares of res
        rate_max = veh.max_steer_rate_radps * ts
        if cfg.model == "particle":  # psidot = v delta / L: the limit in this model's input
            add(du_k[i_lat] * L / ca.fmax(xk[ix["v"]], 1.0) / rate_max, -1.0, 1.0)
        else:
            add(du_k[i_lat] / rate_max, -1.0, 1.0)
        outs = dict(zip(mod.output_names, outputs(xk, uk, kap_k)))
        # traction: friction circle (reference planners) or per-axle ellipse (8h, F10)
        if is_dt:
            add(outs["friction_use"], -ca.inf, 1.0)
            res.append(math.sqrt(cfg.weights.t) * outs["slip_excess"])  # J_alpha, eq. 9, F7
        else:
            add((outs["a_x"] ** 2 + outs["a_y"] ** 2) / (mu * G) ** 2, -ca.inf, 1.0)
        # power limit (8d, F8): F_X max(v, v_min) <= P_max (braking limit: a variable bound)
        f_x = uk[i_lon] if is_dt else m * uk[i_lon]
        add(f_x * power_speed(xk[ix["v"]], cfg.v_min_power_mps) / veh.max_power_W, -ca.inf, 1.0)
        if cfg.model == "particle":  # the road-wheel angle limit mapped to psidot = v tan(delta_max)/L
            add(uk[i_lat] * L / (ca.fmax(xk[ix["v"]], 1.0) * math.tan(veh.max_steer_rad)), -1.0, 1.0)
        if cfg.a_y_max_mps2 is not None:
            # optional |a_y| <= a_y,max. The double track bounds both v r (the a_y of its load
            # transfer, F2) and sum(F_y)/m (what the tyres produce, including the transient);
            # for the other models the two are the same.
            if is_dt:
                self._state_only_rows = [len(lb)]  # v r: not imposed on the given initial state
            add(outs["a_y"] / cfg.a_y_max_mps2, -1.0, 1.0)
            if is_dt:
                add(outs["lat_acc"] / cfg.a_y_max_mps2, -1.0, 1.0)
        # curvature condition (8f) at the next node: 1 - kappa y_e > 0
        add(1 - kap_n * xn[ix["y_e"]], 0.05, ca.inf)
        # collision ellipses (8e, F9, F12) at the next node, obstacles predicted by eqs. 10-11
        t_n = xn[ix["x_t"]]
        for j in range(n_obs):
            o = dict(zip(OBSTACLE_FIELDS, [obs[j * nf + i] for i in range(nf)]))
            s_o = o["s0"] + o["v_t"] * t_n + 0.5 * o["a_t"] * t_n**2  # eq. 10
            y_o = o["y0"] + o["v_n"] * t_n + 0.5 * o["a_n"] * t_n**2  # eq. 11
            dl = o["dl"] + ts * xn[ix["zeta"]]  # F12
            ell = ((xn[ix["y_e"]] - y_o) / o["dw"]) ** 2 + ((xn[ix["s"]] - s_o) / dl) ** 2
            add(o["active"] * (ell - 1.0), 0.0, ca.inf)
        # output tracking (8): y = [y_e - y_ref, v - v_ref, v - zeta] at nodes 1..N
        y = ca.vertcat(xn[ix["y_e"]] - ref[0], xn[ix["v"]] - ref[1], xn[ix["v"]] - xn[ix["zeta"]])
        res.append(ca.sqrt(wq) * y)
        res = ca.vertcat(*res)
        fn = ca.Function("stage", [xk_bar, uk_bar, xn_bar, u_before, kap_k, kap_n, ref, obs],
                         [ca.vertcat(*g), res],
                         ["xk", "uk", "xn", "u_before", "kappa_k", "kappa_n", "ref", "obs"], ["g", "res"])
        return fn, lb, ub

    def _build(self) -> None:
        cfg, mod = self.config, self.model
        N, nx, nu = cfg.horizon, mod.nx, mod.nu
        self.x_scale, self.u_scale = self._scales()
        self.ix = {name: mod.ix(name) for name in ("v", "psi_e", "y_e", "s", "x_t", "zeta")}
        self._state_only_rows: list[int] = []
        self.stage, lb_block, ub_block = self.stage_function()
        self.block_size = len(lb_block)
        self.n_p = nx + nu + (N + 1) + 2 + len(OBSTACLE_FIELDS) * max(cfg.max_obstacles, 1)
        self.n_w = N * (nx + nu) + nx
        self.nlp = self.assemble(ca.SX if self.graph == "sx" else ca.MX)
        self.residual = self.nlp.pop("res")
        lbg = [np.zeros(nx)]
        ubg = [np.zeros(nx)]
        for k in range(N):
            lo, hi = np.array(lb_block, dtype=float), np.array(ub_block, dtype=float)
            if k == 0:  # rows that depend on the state alone are not imposed on the given x_0
                lo[self._state_only_rows], hi[self._state_only_rows] = -np.inf, np.inf
            lbg.append(lo)
            ubg.append(hi)
        self.lbg, self.ubg = np.concatenate(lbg), np.concatenate(ubg)
        self.solver = self._make_solver()
        self._lbx_template, self._ubx_template = self._variable_bounds()

    def split_parameters(self, p):
        """The parameter vector's parts (symbolic or numeric): initial state, previous input,
        curvature at the N+1 nodes, references [y_ref, v_ref], obstacle slots (see parameters)."""
        nx, nu, N = self.model.nx, self.model.nu, self.config.horizon
        cuts = np.cumsum([0, nx, nu, N + 1, 2])
        return tuple(p[a:b] for a, b in zip(cuts[:-1], cuts[1:])) + (p[int(cuts[-1]):],)

    def assemble(self, sym) -> dict:
        """The NLP ``{x, p, f, g}`` from the stage function, in ``sym`` (``ca.SX`` inlines
        every stage; ``ca.MX`` keeps one call per stage, which keeps generated code small)."""
        cfg, mod = self.config, self.model
        N, nx, nu = cfg.horizon, mod.nx, mod.nu
        w = sym.sym("w", self.n_w)
        p = sym.sym("p", self.n_p)
        sw = nx + nu
        xs = [w[k * sw: k * sw + nx] for k in range(N)] + [w[N * sw:]]
        us = [w[k * sw + nx: (k + 1) * sw] for k in range(N)]
        p_x0, p_uprev, p_kappa, p_ref, p_obs = self.split_parameters(p)
        du = ca.DM(self.u_scale)
        g = [(xs[0] * ca.DM(self.x_scale) - p_x0) / ca.DM(self.x_scale)]
        res = []
        for k in range(N):
            u_before = p_uprev if k == 0 else du * us[k - 1]
            gk, rk = self.stage(xs[k], us[k], xs[k + 1], u_before, p_kappa[k], p_kappa[k + 1], p_ref, p_obs)
            g.append(gk)
            res.append(rk)
        res = ca.vertcat(*res)
        return {"x": w, "p": p, "f": ca.sumsqr(res), "g": ca.vertcat(*g), "res": res}

    def ipopt_options(self) -> dict:
        cfg = self.config
        return {
            "print_level": 0, "sb": "yes", "max_iter": cfg.max_iter, "tol": cfg.tol,
            "acceptable_tol": 1e-4, "acceptable_iter": 5, "max_cpu_time": cfg.max_cpu_time_s,
            "mu_strategy": "adaptive", "nlp_scaling_method": "gradient-based",
            # the variables are scaled already: MUMPS' own scaling passes only cost time here
            "mumps_permuting_scaling": 0, "mumps_scaling": 0,
            # warm start from the shifted primal-dual solution (ignored without multipliers)
            "warm_start_init_point": "yes", "warm_start_bound_push": 1e-6,
            "warm_start_mult_bound_push": 1e-6, "warm_start_slack_bound_push": 1e-6,
        }

    def _make_solver(self) -> ca.Function:
        opts = {"ipopt": self.ipopt_options(), "print_time": False, "error_on_fail": False}
        solver = ca.nlpsol("planner", "ipopt", self.nlp, opts)
        if not self.codegen:
            return solver
        from .codegen import compile_solver

        self.compiled = compile_solver(solver, f"ltplan_{self.config.model}_N{self.config.horizon}")
        return ca.nlpsol("planner", "ipopt", str(self.compiled.path), opts)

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

    def variable_bounds(self, y_bounds: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
        """Scaled bounds of the decision vector with the lane bounds (8j) on y_e at nodes 1..N
        (node 0 is the measured state: bounding it could only make the problem infeasible)."""
        lbx, ubx = self._lbx_template.copy(), self._ubx_template.copy()
        iy = self.model.ix("y_e")
        rows = np.arange(1, self.config.horizon + 1) * self.stage_width + iy
        lbx[rows] = y_bounds[0] / self.x_scale[iy]
        ubx[rows] = y_bounds[1] / self.x_scale[iy]
        return lbx, ubx

    def solve(self, p: np.ndarray, guess_states: np.ndarray, guess_inputs: np.ndarray,
              y_bounds: tuple[float, float], lam_x: np.ndarray | None = None,
              lam_g: np.ndarray | None = None) -> tuple[Plan, dict]:
        """Solve once. Returns the plan (states with *relative* s) and the raw primal-dual result."""
        lbx, ubx = self.variable_bounds(y_bounds)
        w0 = np.clip(self.pack(guess_states, guess_inputs), lbx, ubx)
        return solve_nlp(self.solver, self.unpack, w0, p, (lbx, ubx), (self.lbg, self.ubg), lam_x, lam_g)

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

