"""Metrics of run logs (:class:`ltplan.simulation.SimLog`) and of time histories.

Every function reads logged columns by name and returns plain numpy arrays or floats in the
units stated; none draws, writes files or judges a finding.
"""

from __future__ import annotations

import numpy as np

from ..constants import G

#: Wheel order of every per-wheel column (front left, front right, rear left, rear right).
WHEELS = ("fl", "fr", "rl", "rr")

#: Corners of eq. 7's piecewise lateral tyre law, as multiples of alpha0 [-]: linear up to the
#: first, saturated beyond the second.
EQ7_LINEAR_CORNER = 0.85
EQ7_SATURATION_CORNER = 1.75


def nrmse(estimate: np.ndarray, reference: np.ndarray) -> float:
    """Normalised RMS error, RMS(estimate - reference) / RMS(reference) [-]; nan for a zero reference."""
    estimate, reference = np.asarray(estimate, float), np.asarray(reference, float)
    ref_rms = float(np.sqrt(np.mean(reference**2)))
    return float(np.sqrt(np.mean((estimate - reference) ** 2)) / ref_rms) if ref_rms > 0 else float("nan")


def peak_abs_g(acceleration_mps2: np.ndarray) -> float:
    """max |a| / G: the peak of an acceleration history in g."""
    return float(np.max(np.abs(np.asarray(acceleration_mps2, float)))) / G


def load_transfer_ratio(log) -> np.ndarray:
    """Per step, the larger axle lateral load-transfer ratio max_axle |Fz_r - Fz_l| / (Fz_r + Fz_l) [-]."""
    fz = {w: log.column(f"Fz_{w}") for w in WHEELS}
    front = np.abs(fz["fr"] - fz["fl"]) / (fz["fr"] + fz["fl"])
    rear = np.abs(fz["rr"] - fz["rl"]) / (fz["rr"] + fz["rl"])
    return np.maximum(front, rear)


def slip_ratio(log) -> dict[str, np.ndarray]:
    """Per wheel, |alpha| / alpha0 per step [-] (eq. 7's corners at 0.85 and 1.75)."""
    return {w: np.abs(log.column(f"alpha_{w}")) / log.column(f"alpha0_{w}") for w in WHEELS}


def inside_wheels(log) -> np.ndarray:
    """Per step, a boolean mask over :data:`WHEELS` of the wheels on the inside of the turn
    (left wheels in a left turn, ``a_y > 0``)."""
    left_turn = log.column("a_y") > 0
    return np.column_stack([left_turn, ~left_turn, left_turn, ~left_turn])


def equivalent_steer(log, wheelbase_m: float) -> np.ndarray:
    """Road-wheel angle [rad]: the input ``delta`` of the kinematic and new planners; for the
    particle planner the kinematically equivalent ``atan(L psidot / v)`` (speed floored at 0.5 m/s)."""
    if log.rows and "delta" in log.rows[0]:
        return log.column("delta")
    return np.arctan(wheelbase_m * log.column("psidot") / np.maximum(log.column("speed"), 0.5))


def on_grid(log, name: str, s_grid: np.ndarray, values: np.ndarray | None = None) -> np.ndarray:
    """Column ``name`` (or ``values``, one per step) linearly interpolated onto the arc lengths ``s_grid`` [m]."""
    return np.interp(s_grid, log.column("s"), log.column(name) if values is None else values)


def planned_paths(plans, s_index: int, y_e_index: int) -> list[np.ndarray]:
    """Per planner step, the planned path as an (N+1) x 2 array of (s [m], y_e [m]), from the
    predicted state trajectories ``plans`` (:attr:`SimLog.plans`) and the two states' positions."""
    return [np.asarray(p)[:, [s_index, y_e_index]] for p in plans]


def plans_every(n_steps: int, ts_s: float, interval_s: float = 1.0) -> list[int]:
    """The planner steps ``0, k, 2k, ...`` (``k = interval_s / ts_s``) whose plans a figure draws."""
    k = max(1, int(round(interval_s / ts_s)))
    return list(range(0, n_steps, k))


def passing_window(log, n_obstacles: int, before_m: float = 50.0, after_m: float = 30.0,
                   near_m: float = 20.0) -> tuple[float, float] | None:
    """The arc-length window [m] around the ego's manoeuvres: from ``before_m`` before the first
    obstacle it passes (comes within ``near_m`` of in s) to ``after_m`` after the last, clipped to
    the run; None if it passes none."""
    s = log.column("s")
    if s.size == 0:
        return None
    passes = []
    for j in range(n_obstacles):
        gap = np.abs(s - log.column(f"obs{j}_s"))
        k = int(np.argmin(gap))
        if gap[k] <= near_m:
            passes.append(float(s[k]))
    if not passes:
        return None
    return max(float(s[0]), min(passes) - before_m), min(float(s[-1]), max(passes) + after_m)
