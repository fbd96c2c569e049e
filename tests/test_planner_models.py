"""A fourth planner model added in this file alone: the registry, the traits contract and the
planner, its NLP, the simulation, the log and the closed-loop reference take it by name."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

import ltplan
from ltplan import models
from ltplan.closedloop import reference_table
from ltplan.models.base import make_model
from ltplan.models.parameters import is_symbolic
from ltplan.models.traits import INPUT_SCALES, STATE_SCALES, PlannerTraits
from ltplan.simulation import log_units

STATES = ("v", "psi_e", "y_e", "s", "x_t", "zeta")
INPUTS = ("curv", "a", "u_ca")  # path curvature [1/m], acceleration [m/s^2], u_CA [m/s^2]


def build_unicycle(vehicle, sym=ca.SX):
    """A unicycle steered by its path curvature: psidot = v curv."""

    def xdot(x, u, kappa):
        v, psi_e, y_e = x[0], x[1], x[2]
        ds = v * ca.cos(psi_e) / (1 - kappa * y_e)
        return [u[1], v * u[0] - kappa * ds, v * ca.sin(psi_e), ds, 1, u[2]]

    def outputs(x, u, kappa):
        return {"speed": x[0], "yaw_rate": x[0] * u[0], "a_x": u[1], "a_y": x[0] ** 2 * u[0],
                "lat_acc": x[0] ** 2 * u[0]}

    units = {"v": "m/s", "psi_e": "rad", "y_e": "m", "s": "m", "x_t": "s", "zeta": "m/s", "curv": "1/m",
             "a": "m/s^2", "u_ca": "m/s^2", "speed": "m/s", "yaw_rate": "rad/s", "a_x": "m/s^2", "a_y": "m/s^2",
             "lat_acc": "m/s^2"}
    params = vehicle.vector if is_symbolic(vehicle) else None
    return make_model("unicycle", STATES, INPUTS, xdot, outputs, units, sym, params)


class UnicycleTraits(PlannerTraits):
    name = "unicycle"
    aliases = ("uni",)
    lateral_is_steer_angle = False

    def build(self, vehicle, config=None, sym=ca.SX, **options):
        return build_unicycle(vehicle, sym)

    def scales(self, model, config):
        horizon_s = config.horizon * config.ts_s
        x = {**STATE_SCALES, "s": max(10.0, 25.0 * horizon_s), "x_t": horizon_s}
        u = {**INPUT_SCALES, "curv": 0.02}
        return np.array([x[n] for n in model.state_names]), np.array([u[n] for n in model.input_names])

    def input_weights(self, weights, vehicle):
        lat, lon, u_ca = weights  # delta ~ L curv
        return [lat * vehicle.wheelbase_m**2, lon * vehicle.mass_kg**2, u_ca]

    def steer_rate_rows(self, v, du_k, vehicle, ts):
        return [(du_k[0] * vehicle.wheelbase_m / (vehicle.max_steer_rate_radps * ts), -1.0, 1.0)]

    def steer_angle_rows(self, v, uk, vehicle):
        return [(uk[0] * vehicle.wheelbase_m / ca.tan(vehicle.max_steer_rad), -1.0, 1.0)]

    def lateral_input(self, psidot, x, u_prev, model, vehicle, ts, v_min):
        v = max(float(x[model.ix("v")]), 1.0)
        cap = np.tan(vehicle.max_steer_rad) / vehicle.wheelbase_m
        return float(np.clip(psidot / v, -cap, cap))


@pytest.fixture
def unicycle():
    traits = UnicycleTraits()
    models.register_planner_model(traits)
    yield traits
    models._PLANNER_MODELS.pop("unicycle", None)
    for alias in ("unicycle", "uni"):
        models._ALIASES.pop(alias, None)


def test_a_fourth_model_plans_the_paper_scenario(unicycle):
    assert "unicycle" in models.planner_models()
    sc = ltplan.load_scenario("paper")
    static = dataclasses.replace(sc.obstacles[0], s0_m=60.0)
    sc = dataclasses.replace(sc, obstacles=(static,), duration_s=6.0).with_planner(model="uni", horizon=20)
    assert sc.planner.model == "unicycle"
    planner = ltplan.Planner(sc.vehicle, sc.planner)
    log = ltplan.simulate(sc, planner)
    assert log.n_failed == 0 and log.outcome == "completed", [r["status"] for r in log.rows if not r["converged"]]
    assert not log.collided and min(log.column("ellipse_0")) >= 1.0 - 1e-3
    y_e, s = log.column("y_e"), log.column("s")
    assert y_e[int(np.argmin(np.abs(s - 60.0)))] > 1.5  # passed the car on the left
    assert np.max(np.abs(log.column("curv"))) * sc.vehicle.wheelbase_m <= np.tan(sc.vehicle.max_steer_rad) + 1e-6
    units = log_units(planner.model, 1)
    assert units["curv"] == "1/m" and set(log.rows[0]) == set(units)
    # the closed-loop reference of its plan comes from its own outputs: yaw rate v curv
    plan = log.plans[-1]
    inputs = np.zeros((plan.shape[0] - 1, 3))
    inputs[:, 0] = 0.01
    ref = reference_table(plan, inputs, planner.model, 0.1)
    np.testing.assert_allclose(ref["yaw_rate"], plan[:, 0] * 0.01)
    # its emergency plan brakes within its own steering limit
    em = planner.emergency_plan(plan[0], np.zeros(3), sc.road, sc.y_ref_m)
    assert em.states[-1, 0] < plan[0, 0] - 5.0


def test_unknown_model_names_the_registered_ones(unicycle):
    with pytest.raises(ltplan.errors.InputError, match="unicycle"):
        ltplan.PlannerConfig(model="bicycle")
