"""Experiment 4 and finding 5: solve times, the paper-style baseline, and repeated measurements.

- :func:`time_paper_style`: per-step solve times of the paper-style formulation (CasADi Opti,
  MX, no expand, no code generation) on the first steps of a scenario;
- :func:`interleaved_timing`: mean solve time per planner, measured ``repeats`` times with the
  planners interleaved (every planner once per repeat, the order rotated), so that a slow spell
  of the machine affects every planner alike rather than one of them;
- :func:`timing_table`: per planner and horizon, ltplan's solve times beside the paper's Table 1.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np

from ..runner import build_planner
from ..simulation import simulate
from .design import EXPERIMENTS, PAPER_TABLE1


def time_paper_style(scenario, n_steps: int) -> dict:
    """Per-step solve times [ms] of the paper-style formulation (the ``opti`` back end) on the
    first ``n_steps`` steps of ``scenario`` (its own receding-horizon loop, warm-started like
    ltplan's)."""
    planner = build_planner(scenario, solver="opti", codegen=False)
    short = dataclasses.replace(scenario, duration_s=n_steps * scenario.planner.ts_s)
    log = simulate(short, planner)
    if log.interrupted:  # simulate keeps Ctrl-C / SIGTERM as a flag; pass it on
        raise KeyboardInterrupt
    times = log.column("solve_time")[1:] * 1e3 if log.n_steps > 1 else log.column("solve_time") * 1e3
    return {"steps": int(times.size), "mean_ms": float(times.mean()), "median_ms": float(np.median(times)),
            "p95_ms": float(np.percentile(times, 95)), "max_ms": float(times.max()),
            "first_ms": float(log.column("solve_time")[0] * 1e3)}


def mean_solve_ms(planner, scenario) -> float:
    """Mean solve time [ms] of one pass of ``scenario`` with ``planner``, started cold."""
    planner.reset()
    log = simulate(scenario, planner)
    if log.interrupted:
        raise KeyboardInterrupt
    return float(np.mean(log.column("solve_time"))) * 1e3


def interleaved_timing(entries: dict[str, tuple], repeats: int,
                       check: Callable[[], None] = lambda: None) -> dict[str, list[float]]:
    """``{label: [mean solve time of repeat 1, ...]}`` [ms] for ``entries = {label: (planner,
    scenario)}``: ``repeats`` rounds, each running every entry once; round ``k`` starts
    at entry ``k`` (mod the number of entries). ``check`` is called between passes (interrupts)."""
    labels = list(entries)
    out: dict[str, list[float]] = {label: [] for label in labels}
    for k in range(repeats):
        for i in range(len(labels)):
            label = labels[(k + i) % len(labels)]
            check()
            out[label].append(mean_solve_ms(*entries[label]))
    return out


def timing_table(runs: list, baseline: dict) -> list[dict]:
    """Experiment 4: per planner and horizon, ltplan's solve times beside the paper's Table 1.

    ``runs``: :class:`~ltplan.experiments.results.PlannerRun` objects; ``baseline``: paper-style
    times keyed ``(model, horizon, cg_factor)`` (:func:`time_paper_style`).
    """
    rows = []
    for exp, horizon, _ in EXPERIMENTS:
        for model in ("particle", "kinematic", "double_track"):
            chosen = [r for r in runs if r.experiment == exp and r.model == model]
            if not chosen:
                continue
            times = np.concatenate([r.log.column("solve_time") for r in chosen]) * 1e3
            row = dict(planner=model, horizon=horizon, runs=len(chosen), steps=int(times.size),
                       mean_ms=float(times.mean()), median_ms=float(np.median(times)),
                       p95_ms=float(np.percentile(times, 95)), max_ms=float(times.max()),
                       paper_mean_ms=1e3 * PAPER_TABLE1[(model, horizon)],
                       converged_pct=100.0 * float(np.mean([r.summary["non_converged_steps"] == 0 for r in chosen])))
            row["speedup_vs_paper"] = row["paper_mean_ms"] / row["mean_ms"]
            base = [v for (m, n, _), v in baseline.items() if m == model and n == horizon]
            if base:
                row["paper_style_mean_ms"] = float(np.mean([b["mean_ms"] for b in base]))
                row["paper_style_median_ms"] = float(np.mean([b["median_ms"] for b in base]))
                row["paper_style_ratio"] = row["paper_style_mean_ms"] / row["mean_ms"]
            rows.append(row)
    return rows
