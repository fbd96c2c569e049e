"""The ``ltplan view`` subcommand: runs -> one self-contained HTML viewer (and/or a GIF/MP4).

Registered in :mod:`ltplan.cli` by :func:`register`; :func:`add_arguments` and :func:`run`
are the parts (options; handler returning the exit status). Heavy imports happen in
:func:`run` only, so ``ltplan --help`` stays fast.
"""

from __future__ import annotations

import argparse
import math

DESCRIPTION = (
    "Write one self-contained HTML page (no server, no internet) that animates one or more runs\n"
    "on a shared time slider: the road, the ego footprints and the obstacles at each instant, the\n"
    "plan predicted at that step (from LABEL_plans.npz, when the run has one), and time plots\n"
    "(speed, lateral offset, yaw rate, lateral acceleration, steering; wheel loads and friction\n"
    "use for the new planner; tracking error in closed loop) with a cursor. A RUN is a run CSV\n"
    "(LABEL.csv of 'ltplan run' or 'ltplan paper') or a folder (every run CSV in it). Runs on\n"
    "different roads are refused.\n\n"
    "--video FILE.gif|FILE.mp4 renders the same animation with matplotlib (GIF needs no extra\n"
    "tools; MP4 needs ffmpeg).")
EPILOG = (
    "examples:\n  ltplan view run-out/paper_double_track_N25_suv.csv\n"
    "  ltplan view a/new.csv b/particle.csv --out compare.html\n"
    "  ltplan view paper-out/exp3_*.csv --video exp3.gif\n\n"
    "exit status: 0 written, 2 bad input (unreadable run, different roads, MP4 without ffmpeg)")
DEFAULT_OUT = "ltplan_view.html"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``ltplan view``."""
    parser.add_argument("runs", nargs="+", metavar="RUN", help="run CSV (LABEL.csv) or a folder of runs")
    parser.add_argument("--out", default=None, metavar="FILE.html",
                        help=f"the HTML page to write (default: {DEFAULT_OUT}, unless only --video is given)")
    parser.add_argument("--video", default=None, metavar="FILE", help="also render the animation to FILE.gif or FILE.mp4")
    parser.add_argument("--fps", type=float, default=10.0, help="video frames per second (10 with --every 1: real time)")
    parser.add_argument("--every", type=int, default=1, metavar="K", help="video: one frame every K logged steps")
    parser.add_argument("--title", default="", help="page title (default: the run names)")


def run(args: argparse.Namespace) -> int:
    """Write the page and/or the video; returns the exit status (0)."""
    from pathlib import Path

    from ..errors import InputError
    from .data import load_runs, page_data
    from .html import build_html

    video = None
    if args.video:
        from .video import check_video_path

        video = check_video_path(args.video)
        if not (math.isfinite(args.fps) and args.fps > 0):
            raise InputError("", "--fps", "must be a positive number", args.fps)
        if args.every < 1:
            raise InputError("", "--every", "must be a positive integer", args.every)
    if args.out and Path(args.out).suffix.lower() not in (".html", ".htm"):
        raise InputError("", "--out", "must end in .html", args.out)
    runs = load_runs(args.runs)
    data = page_data(runs, args.title)
    written = []
    if args.out or not video:
        out = Path(args.out or DEFAULT_OUT)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(build_html(data), encoding="utf-8")
        written.append(f"{out} ({out.stat().st_size / 1e6:.2f} MB)")
    if video:
        from .video import render_video

        print(f"rendering {video.name} ...", flush=True)
        render_video(data, video, fps=args.fps, every=args.every)
        written.append(f"{video} ({video.stat().st_size / 1e6:.2f} MB)")
    n_plans = sum(r.plans is not None for r in runs)
    print(f"{len(runs)} run(s) ({n_plans} with plans): " + ", ".join(r.name for r in runs))
    print("Wrote " + ", ".join(written))
    return 0
