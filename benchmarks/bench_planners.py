#!/usr/bin/env python
"""Planner computation-time benchmark (spec experiments.md, Experiment 4; paper Table 1).

For each planner (particle, kinematic, new = double_track) and horizon (N = 13 and N = 25) this
runs the built-in ``paper`` scenario (SUV, full 20 s = 200 receding-horizon steps, each planner
propagating its own model, exactly the loop of :func:`ltplan.simulate.simulate`) through several
*variants* of the same optimal-control problem, all in one process:

``ltplan``
    ``Planner(..., codegen=True)``: the NLP and its derivatives compiled to C (cached in
    ``~/.cache/ltplan``), SX stage function, primal-dual warm start.
``ltplan-nocodegen``
    ``Planner(..., codegen=False)``: the same NLP as one inlined SX graph evaluated by CasADi's
    virtual machine, same warm start.
``paper-style``
    what the paper describes: the same model, cost and constraints written with CasADi's Opti
    stack (``opti.variable`` for X and U, MX expressions, one call of the MX stage function per
    stage, variable bounds as ``opti.bounded`` constraints), IPOPT through
    ``opti.solver('ipopt', {'expand': False})``, no code generation, warm-started every step
    with ``opti.set_initial`` from the shifted previous primal solution and multipliers.

The scenario follows the paper's two experiments: N = 25 with ``|a_y| <= 0.3 g`` (linear region)
and N = 13 without it (nonlinear region). Per variant it records every step's solve time (the
wall time of the solver call), IPOPT iterations, convergence, cost and first input, and IPOPT's
per-function timing statistics. It then

- prints a table per (planner, N): median / p95 / max solve time of the warm-started steps
  (steps 2..n), the first (cold) step separately, the mean, mean iterations, share of converged
  steps and the speed ratios against ``ltplan``;
- checks that each fast variant computes the *same solution* as ``paper-style``: at every step
  where both converged, the optimal cost (relative) and the first input (per input, relative to
  the input's scale) must agree within the stated tolerances;
- checks the issue's targets, and writes everything (machine, library versions, per-step
  numbers) as JSON.

Run (from the repository root; about 1 min, plus about 1 min the first time to compile the 6
solvers)::

    python benchmarks/bench_planners.py

``python benchmarks/bench_planners.py --help`` lists the options.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import os
import platform
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

try:  # run from a checkout without installing: use the src/ layout
    import ltplan  # noqa: F401
except ImportError:  # pragma: no cover - depends on the environment
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

import casadi as ca  # noqa: E402

from ltplan.models import planner_name  # noqa: E402
from ltplan.ocp import Plan, PlannerOCP  # noqa: E402
from ltplan.planner import Planner  # noqa: E402
from ltplan.scenario import Scenario, load_scenario  # noqa: E402
from ltplan.simulate import simulate  # noqa: E402
from ltplan.vehicle import G, load_vehicle  # noqa: E402

VARIANTS = ("ltplan", "ltplan-nocodegen", "paper-style")
#: Not run by default: the paper-style problem with every stage's MX graph inlined into one
#: expression (as if the expressions were written out in Opti) instead of one call per stage.
EXTRA_VARIANTS = ("paper-style-inline",)
PLANNERS = ("particle", "kinematic", "new")
BASELINE = "paper-style"
REFERENCE = "ltplan"
DEFAULT_OUT = Path(__file__).resolve().parent / "results" / "planners.json"

#: Same-solution tolerances (fast variant vs paper-style, per step where both converged):
#: ``|J_fast - J_paper| <= COST_RTOL * |J_paper| + COST_ATOL`` and, for every input i,
#: ``|u0_fast,i - u0_paper,i| / u_scale_i <= INPUT_TOL`` (u_scale: the OCP's input scales).
COST_RTOL = 1e-4
COST_ATOL = 1e-6
INPUT_TOL = 1e-4

#: The paper's Table 1 (mean solve time per step [s]; i7-6700 3.4 GHz, CasADi + IPOPT from
#: MATLAB, no code generation).
PAPER_TABLE1_S = {("particle", 13): 0.092, ("particle", 25): 0.11, ("kinematic", 13): 0.11,
                  ("kinematic", 25): 0.13, ("double_track", 13): 0.11, ("double_track", 25): 0.16}

#: The issue's targets for the ``ltplan`` variant: (model, N, quantity, op, limit).
TARGETS = (
    ("double_track", 25, "median_ms", "<=", 10.0),
    ("double_track", 25, "p95_ms", "<=", 25.0),
    ("double_track", 25, "converged_share", ">=", 1.0),
    ("double_track", 25, "speedup_vs_paper_style_median", ">=", 15.0),
    ("double_track", 25, "speedup_vs_paper_style_mean", ">=", 15.0),
    ("particle", 13, "median_ms", "<=", 5.0),
    ("particle", 25, "median_ms", "<=", 5.0),
    ("kinematic", 13, "median_ms", "<=", 5.0),
    ("kinematic", 25, "median_ms", "<=", 5.0),
)

DISPLAY = {"particle": "particle", "kinematic": "kinematic", "double_track": "new (double_track)"}


# ------------------------------------------------------------------------------------------------
# the paper-style baseline: the same NLP through the Opti stack
# ------------------------------------------------------------------------------------------------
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
        o = 0
        p_x0 = P[o:o + nx]; o += nx  # noqa: E702
        p_uprev = P[o:o + nu]; o += nu  # noqa: E702
        p_kappa = P[o:o + N + 1]; o += N + 1  # noqa: E702
        p_ref = P[o:o + 2]; o += 2  # noqa: E702
        p_obs = P[o:]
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
        self._y_rows = np.array([k * sw + mod.ix("y_e") for k in range(N + 1)])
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
        lbx, ubx = t._lbx_template.copy(), t._ubx_template.copy()
        iy = self.model.ix("y_e")
        lbx[self._y_rows] = y_bounds[0] / self.x_scale[iy]
        ubx[self._y_rows] = y_bounds[1] / self.x_scale[iy]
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


class RecordingOCP:
    """Wraps a planner's OCP and keeps, for the last solve, the plan and IPOPT's statistics."""

    def __init__(self, ocp):
        self._ocp = ocp
        self.last: dict | None = None

    def __getattr__(self, name):
        return getattr(self._ocp, name)

    def _stats(self) -> dict:
        if hasattr(self._ocp, "solver_stats"):
            return self._ocp.solver_stats()
        return dict(self._ocp.solver.stats())

    def solve(self, *args, **kwargs):
        self.last = None
        plan, raw = self._ocp.solve(*args, **kwargs)
        st = self._stats()
        timing = {k: float(v) for k, v in st.items()
                  if (k.startswith("t_wall_") or k.startswith("n_call_")) and isinstance(v, (int, float))}
        self.last = {"success": bool(plan.success), "status": plan.status, "iterations": int(plan.iterations),
                     "solve_time_s": float(plan.solve_time_s), "cost": float(plan.cost),
                     "first_input": np.asarray(plan.inputs[0], dtype=float).tolist(), "timing": timing}
        return plan, raw


def record_steps(planner: Planner, recorder: RecordingOCP) -> list[dict]:
    """Make ``planner`` append one record per :meth:`Planner.step` (also when it did not solve,
    or the solver raised), so that the records line up with the simulation's steps."""
    records: list[dict] = []
    step = planner.step

    def recorded_step(*args, **kwargs):
        recorder.last = None
        result = step(*args, **kwargs)
        rec = recorder.last or {"success": False, "status": "no solve", "iterations": 0, "solve_time_s": 0.0,
                                "cost": math.nan, "first_input": [math.nan] * planner.model.nu, "timing": {}}
        if result.solved is not None and not result.solved.success:  # the planner may reject a solve
            rec["success"] = False
        rec["fallback"] = int(result.fallback)
        records.append(rec)
        return result

    planner.step = recorded_step
    return records


# ------------------------------------------------------------------------------------------------
# runs
# ------------------------------------------------------------------------------------------------
def paper_scenario(model: str, horizon: int, duration_s: float, a_y_max_g: float | None | str = "paper") -> Scenario:
    """The built-in paper scenario for ``model`` at ``horizon``; ``a_y_max_g="paper"``: 0.3 g at
    N = 25 (experiment 2) and no limit otherwise (experiment 3)."""
    if a_y_max_g == "paper":
        a_y_max_g = 0.3 if horizon == 25 else None
    sc = load_scenario("paper").with_planner(model=model, horizon=horizon,
                                             a_y_max_mps2=None if a_y_max_g is None else a_y_max_g * G)
    return replace(sc, duration_s=duration_s)


def make_planner(variant: str, vehicle, config) -> Planner:
    if variant == "ltplan":
        planner = Planner(vehicle, config, warm_start=True, codegen=True)
    elif variant == "ltplan-nocodegen":
        planner = Planner(vehicle, config, warm_start=True, codegen=False)
    elif variant == "paper-style":
        planner = Planner(vehicle, config, warm_start=True, codegen=False)
        planner.ocp = PaperStyleOCP(planner.ocp)
    elif variant == "paper-style-inline":
        planner = Planner(vehicle, config, warm_start=True, codegen=False)
        planner.ocp = PaperStyleOCP(planner.ocp, inline=True)
    else:
        raise ValueError(f"unknown variant {variant!r}; choose from {', '.join(VARIANTS + EXTRA_VARIANTS)}")
    return planner


def _stats_ms(times_s: np.ndarray) -> dict:
    ms = np.asarray(times_s, dtype=float) * 1e3
    if ms.size == 0:
        return {"first": None, "mean": None, "median": None, "p95": None, "max": None, "mean_all": None}
    warm = ms[1:] if ms.size > 1 else ms
    return {"first": float(ms[0]), "mean": float(warm.mean()), "median": float(np.median(warm)),
            "p95": float(np.percentile(warm, 95)), "max": float(warm.max()), "mean_all": float(ms.mean())}


def _timing_breakdown(records: list[dict]) -> dict:
    """IPOPT's per-function wall times summed over the warm-started steps, per step [ms]."""
    recs = records[1:] if len(records) > 1 else records
    keys = sorted({k for r in recs for k in r["timing"] if k.startswith("t_wall_")})
    n = max(len(recs), 1)
    per_step = {k[len("t_wall_"):]: 1e3 * sum(r["timing"].get(k, 0.0) for r in recs) / n for k in keys}
    solve = 1e3 * sum(r["solve_time_s"] for r in recs) / n
    out = {"solve_ms_per_step": solve, "functions_ms_per_step": {k: v for k, v in per_step.items() if k != "total"}}
    if "total" in per_step:
        out["ipopt_total_ms_per_step"] = per_step["total"]
    fn_sum = sum(v for k, v in per_step.items() if k.startswith("nlp_"))
    out["nlp_functions_ms_per_step"] = fn_sum
    out["rest_ms_per_step"] = solve - fn_sum  # IPOPT's own linear algebra + interface overhead
    # least-squares fit  time = fixed + per_iteration * iterations  over the steps
    it = np.array([r["iterations"] for r in recs], dtype=float)
    if len(set(it.tolist())) > 1:
        A = np.column_stack([np.ones_like(it), it])
        total = np.array([r["solve_time_s"] for r in recs]) * 1e3
        fns = np.array([sum(v for k, v in r["timing"].items() if k.startswith("t_wall_nlp_")) for r in recs]) * 1e3
        fit = {}
        for name, y in (("total", total), ("nlp_functions", fns), ("rest", total - fns)):
            c = np.linalg.lstsq(A, y, rcond=None)[0]
            fit[name] = {"fixed_ms": float(c[0]), "per_iteration_ms": float(c[1])}
        out["fit_vs_iterations"] = fit
    return out


def run_variant(variant: str, scenario: Scenario, vehicle, progress: bool = False) -> dict:
    """Build ``variant``'s planner, run the scenario through it and return its numbers."""
    t0 = time.perf_counter()
    planner = make_planner(variant, vehicle, scenario.planner)
    build_s = time.perf_counter() - t0
    compiled = getattr(planner.ocp, "compiled", None)
    recorder = RecordingOCP(planner.ocp)
    planner.ocp = recorder
    recs = record_steps(planner, recorder)

    def show(k, n, row):
        if progress and (k % 20 == 0 or k == n):
            print(f"\r    {variant:<17} step {k:>3}/{n}", end="", file=sys.stderr, flush=True)

    log = simulate(scenario, vehicle, planner=planner, progress=show)
    if progress:
        print("\r" + " " * 60 + "\r", end="", file=sys.stderr, flush=True)
    st = np.array([r["solve_time_s"] for r in recs])
    conv = np.array([bool(r["success"]) for r in recs])
    iters = np.array([r["iterations"] for r in recs], dtype=float)
    out = {
        "variant": variant, "build_time_s": build_s, "u_scale": np.asarray(recorder.u_scale).tolist(),
        "graph": getattr(recorder._ocp, "graph", None),
        "compiled": None if compiled is None else {
            "path": str(compiled.path), "cached": bool(compiled.cached),
            "compile_time_s": float(compiled.compile_time_s), "source_kb": int(compiled.source_kb)},
        "steps": len(recs), "wall_time_s": log.wall_time_s, "interrupted": log.interrupted,
        "solve_time_ms": _stats_ms(st),
        "iterations_mean": float(iters.mean()) if len(iters) else None,
        "iterations_max": int(iters.max()) if len(iters) else None,
        "converged_share": float(conv.mean()) if len(conv) else None,
        "fallback_steps": int(sum(1 for r in recs if r["fallback"])),
        "collided": bool(log.collided) if log.n_steps else None,
        "outcome": getattr(log, "outcome", None),
        "timing": _timing_breakdown(recs) if recs else None,
        "statuses": sorted({r["status"] for r in recs}),
        "per_step": {
            "solve_time_s": st.tolist(), "iterations": iters.astype(int).tolist(), "converged": conv.astype(int).tolist(),
            "cost": [None if not math.isfinite(r["cost"]) else r["cost"] for r in recs],
            "first_input": [r["first_input"] for r in recs],
            "y_e": log.column("y_e").tolist() if log.n_steps else [],
            "status": [r["status"] for r in recs],
        },
    }
    if recs:
        out["timing_per_step"] = [r["timing"] for r in recs]
    return out


def same_solution(fast: dict, base: dict, u_scale: np.ndarray) -> dict:
    """Per-step comparison of ``fast`` against ``base`` (see COST_RTOL, COST_ATOL, INPUT_TOL)."""
    n = min(fast["steps"], base["steps"])
    pf, pb = fast["per_step"], base["per_step"]
    both = [k for k in range(n) if pf["converged"][k] and pb["converged"][k]]
    conv_mismatch = [k for k in range(n) if pf["converged"][k] != pb["converged"][k]]
    cost_rel, cost_excess, u_dev = [], [], []
    for k in both:
        cf, cb = pf["cost"][k], pb["cost"][k]
        cost_rel.append(abs(cf - cb) / max(abs(cb), 1e-300))
        cost_excess.append(abs(cf - cb) / (COST_RTOL * abs(cb) + COST_ATOL))
        u_dev.append(np.abs(np.subtract(pf["first_input"][k], pb["first_input"][k])) / u_scale)
    u_dev = np.array(u_dev).reshape(-1, len(u_scale))
    bad = [k for k, e, d in zip(both, cost_excess, u_dev) if e > 1.0 or np.any(d > INPUT_TOL)]
    y_dev = np.abs(np.subtract(pf["y_e"][:n], pb["y_e"][:n]))
    passed = bool(n > 0 and n == fast["steps"] == base["steps"] and not bad and not conv_mismatch and both)
    return {
        "against": base["variant"], "steps_compared": len(both), "steps": n,
        "converged_mismatch_steps": conv_mismatch,
        "max_cost_rel_diff": float(max(cost_rel)) if cost_rel else None,
        "max_cost_tol_ratio": float(max(cost_excess)) if cost_excess else None,
        "max_first_input_dev_over_scale": u_dev.max(axis=0).tolist() if len(u_dev) else None,
        "max_closed_loop_y_e_diff_m": float(y_dev.max()) if len(y_dev) else None,
        "failing_steps": bad[:20], "n_failing_steps": len(bad),
        "tolerances": {"cost_rtol": COST_RTOL, "cost_atol": COST_ATOL, "first_input_over_scale": INPUT_TOL},
        "passed": passed,
    }


def evaluate_targets(runs: list[dict]) -> list[dict]:
    out = []
    for model, N, qty, op, limit in TARGETS:
        run = next((r for r in runs if r["model"] == model and r["horizon"] == N), None)
        value = None
        if run and REFERENCE in run["variants"]:
            v = run["variants"][REFERENCE]
            if qty == "median_ms":
                value = v["solve_time_ms"]["median"]
            elif qty == "p95_ms":
                value = v["solve_time_ms"]["p95"]
            elif qty == "converged_share":
                value = v["converged_share"]
            elif qty.startswith("speedup_vs_paper_style"):
                value = run["ratios"].get(f"{BASELINE}/{REFERENCE}", {}).get(qty.rsplit("_", 1)[1])
        met = None if value is None else (value <= limit if op == "<=" else value >= limit)
        out.append({"planner": model, "horizon": N, "quantity": qty, "op": op, "limit": limit,
                    "value": value, "met": met})
    return out


def run_benchmark(planners=PLANNERS, horizons=(13, 25), variants=VARIANTS, duration_s: float = 20.0,
                  a_y_max_g="paper", progress: bool = False, echo=print) -> dict:
    """Run every (planner, N) through every variant; returns the result document (see JSON)."""
    vehicle = load_vehicle("suv")
    result = {"benchmark": "ltplan planners (Experiment 4)",
              "date": _dt.datetime.now().astimezone().isoformat(timespec="seconds"),
              "command": " ".join([Path(sys.argv[0]).name] + sys.argv[1:]) if sys.argv else "",
              "machine": machine_description(), "versions": library_versions(),
              "settings": {"scenario": "paper", "vehicle": vehicle.name, "duration_s": duration_s,
                           "a_y_max_g": a_y_max_g, "planners": list(planners), "horizons": list(horizons),
                           "variants": list(variants),
                           "statistics": "median/p95/max/mean over steps 2..n (warm-started); "
                                         "'first' is step 1 (cold); 'mean_all' includes it",
                           "solve_time": "wall time of the solver call (ltplan: nlpsol call; "
                                         "paper-style: opti.solve_limited())"},
              "same_solution_tolerances": {"cost_rtol": COST_RTOL, "cost_atol": COST_ATOL,
                                           "first_input_over_scale": INPUT_TOL},
              "paper_table1_mean_s": {f"{m}_N{n}": v for (m, n), v in PAPER_TABLE1_S.items()},
              "runs": []}
    for name in planners:
        model = planner_name(name)
        for N in horizons:
            sc = paper_scenario(model, N, duration_s, a_y_max_g)
            sc.check_start(vehicle.length_m, vehicle.width_m, sc.planner.y_buffer_m)
            run = {"planner": name, "model": model, "horizon": N, "a_y_max_mps2": sc.planner.a_y_max_mps2,
                   "steps": int(round(sc.duration_s / sc.planner.ts_s)), "variants": {}, "ratios": {},
                   "same_solution": {}}
            echo(f"  {DISPLAY[model]}, N = {N}" + (f", |a_y| <= {sc.planner.a_y_max_mps2 / G:.2g} g"
                                                   if sc.planner.a_y_max_mps2 else ""), flush=True)
            for variant in variants:
                res = run_variant(variant, sc, vehicle, progress)
                run["variants"][variant] = res
                t = res["solve_time_ms"]
                echo(f"    {variant:<17} median {t['median']:8.2f} ms  ({res['wall_time_s']:.1f} s run, "
                     f"build {res['build_time_s']:.1f} s)", flush=True)
            u_scale = np.array(next(iter(run["variants"].values()))["u_scale"]) if run["variants"] else None
            ref = run["variants"].get(REFERENCE)
            for variant, res in run["variants"].items():
                if ref is not None and variant != REFERENCE:
                    a, b = res["solve_time_ms"], ref["solve_time_ms"]
                    run["ratios"][f"{variant}/{REFERENCE}"] = {
                        "median": a["median"] / b["median"], "mean": a["mean"] / b["mean"],
                        "mean_all": a["mean_all"] / b["mean_all"]}
            base = run["variants"].get(BASELINE)
            if base is not None:
                for variant, res in run["variants"].items():
                    if variant != BASELINE:
                        run["same_solution"][variant] = same_solution(res, base, u_scale)
            result["runs"].append(run)
    result["targets"] = evaluate_targets(result["runs"])
    evaluated = [t["met"] for t in result["targets"] if t["met"] is not None]
    result["all_targets_met"] = bool(evaluated) and all(evaluated)
    checks = [s["passed"] for r in result["runs"] for s in r["same_solution"].values()]
    result["same_solution_passed"] = bool(checks) and all(checks)
    result["machine"]["load_average_end"] = _loadavg()
    return result


# ------------------------------------------------------------------------------------------------
# machine and versions
# ------------------------------------------------------------------------------------------------
def _loadavg():
    try:
        return list(os.getloadavg())
    except OSError:  # pragma: no cover
        return None


def machine_description() -> dict:
    cpu, mhz, mem_kb = None, None, None
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name") and cpu is None:
                cpu = line.split(":", 1)[1].strip()
            elif line.startswith("cpu MHz") and mhz is None:
                mhz = float(line.split(":", 1)[1])
    except OSError:
        pass
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal"):
                mem_kb = int(line.split()[1])
    except OSError:
        pass
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover
        usable = os.cpu_count()
    return {"platform": platform.platform(), "machine": platform.machine(), "cpu_model": cpu or platform.processor(),
            "cpu_mhz": mhz, "logical_cores": os.cpu_count(), "usable_cores": usable,
            "memory_gb": None if mem_kb is None else round(mem_kb / 2**20, 1), "hostname": platform.node(),
            "load_average_start": _loadavg()}


def library_versions() -> dict:
    from ltplan import codegen

    cc = os.environ.get("CC", "gcc")
    try:
        cc_version = subprocess.run([cc, "--version"], capture_output=True, text=True).stdout.splitlines()[0]
    except (OSError, IndexError):
        cc_version = None
    try:
        from importlib.metadata import version

        ltplan_version = version("ltplan")
    except Exception:  # not installed (run from the checkout)
        ltplan_version = getattr(sys.modules.get("ltplan"), "__version__", None)
    return {"python": platform.python_version(), "casadi": ca.__version__, "numpy": np.__version__,
            "ltplan": ltplan_version, "ltplan_git": _git_state(), "compiler": cc_version,
            "cflags": " ".join(codegen.CFLAGS)}


def _git_state() -> dict | None:
    """The checkout's commit and the files under src/ that differ from it (the code measured)."""
    root = Path(__file__).resolve().parents[1]
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=10)
        status = subprocess.run(["git", "status", "--porcelain", "--", "src"], cwd=root, capture_output=True,
                                text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    if commit.returncode != 0:
        return None
    return {"commit": commit.stdout.strip(), "src_changes": [line.strip() for line in status.stdout.splitlines()]}


# ------------------------------------------------------------------------------------------------
# report
# ------------------------------------------------------------------------------------------------
def _f(v, fmt="{:.2f}"):
    return "-" if v is None else fmt.format(v)


def format_report(result: dict) -> str:
    m, v = result["machine"], result["versions"]
    lines = [f"ltplan planner benchmark, {result['date']}",
             f"machine: {m['cpu_model']}, {m['usable_cores']} usable cores ({m['logical_cores']} logical), "
             f"{m['platform']}; load avg at start {_f((m.get('load_average_start') or [None])[0])}",
             f"python {v['python']}, casadi {v['casadi']}, numpy {v['numpy']}, {v['compiler']} {v['cflags']}",
             f"scenario 'paper', SUV, {result['settings']['duration_s']:g} s; solve times in ms; median/p95/max/mean "
             "over steps 2..n, 'first' = step 1 (cold start)", ""]
    hdr = (f"{'variant':<18}{'median':>8}{'p95':>8}{'max':>8}{'first':>8}{'mean':>8}{'iters':>7}{'conv%':>7}"
           f"{'x ltplan(med)':>14}{'x ltplan(mean)':>15}")
    for run in result["runs"]:
        title = f"{DISPLAY[run['model']]}, N = {run['horizon']}"
        if run["a_y_max_mps2"]:
            title += f", |a_y| <= {run['a_y_max_mps2'] / G:.2g} g"
        paper = PAPER_TABLE1_S.get((run["model"], run["horizon"]))
        if paper:
            title += f"   (paper Table 1 mean: {paper * 1e3:.0f} ms on an i7-6700)"
        lines += [title, hdr, "-" * len(hdr)]
        for name, res in run["variants"].items():
            t = res["solve_time_ms"]
            ratio = run["ratios"].get(f"{name}/{REFERENCE}")
            if name == REFERENCE:
                ratio = {"median": 1.0, "mean": 1.0}
            conv = res["converged_share"]
            lines.append(f"{name:<18}{_f(t['median']):>8}{_f(t['p95']):>8}{_f(t['max']):>8}{_f(t['first']):>8}"
                         f"{_f(t['mean']):>8}{_f(res['iterations_mean'], '{:.1f}'):>7}"
                         f"{_f(None if conv is None else 100 * conv, '{:.1f}'):>7}"
                         f"{_f(ratio and ratio['median'], '{:.1f}x'):>14}{_f(ratio and ratio['mean'], '{:.1f}x'):>15}")
        for name, res in run["variants"].items():
            c = res.get("compiled")
            if c:
                state = "cached" if c["cached"] else f"compiled in {c['compile_time_s']:.1f} s"
                lines.append(f"  {name}: C solver {Path(c['path']).name} ({c['source_kb']} kB source), {state}; "
                             f"build {res['build_time_s']:.1f} s")
        for name, res in run["variants"].items():
            tb = res.get("timing")
            if tb:
                fns = ", ".join(f"{k} {val:.2f}" for k, val in sorted(tb["functions_ms_per_step"].items(),
                                                                         key=lambda kv: -kv[1]) if val >= 0.005)
                lines.append(f"  {name}: per step {tb['solve_ms_per_step']:.2f} ms = NLP functions "
                             f"{tb['nlp_functions_ms_per_step']:.2f} + IPOPT/overhead {tb['rest_ms_per_step']:.2f} "
                             f"[{fns}]")
                fit = tb.get("fit_vs_iterations")
                if fit:
                    lines.append("  " + " " * len(name) + "  fit over steps: " + "; ".join(
                        f"{k.replace('nlp_functions', 'functions').replace('rest', 'IPOPT/overhead')} "
                        f"{v['fixed_ms']:.2f} + {v['per_iteration_ms']:.2f}/iter" for k, v in fit.items()))
        for name, s in run["same_solution"].items():
            du = s["max_first_input_dev_over_scale"]
            lines.append(f"  same solution {name} vs {s['against']}: {'PASS' if s['passed'] else 'FAIL'} "
                         f"({s['steps_compared']}/{s['steps']} steps; max cost rel diff {_f(s['max_cost_rel_diff'], '{:.1e}')}, "
                         f"max |du0|/scale {_f(None if du is None else max(du), '{:.1e}')}, "
                         f"max closed-loop |dy_e| {_f(s['max_closed_loop_y_e_diff_m'], '{:.1e}')} m"
                         + (f"; converged differs at steps {s['converged_mismatch_steps'][:10]}"
                            if s["converged_mismatch_steps"] else "") + ")")
        lines.append("")
    tol = result["same_solution_tolerances"]
    lines.append(f"same-solution tolerances: |dJ| <= {tol['cost_rtol']:g} |J| + {tol['cost_atol']:g}, "
                 f"|du0_i| <= {tol['first_input_over_scale']:g} u_scale_i, at every step where both converged; "
                 f"overall: {'PASS' if result['same_solution_passed'] else 'FAIL'}")
    lines.append("targets (variant 'ltplan'):")
    for t in result["targets"]:
        state = "not run" if t["met"] is None else ("met" if t["met"] else "MISSED")
        lines.append(f"  {DISPLAY[t['planner']]:<19} N = {t['horizon']:<3} {t['quantity']:<32} {t['op']} "
                     f"{t['limit']:<6g} value {_f(t['value'], '{:.3g}'):<8} {state}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description="Per-step solve time of ltplan's planners against a paper-style CasADi Opti baseline "
                    "(spec Experiment 4), with a same-solution check; prints a table and writes JSON.")
    ap.add_argument("--planners", nargs="+", default=list(PLANNERS), choices=("particle", "kinematic", "new", "double_track"),
                    help="planners to run (default: all three)")
    ap.add_argument("--horizons", nargs="+", type=int, default=[13, 25], help="horizons N (default: 13 25)")
    ap.add_argument("--duration", type=float, default=20.0, help="simulated time per run [s] (default 20: 200 steps)")
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=VARIANTS + EXTRA_VARIANTS,
                    help="solver variants (default: ltplan ltplan-nocodegen paper-style; the same-solution "
                         "check needs paper-style; paper-style-inline: paper-style with the stages' MX graphs "
                         "inlined instead of called)")
    ap.add_argument("--a-y-max-g", default="paper",
                    help="lateral-acceleration limit [g]: 'paper' (0.3 g at N = 25, none otherwise; default), "
                         "'none', or a number")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"JSON output (default {DEFAULT_OUT})")
    ap.add_argument("--quiet", action="store_true", help="no progress output")
    args = ap.parse_args(argv)
    a_y = args.a_y_max_g
    if a_y != "paper":
        a_y = None if a_y.lower() == "none" else float(a_y)
    # paper-style first, so that a missing compiler fails late rather than after the slow part
    variants = [v for v in EXTRA_VARIANTS + VARIANTS[::-1] if v in args.variants]
    echo = (lambda *a, **k: None) if args.quiet else (lambda *a, **k: print(*a, file=sys.stderr, **k))
    result = run_benchmark(args.planners, tuple(args.horizons), variants, args.duration, a_y,
                           progress=not args.quiet and sys.stderr.isatty(), echo=echo)
    report = format_report(result)
    print(report)
    result["report"] = report
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n", encoding="utf-8")
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
