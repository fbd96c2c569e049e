"""Short real runs written to a folder, shared by the viewer and plan-log tests."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from ltplan.planlog import plans_path
from ltplan.runner import run_to_dir
from ltplan.scenario import load_scenario


def make_run(out: Path, scenario: str = "paper", model: str = "particle", duration: float = 3.0,
             horizon: int = 10, label: str | None = None, side: bool = True, s0: float | None = None):
    """A run of the built-in ``scenario`` into ``out`` as ``ltplan run`` writes it (CSV, summary,
    plan side file; without the side file if ``side`` is false). Returns ``(csv, log, scenario)``."""
    sc = load_scenario(scenario)
    sc = dataclasses.replace(sc, duration_s=duration, **({} if s0 is None else {"ego_s0_m": s0}))
    sc = sc.with_planner(model=model, horizon=horizon)
    res = run_to_dir(sc, out, label or f"{scenario}_{model}", plots=False)
    if not side:
        plans_path(res.csv_path).unlink()
    return res.csv_path, res.log, sc
