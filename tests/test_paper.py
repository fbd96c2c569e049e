"""The paper reproduction (`ltplan paper`): a quick pipeline run in the default suite, and the
full run with its findings as a slow test."""

from __future__ import annotations

import json
import re

import pytest

from ltplan.cli import main


def _run(tmp_path, *extra):
    out = tmp_path / "paper"
    code = main(["paper", "--out", str(out), "--baseline-steps", "0", *extra])
    return code, out, json.loads((out / "summary.json").read_text())


def test_quick_pipeline_writes_every_output(tmp_path, capsys):
    """Quick mode: every output file exists and summary.json holds what the report uses."""
    code, out, summary = _run(tmp_path, "--quick", "--no-codegen")
    assert code == 0
    for name in ("report.md", "report.html", "summary.json"):
        assert (out / name).stat().st_size > 1000, name
    assert {"fig4", "fig7", "fig8", "fig9", "fig10", "fig_lat_acc_N13", "fig_exp5_N13"} <= set(summary["figures"])
    for fig in summary["figures"].values():
        assert (out / fig).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(summary["runs"]) == 8  # 2 horizons x (particle, kinematic, new at 0.95 and 1.05 h_cg)
    for run in summary["runs"]:
        assert (out / run["csv"]).exists()
        assert run["summary"]["steps"] == 110
        assert run["summary"]["collision"] is False
    for row in summary["experiment1"]:
        assert (out / row["csv"]).exists()
    assert [f["id"] for f in summary["findings"]] == [1, 2, 3, 4, 5]
    assert all(f["verdict"] in ("reproduced", "not reproduced", "undecided") for f in summary["findings"])
    f5 = summary["findings"][4]
    assert len(f5["numbers"]["ratios"]) == 5 and f5["checks"][0]["median"] > 0  # 5 interleaved timing passes
    assert {(t["planner"], t["horizon"]) for t in summary["timing"]} == {
        (m, n) for m in ("particle", "kinematic", "double_track") for n in (13, 25)}
    assert all(t["paper_mean_ms"] > 0 and t["mean_ms"] > 0 for t in summary["timing"])
    assert summary["machine"]["cores"] >= 1 and summary["wall_time_s"] > 0
    params = {p["parameter"]: p for p in summary["parameters"]}
    assert "chosen" in params["Q (y_e, v, v - zeta)"]["source"]
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") == len(summary["figures"]) == 7  # self-contained
    assert '<nav id="contents">' in html
    exp5 = summary["experiment5"]
    assert [r["label"] for r in exp5["runs"]] == ["particle", "new"]  # quick mode: N = 13, 1.05 h_cg
    assert exp5["verdict"]["verdict"] in ("supported", "not supported")
    for run in exp5["runs"]:
        assert (out / run["csv"]).exists()
        assert {"lateral_error_max_m", "min_clearance_m", "collision", "saturation_time_s"} <= set(run["metrics"])
    md = (out / "report.md").read_text()
    assert "QUICK MODE" in md
    # every verdict of summary.json is in the report; numbers rounded; every table renders (GFM)
    for f in summary["findings"]:
        assert f"Finding {f['id']}: {f['verdict'].upper()}" in md
    assert f"claim: {exp5['verdict']['verdict'].upper()}" in md
    assert not re.search(r"\d\.\d{7,}", md) and '"max_' not in md
    markdown_it = pytest.importorskip("markdown_it")
    rendered = markdown_it.MarkdownIt("commonmark").enable("table").render(md)
    assert rendered.count("<table>") == html.count("<table>") >= 10
    printed = capsys.readouterr().out
    assert "Findings:" in printed and "[12/12]" in printed


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("full"))


@pytest.mark.slow
def test_full_reproduction_findings(full_run):
    """The full run: no run collides, findings 1 (linear region) and 3's load transfer hold."""
    code, out, summary = full_run
    assert code == 0
    assert not any(r["summary"]["collision"] for r in summary["runs"])
    assert all(r["summary"]["non_converged_steps"] == 0 for r in summary["runs"])
    findings = {f["id"]: f for f in summary["findings"]}
    assert findings[1]["verdict"] == "reproduced", findings[1]["numbers"]
    for run in summary["experiment5"]["runs"]:  # closed loop: the new planner's plans are followed
        if run["label"] == "new":
            assert run["outcome"] == "completed" and not run["metrics"]["collision"]
            assert run["metrics"]["lateral_error_max_m"] < 0.1
    f3 = findings[3]["numbers"]
    for variant in ("new 0.95 h_cg", "new 1.05 h_cg"):
        assert f3[variant]["max_load_transfer_ratio"] >= 0.5
        assert f3[variant]["max_inside_alpha_over_alpha0"] > 0.85  # beyond eq. 7's linear branch


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="finding 3 does not reproduce: the J_alpha slip penalty keeps the inside "
                                       "tyres near alpha0 (about 1.16 alpha0), short of eq. 7's saturation at 1.75 alpha0")
def test_full_reproduction_inside_tyres_saturate(full_run):
    _, _, summary = full_run
    assert {f["id"]: f for f in summary["findings"]}[3]["verdict"] == "reproduced"


def test_sigterm_keeps_finished_runs_and_writes_the_report(tmp_path):
    """SIGTERM (like Ctrl-C) during `ltplan paper`: exit 130, the finished runs' CSVs on disk,
    and a report of what was finished."""
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    out = tmp_path / "paper"
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1] / "src"))
    proc = subprocess.Popen([sys.executable, "-m", "ltplan.cli", "paper", "--quick", "--no-codegen",
                             "--baseline-steps", "0", "--no-closed-loop", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (out / "exp2_particle_N25_suv_summary.json").exists():
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted" in err and str(out) in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True
    finished = [r["csv"] for r in summary["runs"]]
    assert "exp2_particle_N25_suv.csv" in finished and len(finished) < 8
    assert all((out / csv).exists() for csv in finished)
    assert "INTERRUPTED" in (out / "report.md").read_text()
