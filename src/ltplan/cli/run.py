"""``ltplan run``: one scenario through a planner in a receding-horizon loop, to an output folder."""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from ..constants import G
from ..errors import InputError
from .common import (EXIT_FAILURE, EXIT_OK, add_out_option, as_option_error, check_open_range, check_positive,
                     load_vehicle_option, make_out_dir, make_subparser, progress_printer)


def add_parser(subparsers) -> None:
    p = make_subparser(
        subparsers, "run", help="run one scenario through a planner (receding horizon)",
        description=(
            "Run a scenario (a built-in name or a scenario .toml file) through an NMPC planner in a\n"
            "receding-horizon loop: each 0.1 s the planner solves, its first input is applied and the\n"
            "state is propagated by the planner's own model (the paper's set-up).\n\n"
            "Writes into --out: <label>.csv (one row per step, written as the run goes; columns in the\n"
            "README, 'Run log columns'), <label>_trajectory.png, <label>_states.png and\n"
            "<label>_summary.json. Built-in scenarios: paper (static car + oncoming car, paper Fig. 6),\n"
            "curve (stopped car in a 150 m radius curve)."),
        epilog=(
            "examples:\n  ltplan run paper\n  ltplan run paper --planner particle --horizon 13\n"
            "  ltplan run paper --a-y-max-g 0.3 --vehicle suv --cg-factor 1.05\n  ltplan run my_scenario.toml\n\n"
            "exit status: 0 completed (or goal reached, or stopped at the road's end), 1 the run did\n"
            "not complete (collision, stopped with no collision-free plan, numerical failure) or a\n"
            "body corner left the road, 2 bad input, 130 interrupted"))
    p.add_argument("scenario", metavar="SCENARIO", help="built-in scenario name (paper, curve) or a .toml file")
    p.add_argument("--planner", metavar="MODEL", default=None,
                   help="planner model: particle, kinematic or new (double_track); default: the scenario's")
    p.add_argument("--horizon", type=int, default=None, metavar="N",
                   help="prediction horizon N (intervals of T_s); default: the scenario's")
    p.add_argument("--vehicle", default=None, metavar="NAME_OR_FILE",
                   help="preset vehicle (suv, sedan, van) or a vehicle .toml file; default: the scenario's")
    p.add_argument("--cg-factor", type=float, default=None, metavar="F",
                   help="scale the CG height, h_cg -> F h_cg; default: the scenario's")
    p.add_argument("--a-y-max-g", type=float, default=None, metavar="G",
                   help="add the constraint |a_y| <= G g (paper's linear-region runs: 0.3)")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="simulated time [s]")
    p.add_argument("--plant", choices=("own", "8dof"), default="own",
                   help="what the planner drives: its own model (the paper's set-up) or the 8-DOF vehicle "
                        "through the tracking NMPC (closed loop, 0.05 s)")
    p.add_argument("--codegen", action="store_true",
                   help="compile the planner's NLP to C first (cached; faster solves)")
    from ..solvers import available_solvers  # the registry (imports no numerical package)

    p.add_argument("--solver", choices=available_solvers(), default="ipopt",
                   help="solver back end: ipopt (default); fatrop (the same NLP in stage-wise form, "
                        "Riccati-based interior point: shorter worst-case steps); rti (real-time "
                        "iteration: one Gauss-Newton SQP step per planner step); opti (the paper-style "
                        "CasADi Opti formulation, for comparison)")
    add_out_option(p, "run-out")
    p.add_argument("--no-plots", action="store_true", help="write the CSV and summary only")
    p.set_defaults(handler=cmd_run)


#: Planner settings set by options: PlannerConfig field -> option (its errors name the option).
PLANNER_OPTIONS = {"model": "--planner", "horizon": "--horizon", "a_y_max_mps2": "--a-y-max-g"}


def scenario_from_args(args: argparse.Namespace):
    """``(scenario, vehicle)`` with the command-line overrides applied, each validated and naming
    its option (the planner settings are checked by ``PlannerConfig`` itself)."""
    import dataclasses

    from ..models import planner_name
    from ..loading import load_scenario

    scenario = load_scenario(args.scenario)
    changes: dict[str, Any] = {}
    if args.planner is not None:
        changes["model"] = planner_name(args.planner, "", "--planner")
    if args.horizon is not None:
        changes["horizon"] = args.horizon
    if args.a_y_max_g is not None:
        changes["a_y_max_mps2"] = check_open_range("--a-y-max-g", args.a_y_max_g, 0.0, 2.0) * G
    if changes:
        try:
            scenario = scenario.with_planner(**changes)
        except InputError as exc:
            raise as_option_error(exc, PLANNER_OPTIONS) from None
    if args.duration is not None:
        scenario = dataclasses.replace(scenario, duration_s=check_open_range("--duration", args.duration, 0.0, 600.0))
    scenario = scenario_vehicle(scenario, args.vehicle, args.cg_factor)
    return scenario, scenario.vehicle


def scenario_vehicle(scenario, vehicle_option: str | None, cg_option: float | None):
    """The scenario with its vehicle (preset name or file, CG-height factor) replaced where an
    option overrides it; the option's problems name the option."""
    if vehicle_option is None and cg_option is None:
        return scenario
    import dataclasses

    cg = scenario.cg_height_factor if cg_option is None else check_positive("--cg-factor", cg_option)
    spec = scenario.vehicle_spec if vehicle_option is None else vehicle_option
    return dataclasses.replace(scenario, vehicle=load_vehicle_option(spec, cg), vehicle_spec=spec,
                               cg_height_factor=cg)


def cmd_run(args: argparse.Namespace) -> int:
    from ..experiments.design import planner_display_name
    from ..runner import build_planner, run_label, run_to_dir

    scenario, vehicle = scenario_from_args(args)
    cfg = scenario.planner
    out = make_out_dir(args.out)
    label = run_label(scenario, vehicle)
    print(f"Scenario {scenario.name}: {scenario.description}")
    print(f"  planner {planner_display_name(cfg.model)}, N = {cfg.horizon}, T_s = {cfg.ts_s:g} s, "
          f"vehicle {vehicle.name}" + (f", |a_y| <= {cfg.a_y_max_mps2 / G:.2f} g" if cfg.a_y_max_mps2 else "")
          + f"; {scenario.duration_s:g} s simulated; outputs in {out}/")
    print("  building the NLP ...", end=" ", flush=True)
    t0 = time.perf_counter()
    planner = build_planner(scenario, codegen=args.codegen, solver=args.solver)
    plant = None
    if args.plant == "8dof":
        from ..closedloop import EightDofPlant

        plant = EightDofPlant(vehicle, planner.model, scenario.road, codegen=args.codegen)
        label += "_closed_loop"
    print(f"done in {time.perf_counter() - t0:.1f} s", flush=True)
    result = run_to_dir(scenario, out, label, progress=progress_printer("  "), plots=not args.no_plots,
                        planner=planner, plant=plant)
    sm = result.summary
    if sys.stdout.isatty():
        print()
    print(f"  {sm['steps']} steps in {sm['wall_time_s']:.1f} s; solve time median {sm['solve_time_ms']['median']:.1f} ms, "
          f"p95 {sm['solve_time_ms']['p95']:.1f} ms, max {sm['solve_time_ms']['max']:.1f} ms; "
          f"{sm['non_converged_steps']} non-converged step(s)")
    clear = ", ".join(f"{n}: {c:.2f} m" for n, c in zip(result.log.obstacle_names, sm["min_clearance_m"]))
    contact = f" (first contact at t = {sm['first_contact_s']:.2f} s)" if sm.get("first_contact_s") is not None else ""
    print(f"  collision: {'YES' if sm['collision'] else 'no'}{contact}; within road (body corners): "
          f"{'yes' if sm['within_road'] else 'NO'}, least margin {sm['min_road_margin_m']:.2f} m; "
          f"min clearance (continuous time) {clear or '-'}; peak |a_y| {sm['max_abs_lat_acc_g']:.2f} g")
    print(f"  speed: min {sm['min_speed_mps']:.1f} m/s ({100 * sm['min_speed_fraction_of_reference']:.0f} % of the "
          f"reference {sm['reference_speed_mps']:g} m/s), {sm['time_below_half_reference_s']:.1f} s below 50 %; "
          f"final s {sm['final_s_m']:.1f} m of a {sm['road_length_m']:.0f} m road")
    print(f"Wrote {result.csv_path.name}" + "".join(f", {f.name}" for f in result.figures)
          + f", {label}_summary.json to {out}/")
    if plant is not None:
        m = plant.metrics()
        print(f"  closed loop (8-DOF): lateral tracking error max {m['lateral_error_max_m']:.2f} m, "
              f"RMS {m['lateral_error_rms_m']:.3f} m; yaw-rate error max {m['yaw_rate_error_max_radps']:.3f} rad/s; "
              f"peak {m['peak_lat_acc_g']:.2f} g; load-transfer ratio {m['peak_load_transfer_ratio']:.2f}; "
              f"tracker at a limit for {m['saturation_time_s']:.2f} s; footprint collision "
              f"{'YES' if m['collision'] else 'no'}")
    counts = sm["fallback_counts"]
    print(f"  outcome: {sm['outcome']}; fallbacks: {counts['shifted']} shifted plan, {counts['emergency']} emergency plan")
    for note in sm["warnings"]:
        print(f"  warning: {note}")
    cr = sm.get("commonroad")
    if cr:
        d = cr["drivability_checker"]
        off_road = "unavailable" if d["off_road"] is None else ("YES" if d["off_road"] else "no")
        print(f"  CommonRoad drivability checker: collision {'YES' if d['collision'] else 'no'}, off road "
              f"{off_road}, goal reached {'yes' if d['goal_reached'] else 'NO'}; "
              f"agrees with ltplan's collision check: {'yes' if cr['agree'] else 'NO'}")
        if cr["ltplan"]["off_map"]:
            print(f"  ltplan: the ego leaves the scenario's lanelets at t = {cr['ltplan']['first_off_map_time_s']:g} s "
                  "(ltplan's own check; the checker's road boundary is open where lanelets end without a successor)")
    from ..simulation import OUTCOMES_OK

    off_map = bool(cr) and cr["ltplan"]["off_map"]
    ok = sm["outcome"] in OUTCOMES_OK and sm["within_road"] and not off_map
    return EXIT_OK if ok else EXIT_FAILURE
