"""``ltplan view``: animate and compare runs in a self-contained HTML page (:mod:`ltplan.viewer`)."""

from __future__ import annotations

from ..viewer.command import DESCRIPTION, EPILOG, add_arguments, run
from .common import make_subparser


def add_parser(subparsers) -> None:
    parser = make_subparser(subparsers, "view", help="animate and compare runs in a self-contained HTML viewer",
                            description=DESCRIPTION, epilog=EPILOG)
    add_arguments(parser)
    parser.set_defaults(handler=run)
