"""Structure-exploiting SQP back end: Gauss-Newton SQP on the stage-wise NLP, each QP solved by
HPIPM (CasADi's ``hpipm`` conic plugin, with the stage structure passed).

The stage-wise form is the one of :mod:`.fatrop` (the previous input lifted into the state:
node ``k`` holds ``z_k = [x_k, v_k]`` with ``v_k = u_{k-1}``, every row of stage ``k`` depends
on ``z_k`` and ``u_k`` alone) with the initial node eliminated: ``z_0 = [x_init, u_prev]``
(scaled) is a parameter, not a variable. Decision vector (scaled as in the problem):
``[u_0, z_1, u_1, ..., z_{N-1}, u_{N-1}, z_N]``. Constraints, per stage ``k = 0..N-1``: the
dynamics ``z_{k+1} - [F(x_k, u_k), u_k]`` (equalities), then the stage's path rows (the
input-rate, traction, power, ``|a_y|`` rows of interval ``k`` and the curvature, road-corner and collision
rows at ``x_k`` for ``k >= 1``); last the terminal node's curvature and collision rows. HPIPM
gets ``nx = [0, nz, ..., nz]``, ``nu = [nu, ..., nu, 0]`` and the path-row counts ``ng`` (N+1
entries each: CasADi's interface wants N+1 although its documentation says N).

Each SQP iteration evaluates the Gauss-Newton Hessian ``2 J_r^T J_r`` of the cost residual, the
cost gradient, the constraints and their Jacobian, the cost and the Lagrangian gradient for the
KKT test, and solves one QP. With code generation (and :attr:`SolverOptions.fused_step`) that
is one compiled C call per iteration (:mod:`.fused`: linearisation, HPIPM and the full step's
cost, constraints and Lagrangian gradient together); otherwise a compiled linearisation and
CasADi's QP call. Hessian (:attr:`SolverOptions.hessian`): Gauss-Newton, or the Lagrangian's
exact Hessian (from the start, or once Gauss-Newton converges slowly: it ignores the
constraints' curvature, and converges only linearly where that matters, e.g. at an active
collision ellipse); an exact-Hessian QP that HPIPM does not solve (it may be nonconvex), whose
step has negative curvature (it heads for a saddle point) or is damped by the line search, is replaced by the Gauss-Newton one for the rest of the solve. Globalisation: a backtracking line
search on the l1 merit function ``f + mu * (constraint violation)`` (``mu`` above the largest
multiplier), with a watchdog: full steps are taken (as acados' default fixed step) while the merit
descends, and also for up to :data:`WATCHDOG_STEPS` consecutive full steps that do not descend;
after that the solve backtracks until a full step descends again (exact-Hessian steps are always
judged by the line search). The full step's linearisation is
the one at the trial point, which is then the next iteration's. Termination: IPOPT's test on the same tolerance
(:attr:`~ltplan.config.SolverOptions.tol`): the Lagrangian gradient's max-norm over IPOPT's
dual scaling ``s_d`` and the largest constraint and bound violation at most ``tol``.

Time budget (:meth:`~ltplan.config.SolverOptions.budget_s`): checked before each QP. A solve
stopped there or at ``max_iter`` hands back its last iterate as a plan only when that iterate
is feasible: every constraint and bound violated by at most ``tol`` (scaled units, the primal
half of the KKT test; IPOPT's own ``constr_viol_tol`` is 1e-4), status ``sqp feasible iterate
(<why it stopped>)``. Otherwise the solve fails and the planner's fallback chain takes over at
once, as after IPOPT's ``max_wall_time``. (Gauss-Newton converges slowly where the collision
rows are active with large multipliers: its full steps break the linearised dynamics and the
line search damps them for tens of iterations; the budget then stopped feasible, usable plans.)

Warm start: primal from the shifted previous solution (the planner's guess), dual from the
shifted multipliers (used by the KKT test and the merit penalty; CasADi's HPIPM interface
takes no multipliers, so each QP starts cold). The :mod:`.rti` back end with
``qp_solver="hpipm"`` runs one iteration of this method per step.
"""

from __future__ import annotations

import math
import time

import casadi as ca
import numpy as np

from ..codegen import compile_library
from ..config import SolverOptions
from ..errors import InputError
from ..problem import Plan, PlannerProblem
from .base import Raw, library_name

#: HPIPM settings (CasADi 3.8's plugin): the "speed" preset with an iteration cap; a QP that
#: hits the cap is still used when its KKT residuals are small (the cap's status is not a failure).
HPIPM_OPTIONS = {"hpipm": {"mode": "speed", "iter_max": 30}}
#: The real-time iteration's QPs (fused step): HPIPM's absolute formulation ("speed_abs"), fewer
#: iterations (6-7 against 7-30 on the paper scenario's QPs) at a step accuracy of ~1e-6 relative
#: to the QP's (no matter for one step; too coarse for the converged SQP's KKT test: 68 % converged).
HPIPM_RTI_OPTIONS = {"hpipm": {"mode": "speed_abs", "iter_max": 30}}
#: Line search: Armijo constant, step reduction, smallest step.
ARMIJO, BACKTRACK, ALPHA_MIN = 1e-4, 0.5, 1e-3
#: Watchdog: consecutive full steps without sufficient merit descent that are still taken before
#: the solve switches to backtracking (a line search from the first iteration damps evasive
#: manoeuvres for tens of iterations; a solve whose full steps do not settle falls back to it).
WATCHDOG_STEPS = 5
#: Relative merit change below which the line search does not distinguish (rounding of f and g
#: near the solution; without it the converging full steps were rejected on noise).
MERIT_NOISE = 1e-10
#: ``hessian="auto"``: after this many Gauss-Newton iterations, a reduction of the dual
#: infeasibility by less than this factor per iteration switches to the exact Hessian.
AUTO_AFTER, AUTO_RATIO = 2, 0.3
#: Statuses of a solve stopped before convergence whose last iterate may still be feasible: the
#: iteration cap, and the time budget (``BUDGET_STATUS`` followed by the budget).
CUT_STATUSES = ("max iterations",)
BUDGET_STATUS = "time budget"
#: Status of such a solve whose last iterate was feasible and is used as the plan (not converged;
#: the plan's status is ``"sqp "`` followed by it and why the solve stopped).
FEASIBLE_ITERATE = "feasible iterate"


class StagewiseNlp:
    """The planner NLP of ``problem`` in the stage-wise layout with the initial node eliminated
    (module docstring), its compiled linearisation and the conversions to and from the
    problem's layout."""

    def __init__(self, problem: PlannerProblem, codegen: bool = True, prefix: str = "sqp_", sym=None):
        self.problem = prob = problem
        N, nx, nu = prob.N, prob.nx, prob.nu
        nz = nx + nu
        self.nz = nz
        self.n_w = N * (nz + nu)
        if prob.ns:
            raise InputError("", "constraints", "the sqp back end (and the rti back end on HPIPM) takes hard "
                             "constraints only; use constraints = \"hard\" or the ipopt/fatrop back end",
                             prob.config.constraints)
        b = prob.block_size
        n_node = prob.n_node_rows  # curvature, road-corner and collision rows at x_{k+1}
        n_interval = b - nx - n_node
        # one inlined SX graph (an MX graph with one call per stage generated 2.6x slower C:
        # 1.03 against 0.39 ms per linearisation, double track N = 25)
        sym = sym or ca.SX
        w, p = sym.sym("w", self.n_w), sym.sym("p", prob.n_p)
        p_x0, p_uprev = prob.split_parameters(p)[:2]
        dx, du = ca.DM(prob.x_scale), ca.DM(prob.u_scale)
        Z = [ca.vertcat(p_x0 / dx, p_uprev / du)] + [w[self.z_start(k): self.z_start(k) + nz] for k in range(1, N + 1)]
        U = [w[self.u_start(k): self.u_start(k) + nu] for k in range(N)]
        X, V = [z[:nx] for z in Z], [z[nx:] for z in Z]
        blocks, res = [], []
        for k in range(N):
            gk, rk = prob.stage(*prob.stage_args(p, k, X[k], U[k], X[k + 1], du * V[k]))
            blocks.append(gk)
            res.append(rk)
        g, lbg, ubg, keys, ng = [], [], [], [], []

        def add(expr, lo, hi, kind, k, rows):
            g.append(expr)
            lbg.extend(lo)
            ubg.extend(hi)
            keys.extend((kind, k, j) for j in rows)

        for k in range(N):
            lo = prob.lbg[nx + k * b: nx + (k + 1) * b]
            hi = prob.ubg[nx + k * b: nx + (k + 1) * b]
            add(blocks[k][:nx], [0.0] * nx, [0.0] * nx, "defect", k, range(nx))
            add(V[k + 1] - U[k], [0.0] * nu, [0.0] * nu, "lift", k, range(nu))
            n0 = len(lbg)
            rows = [j for j in range(nx, nx + n_interval) if np.isfinite(lo[j]) or np.isfinite(hi[j])]
            add(blocks[k][rows], lo[rows], hi[rows], "interval", k, rows)
            if k >= 1:
                node = list(range(nx + n_interval, b))
                add(blocks[k - 1][node], lo[node], hi[node], "node", k, node)
            ng.append(len(lbg) - n0)
        node = list(range(nx + n_interval, b))
        add(blocks[N - 1][node], prob.lbg[len(prob.lbg) - n_node:], prob.ubg[len(prob.ubg) - n_node:], "node", N, node)
        ng.append(n_node)
        self.ng = ng
        self.lbg, self.ubg = np.array(lbg, dtype=float), np.array(ubg, dtype=float)
        self.row_keys = keys
        index = {key: i for i, key in enumerate(keys)}
        #: the dual shift gives each row the multiplier of the same row one stage later (the last repeated)
        self._dual_source = np.array([index.get((kind, k + 1, j), i) for i, (kind, k, j) in enumerate(keys)])
        g, r = ca.vertcat(*g), ca.vertcat(*res)
        lam_g = sym.sym("lam_g", g.numel())
        j_r, j_g = ca.jacobian(r, w), ca.jacobian(g, w)
        f = ca.sumsqr(r)
        grad = 2 * ca.mtimes(j_r.T, r)
        lin = ca.Function(f"{prefix}linearise", [w, p, lam_g],
                          [2 * ca.mtimes(j_r.T, j_r), grad, g, j_g, f, grad + ca.mtimes(j_g.T, lam_g)],
                          ["w", "p", "lam_g"], ["H", "grad", "g", "J_g", "f", "grad_lag"])
        fg = ca.Function(f"{prefix}merit", [w, p], [f, g], ["w", "p"], ["f", "g"])
        self.hess_sparsity, self.jac_sparsity = lin.sparsity_out(0), lin.sparsity_out(3)
        #: the uncompiled SX functions (the fused step, :mod:`.fused`, inlines them); ``trial_sx``:
        #: cost, constraints and the Lagrangian gradient (one reverse sweep) at a point
        self.linearise_sx, self.merit_sx = lin, fg
        self.trial_sx = ca.Function(f"{prefix}trial", [w, p, lam_g], [f, g, ca.gradient(f + ca.dot(lam_g, g), w)],
                                    ["w", "p", "lam_g"], ["f", "g", "grad_lag"])
        #: the Lagrangian's exact Hessian (the ``exact`` option, :attr:`SolverOptions.hessian`)
        self.hess_exact_sx = ca.Function(f"{prefix}hess_exact", [w, p, lam_g],
                                         [ca.hessian(f + ca.dot(lam_g, g), w)[0]], ["w", "p", "lam_g"], ["H"])
        self.prefix, self.codegen = prefix, codegen
        #: the compiled libraries so far (the merit function's; the linearisation's once it is used)
        self.compiled = []
        if codegen:
            lib = compile_library(fg, self._library_name(fg))
            self.compiled.append(lib)
            fg = ca.external(fg.name(), str(lib.path))
        self._linearise = None if codegen else lin
        self.merit = fg
        self._problem_index = self._make_problem_index()
        self.nx_stages = [0] + [nz] * N
        self.nu_stages = [nu] * N + [0]

    def _library_name(self, fn: ca.Function) -> str:
        return library_name(f"{self.prefix}{fn.name()[len(self.prefix):]}_", self.problem)

    @property
    def linearise(self) -> ca.Function:
        """``(w, p, lam_g) -> (H, grad, g, J_g, f, grad_lag)``: the Gauss-Newton Hessian, the cost
        gradient, the constraints and their Jacobian, the cost and the Lagrangian gradient. With
        code generation compiled on first use: the fused step (:mod:`.fused`) inlines it and does
        not need it, so a back end with the fused step never compiles it."""
        if self._linearise is None:
            lib = compile_library(self.linearise_sx, self._library_name(self.linearise_sx))
            self.compiled.append(lib)
            self._linearise = ca.external(self.linearise_sx.name(), str(lib.path))
        return self._linearise

    # -- layout ---------------------------------------------------------------------------------
    def z_start(self, k: int) -> int:
        """Index in w of z_k (k >= 1)."""
        return self.problem.nu + (k - 1) * (self.nz + self.problem.nu)

    def u_start(self, k: int) -> int:
        """Index in w of u_k."""
        return 0 if k == 0 else self.z_start(k) + self.nz

    def pack(self, states: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """Scaled w from unscaled (N+1, nx) states and (N, nu) inputs (x_0 is not a variable)."""
        prob = self.problem
        nx, nu = prob.nx, prob.nu
        # row k: [u_k, z_{k+1}] with z_{k+1} = [x_{k+1}, v_{k+1} = u_k]
        body = np.empty((prob.N, 2 * nu + nx))
        np.divide(inputs, prob.u_scale, out=body[:, :nu])
        np.divide(states[1:], prob.x_scale, out=body[:, nu:nu + nx])
        body[:, nu + nx:] = body[:, :nu]
        return body.ravel()

    def unpack(self, w: np.ndarray, x_init: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Unscaled ``(states, inputs)``; the first state is the given ``x_init``."""
        prob = self.problem
        nx, nu = prob.nx, prob.nu
        body = np.asarray(w).reshape(prob.N, nu + self.nz)
        states = np.empty((prob.N + 1, nx))
        states[0] = x_init
        np.multiply(body[:, nu: nu + nx], prob.x_scale, out=states[1:])
        return states, body[:, :nu] * prob.u_scale

    def convert_bounds(self, bounds: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """The problem's variable bounds in this layout (the lifted inputs are free)."""
        prob = self.problem
        N, nx, nu = prob.N, prob.nx, prob.nu

        def convert(bd: np.ndarray, free: float) -> np.ndarray:
            xs = np.vstack([bd[: N * (nx + nu)].reshape(N, nx + nu)[:, :nx], bd[N * (nx + nu):][None, :]])
            us = bd[: N * (nx + nu)].reshape(N, nx + nu)[:, nx:]
            return np.hstack([us, xs[1:], np.full((N, nu), free)]).ravel()

        return convert(bounds[0], -np.inf), convert(bounds[1], np.inf)

    def to_problem_layout(self, w: np.ndarray, p: np.ndarray) -> np.ndarray:
        """The problem's scaled decision vector of ``w`` (x_0 = the parameter's x_init, slacks 0):
        ``[x_0 / x_scale, w, 0]`` picked by :attr:`_problem_index`."""
        prob = self.problem
        x0 = np.asarray(p[: prob.nx], dtype=float) / prob.x_scale  # (p starts with the initial state)
        return np.concatenate([x0, np.asarray(w, dtype=float).ravel(), [0.0]])[self._problem_index]

    def _make_problem_index(self) -> np.ndarray:
        """Where each entry of the problem's decision vector (stage k: ``x_k, u_k, s_k``, then
        ``x_N``) is in ``[x_0 / x_scale, w, 0]``."""
        prob = self.problem
        nx, nu, N = prob.nx, prob.nu, prob.N
        zero = nx + self.n_w  # the appended 0 (the slacks)
        idx = []
        for k in range(N):
            idx.extend(range(nx) if k == 0 else range(nx + self.z_start(k), nx + self.z_start(k) + nx))
            idx.extend(range(nx + self.u_start(k), nx + self.u_start(k) + nu))
            idx.extend([zero] * prob.ns)
        idx.extend(range(nx + self.z_start(N), nx + self.z_start(N) + nx))
        return np.asarray(idx, dtype=np.intp)

    def shift_duals(self, lam_x: np.ndarray, lam_g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Multipliers shifted by one stage (the last stage's repeated)."""
        prob = self.problem
        sw = prob.nu + self.nz
        lx = np.asarray(lam_x, dtype=float).copy()
        # stage k's [u_k, z_{k+1}] takes stage k+1's; the last stays
        lx[: (prob.N - 1) * sw] = lam_x[sw:]
        return lx, np.asarray(lam_g, dtype=float)[self._dual_source]

    def violation(self, g: np.ndarray, w: np.ndarray, lbx: np.ndarray, ubx: np.ndarray) -> tuple[float, float]:
        """(max, l1) violation of the constraints and the bounds at ``w`` (scaled units)."""
        vg = np.maximum(np.maximum(self.lbg - g, g - self.ubg), 0.0)
        vx = np.maximum(np.maximum(lbx - w, w - ubx), 0.0)
        return float(max(vg.max(initial=0.0), vx.max(initial=0.0))), float(vg.sum() + vx.sum())


class SqpBackend:
    """Gauss-Newton SQP with HPIPM QPs on the stage-wise NLP (module docstring).

    ``one_iteration=True`` (the :mod:`.rti` back end's use): a step with multipliers is one
    full SQP step without line search (real-time iteration); without multipliers it iterates
    to convergence.
    """

    name = "sqp"

    def __init__(self, problem: PlannerProblem, options: SolverOptions, one_iteration: bool = False,
                 prefix: str = "sqp_"):
        self.problem, self.options = problem, options
        self.one_iteration = one_iteration
        self.nlp = StagewiseNlp(problem, codegen=options.codegen, prefix=prefix)
        sp = {"h": self.nlp.hess_sparsity, "a": self.nlp.jac_sparsity}
        opts = {**HPIPM_OPTIONS, "N": problem.N, "nx": self.nlp.nx_stages, "nu": self.nlp.nu_stages,
                "ng": self.nlp.ng, "error_on_fail": False, "print_problem": False, "print_time": False}
        self.qp = ca.conic(f"{prefix}qp", "hpipm", sp, opts)
        #: the fused step (:mod:`.fused`): one compiled C call per SQP iteration, or None
        self.fused = None
        if options.codegen and options.fused_step:
            from .fused import build_fused

            self.fused = build_fused(self.nlp, HPIPM_OPTIONS, f"{prefix}step", trial=True,
                                     lib_name=library_name(f"{prefix}step_", problem), hpipm_dir=options.hpipm_dir)
        #: (the real-time iteration) the RTI steps' fused step: HPIPM_RTI_OPTIONS, no trial point
        self.fused_rti = None
        if self.fused is not None and one_iteration:
            self.fused_rti = build_fused(self.nlp, HPIPM_RTI_OPTIONS, f"{prefix}rstep", trial=False,
                                         lib_name=library_name(f"{prefix}rstep_", problem),
                                         hpipm_dir=options.hpipm_dir)
        #: the fused step with the exact Hessian (``hessian`` "exact" or "auto"; not for the RTI)
        self.fused_exact = None
        if self.fused is not None and options.hessian != "gauss-newton" and not one_iteration:
            self.fused_exact = build_fused(self.nlp, HPIPM_OPTIONS, f"{prefix}xstep", trial=True,
                                           lib_name=library_name(f"{prefix}xstep_", problem), hessian="exact",
                                           optimise=False, hpipm_dir=options.hpipm_dir)
        #: the main compiled library (the fused step's, else the merit function's), for reports
        main = self.fused_rti if self.fused_rti is not None else self.fused
        self.compiled = main.library if main is not None else (self.nlp.compiled[0] if self.nlp.compiled else None)
        self.last_stats: dict = {}
        self._bounds_cache = None  # (the bounds' bytes, converted lower, converted upper)
        #: the step's hard time budget [s] (:meth:`SolverOptions.budget_s`), checked before each QP
        self.budget_s = options.budget_s(problem.config.ts_s)

    def shift_duals(self, lam_x, lam_g):
        return self.nlp.shift_duals(lam_x, lam_g)

    def _converted_bounds(self, bounds) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`StagewiseNlp.convert_bounds`, kept while the planner passes equal bounds."""
        lo, hi = np.asarray(bounds[0], dtype=float), np.asarray(bounds[1], dtype=float)
        key = lo.tobytes() + hi.tobytes()  # (byte equality: cheaper than an element-wise test)
        cached = self._bounds_cache
        if cached is None or cached[0] != key:
            cached = self._bounds_cache = (key, *self.nlp.convert_bounds((lo, hi)))
        return cached[1], cached[2]

    def solver_stats(self) -> dict:
        """The last solve's statistics: SQP iterations, QP iterations and status, and the wall
        times [s] of the compiled functions (``t_wall_sqp_linearise``, ``t_wall_sqp_merit``)
        and the QP solves (``t_wall_sqp_qp``) inside it; ``primal_infeasibility``: the largest
        constraint or bound violation (scaled units) of a solve cut short (time budget, iteration
        cap), NaN otherwise."""
        return self.last_stats

    def _kkt(self, grad_lag, lam_x, lam_g, g, w, lbx, ubx) -> tuple[float, float]:
        """IPOPT's scaled dual infeasibility and the primal infeasibility (the fused step computes
        both in C at its full step, :func:`.fused.kkt_measures`)."""
        n_mult = lam_g.size + lam_x.size
        s_d = max(100.0, (np.abs(lam_g).sum() + np.abs(lam_x).sum()) / max(n_mult, 1)) / 100.0
        primal = self.nlp.violation(g, w, lbx, ubx)[0]
        return float(np.abs(grad_lag + lam_x).max()) / s_d, primal

    def _curvature(self, d, lam_x, lam_g, out, w, lbx, ubx) -> float:
        """``d' H d`` of the QP just solved, from its optimality conditions (``H d = -q - A' lam_g
        - lam_x`` with ``A d`` and ``d`` at their bounds where the multipliers are nonzero)."""
        nlp, g = self.nlp, out["g"]
        ad = np.where(lam_g > 0, nlp.ubg - g, nlp.lbg - g)  # the active rows' A d
        ad = np.where(lam_g == 0, 0.0, ad)
        dx = np.where(lam_x > 0, ubx - w, lbx - w)
        dx = np.where(lam_x == 0, 0.0, dx)
        ad, dx = np.nan_to_num(ad, posinf=0.0, neginf=0.0), np.nan_to_num(dx, posinf=0.0, neginf=0.0)
        return float(-(out["grad"] @ d) - lam_g @ ad - lam_x @ dx)

    def _line_search(self, p, w, d, f0, g0, f1, viol1, grad, lam_qp_x, lam_qp_g, lbx, ubx, mu, watchdog=0):
        """The l1-merit backtracking line search of a step ``d`` whose full-step cost is ``f1`` and
        whose full-step (max, l1) violation is ``viol1``; returns (step length, penalty, merit time
        [s], the next iteration's watchdog count). ``watchdog > 0``: the full step is taken even
        without descent (and the count goes down by one); a descending full step resets the count
        to :data:`WATCHDOG_STEPS`, a backtracked step sets it to 0."""
        nlp = self.nlp
        mu = max(mu, 1.1 * max(np.abs(lam_qp_g).max(initial=0.0), np.abs(lam_qp_x).max(initial=0.0)))
        _, v0 = nlp.violation(g0, w, lbx, ubx)
        phi0, slope = f0 + mu * v0, float(grad @ d) - mu * v0
        noise = MERIT_NOISE * max(1.0, abs(phi0))  # rounding in f and g near the solution
        if f1 + mu * viol1[1] <= phi0 + ARMIJO * slope + noise:
            return 1.0, mu, 0.0, WATCHDOG_STEPS
        if watchdog > 0:
            return 1.0, mu, 0.0, watchdog - 1
        alpha, t_merit = 1.0, 0.0
        while alpha > ALPHA_MIN:
            alpha *= BACKTRACK
            t0 = time.perf_counter()
            fa, ga = nlp.merit(w + alpha * d, p)
            t_merit += time.perf_counter() - t0
            if float(fa) + mu * nlp.violation(np.asarray(ga).ravel(), w + alpha * d, lbx, ubx)[1] \
                    <= phi0 + ARMIJO * alpha * slope + noise:
                return alpha, mu, t_merit, 0
        return ALPHA_MIN, mu, t_merit, 0  # the smallest step anyway (no restoration phase)

    def _solve_fused(self, p, w, lam_x, lam_g, lbx, ubx, rti, t_start):
        """The SQP iterations through the fused step (one C call each, :mod:`.fused`)."""
        opt = self.options
        ready = set()  # the steps whose p, lbx, ubx are this solve's
        max_iter = 1 if rti else opt.max_iter
        t_call = t_merit = 0.0
        qp_iters, qp_status, qp_failures, status, success = 0, "", 0, "failed", False
        mu, it, cost = 0.0, 0, None
        watchdog = WATCHDOG_STEPS  # full steps without descent still allowed
        checked = False  # the KKT test of the current point was done (after an accepted full step)
        # the exact Hessian: from the start ("exact"), or once the iteration converges slowly ("auto")
        exact = self.fused_exact is not None and opt.hessian == "exact"
        exact_iters, prev_dual, blocked = 0, math.inf, False
        while True:
            fs = self.fused_exact if exact else (self.fused_rti if rti and self.fused_rti is not None else self.fused)
            inp = fs.inputs
            if fs not in ready:
                inp["p"][:], inp["lbx"][:], inp["ubx"][:] = p, lbx, ubx
                ready.add(fs)
            if it >= max_iter:
                status = "rti" if rti else "max iterations"
                break
            if time.perf_counter() - t_start > self.budget_s:  # the step's hard time budget
                status = f"{BUDGET_STATUS} {self.budget_s * 1e3:.0f} ms exceeded"
                break
            inp["w"][:], inp["lam_g"][:] = w, lam_g
            t0 = time.perf_counter()
            out = fs()
            t_call += time.perf_counter() - t0
            f0, g0 = float(out["f"][0]), out["g"]
            if not rti and it > 0 and not checked:  # after a damped step: the KKT test here
                dual_inf, primal_inf = self._kkt(out["grad_lag"], lam_x, lam_g, g0, w, lbx, ubx)
                if dual_inf <= opt.tol and primal_inf <= opt.tol:
                    success, status, cost = True, "converged", f0
                    break
            status_code, n_qp, qp_ok = fs.qp_summary()
            qp_iters += n_qp
            qp_status = str(status_code)
            d, lqx, lqg = out["d"].copy(), out["lam_x"].copy(), out["lam_g_qp"].copy()
            # (a NaN or inf anywhere; the step with a trial point sums them in C)
            finite = (math.isfinite(out["sum_qp"][0]) if "sum_qp" in out
                      else bool(np.isfinite(d.sum() + lqg.sum() + lqx.sum())))
            if exact and not (qp_ok and finite and self._curvature(d, lqx, lqg, out, w, lbx, ubx) > 0.0):
                # a nonconvex QP HPIPM did not solve, or a step along negative curvature (towards
                # a saddle point): Gauss-Newton (for the rest of this solve)
                exact, blocked, checked = False, True, True
                continue
            qp_failures += 0 if qp_ok else 1
            if not finite:
                status = f"QP failed (HPIPM status {qp_status})"
                break
            if rti:  # one full step
                w, lam_x, lam_g = w + d, lqx, lqg
                it, success = 1, qp_ok
                cost = float(out["f1"][0]) if "f1" in out else None  # (else after the timer)
                status = "rti" if success else f"QP failed (HPIPM status {qp_status})"
                break
            w1, f1 = w + d, float(out["f1"][0])
            dual1, primal1, l1_1 = out["kkt1"].tolist()  # (the full step's KKT measures, from C)
            viol1 = (primal1, l1_1)
            if dual1 <= opt.tol and primal1 <= opt.tol:  # the full step lands on a KKT point: taken
                w, lam_x, lam_g, cost = w1, lqx, lqg, f1
                it, exact_iters = it + 1, exact_iters + (1 if exact else 0)
                success, status = True, "converged"
                break
            alpha, mu, tm, watchdog = self._line_search(p, w, d, f0, g0, f1, viol1, out["grad"],
                                                        lqx, lqg, lbx, ubx, mu, 0 if exact else watchdog)
            t_merit += tm
            if exact and alpha < 1.0:  # the exact step not accepted in full: Gauss-Newton from here
                exact, blocked, checked = False, True, True
                continue
            it += 1
            exact_iters += 1 if exact else 0
            if alpha == 1.0:
                w, lam_x, lam_g, cost = w1, lqx, lqg, f1
                dual_inf, checked = dual1, True  # (not converged: tested above)
                # "auto": Gauss-Newton converging slowly (linearly, the constraints' curvature
                # missing from its Hessian) switches to the exact Hessian
                if opt.hessian == "auto" and self.fused_exact is not None and not (exact or blocked) \
                        and it >= AUTO_AFTER and dual_inf > AUTO_RATIO * prev_dual:
                    exact = True
                prev_dual = dual_inf
            else:
                w = w + alpha * d
                lam_x, lam_g = lam_x + alpha * (lqx - lam_x), lam_g + alpha * (lqg - lam_g)
                checked, cost = False, None
        stats = {"sqp_iterations": it, "qp_iterations": qp_iters, "qp_status": qp_status, "qp_failures": qp_failures,
                 "t_wall_sqp_fused": t_call, "t_wall_sqp_merit": t_merit, "fused": True,
                 "exact_hessian_iterations": exact_iters}
        return w, lam_x, lam_g, success, status, it, cost, stats

    def solve(self, p, guess_states, guess_inputs, bounds, duals=None) -> tuple[Plan, Raw]:
        nlp = self.nlp
        t_start = time.perf_counter()
        p = np.asarray(p, dtype=float)
        lbx, ubx = self._converted_bounds(bounds)
        w = np.minimum(np.maximum(nlp.pack(guess_states, guess_inputs), lbx), ubx)  # (np.clip, cheaper)
        if duals is None:
            lam_x, lam_g = np.zeros(nlp.n_w), np.zeros(nlp.lbg.size)
        else:
            lam_x, lam_g = np.asarray(duals[0], dtype=float), np.asarray(duals[1], dtype=float)
        rti = self.one_iteration and duals is not None
        if self.fused is not None:
            w, lam_x, lam_g, success, status, it, cost, stats = self._solve_fused(p, w, lam_x, lam_g, lbx, ubx, rti, t_start)
        else:
            w, lam_x, lam_g, success, status, it, cost, stats = self._solve_separate(p, w, lam_x, lam_g, lbx, ubx, rti,
                                                                                     t_start)
        x_init = p[: self.problem.nx]  # (the parameter vector starts with the initial state)
        states, inputs = nlp.unpack(w, x_init)
        primal_inf = math.nan  # (a converged solve passed the KKT test, whose primal half is this)
        if not rti and not success and (status in CUT_STATUSES or status.startswith(BUDGET_STATUS)):
            # a solve cut short: its last iterate is a plan only if it violates no hard constraint
            f_w, g_w = nlp.merit(w, p)
            cost = float(f_w) if cost is None else cost  # (the iterate's cost, computed here once)
            primal_inf = nlp.violation(np.asarray(g_w).ravel(), w, lbx, ubx)[0]
            if np.all(np.isfinite(w)) and primal_inf <= self.options.tol:
                success, status, cost = True, f"{FEASIBLE_ITERATE} ({status})", float(f_w)
        success = success and bool(np.isfinite(w.sum()))  # (a NaN or inf anywhere)
        elapsed = time.perf_counter() - t_start
        # the iterate's cost (after the timer when the step did not compute it)
        cost = float(self.nlp.merit(w, p)[0]) if cost is None else cost
        self.last_stats = {**stats, "t_wall_total": elapsed, "qp_solver": "hpipm", "back_end": self.name,
                           "primal_infeasibility": primal_inf}
        plan = Plan(success=success, status=f"sqp {status}" if not rti else ("rti" if success else f"rti {status}"),
                    iterations=it, solve_time_s=elapsed, cost=cost, states=states, inputs=inputs)
        raw = {"w": w, "lam_x": lam_x, "lam_g": lam_g, "w_problem": nlp.to_problem_layout(w, p)}
        return plan, raw

    def _solve_separate(self, p, w, lam_x, lam_g, lbx, ubx, rti, t_start):
        """The SQP iterations through the compiled linearisation and CasADi's QP call."""
        nlp, opt = self.nlp, self.options
        max_iter = 1 if rti else opt.max_iter
        t_lin = t_qp = t_merit = 0.0
        qp_iters, qp_status, status, qp_failures = 0, "", "failed", 0
        mu, watchdog = 0.0, WATCHDOG_STEPS
        t0 = time.perf_counter()
        out = self.nlp.linearise(w, p, lam_g)
        t_lin += time.perf_counter() - t0
        it, success = 0, False
        while True:
            hess, grad_dm, g_dm, j_g, f_dm, gl_dm = out
            g, grad, f = np.asarray(g_dm).ravel(), np.asarray(grad_dm).ravel(), float(f_dm)
            if not rti and it > 0:  # (at least one step: the shifted guess is not the optimum)
                dual_inf, primal_inf = self._kkt(np.asarray(gl_dm).ravel(), lam_x, lam_g, g, w, lbx, ubx)
                if dual_inf <= opt.tol and primal_inf <= opt.tol:
                    success, status = True, "converged"
                    break
            if it >= max_iter:
                status = "rti" if rti else "max iterations"
                success = rti and success
                break
            if time.perf_counter() - t_start > self.budget_s:  # the step's hard time budget
                status = f"{BUDGET_STATUS} {self.budget_s * 1e3:.0f} ms exceeded"
                break
            t0 = time.perf_counter()
            sol = self.qp(h=hess, g=grad_dm, a=j_g, lba=nlp.lbg - g, uba=nlp.ubg - g, lbx=lbx - w, ubx=ubx - w)
            t_qp += time.perf_counter() - t0
            st = self.qp.stats()
            qp_iters += int(st.get("iter_count", 0))
            qp_status = str(st.get("return_status", "?"))
            d = np.asarray(sol["x"]).ravel()
            lam_qp_x, lam_qp_g = np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_a"]).ravel()
            qp_failures += 0 if st.get("success", False) else 1
            if not (np.all(np.isfinite(d)) and np.all(np.isfinite(lam_qp_g)) and np.all(np.isfinite(lam_qp_x))):
                status = f"QP failed ({qp_status})"
                break
            # an unsolved QP (e.g. linearised constraints without a feasible point, far from the
            # optimum) still gives HPIPM's last iterate: the line search judges it
            if rti:  # one full step; HPIPM's "max iterations" status can hold an accurate solution
                w, lam_x, lam_g = w + d, lam_qp_x, lam_qp_g
                it, success = 1, bool(st.get("success", False)) or qp_status == "1"
                status = "rti" if success else f"QP failed ({qp_status})"
                out = None
                break
            # l1 merit line search, the full step first (its linearisation is the next iteration's)
            t0 = time.perf_counter()
            trial = self.nlp.linearise(w + d, p, lam_qp_g)
            t_lin += time.perf_counter() - t0
            viol1 = nlp.violation(np.asarray(trial[2]).ravel(), w + d, lbx, ubx)
            alpha, mu, tm, watchdog = self._line_search(p, w, d, f, g, float(trial[4]), viol1,
                                                        grad, lam_qp_x, lam_qp_g, lbx, ubx, mu, watchdog)
            t_merit += tm
            w = w + alpha * d
            lam_x, lam_g = lam_x + alpha * (lam_qp_x - lam_x), lam_g + alpha * (lam_qp_g - lam_g)
            if alpha == 1.0:
                out = trial
            else:
                t0 = time.perf_counter()
                out = self.nlp.linearise(w, p, lam_g)
                t_lin += time.perf_counter() - t0
            it += 1
        cost = float(out[4]) if out is not None else None
        stats = {"sqp_iterations": it, "qp_iterations": qp_iters, "qp_status": qp_status, "qp_failures": qp_failures,
                 "t_wall_sqp_linearise": t_lin, "t_wall_sqp_qp": t_qp, "t_wall_sqp_merit": t_merit, "fused": False}
        return w, lam_x, lam_g, success, status, it, cost, stats
