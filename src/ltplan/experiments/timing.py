"""Solve times of the paper-style formulation (the ``opti`` back end) on the first steps of a run."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..config import SolverOptions
from ..planner import Planner
from ..scenario import Scenario
from ..simulation import simulate


def time_paper_style(scenario: Scenario, n_steps: int) -> dict:
    """Per-step solve times [ms] of the paper-style formulation (CasADi Opti, MX, IPOPT) on the
    first ``n_steps`` steps of ``scenario`` (its own receding-horizon loop, warm-started like
    ltplan's)."""
    planner = Planner(scenario.vehicle, scenario.planner, dataclasses.replace(scenario.solver, solver="opti"))
    short = dataclasses.replace(scenario, duration_s=n_steps * scenario.planner.ts_s)
    log = simulate(short, planner=planner)
    if log.interrupted:  # simulate keeps Ctrl-C / SIGTERM as a flag; pass it on
        raise KeyboardInterrupt
    times = log.column("solve_time")[1:] * 1e3 if log.n_steps > 1 else log.column("solve_time") * 1e3
    return {"steps": int(times.size), "mean_ms": float(times.mean()), "median_ms": float(np.median(times)),
            "p95_ms": float(np.percentile(times, 95)), "max_ms": float(times.max()),
            "first_ms": float(log.column("solve_time")[0] * 1e3)}
