"""Experiment 1 (paper Fig. 4): planner model against the 8-DOF model in a sine steer.

:func:`sine_steer_panels` decides what is shown (signals, display units, labels, NRMSE in the
titles) and is plain data; :func:`plot_sine_steer` only draws it. Display units: angles in deg,
yaw rate in deg/s, accelerations in m/s^2, loads in kN (the CSV files keep SI units).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..analysis.metrics import WHEELS
from ..analysis.sine_steer import SineSteerResult, peak_lat_acc_g
MODEL_LABELS = {"eight_dof": "8-DOF", "planner": "planner (double track)"}
#: Line style per model: the 8-DOF reference solid, the planner model dashed.
MODEL_STYLES = {"eight_dof": "-", "planner": "--"}
MODEL_COLORS = {"eight_dof": "tab:blue", "planner": "tab:orange"}
WHEEL_COLORS = {"fl": "tab:blue", "fr": "tab:red", "rl": "tab:green", "rr": "tab:purple"}
DEG = 180.0 / math.pi


@dataclass(frozen=True)
class Trace:
    """One line: y against the run's time, with its legend label (``""``: none) and style."""

    label: str
    y: np.ndarray
    linestyle: str = "-"
    color: str = "black"


@dataclass(frozen=True)
class Panel:
    """One subplot: title, y-axis label (with unit) and its traces."""

    title: str
    ylabel: str
    traces: list[Trace] = field(default_factory=list)


def _pct(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{100 * x:.1f} %"


def _model_traces(result: SineSteerResult, key: str, scale: float = 1.0) -> list[Trace]:
    data = {"eight_dof": result.eight_dof, "planner": result.planner}
    return [Trace(MODEL_LABELS[m], np.asarray(data[m][key]) * scale, MODEL_STYLES[m], MODEL_COLORS[m])
            for m in ("eight_dof", "planner")]


def sine_steer_title(result: SineSteerResult) -> str:
    g8, gp = peak_lat_acc_g(result)
    return (f"{result.vehicle}: {result.frequency_hz:g} Hz sine steer at {result.speed_mps:g} m/s, "
            f"A = {result.amplitude_rad:.4f} rad ({result.amplitude_rad * DEG:.2f} deg), "
            f"peak lateral acceleration {g8:.3f} g (8-DOF) / {gp:.3f} g (planner)")


def sine_steer_panels(result: SineSteerResult) -> list[Panel]:
    """The six panels of the figure, in reading order (2 rows x 3 columns)."""
    nr = result.nrmse
    loads = []
    for m in ("eight_dof", "planner"):
        fz = np.asarray((result.eight_dof if m == "eight_dof" else result.planner)["Fz"])
        for j, w in enumerate(WHEELS):
            # one legend entry per wheel (colour); the line style tells the model
            label = w if m == "eight_dof" else ""
            loads.append(Trace(label, fz[:, j] / 1000.0, MODEL_STYLES[m], WHEEL_COLORS[w]))
    return [
        Panel("Road-wheel steering angle (input to both)", "delta [deg]",
              [Trace("delta", np.asarray(result.delta) * DEG, "-", "black")]),
        Panel(f"Yaw rate (NRMSE {_pct(nr.get('yaw_rate', math.nan))})", "yaw rate [deg/s]",
              _model_traces(result, "yaw_rate", DEG)),
        Panel(f"Lateral acceleration (NRMSE {_pct(nr.get('lat_acc', math.nan))})", "a_y [m/s^2]",
              _model_traces(result, "lat_acc")),
        Panel(f"Lateral velocity (NRMSE {_pct(nr.get('v_y', math.nan))})", "v_y [m/s]",
              _model_traces(result, "v_y")),
        Panel("Roll angle (planner: steady state)", "roll [deg]", _model_traces(result, "roll", DEG)),
        Panel("Vertical wheel loads (8-DOF solid, planner dashed)", "Fz [kN]", loads),
    ]


# -- drawing ---------------------------------------------------------------------------------

def plot_sine_steer(result: SineSteerResult, path: str | Path, dpi: int = 120) -> Path:
    """Write the Fig. 4-style PNG of one sine-steer run to ``path`` (parent dirs created)."""
    import matplotlib.pyplot as plt

    panels = sine_steer_panels(result)
    t = np.asarray(result.t)
    fig, axes = plt.subplots(2, 3, figsize=(15, 8), sharex=True, layout="constrained")
    try:
        for ax, panel in zip(axes.flat, panels):
            for tr in panel.traces:
                ax.plot(t, tr.y, linestyle=tr.linestyle, color=tr.color, label=tr.label or "_nolegend_",
                        linewidth=1.4)
            ax.set_title(panel.title, fontsize=10)
            ax.set_ylabel(panel.ylabel)
            ax.grid(True, alpha=0.3)
            n_labels = sum(bool(tr.label) for tr in panel.traces)
            ax.legend(fontsize=8, ncol=n_labels if n_labels > 2 else 1, loc="best")
        for ax in axes[-1]:
            ax.set_xlabel("time t [s]")
        fig.suptitle(sine_steer_title(result) + "\n8-DOF solid, planner model dashed; "
                     "NRMSE = RMS(planner - 8-DOF) / RMS(8-DOF)", fontsize=11)
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=dpi)
    finally:
        plt.close(fig)
    return path
