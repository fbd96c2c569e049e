"""Experiment 1 (paper Fig. 4) as one procedure: amplitudes, runs, goals, files and JSON summary.

``ltplan validate`` and ``ltplan paper`` both run experiment 1 through :func:`run_validation`.
By default two amplitudes are run, each found so that the planner model's peak lateral
acceleration meets a g target (:data:`DEFAULT_TARGETS`): one in the linear range (yaw-rate NRMSE
goal :data:`GOAL_LINEAR`) and one near the limit (goal :data:`GOAL_LIMIT`). An amplitude given
directly counts as linear range if the 8-DOF model's peak is below :data:`LINEAR_RANGE_MAX_G`.
The numbers are in :mod:`ltplan.experiments.design`.

NRMSE = RMS(planner - 8-DOF) / RMS(8-DOF) over the whole run (:func:`ltplan.analysis.metrics.nrmse`).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

from .. import __version__
from ..analysis.sine_steer import SineSteerResult, peak_lat_acc_g
from ..constants import G
from ..csvlog import write_csv
from ..plots.validation import plot_sine_steer
from ..vehicle import VehicleParams
from .design import (DEFAULT_TARGETS, DT_S, FREQUENCY_HZ, GOAL_LIMIT, GOAL_LINEAR, LINEAR_RANGE_MAX_G, PERIODS,
                     SETTLE_S, SPEED_MPS, TARGET_TOLERANCE)
from .sine_steer import amplitude_for_peak, run_sine_steer, sine_steer_columns

NRMSE_DEFINITION = ("NRMSE = RMS(planner - 8dof) / RMS(8dof), over the whole run (the sine periods and the "
                    "straight-ahead settle), one sample every dt_s")


@dataclass(frozen=True)
class Manoeuvre:
    """The sine steer's settings (SI units)."""

    speed_mps: float = SPEED_MPS
    frequency_hz: float = FREQUENCY_HZ
    periods: int = PERIODS
    settle_s: float = SETTLE_S
    dt_s: float = DT_S

    @property
    def duration_s(self) -> float:
        return self.periods / self.frequency_hz + self.settle_s


@dataclass(frozen=True)
class PlannedRun:
    """One run to make: a g target (``role`` small/large) or a given amplitude (``role`` given)."""

    label: str
    role: str
    target_g: float | None = None
    amplitude_rad: float | None = None


@dataclass
class ValidationRun:
    """The outcome of one run (``failed``: the integrator failed; ``error`` says why)."""

    label: str
    role: str
    target_g: float | None
    amplitude_rad: float
    failed: bool = False
    error: str = ""
    amplitude_capped_at_max_steer: bool = False
    target_reached: bool | None = None
    peak_lat_acc_g_8dof: float = math.nan
    peak_lat_acc_g_planner: float = math.nan
    nrmse_yaw_rate: float = math.nan
    nrmse_lat_acc: float = math.nan
    nrmse_v_y: float = math.nan
    goal_nrmse_yaw_rate: float = math.nan
    goal_met: bool = False
    csv: str = ""
    png: str = ""
    run_time_s: float = 0.0
    result: SineSteerResult | None = None

    def row(self) -> dict:
        """The JSON row (no time histories; non-finite numbers as None)."""
        data = asdict(self)
        data.pop("result")
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in data.items()}


def default_plan(small_g: float = DEFAULT_TARGETS[0][1], large_g: float = DEFAULT_TARGETS[1][1],
                 quick: bool = False) -> list[PlannedRun]:
    """The two g-target runs (``quick``: the small one only)."""
    plan = [PlannedRun("small", "small", target_g=small_g), PlannedRun("large", "large", target_g=large_g)]
    return plan[:1] if quick else plan


def amplitude_plan(amplitudes: list[float]) -> list[PlannedRun]:
    """Runs at given amplitudes [rad], labelled ``A0.0200`` (duplicates numbered)."""
    taken: set[str] = set()
    plan = []
    for a in amplitudes:
        label = f"A{a:.4f}" if a >= 1e-3 else f"A{a:.3g}"
        base, k = label, 2
        while label in taken:
            label, k = f"{base}_{k}", k + 1
        taken.add(label)
        plan.append(PlannedRun(label, "given", amplitude_rad=a))
    return plan


def goal_for(role: str, peak_8dof_g: float) -> float:
    """The yaw-rate NRMSE goal of a run: small -> linear, large -> limit, given -> by its 8-DOF peak."""
    if role == "small":
        return GOAL_LINEAR
    if role == "large":
        return GOAL_LIMIT
    return GOAL_LINEAR if peak_8dof_g < LINEAR_RANGE_MAX_G else GOAL_LIMIT


Progress = Callable[[str, str], None]


def run_validation(vehicle: VehicleParams, plan: list[PlannedRun], out_dir: Path, manoeuvre: Manoeuvre = Manoeuvre(),
                   prefix: str = "sine_steer_", plots: bool = True,
                   progress: Progress = lambda text, end="\n": None) -> list[ValidationRun]:
    """Run ``plan`` on ``vehicle``: per run ``<prefix><label>.csv`` (SI units) and, with ``plots``,
    ``<prefix><label>.png`` into ``out_dir``. ``progress(text, end)`` reports as it goes."""
    runs: list[ValidationRun] = []
    for i, item in enumerate(plan, 1):
        what = (f"{item.role} amplitude ({item.target_g:g} g target)" if item.target_g is not None
                else f"amplitude {item.label}")
        progress(f"[{i}/{len(plan)}] {what}: ", "")
        t0 = time.perf_counter()
        a, capped = item.amplitude_rad, False
        try:
            if a is None:
                a = amplitude_for_peak(vehicle, item.target_g, manoeuvre.frequency_hz, manoeuvre.speed_mps)
                capped = a >= vehicle.max_steer_rad * (1 - 1e-9)
            progress(f"A = {a:.4f} rad ({math.degrees(a):.2f} deg) ... ", "")
            result = run_sine_steer(vehicle, a, frequency_hz=manoeuvre.frequency_hz, speed_mps=manoeuvre.speed_mps,
                                    periods=manoeuvre.periods, settle_s=manoeuvre.settle_s, dt_s=manoeuvre.dt_s)
        except RuntimeError as exc:  # integrator failure (CasADi raises RuntimeError)
            reason = " ".join(str(exc).split())[:300]
            progress(f"FAILED after {time.perf_counter() - t0:.1f} s: {reason}", "\n")
            runs.append(ValidationRun(item.label, item.role, item.target_g, math.nan if a is None else a,
                                      failed=True, error=reason))
            continue
        run = evaluate(item, a, capped, result)
        run.csv = f"{prefix}{item.label}.csv"
        write_csv(out_dir / run.csv, *sine_steer_columns(result))
        if plots:
            run.png = f"{prefix}{item.label}.png"
            plot_sine_steer(result, out_dir / run.png)
        run.run_time_s = time.perf_counter() - t0
        progress(f"done in {run.run_time_s:.1f} s", "\n")
        if run.target_reached is False:
            why = (f"A is capped at the steering limit {vehicle.max_steer_rad:g} rad" if capped
                   else "the amplitude search did not converge")
            progress(f"      note: {item.target_g:g} g target not reached (planner peak "
                     f"{run.peak_lat_acc_g_planner:.3f} g): {why}", "\n")
        runs.append(run)
    return runs


def evaluate(item: PlannedRun, amplitude_rad: float, capped: bool, result: SineSteerResult) -> ValidationRun:
    """Peaks, NRMSE, target and goal of one finished run."""
    g8, gp = peak_lat_acc_g(result)
    reached = None if item.target_g is None else abs(gp - item.target_g) <= TARGET_TOLERANCE * item.target_g
    goal = goal_for(item.role, g8)
    e_r = result.nrmse.get("yaw_rate", math.nan)
    return ValidationRun(item.label, item.role, item.target_g, amplitude_rad, amplitude_capped_at_max_steer=capped,
                         target_reached=reached, peak_lat_acc_g_8dof=g8, peak_lat_acc_g_planner=gp,
                         nrmse_yaw_rate=e_r, nrmse_lat_acc=result.nrmse.get("lat_acc", math.nan),
                         nrmse_v_y=result.nrmse.get("v_y", math.nan), goal_nrmse_yaw_rate=goal,
                         goal_met=bool(math.isfinite(e_r) and e_r <= goal), result=result)


def summary(vehicle: VehicleParams, cg_height_factor: float, manoeuvre: Manoeuvre, runs: list[ValidationRun]) -> dict:
    """The ``validate_summary.json`` document: settings, definitions and one row per run."""
    return {
        "experiment": "Experiment 1 (paper Fig. 4): double-track planner model vs 8-DOF model, sine steer",
        "ltplan_version": __version__,
        "vehicle": vehicle.name,
        "vehicle_description": vehicle.description,
        "vehicle_source_file": vehicle.source_file,
        "cg_height_factor": cg_height_factor,
        "speed_mps": manoeuvre.speed_mps,
        "frequency_hz": manoeuvre.frequency_hz,
        "periods": manoeuvre.periods,
        "settle_s": manoeuvre.settle_s,
        "dt_s": manoeuvre.dt_s,
        "max_steer_rad": vehicle.max_steer_rad,
        "definitions": {
            "nrmse": NRMSE_DEFINITION,
            "peak_lat_acc_g": f"max |lateral acceleration| over the run / G (G = {G:g} m/s^2), per model",
            "amplitude": "road-wheel angle amplitude A of delta(t) = A sin(2 pi f t) [rad]",
            "target_g": "peak lateral acceleration target of the planner model used to choose A "
                        "(null when A was given with --amplitudes)",
            "target_reached": f"planner peak within {TARGET_TOLERANCE:.0%} of target_g (null without a target)",
            "goal_nrmse_yaw_rate": f"yaw-rate NRMSE goal: {GOAL_LINEAR} for the small (linear-range) amplitude, "
                                   f"{GOAL_LIMIT} for the large; a given amplitude counts as small if its "
                                   f"8-DOF peak is below {LINEAR_RANGE_MAX_G} g",
            "F_X": "total longitudinal force of the speed controller (8-DOF: split into wheel torques "
                   "by static axle load)",
        },
        "runs": [r.row() for r in runs],
        "all_goals_met": bool(runs) and all(r.goal_met for r in runs),
    }


def write_summary(path: Path, data: dict) -> Path:
    path.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    return path
