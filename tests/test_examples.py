"""Every script in examples/ runs as a user would run it, and its key numbers match the stored
reference (examples/reference.json; regenerate it with the scripts when a change is intended)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
REFERENCE = json.loads((EXAMPLES / "reference.json").read_text(encoding="utf-8"))
#: Numbers agree within this relative tolerance, or this absolute one (solver tolerance and
#: floating-point differences between machines move the last digits).
REL_TOL, ABS_TOL = 0.02, 2e-3


def _compare(got, want, path: str) -> None:
    if isinstance(want, dict):
        assert set(got) == set(want), f"{path}: keys {sorted(got)} != {sorted(want)}"
        for key in want:
            _compare(got[key], want[key], f"{path}.{key}")
    elif isinstance(want, (bool, str)) or want is None:
        assert got == want, f"{path}: {got!r} != {want!r}"
    else:
        assert math.isclose(got, want, rel_tol=REL_TOL, abs_tol=ABS_TOL), f"{path}: {got} != {want}"


def test_every_example_has_a_reference():
    scripts = {p.stem for p in EXAMPLES.glob("*.py") if not p.name.startswith("_")}
    assert scripts == set(REFERENCE) and len(scripts) >= 4


@pytest.mark.parametrize("name", sorted(REFERENCE))
def test_example_runs_and_matches_its_reference(name, tmp_path):
    proc = subprocess.run([sys.executable, str(EXAMPLES / f"{name}.py"), "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    result = json.loads((tmp_path / "result.json").read_text(encoding="utf-8"))
    _compare(result, REFERENCE[name], name)
