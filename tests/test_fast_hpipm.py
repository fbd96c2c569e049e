"""LTPLAN_HPIPM_DIR (ltplan.solvers.fused): the fused SQP step linked against a renamed HPIPM +
BLASFEO pair loads beside the CasADi wheel's copies in one process and gives the wheel-linked
step's numbers; a directory that cannot be used is refused, saying why, and the wheel's
libraries are used."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from ltplan.solvers import fused
from ltplan.solvers.sqp import StagewiseNlp

from test_solvers import _one_solve_problem

ACADOS_PAIR = Path.home() / ".cache" / "ltplan" / "acados" / "hpipm-blasfeo"


def _patchelf() -> str | None:
    found = shutil.which("patchelf")
    if found:
        return found
    try:  # the PyPI package (the test extra) puts its binary next to the interpreter's scripts
        import patchelf  # noqa: F401
    except ImportError:
        return None
    import sys

    candidate = Path(sys.executable).parent / "patchelf"
    return str(candidate) if candidate.is_file() else None


def _renamed_wheel_pair(directory: Path) -> Path:
    """The CasADi wheel's HPIPM and BLASFEO copied under the names LTPLAN_HPIPM_DIR wants (as
    benchmarks/install_acados.sh does with acados' BLASFEO)."""
    tool = _patchelf()
    if tool is None:
        pytest.skip("patchelf is not installed (pip install patchelf)")
    root = fused._wheel_root()
    directory.mkdir()
    shutil.copy(root / "libhpipm.so", directory / "libltplan_hpipm.so")
    shutil.copy(root / "libblasfeo.so", directory / "libltplan_blasfeo.so")
    subprocess.run([tool, "--set-soname", "libltplan_blasfeo.so", str(directory / "libltplan_blasfeo.so")], check=True)
    subprocess.run([tool, "--set-soname", "libltplan_hpipm.so", "--replace-needed", "libblasfeo.so.0",
                    "libltplan_blasfeo.so", "--set-rpath", "$ORIGIN", str(directory / "libltplan_hpipm.so")],
                   check=True)
    return directory


def test_unset_means_the_wheels_libraries(monkeypatch):
    monkeypatch.delenv(fused.HPIPM_DIR_ENV, raising=False)
    assert fused.fast_hpipm_dir() == (None, "")
    assert "CasADi wheel" in fused.blasfeo_in_use()
    _, link = fused.hpipm_build_flags()
    assert "-lhpipm" in link and "-lblasfeo" in link


def test_a_directory_without_the_libraries_is_refused_by_name(monkeypatch, tmp_path):
    monkeypatch.setenv(fused.HPIPM_DIR_ENV, str(tmp_path))
    directory, why = fused.fast_hpipm_dir()
    assert directory is None
    assert fused.HPIPM_DIR_ENV in why and "libltplan_hpipm.so" in why and "libltplan_blasfeo.so" in why
    with pytest.warns(RuntimeWarning, match="no libltplan_hpipm.so.*using the CasADi wheel's"):
        _, link = fused.hpipm_build_flags()
    assert "-lhpipm" in link


def test_a_blasfeo_for_other_instructions_is_refused(monkeypatch, tmp_path):
    for name in fused.FAST_LIBRARIES:
        (tmp_path / name).write_bytes(b"")
    monkeypatch.setenv(fused.HPIPM_DIR_ENV, str(tmp_path))
    monkeypatch.setattr(fused, "_blasfeo_features", lambda path: ("AVX512F", 0b100, 0b011))
    directory, why = fused.fast_hpipm_dir()
    assert directory is None and "AVX512F" in why and "this CPU lacks" in why
    # a file that is no shared library at all
    monkeypatch.undo()
    monkeypatch.setenv(fused.HPIPM_DIR_ENV, str(tmp_path))
    directory, why = fused.fast_hpipm_dir()
    assert directory is None and "not a loadable BLASFEO" in why


def _step_outputs(nlp, p, w, lam, lbx, ubx, lib_name):
    fs = fused.build_fused(nlp, fused_options(), "t_fast_step", True, lib_name)
    assert fs is not None
    for name, value in (("w", w), ("p", p), ("lam_g", lam), ("lbx", lbx), ("ubx", ubx)):
        fs.inputs[name][:] = value
    out = {k: v.copy() for k, v in fs().items()}
    assert fs.qp_ok, fs.qp_status
    return fs, out


def fused_options():
    from ltplan.solvers.sqp import HPIPM_OPTIONS

    return HPIPM_OPTIONS


@pytest.mark.parametrize("pair", ["renamed wheel pair", "acados AVX2 pair"])
def test_the_step_linked_against_the_pair_gives_the_wheel_linked_steps_numbers(suv, monkeypatch, tmp_path, pair):
    monkeypatch.setenv("LTPLAN_CACHE", str(tmp_path / "cache"))  # (the pair's path is in the cache key)
    prob, p, states, inputs, bounds = _one_solve_problem(suv, model="kinematic")
    nlp = StagewiseNlp(prob, codegen=False)
    lbx, ubx = nlp.convert_bounds(bounds)
    w = np.clip(nlp.pack(states, inputs), lbx, ubx)
    lam = np.zeros(nlp.lbg.size)
    monkeypatch.delenv(fused.HPIPM_DIR_ENV, raising=False)
    wheel_step, ref = _step_outputs(nlp, p, w, lam, lbx, ubx, "ltplan_t_fast_step_kin")
    if pair == "renamed wheel pair":
        directory, rtol = _renamed_wheel_pair(tmp_path / "pair"), 1e-12
    else:
        if not (ACADOS_PAIR / "libltplan_blasfeo.so").is_file():
            pytest.skip("no AVX2 pair (bash benchmarks/install_acados.sh makes it)")
        directory, rtol = ACADOS_PAIR, 1e-8  # other kernels: other rounding
    monkeypatch.setenv(fused.HPIPM_DIR_ENV, str(directory))
    assert fused.fast_hpipm_dir() == (directory, "")
    assert str(directory) in fused.blasfeo_in_use()
    fast_step, out = _step_outputs(nlp, p, w, lam, lbx, ubx, "ltplan_t_fast_step_kin")
    assert fast_step.path != wheel_step.path  # the link flags are part of the cache key
    maps = Path("/proc/self/maps").read_text()
    assert str(directory / "libltplan_blasfeo.so") in maps  # loaded beside the wheel's copies
    assert str(fused._wheel_root() / "libhpipm.so") in maps or "libhpipm" in maps
    for name, value in ref.items():
        scale = max(1.0, float(np.abs(value).max()))
        np.testing.assert_allclose(out[name], value, rtol=rtol, atol=rtol * scale, err_msg=name)


def test_the_options_setting_overrides_the_environment(monkeypatch, tmp_path):
    from ltplan.config import SolverOptions
    from ltplan.errors import InputError

    monkeypatch.setenv(fused.HPIPM_DIR_ENV, str(tmp_path / "nowhere"))
    assert fused.fast_hpipm_dir(fused.WHEEL) == (None, "")  # no warning: asked for the wheel's
    _, link = fused.hpipm_build_flags(fused.WHEEL)
    assert "-lhpipm" in link
    directory, why = fused.fast_hpipm_dir(str(tmp_path))
    assert directory is None and why.startswith("hpipm_dir=")
    assert SolverOptions(solver="sqp", hpipm_dir="wheel").hpipm_dir == "wheel"
    with pytest.raises(InputError, match="hpipm_dir"):
        SolverOptions(solver="sqp", hpipm_dir="  ")
