"""Real-time iteration (RTI) back end: one Gauss-Newton SQP step per planner step (as acados'
SQP-RTI does).

With ``qp_solver="hpipm"`` the steps are those of the stage-wise SQP back end
(:mod:`.sqp`): the QP in the stage-wise layout, solved by HPIPM with the stage structure, and
the cold steps solved to convergence by that SQP (so every step's multipliers are in one
layout); with code generation each RTI step is one compiled C call (linearisation and QP,
:mod:`.fused`, HPIPM in its absolute formulation). The other QP solvers take the QP of the problem's own layout, as below.

Each planner step linearises the NLP of :class:`~ltplan.problem.PlannerProblem` once at the
shifted previous solution and solves one convex QP: the Hessian is the Gauss-Newton matrix
``2 J_r^T J_r`` of the cost residual (every term of eqs. 8-9 is a weighted square), the
constraints (dynamics, traction, collision rows, ...) are linearised. Without a converged start
there is nothing to iterate from, so a step without multipliers (the first, or after a failure)
is solved to convergence by the ``ipopt`` back end with the same options (and time budget).
The QP itself runs without a time limit: CasADi 3.7's OSQP interface does not accept OSQP's
``time_limit`` (its ``max_iter`` bounds it); a step over its budget is logged. The quality lost
against full convergence is measured by the benchmark (``benchmarks/``).
"""

from __future__ import annotations

import dataclasses
import time

import casadi as ca
import numpy as np

from ..codegen import compile_library
from ..config import SolverOptions
from ..problem import Plan, PlannerProblem
from .base import Raw, library_name

#: Options of the QP solvers for the RTI step (``SolverOptions.qp_solver``).
QP_OPTIONS = {
    # ADMM to 1e-4 without polishing, termination checked every 5 iterations and 5 Ruiz scaling
    # passes (benchmarks/README.md); a QP that has not converged in max_iter is a failed step
    "osqp": {"osqp": {"verbose": False, "eps_abs": 1e-4, "eps_rel": 1e-4, "max_iter": 4000, "polish": False,
                      "check_termination": 5, "scaling": 5},
             "warm_start_primal": True, "warm_start_dual": True},
    "qrqp": {"print_iter": False, "print_header": False},
    "proxqp": {"proxqp": {"eps_abs": 1e-7, "max_iter": 1000}},
    "daqp": {},
    "qpoases": {"printLevel": "none", "sparse": True},
    "hpipm": {},
}


class RtiBackend:
    """One SQP step per solve (with multipliers), else a converged IPOPT solve."""

    name = "rti"

    def __init__(self, problem: PlannerProblem, options: SolverOptions):
        from . import make_backend  # the cold-start solver: the registry's IPOPT back end

        self.problem, self.options = problem, options
        self.compiled = None
        #: with ``qp_solver="hpipm"``: the stage-wise SQP back end that makes the steps
        self.sqp = None
        if options.qp_solver == "hpipm":
            from .sqp import SqpBackend

            self.sqp = SqpBackend(problem, options, one_iteration=True)
            self.cold = self.sqp
            self.compiled = self.sqp.compiled
            return
        self.cold = make_backend(problem, dataclasses.replace(options, solver="ipopt"))
        nlp = problem.assemble(ca.SX)
        w, p, g, res = nlp["x"], nlp["p"], nlp["g"], nlp["res"]
        j_r = ca.jacobian(res, w)
        j_g = ca.jacobian(g, w)
        hess = 2 * ca.mtimes(j_r.T, j_r)
        grad = 2 * ca.mtimes(j_r.T, res) + ca.DM(problem.penalty)  # the slacks' L1 penalty is linear in w
        lin = ca.Function("rti_linearise", [w, p], [hess, grad, g, j_g, nlp["f"]],
                          ["w", "p"], ["H", "grad", "g", "J_g", "f"])
        if options.codegen:
            self.compiled = compile_library(lin, library_name("rti_", problem))
            lin = ca.external("rti_linearise", str(self.compiled.path))
        self.linearise = lin
        #: the NLP's objective alone, for the cost of the iterate (the linearisation is not needed there)
        self.objective = ca.Function("rti_objective", [w, p], [nlp["f"]], ["w", "p"], ["f"])
        opts = {**QP_OPTIONS.get(options.qp_solver, {}), "error_on_fail": False}
        self.qp = ca.conic("rti_qp", options.qp_solver, {"h": hess.sparsity(), "a": j_g.sparsity()}, opts)

    def shift_duals(self, lam_x, lam_g):
        if self.sqp is not None:
            return self.sqp.shift_duals(lam_x, lam_g)
        return self.problem.shift_duals(lam_x, lam_g)

    def solver_stats(self) -> dict:
        """The last step's statistics (with HPIPM: the SQP back end's, which names its QP solver)."""
        if self.sqp is not None:
            return self.sqp.solver_stats()
        return {}

    def solve(self, p, guess_states, guess_inputs, bounds, duals=None) -> tuple[Plan, Raw]:
        """One SQP step from the guess (or a converged IPOPT solve without multipliers)."""
        if self.sqp is not None:  # HPIPM on the stage-wise QP; cold steps by the SQP to convergence
            plan, raw = self.sqp.solve(p, guess_states, guess_inputs, bounds, duals)
            if duals is None:
                plan.status = f"rti cold start: {plan.status}"
            return plan, raw
        if duals is None:
            plan, raw = self.cold.solve(p, guess_states, guess_inputs, bounds)
            plan.status = f"rti cold start: {plan.status}"
            return plan, raw
        prob = self.problem
        lbx, ubx = bounds
        t0 = time.perf_counter()
        w0 = np.clip(prob.pack(guess_states, guess_inputs), lbx, ubx)
        hess, grad, g, j_g, _ = self.linearise(w0, p)
        g = np.asarray(g).ravel()
        sol = self.qp(h=hess, g=grad, a=j_g, lba=prob.lbg - g, uba=prob.ubg - g,
                      lbx=lbx - w0, ubx=ubx - w0, lam_x0=duals[0], lam_a0=duals[1])
        elapsed = time.perf_counter() - t0
        stats = self.qp.stats()
        w = w0 + np.asarray(sol["x"]).ravel()
        ok = bool(stats.get("success", False)) and bool(np.all(np.isfinite(w)))
        states, inputs = prob.unpack(w)
        f = float(self.objective(w, p))
        plan = Plan(success=ok, status="rti" if ok else f"rti QP failed ({stats.get('return_status', '?')})",
                    iterations=1, solve_time_s=elapsed, cost=f, states=states, inputs=inputs)
        raw = {"w": w, "lam_x": np.asarray(sol["lam_x"]).ravel(), "lam_g": np.asarray(sol["lam_a"]).ravel()}
        return plan, raw
