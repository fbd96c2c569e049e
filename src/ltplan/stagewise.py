"""The planner's NLP in stage-wise form, solved by FATROP (a structure-exploiting interior point).

:class:`~ltplan.ocp.PlannerOCP` couples neighbouring stages in two ways a Riccati-based solver
cannot take: the input-rate terms (the steering-rate limit 8i/F11 and the rate cost) use the
previous stage's input, and the curvature condition (8f) and collision ellipses (8e) of stage
``k`` are imposed on ``x_{k+1}``. :class:`StagewiseOCP` writes the *same* problem with

- the previous input lifted into the state: node ``k`` holds ``z_k = [x_k, v_k]`` with
  ``v_k = u_{k-1}`` (``v_0`` = the applied input), so every constraint and cost term of stage
  ``k`` depends on ``z_k`` and ``u_k`` alone;
- the constraints ordered per stage as FATROP requires: the dynamics ``z_{k+1} = [F(x_k, u_k),
  u_k]`` (the shooting defect and ``v_{k+1} - u_k``), then the stage's path constraints: the
  initial state (stage 0), the input-rate, traction, power and ``|a_y|`` rows, and the
  curvature and ellipse rows at ``x_k`` (``k >= 1``; those of ``x_N`` form the terminal stage).

Decision vector (scaled as in PlannerOCP): ``[x_0, v_0, u_0, x_1, v_1, u_1, ..., x_N, v_N]``.
Every row is the template's stage function evaluated on these variables, so the optimum is the
template's (the benchmark checks cost and first input at every step). FATROP factorises the KKT
system by a Riccati recursion: with the same compiled NLP functions an iteration costs about
1.1 ms in all against IPOPT/MUMPS' 2.1 ms (new planner, N = 25), but FATROP takes no dual warm
start and needs about twice the iterations (see ``benchmarks/README.md``).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .ocp import Plan, PlannerOCP, solve_nlp

#: FATROP settings besides tolerance and iteration limit: a small initial barrier parameter and
#: bound push suit the warm start from the shifted previous plan (measured while developing
#: this, paper scenario, new planner, N = 25: 5.7 mean iterations against 7.3 with FATROP's
#: defaults).
FATROP_OPTIONS = {"mu_init": 1e-3, "bound_push": 1e-4, "bound_frac": 1e-4}


class StagewiseOCP:
    """Drop-in replacement for :class:`PlannerOCP` in a :class:`~ltplan.planner.Planner`.

    ``template``: the PlannerOCP whose stage function, bounds and parameters this reuses (its
    own solver is not used). ``codegen``: compile the NLP functions to C (cached).
    """

    def __init__(self, template: PlannerOCP, codegen: bool = False):
        t = self.template = template
        self.config, self.model, self.vehicle = t.config, t.model, t.vehicle
        self.x_scale, self.u_scale = t.x_scale, t.u_scale
        self.codegen, self.compiled = codegen, None
        self.graph = "stagewise-mx"
        N, nx, nu = t.config.horizon, t.model.nx, t.model.nu
        self.N, self.nx, self.nu = N, nx, nu
        self.node_width = nx + nu          # z_k = [x_k, v_k]
        self.stage_width = nx + 2 * nu     # [z_k, u_k]
        self.n_w = N * self.stage_width + self.node_width
        b = t.block_size
        n_node = 1 + t.config.max_obstacles  # curvature + ellipses: the last rows of a block
        n_interval = b - nx - n_node
        w, p = ca.MX.sym("w", self.n_w), ca.MX.sym("p", t.n_p)
        sw = self.stage_width
        X = [w[k * sw: k * sw + nx] for k in range(N + 1)]
        V = [w[k * sw + nx: k * sw + nx + nu] for k in range(N + 1)]
        U = [w[k * sw + nx + nu: (k + 1) * sw] for k in range(N)]
        p_x0, p_uprev, p_kappa, p_ref, p_obs = t.split_parameters(p)
        dx, du = ca.DM(t.x_scale), ca.DM(t.u_scale)
        blocks, cost = [], 0
        for k in range(N):
            gk, rk = t.stage(X[k], U[k], X[k + 1], du * V[k], p_kappa[k], p_kappa[k + 1], p_ref, p_obs)
            blocks.append(gk)
            cost = cost + ca.sumsqr(rk)

        g, lbg, ubg, keys = [], [], [], []
        path_rows = []

        def add(expr, lo, hi, kind: str, k: int, rows=None) -> None:
            """Append rows; ``keys`` names each (kind, stage, row of the template's block)."""
            g.append(expr)
            lbg.extend(lo)
            ubg.extend(hi)
            keys.extend((kind, k, j) for j in (range(len(lo)) if rows is None else rows))

        zeros_x, zeros_u = [0.0] * nx, [0.0] * nu
        for k in range(N):
            lo = t.lbg[nx + k * b: nx + (k + 1) * b]
            hi = t.ubg[nx + k * b: nx + (k + 1) * b]
            add(blocks[k][:nx], zeros_x, zeros_x, "defect", k)          # dynamics of z
            add(V[k + 1] - U[k], zeros_u, zeros_u, "lift", k)
            n0 = len(lbg)
            if k == 0:
                add((X[0] * dx - p_x0) / dx, zeros_x, zeros_x, "init", 0)
                add(V[0] - p_uprev / du, zeros_u, zeros_u, "init_u", 0)
            # rows not imposed at this stage (both bounds infinite: the state-only rows at k = 0)
            rows = [j for j in range(nx, nx + n_interval) if np.isfinite(lo[j]) or np.isfinite(hi[j])]
            add(blocks[k][rows], lo[rows], hi[rows], "interval", k, rows)
            if k >= 1:
                add(blocks[k - 1][nx + n_interval:], lo[nx + n_interval:], hi[nx + n_interval:], "node", k)
            path_rows.append(len(lbg) - n0)
        n0 = len(lbg)
        add(blocks[N - 1][nx + n_interval:], t.lbg[-n_node:], t.ubg[-n_node:], "node", N)
        path_rows.append(len(lbg) - n0)
        self.nlp = {"x": w, "p": p, "f": cost, "g": ca.vertcat(*g)}
        self.lbg, self.ubg = np.array(lbg, dtype=float), np.array(ubg, dtype=float)
        # (kind, stage, row of the template block) of every row; the dual shift gives each row the
        # multiplier of the same row one stage later
        index = {key: i for i, key in enumerate(keys)}
        self.row_keys = keys
        self._dual_source = np.array([index.get((kind, k + 1, j), i) if kind not in ("init", "init_u") else i
                                      for i, (kind, k, j) in enumerate(keys)])
        opts = {"structure_detection": "manual", "N": N, "nx": [self.node_width] * (N + 1),
                "nu": [nu] * N + [0], "ng": path_rows, "expand": False, "print_time": False,
                "error_on_fail": False,
                "fatrop": {"print_level": 0, "tol": t.config.tol, "max_iter": t.config.max_iter, **FATROP_OPTIONS}}
        solver = ca.nlpsol("planner_fatrop", "fatrop", self.nlp, opts)
        if codegen:
            from .codegen import compile_solver

            self.compiled = compile_solver(solver, f"ltplan_fatrop_{self.config.model}_N{N}")
            solver = ca.nlpsol("planner_fatrop", "fatrop", str(self.compiled.path), opts)
        self.solver = solver

    # -- layout -------------------------------------------------------------------------------
    def parameters(self, *args, **kwargs) -> np.ndarray:
        return self.template.parameters(*args, **kwargs)

    def pack(self, states: np.ndarray, inputs: np.ndarray, u_prev: np.ndarray) -> np.ndarray:
        """Scaled decision vector from unscaled (N+1, nx) states, (N, nu) inputs and the
        previously applied input."""
        parts, before = [], np.asarray(u_prev, dtype=float)
        for k in range(self.N):
            parts += [states[k] / self.x_scale, before / self.u_scale, inputs[k] / self.u_scale]
            before = inputs[k]
        parts += [states[self.N] / self.x_scale, before / self.u_scale]
        return np.concatenate(parts)

    def unpack(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        N, nx, nu, sw = self.N, self.nx, self.nu, self.stage_width
        w = np.asarray(w).ravel()
        body = w[: N * sw].reshape(N, sw)
        states = np.vstack([body[:, :nx], w[N * sw: N * sw + nx]]) * self.x_scale
        return states, body[:, nx + nu:] * self.u_scale

    def variable_bounds(self, y_bounds: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
        """The template's bounds (lane bounds on y_e at nodes 1..N) in this layout; v is free."""
        lo_t, hi_t = self.template.variable_bounds(y_bounds)
        N, nx, nu, sw = self.N, self.nx, self.nu, self.stage_width
        sw_t = nx + nu
        lo, hi = np.full(self.n_w, -np.inf), np.full(self.n_w, np.inf)
        for k in range(N + 1):
            lo[k * sw: k * sw + nx] = lo_t[k * sw_t: k * sw_t + nx]
            hi[k * sw: k * sw + nx] = hi_t[k * sw_t: k * sw_t + nx]
            if k < N:
                lo[k * sw + nx + nu: (k + 1) * sw] = lo_t[k * sw_t + nx: (k + 1) * sw_t]
                hi[k * sw + nx + nu: (k + 1) * sw] = hi_t[k * sw_t + nx: (k + 1) * sw_t]
        return lo, hi

    def shift_duals(self, lam_x: np.ndarray, lam_g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Multipliers shifted by one stage (the last stage's repeated)."""
        sw, N = self.stage_width, self.N
        lx = lam_x.copy()
        lx[: (N - 1) * sw] = lam_x[sw: N * sw]
        return lx, lam_g[self._dual_source]

    # -- solving ------------------------------------------------------------------------------
    def solve(self, p: np.ndarray, guess_states: np.ndarray, guess_inputs: np.ndarray,
              y_bounds: tuple[float, float], lam_x: np.ndarray | None = None,
              lam_g: np.ndarray | None = None) -> tuple[Plan, dict]:
        """Solve once (same contract as :meth:`PlannerOCP.solve`; ``raw`` in this layout)."""
        lbx, ubx = self.variable_bounds(y_bounds)
        u_prev = self.template.split_parameters(p)[1]
        w0 = np.clip(self.pack(guess_states, guess_inputs, u_prev), lbx, ubx)
        return solve_nlp(self.solver, self.unpack, w0, p, (lbx, ubx), (self.lbg, self.ubg), lam_x, lam_g)
