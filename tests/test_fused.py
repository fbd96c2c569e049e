"""The fused SQP step (ltplan.solvers.fused): one compiled C function per SQP iteration gives the
numbers of the uncompiled graph, the SQP through it reaches IPOPT's optimum, RTI steps through it
converge to that optimum, and without a C build the back ends fall back to the separate calls."""

from __future__ import annotations

import numpy as np
import pytest

from ltplan import codegen
from ltplan.codegen import CompileError
from ltplan.config import SolverOptions
from ltplan.solvers import fused
from ltplan.solvers.sqp import SqpBackend

from test_solvers import _one_solve_problem
from test_sqp import perturbed_start

FUSED = SolverOptions(solver="sqp", codegen=True, hessian="auto")


@pytest.fixture(scope="module")
def kinematic(suv):
    return _one_solve_problem(suv, model="kinematic")


@pytest.fixture(scope="module")
def reference(kinematic):
    """IPOPT's optimum of the kinematic instance."""
    from ltplan.solvers import make_backend

    prob, p, states, inputs, bounds = kinematic
    plan, _ = make_backend(prob, SolverOptions()).solve(p, states, inputs, bounds)
    assert plan.success
    return plan


def test_compiled_step_equals_the_uncompiled_graph(kinematic):
    prob, p, states, inputs, bounds = kinematic
    backend = SqpBackend(prob, FUSED)
    fs = backend.fused
    assert fs is not None and fs.path.is_file()
    nlp = backend.nlp
    lbx, ubx = nlp.convert_bounds(bounds)
    w = np.clip(nlp.pack(states, inputs), lbx, ubx)
    lam = np.random.default_rng(1).standard_normal(nlp.lbg.size)
    for name, value in (("w", w), ("p", p), ("lam_g", lam), ("lbx", lbx), ("ubx", ubx)):
        fs.inputs[name][:] = value
    out = {k: v.copy() for k, v in fs().items()}
    assert fs.qp_status in (0, 1) and fs.qp_iterations > 0 and fs.qp_residual < 1e-6
    ref = fs.function(w, p, lam, lbx, ubx)
    for i, name in enumerate(fs.function.name_out()):
        expected = np.asarray(ref[i]).ravel()
        assert np.any(expected != 0.0), name  # every output carries numbers
        np.testing.assert_allclose(out[name], expected, rtol=1e-9, atol=1e-9 * max(1.0, np.abs(expected).max()),
                                   err_msg=name)
    # the linearisation inside agrees with the separately compiled one
    lin = nlp.linearise(w, p, lam)
    np.testing.assert_allclose(out["g"], np.asarray(lin[2]).ravel(), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out["grad_lag"], np.asarray(lin[5]).ravel(), rtol=1e-10, atol=1e-10)
    # the KKT measures at the full step, computed in C, are the NumPy ones of the SQP's loop
    w1 = w + out["d"]
    dual, primal = backend._kkt(out["grad_lag1"], out["lam_x"], out["lam_g_qp"], out["g1"], w1, lbx, ubx)
    worst, l1 = nlp.violation(out["g1"], w1, lbx, ubx)
    assert primal == worst and primal > 0.0 and dual > 0.0
    np.testing.assert_allclose(out["kkt1"], [dual, worst, l1], rtol=1e-12)
    assert out["sum_qp"][0] == pytest.approx(out["d"].sum() + out["lam_x"].sum() + out["lam_g_qp"].sum(), rel=1e-12)
    assert fs.qp_summary() == (fs.qp_status, fs.qp_iterations, fs.qp_ok)


def test_fused_sqp_reaches_ipopts_optimum(kinematic, reference):
    prob, p, states, inputs, bounds = kinematic
    backend = SqpBackend(prob, FUSED)
    plan, raw = backend.solve(p, states, inputs, bounds)
    st = backend.solver_stats()
    assert st["fused"] is True and st["t_wall_sqp_fused"] > 0
    assert plan.success and plan.status == "sqp converged" and plan.iterations > 1
    assert plan.cost == pytest.approx(reference.cost, rel=1e-6)
    np.testing.assert_allclose(plan.inputs / prob.u_scale, reference.inputs / prob.u_scale, atol=1e-4)
    # with the Gauss-Newton Hessian (the separate calls have no other), the same iterates as the
    # separate calls
    gn = SqpBackend(prob, SolverOptions(solver="sqp", codegen=True, hessian="gauss-newton"))
    plan_gn, _ = gn.solve(p, states, inputs, bounds)
    sep = SqpBackend(prob, SolverOptions(solver="sqp", codegen=True, fused_step=False))
    assert sep.fused is None and gn.fused is not None
    plan_sep, _ = sep.solve(p, states, inputs, bounds)
    assert plan_sep.iterations == plan_gn.iterations and sep.solver_stats()["fused"] is False
    np.testing.assert_allclose(plan_gn.inputs, plan_sep.inputs, rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(plan_gn.inputs / prob.u_scale, reference.inputs / prob.u_scale, atol=1e-4)


def test_fused_rti_steps_converge_to_ipopts_optimum(kinematic, reference):
    prob, p, states, inputs, bounds = kinematic
    rti = SqpBackend(prob, FUSED, one_iteration=True)
    assert rti.fused_rti is not None and rti.fused_rti.function.name_out()[-1] == "grad_lag"  # no trial point
    nlp = rti.nlp
    w_opt, w, st, inp, duals = perturbed_start(nlp, reference.states, reference.inputs, bounds)
    dist = [np.linalg.norm(w - w_opt)]
    for _ in range(12):
        plan, raw = rti.solve(p, st, inp, bounds, duals)
        assert plan.success and plan.status == "rti" and plan.iterations == 1, plan.status
        assert rti.solver_stats()["fused"] is True
        dist.append(np.linalg.norm(raw["w"] - w_opt))
        st, inp, duals = plan.states, plan.inputs, (raw["lam_x"], raw["lam_g"])
    assert dist[1] < 0.5 * dist[0], dist[:3]
    assert dist[-1] < 1e-4 * max(1.0, np.linalg.norm(w_opt)), dist
    assert plan.cost == pytest.approx(reference.cost, rel=1e-6, abs=1e-9)


def test_without_a_c_build_the_separate_calls_are_used(kinematic, reference, monkeypatch, tmp_path):
    prob, p, states, inputs, bounds = kinematic

    def no_headers(setting=None):
        raise CompileError("fused SQP step", "gcc", "the CasADi package has no hpipm_d_ocp_qp_ipm.h")

    monkeypatch.setattr(fused, "hpipm_build_flags", no_headers)
    with pytest.warns(RuntimeWarning, match="fused SQP step unavailable.*hpipm_d_ocp_qp_ipm.h"):
        backend = SqpBackend(prob, FUSED)
    assert backend.fused is None
    plan, _ = backend.solve(p, states, inputs, bounds)
    assert plan.success and backend.solver_stats()["fused"] is False
    assert plan.cost == pytest.approx(reference.cost, rel=1e-6)


def test_a_missing_compiler_falls_back_too(kinematic, monkeypatch, tmp_path):
    prob = kinematic[0]
    monkeypatch.setenv("LTPLAN_CACHE", str(tmp_path))  # nothing cached: the compiler is needed
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    with pytest.warns(RuntimeWarning, match="fused SQP step unavailable.*not found"):
        fs = fused.build_fused(_nlp(prob), {}, "t_step", True, "ltplan_t_step")
    assert fs is None


def _nlp(prob):
    from ltplan.solvers.sqp import StagewiseNlp

    return StagewiseNlp(prob, codegen=False)


def test_status_patch_refuses_unknown_generated_code():
    with pytest.raises(CompileError, match="0 status checks"):
        fused._patch_source("int main(void) { return 0; }")
    code = "  p.hpipm_options.mu0 = 10.;\n  p.hpipm_options.mode = 1;\n  if (d.return_status!=0) {\n    return -1;\n  }\n"
    patched = fused._patch_source(code)
    assert "ltplan_qp_info[0] = d.return_status" in patched and "return -1" not in patched
    # HPIPM's defaults of the mode (1: SPEED) before CasADi's settings
    assert patched.index("d_ocp_qp_ipm_arg_set_default((enum hpipm_mode) 1, &p.hpipm_options)") \
        < patched.index("p.hpipm_options.mu0 = 10.")
    assert codegen.CFLAGS  # the fused build adds its flags to these, it does not replace them


def test_exact_hessian_option_reaches_the_same_optimum_in_fewer_iterations(suv):
    """An evasive closed loop (kinematic, N = 13): with the exact Hessian (and with "auto") every
    step is IPOPT's optimum, in fewer SQP iterations than Gauss-Newton alone."""
    from ltplan.planner import Planner
    from ltplan.simulation import simulate

    from test_solvers import _near_car_scenario

    sc = _near_car_scenario("kinematic", 13, 3.0)
    ip = simulate(sc, Planner(suv, sc.planner))
    iters = {}
    for hessian in ("gauss-newton", "exact", "auto"):
        sq = simulate(sc, Planner(suv, sc.planner, SolverOptions(solver="sqp", codegen=True, hessian=hessian)))
        assert sq.n_failed == 0 and all(r["status"] == "sqp converged" for r in sq.rows), hessian
        c_ip, c_sq = ip.column("cost"), sq.column("cost")
        assert np.all(np.abs(c_sq - c_ip) <= 1e-4 * np.abs(c_ip) + 1e-6), (hessian, np.max(np.abs(c_sq - c_ip)))
        iters[hessian] = sq.column("iterations").sum()
    assert iters["exact"] < iters["gauss-newton"] and iters["auto"] < iters["gauss-newton"], iters


def test_hessian_option_is_checked():
    from ltplan.errors import InputError

    with pytest.raises(InputError, match="hessian.*unknown Hessian"):
        SolverOptions(solver="sqp", hessian="newton")


def test_step_curvature_from_the_qp_optimality_conditions(kinematic):
    """``d' H d`` recovered from the QP's multipliers equals the product with the Hessian itself,
    for the Gauss-Newton and the exact (indefinite) Hessian."""
    import casadi as ca

    prob, p, states, inputs, bounds = kinematic
    backend = SqpBackend(prob, FUSED)
    nlp = backend.nlp
    plan, raw = backend.solve(p, states, inputs, bounds)
    lbx, ubx = nlp.convert_bounds(bounds)
    w = np.clip(raw["w"] + 1e-2 * np.random.default_rng(0).standard_normal(nlp.n_w), lbx, ubx)
    for fs, hess in ((backend.fused, lambda: nlp.linearise(w, p, raw["lam_g"])[0]),
                     (backend.fused_exact, lambda: nlp.hess_exact_sx(w, p, raw["lam_g"]))):
        for name, value in (("w", w), ("p", p), ("lam_g", raw["lam_g"]), ("lbx", lbx), ("ubx", ubx)):
            fs.inputs[name][:] = value
        out = fs()
        assert fs.qp_ok
        d = out["d"].copy()
        direct = d @ np.asarray(ca.DM(hess())) @ d
        assert backend._curvature(d, out["lam_x"], out["lam_g_qp"], out, w, lbx, ubx) == \
            pytest.approx(direct, rel=1e-6, abs=1e-9)
    assert np.linalg.eigvalsh(np.asarray(ca.DM(nlp.hess_exact_sx(w, p, raw["lam_g"])))).min() < 0  # indefinite
