"""The same scenario with every registered solver back end, compared.

    python examples/compare_solvers.py [--out DIR]

The kinematic planner (N = 13) through the first 12 s of the paper scenario (the evasion of the
static car included) with each back end of ltplan.available_solvers(): solve times, and how far
each back end's path is from IPOPT's.
"""

import dataclasses

import numpy as np

import ltplan  # noqa: E402
from _common import output_dir, write_result  # noqa: E402

out = output_dir(__doc__.splitlines()[0])

scenario = dataclasses.replace(ltplan.load_scenario("paper"), duration_s=12.0).with_planner(model="kinematic",
                                                                                            horizon=13)
logs = {}
for solver in ltplan.available_solvers():
    planner = ltplan.Planner(scenario.vehicle, scenario.planner, ltplan.SolverOptions(solver=solver))
    logs[solver] = ltplan.simulate(scenario, planner)

reference = logs["ipopt"]
result = {}
print(f"{'solver':<8} {'median ms':>10} {'max ms':>8} {'converged':>10} {'max |dy_e| vs ipopt [m]':>24}")
for solver, log in logs.items():
    times = log.column("solve_time")[1:] * 1e3
    dy = float(np.abs(log.column("y_e") - reference.column("y_e")).max())
    result[solver] = {"outcome": log.outcome, "converged_share": round(1 - log.n_failed / log.n_steps, 3),
                      "max_dy_e_vs_ipopt_m": round(dy, 4)}
    print(f"{solver:<8} {np.median(times):>10.2f} {times.max():>8.1f} {result[solver]['converged_share']:>10.0%} "
          f"{dy:>24.4f}")
write_result(out, result)
