"""The NMPC planners in closed loop (paper scenario, curve, straight road) and the OCP's pieces:
obstacle prediction inside the NLP (eqs. 10-11), primal-dual warm start, failed-solve fallback.

Every closed-loop run propagates the planner's own model (``OwnModelPlant``), as in the paper.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from ltplan.models import build_model
from ltplan.obstacles import Obstacle
from ltplan.collision import ELLIPSE_FIELDS
from ltplan.config import SolverOptions
from ltplan.problem import Plan
from ltplan.planner import PUSH_OUT_BAND, Planner
from ltplan.scenario import Scenario, load_scenario
from ltplan.simulation import initial_planner_state, simulate
from ltplan.vehicle import G

PLANNERS = ("particle", "kinematic", "new")
ELLIPSE_TOL = 1e-3
BOUND_TOL = 1e-3


def _check_safe_run(log, sc: Scenario, vehicle) -> None:
    """No collision, every step outside every (unstretched) ellipse, all inside the road (8j)."""
    assert log.n_steps == int(round(sc.duration_s / sc.planner.ts_s)), "run stopped early"
    for j, name in enumerate(log.obstacle_names):
        ell = log.column(f"ellipse_{j}")
        k = int(np.argmin(ell))
        assert ell[k] >= 1.0 - ELLIPSE_TOL, (
            f"{name}: ellipse value {ell[k]:.5f} < 1 at t = {log.rows[k]['t']:.1f} s")
        clear = log.column(f"clearance_{j}")
        assert clear.min() > 0.0, f"{name}: footprints overlap (min clearance {clear.min():.3f} m)"
    assert not log.collided
    lo, hi = sc.ego_bounds(vehicle.width_m)
    y_e = log.column("y_e")
    assert y_e.min() >= lo - BOUND_TOL and y_e.max() <= hi + BOUND_TOL, (
        f"y_e in [{y_e.min():.3f}, {y_e.max():.3f}] leaves [{lo:.3f}, {hi:.3f}]")


def _failed_steps(log) -> str:
    bad = [(r["t"], r["status"]) for r in log.rows if not r["converged"]]
    return f"{len(bad)} non-converged step(s): {bad[:5]}"


# ------------------------------------------------------------------------------------------
# 1. straight road, no obstacle: converge to the lane centre and the reference speed
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("model", PLANNERS)
def test_straight_road_converges_to_lane_centre_and_reference_speed(suv, model):
    sc = dataclasses.replace(load_scenario("paper"), obstacles=(), ego_y0_m=1.0, ego_speed_mps=17.0,
                             v_ref_mps=20.0, duration_s=8.0).with_planner(model=model, horizon=25)
    log = simulate(sc)
    assert log.n_steps == 80
    assert log.n_failed == 0, _failed_steps(log)
    y_e, v = log.column("y_e"), log.column("speed")
    assert y_e[0] == 1.0 and v[0] == 17.0
    assert abs(y_e[-1]) < 0.05, f"final y_e = {y_e[-1]:.4f} m"
    assert abs(v[-1] - 20.0) < 0.2, f"final speed = {v[-1]:.4f} m/s"
    # it actually moved over and sped up (not a trivially flat log) and never overshot badly
    assert y_e.min() > -0.2 and np.abs(y_e[-10:]).max() < 0.05
    assert v.max() < 20.5


# ------------------------------------------------------------------------------------------
# 2. paper scenario (static car + oncoming car), all planners, the two experiment settings
# ------------------------------------------------------------------------------------------

PAPER_CASES = [(m, 25, 0.3) for m in PLANNERS] + [(m, 13, None) for m in PLANNERS]


@pytest.fixture(scope="module")
def paper_run():
    """``paper_run(model, horizon, a_y_max_g)``: ``(scenario, log)`` of the paper scenario with that
    planner (default solver options), simulated once in this module (the warm-start test reads the
    new planner's N = 13 run too)."""
    runs = {}

    def get(model: str, horizon: int, a_y_max_g: float | None):
        key = (model, horizon, a_y_max_g)
        if key not in runs:
            sc = load_scenario("paper").with_planner(
                model=model, horizon=horizon, a_y_max_mps2=None if a_y_max_g is None else a_y_max_g * G)
            runs[key] = (sc, simulate(sc))
        return runs[key]

    return get


@pytest.mark.parametrize("model, horizon, a_y_max_g", PAPER_CASES,
                         ids=[f"{m}-N{n}" + ("-ay0.3g" if a else "") for m, n, a in PAPER_CASES])
def test_paper_scenario_passes_both_obstacles(suv, model, horizon, a_y_max_g, paper_run):
    sc, log = paper_run(model, horizon, a_y_max_g)
    assert log.n_failed == 0, _failed_steps(log)
    s = log.column("s")
    assert s[-1] > 390.0, f"final s = {s[-1]:.1f} m"
    # the oncoming car is passed: at the end it is behind the ego
    assert log.rows[-1]["obs1_s"] < s[-1] - 5.0
    _check_safe_run(log, sc, suv)
    # the ego left its lane to pass the static car (it did evade, not stop)
    i_static = int(np.argmin(np.abs(s - 180.0)))
    assert log.column("y_e")[i_static] > 1.5
    a_y = np.abs(log.column("a_y"))
    if a_y_max_g is not None:
        limit = a_y_max_g * G
        # The reference planners' a_y is set by the applied input at the measured state (stage 0),
        # so it holds to the solver tolerance. The double track's a_y = v r is a state: the limit
        # holds at the planner's predicted node 1 (checked strictly below), and the plant's finer
        # RK4 (4 substeps vs the planner's 1) lands up to ~2e-3 m/s^2 off it, hence 1e-3 g there.
        tol = 1e-3 * G if model == "new" else 1e-3
        assert a_y.max() <= limit + tol, f"max |a_y| = {a_y.max() / G:.5f} g"
        if model == "new":
            mod = build_model("double_track", suv)
            iv, ir = mod.ix("v"), mod.ix("r")
            worst = max(float(np.abs(p[1:-1, iv] * p[1:-1, ir]).max()) for p in log.plans)
            assert worst <= limit * (1 + 1e-6) + 1e-6, f"planned |a_y| = {worst / G:.6f} g"
    else:
        # N = 13 without the limit: the late evasion needs more than the linear-range 0.3 g
        assert a_y.max() > 0.4 * G


# ------------------------------------------------------------------------------------------
# 3. obstacle prediction (eqs. 10-11)
# ------------------------------------------------------------------------------------------

def test_obstacle_at_agrees_with_predict():
    o = Obstacle("o", 4.8, 1.9, s0_m=30.0, y0_m=2.0, v_t_mps=-5.0, v_n_mps=-0.4, a_t_mps2=1.5, a_n_mps2=0.3)
    for t in (0.0, 0.3, 1.0, 2.7):
        s, y = o.predict(t)
        assert s == pytest.approx(30.0 - 5.0 * t + 0.75 * t * t, abs=1e-12)
        assert y == pytest.approx(2.0 - 0.4 * t + 0.15 * t * t, abs=1e-12)
        moved = o.at(t)
        assert (moved.s0_m, moved.y0_m) == pytest.approx((s, y), abs=1e-12)
        assert moved.v_t_mps == pytest.approx(-5.0 + 1.5 * t) and moved.v_n_mps == pytest.approx(-0.4 + 0.3 * t)
        assert (moved.a_t_mps2, moved.a_n_mps2) == (1.5, 0.3)
        for tau in (0.0, 0.4, 1.3):  # predicting from the moved obstacle = predicting further
            assert moved.predict(tau) == pytest.approx(o.predict(t + tau), abs=1e-9)
    ts = np.array([0.0, 0.5, 1.5])
    s_arr, y_arr = o.predict(ts)
    np.testing.assert_allclose(s_arr, [o.predict(float(t))[0] for t in ts])
    np.testing.assert_allclose(y_arr, [o.predict(float(t))[1] for t in ts])


# ------------------------------------------------------------------------------------------
# 4. curved road: follow the curve, avoid the stopped car
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("model", PLANNERS)
def test_curve_scenario_follows_curve_and_avoids_stopped_car(suv, model, scenario_run):
    sc = load_scenario("curve").with_planner(model=model)
    if model == "particle":  # the session's run of the curve scenario with it (conftest.scenario_run)
        shared, run = scenario_run("curve", "particle")
        assert (shared.planner, shared.solver, shared.duration_s) == (sc.planner, sc.solver, sc.duration_s)
        log = run.log
    else:
        log = simulate(sc)
    assert log.n_failed == 0, _failed_steps(log)
    _check_safe_run(log, sc, suv)
    y_e, s = log.column("y_e"), log.column("s")
    assert abs(y_e[-1]) < 0.3, f"final y_e = {y_e[-1]:.3f} m"
    assert s[-1] > 160.0 + 20.0, "did not pass the stopped car"
    assert y_e[int(np.argmin(np.abs(s - 160.0)))] > 1.5  # passed it on the left
    # the ego turned with the road: through the 200 m arc of 150 m radius (4/3 rad) onto the
    # lead-out, and its own yaw rate integrates to that turn
    assert s[-1] > 60.0 + 200.0 + 10.0
    heading = log.column("heading")
    assert heading[-1] - heading[0] == pytest.approx(200.0 / 150.0, abs=0.05)
    assert np.sum(log.column("yaw_rate")[:-1]) * sc.planner.ts_s == pytest.approx(heading[-1] - heading[0], abs=0.05)


# ------------------------------------------------------------------------------------------
# 5. warm start
# ------------------------------------------------------------------------------------------

def test_warm_start_needs_fewer_iterations(suv, paper_run):
    sc = dataclasses.replace(load_scenario("paper"), duration_s=12.0).with_planner(model="new", horizon=13)
    # warm: the first 12 s (120 steps) of the paper run at N = 13, whose default options start warm
    # (a run does not depend on its duration: the same steps as a 12 s run)
    full_sc, full = paper_run("new", 13, None)
    assert full_sc.planner == sc.planner and full_sc.solver == SolverOptions(warm_start=True)
    warm = full.rows[:120]
    cold = simulate(sc, Planner(suv, sc.planner, SolverOptions(warm_start=False)))
    assert all(r["converged"] for r in warm) and cold.n_failed == 0
    it_w, it_c = np.mean([r["iterations"] for r in warm]), cold.column("iterations").mean()
    assert cold.n_steps == len(warm) == 120
    assert it_w < 0.8 * it_c, f"mean iterations warm {it_w:.2f} vs cold {it_c:.2f}"


# ------------------------------------------------------------------------------------------
# 7. failed solve: fall back to the shifted previous plan and go on
# ------------------------------------------------------------------------------------------

def test_failed_solve_falls_back_to_shifted_plan(suv, monkeypatch):
    sc = dataclasses.replace(load_scenario("paper"), duration_s=3.0).with_planner(model="new", horizon=13)
    planner = Planner(suv, sc.planner)
    original = planner.backend.solve
    fail_at = {0, 10, 11}
    returned: list[Plan] = []

    def flaky_solve(*args, **kwargs):
        plan, raw = original(*args, **kwargs)
        if len(returned) in fail_at:  # a failed solve whose (garbage) result must not be used
            plan = Plan(success=False, status="Fake_Failure", iterations=plan.iterations,
                        solve_time_s=plan.solve_time_s, cost=math.nan,
                        states=plan.states + 7.0, inputs=np.full_like(plan.inputs, 0.123))
        returned.append(plan)
        return plan, raw

    monkeypatch.setattr(planner.backend, "solve", flaky_solve)
    log = simulate(sc, planner)
    assert log.n_steps == 30 and len(returned) == 30  # the run went on
    names = planner.model.input_names
    applied = np.array([[r[n] for n in names] for r in log.rows])
    for k, r in enumerate(log.rows):
        flagged = k in fail_at
        assert (r["converged"], r["fallback"]) == ((0, 1) if flagged else (1, 0)), (k, r["status"])
    assert log.n_failed == 3 and log.column("fallback").sum() == 3
    assert "Fake_Failure" in log.rows[10]["status"]
    # step 0 has no previous plan: the cold guess, i.e. the previous (zero) input
    np.testing.assert_array_equal(applied[0], np.zeros(len(names)))
    # step 10: the previous plan's second input; step 11 (second failure in a row): its third
    np.testing.assert_allclose(applied[10], returned[9].inputs[1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(applied[11], returned[9].inputs[2], rtol=0, atol=1e-12)
    assert not np.allclose(applied[10], 0.123)
    # the fallback plan is the shifted previous prediction (absolute s)
    i_s = planner.model.ix("s")
    np.testing.assert_allclose(log.plans[10][1:-1, i_s], log.plans[9][2:, i_s], atol=1e-9)
    # and the run recovers: steps after the failures converge and the ego keeps its lane
    assert all(r["converged"] for r in log.rows[12:])
    assert np.abs(log.column("y_e")).max() < 0.05
    assert np.abs(log.column("speed") - 20.0).max() < 0.5


# ------------------------------------------------------------------------------------------
# guess push-out: a guess on an obstacle's centre line is nudged to the side with more room
# ------------------------------------------------------------------------------------------

def test_push_out_nudges_only_nodes_on_the_centre_line(suv):
    sc = load_scenario("paper").with_planner(model="kinematic", horizon=10)
    pl = Planner(suv, sc.planner)
    static = dataclasses.replace(sc.obstacles[0], s0_m=15.0)
    obs = pl.obstacle_parameters([static], 0.0)
    dw = obs[0, ELLIPSE_FIELDS.index("dw")]
    states, _ = pl._cold_guess(initial_planner_state(pl.model, sc))  # y_e = 0 at 20 m/s: s = 0..20 m
    iy, is_ = pl.model.ix("y_e"), pl.model.ix("s")
    states[9, iy] = 0.5 * dw  # inside the ellipse, but off its centre line
    pushed = pl._push_out_of_obstacles(states, obs, 0.0, (-0.8, 4.3))  # more room on the left
    moved = np.flatnonzero(pushed[:, iy] != states[:, iy])
    assert len(moved) >= 3 and 9 not in moved and 0 not in moved
    assert np.all(np.abs(states[moved, is_] - 15.0) < 10.0)  # near the car
    assert np.allclose(pushed[moved, iy], PUSH_OUT_BAND * dw)
    right = pl._push_out_of_obstacles(states, obs, 0.0, (-4.3, 0.8))  # more room on the right
    assert np.allclose(right[moved, iy], -PUSH_OUT_BAND * dw)
    assert np.array_equal(np.delete(pushed, moved, axis=0), np.delete(states, moved, axis=0))


@pytest.mark.parametrize("model", ["kinematic", "new"])
@pytest.mark.parametrize("edges, side", [((-5.25, 5.25), 1.0), ((-5.25, 1.75), -1.0)],
                         ids=["symmetric-road", "room-on-the-right"])
def test_cold_start_with_car_ahead_on_the_centre_line_swerves(suv, model, edges, side):
    """The cold guess runs through the car's centre; without the nudge IPOPT cannot leave it
    on a symmetric road (it stops at the iteration limit)."""
    sc = load_scenario("paper")
    static = dataclasses.replace(sc.obstacles[0], s0_m=30.0)
    sc = dataclasses.replace(sc, obstacles=(static,), y_right_edge_m=edges[0], y_left_edge_m=edges[1])
    sc = sc.with_planner(model=model, horizon=25)
    pl = Planner(suv, sc.planner)
    res = pl.step(initial_planner_state(pl.model, sc), np.zeros(pl.model.nu), list(sc.obstacles), sc.road,
                  sc.y_ref_m, sc.v_ref_mps, sc.ego_bounds(suv.width_m))
    assert res.plan.success, res.plan.status
    st = res.plan.states
    at_car = np.argmin(np.abs(st[:, pl.model.ix("s")] - 30.0))
    dw = pl.obstacle_parameters([static], 0.0)[0, ELLIPSE_FIELDS.index("dw")]
    assert side * st[at_car, pl.model.ix("y_e")] > 0.9 * dw
    assert st[:, pl.model.ix("v")].min() > 19.0  # it swerves instead of braking
