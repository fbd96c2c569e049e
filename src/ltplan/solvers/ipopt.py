"""IPOPT back end: the planner NLP solved to convergence by IPOPT (MUMPS), warm-started."""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..codegen import compile_solver
from ..config import SolverOptions
from ..problem import Plan, PlannerProblem
from .base import Raw, library_name, solve_nlp


def ipopt_options(options: SolverOptions, ts_s: float | None = None) -> dict:
    """IPOPT settings for the planner NLP.

    The step's time budget (:meth:`SolverOptions.budget_s` for sample time ``ts_s`` [s]) is
    IPOPT's ``max_wall_time`` (IPOPT >= 3.14) and caps ``max_cpu_time``; without ``ts_s`` only
    an explicit ``time_budget_s`` is imposed.
    """
    budget = options.budget_s(ts_s) if ts_s is not None else options.time_budget_s
    limits = {"max_cpu_time": options.max_cpu_time_s} if budget is None else \
        {"max_cpu_time": min(options.max_cpu_time_s, budget), "max_wall_time": budget}
    return {
        "print_level": 0, "sb": "yes", "max_iter": options.max_iter, "tol": options.tol,
        "acceptable_tol": 1e-4, "acceptable_iter": 5, **limits,
        "mu_strategy": "adaptive", "nlp_scaling_method": "gradient-based",
        # the variables are scaled already: MUMPS' own scaling passes only cost time here
        "mumps_permuting_scaling": 0, "mumps_scaling": 0,
        # warm start from the shifted primal-dual solution (ignored without multipliers)
        "warm_start_init_point": "yes", "warm_start_bound_push": 1e-6,
        "warm_start_mult_bound_push": 1e-6, "warm_start_slack_bound_push": 1e-6,
    }


class IpoptBackend:
    """The NLP of :meth:`PlannerProblem.assemble` through ``ca.nlpsol(..., "ipopt")``.

    Without code generation the NLP is one SX graph (every stage inlined: fastest in CasADi's
    virtual machine); with it, an MX graph with one call of the stage function per stage
    (compact generated C), compiled once and cached (:mod:`ltplan.codegen`).
    """

    name = "ipopt"

    def __init__(self, problem: PlannerProblem, options: SolverOptions):
        self.problem, self.options = problem, options
        self.compiled = None
        self.nlp = problem.assemble(ca.MX if options.codegen else ca.SX)
        self.nlp.pop("res")
        opts = {"ipopt": ipopt_options(options, problem.config.ts_s), "print_time": False, "error_on_fail": False}
        solver = ca.nlpsol("planner", "ipopt", self.nlp, opts)
        if options.codegen:
            self.compiled = compile_solver(solver, library_name("", problem))
            solver = ca.nlpsol("planner", "ipopt", str(self.compiled.path), opts)
        self.solver = solver

    def solve(self, p, guess_states, guess_inputs, bounds, duals=None) -> tuple[Plan, Raw]:
        prob = self.problem
        w0 = np.clip(prob.pack(guess_states, guess_inputs), *bounds)
        return solve_nlp(self.solver, prob.unpack, w0, p, bounds, (prob.lbg, prob.ubg), duals)

    def shift_duals(self, lam_x, lam_g):
        return self.problem.shift_duals(lam_x, lam_g)
