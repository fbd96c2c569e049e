"""Pictures and summary of a sweep: outcome maps, margin heat maps, ``sweep.md`` and ``sweep.html``.

Maps are drawn over the two map axes (``[map] x, y``), one panel per planner (columns) and
horizon/plant (rows). Where the sweep has further axes, a cell shows the worst outcome over them
(order: failed, collision, wheel lift, stopped, not followed, safe) and the worst margin (the
smallest clearance or wheel load, the largest load-transfer ratio or tracking error). Grid
sweeps are drawn as cells, random and Latin-hypercube samples as points.

The headline compares the new planner with the reference planners on the same axis points: at
each horizon and plant, on how many points each planner is safe, and on how many the new planner
is safe where every reference planner is not (and the reverse).
"""

from __future__ import annotations

import html
import math
from pathlib import Path

import numpy as np

from .spec import SweepSpec

#: Outcomes from worst to best, and their colours on the maps.
SEVERITY = ("failed", "collision", "wheel lift", "stopped", "not followed", "safe")
COLOURS = {"safe": "#4daf4a", "not followed": "#984ea3", "stopped": "#999999", "wheel lift": "#ff7f00",
           "collision": "#e41a1c", "failed": "#000000"}
#: Margin heat maps: column, title, "min" or "max" (the worst over other axes), scale factor.
MARGINS = (("min_clearance_m", "min clearance [m]", "min", 1.0),
           ("min_wheel_load_N", "min wheel load [kN]", "min", 1e-3),
           ("peak_ltr", "peak load-transfer ratio [-]", "max", 1.0),
           ("peak_abs_lat_acc_g", "peak |a_y| [g]", "max", 1.0),
           ("lateral_error_max_m", "max lateral tracking error [m]", "max", 1.0))
LABELS = {"particle": "particle", "kinematic": "kinematic", "double_track": "new"}


def _md_cell(text) -> str:
    """A GFM table cell: ``|`` escaped (``|a_y|`` in a run title would split the cell)."""
    return str(text).replace("|", "\\|")


def facets(spec: SweepSpec, frame) -> list[tuple[str, object]]:
    """``(title, rows)`` per planner x horizon x plant, in the sweep file's order."""
    out = []
    for horizon in spec.horizons:
        for plant in spec.plants:
            for planner in spec.planners:
                sel = frame[(frame["planner"] == planner) & (frame["horizon"] == horizon.n) & (frame["plant"] == plant)]
                if horizon.a_y_max_g is not None:
                    sel = sel[np.isclose(sel["a_y_max_g"].astype(float), horizon.a_y_max_g)]
                limit = f", |a_y| <= {horizon.a_y_max_g:g} g" if horizon.a_y_max_g else ""
                out.append((f"{LABELS.get(planner, planner)}, N = {horizon.n}{limit}, {plant}", sel))
    return out


def _worst_outcome(values) -> str:
    ranks = [SEVERITY.index(v) if v in SEVERITY else 0 for v in values]
    return SEVERITY[min(ranks)] if ranks else ""


def _panels(spec: SweepSpec):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n_cols = len(spec.planners)
    n_rows = len(spec.horizons) * len(spec.plants)
    fig, axes = plt.subplots(n_rows, n_cols, figsize=(3.6 * n_cols + 1.2, 3.0 * n_rows + 0.8), squeeze=False)
    return plt, fig, axes


def _grid(spec: SweepSpec, frame):
    """``(frame with _x, _y columns, sorted x values, sorted y values)`` (0 for a missing axis)."""
    x, y = spec.map_x, spec.map_y
    frame = frame.assign(_x=frame[x].astype(float) if x else 0.0, _y=frame[y].astype(float) if y else 0.0)
    return frame, sorted(frame["_x"].unique()), sorted(frame["_y"].unique())


def outcome_map(spec: SweepSpec, frame, path: Path) -> Path:
    """The outcome over the map axes, one panel per planner, horizon and plant."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    plt, fig, axes = _panels(spec)
    x, y = spec.map_x, spec.map_y
    frame, xs, ys = _grid(spec, frame)
    cmap = ListedColormap([COLOURS[o] for o in SEVERITY])
    for ax, (title, sel) in zip(axes.flat, facets(spec, frame)):
        if spec.method == "grid":
            img = np.full((len(ys), len(xs)), np.nan)
            for (xv, yv), group in sel.groupby(["_x", "_y"]):
                worst = _worst_outcome(group["outcome"])
                img[ys.index(yv), xs.index(xv)] = SEVERITY.index(worst)
            ax.imshow(img, origin="lower", cmap=cmap, vmin=-0.5, vmax=len(SEVERITY) - 0.5, aspect="auto")
            ax.set_xticks(range(len(xs)), [f"{v:g}" for v in xs], fontsize=7)
            ax.set_yticks(range(len(ys)), [f"{v:g}" for v in ys], fontsize=7)
        else:
            for outcome in SEVERITY:
                pts = sel[sel["outcome"] == outcome]
                if len(pts):
                    ax.scatter(pts["_x"], pts["_y"],
                               color=COLOURS[outcome], s=28, edgecolors="none")
        ax.set_title(title, fontsize=9)
        ax.set_xlabel(x or "", fontsize=8)
        ax.set_ylabel(y or "", fontsize=8)
    fig.legend(handles=[Patch(color=COLOURS[o], label=o) for o in reversed(SEVERITY)], loc="lower center",
               ncol=len(SEVERITY), fontsize=8, frameon=False)
    fig.suptitle(f"sweep {spec.name}: outcome" + (" (worst over the other axes)" if len(spec.axes) > 2 else ""),
                 fontsize=10)
    fig.tight_layout(rect=(0, 0.05, 1, 0.96))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def margin_map(spec: SweepSpec, frame, column: str, title: str, worst: str, scale: float, path: Path) -> Path | None:
    """A heat map of one margin metric (None if no case has it)."""
    values = frame[column].astype(float)
    if not np.isfinite(values).any():
        return None
    plt, fig, axes = _panels(spec)
    x, y = spec.map_x, spec.map_y
    frame, xs, ys = _grid(spec, frame)
    finite = values[np.isfinite(values)] * scale
    vmin, vmax = float(finite.min()), float(finite.max())
    if vmin == vmax:
        vmin, vmax = vmin - 1.0, vmax + 1.0
    im = None
    for ax, (ftitle, sel) in zip(axes.flat, facets(spec, frame)):
        if spec.method == "grid":
            img = np.full((len(ys), len(xs)), np.nan)
            for (xv, yv), group in sel.groupby(["_x", "_y"]):
                v = group[column].astype(float).to_numpy() * scale
                v = v[np.isfinite(v)]
                if v.size:
                    img[ys.index(yv), xs.index(xv)] = v.min() if worst == "min" else v.max()
            im = ax.imshow(img, origin="lower", cmap="viridis", vmin=vmin, vmax=vmax, aspect="auto")
            if len(xs) * len(ys) <= 64:
                for (i, j), v in np.ndenumerate(img):
                    if math.isfinite(v):
                        light = (v - vmin) / (vmax - vmin) > 0.6  # viridis is light at the top
                        ax.text(j, i, f"{v:.2g}", ha="center", va="center", fontsize=6, color="k" if light else "w")
            ax.set_xticks(range(len(xs)), [f"{v:g}" for v in xs], fontsize=7)
            ax.set_yticks(range(len(ys)), [f"{v:g}" for v in ys], fontsize=7)
        else:
            im = ax.scatter(sel["_x"], sel["_y"],
                            c=sel[column].astype(float) * scale, cmap="viridis", vmin=vmin, vmax=vmax, s=28)
        ax.set_title(ftitle, fontsize=9)
        ax.set_xlabel(x or "", fontsize=8)
        ax.set_ylabel(y or "", fontsize=8)
    if im is not None:
        fig.colorbar(im, ax=axes.ravel().tolist(), shrink=0.8, label=title)
    fig.suptitle(f"sweep {spec.name}: {title}" + (f" ({worst} over the other axes)" if len(spec.axes) > 2 else ""),
                 fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def outcome_counts(spec: SweepSpec, frame) -> list[tuple[str, dict]]:
    return [(title, {o: int((sel["outcome"] == o).sum()) for o in reversed(SEVERITY)} | {"cases": len(sel)})
            for title, sel in facets(spec, frame)]


def headline(spec: SweepSpec, frame) -> list[str]:
    """The paper's question on this sweep's points, one sentence per horizon and plant."""
    lines = []
    names = list(spec.axis_names)
    for horizon in spec.horizons:
        for plant in spec.plants:
            sel = frame[(frame["horizon"] == horizon.n) & (frame["plant"] == plant)]
            safe = {p: set() for p in spec.planners}
            points = set()
            for _, r in sel.iterrows():
                point = tuple(r[n] for n in names)
                points.add(point)
                if r["outcome"] == "safe":
                    safe[r["planner"]].add(point)
            limit = f" (|a_y| <= {horizon.a_y_max_g:g} g)" if horizon.a_y_max_g else ""
            parts = [f"{LABELS.get(p, p)} safe on {len(safe[p])}/{len(points)}" for p in spec.planners]
            text = f"N = {horizon.n}{limit}, {plant} plant: " + ", ".join(parts)
            refs = [p for p in spec.planners if p != "double_track"]
            if "double_track" in spec.planners and refs:
                only_new = [pt for pt in safe["double_track"] if all(pt not in safe[p] for p in refs)]
                only_refs = [pt for pt in points - safe["double_track"] if any(pt in safe[p] for p in refs)]
                text += (f"; the new planner is safe where no reference planner is on {len(only_new)} points, "
                         f"a reference planner is safe where the new one is not on {len(only_refs)}")
            lines.append(text + ".")
    return lines


def timing_lines(frame, timings: list[dict]) -> list[str]:
    """How long the sweep took and what a first case per worker cost."""
    lines = []
    for t in timings:
        if t.get("cases_run"):
            rate = t["cases_run"] / t["wall_s"] * 60 if t["wall_s"] > 0 else math.nan
            lines.append(f"{t['cases_run']} cases in {t['wall_s']:.0f} s ({rate:.1f} cases/min) on {t['where']}; "
                         f"solvers ready in {t.get('prebuild_s', 0):.1f} s before")
    first = frame[frame["process_case"] == 1]
    if len(first):
        setup = first["setup_s"].astype(float)
        lines.append(f"first case per worker process ({len(first)}): imports {first['import_s'].astype(float).max():.1f} s, "
                     f"scenario + planner + plant set-up {setup.min():.2f}-{setup.max():.2f} s "
                     f"(later cases {frame[frame['process_case'] > 1]['setup_s'].astype(float).median():.2f} s median)")
    cpu = (frame["setup_s"].astype(float).fillna(0) + frame["run_s"].astype(float).fillna(0)).sum()
    lines.append(f"case time summed over all cases: {cpu:.0f} s")
    return lines


def write_report(out: Path, spec: SweepSpec, frame, timings: list[dict]) -> dict[str, Path]:
    """Write the maps, ``sweep.md`` and ``sweep.html`` into ``out``; their paths."""
    figures = []
    if len(frame) and spec.axes:
        figures.append(("outcome", outcome_map(spec, frame, out / "map_outcome.png")))
        for column, title, worst, scale in MARGINS:
            p = margin_map(spec, frame, column, title, worst, scale, out / f"map_{column}.png")
            if p is not None:
                figures.append((title, p))
    counts = outcome_counts(spec, frame)
    heads = headline(spec, frame)
    times = timing_lines(frame, timings)
    failed = frame[frame["outcome"] == "failed"]
    cols = [o for o in reversed(SEVERITY)] + ["cases"]

    md = [f"# Sweep `{spec.name}`", "", spec.description, "",
          f"Base scenario: `{Path(spec.scenario_source).name}`; {len(frame)} cases "
          f"({spec.method}, axes: {', '.join(spec.axis_names) or 'none'}). Results: `results.parquet`, `results.csv`.",
          "", "## Headline", "", *[f"- {h}" for h in heads], "",
          "Outcomes: safe; wheel lift (a wheel load below 0 N: driven in closed loop, planned or quasi-static "
          "otherwise); collision; stopped (no collision-free plan); not followed (left the road, or in closed loop "
          "the tracker saturated >= 0.2 s or the yaw-rate error reached 0.1 rad/s); failed.", "",
          "## Outcomes", "", "| run | " + " | ".join(cols) + " |", "|---" * (len(cols) + 1) + "|"]
    md += [f"| {_md_cell(title)} | " + " | ".join(str(c[k]) for k in cols) + " |" for title, c in counts]
    md += ["", "## Maps", ""] + [f"![{t}]({p.name})" for t, p in figures]
    md += ["", "## Time", "", *[f"- {t}" for t in times]]
    if len(failed):
        md += ["", "## Failed cases", ""] + [f"- `{r.case_id}` ({r.planner}, N = {r.horizon}): {r.error}"
                                             for r in failed.itertuples()]
    md_path = out / "sweep.md"
    md_path.write_text("\n".join(md) + "\n", encoding="utf-8")

    e = html.escape
    body = [f"<h1>Sweep {e(spec.name)}</h1>", f"<p>{e(spec.description)}</p>",
            f"<p>{len(frame)} cases ({e(spec.method)}); results in <code>results.parquet</code>, "
            "<code>results.csv</code>.</p>", "<h2>Headline</h2><ul>"]
    body += [f"<li>{e(h)}</li>" for h in heads] + ["</ul>", "<h2>Outcomes</h2>", "<table border=1 cellpadding=3>",
                                                   "<tr><th>run</th>" + "".join(f"<th>{e(k)}</th>" for k in cols) + "</tr>"]
    body += ["<tr><td>" + e(title) + "</td>" + "".join(f"<td>{c[k]}</td>" for k in cols) + "</tr>" for title, c in counts]
    body += ["</table>", "<h2>Maps</h2>"] + [f'<p><img src="{e(p.name)}" alt="{e(t)}" style="max-width:100%"></p>'
                                             for t, p in figures]
    body += ["<h2>Time</h2><ul>"] + [f"<li>{e(t)}</li>" for t in times] + ["</ul>"]
    if len(failed):
        body += ["<h2>Failed cases</h2><ul>"] + [f"<li><code>{e(r.case_id)}</code>: {e(str(r.error))}</li>"
                                                  for r in failed.itertuples()] + ["</ul>"]
    html_path = out / "sweep.html"
    html_path.write_text("<!doctype html><html><head><meta charset='utf-8'><title>sweep " + e(spec.name)
                         + "</title></head><body>" + "\n".join(body) + "</body></html>\n", encoding="utf-8")
    return {"md": md_path, "html": html_path, "figures": [p for _, p in figures]}
