"""Particle (point-mass) planner model, paper eq. 1 (docs/model.md §2.1).

States ``[v_t, psi_e, y_e, s, x_t, zeta_CA]``; inputs ``[psidot_p, a_t, u_CA]``. The model knows
nothing of the vehicle but its friction: traction is the friction circle
``a_t^2 + a_y^2 <= (mu g)^2`` with ``a_y = v_t psidot_p``.
"""

from __future__ import annotations

import math

import casadi as ca

from .base import VehicleModel, make_model
from .parameters import is_symbolic
from .traits import WEIGHT_REFERENCE_SPEED_MPS, PlannerTraits

STATES = ("v", "psi_e", "y_e", "s", "x_t", "zeta")
INPUTS = ("psidot", "a", "u_ca")
UNITS = {"v": "m/s", "psi_e": "rad", "y_e": "m", "s": "m", "x_t": "s", "zeta": "m/s",
         "psidot": "rad/s", "a": "m/s^2", "u_ca": "m/s^2",
         "speed": "m/s", "yaw_rate": "rad/s", "a_x": "m/s^2", "a_y": "m/s^2", "lat_acc": "m/s^2",
         "heading_rate": "rad/s"}


def build(vehicle=None, sym=ca.SX) -> VehicleModel:
    """The particle model (the vehicle is accepted for a uniform interface and not used; a
    symbolic vehicle makes the functions take its vector as input ``veh`` all the same)."""

    def xdot(x, u, kappa):
        v, psi_e, y_e = x[0], x[1], x[2]
        psidot, a, u_ca = u[0], u[1], u[2]
        ds = v * ca.cos(psi_e) / (1 - kappa * y_e)
        return [a, psidot - kappa * ds, v * ca.sin(psi_e), ds, 1, u_ca]

    def outputs(x, u, kappa):
        return {"speed": x[0], "yaw_rate": u[0], "a_x": u[1], "a_y": x[0] * u[0], "lat_acc": x[0] * u[0]}

    params = vehicle.vector if is_symbolic(vehicle) else None
    return make_model("particle", STATES, INPUTS, xdot, outputs, UNITS, sym, params)


class ParticleTraits(PlannerTraits):
    """The particle planner's traits: its lateral input is the yaw rate ``psidot``, so the
    vehicle's steering limits are mapped through ``psidot = v delta / L`` (rate) and
    ``psidot = v tan(delta_max) / L`` (angle)."""

    name = "particle"
    lateral_is_steer_angle = False

    def build(self, vehicle, config=None, sym=ca.SX, **options) -> VehicleModel:
        return build(vehicle, sym, **options)

    def input_weights(self, weights, vehicle) -> list:
        lat, lon, u_ca = weights
        return [lat * (vehicle.wheelbase_m / WEIGHT_REFERENCE_SPEED_MPS) ** 2, lon * vehicle.mass_kg**2, u_ca]

    def steer_rate_rows(self, v, du_k, vehicle, ts: float) -> list:
        v = ca.fmax(v, 1.0)
        return [(du_k[0] * vehicle.wheelbase_m / v / (vehicle.max_steer_rate_radps * ts), -1.0, 1.0)]

    def steer_angle_rows(self, v, uk, vehicle) -> list:
        v = ca.fmax(v, 1.0)
        return [(uk[0] * vehicle.wheelbase_m / (v * ca.tan(vehicle.max_steer_rad)), -1.0, 1.0)]

    def lateral_input(self, psidot, x, u_prev, model, vehicle, ts, v_min) -> float:
        v = max(float(x[model.ix("v")]), 1.0)
        step = vehicle.max_steer_rate_radps * ts * v / vehicle.wheelbase_m
        lat_prev = float(u_prev[0])
        lat = min(max(psidot, lat_prev - step), lat_prev + step)
        cap = v * math.tan(vehicle.max_steer_rad) / vehicle.wheelbase_m
        return min(max(lat, -cap), cap)


TRAITS = ParticleTraits()
