"""A picture of a CommonRoad scenario with the driven trajectory (commonroad-io's renderer).

The lanelets, the obstacles at the run's first time step and the planning problem are drawn by
commonroad-io's ``MPRenderer``; the driven path is drawn on top as a line with the ego's
rectangle at a few instants, labelled with their time [s].
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .writer import solution_trajectory


def render_run(log, scenario, path, n_snapshots: int = 6) -> Path:
    """Render the scenario and the run ``log`` to the PNG ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon
    from commonroad.visualization.draw_params import MPDrawParams
    from commonroad.visualization.mp_renderer import MPRenderer

    problem = scenario.goal
    _, cols = solution_trajectory(log, problem)
    x, y = cols["x"], cols["y"]
    pad = 25.0
    limits = [float(x.min() - pad), float(x.max() + pad), float(y.min() - pad), float(y.max() + pad)]
    span = max(limits[1] - limits[0], limits[3] - limits[2])
    rnd = MPRenderer(plot_limits=limits, figsize=(14, max(3.0, 14 * (limits[3] - limits[2]) / span)))
    params = MPDrawParams()
    params.time_begin = problem.t0_step
    problem.cr_scenario.draw(rnd, draw_params=params)
    problem.planning_problem.draw(rnd)
    rnd.render()
    ax = rnd.ax
    ax.plot(x, y, "-", color="tab:blue", lw=1.5, zorder=40, label=f"driven ({log.planner})")
    veh = scenario.vehicle
    idx = np.linspace(0, len(x) - 1, n_snapshots).astype(int)
    for k in idx:
        c, s = np.cos(cols["heading"][k]), np.sin(cols["heading"][k])
        local = 0.5 * np.array([[veh.length_m, -veh.width_m], [veh.length_m, veh.width_m],
                                [-veh.length_m, veh.width_m], [-veh.length_m, -veh.width_m]])
        pts = np.column_stack([x[k] + c * local[:, 0] - s * local[:, 1], y[k] + s * local[:, 0] + c * local[:, 1]])
        ax.add_patch(Polygon(pts, closed=True, fc="tab:blue", ec="k", alpha=0.5, zorder=41))
        ax.annotate(f"{cols['t'][k]:.1f} s", (x[k], y[k]), fontsize=7, xytext=(0, 9), textcoords="offset points",
                    ha="center", zorder=42)
    ax.set_title(f"{problem.cr_scenario.scenario_id}: {log.planner} planner, {log.vehicle}, outcome {log.outcome}")
    ax.legend(loc="upper left", fontsize=8)
    path = Path(path)
    rnd.f.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(rnd.f)
    return path
