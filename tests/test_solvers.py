"""The solver back ends (ltplan.solvers): the registry, proof that each back end really ran,
the same optimum from every back end, FATROP's stage-wise layout and dual shift, RTI steps that
move toward IPOPT's optimum and converge to it, and a back end registered from outside."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import ltplan
from ltplan.config import PlannerConfig, SolverOptions
from ltplan.errors import InputError
from ltplan.models.parameters import vehicle_vector
from ltplan.obstacles import Obstacle
from ltplan.planner import Planner
from ltplan.problem import PlannerProblem
from ltplan.scenario import load_scenario
from ltplan.simulation import simulate
from ltplan.solvers import make_backend, register_solver
from ltplan.solvers.fatrop import FatropBackend
from ltplan.solvers.ipopt import IpoptBackend
from ltplan.vehicle import G


def _near_car_scenario(model: str, horizon: int, duration_s: float, a_y_max_g: float | None = None,
                       car_s0_m: float = 40.0):
    """The paper scenario with the static car closer: the avoidance happens within the run."""
    sc = load_scenario("paper")
    static = dataclasses.replace(sc.obstacles[0], s0_m=car_s0_m)
    sc = dataclasses.replace(sc, obstacles=(static, sc.obstacles[1]), duration_s=duration_s)
    return sc.with_planner(model=model, horizon=horizon,
                           a_y_max_mps2=None if a_y_max_g is None else a_y_max_g * G)


def _one_solve_problem(suv, model="double_track", N=13, collision="ellipse", road_bound="centre"):
    """A problem instance whose optimum needs real work: a car in the way, a straight guess."""
    prob = PlannerProblem(PlannerConfig(model=model, horizon=N, max_obstacles=1, collision=collision,
                                        road_bound=road_bound))
    mod = prob.model
    states = np.zeros((N + 1, mod.nx))
    states[:, mod.ix("v")] = states[:, mod.ix("zeta")] = 20.0
    states[:, mod.ix("y_e")] = 0.5
    states[:, mod.ix("s")] = 2.0 * np.arange(N + 1)
    states[:, mod.ix("x_t")] = 0.1 * np.arange(N + 1)
    inputs = np.zeros((N, mod.nu))
    car = Obstacle("static car", 4.8, 1.9, 22.0, -0.5)
    obs = prob.collision.parameters(car, suv.length_m, suv.width_m, 0.15, 0.0, prob.config.ts_s * np.arange(N + 1))[None, :]
    y_bounds = (-0.8, 4.3)
    p = prob.parameters(vehicle_vector(suv), states[0], np.zeros(mod.nu), np.zeros(N + 1), 0.0, 20.0, obs,
                        y_bounds, (suv.length_m, suv.width_m))
    return prob, p, states, inputs, prob.variable_bounds(suv, y_bounds)


def test_registry_lists_the_back_ends():
    assert set(ltplan.available_solvers()) >= {"ipopt", "fatrop", "rti", "opti"}
    with pytest.raises(InputError, match="unknown solver; choose one of ipopt, fatrop"):
        SolverOptions(solver="fatropp")
    with pytest.raises(InputError, match="max_iter"):
        SolverOptions(max_iter=0)


@pytest.mark.parametrize("solver", ["ipopt", "fatrop", "opti", "rti"])
def test_each_back_end_runs_itself_and_reaches_ipopts_optimum(suv, solver):
    """One cold solve per back end on the same instance: the back end that was asked for ran
    (its own statistics prove it), and it reached IPOPT's optimum."""
    prob, p, states, inputs, bounds = _one_solve_problem(suv)
    ref, _ = make_backend(prob, SolverOptions()).solve(p, states, inputs, bounds)
    backend = make_backend(prob, SolverOptions(solver=solver))
    assert backend.name == solver
    plan, raw = backend.solve(p, states, inputs, bounds)
    assert plan.success, plan.status
    if solver == "ipopt":
        stats = backend.solver.stats()
        assert "fatrop" not in stats and stats["return_status"] == "Solve_Succeeded"
    elif solver == "fatrop":
        assert isinstance(backend, FatropBackend)
        stats = backend.solver.stats()
        assert "fatrop" in stats and stats["N"] == prob.N  # FATROP's own statistics, its stage count
        assert plan.status.startswith("fatrop converged")
    elif solver == "opti":
        assert backend.last_stats["return_status"] == "Solve_Succeeded"
        assert backend.opti.ng > prob.lbg.size  # variable bounds as general Opti constraints
    else:  # without multipliers the RTI solves cold by IPOPT, and says so
        assert plan.status == "rti cold start: Solve_Succeeded"
        assert isinstance(backend.cold, IpoptBackend)
    assert plan.cost == pytest.approx(ref.cost, rel=1e-5, abs=1e-8)
    np.testing.assert_allclose(plan.inputs[0] / prob.u_scale, ref.inputs[0] / prob.u_scale, atol=1e-4)


def test_rti_steps_move_toward_ipopts_optimum_and_converge(suv):
    """Repeated RTI steps at fixed parameters are Gauss-Newton SQP iterations: from a perturbed
    start each step gets closer to IPOPT's optimum and the iterates converge to it."""
    prob, p, states, inputs, bounds = _one_solve_problem(suv, model="kinematic")
    ipopt = make_backend(prob, SolverOptions())
    opt, opt_raw = ipopt.solve(p, states, inputs, bounds)
    assert opt.success
    rti = make_backend(prob, SolverOptions(solver="rti", qp_solver="qpoases"))  # exact QPs: the SQP itself is tested
    w_opt = opt_raw["w"]
    rng = np.random.default_rng(3)
    w = w_opt + 0.05 * rng.standard_normal(w_opt.size)  # a start near, but not at, the optimum
    w = np.clip(w, *bounds)
    st, inp = prob.unpack(w)
    duals = (np.zeros(prob.n_w), np.zeros(prob.lbg.size))
    dist = [np.linalg.norm(w - w_opt)]
    for _ in range(12):
        plan, raw = rti.solve(p, st, inp, bounds, duals)
        assert plan.success and plan.status == "rti" and plan.iterations == 1
        dist.append(np.linalg.norm(raw["w"] - w_opt))
        st, inp, duals = plan.states, plan.inputs, (raw["lam_x"], raw["lam_g"])
    assert dist[1] < 0.5 * dist[0], dist[:3]  # the first step moves toward the optimum
    assert dist[-1] < 1e-4 * max(1.0, np.linalg.norm(w_opt)), dist  # the iterates converge to it
    assert plan.cost == pytest.approx(opt.cost, rel=1e-6, abs=1e-9)


@pytest.mark.parametrize("geometry", [dict(collision="ellipse", road_bound="centre"),
                                      dict(collision="circles", road_bound="corners", constraints="soft")],
                         ids=["ellipse-hard", "circles-soft"])
def test_rti_closed_loop_stays_near_the_converged_one(suv, geometry):
    """(With hard circle and corner rows qpOASES finds some linearised QPs infeasible: 15 of 30
    steps fell back; soft rows keep every QP feasible.)"""
    sc = _near_car_scenario("kinematic", 13, 3.0).with_planner(**geometry)
    ip = simulate(sc, Planner(suv, sc.planner))
    rt = simulate(sc, Planner(suv, sc.planner, SolverOptions(solver="rti", qp_solver="qpoases")))
    assert rt.n_failed == 0 and not rt.collided
    statuses = [r["status"] for r in rt.rows]
    assert statuses[0].startswith("rti cold start") and statuses[1:] == ["rti"] * (rt.n_steps - 1)
    assert np.max(np.abs(rt.column("y_e") - ip.column("y_e"))) < 0.05
    assert np.max(np.abs(ip.column("y_e"))) > 1.0  # it did swerve


@pytest.mark.parametrize("model, horizon, a_y_max_g, car_s0_m", [("kinematic", 13, None, 40.0), ("new", 13, 0.3, 60.0)],
                         ids=["kinematic-N13", "new-N13-ay0.3g"])
def test_fatrop_closed_loop_is_the_ipopt_closed_loop(suv, model, horizon, a_y_max_g, car_s0_m):
    """Every step's optimum (cost, first input) agrees with IPOPT's on the same NLP, through an
    evasive manoeuvre; with |a_y| limited, the row FATROP must drop at stage 0 is exercised.
    (The new planner at N = 13: it swerves 2.4 m with |a_y| at its 0.3 g limit within the 3 s;
    at N = 25 FATROP's 30 solves took 10 s of the test's 17 s for the same checks.)
    (Circle rows: with the rectangle model's rows this manoeuvre has nearby local optima, and at
    the kinematic planner's step 3 FATROP settles on a cheaper one than IPOPT; single solves on
    the rectangle rows agree, tests/test_collision.py.)"""
    sc = _near_car_scenario(model, horizon, 3.0, a_y_max_g, car_s0_m).with_planner(collision="circles")
    logs = {solver: simulate(sc, Planner(suv, sc.planner, SolverOptions(solver=solver)))
            for solver in ("ipopt", "fatrop")}
    ip, fa = logs["ipopt"], logs["fatrop"]
    assert ip.n_steps == fa.n_steps == 30
    assert ip.n_failed == 0 and fa.n_failed == 0
    assert all(r["status"].startswith("fatrop converged") for r in fa.rows)
    assert all(r["status"] == "Solve_Succeeded" for r in ip.rows)
    cost_ip, cost_fa = ip.column("cost"), fa.column("cost")
    assert np.all(np.abs(cost_fa - cost_ip) <= 1e-4 * np.abs(cost_ip) + 1e-6), np.max(np.abs(cost_fa - cost_ip))
    for name in ("delta", "y_e"):  # applied steering angle [rad], lateral offset [m]
        assert np.max(np.abs(fa.column(name) - ip.column(name))) < 1e-4, name
    assert np.max(np.abs(ip.column("y_e"))) > 1.0  # it did swerve


@pytest.fixture(scope="module")
def fatrop():
    cfg = PlannerConfig(model="new", horizon=6, a_y_max_mps2=0.3 * G, max_obstacles=2)
    return make_backend(PlannerProblem.for_config(cfg), SolverOptions(solver="fatrop"))


def test_fatrop_layout_round_trips_and_lifts_the_previous_input(fatrop):
    rng = np.random.default_rng(1)
    prob = fatrop.problem
    N, nx, nu = prob.N, prob.nx, prob.nu
    states, inputs, u_prev = rng.normal(size=(N + 1, nx)), rng.normal(size=(N, nu)), rng.normal(size=nu)
    w = fatrop.pack(states, inputs, u_prev)
    assert w.shape == (fatrop.n_w,) == (N * (nx + 2 * nu) + nx + nu,)
    s2, i2 = fatrop.unpack(w)
    assert np.allclose(s2, states) and np.allclose(i2, inputs)
    sw = fatrop.stage_width
    lifted = np.array([w[k * sw + nx: k * sw + nx + nu] for k in range(N + 1)]) * prob.u_scale
    assert np.allclose(lifted, np.vstack([u_prev, inputs]))  # v_k = u_{k-1}
    lo, hi = prob.variable_bounds(load_scenario("paper").vehicle, (-0.8, 4.3))
    lo_f, hi_f = fatrop.convert_bounds((lo, hi))
    assert lo_f.shape == hi_f.shape == (fatrop.n_w,)
    free = np.concatenate([np.arange(k * sw + nx, k * sw + nx + nu) for k in range(N + 1)])
    assert np.all(np.isinf(lo_f[free])) and np.all(np.isinf(hi_f[free]))
    np.testing.assert_array_equal(np.delete(lo_f, free), lo)  # the rest: the problem's bounds, in order


def test_fatrop_dual_shift_moves_each_row_one_stage_later(fatrop):
    keys = fatrop.row_keys
    lam_g = np.arange(len(keys), dtype=float)
    lam_x = np.arange(fatrop.n_w, dtype=float)
    lx, lg = fatrop.shift_duals(lam_x, lam_g)
    index = {key: i for i, key in enumerate(keys)}
    N = fatrop.problem.N
    for i, (kind, k, j) in enumerate(keys):
        later = index.get((kind, k + 1, j))
        if kind.startswith("init"):
            assert lg[i] == i
        elif later is not None:
            assert lg[i] == later, (kind, k, j)
        else:  # the last stage keeps its own
            assert lg[i] == i and k == (N if kind == "node" else N - 1), (kind, k, j)
    assert np.array_equal(lx[: fatrop.stage_width], lam_x[fatrop.stage_width: 2 * fatrop.stage_width])
    # every stage after the first holds the same interval rows, shifted as one block
    assert {j for kind, k, j in keys if kind == "interval" and k == 1} > {j for kind, k, j in keys
                                                                            if kind == "interval" and k == 0}


def test_a_back_end_registered_from_outside_is_used_by_the_planner(suv):
    """A new back end is one class and one registry call: here IPOPT with a counter."""
    calls = []

    class CountingBackend(IpoptBackend):
        name = "counting"

        def solve(self, *args, **kwargs):
            calls.append(1)
            return super().solve(*args, **kwargs)

    register_solver("counting", CountingBackend)
    try:
        sc = dataclasses.replace(load_scenario("paper"), duration_s=0.5).with_planner(model="particle", horizon=8)
        log = simulate(sc, Planner(suv, sc.planner, SolverOptions(solver="counting")))
        assert "counting" in ltplan.available_solvers()
        assert len(calls) == log.n_steps == 5 and log.n_failed == 0
    finally:
        from ltplan import solvers

        solvers._REGISTRY.pop("counting", None)
