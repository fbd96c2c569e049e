"""The paper's figures: Fig. 4 (sine steer), Figs. 7/9 (planner states), Figs. 8/10 (new planner's
load transfer and tyre forces). Each function draws from logs (:class:`~ltplan.simulation.SimLog`)
or results, never from solver objects.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Rectangle

from ..analysis.metrics import (EQ7_LINEAR_CORNER, EQ7_SATURATION_CORNER, WHEELS, equivalent_steer, plans_every,
                                slip_ratio)
from ..constants import G
from ..models.double_track import planner_tyre
from ..tires import evaluate

RUN_STYLES = {"particle": ("tab:green", "-"), "kinematic": ("tab:orange", "-"),
              "new 0.95 h_cg": ("tab:blue", "-"), "new 1.05 h_cg": ("tab:red", "--")}
WHEEL_COLOURS = {"fl": "tab:blue", "fr": "tab:red", "rl": "tab:green", "rr": "tab:purple"}
DEG = 180.0 / math.pi
#: Legend and tick font sizes of the paper figures [pt].
LEGEND_PT = 9


def plot_fig4(results: list, path: Path) -> None:
    """Fig. 4: planner model vs 8-DOF model in the sine steer, one row per amplitude."""
    cols = [("yaw_rate", "yaw rate [deg/s]", DEG), ("lat_acc", "lateral acc. [m/s$^2$]", 1.0),
            ("v_y", "lateral velocity [m/s]", 1.0), ("roll", "roll angle [deg]", DEG)]
    fig, axes = plt.subplots(len(results), len(cols), figsize=(16, 3.4 * len(results)), squeeze=False)
    for row, res in zip(axes, results):
        for ax, (key, label, scale) in zip(row, cols):
            ax.plot(res.t, res.eight_dof[key] * scale, "-", color="tab:blue", label="8-DOF (Magic Formula)")
            ax.plot(res.t, res.planner[key] * scale, "--", color="tab:orange", label="planner model (6)")
            title = label.split(" [")[0]
            if key in res.nrmse:
                title += f"  (NRMSE {100 * res.nrmse[key]:.1f} %)"
            ax.set_title(title, fontsize=9)
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
        row[0].annotate(f"A = {res.amplitude_rad * DEG:.2f} deg, peak {res.peak_lat_acc_g:.2f} g",
                        xy=(0.02, 0.04), xycoords="axes fraction", fontsize=8)
        for ax in row:
            ax.set_xlabel("t [s]")
    axes[0][0].legend(fontsize=8, loc="upper right")
    fig.suptitle(f"Fig. 4: 8-DOF vs planner model (6), {results[0].frequency_hz:g} Hz sine steer at "
                 f"{results[0].speed_mps:g} m/s ({results[0].vehicle})")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _obstacle_patches(ax, scenario, vehicle_length: float, logs) -> None:
    """Obstacles on a y-s plot: the static ones, and each moving one where the ego meets it."""
    log = logs[0]
    for j, o in enumerate(scenario.obstacles):
        s_ego, s_obs = log.column("s"), log.column(f"obs{j}_s")
        k = int(np.argmin(np.abs(s_ego - s_obs)))
        s_c, y_c = s_obs[k], log.column(f"obs{j}_y_e")[k]
        ax.add_patch(Rectangle((s_c - o.length_m / 2, y_c - o.width_m / 2), o.length_m, o.width_m,
                               fc="0.6", ec="k", hatch="//", zorder=3))
        note = o.name if o.v_t_mps == 0 and o.v_n_mps == 0 else f"{o.name} (where passed, t = {log.column('t')[k]:.1f} s)"
        ax.annotate(note, (s_c, y_c + o.width_m / 2 + 0.2), fontsize=7, ha="center")


def plot_planner_states(runs, scenario, path: Path, title: str) -> None:
    """Figs. 7/9: Y position, yaw rate, velocity and steering against s, all runs overlaid."""
    fig, axes = plt.subplots(4, 1, figsize=(11, 11), sharex=True)
    for r in runs:
        colour, style = RUN_STYLES.get(r.label, ("k", "-"))
        s = r.log.column("s")
        steer = equivalent_steer(r.log, r.vehicle.wheelbase_m)
        label = r.label + (" (equivalent steer)" if r.model == "particle" else "")
        axes[0].plot(s, r.log.column("y_e"), style, color=colour, label=r.label)
        axes[1].plot(s, r.log.column("yaw_rate") * DEG, style, color=colour, label=r.label)
        axes[2].plot(s, r.log.column("speed"), style, color=colour, label=r.label)
        axes[3].plot(s, steer * DEG, style, color=colour, label=label)
    _obstacle_patches(axes[0], scenario, runs[0].vehicle.length_m, [r.log for r in runs])
    lo, hi = scenario.y_right_edge_m, scenario.y_left_edge_m
    axes[0].axhline(lo, color="k", lw=0.8)
    axes[0].axhline(hi, color="k", lw=0.8)
    axes[0].axhline(0.5 * (lo + hi), color="k", lw=0.6, ls="--")
    for ax, lab in zip(axes, ("Y position y_e [m]", "yaw rate [deg/s]", "velocity [m/s]", "steering angle [deg]")):
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    axes[3].legend(fontsize=LEGEND_PT)
    axes[-1].set_xlabel("s [m]")
    axes[0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_lateral_acceleration(runs, path: Path, title: str, s_window: tuple[float, float] | None = None) -> None:
    """Lateral acceleration |a_y| / g of every run against s in the manoeuvre (finding 2's contrast)."""
    fig, ax = plt.subplots(figsize=(11, 4.5))
    for r in runs:
        colour, style = RUN_STYLES.get(r.label, ("k", "-"))
        a = r.log.column("lat_acc") / G
        ax.plot(r.log.column("s"), a, style, color=colour, lw=1.5,
                label=f"{r.label} (peak |a_y| {np.abs(a).max():.2f} g)")
    mu = runs[0].vehicle.mu
    for sign in (-1, 1):
        ax.axhline(sign * mu, color="k", lw=0.8, ls=":")
    ax.annotate(f"friction limit mu = {mu:g}", (0.01, 0.93), xycoords="axes fraction", fontsize=LEGEND_PT)
    if s_window is not None:
        ax.set_xlim(*s_window)
    ax.set_xlabel("s [m]")
    ax.set_ylabel("lateral acceleration a_y [g]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=LEGEND_PT, loc="lower left")
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_load_transfer(runs, path: Path, title: str, s_window: tuple[float, float] | None = None) -> None:
    """Figs. 8/10: the new planner's wheel loads, load transfer, lateral force vs slip angle on
    the eq. 7 tyre curve with its 0.85 alpha0 / 1.75 alpha0 corners, and |alpha|/alpha0 of every
    tyre against s with both corners (saturation beyond 1.75)."""
    fig = plt.figure(figsize=(15, 14))
    grid = fig.add_gridspec(4, 4, height_ratios=(1, 1, 1, 1.1))
    ax_fz = fig.add_subplot(grid[0, :2])
    ax_dfz = fig.add_subplot(grid[0, 2:])
    tyre_axes = [fig.add_subplot(grid[1 + i // 2, 2 * (i % 2): 2 * (i % 2) + 2]) for i in range(4)]
    ax_ratio = fig.add_subplot(grid[3, :])
    styles = ("-", "--")
    for r, style in zip(runs, styles):
        s = r.log.column("s")
        mask = np.ones_like(s, bool) if s_window is None else (s >= s_window[0]) & (s <= s_window[1])
        ratios = slip_ratio(r.log)
        for w in WHEELS:
            ax_fz.plot(s[mask], r.log.column(f"Fz_{w}")[mask] / 1e3, style, color=WHEEL_COLOURS[w],
                       label=f"{w}, {r.label}")
            ax_ratio.plot(s[mask], ratios[w][mask], style, color=WHEEL_COLOURS[w], label=f"{w}, {r.label}")
        ax_dfz.plot(s[mask], r.log.column("dFz_f")[mask] / 1e3, style, color="tab:blue", label=f"front, {r.label}")
        ax_dfz.plot(s[mask], r.log.column("dFz_r")[mask] / 1e3, style, color="tab:red", label=f"rear, {r.label}")
        for ax, w in zip(tyre_axes, WHEELS):
            ax.plot(np.degrees(r.log.column(f"alpha_{w}")[mask]), r.log.column(f"fy_{w}")[mask] / 1e3,
                    "o" if style == "-" else "x", ms=3, color=WHEEL_COLOURS[w], alpha=0.7, label=r.label)
    vehicle = runs[0].vehicle
    st = planner_tyre(vehicle)
    fz_front, fz_rear = vehicle.static_wheel_loads_N()
    fz_static = {"fl": fz_front, "fr": fz_front, "rl": fz_rear, "rr": fz_rear}
    for ax, w in zip(tyre_axes, WHEELS):
        fz_all = np.concatenate([r.log.column(f"Fz_{w}") for r in runs])
        for fz, ls in ((fz_static[w], "-"), (float(fz_all.min()), ":"), (float(fz_all.max()), "-.")):
            a0 = float(st.alpha0(fz, vehicle.mu))
            alpha = np.linspace(-2.5 * a0, 2.5 * a0, 300)
            fy = evaluate(st.exact_fy, alpha, np.full_like(alpha, fz))
            ax.plot(np.degrees(alpha), fy / 1e3, ls, color="k", lw=0.9, label=f"eq. 7 at Fz = {fz / 1e3:.1f} kN")
            for corner in (EQ7_LINEAR_CORNER, EQ7_SATURATION_CORNER):
                for sign in (-1, 1):
                    c = sign * corner * a0
                    ax.plot(np.degrees(c), float(evaluate(st.exact_fy, c, fz)) / 1e3, "s", color="k", ms=4)
        ax.set_title(f"{w}: lateral force vs slip angle (squares: {EQ7_LINEAR_CORNER:g} and "
                     f"{EQ7_SATURATION_CORNER:g} alpha0)", fontsize=10)
        ax.set_xlabel("slip angle [deg]")
        ax.set_ylabel("f_y [kN]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=LEGEND_PT - 1, loc="lower right")
    for corner, text in ((EQ7_LINEAR_CORNER, "end of eq. 7's linear branch"),
                         (EQ7_SATURATION_CORNER, "eq. 7 saturated beyond")):
        ax_ratio.axhline(corner, color="k", lw=1.0, ls="--")
        ax_ratio.annotate(f"{corner:g}: {text}", (0.005, corner), xycoords=("axes fraction", "data"),
                          xytext=(0, 3), textcoords="offset points", fontsize=LEGEND_PT)
    ax_ratio.set_ylim(0, max(2.4, ax_ratio.get_ylim()[1]))  # room for the legend above 1.75
    ax_ratio.set_ylabel("|alpha| / alpha0 [-]")
    ax_ratio.set_xlabel("s [m]")
    ax_ratio.set_title("tyre use against eq. 7's corners (a tyre saturates above 1.75)", fontsize=10)
    ax_ratio.legend(fontsize=LEGEND_PT - 1, ncol=4, loc="upper right")
    ax_ratio.grid(alpha=0.3)
    ax_fz.set_ylabel("vertical load Fz [kN]")
    ax_fz.set_xlabel("s [m]")
    ax_fz.legend(fontsize=LEGEND_PT - 1, ncol=4)
    ax_fz.grid(alpha=0.3)
    ax_dfz.set_ylabel("lateral load transfer dFz [kN]")
    ax_dfz.set_xlabel("s [m]")
    ax_dfz.legend(fontsize=LEGEND_PT)
    ax_dfz.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_planned_vs_driven(runs, scenario, path: Path, title: str, s_window: tuple[float, float] | None = None,
                           plan_interval_s: float = 1.0) -> None:
    """Experiment 5: per planner, the 8-DOF vehicle's driven y_e against s (solid) and the plans
    the planner made every ``plan_interval_s`` (dashed), both SUV variants, with the obstacles.

    A plan starts where the vehicle was when it was made; where the dashed line leaves the solid
    one, the vehicle did not follow it. Axes: the manoeuvre ``s_window`` and the road; a path
    that runs off beyond them is clipped and named in the legend.
    """
    labels = [lab for lab in ("particle", "kinematic", "new") if any(r.planner_label == lab for r in runs)]
    fig, axes = plt.subplots(len(labels), 1, figsize=(11, 3.4 * len(labels)), sharex=True, squeeze=False)
    lo, hi = scenario.y_right_edge_m, scenario.y_left_edge_m
    ts = scenario.planner.ts_s
    for ax, lab in zip(axes[:, 0], labels):
        for r, colour in zip([r for r in runs if r.planner_label == lab], ("tab:blue", "tab:red")):
            s, y = r.log.column("plant_s"), r.log.column("plant_y_e")
            off = "" if r.summary.get("within_road", True) else f", left the road (|y_e| up to {np.abs(y).max():.0f} m)"
            ax.plot(s, y, "-", color=colour, lw=1.6,
                    label=f"driven (8-DOF), SUV {r.cg_factor:g} h_cg: {r.summary['outcome']}{off}")
            for n, k in enumerate(plans_every(len(r.planned_paths), ts, plan_interval_s)):
                p = r.planned_paths[k]
                ax.plot(p[:, 0], p[:, 1], "--", color=colour, lw=1.0, alpha=0.9,
                        label=f"plans made every {plan_interval_s:g} s, {r.cg_factor:g} h_cg" if n == 0 else None)
                ax.plot(p[0, 0], p[0, 1], "o", color=colour, ms=3)
        _obstacle_patches(ax, scenario, 0.0, [r.log for r in runs if r.planner_label == lab][:1])
        ax.axhline(lo, color="k", lw=0.8)
        ax.axhline(hi, color="k", lw=0.8)
        ax.set_ylim(lo - 1.5, hi + 1.5)
        if s_window is not None:
            ax.set_xlim(*s_window)
        ax.set_ylabel(f"{lab}: y_e [m]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=LEGEND_PT - 1, loc="lower left")
    axes[-1, 0].set_xlabel("s [m]")
    axes[0, 0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
