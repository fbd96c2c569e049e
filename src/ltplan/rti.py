"""Real-time iteration (RTI): one Gauss-Newton SQP step per planner step, as acados' SQP-RTI does.

Each planner step linearises the NLP of :class:`~ltplan.ocp.PlannerOCP` once at the shifted
previous solution and solves one convex QP: the Hessian is the Gauss-Newton matrix
``2 J_r^T J_r`` of the cost residual (every term of eqs. 8-9 is a weighted square), the
constraints (dynamics, traction, collision ellipses, ...) are linearised. Without a fully
converged start there is nothing to iterate from, so a step without a warm start (the first,
or after a failure) is solved to convergence by the template's IPOPT.

The quality lost against full convergence is measured by the benchmark (``benchmarks/``).
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from .ocp import Plan, PlannerOCP


#: Options of the QP solvers tried for the RTI step.
QP_OPTIONS = {
    # ADMM to 1e-4 without polishing, termination checked every 5 iterations (default 25) and 5
    # Ruiz scaling passes (default 10): median 1.1 ms for the new planner at N = 25 against 1.75 ms
    # with OSQP's defaults for both, same share of solved QPs. A QP that has not converged in
    # max_iter counts as a failed step (fallback); the QPs that failed here did not converge in
    # 10000 iterations either, and 4000 cut the longest step from ~180 to ~70 ms.
    "osqp": {"osqp": {"verbose": False, "eps_abs": 1e-4, "eps_rel": 1e-4, "max_iter": 4000, "polish": False,
                      "check_termination": 5, "scaling": 5},
             "warm_start_primal": True, "warm_start_dual": True},
    "qrqp": {"print_iter": False, "print_header": False},
    "proxqp": {"proxqp": {"eps_abs": 1e-7, "max_iter": 1000}},
    "daqp": {},
    "qpoases": {"printLevel": "none", "sparse": True},
    "hpipm": {},
}


class RtiOCP:
    """Drop-in replacement for :class:`PlannerOCP` in a :class:`~ltplan.planner.Planner`.

    ``qp_solver``: a CasADi conic plugin for sparse convex QPs (``osqp`` by default).
    ``codegen``: compile the linearisation to C (cached like the NLP solvers).
    """

    def __init__(self, template: PlannerOCP, qp_solver: str = "osqp", codegen: bool = False):
        self.template = template
        self.config = template.config
        self.model = template.model
        self.vehicle = template.vehicle
        self.x_scale, self.u_scale = template.x_scale, template.u_scale
        self.block_size, self.lbg, self.ubg = template.block_size, template.lbg, template.ubg
        self.compiled = None
        nlp = template.assemble(ca.SX)
        w, p, g, res = nlp["x"], nlp["p"], nlp["g"], nlp["res"]
        j_r = ca.jacobian(res, w)
        j_g = ca.jacobian(g, w)
        hess = 2 * ca.mtimes(j_r.T, j_r)
        grad = 2 * ca.mtimes(j_r.T, res)
        lin = ca.Function("rti_linearise", [w, p], [hess, grad, g, j_g, ca.sumsqr(res)],
                          ["w", "p"], ["H", "grad", "g", "J_g", "f"])
        if codegen:
            from .codegen import compile_library

            self.compiled = compile_library(lin, f"ltplan_rti_{self.config.model}_N{self.config.horizon}")
            lin = ca.external("rti_linearise", str(self.compiled.path))
        self.linearise = lin
        opts = QP_OPTIONS.get(qp_solver, {})
        opts = {**opts, "error_on_fail": False}
        self.qp = ca.conic("rti_qp", qp_solver, {"h": hess.sparsity(), "a": j_g.sparsity()}, opts)
        self._lbx_template, self._ubx_template = template._lbx_template, template._ubx_template
        self.n_w = template.n_w

    # the Planner uses these from its OCP
    def pack(self, states, inputs):
        return self.template.pack(states, inputs)

    def unpack(self, w):
        return self.template.unpack(w)

    def parameters(self, *args, **kwargs):
        return self.template.parameters(*args, **kwargs)

    def shift_duals(self, lam_x, lam_g):
        return self.template.shift_duals(lam_x, lam_g)

    @property
    def stage_width(self) -> int:
        return self.template.stage_width

    def solve(self, p: np.ndarray, guess_states: np.ndarray, guess_inputs: np.ndarray,
              y_bounds: tuple[float, float], lam_x: np.ndarray | None = None,
              lam_g: np.ndarray | None = None) -> tuple[Plan, dict]:
        """One SQP step from the guess (or a converged IPOPT solve without multipliers)."""
        if lam_x is None or lam_g is None:
            plan, raw = self.template.solve(p, guess_states, guess_inputs, y_bounds)
            plan.status = f"rti cold start: {plan.status}"
            return plan, raw
        lbx, ubx = self.template.variable_bounds(y_bounds)
        t0 = time.perf_counter()
        w0 = np.clip(self.pack(guess_states, guess_inputs), lbx, ubx)
        hess, grad, g, j_g, _ = self.linearise(w0, p)
        sol = self.qp(h=hess, g=grad, a=j_g, lba=self.lbg - np.asarray(g).ravel(), uba=self.ubg - np.asarray(g).ravel(),
                      lbx=lbx - w0, ubx=ubx - w0, lam_x0=lam_x, lam_a0=lam_g)
        elapsed = time.perf_counter() - t0
        stats = self.qp.stats()
        step = np.asarray(sol["x"]).ravel()
        w = w0 + step
        ok = bool(stats.get("success", False)) and bool(np.all(np.isfinite(w)))
        states, inputs = self.unpack(w)
        _, _, _, _, f = self.linearise(w, p)
        plan = Plan(success=ok, status="rti" if ok else f"rti QP failed ({stats.get('return_status', '?')})",
                    iterations=1, solve_time_s=elapsed, cost=float(f), states=states, inputs=inputs)
        raw = {"w": w, "lam_x": np.asarray(sol["lam_x"]).ravel(), "lam_g": np.asarray(sol["lam_a"]).ravel()}
        return plan, raw
