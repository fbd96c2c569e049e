"""``ltplan export-commonroad SCENARIO OUT.xml``: an ltplan scenario as a CommonRoad scenario.

The CLI registers it with :func:`add_arguments` (the sub-parser's options) and :func:`run`
(returns the exit status); see :mod:`.writer` for what is written.
"""

from __future__ import annotations

import argparse

HELP = "write an ltplan scenario (built-in name or TOML file) as a CommonRoad XML scenario"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", metavar="SCENARIO", help="built-in scenario name (paper, curve) or a .toml file")
    parser.add_argument("out", metavar="OUT.xml", help="CommonRoad XML file to write")
    parser.add_argument("--left-lane", choices=("opposite", "same"), default="opposite",
                        help="driving direction of the lane left of the ego lane (default: opposite, as in the "
                             "paper's overtaking scenario)")
    parser.add_argument("--dt", type=float, default=None, metavar="SECONDS",
                        help="CommonRoad time step [s] (default: the scenario's planner sample time)")


def run(args: argparse.Namespace) -> int:
    from ..errors import InputError
    from ..loading import load_scenario
    from . import export_scenario

    if not str(args.out).lower().endswith(".xml"):
        raise InputError("", "OUT.xml", "the output file must end in .xml", args.out)
    if args.dt is not None and not (0.0 < args.dt <= 1.0):
        raise InputError("", "--dt", "must lie in (0, 1] s", args.dt)
    if str(args.scenario).lower().endswith(".xml"):
        raise InputError("", "SCENARIO", "is already a CommonRoad file", args.scenario)
    scenario = load_scenario(args.scenario)
    path = export_scenario(scenario, args.out, left_direction=args.left_lane, dt_s=args.dt)
    moving = sum(1 for o in scenario.obstacles if any(getattr(o, a) for a in ("v_t_mps", "v_n_mps", "a_t_mps2",
                                                                                  "a_n_mps2")))
    print(f"Wrote {path}: scenario {scenario.name}, road {scenario.road.length_m:.0f} m, "
          f"{len(scenario.obstacles) - moving} static and {moving} dynamic obstacle(s), {scenario.duration_s:g} s")
    return 0
