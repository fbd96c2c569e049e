"""The ``ltplan`` command line.

Usage (``ltplan --help``, ``ltplan COMMAND --help``)::

    ltplan vehicles                       list the preset vehicles
    ltplan vehicles suv [--cg-factor F]   every parameter of one vehicle (preset or .toml file)
    ltplan validate [options]             Experiment 1 (paper Fig. 4): planner model vs 8-DOF model
    ltplan run SCENARIO [options]         one scenario through a planner, receding horizon
    ltplan paper [options]                the paper's experiments 1-4 and the closed loop (5), with a report

Conventions every subcommand follows:

- Bad input (an :class:`ltplan.errors.InputError` from a file or an option, or an argparse usage
  error) ends as ONE line on stderr, ``ltplan: error: <message>``, with exit status 2 and no
  traceback. Option checks name the option: ``--speed = -3: must be positive``.
- Ctrl-C ends with exit status 130 and says where the outputs written so far are.
- Results go to stdout; outputs go under ``--out``; CSV files carry units in their headers
  (:mod:`ltplan.csvlog`).

Adding a subcommand (``run``, ``paper``, ...): write ``_add_<name>_parser(subparsers)``, which
creates the parser (use :func:`_make_subparser` and the shared option helpers) and sets
``handler=<function(args) -> int>``, and append it to :data:`SUBCOMMANDS` (see the marked section
at the end of this file). Nothing else needs to change.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from . import __version__
from .errors import InputError

PROG = "ltplan"

# Exit statuses.
EXIT_OK = 0
EXIT_FAILURE = 1      # a computation failed (e.g. an integrator); the message says which
EXIT_USAGE = 2        # bad input: options, vehicle or scenario files
EXIT_INTERRUPTED = 130


# =============================================================================================
# Parser plumbing: one-line errors instead of argparse's usage dump
# =============================================================================================

class UsageError(Exception):
    """An argparse error (unknown option, missing or malformed value), reported as one line."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # type: ignore[override]
        raise UsageError(f"{message} (see '{self.prog} --help')")


class _Formatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the description's line breaks and shows each option's default (unless None)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if "%(default)" not in text and action.default not in (None, argparse.SUPPRESS) and action.option_strings:
            text += " (default: %(default)s)"
        return text


def _make_subparser(subparsers, name: str, help: str, description: str, epilog: str = "") -> argparse.ArgumentParser:
    """A subcommand parser with this CLI's error handling and help layout."""
    parser = subparsers.add_parser(name, help=help, description=description, epilog=epilog,
                                   formatter_class=_Formatter, allow_abbrev=False)
    parser.set_defaults(command_prog=parser.prog)
    return parser


def _error_line(message: str) -> None:
    print(f"{PROG}: error: {' '.join(str(message).split())}", file=sys.stderr)


# =============================================================================================
# Option helpers shared by subcommands
# =============================================================================================

def add_vehicle_options(parser: argparse.ArgumentParser, default: str = "suv") -> None:
    """``--vehicle NAME_OR_FILE`` and ``--cg-factor F``."""
    parser.add_argument("--vehicle", default=default, metavar="NAME_OR_FILE",
                        help="preset vehicle (suv, sedan, van) or a vehicle .toml file")
    add_cg_factor_option(parser)


def add_cg_factor_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--cg-factor", type=float, default=1.0, metavar="F",
                        help="scale the CG height, h_cg -> F h_cg (paper: 0.95 and 1.05); "
                             "mass, inertia and roll centres stay")


def add_out_option(parser: argparse.ArgumentParser, default: str) -> None:
    parser.add_argument("--out", default=default, metavar="DIR",
                        help="output directory (created if missing; existing files are overwritten)")


def check_finite(option: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError("", option, "must be a finite number", value)
    return float(value)


def check_positive(option: str, value: float) -> float:
    """``value`` if finite and > 0, else ``InputError('--speed = -3: must be positive')``."""
    value = check_finite(option, value)
    if value <= 0:
        raise InputError("", option, "must be positive", value)
    return value


def check_open_range(option: str, value: float, low: float, high: float, what: str = "") -> float:
    """``value`` if finite and ``low < value < high``; ``what`` describes the bounds (with units)."""
    value = check_finite(option, value)
    if not low < value < high:
        raise InputError("", option, f"must be between {what or f'{low:g} and {high:g}'} (exclusive)", value)
    return value


def load_vehicle_option(spec: str, cg_factor: float, option: str = "--vehicle"):
    """Load a vehicle named by an option; option-level problems name the option."""
    from .vehicle import load_vehicle

    check_positive("--cg-factor", cg_factor)
    try:
        return load_vehicle(spec, cg_factor)
    except InputError as exc:
        if not exc.source and exc.field == "vehicle":
            raise InputError("", option, exc.reason, exc.value) from None
        raise


def make_out_dir(path: str | Path, option: str = "--out") -> Path:
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError("", option, f"cannot create the directory ({exc.strerror or exc})", str(out)) from None
    if not os.access(out, os.W_OK):
        raise InputError("", option, "directory is not writable", str(out))
    return out


def format_table(headers: Sequence[str], rows: Sequence[Sequence[Any]], right: Sequence[bool] | None = None,
                 indent: str = "  ") -> str:
    """Plain-text table; columns right-aligned where ``right[i]`` (default: numbers right)."""
    cells = [[str(c) for c in row] for row in rows]
    if right is None:
        right = [all(isinstance(row[i], (int, float)) for row in rows) if rows else False
                 for i in range(len(headers))]
    widths = [max([len(h)] + [len(r[i]) for r in cells]) for i, h in enumerate(headers)]

    def line(items):
        return indent + "  ".join(s.rjust(w) if r else s.ljust(w) for s, w, r in zip(items, widths, right)).rstrip()

    return "\n".join([line(headers), indent + "  ".join("-" * w for w in widths)] + [line(r) for r in cells])


def _pct(x: float) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{100 * x:.1f} %"


def _json_number(x: float) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


# =============================================================================================
# ltplan vehicles
# =============================================================================================

def _add_vehicles_parser(subparsers) -> None:
    p = _make_subparser(
        subparsers, "vehicles", help="list the preset vehicles, or show one vehicle's parameters",
        description="Without NAME_OR_FILE: list the preset vehicles (name, description, mass, CG height, "
                    "source).\nWith it: every parameter of that vehicle, with units.",
        epilog="examples:\n  ltplan vehicles\n  ltplan vehicles suv --cg-factor 1.05\n"
               "  ltplan vehicles my_car.toml")
    p.add_argument("vehicle", nargs="?", metavar="NAME_OR_FILE",
                   help="preset name (suv, sedan, van) or a vehicle .toml file")
    add_cg_factor_option(p)
    p.set_defaults(handler=cmd_vehicles)


def cmd_vehicles(args: argparse.Namespace) -> int:
    from .vehicle import list_presets

    if args.vehicle is None:
        if args.cg_factor != 1.0:
            raise InputError("", "--cg-factor", "needs a vehicle: ltplan vehicles NAME_OR_FILE --cg-factor F",
                             args.cg_factor)
        rows = [(v.name, v.description, f"{v.mass_kg:.0f}", f"{v.h_cg_m:.3f}", v.source) for v in list_presets()]
        print(format_table(("name", "description", "mass [kg]", "h_cg [m]", "source"), rows,
                           right=(False, False, True, True, False), indent=""))
        print("\nDetails: ltplan vehicles NAME")
        return EXIT_OK
    vehicle = load_vehicle_option(args.vehicle, args.cg_factor, option="NAME_OR_FILE")
    print(vehicle.describe())
    return EXIT_OK


# =============================================================================================
# ltplan validate  (Experiment 1, paper Fig. 4)
# =============================================================================================

#: Goals on the yaw-rate NRMSE: linear-range amplitude and near-limit amplitude.
GOAL_LINEAR = 0.05
GOAL_LIMIT = 0.10
#: For amplitudes given with --amplitudes: a run whose 8-DOF peak |a_y| is below this counts as
#: linear range (goal 5 %), otherwise as near the limit (goal 10 %).
LINEAR_RANGE_MAX_G = 0.45
#: A g target counts as reached if the planner model's peak in the run is within this fraction.
TARGET_TOLERANCE = 0.05
#: Upper bound of the --small-g / --large-g targets [g].
MAX_TARGET_G = 1.2
#: Settle time after the sine (straight ahead) and sample/hold interval of the runs [s].
SETTLE_S = 2.0
DT_S = 0.005

NRMSE_DEFINITION = ("NRMSE = RMS(planner - 8dof) / RMS(8dof), over the whole run (the sine periods and the "
                    "straight-ahead settle), one sample every dt_s")



def _add_validate_parser(subparsers) -> None:
    p = _make_subparser(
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
    p.add_argument("--speed", type=float, default=20.0, metavar="M_PER_S", help="initial and held speed [m/s]")
    p.add_argument("--frequency", type=float, default=0.5, metavar="HZ", help="sine-steer frequency [Hz]")
    p.add_argument("--periods", type=int, default=1, metavar="N", help="number of whole sine periods")
    p.add_argument("--small-g", type=float, default=0.25, metavar="G",
                   help="peak lateral acceleration target of the small (linear-range) amplitude [g]")
    p.add_argument("--large-g", type=float, default=0.7, metavar="G",
                   help="peak lateral acceleration target of the large (near-limit) amplitude [g]")
    p.add_argument("--amplitudes", type=float, nargs="+", metavar="A",
                   help="road-wheel angle amplitudes [rad], each in (0, max_steer); override the g "
                        f"targets. Yaw-rate goal per run: {GOAL_LINEAR * 100:g} %% if its 8-DOF peak is "
                        f"below {LINEAR_RANGE_MAX_G:g} g, else {GOAL_LIMIT * 100:g} %%")
    p.set_defaults(handler=cmd_validate)


def _amplitude_label(a: float, taken: set[str]) -> str:
    label = f"A{a:.4f}" if a >= 1e-3 else f"A{a:.3g}"
    base, k = label, 2
    while label in taken:
        label, k = f"{base}_{k}", k + 1
    taken.add(label)
    return label


def _check_validate_options(args: argparse.Namespace) -> None:
    check_positive("--speed", args.speed)
    check_positive("--frequency", args.frequency)
    if args.periods < 1:
        raise InputError("", "--periods", "must be at least 1", args.periods)
    check_open_range("--small-g", args.small_g, 0.0, MAX_TARGET_G, f"0 and {MAX_TARGET_G:g} g")
    check_open_range("--large-g", args.large_g, 0.0, MAX_TARGET_G, f"0 and {MAX_TARGET_G:g} g")
    for a in args.amplitudes or ():
        check_finite("--amplitudes", a)


def cmd_validate(args: argparse.Namespace) -> int:
    _check_validate_options(args)
    vehicle = load_vehicle_option(args.vehicle, args.cg_factor)
    if args.amplitudes:
        for a in args.amplitudes:
            check_open_range("--amplitudes", a, 0.0, vehicle.max_steer_rad,
                             f"0 and max_steer = {vehicle.max_steer_rad:g} rad of {vehicle.name}")
    out = make_out_dir(args.out)

    from .csvlog import write_csv
    from .experiments.sine_steer import amplitude_for_peak, run_sine_steer, sine_steer_columns
    from .plots.validation import peak_lat_acc_g, plot_sine_steer

    if args.amplitudes:
        taken: set[str] = set()
        plan = [dict(label=_amplitude_label(a, taken), role="given", target_g=None, amplitude=a)
                for a in args.amplitudes]
    else:
        plan = [dict(label="small", role="small", target_g=args.small_g, amplitude=None),
                dict(label="large", role="large", target_g=args.large_g, amplitude=None)]

    duration = args.periods / args.frequency + SETTLE_S
    print(f"Experiment 1 (paper Fig. 4): planner model vs 8-DOF model, {vehicle.name} "
          f"({vehicle.description})")
    print(f"  {args.frequency:g} Hz sine steer, {args.periods} period(s) + {SETTLE_S:g} s straight, "
          f"{args.speed:g} m/s, dt = {DT_S * 1000:g} ms ({duration:g} s per run); outputs in {out}/")

    runs: list[dict[str, Any]] = []
    failed = 0
    n = len(plan)
    for i, item in enumerate(plan, 1):
        what = (f"{item['role']} amplitude ({item['target_g']:g} g target)" if item["target_g"] is not None
                else f"amplitude {item['label']}")
        print(f"[{i}/{n}] {what}: ", end="", flush=True)
        t0 = time.perf_counter()
        capped = False
        a = item["amplitude"]
        try:
            if a is None:
                a = amplitude_for_peak(vehicle, item["target_g"], args.frequency, args.speed)
                capped = a >= vehicle.max_steer_rad * (1 - 1e-9)
            print(f"A = {a:.4f} rad ({math.degrees(a):.2f} deg) ... ", end="", flush=True)
            result = run_sine_steer(vehicle, a, frequency_hz=args.frequency, speed_mps=args.speed,
                                    periods=args.periods, settle_s=SETTLE_S, dt_s=DT_S)
        except RuntimeError as exc:  # integrator failure (CasADi raises RuntimeError)
            reason = " ".join(str(exc).split())[:300]
            print(f"FAILED after {time.perf_counter() - t0:.1f} s: {reason}")
            runs.append(dict(label=item["label"], role=item["role"], target_g=item["target_g"],
                             amplitude_rad=a if a is not None else math.nan, failed=True, error=reason))
            failed += 1
            continue
        csv_path = out / f"sine_steer_{item['label']}.csv"
        png_path = out / f"sine_steer_{item['label']}.png"
        cols, units = sine_steer_columns(result)
        write_csv(csv_path, cols, units)
        plot_sine_steer(result, png_path)
        elapsed = time.perf_counter() - t0
        print(f"done in {elapsed:.1f} s")
        g8, gp = peak_lat_acc_g(result)
        target_reached = None
        if item["target_g"] is not None:
            target_reached = abs(gp - item["target_g"]) <= TARGET_TOLERANCE * item["target_g"]
            if not target_reached:
                why = (f"A is capped at the steering limit {vehicle.max_steer_rad:g} rad" if capped
                       else "the amplitude search did not converge")
                print(f"      note: {item['target_g']:g} g target not reached (planner peak {gp:.3f} g): {why}")
        if item["role"] == "small":
            goal = GOAL_LINEAR
        elif item["role"] == "large":
            goal = GOAL_LIMIT
        else:
            goal = GOAL_LINEAR if g8 < LINEAR_RANGE_MAX_G else GOAL_LIMIT
        e_r = result.nrmse.get("yaw_rate", math.nan)
        runs.append(dict(
            label=item["label"], role=item["role"], target_g=item["target_g"], amplitude_rad=a,
            amplitude_capped_at_max_steer=capped, target_reached=target_reached, peak_lat_acc_g_8dof=g8, peak_lat_acc_g_planner=gp,
            nrmse_yaw_rate=e_r, nrmse_lat_acc=result.nrmse.get("lat_acc", math.nan),
            nrmse_v_y=result.nrmse.get("v_y", math.nan), goal_nrmse_yaw_rate=goal,
            goal_met=bool(math.isfinite(e_r) and e_r <= goal), csv=csv_path.name, png=png_path.name,
            run_time_s=elapsed, failed=False))

    _print_validate_summary(runs)
    summary_path = out / "validate_summary.json"
    _write_validate_json(summary_path, vehicle, args, runs)
    files = [summary_path.name] + [f for r in runs if not r["failed"] for f in (r["csv"], r["png"])]
    print(f"\nWrote to {out}/: {', '.join(files)}")
    return EXIT_FAILURE if failed else EXIT_OK


def _print_validate_summary(runs: list[dict[str, Any]]) -> None:
    headers = ("run", "A [rad]", "A [deg]", "peak a_y 8-DOF [g]", "peak a_y planner [g]",
               "NRMSE yaw rate", "NRMSE lat acc", "NRMSE v_y", "goal (yaw rate)", "result")
    rows = []
    for r in runs:
        if r["failed"]:
            rows.append((r["label"], f"{r['amplitude_rad']:.4f}", f"{math.degrees(r['amplitude_rad']):.2f}",
                         "-", "-", "-", "-", "-", "-", "run failed"))
            continue
        rows.append((
            r["label"], f"{r['amplitude_rad']:.4f}", f"{math.degrees(r['amplitude_rad']):.2f}",
            f"{r['peak_lat_acc_g_8dof']:.3f}", f"{r['peak_lat_acc_g_planner']:.3f}",
            _pct(r["nrmse_yaw_rate"]), _pct(r["nrmse_lat_acc"]), _pct(r["nrmse_v_y"]),
            f"<= {r['goal_nrmse_yaw_rate'] * 100:g} %",
            ("met" if r["goal_met"] else "goal missed") + ("" if r["target_reached"] is not False
                                                            else " (g target not reached)")))
    print("\nSummary")
    print(format_table(headers, rows, right=(False,) + (True,) * 8 + (False,)))
    print("  NRMSE = RMS(planner - 8dof) / RMS(8dof) over the whole run (sine and settle).")
    done = [r for r in runs if not r["failed"]]
    met = sum(r["goal_met"] for r in done)
    verdict = "all goals met" if done and met == len(runs) else "goal missed"
    print(f"  Yaw-rate goals: {met} of {len(runs)} met -> {verdict}.")


def _write_validate_json(path: Path, vehicle, args: argparse.Namespace, runs: list[dict[str, Any]]) -> None:
    clean = [{k: (_json_number(v) if isinstance(v, float) else v) for k, v in r.items()} for r in runs]
    data = {
        "experiment": "Experiment 1 (paper Fig. 4): double-track planner model vs 8-DOF model, sine steer",
        "ltplan_version": __version__,
        "vehicle": vehicle.name,
        "vehicle_description": vehicle.description,
        "vehicle_source_file": vehicle.source_file,
        "cg_height_factor": args.cg_factor,
        "speed_mps": args.speed,
        "frequency_hz": args.frequency,
        "periods": args.periods,
        "settle_s": SETTLE_S,
        "dt_s": DT_S,
        "max_steer_rad": vehicle.max_steer_rad,
        "definitions": {
            "nrmse": NRMSE_DEFINITION,
            "peak_lat_acc_g": "max |lateral acceleration| over the run / 9.81 m/s^2, per model",
            "amplitude": "road-wheel angle amplitude A of delta(t) = A sin(2 pi f t) [rad]",
            "target_g": "peak lateral acceleration target of the planner model used to choose A "
                        "(null when A was given with --amplitudes)",
            "target_reached": f"planner peak within {TARGET_TOLERANCE:.0%} of target_g (null without a target)",
            "goal_nrmse_yaw_rate": f"yaw-rate NRMSE goal: {GOAL_LINEAR} for the small (linear-range) amplitude, "
                                   f"{GOAL_LIMIT} for the large; a given amplitude counts as small if its "
                                   f"8-DOF peak is below {LINEAR_RANGE_MAX_G} g",
            "F_X": "total longitudinal force of the speed controller (8-DOF: split into wheel torques "
                   "by static axle load)",
        },
        "runs": clean,
        "all_goals_met": bool(runs) and all(r.get("goal_met", False) for r in runs),
    }
    path.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")


# =============================================================================================
# ltplan run
# =============================================================================================

def _add_run_parser(subparsers) -> None:
    p = _make_subparser(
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
            "exit status: 0 completed, 1 the run did not complete (collision, stopped with no\n"
            "collision-free plan, numerical failure) or left the road, 2 bad input, 130 interrupted"))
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
    p.add_argument("--solver", choices=("ipopt", "fatrop"), default="ipopt",
                   help="NLP solver: ipopt (default) or fatrop (the same NLP in stage-wise form, "
                        "Riccati-based interior point: shorter worst-case steps, slower median)")
    add_out_option(p, "run-out")
    p.add_argument("--no-plots", action="store_true", help="write the CSV and summary only")
    p.set_defaults(handler=cmd_run)


def _scenario_from_args(args: argparse.Namespace):
    """The scenario with the command-line overrides applied (each validated, naming its option)."""
    import dataclasses

    from .models import planner_name
    from .scenario import load_scenario

    scenario = load_scenario(args.scenario)
    changes: dict[str, Any] = {}
    if args.planner is not None:
        changes["model"] = planner_name(args.planner, "", "--planner")
    if args.horizon is not None:
        changes["horizon"] = args.horizon
    if args.a_y_max_g is not None:
        changes["a_y_max_mps2"] = check_open_range("--a-y-max-g", args.a_y_max_g, 0.0, 2.0) * 9.81
    if changes:
        try:
            scenario = scenario.with_planner(**changes)
        except InputError as exc:  # PlannerConfig's own check, named as the option
            raise InputError("", f"--{exc.field.replace('_', '-')}", exc.reason, exc.value) from None
    if args.vehicle is not None or args.cg_factor is not None:
        cg = scenario.cg_height_factor if args.cg_factor is None else args.cg_factor
        spec = scenario.vehicle_spec if args.vehicle is None else args.vehicle
        scenario = dataclasses.replace(scenario, vehicle=load_vehicle_option(spec, cg), vehicle_spec=spec,
                                       cg_height_factor=cg)
    scenario = scenario.with_solver(solver=args.solver, codegen=args.codegen)
    if args.duration is not None:
        scenario = dataclasses.replace(scenario, duration_s=check_open_range("--duration", args.duration, 0.0, 600.0))
    return scenario


def cmd_run(args: argparse.Namespace) -> int:
    from .runner import run_label, run_to_dir

    scenario = _scenario_from_args(args)
    vehicle, cfg = scenario.vehicle, scenario.planner
    out = make_out_dir(args.out)
    label = run_label(scenario, vehicle)
    print(f"Scenario {scenario.name}: {scenario.description}")
    print(f"  planner {cfg.model}, N = {cfg.horizon}, T_s = {cfg.ts_s:g} s, vehicle {vehicle.name}"
          + (f", |a_y| <= {cfg.a_y_max_mps2 / 9.81:.2f} g" if cfg.a_y_max_mps2 else "")
          + f"; {scenario.duration_s:g} s simulated; outputs in {out}/")
    print("  building the NLP ...", end=" ", flush=True)
    t0 = time.perf_counter()
    from .planner import Planner

    planner = Planner(vehicle, cfg, scenario.solver)
    plant = None
    if args.plant == "8dof":
        from .closedloop import EightDofPlant

        plant = EightDofPlant(vehicle, planner.model, scenario.road)
        label += "_closed_loop"
    print(f"done in {time.perf_counter() - t0:.1f} s", flush=True)
    progress = _progress_printer("  ")
    result = run_to_dir(scenario, out, label, progress=progress, plots=not args.no_plots, planner=planner,
                        plant=plant)
    sm = result.summary
    if sys.stdout.isatty():
        print()
    print(f"  {sm['steps']} steps in {sm['wall_time_s']:.1f} s; solve time median {sm['solve_time_ms']['median']:.1f} ms, "
          f"p95 {sm['solve_time_ms']['p95']:.1f} ms, max {sm['solve_time_ms']['max']:.1f} ms; "
          f"{sm['non_converged_steps']} non-converged step(s)")
    clear = ", ".join(f"{n}: {c:.2f} m" for n, c in zip(result.log.obstacle_names, sm["min_clearance_m"]))
    print(f"  collision: {'YES' if sm['collision'] else 'no'}; within road: {'yes' if sm['within_road'] else 'NO'}; "
          f"min clearance {clear or '-'}; peak |a_y| {sm['max_abs_lat_acc_g']:.2f} g")
    print(f"Wrote {result.csv_path.name}" + "".join(f", {f.name}" for f in result.figures)
          + f", {label}_summary.json to {out}/")
    if plant is not None:
        m = plant.metrics()
        print(f"  closed loop (8-DOF): lateral tracking error max {m['lateral_error_max_m']:.2f} m, "
              f"RMS {m['lateral_error_rms_m']:.3f} m; yaw-rate error max {m['yaw_rate_error_max_radps']:.3f} rad/s; "
              f"peak {m['peak_lat_acc_g']:.2f} g; load-transfer ratio {m['peak_load_transfer_ratio']:.2f}; "
              f"tracker saturated {m['saturation_time_s']:.2f} s; footprint collision "
              f"{'YES' if m['collision'] else 'no'}")
    counts = sm["fallback_counts"]
    print(f"  outcome: {sm['outcome']}; fallbacks: {counts['shifted']} shifted plan, {counts['emergency']} emergency plan")
    return EXIT_FAILURE if sm["outcome"] != "completed" or not sm["within_road"] else EXIT_OK


def _progress_printer(indent: str) -> Callable[[int, int, dict], None]:
    """A one-line progress display (carriage return), at most about ten updates a second."""
    state = {"last": 0.0, "decile": -1}
    tty = sys.stdout.isatty()

    def show(step: int, total: int, row: dict) -> None:
        now = time.perf_counter()
        text = (f"{indent}[{'#' * int(30 * step / total):<30}] step {step}/{total}  t = {row['t']:5.1f} s  "
                f"s = {row['s']:6.1f} m  solve {row['solve_time'] * 1e3:5.1f} ms")
        if tty:  # redraw one line, about ten times a second
            if step == total or now - state["last"] >= 0.1:
                state["last"] = now
                print("\r" + text, end="", flush=True)
        elif (decile := 10 * step // total) != state["decile"]:  # a log file: one line per 10 %
            state["decile"] = decile
            print(text, flush=True)

    return show


# =============================================================================================
# ltplan paper
# =============================================================================================

def _add_paper_parser(subparsers) -> None:
    p = _make_subparser(
        subparsers, "paper", help="reproduce the paper's results (experiments 1-4) and the closed loop (5), with a report",
        description=(
            "Reproduce the results of Ahmed & Shim on built-in defaults: experiment 1 (sine steer,\n"
            "Fig. 4), experiments 2 and 3 (the paper scenario at N = 25 with |a_y| <= 0.3 g and at\n"
            "N = 13 without it; particle, kinematic and the new planner with the SUV at 0.95 and\n"
            "1.05 h_cg; Figs. 7-10) and experiment 4 (solve-time table beside the paper's Table 1).\n"
            "Checks the paper's five findings and states, with the numbers, whether each reproduced.\n"
            "Experiment 5 (the paper's future work): every planner x both SUV variants x both horizons\n"
            "in closed loop, the 8-DOF vehicle driven by a tracking NMPC, with a verdict on the claim.\n\n"
            "Writes into --out: every run's CSV (written as it goes), fig4/7/8/9/10 PNGs, report.md,\n"
            "a self-contained report.html and summary.json (the numbers behind every claim).\n"
            "The first run compiles the planners' NLPs to C (about 2 minutes; cached afterwards)."),
        epilog=("examples:\n  ltplan paper\n  ltplan paper --out my-results --no-codegen\n  ltplan paper --quick\n\n"
                "exit status: 0 done (findings reproduced or not), 1 a run collided, 2 bad input, 130 interrupted"))
    add_out_option(p, "paper-out")
    p.add_argument("--quick", action="store_true",
                   help="shortened runs (11 s scenario, one sine-steer amplitude): a smoke test, not the reproduction")
    p.add_argument("--no-codegen", action="store_true",
                   help="do not compile the planner NLPs to C (no compile wait; slower solves in the timing table)")
    p.add_argument("--no-closed-loop", action="store_true", help="skip experiment 5 (closed loop)")
    p.add_argument("--baseline-steps", type=int, default=110, metavar="K",
                   help="time the paper-style baseline (Opti, MX, no expand, no codegen) on the first K steps "
                        "(through the evasive manoeuvre) of one run per planner and horizon, for the timing "
                        "table; 0 to skip")
    p.set_defaults(handler=cmd_paper)


def cmd_paper(args: argparse.Namespace) -> int:
    from .experiments.paper import run_paper
    from .report import write_report

    if not 0 <= args.baseline_steps <= 1000:
        raise InputError("", "--baseline-steps", "must be from 0 to 1000", args.baseline_steps)
    out = make_out_dir(args.out)
    print(f"Reproducing Ahmed & Shim (experiments 1-4, and 5: the closed loop){' in QUICK mode' if args.quick else ''}; outputs in {out}/")
    res = run_paper(out, quick=args.quick, codegen=not args.no_codegen, progress=lambda m: print(m, flush=True),
                    step_progress=_progress_printer("      "), baseline_steps=args.baseline_steps,
                    closed_loop=not args.no_closed_loop)
    if sys.stdout.isatty():
        print()
    print("Writing figures and report ...", flush=True)
    command = (f"ltplan paper --out {args.out}" + (" --quick" if args.quick else "")
               + (" --no-codegen" if args.no_codegen else "") + f" --baseline-steps {args.baseline_steps}")
    summary = write_report(res, command=command)
    print("\nFindings:")
    for f in summary["findings"]:
        print(f"  {f['id']}. {f['verdict'].upper():15s} {f['claim']}")
    print("\nSolve time per step (ms, this machine) vs the paper's Table 1:")
    rows = [[t["planner"], t["horizon"], f"{t['mean_ms']:.1f}", f"{t['median_ms']:.1f}", f"{t['p95_ms']:.1f}",
             f"{t['paper_mean_ms']:.0f}", f"{t['speedup_vs_paper']:.0f}x",
             f"{t['paper_style_mean_ms']:.1f}" if "paper_style_mean_ms" in t else "-"] for t in summary["timing"]]
    print(format_table(["planner", "N", "mean", "median", "p95", "paper mean", "paper/ltplan", "paper-style here"], rows))
    exp5 = summary.get("experiment5")
    if exp5:
        print(f"\nExperiment 5 (closed loop, 8-DOF + tracking NMPC): the paper's claim is {exp5['verdict']['verdict'].upper()}")
        for text in exp5["verdict"]["statements"]:
            print(f"  {text}")
    print(f"\nDone in {res.wall_time_s:.0f} s (compiling {res.compile_time_s:.0f} s). Report: {out}/report.html, "
          f"{out}/report.md; numbers: {out}/summary.json")
    if res.interrupted:
        raise KeyboardInterrupt
    collided = any(r.summary["collision"] for r in res.runs)
    return EXIT_FAILURE if collided else EXIT_OK


# =============================================================================================
# Subcommand registry  <<< add new subcommands here >>>
# =============================================================================================
# Each entry is an ``_add_<name>_parser(subparsers)`` function that builds the subcommand's
# parser with _make_subparser(...) and sets ``handler=<function(args) -> int>``. Planned:
# ``_add_run_parser`` (one scenario) and ``_add_paper_parser`` (all five experiments).
# Help lists the subcommands in this order.

SUBCOMMANDS: list[Callable[[Any], None]] = [
    _add_vehicles_parser,
    _add_validate_parser,
    _add_run_parser,
    _add_paper_parser,
]


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog=PROG, allow_abbrev=False, formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Vehicle-aware NMPC motion planning (particle, kinematic and load-transfer "
                    "double-track planners) with an 8-DOF vehicle model.",
        epilog="Run 'ltplan COMMAND --help' for the options of a command.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.set_defaults(handler=None)
    subparsers = parser.add_subparsers(title="commands", metavar="COMMAND", parser_class=_Parser)
    for add in SUBCOMMANDS:
        add(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``ltplan`` command; returns the exit status (0 ok, 1 failure, 2 bad input, 130 Ctrl-C).

    SIGTERM is handled like Ctrl-C (it raises :class:`KeyboardInterrupt` in the command), so a
    terminated run also keeps its outputs so far and says where they are.
    """
    parser = build_parser()
    try:
        args, extra = parser.parse_known_args(None if argv is None else list(argv))
        if extra:
            prog = getattr(args, "command_prog", PROG)
            raise UsageError(f"unrecognized arguments: {' '.join(extra)} (see '{prog} --help')")
    except UsageError as exc:
        _error_line(str(exc))
        return EXIT_USAGE
    except SystemExit as exc:  # --help, --version
        return exc.code if isinstance(exc.code, int) else EXIT_OK
    if args.handler is None:
        names = ", ".join(sorted(parser._subparsers._group_actions[0].choices))  # type: ignore[union-attr]
        _error_line(f"no command given; choose one of {names} (see '{PROG} --help')")
        return EXIT_USAGE
    import signal

    def _terminate(signum, frame):
        raise KeyboardInterrupt(f"signal {signum}")

    try:
        previous_sigterm = signal.signal(signal.SIGTERM, _terminate)
    except (ValueError, OSError, AttributeError):  # not the main thread, or no SIGTERM here
        previous_sigterm = None
    try:
        return int(args.handler(args) or 0)
    except InputError as exc:
        _error_line(exc.message)
        return EXIT_USAGE
    except KeyboardInterrupt:
        out = getattr(args, "out", None)
        files = sorted(p.name for p in Path(out).iterdir() if p.is_file()) if out and Path(out).is_dir() else []
        listed = ", ".join(files[:8]) + (f" and {len(files) - 8} more" if len(files) > 8 else "")
        where = f"outputs written so far are in {out}/: {listed}" if files else "no outputs were written"
        print(file=sys.stdout, flush=True)
        print(f"{PROG}: interrupted; {where}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # e.g. `ltplan vehicles | head -1`
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_FAILURE
    finally:
        if previous_sigterm is not None:
            signal.signal(signal.SIGTERM, previous_sigterm)


if __name__ == "__main__":
    sys.exit(main())
