"""The CommonRoad outputs of a finished run of an imported scenario, beside the run's own files.

For a run labelled ``LABEL`` in ``out_dir``:

- ``LABEL_solution.xml``: the driven trajectory as a CommonRoad solution (:func:`.writer.write_solution`);
- ``LABEL_commonroad.csv``: ``time_step``, ``t`` [s], ``x``, ``y`` [m], ``heading`` [rad],
  ``speed`` [m/s] at the scenario's own time steps, in its Cartesian frame (``t`` on the
  scenario's clock: ``time_step * dt``);
- ``LABEL_commonroad.png``: the rendered scenario with the driven path (:mod:`.render`);
- the returned dict (for the run summary, key ``commonroad``): the files, the importer's notes
  and warnings (plus one, also logged, when the checker's off-road verdict is unavailable), and
  the verdicts of :func:`.check.checker_verdicts`.
"""

from __future__ import annotations

import csv
from pathlib import Path

from .check import checker_verdicts
from .reader import log as logger
from .writer import solution_trajectory, write_solution


def write_outputs(log, scenario, out_dir, label: str, render: bool = True) -> dict:
    """Write the CommonRoad files of run ``log`` of ``scenario`` into ``out_dir``; return the
    summary entry. A scenario that was not read from CommonRoad gets ``{}``."""
    problem = getattr(scenario, "goal", None)
    if problem is None or not hasattr(problem, "cr_scenario") or not log.rows:
        return {}
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    files = {"solution": str(write_solution(log, scenario, out_dir / f"{label}_solution.xml",
                                            computation_time_s=log.wall_time_s))}
    _, cols = solution_trajectory(log, problem)
    csv_path = out_dir / f"{label}_commonroad.csv"
    with open(csv_path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["time_step", "t [s]", "x [m]", "y [m]", "heading [rad]", "speed [m/s]"])
        for k in range(len(cols["t"])):
            step = problem.time_step(cols["t"][k])
            w.writerow([step, f"{step * problem.dt_s:.6g}", f"{cols['x'][k]:.6f}", f"{cols['y'][k]:.6f}",
                        f"{cols['heading'][k]:.6f}", f"{cols['speed'][k]:.6f}"])
    files["trajectory_csv"] = str(csv_path)
    if render:
        from .render import render_run

        files["picture"] = str(render_run(log, scenario, out_dir / f"{label}_commonroad.png"))
    verdicts = checker_verdicts(log, scenario)
    warnings = list(problem.warnings)
    boundary = verdicts["drivability_checker"]["road_boundary"]
    if verdicts["drivability_checker"]["off_road"] is None:
        warnings.append(f"the drivability checker's off-road verdict is {boundary}")
        logger.warning("%s: %s", problem.path, warnings[-1])
    return {"files": files, "notes": problem.notes, "warnings": warnings, **verdicts}
