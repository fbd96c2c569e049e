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
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path

import casadi as ca
import numpy as np

from .errors import InputError

TYRE_PRESETS = ("passenger_car", "commonroad")

#: Smoothing width of the smooth tyre, in units of the normalised slip ``|alpha| / alpha0``.
SMOOTH_EPS = 0.02
#: Largest deviation of :meth:`SimplifiedTyre.smooth_fy` from eq. 7, as a fraction of F_peak,
#: over all slip angles; computed by ``tests/test_tires.py::test_smooth_tyre_deviation_bound``.
SMOOTH_MAX_DEVIATION = 0.0084


def _weight(c, b, e, z):
    """MF combined-slip weighting cos(C atan(B z - E (B z - atan(B z))))."""
    bz = b * z
    return ca.cos(c * ca.atan(bz - e * (bz - ca.atan(bz))))


def _relu_smooth(z, eps):
    """C-infinity approximation of max(z, 0): (z + sqrt(z^2 + eps^2)) / 2; error <= eps/2."""
    return 0.5 * (z + ca.sqrt(z * z + eps * eps))


# ------------------------------------------------------------------------------------------
# Magic Formula 5.2
# ------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class MagicFormulaTyre:
    """Magic Formula 5.2 tyre forces at zero camber, ltplan sign convention, LEFT tyre.

    Equations of MF 5.2 (Pacejka, *Tire and Vehicle Dynamics*, 2nd ed. 2006, sec. 4.3.2;
    PAC2002), with ``Fz0' = FNOMIN LFZO``, ``dfz = (Fz - Fz0') / Fz0'``, the slip angle entering
    as ``alpha* = tan(alpha)`` everywhere (pure and combined slip) and the road friction ``mu``
    multiplying the friction scaling factors (``lambda_mu = LMU mu``)::

        pure lateral     S_Hy = (p_Hy1 + p_Hy2 dfz) L_Hy,  alpha_y = tan(alpha) + S_Hy
                         S_Vy = Fz (p_Vy1 + p_Vy2 dfz) L_Vy L_muy mu
                         mu_y = (p_Dy1 + p_Dy2 dfz) L_muy mu,  D_y = mu_y Fz,  C_y = p_Cy1 L_Cy
                         E_y  = min(1, (p_Ey1 + p_Ey2 dfz) (1 - p_Ey3 sgn(alpha_y)) L_Ey)
                         K_y  = p_Ky1 Fz0' sin(2 atan(Fz / (p_Ky2 Fz0'))) L_Ky,  B_y = K_y / (C_y D_y)
                         F_y0 = D_y sin(C_y atan(B_y alpha_y - E_y (B_y alpha_y - atan(B_y alpha_y)))) + S_Vy
        pure longitud.   S_Hx = (p_Hx1 + p_Hx2 dfz) L_Hx,  kappa_x = kappa + S_Hx
                         S_Vx = Fz (p_Vx1 + p_Vx2 dfz) L_Vx L_mux mu
                         mu_x = (p_Dx1 + p_Dx2 dfz) L_mux mu,  D_x = mu_x Fz,  C_x = p_Cx1 L_Cx
                         E_x  = min(1, (p_Ex1 + p_Ex2 dfz + p_Ex3 dfz^2) (1 - p_Ex4 sgn(kappa_x)) L_Ex)
                         K_x  = Fz (p_Kx1 + p_Kx2 dfz) exp(p_Kx3 dfz) L_Kx,  B_x = K_x / (C_x D_x)
                         F_x0 = D_x sin(C_x atan(B_x kappa_x - E_x (B_x kappa_x - atan(B_x kappa_x)))) + S_Vx
        combined         alpha_S = tan(alpha) + r_Hx1,  B_xa = r_Bx1 cos(atan(r_Bx2 kappa)) L_xal
                         E_xa = min(1, r_Ex1 + r_Ex2 dfz),  g(z) = cos(r_Cx1 atan(B_xa z - E_xa (B_xa z - atan(B_xa z))))
                         F_x = F_x0 g(alpha_S) / g(r_Hx1)
                         kappa_S = kappa + S_Hyk,  S_Hyk = r_Hy1 + r_Hy2 dfz
                         B_yk = r_By1 cos(atan(r_By2 (tan(alpha) - r_By3))) L_yka,  E_yk = min(1, r_Ey1 + r_Ey2 dfz)
                         h(z) = cos(r_Cy1 atan(B_yk z - E_yk (B_yk z - atan(B_yk z))))
                         S_Vyk = mu_y Fz (r_Vy1 + r_Vy2 dfz) cos(atan(r_Vy4 tan(alpha))) sin(r_Vy5 atan(r_Vy6 kappa)) L_Vyk
                         F_y = F_y0 h(kappa_S) / h(S_Hyk) + S_Vyk

    ``E`` is clamped at 1 (MF 5.2 requires ``E <= 1``; :func:`ltplan.tir.read_tir` warns when a
    file's ``E`` exceeds 1 within its load range).  A force whose combined-slip set is absent
    (``rbx1`` / ``rby1`` is None) is reduced onto the friction ellipse
    ``(F_x0 / D_x)^2 + (F_y0 / D_y)^2 <= 1`` instead.  Field names are the MF names in lower case
    (``pcy1`` = PCY1, ``lmuy`` = LMUY, ...).  ``notes`` and ``unmodelled_description`` carry what
    reading the ``.tir`` file converted and what ltplan ignores in it.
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
    # shift, asymmetry and higher-order pure-slip terms
    pey3: float = 0.0
    phy1: float = 0.0
    phy2: float = 0.0
    pvy1: float = 0.0
    pvy2: float = 0.0
    pex3: float = 0.0
    pex4: float = 0.0
    phx1: float = 0.0
    phx2: float = 0.0
    pvx1: float = 0.0
    pvx2: float = 0.0
    # combined-slip refinements (used only with their set)
    rex1: float = 0.0
    rex2: float = 0.0
    rhx1: float = 0.0
    rey1: float = 0.0
    rey2: float = 0.0
    rhy1: float = 0.0
    rhy2: float = 0.0
    rvy1: float = 0.0
    rvy2: float = 0.0
    rvy4: float = 0.0
    rvy5: float = 0.0
    rvy6: float = 0.0
    # scaling factors
    lcx: float = 1.0
    lmux: float = 1.0
    lex: float = 1.0
    lhx: float = 1.0
    lvx: float = 1.0
    lcy: float = 1.0
    lmuy: float = 1.0
    ley: float = 1.0
    lhy: float = 1.0
    lvy: float = 1.0
    lxal: float = 1.0
    lyka: float = 1.0
    lvyka: float = 1.0
    notes: tuple[str, ...] = field(default=(), compare=False, repr=False)
    unmodelled_description: str = field(default="", compare=False, repr=False)

    # -- pure slip --------------------------------------------------------------------------
    def dfz(self, fz):
        """Normalised load increment dfz = (Fz - Fz0') / Fz0' (MF 5.2)."""
        fz0 = self.fz0 * self.lfzo
        return (fz - fz0) / fz0

    def peak_lateral_mu(self, fz, mu=1.0):
        """Lateral friction mu_y = (p_Dy1 + p_Dy2 dfz) lambda_muy mu: the paper's peak law (eq. 7)."""
        return (self.pdy1 + self.pdy2 * self.dfz(fz)) * (self.lmuy * mu)

    def peak_longitudinal_mu(self, fz, mu=1.0):
        """Longitudinal friction mu_x = (p_Dx1 + p_Dx2 dfz) lambda_mux mu."""
        return (self.pdx1 + self.pdx2 * self.dfz(fz)) * (self.lmux * mu)

    def cornering_stiffness(self, fz, mu=1.0):
        """K_y(Fz) = p_Ky1 Fz0' sin(2 atan(Fz / (p_Ky2 Fz0'))) lambda_Ky [N/rad] (independent of mu)."""
        fz0 = self.fz0 * self.lfzo
        return self.pky1 * fz0 * ca.sin(2 * ca.atan(fz / (self.pky2 * fz0))) * self.lky

    def longitudinal_stiffness(self, fz):
        """K_x(Fz) = Fz (p_Kx1 + p_Kx2 dfz) exp(p_Kx3 dfz) lambda_Kx [N per unit slip]."""
        d = self.dfz(fz)
        return fz * (self.pkx1 + self.pkx2 * d) * ca.exp(self.pkx3 * d) * self.lkx

    def fy_pure(self, alpha, fz, mu=1.0):
        """Pure-slip lateral force F_y0 [N] for slip angle alpha [rad] and load fz [N] (fz > 0)."""
        dfz = self.dfz(fz)
        c = self.pcy1 * self.lcy
        d = self.peak_lateral_mu(fz, mu) * fz
        x = ca.tan(alpha) + (self.phy1 + self.phy2 * dfz) * self.lhy
        e = ca.fmin((self.pey1 + self.pey2 * dfz) * (1 - self.pey3 * ca.sign(x)) * self.ley, 1.0)
        b = self.cornering_stiffness(fz) / (c * d + 1e-9)
        bx = b * x
        s_v = fz * (self.pvy1 + self.pvy2 * dfz) * self.lvy * (self.lmuy * mu)
        return d * ca.sin(c * ca.atan(bx - e * (bx - ca.atan(bx)))) + s_v

    def fx_pure(self, kappa, fz, mu=1.0):
        """Pure-slip longitudinal force F_x0 [N] for slip ratio kappa [-] and load fz [N] (fz > 0)."""
        dfz = self.dfz(fz)
        c = self.pcx1 * self.lcx
        d = self.peak_longitudinal_mu(fz, mu) * fz
        k = kappa + (self.phx1 + self.phx2 * dfz) * self.lhx
        e = ca.fmin((self.pex1 + self.pex2 * dfz + self.pex3 * dfz * dfz)
                    * (1 - self.pex4 * ca.sign(k)) * self.lex, 1.0)
        b = self.longitudinal_stiffness(fz) / (c * d + 1e-9)
        bk = b * k
        s_v = fz * (self.pvx1 + self.pvx2 * dfz) * self.lvx * (self.lmux * mu)
        return d * ca.sin(c * ca.atan(bk - e * (bk - ca.atan(bk)))) + s_v

    # -- combined slip ----------------------------------------------------------------------
    def combined(self, alpha, kappa, fz, mu=1.0):
        """Combined-slip forces (Fx, Fy) [N]; MF 5.2 weighting functions G_xa, G_yk (class docstring).

        Wheel lift: loads below zero give zero force (the caller flags the lift).
        """
        fz_pos = ca.fmax(fz, 0.0)
        fx0 = self.fx_pure(kappa, fz_pos, mu)
        fy0 = self.fy_pure(alpha, fz_pos, mu)
        if self.rbx1 is None or self.rby1 is None:
            # friction-ellipse reduction for a force without its combined-slip set
            dx = self.peak_longitudinal_mu(fz_pos, mu) * fz_pos + 1e-6
            dy = self.peak_lateral_mu(fz_pos, mu) * fz_pos + 1e-6
            ratio = ca.sqrt((fx0 / dx) ** 2 + (fy0 / dy) ** 2)
            scale = ca.if_else(ratio > 1, 1 / ratio, 1)
        dfz = self.dfz(fz_pos)
        tan_alpha = ca.tan(alpha)
        if self.rbx1 is None:
            fx = fx0 * scale
        else:
            b_xa = self.rbx1 * ca.cos(ca.atan(self.rbx2 * kappa)) * self.lxal
            e_xa = ca.fmin(self.rex1 + self.rex2 * dfz, 1.0)
            fx = fx0 * (_weight(self.rcx1, b_xa, e_xa, tan_alpha + self.rhx1)
                        / _weight(self.rcx1, b_xa, e_xa, self.rhx1))
        if self.rby1 is None:
            fy = fy0 * scale
        else:
            s_hyk = self.rhy1 + self.rhy2 * dfz
            b_yk = self.rby1 * ca.cos(ca.atan(self.rby2 * (tan_alpha - self.rby3))) * self.lyka
            e_yk = ca.fmin(self.rey1 + self.rey2 * dfz, 1.0)
            s_vyk = (self.peak_lateral_mu(fz_pos, mu) * fz_pos * (self.rvy1 + self.rvy2 * dfz)
                     * ca.cos(ca.atan(self.rvy4 * tan_alpha))
                     * ca.sin(self.rvy5 * ca.atan(self.rvy6 * kappa)) * self.lvyka)
            fy = fy0 * (_weight(self.rcy1, b_yk, e_yk, kappa + s_hyk)
                        / _weight(self.rcy1, b_yk, e_yk, s_hyk)) + s_vyk
        return fx, fy

    # -- construction -----------------------------------------------------------------------
    @classmethod
    def from_tir(cls, path: str | Path) -> "MagicFormulaTyre":
        """Read a ``.tir`` property file (see :mod:`ltplan.tir` for conventions and checks)."""
        from .tir import describe_unmodelled, read_tir

        data = read_tir(path)
        c = data.coefficients
        special = {"name", "fz0", "unloaded_radius_m", "notes", "unmodelled_description"}
        values = {f.name: c[f.name.upper()] for f in fields(cls)
                  if f.name not in special and f.name.upper() in c}
        return cls(
            name=Path(path).stem, fz0=c["FNOMIN"], unloaded_radius_m=c.get("UNLOADED_RADIUS", 0.0),
            notes=data.notes, unmodelled_description=describe_unmodelled(data), **values,
        )

    def fit_simplified(self, fz_range_N: tuple[float, float], n_points: int = 60) -> "SimplifiedTyre":
        """Least-squares fit of C(Fz) = c1 Fz + c2 Fz^2 to K_y(Fz) over ``fz_range_N`` (eq. 7, F5).

        The peak law of the simplified tyre is this tyre's (p_Dy1 lambda_muy, p_Dy2 lambda_muy, Fz0').
        Shift terms are not carried over: eq. 7 is odd in alpha.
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
            c1=float(c1), c2=float(c2), pdy1=self.pdy1 * self.lmuy, pdy2=self.pdy2 * self.lmuy,
            fz0=self.fz0 * self.lfzo,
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
    """A tyre from a preset name (``passenger_car``, ``commonroad``) or a ``.tir`` path.

    The returned tyre's ``notes`` list what reading the file converted, and its
    ``unmodelled_description`` what ltplan ignores in it; :class:`ltplan.tir.TyreFileWarning`
    is issued when the forces differ from the file's (E clamped, MF 6.x read as 5.2).
    """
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
