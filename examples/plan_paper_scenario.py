"""Plan the paper's scenario (static car in the lane, oncoming car) from Python and plot it.

    python examples/plan_paper_scenario.py [--out DIR]

Runs the new (load-transfer double-track) planner at N = 25 through the 20 s scenario, plots the
path with the obstacles and the lateral acceleration, and prints the run's key numbers.
"""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import ltplan  # noqa: E402
from _common import output_dir, write_result  # noqa: E402

out = output_dir(__doc__.splitlines()[0])

scenario = ltplan.load_scenario("paper")          # SUV, 20 m/s, new planner, N = 25
log = ltplan.simulate(scenario)                   # one row per 0.1 s planner step

s, y_e, lat_acc = log.column("s"), log.column("y_e"), log.column("lat_acc")
fig, (ax_path, ax_acc) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
ax_path.plot(s, y_e, label="ego (new planner)")
for j, obstacle in enumerate(scenario.obstacles):
    ax_path.plot(log.column(f"obs{j}_s"), log.column(f"obs{j}_y_e"), "--", label=obstacle.name)
ax_path.axhline(scenario.y_right_edge_m, color="k", lw=0.8)
ax_path.axhline(scenario.y_left_edge_m, color="k", lw=0.8)
ax_path.set_ylabel("y_e [m]")
ax_path.legend(loc="upper right")
ax_acc.plot(s, lat_acc / 9.81)
ax_acc.set_xlabel("s [m]")
ax_acc.set_ylabel("lateral acceleration [g]")
fig.tight_layout()
fig.savefig(out / "paper_scenario.png", dpi=120)

clearance = [float(log.column(f"clearance_{j}").min()) for j in range(len(scenario.obstacles))]
write_result(out, {
    "outcome": log.outcome,
    "steps": log.n_steps,
    "max_abs_y_e_m": round(float(np.abs(y_e).max()), 3),
    "peak_lat_acc_g": round(float(np.abs(lat_acc).max() / 9.81), 3),
    "min_clearance_m": round(min(clearance), 3),
    "min_wheel_load_N": round(float(min(log.column(f"Fz_{w}").min() for w in ("fl", "fr", "rl", "rr"))), 1),
})
