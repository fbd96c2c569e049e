"""Experiment 1 (paper Fig. 4): the planner model against the 8-DOF model in a sine steer.

Both models get the same road-wheel angle history ``delta(t) = A sin(2 pi f t)`` for whole
periods followed by a straight-ahead settle; each holds its speed with the same proportional-
integral speed controller (the 8-DOF model through wheel torques split by static axle load, the
planner model through its total force ``F_X``). The 8-DOF model is integrated with CVODES (its
wheel-spin dynamics are stiff); the planner model with RK4 at the same hold interval.

NRMSE (normalised RMS error) of a signal = RMS(planner - 8-DOF) / RMS(8-DOF) over the run.
"""

from __future__ import annotations

import math

import numpy as np

from ..analysis.metrics import WHEELS, nrmse
from ..analysis.sine_steer import SineSteerResult
from ..constants import G
from ..models import build_model
from ..models.eight_dof import initial_state
from ..vehicle import VehicleParams

__all__ = ["SineSteerResult", "amplitude_for_peak", "run_sine_steer", "sine_steer_columns", "steering_history"]

#: Speed-controller gains: force command = m (KP e + KI int e), e in m/s.
SPEED_KP = 2.0  # 1/s
SPEED_KI = 0.5  # 1/s^2


def steering_history(t: np.ndarray, amplitude_rad: float, frequency_hz: float, periods: float) -> np.ndarray:
    """delta(t) = A sin(2 pi f t) for ``periods`` whole periods, then 0 [rad]."""
    return np.where(t < periods / frequency_hz, amplitude_rad * np.sin(2 * math.pi * frequency_hz * t), 0.0)


def run_sine_steer(
    vehicle: VehicleParams,
    amplitude_rad: float,
    frequency_hz: float = 0.5,
    speed_mps: float = 20.0,
    periods: float = 1.0,
    settle_s: float = 2.0,
    dt_s: float = 0.005,
    planner_tyre: str = "exact",
    rtol: float = 1e-7,
) -> SineSteerResult:
    """Run the sine steer on the double-track planner model and the 8-DOF model."""
    n = int(round((periods / frequency_hz + settle_s) / dt_s))
    t = np.arange(n + 1) * dt_s
    delta = steering_history(t, amplitude_rad, frequency_hz, periods)

    dt_model = build_model("double_track", vehicle, tyre=planner_tyre)
    eight = build_model("eight_dof", vehicle)
    step_dt = dt_model.stepper(dt_s, "rk4", substeps=2)
    step_8 = eight.stepper(dt_s, "cvodes", rtol=rtol, atol=rtol)

    m, r_e = vehicle.mass_kg, vehicle.wheel_radius_m
    fz_f, fz_r = vehicle.static_wheel_loads_N()
    share = np.array([fz_f, fz_f, fz_r, fz_r]) / (2 * (fz_f + fz_r))

    x_dt = np.array([speed_mps, 0, 0, 0, 0, 0, 0, speed_mps], dtype=float)
    x_8 = np.array(initial_state(vehicle, speed_mps), dtype=float)
    int_dt = int_8 = 0.0
    rec_dt: dict[str, list] = {k: [] for k in ("yaw_rate", "lat_acc", "v_y", "roll", "Fz", "speed", "F_X")}
    rec_8: dict[str, list] = {k: [] for k in ("yaw_rate", "lat_acc", "v_y", "roll", "Fz", "speed", "F_X")}
    for k in range(n + 1):
        e_dt, e_8 = speed_mps - x_dt[0], speed_mps - x_8[0]
        f_dt = m * (SPEED_KP * e_dt + SPEED_KI * int_dt)
        f_8 = m * (SPEED_KP * e_8 + SPEED_KI * int_8)
        u_dt = [delta[k], f_dt, 0.0]
        u_8 = [delta[k], *(f_8 * r_e * share)]
        o_dt = dt_model.output_values(x_dt, u_dt)
        o_8 = eight.output_values(x_8, u_8)
        for rec, o, x, f in ((rec_dt, o_dt, x_dt, f_dt), (rec_8, o_8, x_8, f_8)):
            rec["yaw_rate"].append(o["yaw_rate"])
            rec["lat_acc"].append(o["lat_acc"])
            rec["Fz"].append(o["Fz"])
            rec["speed"].append(o["speed"])
            rec["F_X"].append(f)
        rec_dt["v_y"].append(x_dt[4])
        rec_dt["roll"].append(o_dt["roll"])
        rec_8["v_y"].append(x_8[1])
        rec_8["roll"].append(x_8[3])
        if k == n:
            break
        x_dt = np.asarray(step_dt(x_dt, u_dt, 0.0)).ravel()
        x_8 = np.asarray(step_8(x_8, u_8, 0.0)).ravel()
        int_dt += e_dt * dt_s
        int_8 += e_8 * dt_s
    planner = {k: np.asarray(v) for k, v in rec_dt.items()}
    eight_rec = {k: np.asarray(v) for k, v in rec_8.items()}
    res = SineSteerResult(vehicle.name, amplitude_rad, frequency_hz, speed_mps, t, delta, planner, eight_rec)
    res.nrmse = {key: nrmse(planner[key], eight_rec[key]) for key in ("yaw_rate", "lat_acc", "v_y")}
    return res


def amplitude_for_peak(vehicle: VehicleParams, target_g: float, frequency_hz: float = 0.5,
                       speed_mps: float = 20.0) -> float:
    """Steering amplitude [rad] at which the planner model's peak lateral acceleration is ``target_g``.

    Secant iterations on the (cheap) planner model, starting from the linear steady-state gain.
    """
    k_us = vehicle.understeer_gradient_rad_per_mps2()
    gain = speed_mps**2 / (vehicle.wheelbase_m + k_us * speed_mps**2)  # a_y per rad, steady state
    target = target_g * G

    model = build_model("double_track", vehicle, tyre="exact")
    step = model.stepper(0.01, "rk4", substeps=2)

    def peak(a):
        return _planner_peak(model, step, a, frequency_hz, speed_mps) - target

    a0 = target / gain
    a1 = 1.2 * a0
    f0, f1 = peak(a0), peak(a1)
    for _ in range(12):
        if abs(f1) < 0.002 * target or f1 == f0:
            break
        a0, a1, f0 = a1, max(1e-4, a1 - f1 * (a1 - a0) / (f1 - f0)), f1
        a1 = min(a1, vehicle.max_steer_rad)
        f1 = peak(a1)
    return float(a1)


def _planner_peak(model, step, amplitude, frequency_hz, speed_mps, dt_s=0.01) -> float:
    """Peak |lateral acceleration| [m/s^2] of the planner ``model`` over one sine period."""
    t = np.arange(int(round((1 / frequency_hz) / dt_s)) + 1) * dt_s
    delta = steering_history(t, amplitude, frequency_hz, 1.0)
    x = np.array([speed_mps, 0, 0, 0, 0, 0, 0, speed_mps], dtype=float)
    peak = 0.0
    for d in delta:
        u = [d, 0.0, 0.0]
        peak = max(peak, abs(model.output_values(x, u)["lat_acc"]))
        x = np.asarray(step(x, u, 0.0)).ravel()
    return peak


#: (signal, unit) written per model to the sine-steer CSV, suffixed _planner / _8dof.
SINE_STEER_SIGNALS = (("yaw_rate", "rad/s"), ("lat_acc", "m/s^2"), ("v_y", "m/s"), ("roll", "rad"),
                      ("speed", "m/s"), ("F_X", "N"))
MODEL_SUFFIXES = (("planner", "planner"), ("eight_dof", "8dof"))


def sine_steer_columns(result: SineSteerResult) -> tuple[dict, dict[str, str]]:
    """CSV columns and units of one sine-steer run: t, delta, then per model (suffix _planner,
    _8dof) yaw_rate, lat_acc, v_y, roll, speed, F_X, Fz_fl, Fz_fr, Fz_rl, Fz_rr."""
    cols: dict = {"t": result.t, "delta": result.delta}
    units = {"t": "s", "delta": "rad"}
    for attr, suffix in MODEL_SUFFIXES:
        rec = getattr(result, attr)
        for key, unit in SINE_STEER_SIGNALS:
            cols[f"{key}_{suffix}"] = rec[key]
            units[f"{key}_{suffix}"] = unit
        for j, w in enumerate(WHEELS):
            cols[f"Fz_{w}_{suffix}"] = rec["Fz"][:, j]
            units[f"Fz_{w}_{suffix}"] = "N"
    return cols, units
