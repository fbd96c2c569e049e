"""``ltplan paper``: the paper's experiments 1-4 and the closed loop (5), with a report."""

from __future__ import annotations

import argparse
import os
import sys

from ..errors import InputError
from .common import EXIT_FAILURE, EXIT_OK, add_out_option, format_table, make_out_dir, make_subparser, progress_printer


def add_parser(subparsers) -> None:
    p = make_subparser(
        subparsers, "paper", help="reproduce the paper's results (experiments 1-4) and the closed loop (5), with a report",
        description=(
            "Reproduce the results of Ahmed & Shim on built-in defaults: experiment 1 (sine steer,\n"
            "Fig. 4), experiments 2 and 3 (the paper scenario at N = 25 with |a_y| <= 0.3 g and at\n"
            "N = 13 without it; particle, kinematic and the new planner with the SUV at 0.95 and\n"
            "1.05 h_cg; Figs. 7-10) and experiment 4 (solve-time table beside the paper's Table 1).\n"
            "Checks the paper's five findings and states, with the numbers, whether each reproduced\n"
            "(finding 5 from repeated, interleaved timing passes: 'undecided' if their spread\n"
            "straddles the criterion).\n"
            "Experiment 5 (the paper's future work): every planner x both SUV variants x both horizons\n"
            "in closed loop, the 8-DOF vehicle driven by a tracking NMPC, with a verdict on the claim.\n\n"
            "Writes into --out: every run's CSV (written as it goes), the figures (PNG), report.md,\n"
            "a self-contained report.html and summary.json (the numbers behind every claim).\n"
            "The first run compiles the planners' NLPs to C (cached afterwards; see 'ltplan cache')."),
        epilog=("examples:\n  ltplan paper\n  ltplan paper --out my-results --no-codegen\n  ltplan paper --quick\n\n"
                "exit status: 0 done (findings reproduced or not), 1 a run collided, 2 bad input, 130 interrupted"))
    add_out_option(p, "paper-out")
    p.add_argument("--quick", action="store_true",
                   help="shortened runs (11 s scenario, one sine-steer amplitude): a smoke test, not the reproduction")
    p.add_argument("--no-codegen", action="store_true",
                   help="do not compile the planner NLPs to C (no compile wait; slower solves in the timing table)")
    p.add_argument("--no-closed-loop", action="store_true", help="skip experiment 5 (closed loop)")
    p.add_argument("--baseline-steps", type=int, default=50, metavar="K",
                   help="time the paper-style baseline (Opti, MX, no expand, no codegen) on K of the solves "
                        "of one run per planner and horizon, spread evenly over the run: the same problems "
                        "and warm starts ltplan's solver got (for the timing table); 0 to skip")
    p.add_argument("--timing-repeats", type=int, default=5, metavar="K",
                   help="interleaved timing passes of the N = 13 planners behind finding 5, each replaying "
                        "the solves of a planner's experiment-3 run (at least 5 to decide it; 0 skips them and "
                        "leaves the finding unchecked)")
    p.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1), metavar="K",
                   help="processes for experiment 5's closed-loop runs (default: 2, or 1 on a one-core "
                        "machine); experiments 1-4 are timed in one process regardless")
    from ..config import CONSTRAINT_MODES

    p.add_argument("--closed-loop-constraints", choices=CONSTRAINT_MODES, default="hard",
                   help="experiment 5's planners with the paper's hard constraints, or with soft ones (exact L1 "
                        "slacks on the road bound of the body's corners, collision and |a_y| rows), so that the "
                        "NLP stays feasible from any measured state")
    p.set_defaults(handler=cmd_paper)


def cmd_paper(args: argparse.Namespace) -> int:
    if not 0 <= args.baseline_steps <= 1000:
        raise InputError("", "--baseline-steps", "must be from 0 to 1000", args.baseline_steps)
    if not 0 <= args.timing_repeats <= 50:
        raise InputError("", "--timing-repeats", "must be from 0 to 50", args.timing_repeats)
    if not 1 <= args.workers <= 64:
        raise InputError("", "--workers", "must be from 1 to 64", args.workers)
    out = make_out_dir(args.out)

    from ..experiments.design import planner_display_name
    from ..experiments.paper import run_paper
    from ..report import write_report

    print(f"Reproducing Ahmed & Shim (experiments 1-4, and 5: the closed loop){' in QUICK mode' if args.quick else ''}; "
          f"outputs in {out}/")
    res = run_paper(out, quick=args.quick, codegen=not args.no_codegen, progress=lambda m: print(m, flush=True),
                    step_progress=progress_printer("      "), baseline_steps=args.baseline_steps,
                    closed_loop=not args.no_closed_loop, timing_repeats=args.timing_repeats,
                    workers=args.workers, closed_loop_constraints=args.closed_loop_constraints)
    if sys.stdout.isatty():
        print()
    print("Writing figures and report ...", flush=True)
    command = (f"ltplan paper --out {args.out}" + (" --quick" if args.quick else "")
               + (" --no-codegen" if args.no_codegen else "") + f" --baseline-steps {args.baseline_steps}"
               + f" --timing-repeats {args.timing_repeats}"
               + (" --closed-loop-constraints soft" if args.closed_loop_constraints == "soft" else ""))
    summary = write_report(res, command=command)
    print("\nFindings:")
    for f in summary["findings"]:
        print(f"  {f['id']}. {f['verdict'].upper():15s} {f['claim']}")
        print(f"     {f['reason']}")
    print("\nSolve time per step (ms, this machine) vs the paper's Table 1:")
    rows = [[planner_display_name(t["planner"]), t["horizon"], f"{t['mean_ms']:.1f}", f"{t['median_ms']:.1f}",
             f"{t['p95_ms']:.1f}", f"{t['paper_mean_ms']:.0f}", f"{t['speedup_vs_paper']:.0f}x",
             f"{t['paper_style_mean_ms']:.1f}" if "paper_style_mean_ms" in t else "-"] for t in summary["timing"]]
    print(format_table(["planner", "N", "mean", "median", "p95", "paper mean", "paper/ltplan", "paper-style here"], rows))
    exp5 = summary.get("experiment5")
    if exp5:
        print(f"\nExperiment 5 (closed loop, 8-DOF + tracking NMPC, {args.closed_loop_constraints} constraints): "
              f"the paper's claim is "
              f"{exp5['verdict']['verdict'].upper()}")
        for text in exp5["verdict"]["statements"]:
            print(f"  {text}")
    print(f"\nDone in {res.wall_time_s:.0f} s (compiling {res.compile_time_s:.0f} s). Report: {out}/report.html, "
          f"{out}/report.md; numbers: {out}/summary.json")
    if res.interrupted:
        raise KeyboardInterrupt
    collided = any(r.summary["collision"] for r in res.runs)
    return EXIT_FAILURE if collided else EXIT_OK
