"""The paper-reproduction report: ``report.md``, a self-contained ``report.html`` and ``summary.json``.

The report is built once as a list of blocks (:mod:`.content`) and rendered twice, to Markdown
and to HTML (:mod:`.render`), so the two never disagree. ``summary.json`` holds the numbers behind
every claim of the report.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
from pathlib import Path

import casadi
import numpy as np

from .. import __version__
from ..constants import G
from ..experiments.closed_loop import verdict as closed_loop_verdict
from ..experiments.design import CRITERIA, EXPERIMENTS, PAPER_TABLE1, PLANNER_RUNS
from ..experiments.findings import check_findings, manoeuvre_window
from ..experiments.results import PaperResults
from ..experiments.timing import timing_table
from ..plots.paper import (plot_fig4, plot_lateral_acceleration, plot_load_transfer, plot_planned_vs_driven,
                           plot_planner_states)
from .content import build_blocks, parameter_rows
from .render import Block, to_html, to_markdown

__all__ = ["Block", "build_blocks", "draw_figures", "machine_description", "parameter_rows", "to_html",
           "to_markdown", "write_report"]


def machine_description() -> dict:
    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "platform": platform.platform(),
            "python": platform.python_version(), "casadi": casadi.__version__, "numpy": np.__version__}


def _json_default(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, Path):
        return str(x)
    raise TypeError(type(x))


def draw_figures(res: PaperResults) -> dict[str, str]:
    """Draw every figure of the report into ``res.out_dir``: key -> path."""
    out = res.out_dir
    figures: dict[str, str] = {}
    if res.sine_steer_results:
        figures["fig4"] = str(out / "fig4_sine_steer.png")
        plot_fig4(res.sine_steer_results, Path(figures["fig4"]))
    window = manoeuvre_window(res.scenario) if res.scenario is not None else None
    for exp, horizon, ay in EXPERIMENTS:
        runs = [r for r in res.runs if r.experiment == exp]
        states, loads = ("fig7", "fig8") if exp == "exp2" else ("fig9", "fig10")
        cond = f"N = {horizon}" + (f", |a_y| <= {ay:g} g" if ay else "")
        if runs:
            figures[states] = str(out / f"{states}_planner_states_N{horizon}.png")
            plot_planner_states(runs, res.scenario, Path(figures[states]), f"Fig. {states[3:]}: planner states, {cond}")
        if runs and exp == "exp3":
            figures["fig_lat_acc_N13"] = str(out / f"lateral_acceleration_N{horizon}.png")
            plot_lateral_acceleration(runs, Path(figures["fig_lat_acc_N13"]),
                                      f"Lateral acceleration in the evasive manoeuvre, {cond}", window)
        new = [r for r in runs if r.model == "double_track"]
        if new:
            figures[loads] = str(out / f"{loads}_load_transfer_N{horizon}.png")
            plot_load_transfer(new, Path(figures[loads]), f"Fig. {loads[3:]}: new planner, {cond}", window)
    for horizon in sorted({r.horizon for r in res.closed_loop}, reverse=True):
        runs = [r for r in res.closed_loop if r.horizon == horizon]
        key = f"fig_exp5_N{horizon}"
        figures[key] = str(out / f"exp5_planned_vs_driven_N{horizon}.png")
        plot_planned_vs_driven(runs, res.scenario, Path(figures[key]),
                               f"Experiment 5: driven paths and earlier plans in closed loop, N = {horizon}", window)
    return figures


def write_report(res: PaperResults, command: str = "ltplan paper") -> dict:
    """Draw the figures and write report.md, report.html and summary.json into ``res.out_dir``.

    Returns the summary (also written as ``summary.json``).
    """
    out = res.out_dir
    figures = draw_figures(res)
    closed = closed_loop_verdict(res.closed_loop) if res.closed_loop else None
    findings = check_findings(res)
    timing = timing_table(res.runs, res.baseline)
    machine = machine_description()
    from ..viewer.paper import write_paper_viewers

    viewers = write_paper_viewers(res)
    blocks = build_blocks(res, findings, timing, figures, machine, command, closed)
    if viewers:  # after the title and the introduction
        blocks[2:2] = [Block("h2", "Interactive viewers"),
                       Block("p", "Each page animates the runs of one experiment on a shared time slider "
                                  "(open it in a browser; it needs no server or internet)."),
                       *(Block("link", title, path=str(p)) for title, p in viewers)]
    (out / "report.md").write_text(to_markdown(blocks), encoding="utf-8")
    (out / "report.html").write_text(to_html(blocks, out), encoding="utf-8")
    summary = {
        "ltplan_version": __version__, "created": _dt.datetime.now().isoformat(timespec="seconds"),
        "command": command, "quick": res.quick, "interrupted": res.interrupted, "codegen": res.codegen,
        "wall_time_s": res.wall_time_s, "compile_time_s": res.compile_time_s, "machine": machine,
        "experiment1": res.sine_steer,
        "runs": [dict(experiment=r.experiment, label=r.label, model=r.model, cg_factor=r.cg_factor,
                      horizon=r.horizon, a_y_max_g=r.a_y_max_g, csv=r.csv, **{"summary": r.summary}) for r in res.runs],
        "findings": findings, "timing": timing, "timing_repeats_ms": res.timing_repeats,
        "experiment5": None if closed is None else {
            "verdict": closed, "constraints": res.closed_loop_constraints, "runs": [dict(label=r.planner_label, model=r.model, cg_factor=r.cg_factor,
                                             horizon=r.horizon, metrics=r.metrics, outcome=r.summary["outcome"],
                                             csv=r.csv) for r in res.closed_loop]}, "paper_table1_s": {f"{m}_N{n}": v for (m, n), v in PAPER_TABLE1.items()},
        "criteria": CRITERIA, "parameters": [dict(zip(("parameter", "value", "unit", "source"), r))
                                             for r in parameter_rows(res)],
        "figures": {k: Path(v).name for k, v in figures.items()},
        "planned_runs": [dict(experiment=e, horizon=n, a_y_max_g=a, label=lab) for e, n, a in EXPERIMENTS
                         for lab, _, _ in PLANNER_RUNS],
        "g": G,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_json_default) + "\n", encoding="utf-8")
    return summary
