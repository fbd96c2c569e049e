"""Kinematic bicycle planner model, CG-referenced (Polack et al. 2017) in Frenet form (docs/model.md §2.2, F1).

States ``[v, psi_e, y_e, s, x_t, zeta_CA]``; inputs ``[delta, A, u_CA]``. It knows the wheelbase
and CG position but nothing of mass, inertia, CG height or tyres: it is neutral-steer. Traction is
the friction circle on ``(A, a_y = v psidot)``.
"""

from __future__ import annotations

import casadi as ca

from .base import VehicleModel, make_model
from .parameters import is_symbolic
from .traits import PlannerTraits

STATES = ("v", "psi_e", "y_e", "s", "x_t", "zeta")
INPUTS = ("delta", "a", "u_ca")
UNITS = {"v": "m/s", "psi_e": "rad", "y_e": "m", "s": "m", "x_t": "s", "zeta": "m/s",
         "delta": "rad", "a": "m/s^2", "u_ca": "m/s^2",
         "speed": "m/s", "yaw_rate": "rad/s", "a_x": "m/s^2", "a_y": "m/s^2", "lat_acc": "m/s^2",
         "beta": "rad"}


def build(vehicle, sym=ca.SX) -> VehicleModel:
    """The kinematic bicycle of F1 for ``vehicle``'s l_f, l_r (numeric or symbolic vehicle)."""
    L, l_r = vehicle.wheelbase_m, vehicle.l_r_m

    def beta_psidot(x, u):
        v, delta = x[0], u[0]
        beta = ca.atan(l_r * ca.tan(delta) / L)
        return beta, v * ca.cos(beta) * ca.tan(delta) / L

    def xdot(x, u, kappa):
        v, psi_e, y_e = x[0], x[1], x[2]
        beta, psidot = beta_psidot(x, u)
        ds = v * ca.cos(psi_e + beta) / (1 - kappa * y_e)
        return [u[1], psidot - kappa * ds, v * ca.sin(psi_e + beta), ds, 1, u[2]]

    def outputs(x, u, kappa):
        beta, psidot = beta_psidot(x, u)
        return {"speed": x[0], "yaw_rate": psidot, "a_x": u[1], "a_y": x[0] * psidot,
                "lat_acc": x[0] * psidot, "beta": beta}

    params = vehicle.vector if is_symbolic(vehicle) else None
    return make_model("kinematic", STATES, INPUTS, xdot, outputs, UNITS, sym, params)


class KinematicTraits(PlannerTraits):
    """The kinematic planner's traits: the defaults of :class:`PlannerTraits` (road-wheel angle,
    acceleration, friction circle)."""

    name = "kinematic"

    def build(self, vehicle, config=None, sym=ca.SX, **options) -> VehicleModel:
        return build(vehicle, sym, **options)


TRAITS = KinematicTraits()
