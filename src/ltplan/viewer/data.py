"""What the viewer shows, read from run CSVs and their plan side files.

A run is ``LABEL.csv`` (the columns of the README's "Run log columns"), with, when present,
``LABEL_summary.json`` (planner, vehicle, outcome) and ``LABEL_plans.npz`` (the plan of every
step and the road, :mod:`ltplan.planlog`). Without a side file the run still animates: the ego
footprint's size comes from the summary's vehicle preset, and the road's reference line is
recovered from the CSV itself (:func:`centre_from_csv`).

:func:`page_data` turns the runs into the compact, JSON-ready structure the page embeds.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from ..csvlog import read_csv, read_csv_units
from ..errors import InputError
from ..planlog import PlanFile, plans_path, read_plans

__all__ = ["RunData", "CHANNELS", "find_run_csvs", "load_run", "load_runs", "check_same_road", "centre_from_csv",
           "page_data"]

#: Columns every run CSV has (the viewer needs them).
REQUIRED = ("t", "x", "y", "heading", "s", "y_e", "psi_e", "speed")
#: Footprint drawn when a run's vehicle (or an obstacle's size) is unknown [m].
DEFAULT_SIZE_M = (4.5, 1.8)
#: Two runs are on different roads if their reference lines (recovered from the CSVs) differ by
#: more than this at a common arc length [m].
ROAD_TOLERANCE_M = 0.05

#: The time plots: (key, title, unit, [(column, line label)]). A plot is shown when some run has
#: one of its columns. Derived columns: ``steer``, the road-wheel angle (particle planner: its
#: kinematic equivalent ``atan(L psidot / v)``, :func:`_steer`); ``track_y_e``, the closed loop's
#: lateral tracking error (:func:`_tracking_error`).
CHANNELS = (
    ("speed", "speed", "m/s", [("speed", "")]),
    ("y_e", "lateral offset y_e", "m", [("y_e", "")]),
    ("yaw_rate", "yaw rate", "rad/s", [("yaw_rate", "")]),
    ("lat_acc", "lateral acceleration", "m/s^2", [("lat_acc", "")]),
    ("steer", "steering (road-wheel angle)", "rad", [("steer", "")]),
    ("Fz", "wheel loads (planner model)", "N", [("Fz_fl", "fl"), ("Fz_fr", "fr"), ("Fz_rl", "rl"), ("Fz_rr", "rr")]),
    ("friction", "friction use", "-", [("friction_use_f", "front"), ("friction_use_r", "rear")]),
    ("plant_Fz", "wheel loads, 8-DOF vehicle (closed loop)", "N",
     [("plant_Fz_fl", "fl"), ("plant_Fz_fr", "fr"), ("plant_Fz_rl", "rl"), ("plant_Fz_rr", "rr")]),
    ("track_y_e", "tracking error y_e, driven - planned (closed loop)", "m", [("track_y_e", "")]),
)


@dataclass
class RunData:
    """One run as the viewer reads it (SI units)."""

    name: str
    csv: Path
    columns: dict[str, np.ndarray]
    summary: dict | None
    plans: PlanFile | None
    ego_size_m: tuple[float, float] | None
    wheelbase_m: float | None

    @property
    def n_steps(self) -> int:
        return len(self.columns["t"])

    @property
    def obstacle_ids(self) -> list[int]:
        ids, j = [], 0
        while f"obs{j}_x" in self.columns and f"obs{j}_y" in self.columns:
            ids.append(j)
            j += 1
        return ids

    @property
    def closed_loop(self) -> bool:
        return "err_y_e" in self.columns


def _is_run_csv(path: Path) -> bool:
    try:
        names = read_csv_units(path)
    except (OSError, UnicodeDecodeError):
        return False
    return all(n in names for n in REQUIRED)


def find_run_csvs(paths: Sequence[str | Path]) -> list[Path]:
    """The run CSVs named by ``paths``: a CSV file as given, a folder as every run CSV in it and
    its subfolders (sweep cases), sorted by path; other CSVs, such as the sine-steer logs, are
    skipped."""
    found: list[Path] = []
    for spec in paths:
        p = Path(spec)
        if p.is_dir():
            inside = [c for c in sorted(p.rglob("*.csv")) if _is_run_csv(c)]
            if not inside:
                raise InputError(str(p), "", "folder holds no run CSV (a CSV with columns t, x, y, heading, s, y_e, ...)")
            found.extend(inside)
        elif p.is_file():
            if not _is_run_csv(p):
                missing = [n for n in REQUIRED if n not in read_csv_units(p)] if p.suffix == ".csv" else REQUIRED
                raise InputError(p.name, "", f"not a run CSV (missing column(s) {', '.join(missing)})")
            found.append(p)
        else:
            raise InputError(str(p), "", "no such file or folder")
    if not found:
        raise InputError("", "RUN", "give at least one run CSV or folder")
    return found


def _summary(csv: Path) -> dict | None:
    path = csv.with_name(f"{csv.stem}_summary.json")
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(path.name, "", f"not readable JSON ({exc})") from None
    return data if isinstance(data, dict) else None


def _vehicle_from_summary(summary: dict | None):
    """The summary's vehicle (a preset, possibly a CG variant ``suv@1.05h_cg``), or None."""
    name = (summary or {}).get("vehicle")
    if not isinstance(name, str):
        return None
    from ..vehicle import PRESETS, load_vehicle

    base = name.split("@")[0]
    if base not in PRESETS:
        return None
    return load_vehicle(base)


def load_run(csv: str | Path, name: str | None = None) -> RunData:
    """Read run ``csv`` with its summary and plan side file (either may be absent)."""
    csv = Path(csv)
    try:
        cols = read_csv(csv)
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        raise InputError(csv.name, "", f"cannot read run CSV ({' '.join(str(exc).split())[:120]})") from None
    missing = [n for n in REQUIRED if n not in cols]
    if missing:
        raise InputError(csv.name, "", f"not a run CSV (missing column(s) {', '.join(missing)})")
    for n in REQUIRED:
        if cols[n].dtype == object:
            raise InputError(csv.name, n, "has non-numeric cells")
    if len(cols["t"]) == 0:
        raise InputError(csv.name, "", "run CSV has no rows")
    summary = _summary(csv)
    side = plans_path(csv)
    plans = read_plans(side) if side.is_file() else None
    if plans is not None and plans.steps != len(cols["t"]):
        raise InputError(side.name, "plan_s", f"has {plans.steps} steps, but {csv.name} has {len(cols['t'])} rows")
    size, wheelbase = None, None
    veh_meta = plans.meta.get("vehicle") if plans is not None else None
    if veh_meta:
        size, wheelbase = (veh_meta["length_m"], veh_meta["width_m"]), veh_meta.get("wheelbase_m")
    else:
        veh = _vehicle_from_summary(summary)
        if veh is not None:
            size, wheelbase = (veh.length_m, veh.width_m), veh.wheelbase_m
    numeric = {k: v for k, v in cols.items() if v.dtype != object}
    return RunData(name=name or csv.stem, csv=csv, columns=numeric, summary=summary, plans=plans,
                   ego_size_m=size, wheelbase_m=wheelbase)


def load_runs(paths: Sequence[str | Path], names: Sequence[str] | None = None) -> list[RunData]:
    """Every run of ``paths`` (:func:`find_run_csvs`), checked to be on one road."""
    csvs = find_run_csvs(paths)
    if names is not None and len(names) != len(csvs):
        raise ValueError(f"{len(names)} names for {len(csvs)} runs")
    runs = [load_run(c, None if names is None else names[i]) for i, c in enumerate(csvs)]
    _unique_names(runs)
    check_same_road(runs)
    return runs


def _unique_names(runs: list[RunData]) -> None:
    seen: dict[str, int] = {}
    for r in runs:
        if r.name in seen:
            seen[r.name] += 1
            r.name = f"{r.name} ({seen[r.name]})"
        else:
            seen[r.name] = 1


def centre_from_csv(cols: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The road's reference line at the run's arc lengths, recovered from its CSV.

    The ego is at ``p = c(s) + y_e n(s)`` with the normal ``n = (-sin theta, cos theta)`` and the
    path heading ``theta = heading - psi_e``, so ``c(s) = p - y_e n``. Returns ``(s, x_c, y_c)``.
    """
    th = cols["heading"] - cols["psi_e"]
    xc = cols["x"] + cols["y_e"] * np.sin(th)
    yc = cols["y"] - cols["y_e"] * np.cos(th)
    return cols["s"], xc, yc


def check_same_road(runs: Sequence[RunData]) -> None:
    """Refuse runs on different roads (one-line :class:`InputError`).

    Runs with side files must have the same road fingerprint; every run's reference line, as
    recovered from its CSV (:func:`centre_from_csv`), must match the first run's within
    ``ROAD_TOLERANCE_M`` on their common arc-length range.
    """
    with_side = [r for r in runs if r.plans is not None]
    for r in with_side[1:]:
        if r.plans.fingerprint != with_side[0].plans.fingerprint:
            raise InputError(r.csv.name, "road", f"is a different road from that of {with_side[0].csv.name} "
                             "(road fingerprints differ); view runs of one road together")
    if not runs:
        return
    ref = runs[0]
    s0, x0, y0 = centre_from_csv(ref.columns)
    order = np.argsort(s0)
    s0, x0, y0 = s0[order], x0[order], y0[order]
    for r in runs[1:]:
        s, x, y = centre_from_csv(r.columns)
        inside = (s >= s0[0]) & (s <= s0[-1]) & np.isfinite(x) & np.isfinite(y)
        if not np.any(inside):
            continue
        dev = np.hypot(x[inside] - np.interp(s[inside], s0, x0), y[inside] - np.interp(s[inside], s0, y0))
        worst = float(np.nanmax(dev)) if dev.size else 0.0
        if worst > ROAD_TOLERANCE_M:
            raise InputError(r.csv.name, "road", f"is a different road from that of {ref.csv.name} (reference lines "
                             f"differ by up to {worst:.2f} m at the same s); view runs of one road together")


# ------------------------------------------------------------------------------------------
# the page's data
# ------------------------------------------------------------------------------------------

def _rounded(a: np.ndarray, decimals: int) -> list:
    """A float array as a list rounded to ``decimals``, non-finite values as None (JSON null)."""
    a = np.asarray(a, float)
    r = np.round(a, decimals)
    out = r.tolist()
    if not np.all(np.isfinite(a)):
        out = [v if math.isfinite(v) else None for v in out]
    return out


def _significant(a: np.ndarray, digits: int = 4) -> list:
    """Rounded to ``digits`` significant digits of the array's largest magnitude."""
    a = np.asarray(a, float)
    finite = a[np.isfinite(a)]
    peak = float(np.max(np.abs(finite))) if finite.size else 0.0
    decimals = digits - 1 - (int(math.floor(math.log10(peak))) if peak > 0 else 0)
    return _rounded(a, max(0, min(decimals, 12)))


def _steer(run: RunData) -> np.ndarray | None:
    """Road-wheel angle [rad]: ``delta`` if logged, else ``atan(L psidot / max(v, 0.5))``."""
    c = run.columns
    if "delta" in c:
        return c["delta"]
    if "psidot" in c and run.wheelbase_m:
        return np.arctan(run.wheelbase_m * c["psidot"] / np.maximum(c["speed"], 0.5))
    return None


def _tracking_error(run: RunData) -> np.ndarray | None:
    """Closed loop: driven minus planned lateral offset [m], ``y_e(t_k) - y_e^plan_{k-1}(t_k)``
    (node 1 of the plan made one step earlier; NaN at the first step), from the side file.
    Without one: the CSV's ``err_y_e`` (measured at the replanning instant)."""
    if not run.closed_loop:
        return None
    if run.plans is None or run.plans.plans["plan_y_e"].shape[1] < 2:
        return run.columns.get("err_y_e")
    planned = run.plans.plans["plan_y_e"][:-1, 1].astype(float)
    return np.concatenate([[np.nan], run.columns["y_e"][1:] - planned])


def _series(run: RunData, col: str) -> np.ndarray | None:
    """A plotted column of ``run``: logged, or derived (``steer``, ``track_y_e``); None if absent."""
    if col == "steer":
        return _steer(run)
    if col == "track_y_e":
        return _tracking_error(run)
    return run.columns.get(col)


def _road(runs: Sequence[RunData]) -> dict:
    """Polylines to draw: the side file's road (reference line and edges), or the reference line
    recovered from the longest run's CSV."""
    side = next((r.plans for r in runs if r.plans is not None), None)
    if side is not None:
        rd = side.road
        out = {"source": "side file", "fingerprint": side.fingerprint,
               "centre": [_rounded(rd["road_x"], 2), _rounded(rd["road_y"], 2)]}
        if "edge_right_x" in rd:
            out["right"] = [_rounded(rd["edge_right_x"], 2), _rounded(rd["edge_right_y"], 2)]
            out["left"] = [_rounded(rd["edge_left_x"], 2), _rounded(rd["edge_left_y"], 2)]
        return out
    longest = max(runs, key=lambda r: r.n_steps)
    s, x, y = centre_from_csv(longest.columns)
    order = np.argsort(s)
    return {"source": "run CSV", "fingerprint": None, "centre": [_rounded(x[order], 2), _rounded(y[order], 2)]}


def _obstacle_headings(run: RunData, j: int) -> np.ndarray:
    """Obstacle ``j``'s heading per step [rad]: the path heading at its arc length, from the side
    file's road, or else from the run's own path heading ``heading - psi_e`` at the nearest
    logged arc lengths (held constant beyond them)."""
    s = run.columns.get(f"obs{j}_s")
    if s is None:
        return np.zeros(run.n_steps)
    if run.plans is not None:
        rd = run.plans.road
        return np.interp(s, rd["road_s"], rd["road_heading"])
    c = run.columns
    order = np.argsort(c["s"])
    return np.interp(s, c["s"][order], np.unwrap((c["heading"] - c["psi_e"])[order]))


def page_data(runs: Sequence[RunData], title: str = "") -> dict:
    """The JSON structure the viewer page embeds (positions rounded to 1 mm, headings to 1e-4
    rad, plotted series to 4 significant digits)."""
    out_runs = []
    for r in runs:
        c = r.columns
        sm = r.summary or {}
        obstacles = []
        meta_obs = r.plans.meta.get("obstacles", []) if r.plans is not None else []
        for j in r.obstacle_ids:
            size = (meta_obs[j]["length_m"], meta_obs[j]["width_m"]) if j < len(meta_obs) else None
            obstacles.append({"name": meta_obs[j]["name"] if j < len(meta_obs) else f"obstacle {j}",
                              "size": list(size or DEFAULT_SIZE_M), "size_known": size is not None,
                              "x": _rounded(c[f"obs{j}_x"], 3), "y": _rounded(c[f"obs{j}_y"], 3),
                              "heading": _rounded(_obstacle_headings(r, j), 4)})
        series = {}
        for key, _, _, lines in CHANNELS:
            for col, _ in lines:
                values = _series(r, col)
                if values is not None:
                    series[col] = _significant(values)
        plan = None
        if r.plans is not None:
            plan = {"x": [_rounded(row, 2) for row in r.plans.plans["plan_x"]],
                    "y": [_rounded(row, 2) for row in r.plans.plans["plan_y"]]}
        notes = []
        if r.ego_size_m is None:
            notes.append(f"vehicle size unknown: drawn {DEFAULT_SIZE_M[0]:g} x {DEFAULT_SIZE_M[1]:g} m")
        if r.plans is None:
            notes.append("no plan side file: no predictions" + (", obstacles drawn at the default size" if obstacles else ""))
        elif any(not o["size_known"] for o in obstacles):
            notes.append("obstacle size unknown: drawn at the default size")
        if r.closed_loop and r.plans is None:
            notes.append("tracking error: the CSV's err_y_e (at the replanning instants)")
        if "delta" not in c and "steer" in series:
            notes.append("steering: kinematic equivalent atan(L psidot / v)")
        out_runs.append({
            "name": r.name, "csv": r.csv.name, "planner": sm.get("planner") or (r.plans.meta.get("planner") if r.plans else ""),
            "vehicle": sm.get("vehicle", ""), "outcome": sm.get("outcome", ""), "closed_loop": r.closed_loop,
            "size": list(r.ego_size_m or DEFAULT_SIZE_M),
            "t": _rounded(c["t"], 4), "x": _rounded(c["x"], 3), "y": _rounded(c["y"], 3),
            "heading": _rounded(c["heading"], 4), "series": series, "obstacles": obstacles, "plan": plan,
            "notes": notes,
        })
    channels = [{"key": key, "title": t, "unit": unit, "lines": [{"col": col, "label": lab} for col, lab in lines]}
                for key, t, unit, lines in CHANNELS
                if any(col in r["series"] for r in out_runs for col, _ in lines)]
    return {"format": 1, "title": title or ", ".join(r.name for r in runs), "road": _road(runs),
            "runs": out_runs, "channels": channels}
