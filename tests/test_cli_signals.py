"""SIGTERM during ``ltplan run``: exit status 130, the outputs so far named, and no stray CasADi
``KeyboardInterruptException`` warning (the signal usually lands inside an IPOPT solve)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path


def test_sigterm_mid_run_ends_cleanly_without_casadi_warnings(tmp_path):
    out = tmp_path / "run"
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1] / "src"))
    proc = subprocess.Popen([sys.executable, "-m", "ltplan.cli", "run", "paper", "--planner", "new",
                             "--duration", "60", "--no-plots", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    csv = out / "paper_double_track_N25_suv.csv"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (csv.exists() and len(csv.read_text().splitlines()) > 20):
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "KeyboardInterruptException" not in err and "WARNING" not in err, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ltplan: interrupted") and str(out) in lines[0]
