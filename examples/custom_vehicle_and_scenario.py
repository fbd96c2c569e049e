"""A vehicle and a scenario written in code: a loaded van with a raised CG on a curved road.

    python examples/custom_vehicle_and_scenario.py [--out DIR]

The van preset with 300 kg more mass and its CG raised by 20 %, in a left curve of 200 m radius
with a broken-down car on the lane; each planner drives it and the script prints what each did.
"""

import dataclasses

import ltplan  # noqa: E402
from _common import output_dir, write_result  # noqa: E402

out = output_dir(__doc__.splitlines()[0])

van = ltplan.load_vehicle("van").with_cg_height_factor(1.2)
loaded = dataclasses.replace(van, name="van-loaded", mass_kg=van.mass_kg + 300.0,
                             sprung_mass_kg=van.sprung_mass_kg + 300.0,
                             yaw_inertia_kgm2=van.yaw_inertia_kgm2 * 1.15)

road = ltplan.SegmentRoad.curve(radius_m=200.0, arc_length_m=250.0, lead_in_m=50.0, lead_out_m=100.0, left=True)
broken_down = ltplan.Obstacle("broken-down car", length_m=4.5, width_m=1.8, s0_m=140.0, y0_m=0.0)
result = {}
for model in ("particle", "kinematic", "new"):
    scenario = ltplan.Scenario(
        name="curve-with-car", road=road, y_ref_m=0.0, y_right_edge_m=-1.75, y_left_edge_m=5.25,
        ego_s0_m=0.0, ego_y0_m=0.0, ego_speed_mps=16.0, v_ref_mps=16.0, obstacles=(broken_down,),
        vehicle=loaded, planner=ltplan.PlannerConfig(model=model, horizon=20, max_obstacles=1), duration_s=14.0)
    log = ltplan.simulate(scenario)
    result[model] = {"outcome": log.outcome, "final_s_m": round(float(log.column("s")[-1]), 1),
                     "min_clearance_m": round(float(log.column("clearance_0").min()), 3),
                     "peak_lat_acc_g": round(float(abs(log.column("lat_acc")).max() / 9.81), 3)}
write_result(out, result)
