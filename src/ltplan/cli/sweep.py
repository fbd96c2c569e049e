"""``ltplan sweep``: many cases of a scenario on Dask, with outcome maps (:mod:`ltplan.sweep`)."""

from __future__ import annotations

from ..sweep.command import DESCRIPTION, add_arguments, run
from .common import make_subparser


def add_parser(subparsers) -> None:
    parser = make_subparser(subparsers, "sweep", help="run a sweep of cases on Dask: outcome maps, Parquet/CSV results",
                            description=DESCRIPTION,
                            epilog="exit status: 0 every case ran, 1 some case failed, 2 bad input, 130 interrupted")
    add_arguments(parser)
    parser.set_defaults(handler=run)
