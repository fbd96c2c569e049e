"""The scenario suite: built-in scenarios with the outcome a correct planner reaches on each.

The suite's files ship in ``ltplan/data/suite/*.toml`` (scenario files as ``ltplan run`` reads
them, README "Scenario files"); each names its ``category`` and its ``expected`` outcome in its
``[scenario]`` table:

- ``pass``: the ego drives on without collision (outcome ``completed``, ``goal reached`` or
  ``end of road``) and every body corner stays on the road;
- ``stop``: the ego stops without collision (outcome ``stopped: no collision-free plan``).

:func:`run_case` runs one scenario through one planner (model, horizon) into a folder (the CSV
log, plan file and summary of :func:`ltplan.runner.run_to_dir`) and returns one row of the
suite's table (:data:`COLUMNS`); :func:`verdict` says whether the run met the expectation.
``ltplan suite`` (:mod:`ltplan.cli.suite`) runs the whole suite for every planner.
"""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path

from ..errors import InputError

#: The table's columns: key -> (header, unit or "").
COLUMNS = {
    "scenario": ("scenario", ""), "planner": ("planner", ""), "horizon": ("N", ""),
    "expected": ("expected", ""), "outcome": ("outcome", ""), "met": ("met", ""),
    "collision": ("collision", ""), "min_clearance_m": ("min clear.", "m"),
    "min_road_margin_m": ("road margin", "m"), "min_wheel_load_N": ("min Fz", "N"),
    "wheel_lift": ("wheel lift", ""), "budget_overruns": ("overruns", ""), "fallbacks": ("fallbacks", ""),
    "solve_ms_median": ("solve med", "ms"), "solve_ms_p95": ("p95", "ms"), "solve_ms_max": ("max", "ms"),
    "step_ms_max": ("max step", "ms"), "min_speed_pct": ("min v", "%"),
}


def suite_dir() -> Path:
    """The folder of the built-in suite files."""
    return Path(str(resources.files("ltplan") / "data" / "suite"))


def suite_files(names: list[str] | None = None) -> list[Path]:
    """The suite's scenario files, sorted by name; ``names`` picks some (unknown names are an
    :class:`~ltplan.errors.InputError` naming ``--scenarios``)."""
    files = sorted(suite_dir().glob("*.toml"))
    if not names:
        return files
    by_name = {p.stem: p for p in files}
    unknown = [n for n in names if n not in by_name]
    if unknown:
        raise InputError("--scenarios", "", f"unknown suite scenario(s) {', '.join(unknown)}; "
                         f"the suite has: {', '.join(by_name)}")
    return [by_name[n] for n in names]


def verdict(expected: str, summary: dict) -> tuple[bool, str]:
    """``(met, why)``: whether a run with ``summary`` met ``expected`` (``pass``/``stop``), and
    a short reason when it did not ("" when it did)."""
    from ..simulation import OUTCOME_STOPPED, OUTCOMES_OK

    outcome = summary.get("outcome", "")
    if summary.get("collision"):
        return False, "collision"
    if expected == "pass":
        if outcome not in OUTCOMES_OK:
            return False, f"expected to pass, {outcome}"
        if not summary.get("within_road", False):
            return False, "left the road"
        return True, ""
    if expected == "stop":
        return (True, "") if outcome == OUTCOME_STOPPED else (False, f"expected a stop, {outcome}")
    return False, f"no expectation ({expected!r})"


def run_case(path: Path, model: str, horizon: int, out_dir: Path, progress=None, planner_changes: dict | None = None,
             **solver_changes) -> dict:
    """Run the suite scenario ``path`` through planner ``model`` with ``horizon`` into ``out_dir``
    (CSV, plan file, summary; no plots) and return its table row (keys of :data:`COLUMNS`, plus
    ``why``, ``csv``, ``summary`` and ``wall_s``). ``planner_changes``: PlannerConfig fields,
    e.g. ``{"constraints": "soft"}``; ``solver_changes``: e.g. ``codegen=True``."""
    import time

    from ..runner import build_planner, run_label, run_to_dir
    from ..scenario import load_scenario

    t0 = time.perf_counter()
    scenario = load_scenario(path).with_planner(model=model, horizon=horizon, **(planner_changes or {}))
    planner = build_planner(scenario, **solver_changes)
    label = run_label(scenario, planner.vehicle)
    result = run_to_dir(scenario, out_dir, label, progress=progress, plots=False, planner=planner)
    sm = result.summary
    met, why = verdict(scenario.expected, sm)
    loads = [sm[k] for k in ("min_wheel_load_N", "planned_min_wheel_load_N") if sm.get(k) is not None]
    st, step = sm.get("solve_time_ms", {}), sm.get("step_time_ms", {})
    counts = sm.get("fallback_counts", {})
    return {
        "scenario": scenario.name, "planner": model, "horizon": horizon, "expected": scenario.expected,
        "category": scenario.category, "outcome": sm["outcome"], "met": met, "why": why,
        "collision": bool(sm.get("collision")),
        "min_clearance_m": min(sm.get("min_clearance_m") or [math.inf]),
        "min_road_margin_m": sm.get("min_road_margin_m", math.nan),
        "min_wheel_load_N": min(loads) if loads else None,
        "wheel_lift": (sm.get("wheel_lift_steps", 0) + sm.get("planned_wheel_lift_steps", 0)) if loads else None,
        "budget_overruns": sm.get("budget_overrun_steps", 0),
        "fallbacks": sum(counts.values()),
        "solve_ms_median": st.get("median"), "solve_ms_p95": st.get("p95"), "solve_ms_max": st.get("max"),
        "step_ms_max": step.get("max"), "step_budget_ms": 1e3 * planner.budget_s,
        "ts_ms": 1e3 * scenario.planner.ts_s,
        "min_speed_pct": 100.0 * sm.get("min_speed_fraction_of_reference", math.nan),
        "csv": str(result.csv_path), "summary": sm, "wall_s": time.perf_counter() - t0,
    }


def _cell(key: str, value) -> str | float | int:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    if isinstance(value, bool):
        return {"met": ("yes", "NO"), "collision": ("YES", "no")}.get(key, ("yes", "no"))[0 if value else 1]
    if key == "min_wheel_load_N":
        return f"{value:.0f}"
    if key.endswith("_ms_median") or key.endswith("_p95") or key.endswith("_max") or key == "step_ms_max":
        return f"{value:.1f}"
    if key in ("min_clearance_m", "min_road_margin_m"):
        return f"{value:.2f}"
    if key == "min_speed_pct":
        return f"{value:.0f}"
    return value


def table_rows(rows: list[dict]) -> tuple[list[str], list[list]]:
    """Headers (with units) and cells of the suite table for ``rows`` of :func:`run_case`."""
    headers = [h + (f" [{u}]" if u else "") for h, u in COLUMNS.values()]
    cells = [[_cell(k, r.get(k)) for k in COLUMNS] + [r.get("why", "")] for r in rows]
    return headers + ["why not met"], cells


def totals(rows: list[dict]) -> dict:
    """Counts over the rows per planner and horizon: runs, met, collisions, wheel lift, runs with
    a step over 2 T_s."""
    out: dict[str, dict] = {}
    for r in rows:
        key = f"{r['planner']} N={r['horizon']}"
        t = out.setdefault(key, {"runs": 0, "met": 0, "collisions": 0, "wheel_lift_runs": 0, "over_2ts_runs": 0})
        t["runs"] += 1
        t["met"] += bool(r["met"])
        t["collisions"] += bool(r["collision"])
        t["wheel_lift_runs"] += bool(r.get("wheel_lift"))
        t["over_2ts_runs"] += bool(r.get("step_ms_max") is not None and r["step_ms_max"] > 2 * r["ts_ms"])
    return out
