"""Tests for ltplan.tires: the simplified tyre of eq. 7, its smooth variant and Magic Formula 5.2."""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest

from ltplan.models.double_track import load_transfer, planner_tyre
from ltplan.tir import read_tir, write_tir
from ltplan.tires import SMOOTH_MAX_DEVIATION, MagicFormulaTyre, evaluate, load_tyre, preset_tyre_path
from ltplan.vehicle import G

LOADS_N = (1000.0, 2000.0, 3000.0, 4500.0, 5268.0, 7000.0, 9000.0)


@pytest.fixture(scope="module")
def simple(suv):
    """The SUV's eq. 7 planner tyre (c1, c2 fitted to its Magic Formula K_y)."""
    return planner_tyre(suv)


@pytest.fixture(scope="module")
def mf(suv) -> MagicFormulaTyre:
    return suv.tyre


# -- eq. 7, exact --------------------------------------------------------------------------------

@pytest.mark.parametrize("fz", [2000.0, 5268.0, 8000.0])
@pytest.mark.parametrize("mu", [1.0, 0.5])
def test_eq7_values_at_characteristic_slips(simple, fz, mu):
    """Eq. 7: C alpha up to 0.85 alpha0, then (C/6)(|alpha| + 4.25 alpha0), then F_peak; odd in alpha."""
    c = float(simple.stiffness(fz))
    f_peak = float(simple.peak(fz, mu))
    a0 = float(simple.alpha0(fz, mu))
    assert a0 == pytest.approx(f_peak / c, rel=1e-12)
    expected = {
        0.5: c * 0.5 * a0,                    # linear
        0.85: 0.85 * f_peak,                  # first corner, continuous: C 0.85 alpha0 = (C/6) 5.1 alpha0
        1.2: c / 6 * (1.2 + 4.25) * a0,       # transition = F_peak 5.45/6
        1.75: f_peak,                         # second corner, continuous: (C/6) 6 alpha0 = F_peak
        3.0: f_peak,                          # saturated
    }
    assert expected[1.2] == pytest.approx(f_peak * 5.45 / 6, rel=1e-12)
    for ratio, value in expected.items():
        assert float(simple.exact_fy(ratio * a0, fz, mu)) == pytest.approx(value, rel=1e-12), ratio
        assert float(simple.exact_fy(-ratio * a0, fz, mu)) == pytest.approx(-value, rel=1e-12), -ratio


def test_eq7_wheel_lift_gives_no_force(simple):
    """A load <= 0 (wheel lift) gives zero lateral force at any slip angle."""
    alpha = np.linspace(-0.5, 0.5, 11)
    for fz in (0.0, -500.0):
        assert np.all(evaluate(simple.exact_fy, alpha, fz) == 0.0)


def test_eq7_peak_law_is_magic_formula_peak(simple, mf):
    """F_peak(Fz) of eq. 7 is the MF peak D_y = (p_Dy1 + p_Dy2 dfz) mu Fz with p_Dy1 0.9, p_Dy2 -0.182."""
    for fz in LOADS_N:
        for mu in (1.0, 0.7):
            d_y = (0.9 - 0.182 * (fz / 4500.0 - 1)) * mu * fz
            assert float(simple.peak(fz, mu)) == pytest.approx(d_y, rel=1e-12)
            assert float(mf.peak_lateral_mu(fz, mu)) * fz == pytest.approx(d_y, rel=1e-12)


# -- smooth variant ------------------------------------------------------------------------------

def test_smooth_tyre_deviation_bound(simple):
    """max |smooth - exact| / F_peak over alpha in [-5, 5] alpha0 and loads 1..9 kN is the stated bound.

    The bound SMOOTH_MAX_DEVIATION must hold, and be tight (more than half of it is reached).
    """
    ratio = np.linspace(-5.0, 5.0, 40001)  # includes the corners +-0.85 and +-1.75 exactly
    worst = 0.0
    for fz in np.linspace(1000.0, 9000.0, 9):
        a0 = float(simple.alpha0(fz))
        alpha = ratio * a0
        dev = np.abs(evaluate(simple.smooth_fy, alpha, fz) - evaluate(simple.exact_fy, alpha, fz))
        worst = max(worst, float(dev.max()) / float(simple.peak(fz)))
    assert worst <= SMOOTH_MAX_DEVIATION
    assert worst > 0.5 * SMOOTH_MAX_DEVIATION


def _dfy_dalpha(fn, fz):
    alpha = ca.SX.sym("alpha")
    return ca.Function("dfy", [alpha], [ca.jacobian(fn(alpha, fz), alpha)])


@pytest.mark.parametrize("fz", [1500.0, 5268.0, 8500.0])
def test_smooth_tyre_is_c1(simple, fz):
    """The smooth tyre's slope is finite everywhere (incl. alpha = 0 and the corners) and continuous.

    Across each corner of eq. 7 (|alpha| = 0.85, 1.75 alpha0) the exact slope jumps (C -> C/6 -> 0);
    the smooth slope changes by a negligible amount over the same tiny interval.
    """
    a0, c = float(simple.alpha0(fz)), float(simple.stiffness(fz))
    smooth, exact = _dfy_dalpha(simple.smooth_fy, fz), _dfy_dalpha(simple.exact_fy, fz)
    grid = np.concatenate([np.linspace(-5, 5, 2001), [0.0, 0.85, -0.85, 1.75, -1.75]]) * a0
    slopes = np.array([float(smooth(a)) for a in grid])
    assert np.all(np.isfinite(slopes))
    assert float(smooth(0.0)) == pytest.approx(c, rel=1e-3)  # linear range: slope C
    assert np.all(slopes >= -1e-9 * c)  # monotone force
    h = 1e-7 * a0
    for corner in (0.85, -0.85, 1.75, -1.75):
        a = corner * a0
        assert abs(float(smooth(a + h)) - float(smooth(a - h))) < 1e-4 * c
        assert abs(float(exact(a + h)) - float(exact(a - h))) > 0.1 * c  # the exact law has a kink here


def test_smooth_tyre_jacobian_wrt_load_finite_at_lift(simple):
    """The smooth tyre stays differentiable in Fz down to and beyond wheel lift (Fz <= 0)."""
    alpha, fz = ca.SX.sym("alpha"), ca.SX.sym("fz")
    jac = ca.Function("j", [alpha, fz], [ca.jacobian(simple.smooth_fy(alpha, fz), ca.vertcat(alpha, fz))])
    for f in (-200.0, 0.0, 10.0, 5000.0):
        for a in (0.0, 0.05, -0.3):
            assert np.all(np.isfinite(np.asarray(jac(a, f))))


# -- fit of c1, c2 to K_y ------------------------------------------------------------------------

def _k_y_hand(fz):
    """MF cornering stiffness of the shipped tyre: p_Ky1 Fz0 sin(2 atan(Fz / (p_Ky2 Fz0)))."""
    return 15.0 * 4500.0 * np.sin(2 * np.arctan(np.asarray(fz) / (2.0 * 4500.0)))


def test_magic_formula_cornering_stiffness_at_suv_static_loads(suv, mf):
    """K_y at the SUV's static wheel loads: about 58.8 kN/rad front, 48.8 kN/rad rear (spec)."""
    fz_f, fz_r = suv.static_wheel_loads_N()
    assert float(mf.cornering_stiffness(fz_f)) == pytest.approx(_k_y_hand(fz_f), rel=1e-12)
    assert float(mf.cornering_stiffness(fz_f)) == pytest.approx(58.8e3, abs=100)
    assert float(mf.cornering_stiffness(fz_r)) == pytest.approx(48.8e3, abs=100)


def test_fit_reproduces_cornering_stiffness(suv, simple):
    """C(Fz) = c1 Fz + c2 Fz^2 is within 5 % of K_y over the fitted range, and the stated error is right.

    The fitted range must cover the loads of a 0.7 g steady turn of the SUV.
    """
    lo, hi = simple.fit_range_N
    fz = np.linspace(lo, hi, 5001)
    rel = np.abs(simple.c1 * fz + simple.c2 * fz**2 - _k_y_hand(fz)) / _k_y_hand(fz)
    assert rel.max() <= 0.05
    assert simple.fit_max_rel_error == pytest.approx(rel.max(), abs=2e-3)
    assert simple.c2 < 0  # stiffness grows less than linearly with load
    *_, fz_07g = load_transfer(suv, 0.0, 0.7 * G)
    assert lo <= min(fz_07g) and max(fz_07g) <= hi


# -- Magic Formula 5.2 -------------------------------------------------------------------------

@pytest.mark.parametrize("fz", LOADS_N)
def test_mf_lateral_peak_equals_d_y(mf, fz):
    """max over alpha of the MF pure lateral force is D_y = (p_Dy1 + p_Dy2 dfz) mu Fz (within 0.5 %)."""
    alpha = np.linspace(0.0, 0.8, 16001)
    for mu in (1.0, 0.6):
        d_y = (0.9 - 0.182 * (fz / 4500.0 - 1)) * mu * fz
        peak = float(np.max(evaluate(mf.fy_pure, alpha, fz, mu)))
        assert peak == pytest.approx(d_y, rel=5e-3)
        assert peak <= d_y * (1 + 1e-12)


@pytest.mark.parametrize("fz", LOADS_N)
def test_mf_pure_slip_small_slip_and_symmetry(mf, fz):
    """Small slip: Fy = K_y alpha at 0.2 deg, Fx = K_x kappa at kappa = 0.1 % (1 %); both odd."""
    alpha = math.radians(0.2)
    assert float(mf.fy_pure(alpha, fz)) == pytest.approx(_k_y_hand(fz) * alpha, rel=1e-2)
    k_x = fz * 22.303  # p_Kx1 Fz (p_Kx2 = p_Kx3 = 0)
    assert float(mf.longitudinal_stiffness(fz)) == pytest.approx(k_x, rel=1e-12)
    assert float(mf.fx_pure(1e-3, fz)) == pytest.approx(k_x * 1e-3, rel=1e-2)
    slips = np.linspace(0.0, 0.6, 61)
    assert np.allclose(evaluate(mf.fy_pure, -slips, fz), -evaluate(mf.fy_pure, slips, fz), rtol=1e-12, atol=0)
    assert np.allclose(evaluate(mf.fx_pure, -slips, fz), -evaluate(mf.fx_pure, slips, fz), rtol=1e-12, atol=0)


def test_mf_combined_slip_reduces_both_forces(mf):
    """Combined slip: G_xa, G_yk <= 1, equal to 1 at zero cross-slip (pure slip recovered)."""
    fz = 5000.0
    for alpha in (0.02, 0.05, 0.1):
        fx0, fy0 = (float(f) for f in mf.combined(alpha, 0.0, fz))
        assert fy0 == pytest.approx(float(mf.fy_pure(alpha, fz)), rel=1e-12)
        assert fx0 == 0.0
        _, fy = (float(f) for f in mf.combined(alpha, 0.1, fz))
        assert 0 < fy < fy0
    for kappa in (0.02, 0.1):
        fx0, _ = (float(f) for f in mf.combined(0.0, kappa, fz))
        assert fx0 == pytest.approx(float(mf.fx_pure(kappa, fz)), rel=1e-12)
        fx, _ = (float(f) for f in mf.combined(0.05, kappa, fz))
        assert 0 < fx < fx0


def test_mf_friction_ellipse_fallback(mf):
    """Without combined-slip coefficients, the forces are scaled onto the friction ellipse."""
    ellipse = dataclasses.replace(mf, rbx1=None)
    fz = 5000.0
    fx, fy = (float(f) for f in ellipse.combined(0.1, 0.2, fz))
    d_x, d_y = 1.1739 * fz, float(mf.peak_lateral_mu(fz)) * fz
    assert (fx / d_x) ** 2 + (fy / d_y) ** 2 == pytest.approx(1.0, rel=1e-5)
    fx_s, fy_s = (float(f) for f in ellipse.combined(0.002, 0.001, fz))  # inside: unchanged
    assert (fx_s, fy_s) == pytest.approx((float(mf.fx_pure(0.001, fz)), float(mf.fy_pure(0.002, fz))), rel=1e-12)


def test_mf_wheel_lift_gives_no_force(mf):
    """combined() with a negative load gives zero forces."""
    fx, fy = (float(f) for f in mf.combined(0.1, 0.1, -300.0))
    assert fx == 0.0 and fy == 0.0


# -- .tir round trip -----------------------------------------------------------------------------

def test_tir_round_trip_gives_identical_forces(tmp_path):
    """The shipped tyre written with write_tir and read back gives the same forces everywhere."""
    preset = load_tyre("passenger_car")
    path = tmp_path / "roundtrip.tir"
    write_tir(path, read_tir(preset_tyre_path("passenger_car")).coefficients)
    back = MagicFormulaTyre.from_tir(path)
    assert dataclasses.replace(back, name=preset.name) == preset
    alpha, kappa, fz = np.meshgrid(np.linspace(-0.4, 0.4, 9), np.linspace(-0.3, 0.3, 7),
                                   np.array([800.0, 3000.0, 5268.0, 9000.0]), indexing="ij")
    assert np.array_equal(evaluate(back.fy_pure, alpha, fz), evaluate(preset.fy_pure, alpha, fz))
    assert np.array_equal(evaluate(back.fx_pure, kappa, fz), evaluate(preset.fx_pure, kappa, fz))
    for a, b in zip(evaluate(back.combined, alpha, kappa, fz), evaluate(preset.combined, alpha, kappa, fz)):
        assert np.array_equal(a, b)
    assert np.any(evaluate(preset.fy_pure, alpha, fz) != 0)


def test_evaluate_maps_over_arrays(simple):
    """evaluate() broadcasts and returns the element-wise values of the scalar function."""
    alpha = np.array([[0.01, -0.02], [0.03, 0.0]])
    out = evaluate(simple.exact_fy, alpha, 4000.0)
    assert out.shape == (2, 2)
    assert out[0, 1] == pytest.approx(float(simple.exact_fy(-0.02, 4000.0)), rel=1e-14)
