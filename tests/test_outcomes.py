"""Outcomes and a summary that tell the truth (issue #12, items 5 and 6): a collision ends the run,
contact and clearance between the logged steps, road bounds on the body's corners, the road's end,
a forced-slow run says so, and a planner that can only crawl into a blocked road stops."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import math
import tomllib

import numpy as np
import pytest

import ltplan
import ltplan.suite
from ltplan.cli import main
from ltplan.footprint_check import FootprintCheck
from ltplan.obstacles import Obstacle, footprint, rectangle_clearance
from ltplan.planner import FALLBACK_EMERGENCY
from ltplan.road import SegmentRoad, StraightRoad
from ltplan.runner import summarise
from ltplan.scenario import parse_scenario, scenario_path
from ltplan.simulation import (OUTCOME_COLLISION, OUTCOME_ROAD_END, OUTCOME_STOPPED, V_CRAWL_MPS, CRAWL_LIMIT_S,
                               simulate)

PAPER_TEXT = scenario_path("paper").read_text(encoding="utf-8")

# a wall of cars across the whole road rushing at the ego at 40 m/s from 70 m: 1.2 s to contact,
# while braking from 20 m/s takes ~2.5 s -- a collision no planner can avoid
RUSH_TEXT = PAPER_TEXT.split("[[obstacle]]")[0].replace('name = "paper"', 'name = "rush"').replace(
    "horizon = 25", "horizon = 10\nmax_cpu_time_s = 0.3").replace('model = "new"', 'model = "particle"') + (
    '\n[[obstacle]]\nname = "wall"\ns0_m = 70.0\ny0_m = 1.75\nv_t_mps = -40.0\nlength_m = 4.8\nwidth_m = 7.0\n')


def _rush():
    return parse_scenario(tomllib.loads(RUSH_TEXT), "rush.toml")


def test_collision_ends_the_run_with_its_outcome_and_summary_flag():
    sc = _rush()
    log = simulate(sc)
    assert log.outcome == OUTCOME_COLLISION and log.collided
    assert log.first_contact_s is not None and log.first_contact_s < 2.0
    # the run ends at the first logged state at or after the contact, not at its duration
    assert log.n_steps < sc.duration_s / sc.planner.ts_s
    assert log.first_contact_s <= log.rows[-1]["t"] + 1e-9 < log.first_contact_s + sc.planner.ts_s
    assert log.rows[-1]["clearance_0"] == 0.0  # the log shows the contact
    sm = summarise(log, sc, sc.vehicle)
    assert sm["collision"] is True and sm["outcome"] == "collision" and sm["min_clearance_m"][0] == 0.0
    assert sm["first_contact_s"] == pytest.approx(log.first_contact_s)


def test_ltplan_run_exits_1_on_a_collision(tmp_path):
    path = tmp_path / "rush.toml"
    path.write_text(RUSH_TEXT, encoding="utf-8")
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(["run", str(path), "--no-plots", "--out", str(tmp_path / "out")])
    assert status == 1, out.getvalue() + err.getvalue()
    assert "outcome: collision" in out.getvalue() and "collision: YES (first contact at t =" in out.getvalue()
    sm = json.loads((tmp_path / "out" / "rush_particle_N10_suv_summary.json").read_text())
    assert sm["collision"] is True and sm["outcome"] == "collision"


def _brute_clearance(road, pose_a, pose_b, obstacle: Obstacle, t0, dt, n=2000) -> float:
    """Least footprint distance over ``n`` instants (the slow, obvious way)."""
    best = math.inf
    for f in np.linspace(0.0, 1.0, n + 1):
        s, y, psi = (1 - f) * np.asarray(pose_a) + f * np.asarray(pose_b)
        so, yo = obstacle.predict(t0 + f * dt)
        best = min(best, rectangle_clearance(footprint(s, y, 4.8, 1.9, road, psi),
                                             footprint(so, yo, obstacle.length_m, obstacle.width_m, road)))
    return best


def test_contact_between_logged_steps_is_found():
    """At 100 m/s the body jumps 10 m per step: a 0.5 m long object between the logged poses is hit
    only between them."""
    road = StraightRoad(200.0)
    post = Obstacle("post", 0.5, 0.5, s0_m=55.0, y0_m=0.0)
    check = FootprintCheck(road, 4.8, 1.9, [post], -1.75, 5.25)
    for k, s in enumerate((40.0, 50.0)):  # the logged instants alone: clear
        check_k = FootprintCheck(road, 4.8, 1.9, [post], -1.75, 5.25)
        check_k.add(0.1 * k, 0.1, (s, 0.0, 0.0))
        assert check_k.min_clearance_m[0] > 2.0
    check.add(0.0, 0.1, (40.0, 0.0, 0.0), (50.0, 0.0, 0.0))
    check.add(0.1, 0.1, (50.0, 0.0, 0.0), (60.0, 0.0, 0.0))
    assert check.collided and check.min_clearance_m[0] == 0.0
    assert 0.1 < check.first_contact_s < 0.2  # front reaches 54.75 m when the centre is at 52.35 m


@pytest.mark.parametrize("pose_a, pose_b, obstacle", [
    ((0.0, 0.6, 0.05), (3.0, 0.0, 0.0), Obstacle("beside", 4.8, 1.9, 6.0, 3.0, v_t_mps=-12.0)),
    ((10.0, 1.0, 0.1), (10.5, 1.2, 0.1), Obstacle("crossing", 4.0, 1.8, 17.0, -3.0, v_n_mps=28.0)),
])
def test_continuous_clearance_matches_a_brute_force_grid(pose_a, pose_b, obstacle):
    road = SegmentRoad.curve(120.0, 80.0, 5.0, 20.0)
    check = FootprintCheck(road, 4.8, 1.9, [obstacle], -1.75, 5.25, substeps=200)
    check.add(0.0, 0.3, pose_a, pose_b)
    brute = _brute_clearance(road, pose_a, pose_b, obstacle, 0.0, 0.3)
    assert check.min_clearance_m[0] == pytest.approx(brute, abs=0.01)
    ends = min(_brute_clearance(road, p, p, obstacle, t, 0.0, n=1) for p, t in ((pose_a, 0.0), (pose_b, 0.3)))
    assert check.min_clearance_m[0] < ends  # the minimum lies between the ends here


def test_road_margin_is_of_the_corners_not_the_centre():
    road = StraightRoad(100.0)
    at_bound = FootprintCheck(road, 4.8, 1.9, (), -1.75, 5.25)
    at_bound.add(0.0, 0.0, (20.0, 5.25 - 0.95, 0.0))  # centre on the centre's bound: corners on the edge
    assert at_bound.min_road_margin_m == pytest.approx(0.0, abs=1e-9)
    yawed = FootprintCheck(road, 4.8, 1.9, (), -1.75, 5.25)
    yawed.add(0.0, 0.0, (20.0, 5.25 - 0.95, 0.1))  # the same centre, yawed 0.1 rad to the left
    # the front-left corner: 2.4 sin(0.1) + 0.95 cos(0.1) - 0.95 outside
    assert yawed.min_road_margin_m == pytest.approx(-(2.4 * math.sin(0.1) + 0.95 * math.cos(0.1) - 0.95), abs=1e-6)


def test_a_run_stops_at_the_road_end(tmp_path):
    sc = dataclasses.replace(ltplan.load_scenario("paper"), duration_s=300.0, ego_s0_m=740.0,
                             obstacles=()).with_planner(model="particle", horizon=10, max_obstacles=0)
    log = simulate(sc)
    assert log.outcome == OUTCOME_ROAD_END
    s_last = log.rows[-1]["s"]
    assert s_last + 2.4 < 800.0 <= s_last + 2.4 + 20.0 * 0.1 + 1e-6  # the front reached the end in the last step
    assert log.n_steps == pytest.approx((800.0 - 2.4 - 740.0) / 2.0, abs=1.0)


def test_ltplan_run_with_a_long_duration_ends_at_the_road_end(tmp_path):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(["run", "curve", "--planner", "particle", "--horizon", "10", "--duration", "300",
                       "--no-plots", "--out", str(tmp_path)])
    assert status == 0, out.getvalue() + err.getvalue()
    sm = json.loads((tmp_path / "curve_particle_N10_suv_summary.json").read_text())
    assert sm["outcome"] == "end of road" and sm["final_s_m"] <= sm["road_length_m"]
    assert "outcome: end of road" in out.getvalue()


WALL_TEXT = PAPER_TEXT.split("[[obstacle]]")[0].replace('name = "paper"', 'name = "wall"') + "".join(
    f'\n[[obstacle]]\nname = "wall {i}"\ns0_m = 120.0\ny0_m = {y}\nlength_m = 4.8\nwidth_m = 1.9\n'
    for i, y in enumerate((0.0, 1.75, 3.5)))


@pytest.fixture(scope="module")
def wall_logs():
    sc = parse_scenario(tomllib.loads(WALL_TEXT), "wall.toml")
    return {m: (simulate(sc.with_planner(model=m)), sc.with_planner(model=m)) for m in ("particle", "kinematic")}


@pytest.mark.parametrize("model", ["particle", "kinematic"])
def test_blocked_road_ends_in_a_stop_not_a_crawl(wall_logs, model):
    log, sc = wall_logs[model]
    assert log.outcome == OUTCOME_STOPPED and not log.collided
    v, t = log.column("speed"), log.column("t")
    crawling = t[v < V_CRAWL_MPS]
    # below the crawl speed for at most CRAWL_LIMIT_S and the braking to rest after it
    assert crawling.size == 0 or t[-1] - crawling[0] <= CRAWL_LIMIT_S + 0.3
    assert log.rows[-1]["fallback"] == FALLBACK_EMERGENCY and v[-1] < 1.5  # at rest within the next step


def test_a_planner_crawling_sideways_into_a_blocked_road_is_stopped():
    """The particle planner at the NLP's speed floor plans a way out at the end of its horizon
    and crawls sideways along the wall of cars; after CRAWL_LIMIT_S the run brakes it to a stop.
    The crawl stop on its own: the blocked-road braking (on by default) stops it before it crawls.
    Without the passing restart: here it is tried at every braking step (about 60 second solves,
    three quarters of the run's time) and gives the same run (within 1e-5 m and m/s, the crawl
    stop at 8.4 s either way)."""
    sc = ltplan.load_scenario(str(ltplan.suite.suite_dir() / "blocked_road.toml")).with_planner(
        model="particle", blocked_road_stop=False, passing_restart=False)
    log = simulate(sc)
    assert log.outcome == OUTCOME_STOPPED and not log.collided and log.crawl_stop_s is not None
    t, v = log.column("t"), log.column("speed")
    assert t[-1] - t[v < V_CRAWL_MPS][0] <= CRAWL_LIMIT_S + 0.3
    assert all(r["fallback"] == FALLBACK_EMERGENCY for r in log.rows if r["t"] >= log.crawl_stop_s - 1e-9)


@pytest.mark.parametrize("model", ["particle", "kinematic"])
def test_a_forced_slow_run_says_so_in_the_summary(wall_logs, model):
    log, sc = wall_logs[model]
    sm = summarise(log, sc, sc.vehicle)
    v = log.column("speed")
    assert sm["min_speed_mps"] == pytest.approx(v.min())
    assert sm["min_speed_fraction_of_reference"] == pytest.approx(v.min() / 20.0)
    assert sm["time_below_half_reference_s"] == pytest.approx(0.1 * np.count_nonzero(v < 10.0))
    assert sm["time_below_half_reference_s"] > 1.0
    assert any(w.startswith("speed forced down to") for w in sm["warnings"])


def test_a_clean_run_has_no_warnings():
    sc = dataclasses.replace(ltplan.load_scenario("paper"), duration_s=2.0).with_planner(model="particle",
                                                                                         horizon=10)
    log = simulate(sc)
    sm = summarise(log, sc, sc.vehicle)
    assert sm["outcome"] == "completed" and sm["warnings"] == [] and sm["time_below_half_reference_s"] == 0
    # the continuous-time clearance is never above the one at the logged steps
    assert all(c <= a + 1e-12 for c, a in zip(sm["min_clearance_m"], sm["min_clearance_at_steps_m"]))
    assert sm["within_road"] and sm["min_road_margin_m"] > 0
