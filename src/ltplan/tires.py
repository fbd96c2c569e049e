"""Tyre models: Magic Formula 5.2, the simplified piecewise tyre of eq. 7 and its smooth variant.

Sign convention throughout ltplan: a positive slip angle ``alpha`` (or slip ratio ``kappa``)
gives a positive force; coefficients are stored as positive magnitudes (``.tir`` files that use
the ISO W-axis sign convention are converted on reading, see :mod:`ltplan.tir`).

Every function here is written once with CasADi operations, so it accepts CasADi SX/MX symbols
(for the models and the NLP) as well as plain floats; :func:`evaluate` maps a symbolic function
over NumPy arrays for plotting and tests.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import casadi as ca
import numpy as np

from .errors import InputError

TYRE_PRESETS = ("passenger_car",)

#: Smoothing width of the smooth tyre, in units of the normalised slip ``|alpha| / alpha0``.
SMOOTH_EPS = 0.02
#: Largest deviation of :meth:`SimplifiedTyre.smooth_fy` from eq. 7, as a fraction of F_peak,
#: over all slip angles; computed by ``tests/test_tires.py::test_smooth_tyre_deviation_bound``.
SMOOTH_MAX_DEVIATION = 0.0084


def _relu_smooth(z, eps):
    """C-infinity approximation of max(z, 0): (z + sqrt(z^2 + eps^2)) / 2; error <= eps/2."""
    return 0.5 * (z + ca.sqrt(z * z + eps * eps))


# ------------------------------------------------------------------------------------------
# Magic Formula 5.2
# ------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class MagicFormulaTyre:
    """Magic Formula 5.2 tyre, pure slip (lateral, longitudinal) with combined-slip reduction.

    Camber and shift terms are zero. Coefficients follow the MF 5.2 names (``pcy1`` = PCY1, ...).
    The friction scaling ``lambda_mu`` is the road friction ``mu`` passed to each method.
    If the combined-slip coefficients are absent (``rbx1 is None``), combined slip falls back to
    a friction-ellipse reduction.
    """

    name: str
    fz0: float  # FNOMIN, nominal load [N]
    unloaded_radius_m: float
    pcy1: float
    pdy1: float
    pdy2: float
    pey1: float
    pey2: float
    pky1: float
    pky2: float
    pcx1: float
    pdx1: float
    pdx2: float
    pex1: float
    pex2: float
    pkx1: float
    pkx2: float
    pkx3: float
    rbx1: float | None = None
    rbx2: float | None = None
    rcx1: float | None = None
    rby1: float | None = None
    rby2: float | None = None
    rby3: float | None = None
    rcy1: float | None = None
    lky: float = 1.0
    lkx: float = 1.0
    lfzo: float = 1.0

    # -- pure slip --------------------------------------------------------------------------
    def dfz(self, fz):
        """Normalised load increment dfz = (Fz - Fz0') / Fz0' (MF 5.2)."""
        fz0 = self.fz0 * self.lfzo
        return (fz - fz0) / fz0

    def peak_lateral_mu(self, fz, mu=1.0):
        """Lateral friction mu_y = (p_Dy1 + p_Dy2 dfz) lambda_mu: the paper's peak law (eq. 7)."""
        return (self.pdy1 + self.pdy2 * self.dfz(fz)) * mu

    def cornering_stiffness(self, fz, mu=1.0):
        """K_y(Fz) = p_Ky1 Fz0 sin(2 atan(Fz / (p_Ky2 Fz0))) lambda_Ky [N/rad]."""
        fz0 = self.fz0 * self.lfzo
        return self.pky1 * fz0 * ca.sin(2 * ca.atan(fz / (self.pky2 * fz0))) * self.lky

    def longitudinal_stiffness(self, fz):
        """K_x(Fz) = Fz (p_Kx1 + p_Kx2 dfz) exp(p_Kx3 dfz) lambda_Kx [N per unit slip]."""
        d = self.dfz(fz)
        return fz * (self.pkx1 + self.pkx2 * d) * ca.exp(self.pkx3 * d) * self.lkx

    def fy_pure(self, alpha, fz, mu=1.0):
        """Pure-slip lateral force [N] for slip angle alpha [rad] and load fz [N] (fz > 0)."""
        c = self.pcy1
        d = self.peak_lateral_mu(fz, mu) * fz
        e = self.pey1 + self.pey2 * self.dfz(fz)
        b = self.cornering_stiffness(fz) / (c * d + 1e-9)
        x = ca.tan(alpha)
        bx = b * x
        return d * ca.sin(c * ca.atan(bx - e * (bx - ca.atan(bx))))

    def fx_pure(self, kappa, fz, mu=1.0):
        """Pure-slip longitudinal force [N] for slip ratio kappa [-] and load fz [N] (fz > 0)."""
        c = self.pcx1
        d = (self.pdx1 + self.pdx2 * self.dfz(fz)) * mu * fz
        e = self.pex1 + self.pex2 * self.dfz(fz)
        b = self.longitudinal_stiffness(fz) / (c * d + 1e-9)
        bk = b * kappa
        return d * ca.sin(c * ca.atan(bk - e * (bk - ca.atan(bk))))

    # -- combined slip ----------------------------------------------------------------------
    def combined(self, alpha, kappa, fz, mu=1.0):
        """Combined-slip forces (Fx, Fy) [N]; MF 5.2 weighting functions G_xa, G_yk.

        Wheel lift: loads below zero give zero force (the caller flags the lift).
        """
        fz_pos = ca.fmax(fz, 0.0)
        fx0 = self.fx_pure(kappa, fz_pos, mu)
        fy0 = self.fy_pure(alpha, fz_pos, mu)
        if self.rbx1 is None:
            # friction-ellipse fallback: scale both so that (Fx/Dx)^2 + (Fy/Dy)^2 <= 1
            dx = self.pdx1 * mu * fz_pos + 1e-6
            dy = self.peak_lateral_mu(fz_pos, mu) * fz_pos + 1e-6
            ratio = ca.sqrt((fx0 / dx) ** 2 + (fy0 / dy) ** 2)
            scale = ca.if_else(ratio > 1, 1 / ratio, 1)
            return fx0 * scale, fy0 * scale
        b_xa = self.rbx1 * ca.cos(ca.atan(self.rbx2 * kappa))
        g_xa = ca.cos(self.rcx1 * ca.atan(b_xa * alpha))
        b_yk = self.rby1 * ca.cos(ca.atan(self.rby2 * (alpha - self.rby3)))
        g_yk = ca.cos(self.rcy1 * ca.atan(b_yk * kappa))
        return fx0 * g_xa, fy0 * g_yk

    # -- construction -----------------------------------------------------------------------
    @classmethod
    def from_tir(cls, path: str | Path) -> "MagicFormulaTyre":
        """Read a ``.tir`` property file (see :mod:`ltplan.tir` for conventions)."""
        from .tir import read_tir

        data = read_tir(path)
        c = {k.upper(): v for k, v in data.coefficients.items()}

        def opt(key):
            return c.get(key)

        return cls(
            name=Path(path).stem,
            fz0=c["FNOMIN"], unloaded_radius_m=c.get("UNLOADED_RADIUS", 0.0),
            pcy1=c["PCY1"], pdy1=c["PDY1"], pdy2=c.get("PDY2", 0.0), pey1=c.get("PEY1", 0.0),
            pey2=c.get("PEY2", 0.0), pky1=c["PKY1"], pky2=c["PKY2"],
            pcx1=c["PCX1"], pdx1=c["PDX1"], pdx2=c.get("PDX2", 0.0), pex1=c.get("PEX1", 0.0),
            pex2=c.get("PEX2", 0.0), pkx1=c["PKX1"], pkx2=c.get("PKX2", 0.0), pkx3=c.get("PKX3", 0.0),
            rbx1=opt("RBX1"), rbx2=opt("RBX2"), rcx1=opt("RCX1"), rby1=opt("RBY1"), rby2=opt("RBY2"),
            rby3=opt("RBY3"), rcy1=opt("RCY1"),
            lky=c.get("LKY", 1.0), lkx=c.get("LKX", 1.0), lfzo=c.get("LFZO", 1.0),
        )

    def fit_simplified(self, fz_range_N: tuple[float, float], n_points: int = 60) -> "SimplifiedTyre":
        """Least-squares fit of C(Fz) = c1 Fz + c2 Fz^2 to K_y(Fz) over ``fz_range_N`` (eq. 7, F5).

        The peak law of the simplified tyre is this tyre's (p_Dy1, p_Dy2, Fz0).
        """
        lo, hi = fz_range_N
        if not (0 < lo < hi):
            raise InputError("", "fz_range_N", "must satisfy 0 < low < high", fz_range_N)
        fz = np.linspace(lo, hi, n_points)
        k = np.array([float(self.cornering_stiffness(f)) for f in fz])
        basis = np.column_stack([fz, fz**2])
        (c1, c2), *_ = np.linalg.lstsq(basis, k, rcond=None)
        fit = basis @ np.array([c1, c2])
        rel = np.abs(fit - k) / k
        return SimplifiedTyre(
            c1=float(c1), c2=float(c2), pdy1=self.pdy1, pdy2=self.pdy2, fz0=self.fz0 * self.lfzo,
            fit_range_N=(float(lo), float(hi)), fit_max_rel_error=float(rel.max()),
            fit_rms_rel_error=float(np.sqrt(np.mean(rel**2))),
        )


# ------------------------------------------------------------------------------------------
# Simplified tyre, eq. 7
# ------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class SimplifiedTyre:
    """The simplified piecewise tyre of eq. 7 (Adireddy et al. 2010).

    ``C(Fz) = c1 Fz + c2 Fz^2`` [N/rad]; ``F_peak = (p_Dy1 + p_Dy2 (Fz/Fz0 - 1)) mu Fz`` [N];
    ``alpha0 = F_peak / C`` [rad]. ``c1`` [1/rad], ``c2`` [1/(N rad)] come from
    :meth:`MagicFormulaTyre.fit_simplified`, which also records the fit's error.
    """

    c1: float
    c2: float
    pdy1: float
    pdy2: float
    fz0: float
    fit_range_N: tuple[float, float] = (0.0, 0.0)
    fit_max_rel_error: float = 0.0
    fit_rms_rel_error: float = 0.0

    def stiffness(self, fz):
        """C(Fz) [N/rad]."""
        return self.c1 * fz + self.c2 * fz * fz

    def peak(self, fz, mu=1.0):
        """F_peak(Fz) [N]."""
        return (self.pdy1 + self.pdy2 * (fz / self.fz0 - 1)) * mu * fz

    def alpha0(self, fz, mu=1.0):
        """alpha0 = F_peak / C [rad], written so that it stays finite as Fz -> 0."""
        return (self.pdy1 + self.pdy2 * (fz / self.fz0 - 1)) * mu / (self.c1 + self.c2 * fz)

    def exact_fy(self, alpha, fz, mu=1.0):
        """Eq. 7 exactly (piecewise; slopes C, C/6, 0). Loads <= 0 (wheel lift) give zero force.

        Returns the lateral force [N].
        """
        fz = ca.fmax(fz, 0.0)
        a0 = self.alpha0(fz, mu)
        c = self.stiffness(fz)
        a = ca.fabs(alpha)
        linear = c * alpha
        transition = c / 6 * (a + 4.25 * a0) * ca.sign(alpha)
        saturated = self.peak(fz, mu) * ca.sign(alpha)
        return ca.if_else(a <= 0.85 * a0, linear, ca.if_else(a < 1.75 * a0, transition, saturated))

    def smooth_fy(self, alpha, fz, mu=1.0, eps: float = SMOOTH_EPS):
        """C-infinity approximation of eq. 7 for use inside optimisers [N].

        With ``x = alpha / alpha0`` eq. 7 is ``F_peak g(x)`` with g piecewise linear (slopes 1,
        1/6, 0, corners at 0.85 and 1.75). Each corner is rounded by ``(z + sqrt(z^2+eps^2))/2``
        applied symmetrically, so g stays odd. Largest deviation from eq. 7 over all slip
        angles: 0.84 % of F_peak for eps = 0.02 (see ``SMOOTH_MAX_DEVIATION``).
        Loads are clipped at zero smoothly (width 50 N).
        """
        fz = _relu_smooth(fz, 50.0)
        a0 = self.alpha0(fz, mu)
        x = alpha / a0
        g = (
            x
            - 5.0 / 6.0 * (_relu_smooth(x - 0.85, eps) - _relu_smooth(-x - 0.85, eps))
            - 1.0 / 6.0 * (_relu_smooth(x - 1.75, eps) - _relu_smooth(-x - 1.75, eps))
        )
        return self.peak(fz, mu) * g


# ------------------------------------------------------------------------------------------
# helpers
# ------------------------------------------------------------------------------------------

def load_tyre(spec: str | Path, relative_to: Path | None = None) -> MagicFormulaTyre:
    """A tyre from a preset name (``passenger_car``) or a ``.tir`` path."""
    text = str(spec)
    if text in TYRE_PRESETS:
        return MagicFormulaTyre.from_tir(preset_tyre_path(text))
    try:
        path = Path(text)
        if not path.is_absolute() and relative_to is not None:
            candidate = Path(relative_to) / path
            if candidate.exists() or not path.exists():
                path = candidate
        if path.name in {f"{p}.tir" for p in TYRE_PRESETS} and not path.exists():
            path = preset_tyre_path(path.stem)
        found = path.is_file()
    except (OSError, ValueError) as exc:  # e.g. a name too long for the file system
        raise InputError("", "tyre", f"not a usable file name ({exc.__class__.__name__})", text[:80]) from None
    if not found:
        raise InputError("", "tyre", f"no such tyre file or preset (presets: {', '.join(TYRE_PRESETS)})", text)
    return MagicFormulaTyre.from_tir(path)


def preset_tyre_path(name: str) -> Path:
    return Path(str(resources.files("ltplan") / "data" / "tyres" / f"{name}.tir"))


@functools.lru_cache(maxsize=64)
def _scalar_function(fn, n_args: int) -> ca.Function:
    args = [ca.SX.sym(f"a{i}") for i in range(n_args)]
    out = fn(*args)
    outs = list(out) if isinstance(out, tuple) else [out]
    return ca.Function("f", args, outs)


def evaluate(fn, *args):
    """Evaluate a scalar CasADi-expression function element-wise over NumPy arrays.

    ``fn`` must be hashable (a bound method of a frozen dataclass, or a plain function).
    Returns an array (or a tuple of arrays for multi-output functions) of the broadcast shape.
    """
    arrays = np.broadcast_arrays(*[np.asarray(a, dtype=float) for a in args])
    shape = arrays[0].shape
    f = _scalar_function(fn, len(args))
    mapped = f.map(max(arrays[0].size, 1))
    res = mapped(*[a.reshape(1, -1) for a in arrays])
    res = res if isinstance(res, (list, tuple)) else [res]
    outs = tuple(np.asarray(r).reshape(shape) for r in res)
    return outs if len(outs) > 1 else outs[0]
