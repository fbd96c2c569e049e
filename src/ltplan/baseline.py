"""The paper-style baseline: the planner's NLP as the paper builds it (CasADi Opti, MX, IPOPT).

Ahmed & Shim solved their planners with CasADi 3.6.5 from MATLAB, IPOPT, no code generation.
:class:`PaperStyleOCP` is that formulation of ltplan's own NLP: the Opti stack, the model, cost
and constraints as MX expressions (:meth:`ltplan.ocp.PlannerOCP.stage_function` with
``sym=ca.MX``), no ``expand``, no code generation. It is a drop-in for
:class:`~ltplan.ocp.PlannerOCP` inside a :class:`~ltplan.planner.Planner`, so the receding-horizon
loop and its warm start are identical, and serves the benchmark (``benchmarks/``) and the timing
table of the paper report (:func:`ltplan.experiments.timing.time_paper_style`).
"""

from __future__ import annotations

import math
import time

import casadi as ca
import numpy as np

from .ocp import Plan, PlannerOCP


class PaperStyleOCP:
    """The planner's NLP as the paper builds it: CasADi Opti, MX, IPOPT, no expand, no codegen.

    A drop-in for :class:`ltplan.ocp.PlannerOCP` inside a :class:`ltplan.planner.Planner`: it has
    the same ``solve(p, guess_states, guess_inputs, y_bounds, lam_x, lam_g) -> (Plan, raw)``
    interface and takes and returns primal-dual values in ``PlannerOCP``'s layout, so the
    planner's shift-and-warm-start logic is unchanged. ``template`` supplies the problem data
    (scales, stage function, constraint bounds, variable-bound templates, parameter layout).

    The Opti problem: decision variables ``X`` (nx x N+1) and ``U`` (nu x N), scaled as ltplan
    scales them; parameter ``P`` (the same vector as ``PlannerOCP.parameters``); constraints, in
    this order: the initial-state block, the N stage blocks (``template.stage_function(ca.MX)``
    called on the Opti expressions, bounds ``template.lbg/ubg``), then the variable bounds as
    ``opti.bounded`` constraints (their values are Opti parameters because the lane bounds on
    ``y_e`` are given per solve). Variable bounds are general constraints here, as in an Opti
    formulation of the paper's time; IPOPT treats ltplan's as simple bounds.
    """

    def __init__(self, template: PlannerOCP, inline: bool = False):
        t = self.template = template
        self.vehicle, self.config, self.model = t.vehicle, t.config, t.model
        self.x_scale, self.u_scale, self.ix = t.x_scale, t.u_scale, t.ix
        self.block_size, self.n_p, self.n_w = t.block_size, t.n_p, t.n_w
        self.lbg, self.ubg = t.lbg, t.ubg
        self.codegen, self.compiled = False, None
        self.graph = "opti-mx-inline" if inline else "opti-mx-calls"
        self.last_stats: dict = {}
        cfg, mod = t.config, t.model
        N, nx, nu = cfg.horizon, mod.nx, mod.nu
        stage = t.stage_function(sym=ca.MX)[0]

        opti = self.opti = ca.Opti()
        X = self.X = opti.variable(nx, N + 1)
        U = self.U = opti.variable(nu, N)
        P = self.P = opti.parameter(t.n_p)
        p_x0, p_uprev, p_kappa, p_ref, p_obs = t.split_parameters(P)
        dx, du = ca.DM(self.x_scale), ca.DM(self.u_scale)
        opti.subject_to((X[:, 0] * dx - p_x0) / dx == 0)
        cost = 0
        b = self.block_size
        for k in range(N):
            u_before = p_uprev if k == 0 else du * U[:, k - 1]
            args = [X[:, k], U[:, k], X[:, k + 1], u_before, p_kappa[k], p_kappa[k + 1], p_ref, p_obs]
            gk, rk = stage.call(args, True) if inline else stage(*args)  # stage residual: cost = sum(rk^2)
            rows = slice(nx + k * b, nx + (k + 1) * b)
            opti.subject_to(opti.bounded(self.lbg[rows], gk, self.ubg[rows]))
            cost = cost + ca.sumsqr(rk)
        opti.minimize(cost)

        # variable bounds: the template's finite entries plus the lane bounds on y_e at every node
        lbx, ubx = t._lbx_template, t._ubx_template
        sw = nx + nu
        self._y_rows = np.array([k * sw + mod.ix("y_e") for k in range(1, N + 1)])  # as PlannerOCP
        has_lo, has_hi = np.isfinite(lbx), np.isfinite(ubx)
        has_lo[self._y_rows] = has_hi[self._y_rows] = True
        w = ca.vertcat(*[ca.vertcat(X[:, k], U[:, k]) for k in range(N)], X[:, N])
        self._i_both = np.flatnonzero(has_lo & has_hi)
        self._i_lo = np.flatnonzero(has_lo & ~has_hi)
        self._i_hi = np.flatnonzero(~has_lo & has_hi)
        self._lb_both = opti.parameter(len(self._i_both))
        self._ub_both = opti.parameter(len(self._i_both))
        self._lb_lo = opti.parameter(len(self._i_lo))
        self._ub_hi = opti.parameter(len(self._i_hi))
        opti.subject_to(opti.bounded(self._lb_both, w[self._i_both.tolist()], self._ub_both))
        if len(self._i_lo):
            opti.subject_to(opti.bounded(self._lb_lo, w[self._i_lo.tolist()], ca.inf))
        if len(self._i_hi):
            opti.subject_to(opti.bounded(-ca.inf, w[self._i_hi.tolist()], self._ub_hi))
        #: index in w of each bound row, in Opti's g order (after the template's constraints)
        self._bound_w = np.concatenate([self._i_both, self._i_lo, self._i_hi])
        self.n_g = len(self.lbg)
        assert opti.ng == self.n_g + len(self._bound_w), (opti.ng, self.n_g, len(self._bound_w))

        opti.solver("ipopt", {"expand": False, "print_time": False}, t.ipopt_options())
        # construct the solver now (Opti does it lazily in the first solve), so that the first
        # step's time is a solve, as for PlannerOCP whose solver is built in its constructor
        for par, n in ((self.P, t.n_p), (self._lb_both, len(self._i_both)), (self._ub_both, len(self._i_both)),
                       (self._lb_lo, len(self._i_lo)), (self._ub_hi, len(self._i_hi))):
            opti.set_value(par, np.zeros(n))
        adv = opti.advanced
        adv.bake()
        adv.solve_prepare()

    # the planner calls these on its ``ocp``
    def parameters(self, *args, **kwargs) -> np.ndarray:
        return self.template.parameters(*args, **kwargs)

    def shift_duals(self, lam_x: np.ndarray, lam_g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.template.shift_duals(lam_x, lam_g)

    def pack(self, states, inputs):
        return self.template.pack(states, inputs)

    def unpack(self, w):
        return self.template.unpack(w)

    @property
    def stage_width(self) -> int:
        return self.template.stage_width

    def solver_stats(self) -> dict:
        return self.last_stats

    def solve(self, p: np.ndarray, guess_states: np.ndarray, guess_inputs: np.ndarray,
              y_bounds: tuple[float, float], lam_x: np.ndarray | None = None,
              lam_g: np.ndarray | None = None) -> tuple[Plan, dict]:
        """Solve once (same contract as :meth:`PlannerOCP.solve`)."""
        t, opti = self.template, self.opti
        N, nx, nu = self.config.horizon, self.model.nx, self.model.nu
        lbx, ubx = t.variable_bounds(y_bounds)
        w0 = np.clip(t.pack(guess_states, guess_inputs), lbx, ubx)
        sw = nx + nu
        body = w0[: N * sw].reshape(N, sw)
        opti.set_value(self.P, p)
        opti.set_value(self._lb_both, lbx[self._i_both])
        opti.set_value(self._ub_both, ubx[self._i_both])
        if len(self._i_lo):
            opti.set_value(self._lb_lo, lbx[self._i_lo])
        if len(self._i_hi):
            opti.set_value(self._ub_hi, ubx[self._i_hi])
        opti.set_initial(self.X, np.column_stack([body[:, :nx].T, w0[N * sw:]]))
        opti.set_initial(self.U, body[:, nx:].T)
        lam0 = np.zeros(opti.ng)
        if lam_x is not None and lam_g is not None:  # ltplan layout -> Opti's g rows
            lam0[: self.n_g] = lam_g
            lam0[self.n_g:] = lam_x[self._bound_w]
        opti.set_initial(opti.lam_g, lam0)
        t0 = time.perf_counter()
        try:
            opti.solve_limited()
            error = None
        except RuntimeError as exc:  # e.g. an evaluation error IPOPT could not recover from
            error = str(exc).splitlines()[0][:200]
        elapsed = time.perf_counter() - t0
        stats = self.last_stats = dict(opti.stats())
        if error is None:
            xs = np.asarray(opti.value(self.X)).reshape(nx, N + 1)
            us = np.asarray(opti.value(self.U)).reshape(nu, N)
            w_opt = np.concatenate([np.concatenate([xs[:, k], us[:, k]]) for k in range(N)] + [xs[:, N]])
            lam = np.asarray(opti.value(opti.lam_g)).ravel()
            cost = float(opti.value(opti.f))
        else:
            w_opt, lam, cost = w0, np.zeros(opti.ng), math.nan
        states, inputs = t.unpack(w_opt)
        finite = bool(np.all(np.isfinite(w_opt)))
        success = error is None and bool(stats.get("success", False)) and finite
        plan = Plan(success=success, status=error or str(stats.get("return_status", "unknown")),
                    iterations=int(stats.get("iter_count", -1)), solve_time_s=elapsed, cost=cost,
                    states=states, inputs=inputs)
        lam_x_out = np.zeros(self.n_w)
        lam_x_out[self._bound_w] = lam[self.n_g:]
        raw = {"w": w_opt, "lam_x": lam_x_out, "lam_g": lam[: self.n_g].copy()}
        return plan, raw
