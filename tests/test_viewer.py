"""The run viewer (ltplan.viewer): page data against the CSVs, road checks, the view command, the
GIF writer, and the page in a real headless Chromium (skipped, with the reason, without one)."""

from __future__ import annotations

import argparse
import importlib.util
import json
import re
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from ltplan.csvlog import read_csv, write_csv
from ltplan.errors import InputError
from ltplan.planlog import plans_path, read_plans
from ltplan.scenario import load_scenario
from ltplan.vehicle import load_vehicle
from ltplan.viewer import command, write_viewer
from ltplan.viewer.data import find_run_csvs, load_runs, page_data
from ltplan.viewer.html import DATA_ID, build_html

import run_helpers


def make_run(out, scenario="paper", model="particle", duration=3.0, horizon=10, label=None, side=True, s0=None):
    """A real run into ``out`` (CSV, summary, plan side file); returns the CSV path."""
    return run_helpers.make_run(out, scenario, model, duration, horizon, label, side, s0)[0]


@pytest.fixture(scope="module")
def short_runs(tmp_path_factory):
    """Particle and new planner, paper scenario, 4 s (40 steps) each, with side files."""
    out = tmp_path_factory.mktemp("short")
    return [make_run(out, model="particle", duration=4.0), make_run(out, model="double_track", duration=4.0)]


@pytest.fixture(scope="module")
def paper_runs(tmp_path_factory, scenario_run):
    """The issue's target: three planners, the 20 s paper run (200 steps), N = 25, with plans.
    The particle planner's is the session's run of the paper scenario (conftest.scenario_run,
    also the CommonRoad round trip's)."""
    out = tmp_path_factory.mktemp("paper")
    sc, particle = scenario_run("paper", "particle")
    assert sc.planner == load_scenario("paper").with_planner(model="particle", horizon=25).planner
    assert sc.duration_s == 20.0 and particle.csv_path.name == "paper_particle.csv"
    return [particle.csv_path] + [make_run(out, model=m, duration=20.0, horizon=25) for m in ("kinematic", "double_track")]


def embedded(page: str) -> dict:
    match = re.search(rf"<script type='application/json' id='{DATA_ID}'>(.*?)</script>", page, re.S)
    assert match, "no embedded data"
    return json.loads(match.group(1))


# ------------------------------------------------------------------------------------------
# page data
# ------------------------------------------------------------------------------------------

def test_positions_in_the_page_match_the_csv(short_runs, tmp_path):
    page = write_viewer(short_runs, tmp_path / "v.html").read_text(encoding="utf-8")
    data = embedded(page)
    assert [r["csv"] for r in data["runs"]] == [p.name for p in short_runs]
    for run, csv in zip(data["runs"], short_runs):
        cols = read_csv(csv)
        assert len(run["t"]) == len(cols["t"]) == 40
        for key in ("t", "x", "y", "heading"):
            np.testing.assert_allclose(run[key], cols[key], atol=6e-4, err_msg=key)
        np.testing.assert_allclose(run["series"]["speed"], cols["speed"], rtol=1e-3)
        pf = read_plans(plans_path(csv))
        np.testing.assert_allclose(np.array(run["plan"]["x"]), pf.plans["plan_x"], atol=6e-3)
        np.testing.assert_allclose(np.array(run["plan"]["y"]), pf.plans["plan_y"], atol=6e-3)
        for j, ob in enumerate(run["obstacles"]):
            np.testing.assert_allclose(ob["x"], cols[f"obs{j}_x"], atol=6e-4)
        assert run["size"] == [load_vehicle("suv").length_m, load_vehicle("suv").width_m]
    # the new planner's plots are there, the closed-loop one is not
    keys = [c["key"] for c in data["channels"]]
    assert {"speed", "yaw_rate", "lat_acc", "steer", "Fz", "friction"} <= set(keys)
    assert "track_y_e" not in keys
    assert data["road"]["source"] == "side file" and "left" in data["road"]


def test_particle_steering_is_its_kinematic_equivalent(short_runs):
    run = load_runs(short_runs[:1])[0]
    data = page_data([run])
    suv = load_vehicle("suv")
    c = run.columns
    expected = np.arctan(suv.wheelbase_m * c["psidot"] / np.maximum(c["speed"], 0.5))
    np.testing.assert_allclose(data["runs"][0]["series"]["steer"], expected, atol=1e-4 * max(1e-3, np.abs(expected).max()))
    assert any("kinematic equivalent" in n for n in data["runs"][0]["notes"])


def test_a_plain_csv_still_animates_without_plans(short_runs, tmp_path):
    csv = tmp_path / "plain.csv"
    shutil.copy(short_runs[1], csv)  # no summary, no side file
    data = page_data(load_runs([csv]))
    run = data["runs"][0]
    assert run["plan"] is None and len(run["x"]) == 40
    assert any("no plan side file" in n for n in run["notes"])
    assert any("vehicle size unknown" in n for n in run["notes"])
    assert data["road"]["source"] == "run CSV" and "left" not in data["road"]
    # the reference line recovered from the CSV is the road's (paper: straight along x)
    np.testing.assert_allclose(data["road"]["centre"][1], 0.0, atol=1e-2)


def test_obstacles_follow_the_road_heading_with_or_without_a_side_file(tmp_path):
    curve = make_run(tmp_path, "curve", "particle", 4.0, s0=100.0)  # passes the stopped car (s = 160 m) on the arc
    plain = tmp_path / "plain.csv"
    shutil.copy(curve, plain)
    sc = load_scenario("curve")
    with_side, without = (page_data(load_runs([p]))["runs"][0]["obstacles"][0] for p in (curve, plain))
    expected = float(sc.road.heading(160.0))
    assert expected > 0.5  # well into the arc
    np.testing.assert_allclose(with_side["heading"], expected, atol=2e-4)
    np.testing.assert_allclose(without["heading"], expected, atol=5e-3)
    assert with_side["size"] == [4.8, 1.9] and with_side["size_known"] and not without["size_known"]


def test_runs_on_different_roads_are_refused(short_runs, tmp_path):
    curve = make_run(tmp_path, "curve", "particle", 3.0, s0=60.0)  # s 60-120 m: overlaps the arc start
    with pytest.raises(InputError, match=r"curve_particle.csv: road: is a different road from that of "
                                         r"paper_particle.csv \(road fingerprints differ\)"):
        load_runs([short_runs[0], curve])
    # without side files the reference lines recovered from the CSVs still tell them apart
    for p in (short_runs[0], curve):
        shutil.copy(p, tmp_path / f"plain_{p.name}")
    with pytest.raises(InputError, match="reference lines differ by up to"):
        load_runs([tmp_path / f"plain_{short_runs[0].name}", tmp_path / f"plain_{curve.name}"])


def test_folder_expands_to_its_run_csvs(short_runs, tmp_path):
    folder = tmp_path / "runs"
    folder.mkdir()
    for p in short_runs:
        shutil.copy(p, folder / p.name)
    write_csv(folder / "exp1_sine_steer_small.csv", {"t": [0.0, 0.1], "delta": [0.0, 0.01]}, {"t": "s"})
    (folder / "case_b").mkdir()
    shutil.copy(short_runs[0], folder / "case_b" / "swept.csv")
    found = find_run_csvs([folder])
    assert [p.relative_to(folder).as_posix() for p in found] == ["case_b/swept.csv", *sorted(p.name for p in short_runs)]
    with pytest.raises(InputError, match="exp1_sine_steer_small.csv: not a run CSV"):
        find_run_csvs([folder / "exp1_sine_steer_small.csv"])
    with pytest.raises(InputError, match="no such file or folder"):
        find_run_csvs([tmp_path / "nothing.csv"])


def test_a_side_file_of_another_length_is_refused(short_runs, tmp_path):
    csv = tmp_path / "cut.csv"
    lines = short_runs[0].read_text().splitlines()
    csv.write_text("\n".join(lines[:11]) + "\n")
    shutil.copy(plans_path(short_runs[0]), plans_path(csv))
    with pytest.raises(InputError, match="cut_plans.npz: plan_s: has 40 steps, but cut.csv has 10 rows"):
        load_runs([csv])


def test_the_embedded_json_cannot_close_its_script_element():
    page = build_html({"title": "x</script><b>", "road": {"centre": [[0, 1], [0, 0]], "source": "run CSV"},
                       "runs": [], "channels": []})
    assert page.count("</script>") == 3  # the error collector, the data and the viewer script
    assert embedded(page)["title"] == "x</script><b>"


def test_target_three_paper_runs_under_5_mb(paper_runs, tmp_path):
    page = write_viewer(paper_runs, tmp_path / "paper.html")
    data = embedded(page.read_text(encoding="utf-8"))
    assert [len(r["t"]) for r in data["runs"]] == [200, 200, 200]
    assert all(len(r["plan"]["x"][0]) == 26 for r in data["runs"])
    assert page.stat().st_size < 5e6
    assert "http://" not in page.read_text() and "https://" not in page.read_text()  # nothing fetched


# ------------------------------------------------------------------------------------------
# the command and the video
# ------------------------------------------------------------------------------------------

def _args(*argv):
    p = argparse.ArgumentParser()
    command.add_arguments(p)
    return p.parse_args([str(a) for a in argv])


def test_view_command_writes_the_page(short_runs, tmp_path, capsys):
    out = tmp_path / "sub" / "view.html"
    assert command.run(_args(*short_runs, "--out", out, "--title", "two runs")) == 0
    assert embedded(out.read_text())["title"] == "two runs"
    text = capsys.readouterr().out
    assert "2 run(s) (2 with plans)" in text and "view.html" in text


def test_view_command_rejects_bad_options(short_runs, tmp_path, monkeypatch):
    with pytest.raises(InputError, match="--video = .*: must end in .gif or .mp4"):
        command.run(_args(short_runs[0], "--video", tmp_path / "a.avi"))
    with pytest.raises(InputError, match="--out = .*: must end in .html"):
        command.run(_args(short_runs[0], "--out", tmp_path / "a.png"))
    from matplotlib import animation

    monkeypatch.setattr(animation.FFMpegWriter, "isAvailable", classmethod(lambda cls: False))
    with pytest.raises(InputError, match="writing MP4 needs ffmpeg, which is not installed"):
        command.run(_args(short_runs[0], "--video", tmp_path / "a.mp4"))
    assert not (tmp_path / "a.mp4").exists()


def test_gif_of_a_tiny_run(short_runs, tmp_path, monkeypatch):
    from PIL import Image

    monkeypatch.chdir(tmp_path)
    gif = tmp_path / "tiny.gif"
    assert command.run(_args(short_runs[0], "--video", gif, "--every", 10, "--fps", 5)) == 0
    assert not (tmp_path / command.DEFAULT_OUT).exists()  # only the video was asked for
    with Image.open(gif) as im:
        assert im.n_frames == 4  # steps 0, 10, 20, 30 of 40
        assert im.info["duration"] == pytest.approx(200, abs=10)  # 5 fps
        frames = []
        for k in range(im.n_frames):
            im.seek(k)
            frames.append(np.asarray(im.convert("RGB"), dtype=float))
    assert np.abs(frames[0] - frames[-1]).mean() > 0.1  # the picture moves


# ------------------------------------------------------------------------------------------
# in a real browser
# ------------------------------------------------------------------------------------------

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
CHROMEDRIVER = shutil.which("chromedriver") or ("/usr/bin/chromedriver" if Path("/usr/bin/chromedriver").exists() else None)


def _browser_skip_reason() -> str:
    if importlib.util.find_spec("selenium") is None:
        return "selenium is not installed (pip install selenium)"
    if not CHROMIUM or not CHROMEDRIVER:
        return "no headless Chromium here (apt-get install chromium chromium-driver)"
    return ""


@pytest.fixture(scope="module")
def browser():
    reason = _browser_skip_reason()
    if reason:
        pytest.skip(reason)
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--window-size=1400,1000"):
        opts.add_argument(a)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)  # the system driver, no download
    yield driver
    driver.quit()


def _open(driver, page: Path) -> float:
    t0 = time.perf_counter()
    driver.get(page.resolve().as_uri())
    driver.execute_script("return window.ltplanViewer.state()")  # ready: the viewer's script ran
    return time.perf_counter() - t0


def _js_errors(driver) -> list:
    page_errors = driver.execute_script("return window.ltplanErrors || ['no error collector']")
    console = [e["message"] for e in driver.get_log("browser") if e["level"] == "SEVERE"]
    return page_errors + console


def test_page_loads_without_errors_and_the_slider_moves_the_vehicles(browser, paper_runs, tmp_path):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    page = write_viewer(paper_runs, tmp_path / "paper.html")
    load_s = _open(browser, page)
    assert _js_errors(browser) == []
    assert load_s < 2.0, f"the page took {load_s:.2f} s to open"
    before = browser.execute_script("return window.ltplanViewer.state()")
    assert before["index"] == 0 and before["n_times"] == 200 and len(before["egos"]) == 3
    # move the slider as a user would: click at 60 % of its width (offsets count from its centre)
    slider = browser.find_element(By.ID, "slider")
    width = slider.size["width"]
    ActionChains(browser).move_to_element_with_offset(slider, int(0.1 * width), 0).click().perform()
    after = browser.execute_script("return window.ltplanViewer.state()")
    assert 90 <= after["index"] <= 150, after["index"]
    # the drawn egos are the CSV rows at the slider's step
    for ego, csv in zip(after["egos"], paper_runs):
        cols = read_csv(csv)
        k = ego["step"]
        assert k == after["index"]
        assert ego["x"] == pytest.approx(cols["x"][k], abs=1e-3)
        assert ego["y"] == pytest.approx(cols["y"][k], abs=1e-3)
        assert ego["plan_nodes"] == 26
    moved = [a["x"] - b["x"] for a, b in zip(after["egos"], before["egos"])]
    assert min(moved) > 100.0  # about 20 m/s for about 6 s
    # the space bar plays
    browser.find_element(By.TAG_NAME, "body").send_keys(" ")
    time.sleep(0.6)
    playing = browser.execute_script("return window.ltplanViewer.state()")
    assert playing["playing"] and playing["t"] > after["t"] + 0.2
    play_button = browser.find_element(By.ID, "play")
    play_button.click()  # pause
    assert not browser.execute_script("return window.ltplanViewer.state().playing")
    play_button.send_keys(" ")  # space on the focused button toggles once, not twice
    assert browser.execute_script("return window.ltplanViewer.state().playing")
    browser.execute_script("window.ltplanViewer.pause(); window.ltplanViewer.setIndex(95)")
    assert _js_errors(browser) == []
    shot = tmp_path / "viewer.png"
    assert browser.save_screenshot(str(shot))
    from PIL import Image

    with Image.open(shot) as im:
        pixels = np.asarray(im.convert("RGB"), dtype=float)
    assert pixels.shape[1] >= 1000 and pixels.std() > 20  # something is drawn


def test_page_without_side_files_runs_in_the_browser(browser, short_runs, tmp_path):
    plain = tmp_path / "plain.csv"
    shutil.copy(short_runs[0], plain)
    page = write_viewer([plain, short_runs[1]], tmp_path / "mixed.html")
    _open(browser, page)
    browser.execute_script("window.ltplanViewer.setIndex(30)")
    state = browser.execute_script("return window.ltplanViewer.state()")
    assert _js_errors(browser) == []
    assert [e["plan_nodes"] for e in state["egos"]] == [0, 11]
    assert state["egos"][0]["x"] == pytest.approx(read_csv(plain)["x"][30], abs=1e-3)


def test_view_through_the_ltplan_cli(short_runs, tmp_path, capsys):
    """As registered in ltplan.cli (one entry of SUBCOMMANDS): bad input is one line, exit 2."""
    from ltplan import cli

    assert "view" in cli.SUBCOMMANDS
    out = tmp_path / "cli.html"
    assert cli.main(["view", *map(str, short_runs), "--out", str(out)]) == 0
    assert len(embedded(out.read_text())["runs"]) == 2
    curve = make_run(tmp_path, "curve", "particle", 3.0, s0=60.0)
    capsys.readouterr()
    assert cli.main(["view", str(short_runs[0]), str(curve)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ltplan: error: curve_particle.csv: road: is a different road")
    assert cli.main(["view", str(short_runs[0]), "--video", str(tmp_path / "x.webm")]) == 2
    assert "--video" in capsys.readouterr().err


def test_paper_viewers_group_the_experiments(short_runs, tmp_path):
    from types import SimpleNamespace as NS

    from ltplan.viewer.paper import write_paper_viewers

    for p in short_runs:
        for f in (p, plans_path(p), p.with_name(f"{p.stem}_summary.json")):
            shutil.copy(f, tmp_path / f.name)
    (tmp_path / "empty.csv").write_text(short_runs[0].read_text().splitlines()[0] + "\n")  # interrupted at once
    a, b = (p.name for p in short_runs)
    res = NS(out_dir=tmp_path,
             runs=[NS(experiment="exp2", label="particle", csv=a), NS(experiment="exp2", label="new 0.95 h_cg", csv=b),
                   NS(experiment="exp2", label="kinematic", csv="empty.csv"),
                   NS(experiment="exp3", label="particle", csv="missing.csv")],
             closed_loop=[NS(horizon=13, planner_label="new", cg_factor=1.05, csv=b),
                          NS(horizon=13, planner_label="particle", cg_factor=1.05, csv=a)])
    written = write_paper_viewers(res)
    assert [p.name for _, p in written] == ["viewer_exp2.html", "viewer_exp5_N13.html"]
    exp2 = embedded(written[0][1].read_text())
    assert [r["name"] for r in exp2["runs"]] == ["particle", "new 0.95 h_cg"]
    assert exp2["title"] == written[0][0] and "Experiment 2" in exp2["title"]
    assert [r["name"] for r in embedded(written[1][1].read_text())["runs"]] == ["new 1.05 h_cg", "particle 1.05 h_cg"]
