"""The closed loop on the 8-DOF vehicle: planner -> tracking NMPC -> 8-DOF model (paper Fig. 1).

    python examples/closed_loop_8dof.py [--out DIR]

The new planner replans every 0.1 s from the measured state of the 8-DOF SUV, which a tracking
NMPC (0.05 s) drives along the plan; the script prints how well the plan was followed.
"""

import dataclasses

import ltplan  # noqa: E402
from _common import output_dir, write_result  # noqa: E402

out = output_dir(__doc__.splitlines()[0])

scenario = dataclasses.replace(ltplan.load_scenario("paper"), duration_s=12.0).with_planner(horizon=13)
planner = ltplan.Planner(scenario.vehicle, scenario.planner)
plant = ltplan.EightDofPlant(scenario.vehicle, planner.model, scenario.road)
log = ltplan.simulate(scenario, planner, plant)
metrics = plant.metrics()
write_result(out, {
    "outcome": log.outcome,
    "lateral_error_max_m": round(metrics["lateral_error_max_m"], 4),
    "yaw_rate_error_max_radps": round(metrics["yaw_rate_error_max_radps"], 4),
    "peak_load_transfer_ratio": round(metrics["peak_load_transfer_ratio"], 3),
    "saturation_time_s": round(metrics["saturation_time_s"], 2),
    "collision": metrics["collision"],
})
