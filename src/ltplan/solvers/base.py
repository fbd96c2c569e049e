"""The contract every solver back end follows, and the one nlpsol call they share."""

from __future__ import annotations

import time
from typing import Protocol, runtime_checkable

import casadi as ca
import numpy as np

from ..problem import Plan, PlannerProblem

#: The primal-dual result of a solve: ``{"w": ..., "lam_x": ..., "lam_g": ...}`` in the back
#: end's own layout (what its :meth:`Backend.shift_duals` takes).
Raw = dict


@runtime_checkable
class Backend(Protocol):
    """A solver back end for a :class:`~ltplan.problem.PlannerProblem`.

    Attributes: ``name`` (its registry name), ``problem``, ``options``, ``compiled`` (the
    :class:`~ltplan.codegen.CompiledLibrary` it loaded, or ``None``).
    """

    name: str
    problem: PlannerProblem
    compiled: object

    def solve(self, p: np.ndarray, guess_states: np.ndarray, guess_inputs: np.ndarray,
              bounds: tuple[np.ndarray, np.ndarray], duals: tuple[np.ndarray, np.ndarray] | None = None,
              ) -> tuple[Plan, Raw]:
        """Solve once from the guess (unscaled states with s relative to the ego, and inputs).

        ``p``: :meth:`PlannerProblem.parameters`; ``bounds``: :meth:`PlannerProblem.variable_bounds`
        (the problem's layout); ``duals``: multipliers in this back end's layout (already
        shifted), or ``None`` for a cold start. Returns the plan (states with relative s) and
        the raw primal-dual result. Never raises for a failed solve (``plan.success`` is False).
        """
        ...

    def shift_duals(self, lam_x: np.ndarray, lam_g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The multipliers of a raw result shifted by one stage, for the next step's warm start."""
        ...


def solve_nlp(solver: ca.Function, unpack, w0: np.ndarray, p: np.ndarray, x_bounds, g_bounds,
              duals: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[Plan, Raw]:
    """One call of an ``nlpsol`` ``solver`` from the (scaled) guess ``w0``, warm-started with the
    multipliers if given. Returns the :class:`Plan` (``unpack(w)`` gives its states and inputs;
    timed around the solver call alone) and the raw primal-dual result."""
    args = dict(x0=w0, p=p, lbx=x_bounds[0], ubx=x_bounds[1], lbg=g_bounds[0], ubg=g_bounds[1])
    if duals is not None:
        args.update(lam_x0=duals[0], lam_g0=duals[1])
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


def library_name(prefix: str, problem: PlannerProblem) -> str:
    """File-name stem of a compiled library: back end, model and horizon (the cache key is the
    hash of the generated code, so configurations that differ otherwise never collide)."""
    return f"ltplan_{prefix}{problem.config.model}_N{problem.N}"
