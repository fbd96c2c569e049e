"""Running sweeps on Dask: a 2-worker LocalCluster, a separately started `dask scheduler` + `dask
worker` on 127.0.0.1 with identical results, resume after SIGTERM, failed cases recorded."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from importlib import resources
from pathlib import Path

import pytest

pd = pytest.importorskip("pandas")
pytest.importorskip("pyarrow")
pytest.importorskip("distributed")

from ltplan.sweep.command import main, prepare  # noqa: E402
from ltplan.sweep.run_case import run_case  # noqa: E402
from ltplan.sweep.store import ResultStore, read_results  # noqa: E402

#: Columns that depend on where and how fast a case ran, not on the case.
TIMING = {"setup_s", "run_s", "setup_cpu_s", "run_cpu_s", "process_case", "import_s", "worker", "solve_ms_median", "solve_ms_p95",
          "solve_ms_max"}
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join(
    [str(Path(__file__).resolve().parents[1] / "src")] + ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else []))}


def results_of(out: Path):
    frame = read_results(out / "results.parquet").set_index("case_id").sort_index()
    csv = read_results(out / "results.csv").set_index("case_id").sort_index()
    assert list(frame.index) == list(csv.index)
    assert (frame["outcome"] == csv["outcome"]).all()
    return frame


def same_results(a, b, ignore=()) -> None:
    """Every column but the timing ones (and ``ignore``) is identical (the runs are deterministic)."""
    cols = [c for c in a.columns if c not in TIMING and c not in ignore]
    pd.testing.assert_frame_equal(a[cols], b[cols])


QUICK = (resources.files("ltplan.sweep") / "data" / "quick.toml").read_text(encoding="utf-8")


def quick_subset(tmp_path: Path, planners=("particle", "new"), speeds=(20.0, 25.0), cg=(0.9, 1.3)) -> str:
    """A sweep file with some of the built-in quick sweep's cases: quick.toml with fewer planners
    or axis values, the same scenario, settings and duration. A case's id is its planner, horizon,
    plant and axis values, so these are quick's cases under quick's ids, with quick's results
    (only the ``case`` column, the position in the sweep, differs)."""
    text = QUICK
    for old, new in (('planners = ["particle", "new"]', f"planners = {json.dumps(list(planners))}"),
                     ('{values = [20.0, 25.0],', f"{{values = {list(speeds)},"),
                     ('"vehicle.cg_height_factor" = [0.9, 1.3]', f'"vehicle.cg_height_factor" = {list(cg)}')):
        assert text.count(old) == 1, f"quick.toml changed: {old!r}"
        text = text.replace(old, new)
    path = tmp_path / "quick_subset.toml"
    path.write_text(text, encoding="utf-8")
    return str(path)


#: Two of quick's cases, for the runs compared with the local cluster's (serial, separate
#: scheduler): both planners at 25 m/s and CG height x 1.3, one safe, one wheel lift (all 8
#: again took some 25 s more for the same comparisons).
PAIR = {"speeds": [25.0], "cg": [1.3]}


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "A"
    assert main(["quick", "--out", str(out), "--workers", "2"]) == 0
    return out


def test_quick_on_a_two_worker_local_cluster(local_run):
    frame = results_of(local_run)
    _, tasks, _ = prepare("quick")
    assert sorted(frame.index) == sorted(t.case.case_id for t in tasks)  # one row per case
    assert set(frame["outcome"]) <= {"safe", "wheel lift", "collision", "not followed", "stopped"}
    assert frame["error"].fillna("").eq("").all()
    assert len(set(frame["worker"])) == 2  # both workers ran cases
    # the solvers were built before the cases: a first case per worker builds its NLP and loads the
    # library in a few seconds of CPU (its wall time against the 5 s target: benchmarks/bench_sweep.py)
    first = frame[frame["process_case"] == 1]
    assert len(first) == 2 and (first["setup_cpu_s"] < 20.0).all(), first["setup_cpu_s"]
    # margins: a lower CG never has less wheel load (same planner, speed)
    for (planner, speed), g in frame.groupby(["planner", "ego.speed_mps"]):
        g = g.sort_values("vehicle.cg_height_factor")
        assert g["min_wheel_load_N"].iloc[0] > g["min_wheel_load_N"].iloc[-1]
    for name in ("sweep.md", "sweep.html", "map_outcome.png", "map_min_wheel_load_N.png"):
        assert (local_run / name).stat().st_size > 0
    assert "## Headline" in (local_run / "sweep.md").read_text()


def test_resume_of_a_finished_sweep_runs_nothing(local_run, capsys):
    before = results_of(local_run)
    assert main(["quick", "--out", str(local_run), "--workers", "2", "--resume"]) == 0
    assert "8 of 8 cases done, 0 to run" in capsys.readouterr().out
    same_results(before, results_of(local_run))
    assert json.loads((local_run / "timing.json").read_text())[-1]["cases_run"] == 0


def test_serial_run_gives_the_same_rows_and_writes_case_logs(local_run, tmp_path):
    out = tmp_path / "S"
    assert main([quick_subset(tmp_path, **PAIR), "--out", str(out), "--serial", "--logs"]) == 0
    frame = results_of(out)
    assert len(frame) == 2 and set(frame["planner"]) == {"particle", "double_track"}
    assert set(frame["outcome"]) == {"safe", "wheel lift"}
    # a case's result does not depend on where it ran
    same_results(results_of(local_run).loc[frame.index], frame, ignore={"case"})
    logs = sorted((out / "cases").glob("*.csv"))
    assert sorted(p.stem for p in logs) == sorted(frame.index)
    steps = len((out / "cases" / f"{frame.index[0]}.csv").read_text().splitlines()) - 1
    assert steps == frame["steps"].iloc[0]


def test_existing_results_need_resume(local_run, capsys):
    assert main(["quick", "--out", str(local_run), "--workers", "2"]) == 2
    assert "--resume" in capsys.readouterr().err


def _start(args, log: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", *args], stdout=log.open("w"), stderr=subprocess.STDOUT,
                            env=ENV, start_new_session=True)


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)


def test_same_results_through_a_separate_scheduler_and_worker(local_run, tmp_path):
    sched_file = tmp_path / "scheduler.json"
    procs = []
    try:
        procs.append(_start(["distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0",
                             "--no-dashboard", "--scheduler-file", str(sched_file)], tmp_path / "scheduler.log"))
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        procs.append(_start(["distributed.cli.dask_worker", address, "--nworkers", "1", "--nthreads", "1",
                             "--host", "127.0.0.1", "--no-dashboard"], tmp_path / "worker.log"))
        from dask.distributed import Client

        with Client(address, timeout=30) as client:
            client.wait_for_workers(1, timeout=60)
        out = tmp_path / "B"
        assert main([quick_subset(tmp_path, **PAIR), "--out", str(out), "--scheduler", address]) == 0
        frame = results_of(out)
        assert len(frame) == 2 and set(frame["planner"]) == {"particle", "double_track"}
        same_results(results_of(local_run).loc[frame.index], frame, ignore={"case"})
    finally:
        for proc in reversed(procs):
            _stop(proc)
    assert all(p.poll() is not None for p in procs)


def test_resume_after_sigterm_loses_no_case_and_runs_none_twice(tmp_path):
    # quick's four particle cases (of 8; the new planner's cases take longer and resume no differently)
    sweep = quick_subset(tmp_path, planners=["particle"])
    out = tmp_path / "R"
    proc = subprocess.Popen([sys.executable, "-m", "ltplan.sweep", sweep, "--out", str(out), "--workers", "2"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=ENV, start_new_session=True)
    csv = out / "results.csv"
    try:
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and proc.poll() is None:
            if csv.exists() and len(csv.read_text().splitlines()) >= 1 + 2:  # header + 2 cases
                break
            time.sleep(0.1)
        assert proc.poll() is None, proc.stdout.read().decode()
        proc.send_signal(signal.SIGTERM)
        status = proc.wait(timeout=60)
    finally:
        _stop(proc)
    assert status == 130, proc.stdout.read().decode()
    before = read_results(csv).set_index("case_id")
    assert 2 <= len(before) < 4 and before.index.is_unique
    assert main([sweep, "--out", str(out), "--workers", "2", "--resume"]) == 0
    after = results_of(out)
    assert len(after) == 4 and after.index.is_unique
    same_results(before.sort_index(), after.loc[sorted(before.index)])  # finished cases kept as they were
    runs = json.loads((out / "timing.json").read_text())
    assert runs[-1]["cases_run"] == 4 - len(before)  # only the missing cases ran


def test_a_failing_case_is_recorded_and_the_sweep_goes_on(tmp_path):
    import dataclasses

    _, tasks, _ = prepare("quick")
    broken = dataclasses.replace(tasks[0], scenario={**tasks[0].scenario, "road": {"kind": "straight"}})
    row = run_case(broken)
    assert row["outcome"] == "failed" and "InputError" in row["error"] and row["case_id"] == tasks[0].case.case_id
    columns = list(row)
    with ResultStore(tmp_path, columns, "d", [row["case_id"]], "t") as store:
        store.append(row)
    assert read_results(tmp_path / "results.parquet")["outcome"].tolist() == ["failed"]


def test_a_row_cut_short_by_a_kill_is_dropped_on_resume(tmp_path):
    columns = ["case_id", "outcome", "min_clearance_m"]
    with ResultStore(tmp_path, columns, "d", ["a", "b"], "t") as store:
        store.append({"case_id": "a", "outcome": "safe", "min_clearance_m": 0.5})
    with (tmp_path / "results.csv").open("a") as f:
        f.write("b,saf")  # a kill in the middle of a row
    store = ResultStore(tmp_path, columns, "d", ["a", "b"], "t", resume=True)
    assert set(store.done) == {"a"}
    store.append({"case_id": "b", "outcome": "collision", "min_clearance_m": -0.1})
    store.close()
    frame = read_results(tmp_path / "results.parquet")
    assert frame["case_id"].tolist() == ["a", "b"] and frame["min_clearance_m"].tolist() == [0.5, -0.1]
    with pytest.raises(Exception, match="another sweep"):
        ResultStore(tmp_path, columns, "other digest", ["a", "b"], "t", resume=True)
