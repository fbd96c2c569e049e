"""Result types of the paper reproduction: what the runs produced, for findings, figures and report."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..scenario import Scenario
from ..simulation import SimLog
from ..vehicle import VehicleParams


@dataclass
class PlannerRun:
    """One run of experiment 2 or 3 (the planner drives its own model)."""

    experiment: str
    label: str
    model: str
    cg_factor: float
    horizon: int
    a_y_max_g: float | None
    vehicle: VehicleParams
    log: SimLog
    summary: dict
    csv: str


@dataclass
class ClosedLoopRun:
    """One run of experiment 5 (the 8-DOF vehicle follows the planner through the tracking NMPC)."""

    experiment: str
    planner_label: str
    model: str
    cg_factor: float
    horizon: int
    metrics: dict
    summary: dict
    csv: str
    log: SimLog
    #: per planner step, the planned path: (N+1) x 2 array of (s [m], y_e [m])
    planned_paths: list = field(default_factory=list)


@dataclass
class PaperResults:
    """Everything the findings, the figures and the report need.

    ``timing_repeats``: finding 5's repeated solve-time measurements at N = 13, run label ->
    mean solve time [ms] of each repeat (interleaved across the planners).
    """

    out_dir: Path
    quick: bool
    codegen: bool
    sine_steer: list[dict] = field(default_factory=list)        # experiment 1 rows
    sine_steer_results: list = field(default_factory=list)      # SineSteerResult objects
    runs: list[PlannerRun] = field(default_factory=list)        # experiments 2 and 3
    baseline: dict = field(default_factory=dict)                # paper-style solve times, if run
    timing_repeats: dict[str, list[float]] = field(default_factory=dict)
    closed_loop: list[ClosedLoopRun] = field(default_factory=list)
    closed_loop_constraints: str = "hard"                       # experiment 5's planners: hard or soft
    scenario: Scenario | None = None
    wall_time_s: float = 0.0
    compile_time_s: float = 0.0
    interrupted: bool = False

    def run(self, experiment: str, label: str) -> PlannerRun | None:
        return next((r for r in self.runs if r.experiment == experiment and r.label == label), None)
