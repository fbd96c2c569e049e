"""``ltplan suite``: the built-in scenario suite through every planner, one table (:mod:`ltplan.suite`)."""

from __future__ import annotations

import argparse
import json
import sys
import time

from .common import EXIT_FAILURE, EXIT_OK, add_out_option, format_table, make_out_dir, make_subparser

PLANNERS = ("particle", "kinematic", "new")


def add_parser(subparsers) -> None:
    p = make_subparser(
        subparsers, "suite", help="run the scenario suite for every planner and print one table",
        description=(
            "Run the built-in scenario suite (ltplan/data/suite/*.toml: static and braking cars,\n"
            "cut-ins from both sides, curves of 100-300 m radius, an S-road, narrow gaps that are just\n"
            "passable and just not, a blocked road, a slalom, 10-30 m/s, every preset vehicle, CG\n"
            "variants) through each planner and horizon, and print one table: the expected outcome\n"
            "(pass: drive on without collision, every body corner on the road; stop: stop without\n"
            "collision), the outcome, whether it met the expectation, collision, least clearance\n"
            "(continuous time) and road margin of the body's corners, least wheel load (planned and\n"
            "driven, new planner), steps over the time budget, fallback steps, solve times (median,\n"
            "p95, max) and the longest whole step.\n\n"
            "Writes into --out: each run's CSV log, plan file and summary (as 'ltplan run' does, without\n"
            "plots), suite.csv (the table) and suite.json (the rows and the totals per planner)."),
        epilog=("examples:\n  ltplan suite\n  ltplan suite --planners new --horizons 13 25\n"
                "  ltplan suite --scenarios slalom gap_180cm_suv --planners particle new --json\n"
                "  ltplan suite --list\n\n"
                "exit status: 0 every run met its expectation, 1 some did not, 2 bad input, 130 interrupted"))
    p.add_argument("--planners", nargs="+", default=list(PLANNERS), metavar="MODEL",
                   help="planner models (particle, kinematic, new)")
    p.add_argument("--horizons", nargs="+", type=int, default=[25], metavar="N",
                   help="prediction horizons N")
    p.add_argument("--scenarios", nargs="+", default=None, metavar="NAME",
                   help="run only these suite scenarios (names as --list shows them)")
    p.add_argument("--codegen", action="store_true",
                   help="compile each planner's NLP to C first (cached; faster solves, a T_s step budget)")
    from ..solvers import available_solvers

    p.add_argument("--solver", choices=available_solvers(), default="ipopt", help="solver back end (default ipopt)")
    from ..config import COLLISIONS, CONSTRAINT_MODES, PlannerConfig

    p.add_argument("--constraints", choices=CONSTRAINT_MODES, default=None,
                   help=f"the planners' constraint handling (default: each scenario's, {PlannerConfig.constraints} "
                        "unless it says)")
    p.add_argument("--collision", choices=COLLISIONS, default=None,
                   help=f"the planners' collision model (default: each scenario's, {PlannerConfig.collision} unless "
                        "it says)")
    p.add_argument("--collision-circles", type=int, default=None, metavar="K",
                   help="circles covering the ego's body in the circle collision model (default: each scenario's, "
                        f"{PlannerConfig.collision_circles} unless it says)")
    p.add_argument("--json", action="store_true", help="print the rows and totals as JSON instead of the table")
    p.add_argument("--list", action="store_true", help="list the suite's scenarios and their expectations, and exit")
    add_out_option(p, "suite-out")
    p.set_defaults(handler=cmd_suite)


def _list() -> int:
    from ..scenario import load_scenario
    from ..suite import suite_files

    rows = []
    for path in suite_files():
        sc = load_scenario(path)
        rows.append([sc.name, sc.category, sc.expected, sc.vehicle.name, f"{sc.ego_speed_mps:g}", sc.description])
    print(format_table(["scenario", "category", "expected", "vehicle", "v0 [m/s]", "description"], rows,
                       right=[False, False, False, False, True, False]))
    print(f"  {len(rows)} scenarios in {suite_files()[0].parent}/")
    return EXIT_OK


def _check(args) -> list[str]:
    """The canonical planner names (the horizons checked); bad ones name their option."""
    from ..errors import InputError
    from ..models import planner_name

    models = [planner_name(m, "", "--planners") for m in args.planners]
    for n in args.horizons:
        if not 1 <= n <= 200:
            raise InputError("--horizons", "", f"N = {n}: must lie in [1, 200]")
    return models


def cmd_suite(args: argparse.Namespace) -> int:
    if args.list:
        return _list()
    from ..suite import run_case, suite_files, table_rows, totals

    models = _check(args)
    changes = {k: v for k, v in (("constraints", args.constraints), ("collision", args.collision),
                                 ("collision_circles", args.collision_circles)) if v is not None}
    files = suite_files(args.scenarios)
    out = make_out_dir(args.out)
    cases = [(path, m, n) for m in models for n in args.horizons for path in files]
    say = (lambda *a, **k: print(*a, file=sys.stderr, **k)) if args.json else print
    say(f"Suite: {len(files)} scenarios x {len(models)} planner(s) x {len(args.horizons)} horizon(s) = "
        f"{len(cases)} runs; outputs in {out}/")
    rows, t0 = [], time.perf_counter()
    for i, (path, model, horizon) in enumerate(cases, 1):
        say(f"  [{i}/{len(cases)}] {path.stem}, {model} N = {horizon} ...", end=" ", flush=True)
        row = run_case(path, model, horizon, out, planner_changes=changes, codegen=args.codegen, solver=args.solver)
        rows.append(row)
        say(f"{row['outcome']} ({'met' if row['met'] else 'NOT met: ' + row['why']}) in {row['wall_s']:.0f} s",
            flush=True)
    headers, cells = table_rows(rows)
    _write_csv(out / "suite.csv", headers, cells)
    tot = totals(rows)
    public = [{k: v for k, v in r.items() if k != "summary"} for r in rows]
    (out / "suite.json").write_text(json.dumps({"rows": public, "totals": tot}, indent=2) + "\n", encoding="utf-8")
    if args.json:
        print(json.dumps({"rows": public, "totals": tot}, indent=2))
    else:
        print(format_table(headers, cells, right=[False] * 6 + [False] + [True] * 11 + [False]))
        for key, t in tot.items():
            print(f"  {key}: {t['met']}/{t['runs']} met; {t['collisions']} collision(s); "
                  f"{t['wheel_lift_runs']} run(s) with wheel lift; {t['over_2ts_runs']} run(s) with a step over 2 T_s")
        print(f"Wrote suite.csv and suite.json to {out}/ ({time.perf_counter() - t0:.0f} s)")
    return EXIT_OK if all(r["met"] for r in rows) else EXIT_FAILURE


def _write_csv(path, headers, cells) -> None:
    import csv

    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(headers)
        w.writerows(cells)
