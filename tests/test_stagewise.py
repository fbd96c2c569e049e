"""The stage-wise NLP for FATROP (ltplan.stagewise): same optimum as PlannerOCP, a layout that
round-trips, a dual shift that moves every row one stage, and clear errors for bad options."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ltplan.ocp import PlannerConfig, PlannerOCP
from ltplan.planner import Planner
from ltplan.scenario import load_scenario
from ltplan.simulate import simulate
from ltplan.stagewise import StagewiseOCP
from ltplan.vehicle import G


def _near_car_scenario(model: str, horizon: int, duration_s: float, a_y_max_g: float | None = None,
                       car_s0_m: float = 40.0):
    """The paper scenario with the static car closer: the avoidance happens within the run."""
    sc = load_scenario("paper")
    static = dataclasses.replace(sc.obstacles[0], s0_m=car_s0_m)
    sc = dataclasses.replace(sc, obstacles=(static, sc.obstacles[1]), duration_s=duration_s)
    return sc.with_planner(model=model, horizon=horizon,
                           a_y_max_mps2=None if a_y_max_g is None else a_y_max_g * G)


@pytest.mark.parametrize("model, horizon, a_y_max_g, car_s0_m", [("kinematic", 13, None, 40.0), ("new", 25, 0.3, 60.0)],
                         ids=["kinematic-N13", "new-N25-ay0.3g"])
def test_fatrop_closed_loop_is_the_ipopt_closed_loop(suv, model, horizon, a_y_max_g, car_s0_m):
    """Every step's optimum (cost, first input) agrees with IPOPT's on the same NLP, through an
    evasive manoeuvre; with |a_y| limited, the row FATROP must drop at stage 0 is exercised."""
    sc = _near_car_scenario(model, horizon, 3.0, a_y_max_g, car_s0_m)
    logs = {solver: simulate(sc, suv, planner=Planner(suv, sc.planner, solver=solver))
            for solver in ("ipopt", "fatrop")}
    ip, fa = logs["ipopt"], logs["fatrop"]
    assert ip.n_steps == fa.n_steps == 30
    assert ip.n_failed == 0 and fa.n_failed == 0
    cost_ip, cost_fa = ip.column("cost"), fa.column("cost")
    assert np.all(np.abs(cost_fa - cost_ip) <= 1e-4 * np.abs(cost_ip) + 1e-6), np.max(np.abs(cost_fa - cost_ip))
    for name in ("delta", "y_e"):  # applied steering angle [rad], lateral offset [m]
        assert np.max(np.abs(fa.column(name) - ip.column(name))) < 1e-4, name
    assert np.max(np.abs(ip.column("y_e"))) > 1.0  # it did swerve


@pytest.fixture(scope="module")
def stagewise(suv):
    cfg = PlannerConfig(model="new", horizon=6, a_y_max_mps2=0.3 * G, max_obstacles=2)
    return StagewiseOCP(PlannerOCP(suv, cfg, graph="mx"))


def test_layout_round_trips_and_lifts_the_previous_input(stagewise):
    rng = np.random.default_rng(1)
    N, nx, nu = stagewise.N, stagewise.nx, stagewise.nu
    states, inputs, u_prev = rng.normal(size=(N + 1, nx)), rng.normal(size=(N, nu)), rng.normal(size=nu)
    w = stagewise.pack(states, inputs, u_prev)
    assert w.shape == (stagewise.n_w,) == (N * (nx + 2 * nu) + nx + nu,)
    s2, i2 = stagewise.unpack(w)
    assert np.allclose(s2, states) and np.allclose(i2, inputs)
    sw = stagewise.stage_width
    lifted = np.array([w[k * sw + nx: k * sw + nx + nu] for k in range(N + 1)]) * stagewise.u_scale
    assert np.allclose(lifted, np.vstack([u_prev, inputs]))  # v_k = u_{k-1}


def test_dual_shift_moves_each_row_one_stage_later(stagewise):
    keys = stagewise.row_keys
    lam_g = np.arange(len(keys), dtype=float)
    lam_x = np.arange(stagewise.n_w, dtype=float)
    lx, lg = stagewise.shift_duals(lam_x, lam_g)
    index = {key: i for i, key in enumerate(keys)}
    N = stagewise.N
    for i, (kind, k, j) in enumerate(keys):
        later = index.get((kind, k + 1, j))
        if kind.startswith("init"):
            assert lg[i] == i
        elif later is not None:
            assert lg[i] == later, (kind, k, j)
        else:  # the last stage keeps its own
            assert lg[i] == i and k == (N if kind == "node" else N - 1), (kind, k, j)
    assert np.array_equal(lx[: stagewise.stage_width], lam_x[stagewise.stage_width: 2 * stagewise.stage_width])
    # every stage after the first holds the same interval rows, shifted as one block
    assert {j for kind, k, j in keys if kind == "interval" and k == 1} > {j for kind, k, j in keys
                                                                            if kind == "interval" and k == 0}


def test_bad_solver_options_are_clear(suv):
    cfg = PlannerConfig(model="kinematic", horizon=5)
    with pytest.raises(ValueError, match="solver must be one of ipopt, fatrop"):
        Planner(suv, cfg, solver="fatropp")
    with pytest.raises(ValueError, match="rti=True"):
        Planner(suv, cfg, rti=True, solver="fatrop")
