"""The stage-wise SQP back end (ltplan.solvers.sqp) and the real-time iteration on HPIPM: the
layout round-trips, the SQP reaches IPOPT's optimum (a hard cold start and every step of an
evasive closed loop), RTI steps on HPIPM move toward the optimum and converge to it, and each
back end proves that it ran (its statistics name it and its QP solver)."""

from __future__ import annotations

import numpy as np
import pytest

from ltplan.config import SolverOptions
from ltplan.errors import InputError
from ltplan.planner import Planner
from ltplan.simulation import simulate
from ltplan.solvers import available_solvers, make_backend
from ltplan.solvers.sqp import SqpBackend

from test_solvers import _near_car_scenario, _one_solve_problem


def test_sqp_is_registered_and_qp_solver_is_checked():
    assert "sqp" in available_solvers()
    with pytest.raises(InputError, match="qp_solver.*unknown QP solver"):
        SolverOptions(solver="rti", qp_solver="hpipmm")


def test_stagewise_layout_round_trips_and_eliminates_x0(suv):
    prob, p, states, inputs, bounds = _one_solve_problem(suv)
    nlp = make_backend(prob, SolverOptions(solver="sqp")).nlp
    N, nx, nu = prob.N, prob.nx, prob.nu
    assert nlp.n_w == N * (nx + 2 * nu)  # no x_0, no v_0: the initial node is a parameter
    assert nlp.nx_stages == [0] + [nx + nu] * N and nlp.nu_stages == [nu] * N + [0]
    assert len(nlp.ng) == N + 1 and sum(nlp.ng) + N * (nx + nu) == nlp.lbg.size
    w = nlp.pack(states, inputs)
    st, inp = nlp.unpack(w, states[0])
    np.testing.assert_allclose(st, states, rtol=0, atol=1e-12)
    np.testing.assert_allclose(inp, inputs, rtol=0, atol=1e-12)
    # the lifted input of node k+1 is u_k, and its bounds are free
    z2 = w[nlp.z_start(2): nlp.z_start(2) + nx + nu]
    np.testing.assert_allclose(z2[nx:], inputs[1] / prob.u_scale)
    lbx, ubx = nlp.convert_bounds(bounds)
    assert np.all(np.isinf(lbx[nlp.z_start(2) + nx: nlp.z_start(2) + nx + nu]))
    np.testing.assert_allclose(nlp.to_problem_layout(w, p)[prob.nx + prob.nu:], prob.pack(states, inputs)[prob.nx + prob.nu:])


def test_sqp_reaches_ipopts_optimum_from_a_hard_cold_start(suv):
    """A car in the way, a straight guess (the first QPs' linearised constraints have no
    feasible point): the line search still gets there, to IPOPT's optimum."""
    prob, p, states, inputs, bounds = _one_solve_problem(suv)
    ref, _ = make_backend(prob, SolverOptions()).solve(p, states, inputs, bounds)
    backend = make_backend(prob, SolverOptions(solver="sqp"))
    assert isinstance(backend, SqpBackend) and backend.name == "sqp"
    plan, raw = backend.solve(p, states, inputs, bounds)
    assert plan.success and plan.status == "sqp converged", plan.status
    stats = backend.solver_stats()
    assert stats["qp_solver"] == "hpipm" and stats["back_end"] == "sqp" and stats["qp_iterations"] > 0
    assert plan.iterations == stats["sqp_iterations"] > 1
    assert plan.cost == pytest.approx(ref.cost, rel=1e-6)
    np.testing.assert_allclose(plan.inputs / prob.u_scale, ref.inputs / prob.u_scale, atol=1e-4)


def test_sqp_closed_loop_is_the_ipopt_closed_loop(suv):
    """Every step of an evasive manoeuvre: the same optimum as IPOPT (cost, applied input)."""
    sc = _near_car_scenario("kinematic", 13, 3.0)
    ip = simulate(sc, Planner(suv, sc.planner))
    sq = simulate(sc, Planner(suv, sc.planner, SolverOptions(solver="sqp")))
    assert ip.n_steps == sq.n_steps == 30 and sq.n_failed == 0
    assert all(r["status"] == "sqp converged" for r in sq.rows)
    c_ip, c_sq = ip.column("cost"), sq.column("cost")
    assert np.all(np.abs(c_sq - c_ip) <= 1e-4 * np.abs(c_ip) + 1e-6), np.max(np.abs(c_sq - c_ip))
    assert np.max(np.abs(sq.column("y_e") - ip.column("y_e"))) < 1e-4
    assert np.max(np.abs(ip.column("y_e"))) > 1.0  # it did swerve


def test_rti_on_hpipm_moves_toward_ipopts_optimum_and_converges(suv):
    """Repeated RTI steps (HPIPM, stage-wise QP) at fixed parameters from a perturbed start:
    the first step gets closer to IPOPT's optimum, the iterates converge to it."""
    prob, p, states, inputs, bounds = _one_solve_problem(suv, model="kinematic")
    opt, _ = make_backend(prob, SolverOptions()).solve(p, states, inputs, bounds)
    assert opt.success
    rti = make_backend(prob, SolverOptions(solver="rti", qp_solver="hpipm"))
    assert rti.sqp is not None and rti.sqp.one_iteration
    nlp = rti.sqp.nlp
    w_opt, w, st, inp, duals = perturbed_start(nlp, opt.states, opt.inputs, bounds)
    dist = [np.linalg.norm(w - w_opt)]
    for _ in range(12):
        plan, raw = rti.solve(p, st, inp, bounds, duals)
        assert plan.success and plan.status == "rti" and plan.iterations == 1, plan.status
        assert rti.solver_stats()["qp_solver"] == "hpipm" and rti.solver_stats()["sqp_iterations"] == 1
        dist.append(np.linalg.norm(raw["w"] - w_opt))
        st, inp, duals = plan.states, plan.inputs, (raw["lam_x"], raw["lam_g"])
    assert dist[1] < 0.5 * dist[0], dist[:3]
    assert dist[-1] < 1e-4 * max(1.0, np.linalg.norm(w_opt)), dist
    assert plan.cost == pytest.approx(opt.cost, rel=1e-6, abs=1e-9)


def test_rti_on_hpipm_closed_loop_stays_near_the_converged_one(suv):
    sc = _near_car_scenario("kinematic", 13, 3.0)
    ip = simulate(sc, Planner(suv, sc.planner))
    rt = simulate(sc, Planner(suv, sc.planner, SolverOptions(solver="rti", qp_solver="hpipm")))
    assert rt.n_failed == 0 and not rt.collided
    statuses = [r["status"] for r in rt.rows]
    assert statuses[0] == "rti cold start: sqp converged" and statuses[1:] == ["rti"] * (rt.n_steps - 1)
    assert np.max(np.abs(rt.column("y_e") - ip.column("y_e"))) < 0.05
    assert np.max(np.abs(ip.column("y_e"))) > 1.0


def _violation(prob, w_problem, p, bounds) -> float:
    """The largest constraint or bound violation of ``w_problem`` (the problem's layout), from
    the problem's own NLP (not the SQP's stage-wise one)."""
    import casadi as ca

    nlp = prob.assemble(ca.SX)
    g = np.asarray(ca.Function("g", [nlp["x"], nlp["p"]], [nlp["g"]])(w_problem, p)).ravel()
    vg = np.maximum(np.maximum(prob.lbg - g, g - prob.ubg), 0.0)
    vx = np.maximum(np.maximum(bounds[0] - w_problem, w_problem - bounds[1]), 0.0)
    return float(max(vg.max(), vx.max()))


def test_sqp_cut_short_hands_back_its_iterate_only_when_feasible(suv):
    """A solve stopped by the iteration cap before convergence: its last iterate is a plan
    exactly when it violates no constraint by more than ``tol`` (checked on the problem's own
    NLP); the early iterates from the hard cold start (straight through the car) are not."""
    prob, p, states, inputs, bounds = _one_solve_problem(suv)
    backend = make_backend(prob, SolverOptions(solver="sqp"))
    full, _ = backend.solve(p, states, inputs, bounds)
    assert full.status == "sqp converged" and full.iterations > 4
    kinds = set()
    for max_iter in range(1, full.iterations):
        backend.options = SolverOptions(solver="sqp", max_iter=max_iter)
        plan, raw = backend.solve(p, states, inputs, bounds)
        assert plan.iterations == max_iter
        feasible = _violation(prob, raw["w_problem"], p, bounds) <= backend.options.tol
        assert plan.success == feasible, (max_iter, plan.status)
        assert plan.status == ("sqp feasible iterate (max iterations)" if feasible else "sqp max iterations")
        if feasible:
            assert plan.cost == pytest.approx(float(backend.nlp.merit(raw["w"], p)[0]), rel=1e-12)
        kinds.add(feasible)
    assert kinds == {True, False}  # both cases were met


def test_sqp_over_its_time_budget_fails_unless_its_iterate_is_feasible(suv):
    """The time budget spent before the first QP: the iterate is the guess. The straight guess
    through the car is no plan (the planner's fallback takes over); the optimum is one."""
    prob, p, states, inputs, bounds = _one_solve_problem(suv)
    opt, _ = make_backend(prob, SolverOptions(solver="sqp")).solve(p, states, inputs, bounds)
    backend = make_backend(prob, SolverOptions(solver="sqp", time_budget_s=1e-9))
    cut, raw = backend.solve(p, states, inputs, bounds)
    assert not cut.success and cut.status == "sqp time budget 0 ms exceeded" and cut.iterations == 0
    assert backend.solver_stats()["primal_infeasibility"] > 1e-2
    assert _violation(prob, raw["w_problem"], p, bounds) > 1e-2
    again, _ = backend.solve(p, opt.states, opt.inputs, bounds)
    assert again.success and again.status == "sqp feasible iterate (time budget 0 ms exceeded)"
    assert backend.solver_stats()["primal_infeasibility"] <= backend.options.tol


def test_sqp_refuses_soft_constraints_with_a_clear_error():
    """The stage-wise SQP has no slack variables: soft constraints are an InputError naming the field."""
    from ltplan.config import PlannerConfig, SolverOptions
    from ltplan.errors import InputError
    from ltplan.problem import PlannerProblem
    from ltplan.solvers import make_backend

    problem = PlannerProblem(PlannerConfig(model="particle", horizon=5, constraints="soft"))
    for options in (SolverOptions(solver="sqp"), SolverOptions(solver="rti", qp_solver="hpipm")):
        with pytest.raises(InputError, match="constraints"):
            make_backend(problem, options)


def perturbed_start(nlp, states, inputs, bounds, seed: int = 3, scale: float = 0.05):
    """A start near the optimum ``(states, inputs)`` of the stage-wise NLP ``nlp``: the packed
    optimum ``w_opt`` plus ``scale`` x standard normal noise, clipped to the bounds; returns
    ``(w_opt, w, guess states, guess inputs, zero duals)``."""
    w_opt = nlp.pack(states, inputs)
    lbx, ubx = nlp.convert_bounds(bounds)
    w = np.clip(w_opt + scale * np.random.default_rng(seed).standard_normal(w_opt.size), lbx, ubx)
    st, inp = nlp.unpack(w, states[0])
    return w_opt, w, st, inp, (np.zeros(nlp.n_w), np.zeros(nlp.lbg.size))
