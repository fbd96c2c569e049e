"""Plots of one receding-horizon run, drawn from a :class:`~ltplan.simulation.SimLog`."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Polygon

from ..obstacles import footprint
from ..road import Road


def _road_lines(ax, road: Road, s_max: float, edges: tuple[float, float], lane_centre: float) -> None:
    s = np.linspace(0.0, s_max, 400)
    for y_e, style in ((edges[0], "k-"), (edges[1], "k-"), (lane_centre, "k:")):
        x, y = road.to_cartesian(s, np.full_like(s, y_e))
        ax.plot(x, y, style, lw=0.8)
    if edges[1] - edges[0] > 5.0:  # lane divider of a two-lane road
        mid = 0.5 * (edges[0] + edges[1])
        x, y = road.to_cartesian(s, np.full_like(s, mid))
        ax.plot(x, y, "k--", lw=0.6)


def plot_trajectory(log, road: Road, vehicle, path: Path, edges: tuple[float, float], lane_centre: float,
                    obstacle_sizes: list[tuple[float, float]], n_snapshots: int = 5) -> None:
    """Ego path in x/y with ego and obstacles drawn to scale at ``n_snapshots`` instants."""
    s = log.column("s")
    fig, ax = plt.subplots(figsize=(12, 3.8))
    _road_lines(ax, road, float(s.max()) + 20.0, edges, lane_centre)
    ax.plot(log.column("x"), log.column("y"), "b-", lw=1.4, label=f"ego ({log.planner})")
    idx = np.linspace(0, log.n_steps - 1, n_snapshots + 2).astype(int)[1:-1]
    colours = plt.cm.viridis(np.linspace(0, 0.9, len(idx)))
    for c, k in zip(colours, idx):
        r = log.rows[k]
        ego = footprint(r["s"], r["y_e"], vehicle.length_m, vehicle.width_m, road, r["psi_e"])
        ax.add_patch(Polygon(ego, closed=True, fc=c, ec="k", alpha=0.8))
        ax.annotate(f"{r['t']:.1f} s", ego.mean(axis=0), fontsize=7, ha="center", va="bottom",
                    xytext=(0, 8), textcoords="offset points")
        for j, (length, width) in enumerate(obstacle_sizes):
            box = footprint(r[f"obs{j}_s"], r[f"obs{j}_y_e"], length, width, road)
            ax.add_patch(Polygon(box, closed=True, fc=c, ec="r", hatch="//", alpha=0.5))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{log.scenario}: {log.planner} planner, N = {log.horizon}, {log.vehicle} "
                 f"(obstacles hatched, same colour = same instant)")
    x_all, y_all = log.column("x"), log.column("y")
    if np.ptp(y_all) + 10.0 < 0.1 * np.ptp(x_all):
        # a long straight: equal axes would flatten it; shapes keep their size in data units
        ax.set_ylim(min(y_all.min(), edges[0]) - 3.0, max(y_all.max(), edges[1]) + 3.0)
        ax.text(0.99, 0.02, "y axis stretched", transform=ax.transAxes, ha="right", fontsize=7)
    else:
        ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_states(log, path: Path, obstacle_s: list[float] | None = None) -> None:
    """Lateral position, yaw rate, speed and steering (lateral input) against s."""
    s = log.column("s")
    lat_input = "delta" if "delta" in log.rows[0] else "psidot"
    panels = [("y_e", "lateral position y_e [m]"), ("yaw_rate", "yaw rate [rad/s]"),
              ("speed", "speed [m/s]"),
              (lat_input, "steering angle [rad]" if lat_input == "delta" else "yaw-rate input [rad/s]")]
    fig, axes = plt.subplots(len(panels), 1, figsize=(10, 9), sharex=True)
    for ax, (name, label) in zip(axes, panels):
        ax.plot(s, log.column(name), lw=1.3)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for so in obstacle_s or []:
        axes[0].axvline(so, color="r", lw=0.8, ls="--")
    axes[-1].set_xlabel("s [m]")
    axes[0].set_title(f"{log.scenario}: {log.planner} planner, N = {log.horizon}, {log.vehicle}")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
