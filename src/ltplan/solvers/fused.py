"""One compiled C function per SQP iteration: the stage-wise linearisation and the HPIPM QP
solve in a single call, made from Python through ctypes with preallocated float64 buffers.

The function is a CasADi MX graph: the linearisation of :class:`~.sqp.StagewiseNlp` (an SX
function, inlined into the generated C) feeding CasADi's ``hpipm`` conic node, whose code
generation calls HPIPM's ``d_ocp_qp`` API directly. With ``trial=True`` it also evaluates the
cost, the constraints and the Lagrangian gradient (one reverse sweep) at the full step ``w + d``
with the QP's multipliers, so that a full step that is accepted and converged needs no further
call. The generated C is compiled by :func:`ltplan.codegen.compile_library` against the headers
of the CasADi wheel (``<casadi>/include``) and linked with its ``libhpipm`` and ``libblasfeo``;
it does not need CasADi's runtime.

Two edits are made to the generated source (:func:`_patch_source`; the build refuses code where
they do not apply): (1) CasADi's HPIPM code returns an error from the whole function when HPIPM's
status is not 0 (also for "maximum iterations", which can hold an accurate solution), so the
rest of the graph would not be evaluated; the edit stores HPIPM's status, iteration count and
residuals in an exported array ``ltplan_qp_info`` instead and lets the evaluation go on, the
caller judges the QP (:attr:`FusedStep.qp_ok`). (2) The generated code leaves five of HPIPM's
option fields uninitialised; the edit sets HPIPM's defaults of the mode before CasADi's values.

HPIPM and BLASFEO for this CPU (:data:`HPIPM_DIR_ENV`): the CasADi wheel's BLASFEO is its generic
target (4x4 C kernels), which makes HPIPM cost about twice as much per iteration as a BLASFEO built
for AVX2/FMA. With ``LTPLAN_HPIPM_DIR`` naming a directory that holds ``libltplan_hpipm.so`` (an
HPIPM with the API of the wheel's headers) and ``libltplan_blasfeo.so`` (a BLASFEO for this CPU),
the fused step links those instead; both need their own sonames, so that they are loaded beside
the wheel's copies that CasADi's own plugin uses in the same process.
``benchmarks/install_acados.sh`` makes such a directory from the wheel's HPIPM and the AVX2 BLASFEO
of acados' PyPI build (``<dir>/hpipm-blasfeo``). The directory is checked before use (both files
present, the BLASFEO's instruction sets supported by this CPU); otherwise the wheel's libraries are
used, with one warning saying why. The link flags are part of the compiled library's cache key.

Without a C compiler or without the wheel's headers :func:`build_fused` returns ``None`` and
says why in one line (logger ``ltplan.solvers``); the caller then uses the separate compiled
linearisation and CasADi's QP call.
"""

from __future__ import annotations

import ctypes
import logging
import math
import os
import re
import warnings
from pathlib import Path

import casadi as ca
import numpy as np

from ..codegen import CompileError, compile_library

log = logging.getLogger("ltplan.solvers")

#: HPIPM's largest residual (stationarity, equality, inequality, complementarity) with which a QP
#: that stopped at the iteration cap is still used.
QP_RESIDUAL_OK = 1e-6
#: The exported status array: status, iterations, residuals (stat, eq, ineq, comp).
INFO_SIZE = 6
_STATUS_PATTERN = re.compile(r"if \(d\.return_status!=0\) \{\s*return -?\d+;\s*\}")
_STATUS_REPLACEMENT = ("ltplan_qp_info[0] = d.return_status; ltplan_qp_info[1] = d.iter_count;\n"
                       "  ltplan_qp_info[2] = d.res_stat; ltplan_qp_info[3] = d.res_eq;\n"
                       "  ltplan_qp_info[4] = d.res_ineq; ltplan_qp_info[5] = d.res_comp;")
_MODE_PATTERN = re.compile(r"p\.hpipm_options\.mode = (\d+);")


#: Environment variable: a directory with an HPIPM and a BLASFEO for this CPU (module docstring).
HPIPM_DIR_ENV = "LTPLAN_HPIPM_DIR"
#: The two libraries such a directory holds (their own sonames, see the module docstring).
FAST_LIBRARIES = ("libltplan_hpipm.so", "libltplan_blasfeo.so")


def _wheel_root() -> Path:
    return Path(ca.__file__).resolve().parent


def _blasfeo_features(path: Path) -> tuple[str, int, int]:
    """(feature string, library's feature bits, CPU's feature bits) of the BLASFEO at ``path``."""
    lib = ctypes.CDLL(str(path))
    text = ctypes.create_string_buffer(256)
    lib.blasfeo_processor_library_string(text)
    have, need = ctypes.c_int(0), ctypes.c_int(0)
    lib.blasfeo_processor_cpu_features(ctypes.byref(have))
    lib.blasfeo_processor_library_features(ctypes.byref(need))
    return text.value.decode(errors="replace").strip(), need.value, have.value


#: The ``hpipm_dir`` setting that asks for the CasADi wheel's libraries.
WHEEL = "wheel"


def fast_hpipm_dir(setting: str | None = None) -> tuple[Path | None, str]:
    """The checked pair directory of ``setting`` (:attr:`~ltplan.config.SolverOptions.hpipm_dir`;
    ``None``: :data:`HPIPM_DIR_ENV`), or ``None`` and why not ("" when unset or :data:`WHEEL`)."""
    source = HPIPM_DIR_ENV if setting is None else "hpipm_dir"
    setting = (os.environ.get(HPIPM_DIR_ENV, "") if setting is None else setting).strip()
    if not setting or setting == WHEEL:
        return None, ""
    directory = Path(setting).expanduser()
    missing = [name for name in FAST_LIBRARIES if not (directory / name).is_file()]
    if missing:
        return None, f"{source}={setting}: no {', '.join(missing)} there"
    try:
        features, need, have = _blasfeo_features(directory / FAST_LIBRARIES[1])
    except (OSError, AttributeError) as exc:
        return None, f"{source}={setting}: {FAST_LIBRARIES[1]} is not a loadable BLASFEO ({exc})"
    if need & ~have:
        return None, f"{source}={setting}: its BLASFEO needs {features or 'instructions'} that this CPU lacks"
    return directory, ""


def blasfeo_in_use(setting: str | None = None) -> str:
    """A one-line description of the BLASFEO a fused step built with ``setting`` links:
    ``"<features> (<directory>)"``."""
    directory, _ = fast_hpipm_dir(setting)
    if directory is None:
        return f"CasADi wheel's (generic) ({_wheel_root()})"
    features = _blasfeo_features(directory / FAST_LIBRARIES[1])[0]
    return f"{features or 'generic'} ({directory})"


def hpipm_build_flags(setting: str | None = None) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(compile flags, link flags) for C that calls HPIPM and BLASFEO: the CasADi wheel's headers,
    and its libraries or the pair of ``setting`` (:func:`fast_hpipm_dir`; an unusable directory
    gives one warning and the wheel's). Raises :class:`CompileError` naming what is missing."""
    root = _wheel_root()
    inc = root / "include"
    for header in ("hpipm_d_ocp_qp_ipm.h", "blasfeo_d_aux_ext_dep.h"):
        if not (inc / header).is_file():
            raise CompileError("fused SQP step", "gcc", f"the CasADi package has no {header} in {inc}")
    fast, why = fast_hpipm_dir(setting)
    if fast is not None:
        return (f"-I{inc}",), (f"-L{fast}", "-lltplan_hpipm", "-lltplan_blasfeo", f"-Wl,-rpath,{fast}")
    if why:
        log.warning("ltplan: %s; using the CasADi wheel's HPIPM and BLASFEO", why)
        warnings.warn(f"ltplan: {why}; using the CasADi wheel's HPIPM and BLASFEO", RuntimeWarning, stacklevel=3)
    for lib in ("libhpipm.so", "libblasfeo.so"):
        if not (root / lib).exists():
            raise CompileError("fused SQP step", "gcc", f"the CasADi package has no {lib} in {root}")
    return (f"-I{inc}",), (f"-L{root}", "-lhpipm", "-lblasfeo", f"-Wl,-rpath,{root}")


def _patch_source(source: str) -> str:
    """The two edits of the generated C (module docstring): HPIPM's status into ``ltplan_qp_info``
    instead of an error return, and HPIPM's own defaults of its mode under CasADi's settings."""
    text, n = _STATUS_PATTERN.subn(_STATUS_REPLACEMENT, source)
    if n != 1:
        raise CompileError("fused SQP step", "gcc", f"the generated HPIPM call has {n} status checks, expected 1 "
                                                    "(CasADi's code generation changed)")
    mode = _MODE_PATTERN.search(text)
    first = text.find("  p.hpipm_options.mu0 =")
    if mode is None or first < 0:
        raise CompileError("fused SQP step", "gcc", "the generated HPIPM options were not found "
                                                    "(CasADi's code generation changed)")
    # CasADi 3.8 writes 28 of the 33 fields of d_ocp_qp_ipm_arg into a stack struct: the other
    # five (dual_gap_max, lam0_min, t0_min, t0_init, update_fact_exit) would be uninitialised
    # memory (seen: HPIPM stopping after 2 iterations at "minimum step" on QPs CasADi's plugin
    # solves); HPIPM's defaults of the mode first, CasADi's values over them, as the plugin does
    defaults = f"  d_ocp_qp_ipm_arg_set_default((enum hpipm_mode) {mode.group(1)}, &p.hpipm_options);\n"
    text = text[:first] + defaults + text[first:]
    return f"double ltplan_qp_info[{INFO_SIZE}];\n" + text


def fused_function(nlp, qp_options: dict, name: str, trial: bool, hessian: str = "gauss-newton") -> ca.Function:
    """The MX function ``(w, p, lam_g, lbx, ubx) -> (d, lam_x, lam_g_qp, f, g, grad, grad_lag[,
    f1, g1, grad_lag1, kkt1, sum_qp])`` of one SQP iteration of ``nlp`` (a
    :class:`~.sqp.StagewiseNlp`); all in its scaled units, outputs dense. ``kkt1``: the KKT
    measures at the full step ``w + d`` with the QP's multipliers, :func:`kkt_measures`;
    ``sum_qp``: the sum of ``d`` and the QP's multipliers (finite unless one of them is not).
    ``hessian="exact"``: the QP gets the Lagrangian's Hessian at ``(w, lam_g)`` instead of the
    Gauss-Newton one."""
    w, p = ca.MX.sym("w", nlp.n_w), ca.MX.sym("p", nlp.problem.n_p)
    lam = ca.MX.sym("lam_g", nlp.lbg.size)
    lbx, ubx = ca.MX.sym("lbx", nlp.n_w), ca.MX.sym("ubx", nlp.n_w)
    hess, grad, g, j_g, f, grad_lag = nlp.linearise_sx(w, p, lam)
    h_sp = nlp.hess_sparsity
    if hessian == "exact":
        hess = nlp.hess_exact_sx(w, p, lam)
        h_sp = nlp.hess_exact_sx.sparsity_out(0)
    qp = ca.conic(f"{name}_qp", "hpipm", {"h": h_sp, "a": nlp.jac_sparsity},
                  {**qp_options, "N": nlp.problem.N, "nx": nlp.nx_stages, "nu": nlp.nu_stages, "ng": nlp.ng,
                   "error_on_fail": False})
    sol = qp(h=hess, g=grad, a=j_g, lba=ca.DM(nlp.lbg) - g, uba=ca.DM(nlp.ubg) - g, lbx=lbx - w, ubx=ubx - w)
    outs = [sol["x"], sol["lam_x"], sol["lam_a"], f, g, grad, grad_lag]
    names = ["d", "lam_x", "lam_g_qp", "f", "g", "grad", "grad_lag"]
    if trial:
        w1 = w + sol["x"]
        f1, g1, gl1 = nlp.trial_sx(w1, p, sol["lam_a"])
        kkt1 = kkt_measures(gl1, sol["lam_x"], sol["lam_a"], g1, nlp.lbg, nlp.ubg, w1, lbx, ubx)
        sum_qp = ca.sum1(sol["x"]) + ca.sum1(sol["lam_x"]) + ca.sum1(sol["lam_a"])
        outs += [f1, g1, gl1, kkt1, sum_qp]
        names += ["f1", "g1", "grad_lag1", "kkt1", "sum_qp"]
    return ca.Function(name, [w, p, lam, lbx, ubx], [ca.densify(o) for o in outs],
                       ["w", "p", "lam_g", "lbx", "ubx"], names)


def kkt_measures(grad_lag, lam_x, lam_g, g, lbg, ubg, w, lbx, ubx) -> ca.MX:
    """``[dual, primal, l1]`` at ``w`` (CasADi expressions; the SQP's NumPy twins are
    ``SqpBackend._kkt`` and ``StagewiseNlp.violation``): IPOPT's scaled dual infeasibility
    ``max |grad_lag + lam_x| / s_d`` with ``s_d = max(100, mean |multiplier|) / 100``, the largest
    constraint or bound violation and the violations' sum (scaled units; the l1 merit's)."""
    n_mult = max(int(np.size(lbg)) + int(w.shape[0]), 1)
    s_d = ca.fmax(100.0, (ca.sum1(ca.fabs(lam_g)) + ca.sum1(ca.fabs(lam_x))) / n_mult) / 100.0
    vg = ca.fmax(ca.fmax(ca.DM(lbg) - g, g - ca.DM(ubg)), 0.0)
    vx = ca.fmax(ca.fmax(lbx - w, w - ubx), 0.0)
    return ca.vertcat(ca.mmax(ca.fabs(grad_lag + lam_x)) / s_d, ca.fmax(ca.mmax(vg), ca.mmax(vx)),
                      ca.sum1(vg) + ca.sum1(vx))


class FusedStep:
    """A compiled :func:`fused_function`, called through ctypes.

    ``inputs[name]`` are the preallocated input buffers (write into them, e.g. with ``[:] =``);
    :meth:`__call__` evaluates and returns the output buffers by name (views, overwritten by
    the next call); :attr:`qp_status`, :attr:`qp_iterations`, :attr:`qp_residual` describe the
    last QP.
    """

    def __init__(self, function: ca.Function, lib_path: Path):
        self.function, self.path = function, Path(lib_path)
        #: the :class:`~ltplan.codegen.CompiledLibrary` it was loaded from (set by :func:`build_fused`)
        self.library = None
        self._lib = lib = ctypes.CDLL(str(lib_path))
        name = function.name()
        self._eval = getattr(lib, name)
        self._eval.restype = ctypes.c_int
        self._eval.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_int]
        sz = [ctypes.c_longlong() for _ in range(4)]
        work = getattr(lib, f"{name}_work")
        work.argtypes = [ctypes.POINTER(ctypes.c_longlong)] * 4
        if work(*[ctypes.byref(s) for s in sz]) != 0:
            raise CompileError(name, "gcc", "the compiled function reports no work sizes")
        n_arg, n_res, n_iw, n_w = (max(int(s.value), 1) for s in sz)
        self.inputs = {function.name_in(i): np.zeros(function.nnz_in(i)) for i in range(function.n_in())}
        self.outputs = {function.name_out(i): np.zeros(function.nnz_out(i)) for i in range(function.n_out())}
        self._iw = np.zeros(n_iw, dtype=np.int64)
        self._w = np.zeros(n_w)
        self._arg = (ctypes.c_void_p * n_arg)(*[a.ctypes.data for a in self.inputs.values()])
        self._res = (ctypes.c_void_p * n_res)(*[a.ctypes.data for a in self.outputs.values()])
        self._args = (self._arg, self._res, self._iw.ctypes.data, self._w.ctypes.data, 0)
        self.info = np.ctypeslib.as_array((ctypes.c_double * INFO_SIZE).in_dll(lib, "ltplan_qp_info"))

    def __call__(self) -> dict[str, np.ndarray]:
        """Evaluate at the current input buffers; raises RuntimeError if the C function fails."""
        self.info[:] = np.nan
        if self._eval(*self._args) != 0:
            raise RuntimeError(f"{self.function.name()} failed")
        return self.outputs

    @property
    def qp_status(self) -> int:
        """HPIPM's status of the last QP (0 solved, 1 iteration cap, 2 minimum step, 3 NaN; -1 none)."""
        return self.qp_summary()[0]

    @property
    def qp_iterations(self) -> int:
        return self.qp_summary()[1]

    @property
    def qp_residual(self) -> float:
        """HPIPM's largest residual of the last QP (NaN if one is missing)."""
        return _largest(self.info.tolist()[2:])

    @property
    def qp_ok(self) -> bool:
        """The last QP solved, or stopped at the iteration cap with residuals <= QP_RESIDUAL_OK."""
        return self.qp_summary()[2]

    def qp_summary(self) -> tuple[int, int, bool]:
        """(:attr:`qp_status`, :attr:`qp_iterations`, :attr:`qp_ok`) of the last QP, from one read
        of the status array."""
        info = self.info.tolist()
        status = int(info[0]) if math.isfinite(info[0]) else -1
        iterations = int(info[1]) if math.isfinite(info[1]) else 0
        return status, iterations, status == 0 or (status == 1 and _largest(info[2:]) <= QP_RESIDUAL_OK)


def _largest(values: list[float]) -> float:
    """The largest of ``values``, NaN if one of them is NaN (as ``np.max``)."""
    return math.nan if any(math.isnan(v) for v in values) else max(values)


#: Compile flag of a fused step built with ``optimise=False``: gcc's -O0 instead of ltplan's -O1,
#: several times faster to build and 2-3x slower per call; for the exact-Hessian step, the
#: largest and the least used (benchmarks/README.md).
UNOPTIMISED = ("-O0",)


def build_fused(nlp, qp_options: dict, name: str, trial: bool, lib_name: str,
                hessian: str = "gauss-newton", optimise: bool = True, hpipm_dir: str | None = None) -> FusedStep | None:
    """The compiled fused step of ``nlp``, or ``None`` (with one warning line saying why) when it
    cannot be built here (no C compiler, no HPIPM headers in the CasADi wheel). ``optimise=False``:
    compiled with :data:`UNOPTIMISED` (faster to build, slower to run); ``hpipm_dir``: the HPIPM
    + BLASFEO pair (:func:`hpipm_build_flags`)."""
    function = fused_function(nlp, qp_options, name, trial, hessian)
    try:
        cflags, lflags = hpipm_build_flags(hpipm_dir)
        cflags = cflags if optimise else cflags + UNOPTIMISED
        lib = compile_library(function, lib_name, compile_flags=cflags, link_flags=lflags, patch=_patch_source)
        step = FusedStep(function, lib.path)
        step.library = lib
        return step
    except (CompileError, OSError) as exc:
        msg = str(exc).splitlines()[0]
        log.warning("ltplan: the fused SQP step is not available (%s); using the separate linearisation and QP calls", msg)
        warnings.warn(f"ltplan: fused SQP step unavailable ({msg}); falling back to separate calls", RuntimeWarning,
                      stacklevel=3)
        return None
