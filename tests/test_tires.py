"""Tests for ltplan.tires: the simplified tyre of eq. 7, its smooth variant and Magic Formula 5.2.

The Magic Formula is checked against an independent MF 5.2 evaluation written here from the
published equations (Pacejka, Tire and Vehicle Dynamics, 2nd ed. 2006, sec. 4.3.2; the PAC2002
form of the vertical shifts), with its own ``.tir`` number reader, on real third-party files in
tests/data/tyres (see the README there).
"""

from __future__ import annotations

import dataclasses
import math
import re
import warnings
from pathlib import Path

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
    """K_y at the SUV's static wheel loads: about 58.9 kN/rad front, 48.9 kN/rad rear (docs/model.md §6.4)."""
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
    ellipse = dataclasses.replace(mf, rbx1=None, rby1=None)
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


# -- the SUV's tyre is unchanged ------------------------------------------------------------------

#: passenger_car.tir forces computed with ltplan before shift terms, scaling factors and the
#: tan(alpha) combined slip were added (commit 799a842): (alpha or kappa, Fz, mu, force [N]).
PINNED_FY = [(0.01, 2000.0, 1.0, 284.90788126232917), (0.05, 4500.0, 1.0, 2470.2930439575057),
             (-0.12, 5268.0, 1.0, -4388.5906565597315), (0.3, 9000.0, 1.0, 6402.97243763201),
             (0.05, 4500.0, 0.6, 2074.5469701714846), (-0.12, 5268.0, 0.6, -2744.81525909239)]
PINNED_FX = [(0.005, 2000.0, 222.33277112026096), (0.05, 4500.0, 3897.853174822703),
             (-0.2, 5268.0, -6097.754502070277), (0.6, 9000.0, 8479.778881188939)]
#: combined slip then used alpha in G_xa, G_yk: (alpha, kappa, Fz, Fx, Fy) [N].
PINNED_COMBINED = [(0.05, 0.05, 4500.0, 3152.4908365004885, 2357.800826251651),
                   (-0.1, -0.1, 5268.0, -4015.5082237067563, -3489.8059426520913),
                   (0.2, 0.02, 3000.0, 82.42502423248507, 2866.0726798201213)]


def test_passenger_car_pure_slip_is_bit_for_bit_unchanged():
    """Zero shift terms and unit scaling factors reproduce the earlier pure-slip forces exactly."""
    tyre = load_tyre("passenger_car")
    for alpha, fz, mu, fy in PINNED_FY:
        assert float(tyre.fy_pure(alpha, fz, mu)) == fy
    for kappa, fz, fx in PINNED_FX:
        assert float(tyre.fx_pure(kappa, fz)) == fx


def test_passenger_car_combined_slip_changes_only_by_tan_alpha():
    """Combined slip now uses tan(alpha) in G_xa, G_yk as MF 5.2 does (it used alpha): the forces
    move by at most 0.25 % of the peak force at these points, and not at all at zero slip angle."""
    tyre = load_tyre("passenger_car")
    for alpha, kappa, fz, fx_old, fy_old in PINNED_COMBINED:
        fx, fy = (float(f) for f in tyre.combined(alpha, kappa, fz))
        d_x, d_y = 1.1739 * fz, (0.9 - 0.182 * (fz / 4500 - 1)) * fz
        assert abs(fx - fx_old) <= 2.5e-3 * d_x and abs(fy - fy_old) <= 2.5e-3 * d_y
        assert fx != fx_old  # the fix is real
    fx, fy = (float(f) for f in tyre.combined(0.0, 0.1, 5000.0))
    assert (fx, fy) == (float(tyre.fx_pure(0.1, 5000.0)), 0.0)


# -- independent MF 5.2 -------------------------------------------------------------------------

REAL = Path(__file__).parent / "data" / "tyres"
#: (file, slip-angle sign of the file relative to ltplan's: -1 for ISO files with PKY1 < 0)
REAL_FILES = ["mf_185_80R14.tir", "CityBus_Pac02Tire.tir", "Sedan_Pac02Tire.tir",
              "335_65R22_5_G275MSA_60psi.tir"]


def read_numbers(path: Path) -> dict[str, float]:
    """Every ``KEY = number`` of a .tir file (SI files only), independent of ltplan.tir."""
    numbers = {}
    for line in path.read_text().splitlines():
        match = re.match(r"\s*([A-Za-z_]\w*)\s*=\s*([-+0-9.eE]+)\s*(?:[$!].*)?$", line)
        if match:
            numbers[match.group(1).upper()] = float(match.group(2))
    return numbers


class ReferenceMF52:
    """MF 5.2 at zero camber in the file's own sign convention (LEFT tyre), scaling factors applied.

    Written from the published equations: alpha* = tan(alpha); E <= 1 enforced by clamping.
    """

    def __init__(self, p: dict[str, float], clamp: float = 1.0):
        self.p = p
        self.clamp = clamp  # upper bound on E (np.inf: no clamping)

    def _c(self, key):
        return self.p.get(key, 0.0)

    def _l(self, key):
        return self.p.get(key, 1.0)

    def _dfz(self, fz):
        fz0 = self.p["FNOMIN"] * self._l("LFZO")
        return fz0, (fz - fz0) / fz0

    def fy0(self, alpha, fz, mu=1.0):
        c, lam = self._c, self._l
        fz0, dfz = self._dfz(fz)
        alpha_y = np.tan(alpha) + (c("PHY1") + c("PHY2") * dfz) * lam("LHY")
        s_vy = fz * (c("PVY1") + c("PVY2") * dfz) * lam("LVY") * lam("LMUY") * mu
        c_y = c("PCY1") * lam("LCY")
        mu_y = (c("PDY1") + c("PDY2") * dfz) * lam("LMUY") * mu
        d_y = mu_y * fz
        e_y = np.minimum((c("PEY1") + c("PEY2") * dfz) * (1 - c("PEY3") * np.sign(alpha_y)) * lam("LEY"),
                         self.clamp)
        k_y = c("PKY1") * fz0 * np.sin(2 * np.arctan(fz / (c("PKY2") * fz0))) * lam("LKY")
        b_y = k_y / (c_y * d_y)
        return d_y * np.sin(c_y * np.arctan(b_y * alpha_y - e_y * (b_y * alpha_y - np.arctan(b_y * alpha_y)))) + s_vy

    def fx0(self, kappa, fz, mu=1.0):
        c, lam = self._c, self._l
        fz0, dfz = self._dfz(fz)
        kappa_x = kappa + (c("PHX1") + c("PHX2") * dfz) * lam("LHX")
        s_vx = fz * (c("PVX1") + c("PVX2") * dfz) * lam("LVX") * lam("LMUX") * mu
        c_x = c("PCX1") * lam("LCX")
        d_x = (c("PDX1") + c("PDX2") * dfz) * lam("LMUX") * mu * fz
        e_x = np.minimum((c("PEX1") + c("PEX2") * dfz + c("PEX3") * dfz**2)
                         * (1 - c("PEX4") * np.sign(kappa_x)) * lam("LEX"), self.clamp)
        k_x = fz * (c("PKX1") + c("PKX2") * dfz) * np.exp(c("PKX3") * dfz) * lam("LKX")
        b_x = k_x / (c_x * d_x)
        return d_x * np.sin(c_x * np.arctan(b_x * kappa_x - e_x * (b_x * kappa_x - np.arctan(b_x * kappa_x)))) + s_vx

    def combined(self, alpha, kappa, fz, mu=1.0):
        c, lam = self._c, self._l
        _, dfz = self._dfz(fz)
        a = np.tan(alpha)

        def weight(shape, slope, curv, z):
            return np.cos(shape * np.arctan(slope * z - curv * (slope * z - np.arctan(slope * z))))

        b_xa = c("RBX1") * np.cos(np.arctan(c("RBX2") * kappa)) * lam("LXAL")
        e_xa = np.minimum(c("REX1") + c("REX2") * dfz, 1)
        g_xa = weight(c("RCX1"), b_xa, e_xa, a + c("RHX1")) / weight(c("RCX1"), b_xa, e_xa, c("RHX1"))
        s_hyk = c("RHY1") + c("RHY2") * dfz
        b_yk = c("RBY1") * np.cos(np.arctan(c("RBY2") * (a - c("RBY3")))) * lam("LYKA")
        e_yk = np.minimum(c("REY1") + c("REY2") * dfz, 1)
        g_yk = weight(c("RCY1"), b_yk, e_yk, kappa + s_hyk) / weight(c("RCY1"), b_yk, e_yk, s_hyk)
        mu_y = (c("PDY1") + c("PDY2") * dfz) * lam("LMUY") * mu
        s_vyk = (mu_y * fz * (c("RVY1") + c("RVY2") * dfz) * np.cos(np.arctan(c("RVY4") * a))
                 * np.sin(c("RVY5") * np.arctan(c("RVY6") * kappa)) * lam("LVYKA"))
        return g_xa * self.fx0(kappa, fz, mu), g_yk * self.fy0(alpha, fz, mu) + s_vyk


def _load_quietly(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # E > 1 near FZMAX is warned about in test_tir.py
        return MagicFormulaTyre.from_tir(path)


def _grid(p):
    fz0 = p["FNOMIN"] * p.get("LFZO", 1.0)
    lo, hi = p.get("FZMIN", 0.2 * fz0), p.get("FZMAX", 2.0 * fz0)
    fz = np.linspace(max(lo, 0.2 * fz0), min(hi, 2.0 * fz0), 7)
    return np.linspace(-0.35, 0.35, 141), np.linspace(-0.5, 0.5, 201), fz


def _slip_sign(p):
    """ltplan's alpha against the file's: -1 for an ISO file (K_y ~ PKY1 PKY2 < 0)."""
    return -1.0 if p["PKY1"] * p["PKY2"] < 0 else 1.0


@pytest.mark.parametrize("name", REAL_FILES)
def test_pure_slip_matches_independent_mf52_on_real_files(name):
    """Pure-slip Fy and Fx on real PAC2002 / MF-Tyre 5.0 files within 0.5 % of the peak force of
    the independent MF 5.2 evaluation (in the file's convention: F_y,ltplan(a) = F_y,file(s a))."""
    p = read_numbers(REAL / name)
    ref, tyre, s = ReferenceMF52(p), _load_quietly(REAL / name), _slip_sign(p)
    alphas, kappas, loads = _grid(p)
    for fz in loads:
        for mu in (1.0, 0.6):
            fy_ref = ref.fy0(s * alphas, fz, mu)
            fy = evaluate(tyre.fy_pure, alphas, fz, mu)
            assert np.max(np.abs(fy - fy_ref)) <= 5e-3 * np.max(np.abs(fy_ref)), (fz, mu)
            fx_ref = ref.fx0(kappas, fz, mu)
            fx = evaluate(tyre.fx_pure, kappas, fz, mu)
            assert np.max(np.abs(fx - fx_ref)) <= 5e-3 * np.max(np.abs(fx_ref)), (fz, mu)


@pytest.mark.parametrize("name, dropped", [("mf_185_80R14.tir", 0.02), ("CityBus_Pac02Tire.tir", 0.015)])
def test_dropping_the_shift_terms_would_fail_the_bound(name, dropped):
    """The 0.5 % bound can fail: without PHY1/2, PVY1/2, PEY3 (as ltplan read these files before)
    the lateral force of the PAC2002 van and truck tyres is off by more than ``dropped`` of peak."""
    p = read_numbers(REAL / name)
    ref = ReferenceMF52(p)
    bare = ReferenceMF52({**p, "PHY1": 0.0, "PHY2": 0.0, "PVY1": 0.0, "PVY2": 0.0, "PEY3": 0.0})
    alphas, _, loads = _grid(p)
    worst = max(np.max(np.abs(bare.fy0(alphas, fz) - ref.fy0(alphas, fz))) / np.max(np.abs(ref.fy0(alphas, fz)))
                for fz in loads)
    assert worst > dropped


@pytest.mark.parametrize("name", ["mf_185_80R14.tir", "CityBus_Pac02Tire.tir"])
def test_combined_slip_matches_independent_mf52(name):
    """Combined slip with its shifts and the kappa-induced side force, same 0.5 %-of-peak bound."""
    p = read_numbers(REAL / name)
    ref, tyre, s = ReferenceMF52(p), _load_quietly(REAL / name), _slip_sign(p)
    alpha, kappa, fz = np.meshgrid(np.linspace(-0.3, 0.3, 25), np.linspace(-0.3, 0.3, 25),
                                   _grid(p)[2][1:6], indexing="ij")
    fx, fy = evaluate(tyre.combined, alpha, kappa, fz)
    fx_ref, fy_ref = ref.combined(s * alpha, kappa, fz)
    assert np.max(np.abs(fx - fx_ref) / np.max(np.abs(fx_ref), axis=(0, 1))) <= 5e-3
    assert np.max(np.abs(fy - fy_ref) / np.max(np.abs(fy_ref), axis=(0, 1))) <= 5e-3


def test_scaling_factors_are_applied(tmp_path):
    """Every modelled scaling factor changed at once: ltplan still equals the reference, and
    LMUY = 0.5 alone halves the peak lateral force (it was accepted but ignored before)."""
    text = (REAL / "mf_185_80R14.tir").read_text()
    factors = {"LFZO": 0.9, "LCX": 1.05, "LMUX": 0.9, "LEX": 0.8, "LKX": 1.1, "LHX": 1.3, "LVX": 0.6,
               "LCY": 0.95, "LMUY": 0.8, "LEY": 0.9, "LKY": 1.2, "LHY": 1.5, "LVY": 0.7,
               "LXAL": 1.2, "LYKA": 0.8, "LVYKA": 1.1}
    for key, value in factors.items():
        text, n = re.subn(rf"^{key}\s*=\s*1\b", f"{key} = {value}", text, flags=re.MULTILINE)
        assert n == 1, key
    path = tmp_path / "scaled.tir"
    path.write_text(text)
    p, tyre = read_numbers(path), _load_quietly(path)
    ref = ReferenceMF52(p)
    alpha, kappa, fz = np.meshgrid(np.linspace(-0.3, 0.3, 13), np.linspace(-0.3, 0.3, 13),
                                   np.array([1500.0, 3800.0, 6000.0]), indexing="ij")
    for got, want in zip(evaluate(tyre.combined, alpha, kappa, fz), ref.combined(-alpha, kappa, fz)):
        assert np.max(np.abs(got - want)) <= 5e-3 * np.max(np.abs(want))
    half = dataclasses.replace(_load_quietly(REAL / "mf_185_80R14.tir"), lmuy=0.5)
    full = _load_quietly(REAL / "mf_185_80R14.tir")
    alphas = np.linspace(-0.6, 0.6, 2401)
    ratio = np.max(np.abs(evaluate(half.fy_pure, alphas, 3800.0))) / np.max(np.abs(evaluate(full.fy_pure, alphas, 3800.0)))
    assert ratio == pytest.approx(0.5, abs=0.01)


def test_friction_polynomial_falls_with_load_after_iso_conversion():
    """Goodyear W-axis file (PDY1 < 0, PDY2 > 0): the peak friction falls with load, as in the file."""
    tyre = _load_quietly(REAL / "335_65R22_5_G275MSA_60psi.tir")
    p = read_numbers(REAL / "335_65R22_5_G275MSA_60psi.tir")
    for fz in (p["FZMIN"], p["FNOMIN"], p["FZMAX"]):
        dfz = fz / p["FNOMIN"] - 1
        assert float(tyre.peak_lateral_mu(fz)) == pytest.approx(abs(p["PDY1"] + p["PDY2"] * dfz), rel=1e-12)
    assert float(tyre.peak_lateral_mu(p["FZMAX"])) < float(tyre.peak_lateral_mu(p["FZMIN"]))


def test_curvature_is_clamped_at_one():
    """Chrono's sedan tyre has E_x = 1.028 at FZMAX: the force equals MF 5.2 with E_x = 1 there."""
    p = read_numbers(REAL / "Sedan_Pac02Tire.tir")
    tyre = _load_quietly(REAL / "Sedan_Pac02Tire.tir")
    kappas = np.linspace(-0.5, 0.5, 101)
    got = evaluate(tyre.fx_pure, kappas, p["FZMAX"])
    want = ReferenceMF52(p).fx0(kappas, p["FZMAX"])
    unclamped = ReferenceMF52(p, clamp=np.inf).fx0(kappas, p["FZMAX"])
    assert np.max(np.abs(got - want)) <= 1e-9 * np.max(np.abs(want))
    assert np.max(np.abs(unclamped - want)) > 1e-3 * np.max(np.abs(want))


# -- the presets that cite CommonRoad -------------------------------------------------------------

COMMONROAD_MU = 1.0489           # mu = p_dy1 in CommonRoad's vehicle parameters
COMMONROAD_STIFFNESS = 21.92     # mu C_S = -p_ky1: lateral force per unit load and slip angle [1/rad]


@pytest.mark.parametrize("name", ["sedan", "van"])
def test_commonroad_presets_have_the_source_tyre(name):
    """sedan and van: K_y within 0.5 % of 21.92 Fz at their static loads, peak mu Fz (mu = 1.0489),
    neutral steer like CommonRoad's single-track model (equal C_S per unit load front and rear)."""
    from ltplan.vehicle import load_vehicle

    vehicle = load_vehicle(name)
    tyre = vehicle.tyre
    assert tyre.name == "commonroad"
    alphas = np.linspace(0.0, 0.6, 6001)
    for fz in vehicle.static_wheel_loads_N():
        assert float(tyre.cornering_stiffness(fz)) == pytest.approx(COMMONROAD_STIFFNESS * fz, rel=5e-3)
        slope = float(tyre.fy_pure(1e-5, fz)) / 1e-5
        assert slope == pytest.approx(COMMONROAD_STIFFNESS * fz, rel=5e-3)
        peak = float(np.max(evaluate(tyre.fy_pure, alphas, fz)))
        assert peak == pytest.approx(COMMONROAD_MU * fz, rel=1e-4)
    k_us_deg_per_g = math.degrees(vehicle.understeer_gradient_rad_per_mps2()) * G
    assert abs(k_us_deg_per_g) < 0.01


def test_commonroad_fit_holds_over_the_stated_load_range():
    """The file header's claim: K_y / Fz within 0.5 % of 21.92 for 0 < Fz <= 6785 N."""
    tyre = load_tyre("commonroad")
    fz = np.linspace(1.0, 6785.0, 2000)
    ratio = evaluate(tyre.cornering_stiffness, fz) / fz / COMMONROAD_STIFFNESS
    assert np.max(np.abs(ratio - 1)) <= 5e-3
