"""The plan made at every step of a run, in a compact side file next to the run's CSV.

A run ``LABEL.csv`` gets ``LABEL_plans.npz`` (:func:`plans_path`): a NumPy ``.npz`` archive
(zip-compressed) that holds

- per step ``k`` and plan node ``i`` (``K x (N + 1)`` arrays, float32): the predicted Frenet
  position ``plan_s`` [m] (absolute arc length) and ``plan_y_e`` [m], ``plan_v`` [m/s] (the
  planner state ``v``: the speed of the particle and kinematic models, the longitudinal velocity
  of the double-track model), the heading error ``plan_psi_e`` [rad] and the same
  nodes in the road's Cartesian frame, ``plan_x``, ``plan_y`` [m], from
  ``road.to_cartesian(s, y_e)``: ``x = x_c(s) - y_e sin(theta(s))``, ``y = y_c(s) + y_e cos(theta(s))``;
- the road as polylines (float64): its reference line ``road_s``, ``road_x``, ``road_y``,
  ``road_heading`` and, when the scenario's edges are given, ``edge_right_x/_y`` and
  ``edge_left_x/_y`` (the same ``to_cartesian`` at ``y_e`` = each edge);
- ``meta``: a JSON string with the format version, the planner's state names, the ego's
  length/width/wheelbase [m], each obstacle's name and length/width [m], the edges' and lane
  centre's ``y_e`` [m], and the road fingerprint (:func:`road_fingerprint`).

The CSV stays as it is; the side file only adds what the CSV cannot hold. The polylines cover
``s`` in ``[-ROAD_MARGIN_M, length + ROAD_MARGIN_M]`` (the road continues straight past its ends,
where the planners look ahead), sampled at most 1 m apart and at most ``0.05 / kappa_max``.
"""

from __future__ import annotations

import hashlib
import json
import math
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from .errors import InputError

__all__ = ["FORMAT_VERSION", "PlanFile", "plans_path", "read_plans", "road_fingerprint", "road_polylines",
           "write_plans", "write_run_plans"]

#: Version of the side file's layout (``meta["format"]``).
FORMAT_VERSION = 1
#: Road drawn this far beyond each end of the reference path [m].
ROAD_MARGIN_M = 100.0
#: Predicted quantities kept per node: (array name, planner state name or None for Cartesian).
PLAN_ARRAYS = ("plan_s", "plan_y_e", "plan_v", "plan_psi_e", "plan_x", "plan_y")
ROAD_ARRAYS = ("road_s", "road_x", "road_y", "road_heading")
EDGE_ARRAYS = ("edge_right_x", "edge_right_y", "edge_left_x", "edge_left_y")


def plans_path(csv_path: str | Path) -> Path:
    """The side file of run CSV ``LABEL.csv``: ``LABEL_plans.npz`` in the same folder."""
    p = Path(csv_path)
    return p.with_name(f"{p.stem}_plans.npz")


def road_polylines(road, y_edges: tuple[float, float] | None = None) -> dict[str, np.ndarray]:
    """The road's reference line and edges (at ``y_e = y_edges``) as polylines [m, rad].

    Sampling: uniform in ``s`` on ``[-ROAD_MARGIN_M, length + ROAD_MARGIN_M]`` with spacing
    ``min(1, 0.05 / kappa_max)`` m (chord error below 0.05^2 / 8 of the radius), at most 20001 points.
    """
    lo, hi = -ROAD_MARGIN_M, float(road.length_m) + ROAD_MARGIN_M
    k = float(road.kappa_max_abs)
    ds = 1.0 if k <= 0.0 else min(1.0, 0.05 / k)
    n = int(min(math.ceil((hi - lo) / ds), 20000)) + 1
    s = np.linspace(lo, hi, n)
    x, y = road.to_cartesian(s, 0.0)
    out = {"road_s": s, "road_x": np.asarray(x, float), "road_y": np.asarray(y, float),
           "road_heading": np.unwrap(np.asarray(road.heading(s), float))}
    if y_edges is not None:
        for side, y_e in zip(("right", "left"), y_edges):
            ex, ey = road.to_cartesian(s, float(y_e))
            out[f"edge_{side}_x"], out[f"edge_{side}_y"] = np.asarray(ex, float), np.asarray(ey, float)
    return out


def road_fingerprint(polylines: dict[str, np.ndarray]) -> str:
    """SHA-256 (first 16 hex digits) of the road polylines rounded to 1 mm: equal for the same
    road and edges, different for roads that differ by more than about a millimetre."""
    h = hashlib.sha256()
    for name in ROAD_ARRAYS[:3] + EDGE_ARRAYS:
        if name in polylines:
            h.update(name.encode())
            h.update(np.round(np.asarray(polylines[name], float) * 1e3).astype(np.int64).tobytes())
    return h.hexdigest()[:16]


def write_plans(log, model_state_names: Sequence[str], road, path: str | Path, *,
                y_edges: tuple[float, float] | None = None, y_ref: float | None = None, vehicle=None,
                obstacles: Sequence = ()) -> Path:
    """Write the side file of ``log`` (the run's ``SimLog``) to ``path``.

    Parameters
    ----------
    log: the run's log; ``log.plans`` holds one ``(N + 1, nx)`` predicted state array per step
        (absolute ``s``), in the order of ``model_state_names`` (which must contain ``s``,
        ``y_e``, ``v`` and ``psi_e``).
    road: the scenario's :class:`ltplan.road.Road`.
    y_edges: ``(right, left)`` road edges as ``y_e`` [m] (the scenario's); drawn if given.
    y_ref: the lane centre's ``y_e`` [m].
    vehicle: the ego's :class:`ltplan.vehicle.VehicleParams` (length, width, wheelbase kept).
    obstacles: the scenario's obstacles (name, length and width kept).

    Returns the path written.
    """
    names = list(model_state_names)
    missing = [n for n in ("s", "y_e", "v", "psi_e") if n not in names]
    if missing:
        raise ValueError(f"model state names {names} lack {', '.join(missing)}")
    n_nodes = max((np.asarray(p).shape[0] for p in log.plans), default=0)
    k_steps = len(log.plans)
    cols = {n: np.full((k_steps, n_nodes), np.nan) for n in ("s", "y_e", "v", "psi_e")}
    for k, plan in enumerate(log.plans):
        plan = np.asarray(plan, float)
        if plan.ndim != 2 or plan.shape[1] != len(names):
            raise ValueError(f"plan {k} has shape {plan.shape}, expected (nodes, {len(names)})")
        for n in cols:
            cols[n][k, :plan.shape[0]] = plan[:, names.index(n)]
    px, py = road.to_cartesian(np.nan_to_num(cols["s"]), np.nan_to_num(cols["y_e"]))
    gap = np.isnan(cols["s"]) | np.isnan(cols["y_e"])
    px, py = np.where(gap, np.nan, px), np.where(gap, np.nan, py)
    arrays = {"plan_s": cols["s"], "plan_y_e": cols["y_e"], "plan_v": cols["v"], "plan_psi_e": cols["psi_e"],
              "plan_x": px, "plan_y": py}
    arrays = {k: np.asarray(v, np.float32).reshape(k_steps, n_nodes) for k, v in arrays.items()}
    lines = road_polylines(road, y_edges)
    meta = {
        "format": FORMAT_VERSION, "planner": getattr(log, "planner", ""), "horizon": getattr(log, "horizon", None),
        "state_names": names, "steps": k_steps, "nodes": n_nodes,
        "road_fingerprint": road_fingerprint(lines),
        "y_edges_m": None if y_edges is None else [float(v) for v in y_edges],
        "y_ref_m": None if y_ref is None else float(y_ref),
        "vehicle": None if vehicle is None else {"name": vehicle.name, "length_m": float(vehicle.length_m),
                                                 "width_m": float(vehicle.width_m),
                                                 "wheelbase_m": float(vehicle.wheelbase_m)},
        "obstacles": [{"name": o.name, "length_m": float(o.length_m), "width_m": float(o.width_m)} for o in obstacles],
    }
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as fh:
        np.savez_compressed(fh, meta=np.array(json.dumps(meta)), **arrays, **lines)
    return path


def write_run_plans(log, model_state_names: Sequence[str], scenario, vehicle, csv_path: str | Path) -> Path:
    """:func:`write_plans` for a run of ``scenario`` (:class:`ltplan.scenario.Scenario`) with
    ``vehicle``, next to its CSV ``csv_path`` (:func:`plans_path`): the scenario's road, edges,
    lane centre and obstacles."""
    return write_plans(log, model_state_names, scenario.road, plans_path(csv_path),
                       y_edges=(scenario.y_right_edge_m, scenario.y_left_edge_m), y_ref=scenario.y_ref_m,
                       vehicle=vehicle, obstacles=scenario.obstacles)


@dataclass
class PlanFile:
    """A side file read back: the plan arrays (``K x (N + 1)``), the road polylines and ``meta``."""

    path: Path
    meta: dict
    plans: dict[str, np.ndarray] = field(default_factory=dict)
    road: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def fingerprint(self) -> str:
        return self.meta["road_fingerprint"]

    @property
    def steps(self) -> int:
        return self.plans["plan_s"].shape[0]


def read_plans(path: str | Path) -> PlanFile:
    """Read a side file written by :func:`write_plans`; a bad file is an :class:`InputError`."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise InputError(path.name, "", "no such file") from None
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise InputError(path.name, "", f"not a plan side file ({' '.join(str(exc).split())[:120]})") from None
    if "meta" not in data:
        raise InputError(path.name, "meta", "missing: not a plan side file")
    try:
        meta = json.loads(str(data.pop("meta")))
    except json.JSONDecodeError as exc:
        raise InputError(path.name, "meta", f"is not JSON ({exc.msg})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_VERSION:
        raise InputError(path.name, "meta.format", f"unsupported side-file format (this ltplan reads {FORMAT_VERSION})",
                         meta.get("format") if isinstance(meta, dict) else meta)
    for name in PLAN_ARRAYS + ROAD_ARRAYS + ("road_fingerprint",):
        if name not in data and name not in meta:
            raise InputError(path.name, name, "missing")
    shape = data["plan_s"].shape
    for name in PLAN_ARRAYS:
        if data[name].ndim != 2 or data[name].shape != shape:
            raise InputError(path.name, name, f"has shape {data[name].shape}, expected {shape} like plan_s")
    n_road = data["road_s"].shape
    for name in ROAD_ARRAYS + tuple(e for e in EDGE_ARRAYS if e in data):
        if data[name].shape != n_road:
            raise InputError(path.name, name, f"has shape {data[name].shape}, expected {n_road} like road_s")
    return PlanFile(path=path, meta=meta, plans={k: data[k] for k in PLAN_ARRAYS},
                    road={k: data[k] for k in ROAD_ARRAYS + EDGE_ARRAYS if k in data})
