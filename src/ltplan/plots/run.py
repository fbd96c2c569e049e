"""Plots of one receding-horizon run, drawn from a :class:`~ltplan.simulation.SimLog`.

Display units: angles and steering in deg, yaw rate in deg/s (the CSV keeps SI units). On a long
road the trajectory plot is windowed around the manoeuvres (:func:`ltplan.analysis.metrics.passing_window`).
Plans (the planner's predicted paths, drawn every second) are given as arrays of (s, y_e).
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Polygon

from ..analysis.labels import planner_display_name
from ..analysis.metrics import passing_window, plans_every
from ..obstacles import footprint
from ..road import Road

DEG = 180.0 / math.pi


def _road_box(road: Road, s_range: tuple[float, float], edges: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """x and y [m] of both road edges over ``s_range``: the extent of the road in the window."""
    s = np.linspace(s_range[0], s_range[1], 200)
    pts = [road.to_cartesian(s, np.full_like(s, y_e)) for y_e in edges]
    return np.concatenate([np.asarray(p[0]) for p in pts]), np.concatenate([np.asarray(p[1]) for p in pts])


def _road_lines(ax, road: Road, s_range: tuple[float, float], edges: tuple[float, float], lane_centre: float) -> None:
    s = np.linspace(s_range[0], s_range[1], 400)
    for y_e, style in ((edges[0], "k-"), (edges[1], "k-"), (lane_centre, "k:")):
        x, y = road.to_cartesian(s, np.full_like(s, y_e))
        ax.plot(x, y, style, lw=0.8)
    if edges[1] - edges[0] > 5.0:  # lane divider of a two-lane road
        mid = 0.5 * (edges[0] + edges[1])
        x, y = road.to_cartesian(s, np.full_like(s, mid))
        ax.plot(x, y, "k--", lw=0.6)


def plot_trajectory(log, road: Road, vehicle, path: Path, edges: tuple[float, float], lane_centre: float,
                    obstacle_sizes: list[tuple[float, float]], n_snapshots: int = 5,
                    plans: list[np.ndarray] | None = None, ts_s: float = 0.1) -> None:
    """Ego path in x/y with ego and obstacles drawn to scale at ``n_snapshots`` instants, windowed
    around the manoeuvres; ``plans`` (per step, (s, y_e) arrays) drawn dashed every second."""
    s = log.column("s")
    window = passing_window(log, len(obstacle_sizes)) or (float(s[0]), float(s[-1]))
    inside = np.flatnonzero((s >= window[0]) & (s <= window[1]))
    inside = inside if inside.size else np.arange(log.n_steps)
    x_all, y_all = log.column("x"), log.column("y")
    xw, yw = x_all[inside], y_all[inside]
    bx, by = _road_box(road, window, edges)
    bx, by = np.concatenate([bx, xw]), np.concatenate([by, yw])
    x_lim, y_lim = (bx.min() - 5.0, bx.max() + 5.0), (by.min() - 3.0, by.max() + 3.0)
    ratio = (y_lim[1] - y_lim[0]) / (x_lim[1] - x_lim[0])
    stretched = ratio < 0.08  # a long straight: equal axes would flatten it
    fig, ax = plt.subplots(figsize=(12, 1.8 + 10.5 * (0.3 if stretched else min(ratio, 0.8))))
    _road_lines(ax, road, (window[0] - 5.0, window[1] + 5.0), edges, lane_centre)
    name = planner_display_name(log.planner)
    ax.plot(xw, yw, "b-", lw=1.4, label=f"ego ({name} planner)")
    shown = [k for k in plans_every(len(plans or []), ts_s) if inside[0] <= k <= inside[-1]]
    for n, k in enumerate(shown):
        keep = plans[k][:, 0] <= window[1]
        px, py = road.to_cartesian(plans[k][keep, 0], plans[k][keep, 1])
        ax.plot(px, py, "--", color="tab:orange", lw=1.0, label="plans made every 1 s" if n == 0 else None)
    idx = np.linspace(inside[0], inside[-1], n_snapshots + 2).astype(int)[1:-1]
    colours = plt.cm.viridis(np.linspace(0, 0.9, len(idx)))
    for c, k in zip(colours, idx):
        r = log.rows[k]
        ego = footprint(r["s"], r["y_e"], vehicle.length_m, vehicle.width_m, road, r["psi_e"])
        ax.add_patch(Polygon(ego, closed=True, fc=c, ec="k", alpha=0.8))
        ax.annotate(f"{r['t']:.1f} s", ego.mean(axis=0), fontsize=8, ha="center", va="bottom",
                    xytext=(0, 8), textcoords="offset points")
        for j, (length, width) in enumerate(obstacle_sizes):
            box = footprint(r[f"obs{j}_s"], r[f"obs{j}_y_e"], length, width, road)
            ax.add_patch(Polygon(box, closed=True, fc=c, ec="r", hatch="//", alpha=0.5))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{log.scenario}: {name} planner, N = {log.horizon}, {log.vehicle}, s = {window[0]:.0f} to "
                 f"{window[1]:.0f} m (obstacles hatched, same colour = same instant)", fontsize=10)
    ax.set_xlim(*x_lim)
    ax.set_ylim(*y_lim)
    if stretched:  # shapes keep their size in data units
        ax.text(0.99, 0.02, "y axis stretched", transform=ax.transAxes, ha="right", fontsize=8)
    else:
        ax.set_aspect("equal", adjustable="box")
    ax.legend(loc="upper left", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_states(log, path: Path, obstacle_s: list[float] | None = None, plans: list[np.ndarray] | None = None,
                ts_s: float = 0.1) -> None:
    """Lateral position, yaw rate, speed and steering (lateral input) against s.

    A closed-loop log (8-DOF columns ``plant_s``, ``plant_y_e``) shows the vehicle's lateral
    position (solid) against the plans made every second (dashed); otherwise the planner's own
    path with its plans.
    """
    closed = bool(log.rows) and "plant_y_e" in log.rows[0]
    s = log.column("s")
    lat_input = "delta" if "delta" in log.rows[0] else "psidot"
    panels = [("y_e", "lateral position y_e [m]", 1.0), ("yaw_rate", "yaw rate [deg/s]", DEG),
              ("speed", "speed [m/s]", 1.0),
              (lat_input, "steering angle [deg]" if lat_input == "delta" else "yaw-rate input [deg/s]", DEG)]
    fig, axes = plt.subplots(len(panels), 1, figsize=(10, 9), sharex=True)
    for ax, (name, label, scale) in zip(axes, panels):
        if name == "y_e" and closed:
            ax.plot(log.column("plant_s"), log.column("plant_y_e"), lw=1.5, label="vehicle (8-DOF)")
        else:
            ax.plot(s, log.column(name) * scale, lw=1.3, label="planner" if name == "y_e" else None)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for n, k in enumerate(plans_every(len(plans or []), ts_s)):
        axes[0].plot(plans[k][:, 0], plans[k][:, 1], "--", color="tab:orange", lw=1.0,
                     label="plans made every 1 s" if n == 0 else None)
    for so in obstacle_s or []:
        axes[0].axvline(so, color="r", lw=0.8, ls="--")
    axes[0].legend(fontsize=9, loc="best")
    axes[-1].set_xlabel("s [m]")
    axes[0].set_title(f"{log.scenario}: {planner_display_name(log.planner)} planner, N = {log.horizon}, {log.vehicle}"
                      + (", closed loop (8-DOF vehicle + tracking NMPC)" if closed else ""))
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
