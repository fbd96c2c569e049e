#!/usr/bin/env python
"""Planner computation-time benchmark (experiment 4, docs/model.md §5.4; paper Table 1).

For each planner (particle, kinematic, new = double_track) and horizon (N = 13 and N = 25) this
runs the built-in ``paper`` scenario (SUV, full 20 s = 200 receding-horizon steps, each planner
propagating its own model, exactly the loop of :func:`ltplan.simulation.simulate`) through several
*variants* of the same optimal-control problem, all in one process:

``ltplan``
    ``SolverOptions(codegen=True)`` (back end ``ipopt``): the NLP and its derivatives compiled to C (cached in
    ``~/.cache/ltplan``), SX stage function, primal-dual warm start.
``ltplan-fatrop``
    ``SolverOptions(solver="fatrop", codegen=True)`` (:mod:`ltplan.solvers.fatrop`): the same NLP in
    stage-wise form (the previous input lifted into the state), compiled to C, solved by
    FATROP's Riccati-based interior point; primal warm start (FATROP takes no multipliers).
``ltplan-nocodegen``
    ``SolverOptions(codegen=False)``: the same NLP as one inlined SX graph evaluated by CasADi's
    virtual machine, same warm start.
``ltplan-sqp``
    ``SolverOptions(solver="sqp", codegen=True)`` (:mod:`ltplan.solvers.sqp`): SQP to convergence on
    the stage-wise NLP (Gauss-Newton Hessian, exact once it converges slowly), HPIPM QPs with the
    stage structure, full steps with an l1-merit watchdog, IPOPT's KKT test; same-solution checked
    against ``ltplan`` and ``paper-style``. Its HPIPM/BLASFEO: ``--hpipm-dir``.
``ltplan-sqp-wheel`` (not in the default list)
    ``ltplan-sqp`` linked against the CasADi wheel's HPIPM and generic BLASFEO whatever
    ``--hpipm-dir`` says: what the BLASFEO built for the CPU buys, in the same run.
``ltplan-rti``
    ``SolverOptions(solver="rti", qp_solver="hpipm", codegen=True)``: one step of that SQP per
    planner step (the first solved to convergence by it); quality loss as below.
``acados-sqp``, ``acados-rti``
    acados 0.2.2 (``benchmarks/install_acados.sh``; skipped with a message without it) on the OCP
    built from ltplan's stage function (:mod:`acados_peer`), SQP resp. SQP_RTI, Gauss-Newton,
    HPIPM, Cython wrapper; the problems are checked to agree at the start of every run, and
    acados' SQP gets the same-solution check. Run in a child process (acados' libhpipm and
    CasADi's share a soname).
``ltplan-rti-osqp``
    ``SolverOptions(solver="rti", qp_solver="osqp", codegen=True)`` (:mod:`ltplan.solvers.rti`): real-time iteration, one
    Gauss-Newton SQP step per planner step (the linearisation compiled to C, one convex QP solved
    by OSQP), warm-started from the shifted previous iterate; a step without multipliers (the
    first, or the one after a QP failure) is solved by the compiled IPOPT solver to convergence.
    Its solve time is the linearisation plus the QP. It does not compute the same solution, so
    instead of the same-solution check it gets a quality-loss measurement (below).
``paper-style``
    back end ``opti`` (:mod:`ltplan.solvers.opti`), what the paper describes: the same model, cost
    and constraints written with CasADi's Opti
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
- measures what the real-time iteration loses against full convergence. In the RTI's closed
  loop, every RTI step also solves the *same* NLP (same parameters, same guess, same shifted
  multipliers) to convergence with the IPOPT back end the RTI uses for cold steps: a
  "shadow" solve whose result is recorded and never applied. By default the shadow solves run
  in a repeat of the timed RTI closed loop (deterministic, checked to be bit-identical): in the
  timed run their cache traffic slowed the RTI's median by 4-9 %. Per step it records the
  relative excess of the RTI iterate's cost over the converged optimum (both evaluated with the
  IPOPT NLP's objective ``nlp['f']``), the RTI iterate's constraint violation (``g`` against
  ``lbg/ubg`` by kind: dynamics defects, other inequalities, collision ellipses, and the
  variable bounds; all in the NLP's scaled units) and the first-input difference over the input
  scales; and it compares the RTI closed loop with the IPOPT closed loop (``ltplan``): ``y_e``
  over ``s``, the smallest ellipse value and rectangle clearance to the obstacles, collisions;
- checks the issue's targets, and writes everything (machine, library versions, per-step
  numbers) as JSON.

Run (from the repository root; about 2.5 min with the solvers cached, most of it the paper-style
baseline; the first time a few minutes more to compile the 6 IPOPT solvers, the 6 FATROP
solvers and the 6 RTI linearisations)::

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

from ltplan.config import SolverOptions  # noqa: E402
from ltplan.models import planner_name  # noqa: E402
from ltplan.solvers.opti import OptiBackend  # noqa: E402
from ltplan.solvers import make_backend  # noqa: E402
from ltplan.solvers.rti import RtiBackend  # noqa: E402
from ltplan.solvers.sqp import FEASIBLE_ITERATE  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from acados_peer import DEFAULT_DIR as ACADOS_DIR  # noqa: E402
from acados_peer import AcadosPeer, AcadosUnavailable, load_acados, run_variant_in_child  # noqa: E402
from ltplan.experiments.design import PAPER_TABLE1  # noqa: E402
from ltplan.planner import Planner  # noqa: E402
from ltplan.scenario import Scenario, load_scenario  # noqa: E402
from ltplan.simulation import simulate  # noqa: E402
from ltplan.vehicle import G, load_vehicle  # noqa: E402

VARIANTS = ("ltplan", "ltplan-fatrop", "ltplan-sqp", "ltplan-rti", "ltplan-rti-osqp", "acados-sqp", "acados-rti",
            "ltplan-nocodegen", "paper-style")
#: Variants that do not solve the NLP to convergence: no same-solution check, a quality-loss
#: measurement instead (:func:`rti_quality`).
APPROXIMATE_VARIANTS = ("ltplan-rti", "ltplan-rti-osqp", "acados-rti")
#: The acados peer's variants (benchmarks/acados_peer.py): acados' SQP and SQP_RTI.
ACADOS_VARIANTS = {"acados-sqp": "SQP", "acados-rti": "SQP_RTI"}
#: Converged variants checked step by step against IPOPT (``ltplan``) besides paper-style.
IPOPT_CHECKED = ("ltplan-sqp", "acados-sqp", "ltplan-fatrop", "ltplan-nocodegen")
#: The closed loop an approximate variant is compared with: the first of these that was run and
#: converged at every step (else the first that was run).
CONVERGED_REFERENCES = ("ltplan", "ltplan-sqp", "ltplan-nocodegen", "paper-style")
#: Not run by default: the paper-style problem with every stage's MX graph inlined into one
#: expression (as if the expressions were written out in Opti) instead of one call per stage.
EXTRA_VARIANTS = ("paper-style-inline", "ltplan-sqp-wheel")
PLANNERS = ("particle", "kinematic", "new")
BASELINE = "paper-style"
#: Wall-time budget [s] of a paper-style closed loop (``--baseline-budget-s``): the run stops
#: between steps after it, and its statistics are over the steps it made. The new planner at
#: N = 25 takes about 0.6 s per step paper-style (about 4 min for 200 steps).
BASELINE_BUDGET_S = 60.0
BASELINE_VARIANTS = ("paper-style", "paper-style-inline")
REFERENCE = "ltplan"
DEFAULT_OUT = Path(__file__).resolve().parent / "results" / "planners.json"

#: Status prefix of an SQP solve cut short whose feasible iterate the planner used as its plan.
SQP_FEASIBLE_ITERATE = f"sqp {FEASIBLE_ITERATE}"
#: Same-solution tolerances (fast variant vs paper-style, per step where both converged):
#: ``|J_fast - J_paper| <= COST_RTOL * |J_paper| + COST_ATOL`` and, for every input i,
#: ``|u0_fast,i - u0_paper,i| / u_scale_i <= INPUT_TOL`` (u_scale: the OCP's input scales).
COST_RTOL = 1e-4
COST_ATOL = 1e-6
INPUT_TOL = 1e-4

#: Floor of the cost in the RTI's relative cost excess ``(J_rti - J_opt) / max(|J_opt|, COST_FLOOR)``:
#: the cost of a 5 cm lateral offset at one node (4 * 0.05^2). On a straight lane-keeping stretch
#: the optimum costs ~1e-5, and there the difference is the QP's tolerance (1e-4), not a loss.
COST_FLOOR = 0.01

#: The paper's Table 1 (mean solve time per step [s]; i7-6700 3.4 GHz, CasADi + IPOPT from
#: MATLAB, no code generation).
PAPER_TABLE1_S = PAPER_TABLE1

#: The issue's targets: (model, N, variant, quantity, op, limit).
TARGETS = (
    ("double_track", 25, "ltplan", "median_ms", "<=", 10.0),
    ("double_track", 25, "ltplan", "p95_ms", "<=", 25.0),
    ("double_track", 25, "ltplan", "converged_share", ">=", 1.0),
    ("double_track", 25, "ltplan", "speedup_vs_paper_style_median", ">=", 15.0),
    ("double_track", 25, "ltplan", "speedup_vs_paper_style_mean", ">=", 15.0),
    ("particle", 13, "ltplan", "median_ms", "<=", 5.0),
    ("particle", 25, "ltplan", "median_ms", "<=", 5.0),
    ("kinematic", 13, "ltplan", "median_ms", "<=", 5.0),
    ("kinematic", 25, "ltplan", "median_ms", "<=", 5.0),
    ("double_track", 25, "ltplan-rti", "median_ms", "<=", 2.0),
    ("double_track", 25, "ltplan-rti", "p95_ms", "<=", 2.0),
    ("double_track", 25, "ltplan-rti", "max_ms", "<=", 5.0),
    ("double_track", 25, "ltplan-rti", "qp_failures", "<=", 0),
    ("double_track", 25, "ltplan-sqp", "converged_share", ">=", 1.0),
    ("double_track", 25, "ltplan-sqp", "same_solution_vs_ipopt", ">=", 1),
)
#: The issue's targets against the acados peer in the same run: (model, N, ltplan variant,
#: acados variant, quantity); met when ltplan's value is at most acados'.
PEER_TARGETS = (
    ("double_track", 25, "ltplan-sqp", "acados-sqp", "median_ms"),
    ("double_track", 25, "ltplan-sqp", "acados-sqp", "p95_ms"),
    ("double_track", 25, "ltplan-rti", "acados-rti", "median_ms"),
)

DISPLAY = {"particle": "particle", "kinematic": "kinematic", "double_track": "new (double_track)"}


# ------------------------------------------------------------------------------------------------
# recording solves (the paper-style baseline itself is the "opti" back end, ltplan.solvers.opti)
# ------------------------------------------------------------------------------------------------
class RecordingOCP:
    """Wraps a planner's solver back end and keeps, for the last solve, the plan and the
    solver's statistics."""

    def __init__(self, ocp):
        self._ocp = ocp
        self.last: dict | None = None
        self.u_scale = ocp.problem.u_scale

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
                     "first_input": np.asarray(plan.inputs[0], dtype=float).tolist(), "timing": timing,
                     "quality": getattr(self._ocp, "last_quality", None)}
        return plan, raw


class RtiProbe:
    """Wraps a :class:`ltplan.solvers.rti.RtiBackend` for the benchmark; a back end itself.

    - ``solver_stats()`` for :class:`RecordingOCP`: for an RTI step the time of the
      linearisation inside the RTI's solve (``t_wall_rti_linearise``; the rest of the solve
      time is the QP and its data handling), for a cold step IPOPT's statistics;
    - with ``shadow=True``, after every RTI step (not timed as part of it), the *shadow* solve:
      the same NLP (same ``p``, guess, bounds and multipliers) solved to convergence by the
      RTI's own IPOPT back end (``rti.cold``), and the comparison of the RTI iterate with it
      (``last_quality``, see :meth:`_compare`). The shadow's result is never applied.
    """

    def __init__(self, rti, shadow: bool = True):
        self._ocp = rti
        t = rti.problem
        #: HPIPM on the stage-wise QP (rti.sqp makes the steps and reports its own timing)
        self.structured = getattr(rti, "sqp", None) is not None
        # the shadow solver: the RTI's own IPOPT back end, or (stage-wise RTI) the registry's
        self.template = make_backend(t, replace(rti.options, solver="ipopt", qp_solver="osqp")) \
            if self.structured else rti.cold
        self.shadow = shadow
        self.last_stats: dict = {}
        self.last_quality: dict | None = None
        self._lin_times: list[float] = []
        self._qp_times: list[float] = []
        if not self.structured:
            linearise, qp = rti.linearise, rti.qp

            def timed_linearise(*args):  # the first call of a solve is the one inside its timer
                t0 = time.perf_counter()
                out = linearise(*args)
                self._lin_times.append(time.perf_counter() - t0)
                return out

            class TimedQP:
                def __call__(_, **kw):
                    t0 = time.perf_counter()
                    out = qp(**kw)
                    self._qp_times.append(time.perf_counter() - t0)
                    return out

                def stats(_):
                    return qp.stats()

            rti.linearise, rti.qp = timed_linearise, TimedQP()
        # the IPOPT NLP's own objective and constraints, to judge the RTI iterate
        nlp = self.template.nlp
        self._fg = ca.Function("nlp_fg", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]])
        N, nx, b = t.config.horizon, t.model.nx, t.block_size
        kind = np.full(len(t.lbg), "ineq", dtype=object)
        kind[np.asarray(t.lbg) == np.asarray(t.ubg)] = "dynamics"  # initial state and shooting defects
        collision_rows = np.asarray(t.row_groups["collision"], dtype=int)
        for k in range(N):  # the collision model's rows (ellipse or circles) of every stage block
            kind[nx + k * b + collision_rows] = "ellipse"
        self._row_kind = kind

    def __getattr__(self, name):
        return getattr(self._ocp, name)

    def solver_stats(self) -> dict:
        return self.last_stats

    def violation(self, w: np.ndarray, g: np.ndarray, bounds) -> dict:
        """Largest violation of each kind of constraint by ``w`` (scaled NLP units, >= 0)."""
        t = self._ocp.problem
        g = np.asarray(g, dtype=float).ravel()
        over = np.maximum(np.maximum(t.lbg - g, g - t.ubg), 0.0)
        lbx, ubx = bounds
        out = {k: float(over[self._row_kind == k].max(initial=0.0)) for k in ("dynamics", "ineq", "ellipse")}
        out["bounds"] = float(np.maximum(np.maximum(lbx - w, w - ubx), 0.0).max(initial=0.0))
        out["max"] = max(out.values())
        i = int(np.argmax(over)) if over.size else 0
        nx, b = t.nx, t.block_size
        # where the worst constraint row is: stage k and row r of its block (r < nx: the shooting
        # defect of state r; stage -1: the initial-state block)
        out["worst_g_row"] = {"stage": -1 if i < nx else (i - nx) // b, "row": i if i < nx else (i - nx) % b,
                              "kind": str(self._row_kind[i]) if over.size else None}
        return out

    def _compare(self, plan, raw, p, guess_states, guess_inputs, bounds, duals) -> dict:
        """The shadow solve and the RTI iterate against it."""
        # (the stage-wise RTI's multipliers are in another layout: that shadow starts without them)
        ref, ref_raw = self.template.solve(p, guess_states, guess_inputs, bounds,
                                           None if self.structured else duals)
        w_rti = np.asarray(raw.get("w_problem", raw["w"]), dtype=float)
        w_opt = np.asarray(ref_raw["w"], dtype=float)
        f_rti, g_rti = self._fg(w_rti, p)
        f_opt, g_opt = self._fg(w_opt, p)
        f_rti, f_opt = float(f_rti), float(f_opt)
        du0 = np.abs(np.asarray(plan.inputs[0], dtype=float) - np.asarray(ref.inputs[0], dtype=float)) / self._ocp.problem.u_scale
        return {"shadow_success": bool(ref.success), "shadow_status": ref.status,
                "shadow_iterations": int(ref.iterations), "shadow_solve_time_s": float(ref.solve_time_s),
                "cost_rti": f_rti, "cost_opt": f_opt,
                "cost_rel_excess": (f_rti - f_opt) / max(abs(f_opt), COST_FLOOR),
                "cost_rel_excess_unfloored": (f_rti - f_opt) / max(abs(f_opt), 1e-300),
                "violation_rti": self.violation(w_rti, g_rti, bounds),
                "violation_opt": self.violation(w_opt, g_opt, bounds),
                "first_input_diff_over_scale": du0.tolist()}

    def solve(self, p, guess_states, guess_inputs, bounds, duals=None):
        self._lin_times.clear()
        self._qp_times.clear()
        self.last_quality = None
        plan, raw = self._ocp.solve(p, guess_states, guess_inputs, bounds, duals)
        rti_step = not plan.status.startswith("rti cold start")
        if self.structured:  # the SQP back end's own timers (names its QP solver: hpipm)
            st = self._ocp.solver_stats()
            self.last_stats = dict(st)
            if rti_step:
                if "t_wall_sqp_fused" in st:  # one compiled call: linearisation and QP together
                    self.last_stats["t_wall_rti_fused"] = st["t_wall_sqp_fused"]
                else:
                    self.last_stats.update({"t_wall_rti_linearise": st["t_wall_sqp_linearise"],
                                            "t_wall_rti_qp": st["t_wall_sqp_qp"]})
        elif rti_step:
            self.last_stats = {"t_wall_rti_linearise": self._lin_times[0] if self._lin_times else math.nan,
                               "t_wall_rti_qp": self._qp_times[0] if self._qp_times else math.nan}
        else:  # solved by the RTI's IPOPT back end
            self.last_stats = dict(self.template.solver.stats())
        if self.shadow and rti_step and plan.success:
            self.last_quality = self._compare(plan, raw, p, guess_states, guess_inputs, bounds, duals)
        return plan, raw


#: Converged variants whose every step is also checked against IPOPT on the same NLP
#: (:class:`ShadowCheckProbe`, in a repeat of the timed closed loop).
SHADOW_CHECKED = ("ltplan-sqp",)
#: The shadow IPOPT's time limit per solve [s]: large, so that it is no time budget.
SHADOW_TIME_LIMIT_S = 60.0


class ShadowCheckProbe:
    """Wraps a converged back end: after every solve (not timed as part of it), IPOPT with
    generated code and no time budget solves the *same* NLP (same parameters, guess and bounds;
    no multipliers: the wrapped back end's are in another layout) and is never applied; its
    convergence, cost and first input are kept in ``last_quality`` for :func:`same_solution_shadow`.
    Unlike the closed-loop comparison, one step that a reference does not converge (its time
    budget) does not make every later step differ."""

    def __init__(self, backend, problem):
        self._ocp = backend
        self.template = make_backend(problem, SolverOptions(codegen=True, time_budget_s=SHADOW_TIME_LIMIT_S,
                                                            max_cpu_time_s=SHADOW_TIME_LIMIT_S))
        self.last_quality: dict | None = None

    def __getattr__(self, name):
        return getattr(self._ocp, name)

    def solve(self, p, guess_states, guess_inputs, bounds, duals=None):
        plan, raw = self._ocp.solve(p, guess_states, guess_inputs, bounds, duals)
        ref, _ = self.template.solve(p, guess_states, guess_inputs, bounds, None)
        self.last_quality = {"shadow_success": bool(ref.success), "shadow_status": ref.status,
                             "shadow_iterations": int(ref.iterations), "shadow_cost": float(ref.cost),
                             "shadow_first_input": np.asarray(ref.inputs[0], dtype=float).tolist()}
        return plan, raw


#: acados is not installed (or does not load): its variants are skipped, the rest runs.
PeerUnavailable = AcadosUnavailable


class AcadosProbe:
    """Wraps an :class:`acados_peer.AcadosPeer`; before its first solve of a run it checks that
    acados' problem is ltplan's (cost and dynamics at a perturbed point of the first step's
    guess, :meth:`AcadosPeer.check_against`), kept in ``check``."""

    def __init__(self, peer):
        self._ocp = peer
        self.check: dict | None = None

    def __getattr__(self, name):
        return getattr(self._ocp, name)

    def solve(self, p, guess_states, guess_inputs, bounds, duals=None):
        if self.check is None:
            self.check = self._ocp.check_against(p, guess_states, guess_inputs, bounds)
        return self._ocp.solve(p, guess_states, guess_inputs, bounds, duals)


def record_steps(planner: Planner, recorder: RecordingOCP) -> list[dict]:
    """Make ``planner`` append one record per :meth:`Planner.step` (also when it did not solve,
    or the solver raised), so that the records line up with the simulation's steps."""
    records: list[dict] = []
    step = planner.step

    def recorded_step(*args, **kwargs):
        recorder.last = None
        result = step(*args, **kwargs)
        rec = recorder.last or {"success": False, "status": "no solve", "iterations": 0, "solve_time_s": 0.0,
                                "cost": math.nan, "first_input": [math.nan] * planner.model.nu, "timing": {},
                                "quality": None}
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


#: The solver options of each variant.
VARIANT_OPTIONS = {
    "ltplan": SolverOptions(codegen=True),
    "ltplan-fatrop": SolverOptions(solver="fatrop", codegen=True),
    "ltplan-sqp": SolverOptions(solver="sqp", codegen=True),
    "ltplan-sqp-wheel": SolverOptions(solver="sqp", codegen=True, hpipm_dir="wheel"),
    "ltplan-rti": SolverOptions(solver="rti", qp_solver="hpipm", codegen=True),
    "ltplan-rti-osqp": SolverOptions(solver="rti", qp_solver="osqp", codegen=True),
    "acados-sqp": SolverOptions(codegen=True),  # (the planner's back end is replaced by the peer)
    "acados-rti": SolverOptions(codegen=True),
    "ltplan-nocodegen": SolverOptions(codegen=False),
    "paper-style": SolverOptions(solver="opti"),
    "paper-style-inline": SolverOptions(solver="opti"),
}


def make_planner(variant: str, vehicle, config, rti_shadow: bool = True) -> Planner:
    if variant not in VARIANT_OPTIONS:
        raise ValueError(f"unknown variant {variant!r}; choose from {', '.join(VARIANTS + EXTRA_VARIANTS)}")
    options = VARIANT_OPTIONS[variant]
    if variant in ACADOS_VARIANTS:
        _, why = load_acados()
        if why:
            raise PeerUnavailable(why)
    planner = Planner(vehicle, config, options)
    # the benchmark's probes wrap a back end of their own (the registry shares built ones)
    if variant in ("ltplan-rti", "ltplan-rti-osqp"):
        planner.backend = RtiProbe(RtiBackend(planner.problem, options), shadow=rti_shadow)
    elif variant in ACADOS_VARIANTS:
        planner.backend = AcadosProbe(AcadosPeer(planner.problem, vehicle, ACADOS_VARIANTS[variant],
                                                 tol=options.tol, max_iter=options.max_iter))
    elif variant == "paper-style-inline":
        planner.backend = OptiBackend(planner.problem, options, inline=True)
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


def _is_rti_step(rec: dict) -> bool:
    return rec["status"] == "rti" or rec["status"].startswith("rti QP failed")


def _rti_breakdown(records: list[dict]) -> dict:
    """The RTI variant's steps: how many were RTI steps, QP failures and IPOPT (cold) solves, and
    the RTI step's time split into the linearisation and the rest (QP and data handling) [ms]."""
    rti = [r for r in records if _is_rti_step(r)]
    lin = np.array([r["timing"].get("t_wall_rti_linearise", math.nan) for r in rti]) * 1e3
    qp = np.array([r["timing"].get("t_wall_rti_qp", math.nan) for r in rti]) * 1e3
    tot = np.array([r["solve_time_s"] for r in rti]) * 1e3
    fused = np.array([r["timing"].get("t_wall_rti_fused", math.nan) for r in rti]) * 1e3
    cold = [k for k, r in enumerate(records) if r["status"].startswith("rti cold start")]
    by_ipopt = [k for k in cold if not records[k]["status"].startswith("rti cold start: sqp")]
    out = {"rti_steps": len(rti), "qp_failures": sum(1 for r in rti if not r["success"]),
           "cold_steps": len(cold), "cold_steps_at": cold[:20],
           "ipopt_steps": len(by_ipopt), "ipopt_steps_at": by_ipopt[:20]}
    if not len(rti):
        return out
    out.update({"rti_step_ms_median": float(np.median(tot)), "rti_step_ms_mean": float(tot.mean())})
    if np.isfinite(fused).any():  # the fused step: linearisation + QP in one C call
        out.update({"fused_call_ms_median": float(np.nanmedian(fused)), "fused_call_ms_mean": float(np.nanmean(fused)),
                    "glue_ms_median": float(np.nanmedian(tot - fused))})
    else:
        out.update({"linearise_ms_median": float(np.nanmedian(lin)), "linearise_ms_mean": float(np.nanmean(lin)),
                    "qp_ms_median": float(np.nanmedian(qp)) if np.isfinite(qp).any() else None,
                    "glue_ms_median": float(np.nanmedian(tot - lin - qp)) if np.isfinite(qp).any() else None,
                    "qp_and_rest_ms_median": float(np.nanmedian(tot - lin)),
                    "qp_and_rest_ms_mean": float(np.nanmean(tot - lin))})
    return out


def _solver_share(records: list[dict]) -> dict | None:
    """Per warm step [ms]: the time inside the solver's own code (IPOPT/FATROP: CasADi's
    ``t_wall_total``; ltplan's SQP/RTI: its compiled functions and QP calls; acados: its
    ``time_tot``) and the Python-side rest of the measured solve time (argument conversion,
    setting and reading the stages, the iteration loop in Python), medians and means."""
    recs = records[1:] if len(records) > 1 else records
    warm = [r for r in recs if not r["status"].startswith("rti cold start")]
    recs = warm or recs  # an RTI variant: its RTI steps (the cold steps are another solver)
    inside, parts = [], {}
    for r in recs:
        t = r["timing"]
        if "t_wall_acados_internal" in t:
            pieces = {"linearisation": t["t_wall_acados_lin"], "qp": t["t_wall_acados_qp"]}
            total = t["t_wall_acados_internal"]
        elif "t_wall_sqp_fused" in t or "t_wall_rti_fused" in t:  # one C call per SQP iteration
            pieces = {"linearisation+qp": t.get("t_wall_sqp_fused", t.get("t_wall_rti_fused")),
                      "merit": t.get("t_wall_sqp_merit", 0.0)}
            total = sum(pieces.values())
        elif "t_wall_sqp_qp" in t:
            pieces = {"linearisation": t["t_wall_sqp_linearise"], "qp": t["t_wall_sqp_qp"],
                      "merit": t.get("t_wall_sqp_merit", 0.0)}
            total = sum(pieces.values())
        elif "t_wall_rti_qp" in t:
            pieces = {"linearisation": t["t_wall_rti_linearise"], "qp": t["t_wall_rti_qp"]}
            total = sum(pieces.values())
        elif any(k.startswith("t_wall_nlp_") for k in t):  # IPOPT / FATROP: the nlpsol call is all C++
            fns = sum(v for k, v in t.items() if k.startswith("t_wall_nlp_"))
            pieces, total = {"nlp_functions": fns, "solver_rest": r["solve_time_s"] - fns}, math.nan
        else:
            pieces, total = {}, math.nan
        inside.append(total)
        for k, v in pieces.items():
            parts.setdefault(k, []).append(v)
    inside = np.array(inside, dtype=float) * 1e3
    if not np.isfinite(inside).any():
        if not parts:
            return None
        # one compiled call without Python inside: the split is functions vs the solver's own code
        return {"solver_ms_median": None, "solver_ms_mean": None, "python_rest_ms_median": None,
                "python_rest_ms_mean": None,
                "parts_ms_median": {k: float(np.nanmedian(np.array(v) * 1e3)) for k, v in parts.items()}}
    tot = np.array([r["solve_time_s"] for r in recs]) * 1e3
    rest = tot - inside
    return {"solver_ms_median": float(np.nanmedian(inside)), "solver_ms_mean": float(np.nanmean(inside)),
            "python_rest_ms_median": float(np.nanmedian(rest)), "python_rest_ms_mean": float(np.nanmean(rest)),
            "parts_ms_median": {k: float(np.nanmedian(np.array(v) * 1e3)) for k, v in parts.items()}}


def _closed_loop(log) -> dict:
    """Per-step obstacle distances of a run: smallest ellipse value (1 = on the ellipse of the
    vehicle-sized semi-axes with the lateral buffer) and rectangle clearance [m] over obstacles."""
    n_obs = len(log.obstacle_names)
    if not log.n_steps or not n_obs:
        return {"min_ellipse": [], "min_clearance_m": []}
    ell = np.array([[r[f"ellipse_{j}"] for j in range(n_obs)] for r in log.rows], dtype=float)
    clr = np.array([[r[f"clearance_{j}"] for j in range(n_obs)] for r in log.rows], dtype=float)
    return {"min_ellipse": ell.min(axis=1).tolist(), "min_clearance_m": clr.min(axis=1).tolist()}


def _lib(compiled) -> dict | None:
    return None if compiled is None else {
        "path": str(compiled.path), "cached": bool(compiled.cached),
        "compile_time_s": float(compiled.compile_time_s), "source_kb": int(compiled.source_kb)}


def _run_closed_loop(variant: str, scenario: Scenario, vehicle, progress: bool, shadow: bool, label: str,
                     shadow_check: bool = False, max_wall_s: float | None = None):
    """Build ``variant``'s planner and run the scenario through it, recording every step
    (``shadow_check``: with the :class:`ShadowCheckProbe` around its back end; ``max_wall_s``:
    stop between steps after that much wall time)."""
    t0 = time.perf_counter()
    planner = make_planner(variant, vehicle, scenario.planner, shadow)
    step_budget = None
    if shadow_check:
        # the check's repeat runs without the step's time budget: whether a step is cut by it
        # depends on the machine's load, not on the problem, and a cut step would make every
        # later step differ from the timed run (which, where it converged, needed no more time)
        checked = planner.backend
        step_budget = getattr(checked, "budget_s", None)
        if step_budget is not None:
            checked.budget_s = math.inf
        planner.backend = ShadowCheckProbe(checked, planner.problem)
    build_s = time.perf_counter() - t0
    recorder = RecordingOCP(planner.backend)
    planner.backend = recorder
    recs = record_steps(planner, recorder)

    def show(k, n, row):
        if progress and (k % 20 == 0 or k == n):
            print(f"\r    {label:<17} step {k:>3}/{n}", end="", file=sys.stderr, flush=True)

    log = simulate(scenario, planner=planner, progress=show, max_wall_s=max_wall_s)
    if step_budget is not None:  # (the registry shares built back ends)
        checked.budget_s = step_budget
    if progress:
        print("\r" + " " * 60 + "\r", end="", file=sys.stderr, flush=True)
    return planner, recorder, recs, log, build_s


#: How ``ltplan-rti``'s quality loss is measured: ``separate`` (default): the timed run without
#: shadow solves, then the same closed loop again with them (deterministic; checked to give
#: bit-identical inputs), so that the shadow's IPOPT solves cannot disturb the RTI's timing
#: (they slowed its median by 4-9 % through the caches); ``same``: shadow solves in the timed run;
#: ``off``: no quality measurement.
RTI_SHADOW_MODES = ("separate", "same", "off")


def run_variant(variant: str, scenario: Scenario, vehicle, progress: bool = False,
                rti_shadow: str = "separate", baseline_budget_s: float | None = BASELINE_BUDGET_S) -> dict:
    """Build ``variant``'s planner, run the scenario through it and return its numbers
    (``baseline_budget_s``: the paper-style variants' wall-time budget, None: none)."""
    if rti_shadow not in RTI_SHADOW_MODES:
        raise ValueError(f"rti_shadow must be one of {RTI_SHADOW_MODES}, not {rti_shadow!r}")
    budget = baseline_budget_s if variant in BASELINE_VARIANTS else None
    planner, recorder, recs, log, build_s = _run_closed_loop(variant, scenario, vehicle, progress,
                                                             rti_shadow == "same", variant, max_wall_s=budget)
    compiled = getattr(recorder._ocp, "compiled", None)
    is_rti = isinstance(recorder._ocp, RtiProbe)
    is_peer = isinstance(recorder._ocp, AcadosProbe)
    st = np.array([r["solve_time_s"] for r in recs])
    # converged: solved to the KKT tolerance (the SQP's feasible iterate cut by its budget is a
    # usable plan, but not converged)
    conv = np.array([bool(r["success"]) and not str(r["status"]).startswith(SQP_FEASIBLE_ITERATE) for r in recs])
    iters = np.array([r["iterations"] for r in recs], dtype=float)
    cl = _closed_loop(log)
    out = {
        "variant": variant, "build_time_s": build_s, "u_scale": np.asarray(recorder.u_scale).tolist(),
        "graph": (f"rti-gauss-newton-{recorder._ocp.options.qp_solver}" if is_rti else
                  f"acados-{ACADOS_VARIANTS[variant]}-gauss-newton-hpipm" if is_peer else getattr(recorder._ocp, "graph", None)),
        "compiled": _lib(compiled),
        "steps": len(recs), "wall_time_s": log.wall_time_s, "interrupted": log.interrupted,
        "wall_budget_s": budget,
        "cut_by_wall_budget": bool(budget is not None and log.interrupted and log.wall_time_s >= budget),
        "solve_time_ms": _stats_ms(st),
        "iterations_mean": float(iters.mean()) if len(iters) else None,
        "iterations_max": int(iters.max()) if len(iters) else None,
        "converged_share": float(conv.mean()) if len(conv) else None,
        "fallback_steps": int(sum(1 for r in recs if r["fallback"])),
        "collided": bool(log.collided) if log.n_steps else None,
        "outcome": getattr(log, "outcome", None),
        "min_ellipse": min(cl["min_ellipse"], default=None),
        "min_clearance_m": min(cl["min_clearance_m"], default=None),
        "timing": _timing_breakdown(recs) if recs and not (is_rti or is_peer) else None,
        "solver_share": _solver_share(recs) if recs else None,
        "statuses": sorted({r["status"] for r in recs}),
        "per_step": {
            "solve_time_s": st.tolist(), "iterations": iters.astype(int).tolist(), "converged": conv.astype(int).tolist(),
            "cost": [None if not math.isfinite(r["cost"]) else r["cost"] for r in recs],
            "first_input": [r["first_input"] for r in recs],
            "y_e": log.column("y_e").tolist() if log.n_steps else [],
            "s": log.column("s").tolist() if log.n_steps else [],
            "min_ellipse": cl["min_ellipse"], "min_clearance_m": cl["min_clearance_m"],
            "status": [r["status"] for r in recs],
        },
    }
    if is_peer:
        out["acados_check"] = recorder._ocp.check
        out["acados_build_time_s"] = recorder._ocp.build_time_s
        out["acados_cached"] = recorder._ocp.cached
        if variant == "acados-rti":
            out["rti"] = {"rti_steps": len(recs), "qp_failures": int(sum(1 for r in recs if not r["success"])),
                          "cold_steps": 0, "cold_steps_at": [], "ipopt_steps": 0, "ipopt_steps_at": []}
    if is_rti:
        out["compiled_ipopt"] = _lib(recorder._ocp.template.compiled)
        out["rti"] = _rti_breakdown(recs)
        out["rti_shadow"] = rti_shadow
        quality = [r.get("quality") for r in recs]
        if rti_shadow == "separate":  # the same closed loop again, with the shadow solves
            _, _, qrecs, qlog, _ = _run_closed_loop(variant, scenario, vehicle, progress, True, variant + " shadow")
            same_inputs, max_diff = _repeat_inputs(recs, qrecs)
            out["quality_run"] = {
                "identical_closed_loop": bool(same_inputs and np.array_equal(log.column("y_e"), qlog.column("y_e"))),
                "max_first_input_diff": max_diff, "wall_time_s": qlog.wall_time_s}
            quality = [r.get("quality") for r in qrecs]
        out["per_step"]["quality"] = quality
    if variant in SHADOW_CHECKED and rti_shadow != "off":  # the same closed loop again, checked step by step
        _, _, srecs, slog, _ = _run_closed_loop(variant, scenario, vehicle, progress, False, variant + " check",
                                                shadow_check=True)
        out["same_solution_shadow"] = same_solution_shadow(recs, srecs, np.asarray(recorder.u_scale, dtype=float))
    if recs:
        out["timing_per_step"] = [r["timing"] for r in recs]
    return out


def _repeat_inputs(recs: list[dict], repeat: list[dict]) -> tuple[bool, float | None]:
    """Whether a repeat of a closed loop applied the same first inputs at every step, and the
    largest difference (None when the runs differ in length)."""
    ua = np.array([r["first_input"] for r in recs], dtype=float)
    ub = np.array([r["first_input"] for r in repeat], dtype=float)
    if ua.shape != ub.shape:
        return False, None
    return bool(np.array_equal(ua, ub, equal_nan=True)), float(np.nanmax(np.abs(ua - ub))) if ua.size else None


def _deviation(cost, cost_ref, u0, u0_ref, u_scale: np.ndarray) -> tuple[float, float, np.ndarray]:
    """One step against its reference: (cost rel. diff, cost diff over its tolerance
    ``COST_RTOL |J_ref| + COST_ATOL``, ``|u0 - u0_ref| / u_scale``); the step agrees when the second
    is <= 1 and every entry of the third <= INPUT_TOL."""
    diff = abs(cost - cost_ref)
    return (diff / max(abs(cost_ref), 1e-300), diff / (COST_RTOL * abs(cost_ref) + COST_ATOL),
            np.abs(np.subtract(u0, u0_ref)) / u_scale)


def same_solution_shadow(recs: list[dict], checked: list[dict], u_scale: np.ndarray) -> dict:
    """The step-by-step check of a converged variant against IPOPT on the same NLP
    (:class:`ShadowCheckProbe`): ``checked`` is a repeat of the timed closed loop ``recs`` with the
    shadow solves (it must give the same first inputs). Passed: at every step both converged,
    ``|J - J_ipopt| <= COST_RTOL |J_ipopt| + COST_ATOL`` and ``|u0_i - u0_ipopt,i| <= INPUT_TOL u_scale_i``."""
    identical = _repeat_inputs(recs, checked)[0]
    conv_mismatch, bad, cost_rel, u_dev, compared = [], [], [], [], 0
    first = None
    for k, r in enumerate(checked):
        q = r.get("quality") or {}
        mine = bool(r["success"]) and not str(r["status"]).startswith(SQP_FEASIBLE_ITERATE)
        theirs = bool(q.get("shadow_success"))
        if not q or mine != theirs:
            conv_mismatch.append(k)
            continue
        if not mine:
            continue
        compared += 1
        c, cr = float(r["cost"]), float(q["shadow_cost"])
        rel, excess, du = _deviation(c, cr, r["first_input"], q["shadow_first_input"], u_scale)
        cost_rel.append(rel)
        u_dev.append(du)
        if excess > 1.0 or np.any(du > INPUT_TOL):
            bad.append(k)
            if first is None:
                first = {"step": k, "cost_rel_diff": cost_rel[-1], "first_input_dev_over_scale": du.tolist(),
                         "cost": c, "cost_ipopt": cr}
    u_dev = np.array(u_dev).reshape(-1, len(u_scale))
    return {"against": "IPOPT on the same NLP (shadow solves, no time budget)", "steps": len(checked),
            "steps_compared": compared, "identical_closed_loop": identical,
            "passed": bool(identical and checked and not bad and not conv_mismatch),
            "converged_mismatch_steps": conv_mismatch, "n_failing_steps": len(bad), "failing_steps": bad[:20],
            "max_cost_rel_diff": max(cost_rel) if cost_rel else None,
            "max_first_input_dev_over_scale": u_dev.max(axis=0).tolist() if len(u_dev) else None,
            "first_failure": first}


def same_solution(fast: dict, base: dict, u_scale: np.ndarray) -> dict:
    """Per-step comparison of ``fast`` against ``base`` (see COST_RTOL, COST_ATOL, INPUT_TOL)."""
    n = min(fast["steps"], base["steps"])
    pf, pb = fast["per_step"], base["per_step"]
    both = [k for k in range(n) if pf["converged"][k] and pb["converged"][k]]
    conv_mismatch = [k for k in range(n) if pf["converged"][k] != pb["converged"][k]]
    cost_rel, cost_excess, u_dev = [], [], []
    for k in both:
        rel, excess, du = _deviation(pf["cost"][k], pb["cost"][k], pf["first_input"][k], pb["first_input"][k], u_scale)
        cost_rel.append(rel)
        cost_excess.append(excess)
        u_dev.append(du)
    u_dev = np.array(u_dev).reshape(-1, len(u_scale))
    bad = [k for k, e, d in zip(both, cost_excess, u_dev) if e > 1.0 or np.any(d > INPUT_TOL)]
    y_dev = np.abs(np.subtract(pf["y_e"][:n], pb["y_e"][:n]))
    # a baseline cut by its wall budget is compared over the steps it made
    passed = bool(n > 0 and n == base["steps"] and (n == fast["steps"] or base.get("cut_by_wall_budget"))
                  and not bad and not conv_mismatch and both)
    first = None
    if bad:  # what happened at the first failing step (after it the closed loops may differ)
        k = bad[0]
        i = both.index(k)
        uf, ub = np.asarray(pf["first_input"][k], dtype=float), np.asarray(pb["first_input"][k], dtype=float)
        tie = bool(cost_excess[i] <= 1.0)
        mirror = bool(abs(uf[0] + ub[0]) / u_scale[0] <= INPUT_TOL and abs(uf[0]) / u_scale[0] > INPUT_TOL
                      and np.all(np.abs(uf[1:] - ub[1:]) / u_scale[1:] <= INPUT_TOL))
        first = {"step": k, "cost_rel_diff": cost_rel[i], "first_input_dev_over_scale": u_dev[i].tolist(),
                 "cost_within_tolerance": tie, "lateral_input_mirrored": mirror,
                 "closed_loop_y_e_diff_m_before": float(y_dev[:k + 1].max()) if k < len(y_dev) else None}
    return {
        "against": base["variant"], "steps_compared": len(both), "steps": n,
        "converged_mismatch_steps": conv_mismatch,
        "max_cost_rel_diff": float(max(cost_rel)) if cost_rel else None,
        "max_cost_tol_ratio": float(max(cost_excess)) if cost_excess else None,
        "max_first_input_dev_over_scale": u_dev.max(axis=0).tolist() if len(u_dev) else None,
        "max_closed_loop_y_e_diff_m": float(y_dev.max()) if len(y_dev) else None,
        "failing_steps": bad[:20], "n_failing_steps": len(bad), "first_failure": first,
        "tolerances": {"cost_rtol": COST_RTOL, "cost_atol": COST_ATOL, "first_input_over_scale": INPUT_TOL},
        "passed": passed,
    }


def _summary(values) -> dict | None:
    a = np.asarray([v for v in values if v is not None], dtype=float)
    a = a[np.isfinite(a)]
    if not a.size:
        return None
    return {"median": float(np.median(a)), "p95": float(np.percentile(a, 95)), "max": float(a.max()),
            "min": float(a.min()), "n": int(a.size)}


RTI_QUALITY_METHOD = (
    "shadow solves in the RTI's closed loop (by default a repeat of the timed run, checked to be bit-identical): "
    "at every applied RTI step the same NLP (same p, guess, bounds, shifted multipliers) is solved to "
    "convergence by the IPOPT PlannerOCP the RTI uses for cold steps, and not applied. "
    f"cost_rel_excess = (f(w_rti) - f(w_opt)) / max(|f(w_opt)|, {COST_FLOOR:g}) with f = the IPOPT NLP's objective "
    "(negative: the iterate is cheaper than the optimum because it violates constraints); violation = "
    "max(lbg - g, g - ubg, 0) at w_rti (scaled NLP units; dynamics = initial-state and shooting defects, "
    "ellipse = collision rows, ineq = the other inequality rows) and max(lbx - w, w - ubx, 0) for the variable "
    "bounds; first_input_diff_over_scale = max_i |u0_rti,i - u0_opt,i| / u_scale_i. Closed loop: the RTI run "
    "against the converged (IPOPT) run of the same scenario; dy_e over s compares y_e at equal s (linear "
    "interpolation of the RTI run at the reference's s).")


def compare_closed_loops(a: dict, b: dict) -> dict:
    """Closed-loop outcome of variant result ``a`` against ``b`` (``y_e`` over ``s``, obstacles)."""
    pa, pb = a["per_step"], b["per_step"]
    sa, ya = np.asarray(pa["s"], dtype=float), np.asarray(pa["y_e"], dtype=float)
    sb, yb = np.asarray(pb["s"], dtype=float), np.asarray(pb["y_e"], dtype=float)
    out = {"against": b["variant"]}
    if sa.size and sb.size:
        lo, hi = max(sa.min(), sb.min()), min(sa.max(), sb.max())
        m = (sb >= lo) & (sb <= hi)
        order = np.argsort(sa)
        dy_s = np.abs(np.interp(sb[m], sa[order], ya[order]) - yb[m])
        n = min(sa.size, sb.size)
        out.update({"max_abs_dy_e_over_s_m": float(dy_s.max()) if dy_s.size else None,
                    "max_abs_dy_e_same_step_m": float(np.abs(ya[:n] - yb[:n]).max()),
                    "max_abs_ds_same_step_m": float(np.abs(sa[:n] - sb[:n]).max())})
    for key in ("min_ellipse", "min_clearance_m", "collided", "outcome", "fallback_steps"):
        out[key] = {a["variant"]: a.get(key), b["variant"]: b.get(key)}
    return out


def rti_quality(rti: dict, references: list[dict]) -> dict:
    """The RTI run's loss of solution quality (see RTI_QUALITY_METHOD); the closed loop is compared
    with the first of ``references`` (converged variants), and also with the others."""
    q = rti["per_step"].get("quality") or []
    shadowed = [x for x in q if x is not None]
    good = [x for x in shadowed if x["shadow_success"]]
    kinds = ("dynamics", "ineq", "ellipse", "bounds")
    info = rti.get("rti", {})
    out = {"method": RTI_QUALITY_METHOD, "shadow": rti.get("rti_shadow", "off"),
           "identical_closed_loop": (rti.get("quality_run") or {}).get("identical_closed_loop"),
           "rti_steps": info.get("rti_steps"), "qp_failures": info.get("qp_failures"),
           "ipopt_steps": info.get("ipopt_steps"), "steps_compared": len(good),
           "shadow_failures": len(shadowed) - len(good),
           "cost_rel_excess": _summary([x["cost_rel_excess"] for x in good]),
           "cost_floor": COST_FLOOR, "steps_cost_above_floor": sum(1 for x in good if abs(x["cost_opt"]) >= COST_FLOOR),
           "cost_rel_excess_above_floor": _summary([x["cost_rel_excess"] for x in good
                                                    if abs(x["cost_opt"]) >= COST_FLOOR]),
           "cost_abs_excess": _summary([x["cost_rti"] - x["cost_opt"] for x in good]),
           "violation_max": _summary([x["violation_rti"]["max"] for x in good]),
           "violation_max_by_kind": {k: max((x["violation_rti"][k] for x in good), default=None) for k in kinds},
           "violation_opt_max": max((x["violation_opt"]["max"] for x in good), default=None),
           "first_input_diff_over_scale": _summary([max(x["first_input_diff_over_scale"]) for x in good]),
           "first_input_diff_over_scale_max_per_input": (
               np.max([x["first_input_diff_over_scale"] for x in good], axis=0).tolist() if good else None),
           "shadow_iterations_mean": float(np.mean([x["shadow_iterations"] for x in good])) if good else None,
           "shadow_solve_ms_median": float(np.median([x["shadow_solve_time_s"] for x in good]) * 1e3) if good else None}
    steps = [k for k, x in enumerate(q) if x is not None and x["shadow_success"]]
    if good:  # the step with the largest violation, and the steps with a violation above 1e-2
        i = int(np.argmax([x["violation_rti"]["max"] for x in good]))
        out["worst_violation"] = {"step": steps[i], **good[i]["violation_rti"]}
        out["steps_violation_above_1e-2"] = [k for k, x in zip(steps, good) if x["violation_rti"]["max"] > 1e-2]
    out["closed_loop"] = compare_closed_loops(rti, references[0]) if references else None
    out["closed_loop_others"] = {r["variant"]: compare_closed_loops(rti, r) for r in references[1:]}
    return out


def evaluate_targets(runs: list[dict]) -> list[dict]:
    out = []
    for model, N, variant, qty, op, limit in TARGETS:
        run = next((r for r in runs if r["model"] == model and r["horizon"] == N), None)
        value = None
        if run and variant in run["variants"]:
            v = run["variants"][variant]
            if qty in ("median_ms", "p95_ms", "max_ms"):
                value = v["solve_time_ms"][qty[:-3]]
            elif qty == "qp_failures":
                value = (v.get("rti") or {}).get("qp_failures")
            elif qty == "same_solution_vs_ipopt":
                check = v.get("same_solution_shadow") or run.get("same_solution_vs_ipopt", {}).get(variant)
                value = None if check is None else float(check["passed"])
            elif qty == "converged_share":
                value = v["converged_share"]
            elif qty.startswith("speedup_vs_paper_style"):
                value = run["ratios"].get(f"{BASELINE}/{variant}", {}).get(qty.rsplit("_", 1)[1])
        met = None if value is None else (value <= limit if op == "<=" else value >= limit)
        out.append({"planner": model, "horizon": N, "variant": variant, "quantity": qty, "op": op,
                    "limit": limit, "value": value, "met": met})
    for model, N, variant, peer, qty in PEER_TARGETS:
        run = next((r for r in runs if r["model"] == model and r["horizon"] == N), None)
        value = limit = None
        if run and variant in run["variants"] and peer in run["variants"]:
            value = run["variants"][variant]["solve_time_ms"][qty[:-3]]
            limit = run["variants"][peer]["solve_time_ms"][qty[:-3]]
        out.append({"planner": model, "horizon": N, "variant": variant, "quantity": f"{qty} vs {peer}", "op": "<=",
                    "limit": limit, "value": value, "met": None if value is None else bool(value <= limit),
                    "ratio": None if value is None else value / limit})
    return out


def flat_records(runs: list[dict]) -> list[dict]:
    """One flat record per (planner, N, variant): the numbers the issue's targets are read from.
    ``same_solution``: the step-by-step check against IPOPT (``ltplan``; for ``ltplan`` itself
    against paper-style), ``None`` for the approximate variants or without a reference."""
    out = []
    for run in runs:
        for name, res in run["variants"].items():
            t = res["solve_time_ms"]
            check = vs_ipopt = None
            if name not in APPROXIMATE_VARIANTS:
                # against IPOPT: the ltplan variant, unless it did not converge at every step (its
                # time budget, T_s, on a loaded machine): then paper-style (IPOPT without one)
                vs_ipopt = run.get("same_solution_vs_ipopt", {}).get(name)
                ipopt_whole = run["variants"].get(REFERENCE, {}).get("converged_share") == 1.0
                check = vs_ipopt if vs_ipopt is not None and ipopt_whole else run["same_solution"].get(name) or vs_ipopt
                # the step-by-step check on the same NLP, where it ran (ShadowCheckProbe)
                check = res.get("same_solution_shadow") or check
            share = res.get("solver_share") or {}
            rti = res.get("rti") or {}
            q = run.get("rti_quality", {}).get(name) or {}
            cl = q.get("closed_loop") or {}
            out.append({
                "planner": run["planner"], "model": run["model"], "N": run["horizon"], "variant": name,
                "median_ms": t["median"], "p95_ms": t["p95"], "max_ms": t["max"], "mean_ms": t["mean"],
                "first_ms": t["first"], "converged_share": res["converged_share"],
                "same_solution": None if check is None else bool(check["passed"]),
                "same_solution_against": None if check is None else check["against"],
                "same_solution_closed_loop": None if vs_ipopt is None else bool(vs_ipopt["passed"]),
                "iterations_mean": res["iterations_mean"],
                "solver_ms_median": share.get("solver_ms_median"),
                "python_rest_ms_median": share.get("python_rest_ms_median"),
                "solver_parts_ms_median": share.get("parts_ms_median"),
                "qp_failures": rti.get("qp_failures"),
                "closed_loop_max_dy_e_vs_converged_m": cl.get("max_abs_dy_e_over_s_m"),
                "problem_check_passed": (res.get("acados_check") or {}).get("passed"),
                "collided": res["collided"], "fallback_steps": res["fallback_steps"]})
    return out


def _run_peer_variant(variant: str, model: str, N: int, duration_s: float, a_y_max_g, rti_shadow: str) -> dict:
    """An acados variant run in a fresh process (its libhpipm cannot share one with CasADi's)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn")) as pool:
        return pool.submit(run_variant_in_child, variant, model, N, duration_s, a_y_max_g, rti_shadow).result()


def run_benchmark(planners=PLANNERS, horizons=(13, 25), variants=VARIANTS, duration_s: float = 20.0,
                  a_y_max_g="paper", progress: bool = False, echo=print, rti_shadow: str = "separate",
                  baseline_budget_s: float | None = BASELINE_BUDGET_S) -> dict:
    """Run every (planner, N) through every variant; returns the result document (see JSON)."""
    vehicle = load_vehicle("suv")
    result = {"benchmark": "ltplan planners (Experiment 4)",
              "date": _dt.datetime.now().astimezone().isoformat(timespec="seconds"),
              "command": " ".join([Path(sys.argv[0]).name] + sys.argv[1:]) if sys.argv else "",
              "machine": machine_description(), "versions": library_versions(),
              "settings": {"scenario": "paper", "vehicle": vehicle.name, "duration_s": duration_s,
                           "a_y_max_g": a_y_max_g, "planners": list(planners), "horizons": list(horizons),
                           "variants": list(variants), "rti_shadow": rti_shadow,
                           "baseline_budget_s": baseline_budget_s,
                           "statistics": "median/p95/max/mean over steps 2..n (warm-started); "
                                         "'first' is step 1 (cold); 'mean_all' includes it",
                           "solve_time": "wall time of the solver call (ltplan: nlpsol call; "
                                         "paper-style: opti.solve_limited(); ltplan-rti: linearisation + QP, "
                                         "or the IPOPT solve of a cold step)"},
              "same_solution_tolerances": {"cost_rtol": COST_RTOL, "cost_atol": COST_ATOL,
                                           "first_input_over_scale": INPUT_TOL},
              "paper_table1_mean_s": {f"{m}_N{n}": v for (m, n), v in PAPER_TABLE1_S.items()},
              "runs": []}
    for name in planners:
        model = planner_name(name)
        for N in horizons:
            sc = paper_scenario(model, N, duration_s, a_y_max_g)
            run = {"planner": name, "model": model, "horizon": N, "a_y_max_mps2": sc.planner.a_y_max_mps2,
                   "steps": int(round(sc.duration_s / sc.planner.ts_s)), "variants": {}, "ratios": {},
                   "same_solution": {}, "rti_quality": {}}
            echo(f"  {DISPLAY[model]}, N = {N}" + (f", |a_y| <= {sc.planner.a_y_max_mps2 / G:.2g} g"
                                                   if sc.planner.a_y_max_mps2 else ""), flush=True)
            for variant in variants:
                try:
                    if variant in ACADOS_VARIANTS:  # in a child process (acados_peer.run_variant_in_child)
                        res = _run_peer_variant(variant, model, N, duration_s, a_y_max_g, rti_shadow)
                    else:
                        res = run_variant(variant, sc, vehicle, progress, rti_shadow, baseline_budget_s)
                except PeerUnavailable as exc:
                    run.setdefault("unavailable", {})[variant] = str(exc)
                    echo(f"    {variant:<17} not run: {exc}", flush=True)
                    continue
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
                    if variant != BASELINE and variant not in APPROXIMATE_VARIANTS:
                        run["same_solution"][variant] = same_solution(res, base, u_scale)
            run["same_solution_vs_ipopt"] = {}
            if ref is not None:
                for variant in IPOPT_CHECKED:
                    if variant in run["variants"]:
                        run["same_solution_vs_ipopt"][variant] = same_solution(run["variants"][variant], ref, u_scale)
            converged = [run["variants"][v] for v in CONVERGED_REFERENCES if v in run["variants"]]
            # the converged closed loop: the first reference that converged at every step (a step
            # cut by the time budget and served by a fallback plan makes a closed loop of its own)
            converged.sort(key=lambda r: (r.get("converged_share") != 1.0, bool(r.get("cut_by_wall_budget"))))
            for variant, res in run["variants"].items():
                if variant in APPROXIMATE_VARIANTS:
                    run["rti_quality"][variant] = rti_quality(res, converged)
            result["runs"].append(run)
    result["targets"] = evaluate_targets(result["runs"])
    result["records"] = flat_records(result["runs"])
    evaluated = [t["met"] for t in result["targets"] if t["met"] is not None]
    result["all_targets_met"] = bool(evaluated) and all(evaluated)
    checks = [s["passed"] for r in result["runs"] for s in r["same_solution"].values()]
    result["same_solution_passed"] = all(checks) if checks else None  # None: paper-style not run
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
    from ltplan.solvers.fused import blasfeo_in_use

    return {"python": platform.python_version(), "casadi": ca.__version__, "numpy": np.__version__,
            "ltplan": ltplan_version, "ltplan_git": _git_state(), "compiler": cc_version,
            "cflags": " ".join(codegen.CFLAGS), "ltplan_blasfeo": blasfeo_in_use()}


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
             f"ltplan's fused SQP/RTI step links BLASFEO: {v.get('ltplan_blasfeo', '?')}",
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
            if res.get("cut_by_wall_budget"):
                lines.append(f"  {name}: stopped by its {res['wall_budget_s']:g} s wall-time budget after "
                             f"{res['steps']} of {run['steps']} steps (--baseline-budget-s); its numbers cover those")
        for name, res in run["variants"].items():
            for key, what in (("compiled", "C solver"), ("compiled_ipopt", "C solver of its IPOPT steps")):
                c = res.get(key)
                if key == "compiled" and res.get("rti"):
                    what = "C linearisation"
                if c:
                    state = "cached" if c["cached"] else f"compiled in {c['compile_time_s']:.1f} s"
                    lines.append(f"  {name}: {what} {Path(c['path']).name} ({c['source_kb']} kB source), {state}"
                                 + ("" if key != "compiled" else f"; build {res['build_time_s']:.1f} s"))
        for name, res in run["variants"].items():
            tb = res.get("timing")
            if tb:
                fns = ", ".join(f"{k} {val:.2f}" for k, val in sorted(tb["functions_ms_per_step"].items(),
                                                                         key=lambda kv: -kv[1]) if val >= 0.005)
                lines.append(f"  {name}: per step {tb['solve_ms_per_step']:.2f} ms = NLP functions "
                             f"{tb['nlp_functions_ms_per_step']:.2f} + solver/overhead {tb['rest_ms_per_step']:.2f} "
                             f"[{fns}]")
                fit = tb.get("fit_vs_iterations")
                if fit:
                    lines.append("  " + " " * len(name) + "  fit over steps: " + "; ".join(
                        f"{k.replace('nlp_functions', 'functions').replace('rest', 'solver/overhead')} "
                        f"{v['fixed_ms']:.2f} + {v['per_iteration_ms']:.2f}/iter" for k, v in fit.items()))
            sh = res.get("solver_share")
            if sh and sh["solver_ms_median"] is not None:
                parts = ", ".join(f"{k} {v:.3f}" for k, v in sh["parts_ms_median"].items())
                lines.append(f"  {name}: median per step: solver {sh['solver_ms_median']:.3f} ms + Python-side rest "
                             f"{sh['python_rest_ms_median']:.3f} ms" + (f" [solver: {parts}]" if parts else ""))
            ri = res.get("rti")
            if ri and "rti_step_ms_median" in ri:
                if "fused_call_ms_median" in ri:
                    split = (f"one C call (linearisation + QP) {_f(ri.get('fused_call_ms_median'), '{:.3f}')}"
                             f" + Python {_f(ri.get('glue_ms_median'), '{:.3f}')}")
                    cold_at = "steps"
                else:
                    split = (f"linearisation {_f(ri.get('linearise_ms_median'))} + QP "
                             f"{_f(ri.get('qp_ms_median'), '{:.3f}')} + glue {_f(ri.get('glue_ms_median'), '{:.3f}')}")
                    cold_at = "no multipliers: the first, or after a failure; steps"
                lines.append(f"  {name}: {ri['rti_steps']} RTI steps (median {_f(ri.get('rti_step_ms_median'))} ms = "
                             f"{split}), {ri['qp_failures']} QP failures, {ri['cold_steps']} cold steps to convergence "
                             f"({ri['ipopt_steps']} by IPOPT; {cold_at} {ri['cold_steps_at'][:8]})")
            elif ri:
                lines.append(f"  {name}: {ri['rti_steps']} RTI steps, {ri['qp_failures']} QP failures")
            ck = res.get("acados_check")
            if ck:
                built = "cached" if res["acados_cached"] else f"{res['acados_build_time_s']:.0f} s"
                lines.append(f"  {name}: same problem as ltplan at a perturbed point: {'PASS' if ck['passed'] else 'FAIL'} "
                             f"(cost rel diff {ck['cost_rel_diff']:.1e}, dynamics residual rel diff "
                             f"{_f(ck['dynamics_residual_rel_diff'], '{:.1e}')}, OCP functions' defects vs ltplan "
                             f"{ck['dynamics_ocp_vs_ltplan_max_diff']:.1e}); build {built}")
        for name, why in run.get("unavailable", {}).items():
            lines.append(f"  {name}: not run ({why})")
        checks = [(n, c) for n, c in run["same_solution"].items()] + \
            [(n, c) for n, c in run.get("same_solution_vs_ipopt", {}).items()]
        for name, s in checks:
            du = s["max_first_input_dev_over_scale"]
            lines.append(f"  same solution {name} vs {s['against']}: {'PASS' if s['passed'] else 'FAIL'} "
                         f"({s['steps_compared']}/{s['steps']} steps; max cost rel diff {_f(s['max_cost_rel_diff'], '{:.1e}')}, "
                         f"max |du0|/scale {_f(None if du is None else max(du), '{:.1e}')}, "
                         f"max closed-loop |dy_e| {_f(s['max_closed_loop_y_e_diff_m'], '{:.1e}')} m"
                         + (f"; converged differs at steps {s['converged_mismatch_steps'][:10]}"
                            if s["converged_mismatch_steps"] else "") + ")")
            ff = s.get("first_failure")
            if ff:
                what = ("the same cost (a tie between two optima"
                        + (", lateral input mirrored: steering the other way" if ff["lateral_input_mirrored"]
                           else "") + "), the closed loops differ after it" if ff["cost_within_tolerance"]
                        else "a different cost")
                lines.append(f"    first of {s['n_failing_steps']} failing steps: {ff['step']}, {what}; cost rel diff "
                             f"{ff['cost_rel_diff']:.1e}, |du0|/scale {max(ff['first_input_dev_over_scale']):.1e}, "
                             f"closed-loop |dy_e| up to it {_f(ff['closed_loop_y_e_diff_m_before'], '{:.1e}')} m")
        for name, res in run["variants"].items():
            sh = res.get("same_solution_shadow")
            if sh:
                du = sh["max_first_input_dev_over_scale"]
                lines.append(f"  same solution {name} vs {sh['against']}: {'PASS' if sh['passed'] else 'FAIL'} "
                             f"({sh['steps_compared']}/{sh['steps']} steps both converged; max cost rel diff "
                             f"{_f(sh['max_cost_rel_diff'], '{:.1e}')}, max |du0|/scale "
                             f"{_f(None if du is None else max(du), '{:.1e}')}; repeat of the timed closed loop "
                             f"{'identical' if sh['identical_closed_loop'] else 'NOT identical'}"
                             + (f"; converged differs at steps {sh['converged_mismatch_steps'][:10]}"
                                if sh["converged_mismatch_steps"] else "")
                             + (f"; {sh['n_failing_steps']} steps differ, first {sh['first_failure']['step']}"
                                if sh["first_failure"] else "") + ")")
        for name, qd in run.get("rti_quality", {}).items():
            lines += _format_rti_quality(name, qd)
        lines.append("")
    tol = result["same_solution_tolerances"]
    lines.append(f"same-solution tolerances: |dJ| <= {tol['cost_rtol']:g} |J| + {tol['cost_atol']:g}, "
                 f"|du0_i| <= {tol['first_input_over_scale']:g} u_scale_i, at every step where both converged; "
                 "overall: " + {True: "PASS", False: "FAIL", None: "not checked (needs paper-style)"}[
                     result["same_solution_passed"]])
    lines.append("targets:")
    for t in result["targets"]:
        state = "not run" if t["met"] is None else ("met" if t["met"] else "MISSED")
        ratio = f" (ratio {t['ratio']:.2f})" if t.get("ratio") is not None else ""
        lines.append(f"  {DISPLAY[t['planner']]:<19} N = {t['horizon']:<3} {t['variant']:<11} {t['quantity']:<30} "
                     f"{t['op']} {_f(t['limit'], '{:<6.3g}'):<6} value {_f(t['value'], '{:.3g}'):<8} {state}{ratio}")
    return "\n".join(lines)


def _mpm(d, fmt="{:.1e}"):
    return "-" if d is None else f"{fmt.format(d['median'])} / {fmt.format(d['p95'])} / {fmt.format(d['max'])}"


def _format_rti_quality(name: str, q: dict) -> list[str]:
    def e(v):
        return _f(v, "{:.1e}")

    def m(v):
        return _f(v, "{:.3f}")

    if q["shadow"] == "off":
        lines = [f"  {name} quality loss: not measured (--rti-shadow off)"]
    else:
        k, ce = q["violation_max_by_kind"], q["cost_rel_excess"] or {}
        run = ("in the timed run" if q["shadow"] == "same" else "in a repeat of the closed loop, "
               + ("identical" if q["identical_closed_loop"] else "NOT IDENTICAL"))
        lines = [f"  {name} vs converged IPOPT (shadow solves at {q['steps_compared']}/{q['rti_steps']} RTI "
                 f"steps {run}; {q['shadow_failures']} shadow failures), median / p95 / max:",
                 f"    relative cost excess {_mpm(q['cost_rel_excess'])} (min {e(ce.get('min'))}; cost floor "
                 f"{q['cost_floor']:g}; at the {q['steps_cost_above_floor']} steps with J_opt >= floor: "
                 f"{_mpm(q['cost_rel_excess_above_floor'])})",
                 f"    |du0|/u_scale {_mpm(q['first_input_diff_over_scale'])}",
                 f"    constraint violation {_mpm(q['violation_max'])} (max by kind: dynamics {e(k['dynamics'])}, "
                 f"ineq {e(k['ineq'])}, ellipse {e(k['ellipse'])}, bounds {e(k['bounds'])}; "
                 f"converged: {e(q['violation_opt_max'])})"]
        wv = q.get("worst_violation")
        if wv:
            big = q["steps_violation_above_1e-2"]
            lines.append(f"    worst at step {wv['step']} ({wv['worst_g_row']['kind']} row {wv['worst_g_row']['row']} of "
                         f"stage {wv['worst_g_row']['stage']}); {len(big)} steps above 1e-2: {big[:12]}")
    c = q.get("closed_loop")
    if c and "max_abs_dy_e_over_s_m" in c:
        a, b = name, c["against"]

        def yn(v):
            return "yes" if v else "no"

        lines.append(f"    closed loop vs {b}: max |dy_e| over s {m(c['max_abs_dy_e_over_s_m'])} m (same step "
                     f"{m(c['max_abs_dy_e_same_step_m'])} m, |ds| {m(c['max_abs_ds_same_step_m'])} m); min ellipse "
                     f"{m(c['min_ellipse'][a])} vs {m(c['min_ellipse'][b])}; min clearance "
                     f"{m(c['min_clearance_m'][a])} vs {m(c['min_clearance_m'][b])} m; collision "
                     f"{yn(c['collided'][a])} vs {yn(c['collided'][b])}; fallback steps "
                     f"{c['fallback_steps'][a]} vs {c['fallback_steps'][b]}")
        others = q.get("closed_loop_others") or {}
        if others:
            lines.append("    max |dy_e| over s vs " + ", ".join(
                f"{v}: {m(o.get('max_abs_dy_e_over_s_m'))} m" for v, o in others.items()))
    return lines


def choose_hpipm_dir(choice: str) -> None:
    """Set ``LTPLAN_HPIPM_DIR`` for this process (and the acados child's) from ``--hpipm-dir``."""
    from ltplan.solvers.fused import HPIPM_DIR_ENV

    if choice == "wheel":
        os.environ.pop(HPIPM_DIR_ENV, None)
    elif choice != "auto":
        os.environ[HPIPM_DIR_ENV] = str(Path(choice).expanduser())
    elif not os.environ.get(HPIPM_DIR_ENV) and (ACADOS_DIR / "hpipm-blasfeo").is_dir():
        os.environ[HPIPM_DIR_ENV] = str(ACADOS_DIR / "hpipm-blasfeo")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description="Per-step solve time of ltplan's planners against a paper-style CasADi Opti baseline "
                    "(experiment 4, docs/model.md §5.4), with a same-solution check and the real-time iteration's quality loss; prints a "
                    "table and writes JSON.")
    ap.add_argument("--planners", nargs="+", default=list(PLANNERS), choices=("particle", "kinematic", "new", "double_track"),
                    help="planners to run (default: all three)")
    ap.add_argument("--horizons", nargs="+", type=int, default=[13, 25], help="horizons N (default: 13 25)")
    ap.add_argument("--duration", type=float, default=20.0, help="simulated time per run [s] (default 20: 200 steps)")
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=VARIANTS + EXTRA_VARIANTS,
                    help=f"solver variants (default: {' '.join(VARIANTS)}; the "
                         "same-solution check needs paper-style, the RTI closed-loop comparison a converged "
                         "variant; paper-style-inline: paper-style with the stages' MX graphs inlined "
                         "instead of called)")
    ap.add_argument("--a-y-max-g", default="paper",
                    help="lateral-acceleration limit [g]: 'paper' (0.3 g at N = 25, none otherwise; default), "
                         "'none', or a number")
    ap.add_argument("--out", "--json", dest="out", type=Path, default=DEFAULT_OUT,
                    help=f"JSON output (default {DEFAULT_OUT}); its top-level 'records' list has one flat "
                         "record per (planner, N, variant)")
    ap.add_argument("--rti-shadow", choices=RTI_SHADOW_MODES, default="separate",
                    help="ltplan-rti quality loss: shadow IPOPT solves in a repeat of the timed closed loop "
                         "(separate, default), in the timed run itself (same), or none (off); unless off, "
                         "ltplan-sqp's closed loop is also repeated with an IPOPT solve of the same NLP at every "
                         "step (its same-solution check)")
    ap.add_argument("--hpipm-dir", default="auto",
                    help="HPIPM + BLASFEO of ltplan's fused SQP/RTI step (LTPLAN_HPIPM_DIR, "
                         "ltplan.solvers.fused): 'auto' (default: $LTPLAN_HPIPM_DIR, else the AVX2 pair that "
                         "benchmarks/install_acados.sh makes in the acados folder's hpipm-blasfeo/ if it is "
                         "there, else the CasADi wheel's), 'wheel', or a directory")
    ap.add_argument("--baseline-budget-s", type=float, default=BASELINE_BUDGET_S,
                    help=f"wall-time budget of each paper-style closed loop [s] (default {BASELINE_BUDGET_S:g}; "
                         "0: none): it stops between steps after it, and its statistics and the same-solution "
                         "check against it cover the steps it made")
    ap.add_argument("--quiet", action="store_true", help="no progress output")
    args = ap.parse_args(argv)
    choose_hpipm_dir(args.hpipm_dir)
    if args.baseline_budget_s < 0:
        ap.error(f"--baseline-budget-s must be >= 0 (0: none), not {args.baseline_budget_s:g}")
    a_y = args.a_y_max_g
    if a_y != "paper":
        a_y = None if a_y.lower() == "none" else float(a_y)
    # paper-style first, so that a missing compiler fails late rather than after the slow part
    variants = [v for v in EXTRA_VARIANTS + VARIANTS[::-1] if v in args.variants]
    echo = (lambda *a, **k: None) if args.quiet else (lambda *a, **k: print(*a, file=sys.stderr, **k))
    result = run_benchmark(args.planners, tuple(args.horizons), variants, args.duration, a_y,
                           progress=not args.quiet and sys.stderr.isatty(), echo=echo,
                           rti_shadow=args.rti_shadow, baseline_budget_s=args.baseline_budget_s or None)
    report = format_report(result)
    print(report)
    result["report"] = report
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n", encoding="utf-8")
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
