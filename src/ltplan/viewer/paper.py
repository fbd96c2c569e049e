"""The viewers that ``ltplan paper``'s report links: experiments 2 and 3 (the four planner runs
of each) and experiment 5 (the closed-loop runs, one viewer per horizon).

:func:`write_paper_viewers` writes ``viewer_exp2.html``, ``viewer_exp3.html`` and
``viewer_exp5_N<N>.html`` next to the runs in ``res.out_dir`` and returns ``(title, path)`` per
page written; runs without rows and groups with no run (interrupted reproduction) are left out.
"""

from __future__ import annotations

from pathlib import Path

from .html import write_viewer

__all__ = ["write_paper_viewers"]


def _groups(res) -> list[tuple[str, str, list[tuple[str, str]]]]:
    """(file stem, title, [(legend name, CSV file name)]) per viewer."""
    groups = []
    for exp, title in (("exp2", "Experiment 2: linear region (N = 25, |a_y| <= 0.3 g)"),
                       ("exp3", "Experiment 3: nonlinear region (N = 13)")):
        groups.append((f"viewer_{exp}", title, [(r.label, r.csv) for r in res.runs if r.experiment == exp]))
    for horizon in sorted({r.horizon for r in res.closed_loop}, reverse=True):
        runs = [(f"{r.planner_label} {r.cg_factor:g} h_cg", r.csv) for r in res.closed_loop if r.horizon == horizon]
        groups.append((f"viewer_exp5_N{horizon}", f"Experiment 5: closed loop, 8-DOF vehicle, N = {horizon}", runs))
    return groups


def _has_rows(csv: Path) -> bool:
    """True if ``csv`` exists with at least one row below its header (an interrupted run may have none)."""
    if not csv.is_file():
        return False
    with csv.open(encoding="utf-8") as fh:
        return sum(1 for _ in zip(range(2), fh)) == 2


def write_paper_viewers(res) -> list[tuple[str, Path]]:
    """Write the report's viewers for ``res`` (:class:`ltplan.experiments.paper.PaperResults`)."""
    out = Path(res.out_dir)
    written = []
    for stem, title, runs in _groups(res):
        runs = [(name, csv) for name, csv in runs if _has_rows(out / csv)]
        if runs:
            path = write_viewer([out / csv for _, csv in runs], out / f"{stem}.html",
                                names=[name for name, _ in runs], title=title)
            written.append((title, path))
    return written
