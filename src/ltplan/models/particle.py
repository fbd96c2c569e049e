"""Particle (point-mass) planner model, paper eq. 1 (spec section 1).

States ``[v_t, psi_e, y_e, s, x_t, zeta_CA]``; inputs ``[psidot_p, a_t, u_CA]``. The model knows
nothing of the vehicle but its friction: traction is the friction circle
``a_t^2 + a_y^2 <= (mu g)^2`` with ``a_y = v_t psidot_p``.
"""

from __future__ import annotations

import casadi as ca

from ..vehicle import VehicleParams
from .base import VehicleModel, make_model

STATES = ("v", "psi_e", "y_e", "s", "x_t", "zeta")
INPUTS = ("psidot", "a", "u_ca")
UNITS = {"v": "m/s", "psi_e": "rad", "y_e": "m", "s": "m", "x_t": "s", "zeta": "m/s",
         "psidot": "rad/s", "a": "m/s^2", "u_ca": "m/s^2",
         "speed": "m/s", "yaw_rate": "rad/s", "a_x": "m/s^2", "a_y": "m/s^2", "lat_acc": "m/s^2",
         "heading_rate": "rad/s"}


def build(vehicle: VehicleParams | None = None, sym=ca.SX) -> VehicleModel:
    """The particle model (the vehicle is accepted for a uniform interface and not used)."""

    def xdot(x, u, kappa):
        v, psi_e, y_e = x[0], x[1], x[2]
        psidot, a, u_ca = u[0], u[1], u[2]
        ds = v * ca.cos(psi_e) / (1 - kappa * y_e)
        return [a, psidot - kappa * ds, v * ca.sin(psi_e), ds, 1, u_ca]

    def outputs(x, u, kappa):
        return {"speed": x[0], "yaw_rate": u[0], "a_x": u[1], "a_y": x[0] * u[0], "lat_acc": x[0] * u[0]}

    return make_model("particle", STATES, INPUTS, xdot, outputs, UNITS, sym)
