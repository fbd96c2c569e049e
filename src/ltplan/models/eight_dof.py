"""8-DOF vehicle model with Magic Formula tyres and dynamic load transfer (docs/model.md §2.5).

Degrees of freedom: longitudinal, lateral, yaw, roll of the sprung mass about the roll axis, and
the spin of the four wheels (Shim & Ghike 2007 form). Position is kept in Frenet coordinates.

States ``[u, v, r, phi, phidot, omega_fl, omega_fr, omega_rl, omega_rr, psi_e, y_e, s, a_x_lt,
a_y_lt]``; inputs ``[delta, T_fl, T_fr, T_rl, T_rr]`` (road-wheel angle of both front wheels
[rad]; net drive/brake torque per wheel [N m]).

Equations (roll angle ``phi`` positive to the right, i.e. outward in a left turn; ``h_s`` the
sprung-CG height above the roll axis; ``I_xx = I_xs + m_s h_s^2``)::

    m (u' - v r)               = sum Fx_i
    m (v' + u r) - m_s h_s phi'' = sum Fy_i
    I_z r'                     = sum (x_i Fy_i - y_i Fx_i)
    I_xx phi'' - m_s h_s (v' + u r) = m_s g h_s phi - (K_f + K_r) phi - (C_f + C_r) phi'
    I_w omega_i'               = T_i - R_e Fx_w,i

Vertical loads use the *dynamic* suspension roll moment ``K_i phi + C_i phidot`` per axle, the
roll-centre (geometric) and unsprung-mass terms, and longitudinal transfer. The accelerations
that enter the load transfer are first-order filtered (states ``a_x_lt, a_y_lt``, time constant
``LOAD_TRANSFER_TAU_S``) to avoid the algebraic loop loads -> forces -> accelerations -> loads.

Tyres: Magic Formula 5.2 combined slip; ISO slip definitions
``alpha = delta_i - atan2(v_c, u_c)`` and ``kappa = (R_e omega - u_w) / max(|u_w|, eps)``, with the
denominators kept positive smoothly so the slips stay defined down to standstill. The tyre data
is a LEFT tyre (:mod:`ltplan.tir`); the right wheels carry its mirror image, as MF-Tyre mounts
it, so that the vehicle is left-right symmetric even with asymmetric terms such as r_By3.
"""

from __future__ import annotations

import casadi as ca

from ..constants import G
from ..vehicle import VehicleParams
from .base import VehicleModel, make_model

STATES = ("u", "v", "r", "phi", "phidot", "omega_fl", "omega_fr", "omega_rl", "omega_rr",
          "psi_e", "y_e", "s", "a_x_lt", "a_y_lt")
INPUTS = ("delta", "T_fl", "T_fr", "T_rl", "T_rr")
WHEELS = ("fl", "fr", "rl", "rr")
UNITS = {"u": "m/s", "v": "m/s", "r": "rad/s", "phi": "rad", "phidot": "rad/s",
         **{f"omega_{w}": "rad/s" for w in WHEELS}, "psi_e": "rad", "y_e": "m", "s": "m",
         "a_x_lt": "m/s^2", "a_y_lt": "m/s^2", "delta": "rad", **{f"T_{w}": "N m" for w in WHEELS},
         "speed": "m/s", "yaw_rate": "rad/s", "a_x": "m/s^2", "v_r": "m/s^2", "lat_acc": "m/s^2",
         "roll": "rad", "Fz": "N", "alpha": "rad", "kappa_slip": "-", "fx": "N", "fy": "N",
         "beta": "rad", "lift": "-"}

#: Time constant of the acceleration filter used for load transfer [s].
LOAD_TRANSFER_TAU_S = 0.02
#: Speed below which slip denominators are regularised [m/s].
SLIP_SPEED_EPS = 0.5


def build(vehicle: VehicleParams, sym=ca.SX) -> VehicleModel:
    """The 8-DOF model of ``vehicle`` (tyre: ``vehicle.tyre``, road friction ``vehicle.mu``)."""
    p = vehicle
    m, m_s, L = p.mass_kg, p.sprung_mass_kg, p.wheelbase_m
    l_f, l_r, t_f, t_r = p.l_f_m, p.l_r_m, p.track_front_m, p.track_rear_m
    h_s = p.h_sprung_arm_m
    i_xx = p.roll_inertia_sprung_kgm2 + m_s * h_s**2
    k_f, k_r = p.roll_stiffness_front_Nm_per_rad, p.roll_stiffness_rear_Nm_per_rad
    c_f, c_r = p.roll_damping_front_Nms_per_rad, p.roll_damping_rear_Nms_per_rad
    m_u = m - m_s
    m_uf, m_ur = m_u * l_r / L, m_u * l_f / L  # unsprung mass per axle (static split)
    r_e, i_w, mu = p.wheel_radius_m, p.wheel_inertia_kgm2, p.mu
    pos = [(l_f, t_f / 2), (l_f, -t_f / 2), (-l_r, t_r / 2), (-l_r, -t_r / 2)]  # (x_i, y_i)

    def smooth_abs(z, eps):
        return ca.sqrt(z * z + eps * eps)

    def forces(x, u):
        vx, vy, r, phi, phidot = x[0], x[1], x[2], x[3], x[4]
        omega = [x[5], x[6], x[7], x[8]]
        ax_lt, ay_lt = x[12], x[13]
        delta = u[0]
        # vertical loads: static, longitudinal, dynamic roll moment, roll-centre and unsprung
        long = m * p.h_cg_m * ax_lt / (2 * L)
        dfz_f = (k_f * phi + c_f * phidot + (m_s * l_r / L * p.h_rc_front_m + m_uf * r_e) * ay_lt) / t_f
        dfz_r = (k_r * phi + c_r * phidot + (m_s * l_f / L * p.h_rc_rear_m + m_ur * r_e) * ay_lt) / t_r
        fz_f0, fz_r0 = m * G * l_r / (2 * L), m * G * l_f / (2 * L)
        fz = [fz_f0 - long - dfz_f, fz_f0 - long + dfz_f, fz_r0 + long - dfz_r, fz_r0 + long + dfz_r]
        steer = [delta, delta, 0.0, 0.0]
        fx_b, fy_b, alphas, kappas, fxw, fyw = [], [], [], [], [], []
        for (xi, yi), d, w, f in zip(pos, steer, omega, fz):
            uc, vc = vx - r * yi, vy + r * xi  # corner velocity, body frame
            cd, sd = ca.cos(d), ca.sin(d)
            uw = uc * cd + vc * sd  # wheel frame
            vw = -uc * sd + vc * cd
            alpha = -ca.atan2(vw, smooth_abs(uw, SLIP_SPEED_EPS))  # = d - atan2(vc, uc) for uw > 0
            kappa = (r_e * w - uw) / smooth_abs(uw, SLIP_SPEED_EPS)
            side = 1.0 if yi > 0 else -1.0  # right wheels: mirrored LEFT tyre, Fy_R(a) = -Fy_L(-a)
            fx, fy = p.tyre.combined(side * alpha, kappa, f, mu)
            fy = side * fy
            fx_b.append(fx * cd - fy * sd)
            fy_b.append(fx * sd + fy * cd)
            alphas.append(alpha)
            kappas.append(kappa)
            fxw.append(fx)
            fyw.append(fy)
        return fz, fx_b, fy_b, alphas, kappas, fxw, fyw

    def xdot(x, u, kappa_road):
        vx, vy, r, phi, phidot = x[0], x[1], x[2], x[3], x[4]
        psi_e, y_e = x[9], x[10]
        fz, fx_b, fy_b, _, _, fxw, _ = forces(x, u)
        sum_fx, sum_fy = sum(fx_b), sum(fy_b)
        sum_mz = sum(xi * fy - yi * fx for (xi, yi), fx, fy in zip(pos, fx_b, fy_b))
        m_roll = m_s * G * h_s * phi - (k_f + k_r) * phi - (c_f + c_r) * phidot
        # lateral/roll coupling solved explicitly (2x2)
        b1 = sum_fy - m * vx * r
        b2 = m_s * h_s * vx * r + m_roll
        det = m * i_xx - (m_s * h_s) ** 2
        dvy = (i_xx * b1 + m_s * h_s * b2) / det
        ddphi = (m * b2 + m_s * h_s * b1) / det
        dvx = sum_fx / m + vy * r
        dr = sum_mz / p.yaw_inertia_kgm2
        domega = [(u[1 + i] - r_e * fxw[i]) / i_w for i in range(4)]
        ds = (vx * ca.cos(psi_e) - vy * ca.sin(psi_e)) / (1 - kappa_road * y_e)
        return [
            dvx, dvy, dr, phidot, ddphi, *domega,
            r - kappa_road * ds, vx * ca.sin(psi_e) + vy * ca.cos(psi_e), ds,
            (sum_fx / m - x[12]) / LOAD_TRANSFER_TAU_S,
            (sum_fy / m - x[13]) / LOAD_TRANSFER_TAU_S,
        ]

    def outputs(x, u, kappa_road):
        fz, fx_b, fy_b, alphas, kappas, fxw, fyw = forces(x, u)
        return {
            "speed": ca.sqrt(x[0] ** 2 + x[1] ** 2),
            "yaw_rate": x[2],
            "a_x": sum(fx_b) / m,
            "v_r": x[0] * x[2],  # u r; the lateral acceleration is lat_acc (sum of the tyres' F_y / m)
            "lat_acc": sum(fy_b) / m,
            "beta": ca.atan2(x[1], x[0]),
            "roll": x[3],
            "Fz": ca.vertcat(*fz),
            "alpha": ca.vertcat(*alphas),
            "kappa_slip": ca.vertcat(*kappas),
            "fx": ca.vertcat(*fxw),
            "fy": ca.vertcat(*fyw),
            "lift": ca.vertcat(*[f < 0 for f in fz]),
        }

    return make_model("eight_dof", STATES, INPUTS, xdot, outputs, UNITS, sym)


def initial_state(vehicle: VehicleParams, speed_mps: float, y_e: float = 0.0, s: float = 0.0) -> list[float]:
    """Straight-ahead state at ``speed_mps`` with free-rolling wheels."""
    w = speed_mps / vehicle.wheel_radius_m
    return [speed_mps, 0.0, 0.0, 0.0, 0.0, w, w, w, w, 0.0, y_e, s, 0.0, 0.0]
