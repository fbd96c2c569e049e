"""``ltplan validate``: experiment 1 (paper Fig. 4), the planner model against the 8-DOF model
in a sine steer. The experiment itself is :mod:`ltplan.experiments.validation`; this module
parses and checks the options and prints the results."""

from __future__ import annotations

import argparse
import math

from ..errors import InputError
from .common import (EXIT_FAILURE, EXIT_OK, add_out_option, add_vehicle_options, check_finite, check_open_range,
                     check_positive, format_table, load_vehicle_option, make_out_dir, make_subparser, pct)

from ..experiments.design import (DEFAULT_TARGETS, FREQUENCY_HZ, GOAL_LIMIT, GOAL_LINEAR, LINEAR_RANGE_MAX_G,
                                  MAX_TARGET_G, PERIODS, SETTLE_S, SPEED_MPS)

SMALL_G, LARGE_G = (g for _, g in DEFAULT_TARGETS)


def add_parser(subparsers) -> None:
    p = make_subparser(
        subparsers, "validate", help="Experiment 1 (paper Fig. 4): planner model vs 8-DOF model, sine steer",
        description=(
            "Experiment 1 (paper Fig. 4): the double-track planner model against the 8-DOF model\n"
            "in a sine steer, delta(t) = A sin(2 pi f t) for whole periods then straight ahead for\n"
            f"{SETTLE_S:g} s; both models hold the initial speed with the same PI speed controller.\n\n"
            "By default two amplitudes are run: one in the linear range and one near the limit,\n"
            "each found so that the planner model's peak lateral acceleration meets a g target.\n"
            "Per run: sine_steer_<label>.csv (SI units in the header) and sine_steer_<label>.png;\n"
            "for all runs: validate_summary.json. Printed: peak lateral acceleration of both\n"
            "models and the NRMSE of yaw rate, lateral acceleration and lateral velocity,\n"
            "  NRMSE = RMS(planner - 8dof) / RMS(8dof) over the whole run (sine and settle).\n"
            f"Goals: yaw-rate NRMSE <= {GOAL_LINEAR * 100:g} % (small amplitude), <= {GOAL_LIMIT * 100:g} % "
            "(large).\n"
            "A missed goal is reported as 'goal missed'; the exit status is still 0."),
        epilog=(
            "examples:\n  ltplan validate\n  ltplan validate --vehicle van --out van-validate\n"
            "  ltplan validate --amplitudes 0.02 0.08 --speed 25\n\n"
            "exit status: 0 runs done (goals met or not), 1 a run failed, 2 bad input, 130 interrupted"))
    add_vehicle_options(p)
    add_out_option(p, "validate-out")
    p.add_argument("--speed", type=float, default=SPEED_MPS, metavar="M_PER_S", help="initial and held speed [m/s]")
    p.add_argument("--frequency", type=float, default=FREQUENCY_HZ, metavar="HZ", help="sine-steer frequency [Hz]")
    p.add_argument("--periods", type=int, default=PERIODS, metavar="N", help="number of whole sine periods")
    p.add_argument("--small-g", type=float, default=SMALL_G, metavar="G",
                   help="peak lateral acceleration target of the small (linear-range) amplitude [g]")
    p.add_argument("--large-g", type=float, default=LARGE_G, metavar="G",
                   help="peak lateral acceleration target of the large (near-limit) amplitude [g]")
    p.add_argument("--amplitudes", type=float, nargs="+", metavar="A",
                   help="road-wheel angle amplitudes [rad], each in (0, max_steer); override the g "
                        f"targets. Yaw-rate goal per run: {GOAL_LINEAR * 100:g} %% if its 8-DOF peak is "
                        f"below {LINEAR_RANGE_MAX_G:g} g, else {GOAL_LIMIT * 100:g} %%")
    p.set_defaults(handler=cmd_validate)


def _check_options(args: argparse.Namespace) -> None:
    check_positive("--speed", args.speed)
    check_positive("--frequency", args.frequency)
    if args.periods < 1:
        raise InputError("", "--periods", "must be at least 1", args.periods)
    check_open_range("--small-g", args.small_g, 0.0, MAX_TARGET_G, f"0 and {MAX_TARGET_G:g} g")
    check_open_range("--large-g", args.large_g, 0.0, MAX_TARGET_G, f"0 and {MAX_TARGET_G:g} g")
    for a in args.amplitudes or ():
        check_finite("--amplitudes", a)


def cmd_validate(args: argparse.Namespace) -> int:
    _check_options(args)
    vehicle = load_vehicle_option(args.vehicle, args.cg_factor)
    for a in args.amplitudes or ():
        check_open_range("--amplitudes", a, 0.0, vehicle.max_steer_rad,
                         f"0 and max_steer = {vehicle.max_steer_rad:g} rad of {vehicle.name}")
    out = make_out_dir(args.out)

    from ..experiments import validation as v

    plan = v.amplitude_plan(args.amplitudes) if args.amplitudes else v.default_plan(args.small_g, args.large_g)
    man = v.Manoeuvre(speed_mps=args.speed, frequency_hz=args.frequency, periods=args.periods)
    print(f"Experiment 1 (paper Fig. 4): planner model vs 8-DOF model, {vehicle.name} ({vehicle.description})")
    print(f"  {man.frequency_hz:g} Hz sine steer, {man.periods} period(s) + {man.settle_s:g} s straight, "
          f"{man.speed_mps:g} m/s, dt = {man.dt_s * 1000:g} ms ({man.duration_s:g} s per run); outputs in {out}/")
    runs = v.run_validation(vehicle, plan, out, man, progress=lambda text, end="\n": print(text, end=end, flush=True))
    _print_summary(runs)
    path = v.write_summary(out / "validate_summary.json", v.summary(vehicle, args.cg_factor, man, runs))
    files = [path.name] + [f for r in runs if not r.failed for f in (r.csv, r.png)]
    print(f"\nWrote to {out}/: {', '.join(files)}")
    return EXIT_FAILURE if any(r.failed for r in runs) else EXIT_OK


def _print_summary(runs) -> None:
    headers = ("run", "A [rad]", "A [deg]", "peak a_y 8-DOF [g]", "peak a_y planner [g]",
               "NRMSE yaw rate", "NRMSE lat acc", "NRMSE v_y", "goal (yaw rate)", "result")
    rows = []
    for r in runs:
        a = (f"{r.amplitude_rad:.4f}", f"{math.degrees(r.amplitude_rad):.2f}")
        if r.failed:
            rows.append((r.label, *a, "-", "-", "-", "-", "-", "-", "run failed"))
            continue
        result = ("met" if r.goal_met else "goal missed") + ("" if r.target_reached is not False
                                                             else " (g target not reached)")
        rows.append((r.label, *a, f"{r.peak_lat_acc_g_8dof:.3f}", f"{r.peak_lat_acc_g_planner:.3f}",
                     pct(r.nrmse_yaw_rate), pct(r.nrmse_lat_acc), pct(r.nrmse_v_y),
                     f"<= {r.goal_nrmse_yaw_rate * 100:g} %", result))
    print("\nSummary")
    print(format_table(headers, rows, right=(False,) + (True,) * 8 + (False,)))
    print("  NRMSE = RMS(planner - 8dof) / RMS(8dof) over the whole run (sine and settle).")
    met = sum(r.goal_met for r in runs if not r.failed)
    verdict = "all goals met" if runs and met == len(runs) else "goal missed"
    print(f"  Yaw-rate goals: {met} of {len(runs)} met -> {verdict}.")
