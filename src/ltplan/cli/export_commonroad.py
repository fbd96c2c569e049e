"""``ltplan export-commonroad``: an ltplan scenario as a CommonRoad XML scenario (:mod:`ltplan.commonroad`)."""

from __future__ import annotations

from ..commonroad import command
from .common import make_subparser


def add_parser(subparsers) -> None:
    parser = make_subparser(
        subparsers, "export-commonroad", help=command.HELP,
        description="Write an ltplan scenario (a built-in name or a scenario .toml file) as a CommonRoad XML "
                    "scenario: the road as lanelets, the obstacles (constant-acceleration motion as "
                    "trajectories over the run), the ego's start and a goal region (docs/commonroad.md). "
                    "Needs the commonroad extra: pip install 'ltplan[commonroad]'.")
    command.add_arguments(parser)
    parser.set_defaults(handler=command.run)
