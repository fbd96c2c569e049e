"""Scenario files: the built-ins carry the numbers of docs/model.md §5.0, bad files give one clear
InputError naming the file and the field, and a spline road ("points") loads and runs."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from ltplan.errors import InputError
from ltplan.road import SegmentRoad, SplineRoad, StraightRoad
from ltplan.scenario import load_scenario, scenario_path
from ltplan.simulation import simulate
from ltplan.vehicle import G

PAPER_TEXT = scenario_path("paper").read_text(encoding="utf-8")


# ------------------------------------------------------------------------------------------
# built-in scenarios
# ------------------------------------------------------------------------------------------

def test_paper_scenario_has_the_experiments_numbers(suv):
    sc = load_scenario("paper")
    assert sc.name == "paper"
    assert isinstance(sc.road, StraightRoad)
    s = np.linspace(0.0, 500.0, 51)
    assert np.all(sc.road.kappa(s) == 0.0)
    assert sc.road.length_m >= 450.0  # long enough for the ~400 m run
    assert (sc.y_right_edge_m, sc.y_left_edge_m, sc.y_ref_m) == (-1.75, 5.25, 0.0)
    assert (sc.ego_s0_m, sc.ego_y0_m, sc.ego_speed_mps, sc.v_ref_mps) == (0.0, 0.0, 20.0, 20.0)
    assert sc.duration_s == pytest.approx(20.0)
    assert sc.vehicle.name == "suv" and sc.vehicle_spec == "suv" and sc.cg_height_factor == 1.0
    assert sc.planner.ts_s == pytest.approx(0.1)
    assert sc.planner.y_buffer_m == pytest.approx(0.15)
    assert len(sc.obstacles) == 2
    static, oncoming = sc.obstacles
    assert (static.s0_m, static.y0_m, static.length_m, static.width_m) == (180.0, 0.0, 4.8, 1.9)
    assert (static.v_t_mps, static.v_n_mps, static.a_t_mps2, static.a_n_mps2) == (0.0, 0.0, 0.0, 0.0)
    assert (oncoming.s0_m, oncoming.y0_m, oncoming.length_m, oncoming.width_m) == (400.0, 3.5, 4.8, 1.9)
    assert (oncoming.v_t_mps, oncoming.v_n_mps, oncoming.a_t_mps2, oncoming.a_n_mps2) == (-15.0, 0.0, 0.0, 0.0)
    # the ego (4.8 m x 1.9 m SUV) keeps half its width inside the edges (8j)
    assert (suv.length_m, suv.width_m) == (4.8, 1.9)
    assert sc.ego_bounds(suv.width_m) == pytest.approx((-1.75 + 0.95, 5.25 - 0.95))
    sc.check_start()


def test_curve_scenario_loads(suv):
    sc = load_scenario("curve")
    assert isinstance(sc.road, SegmentRoad)
    assert sc.road.kappa_max_abs == pytest.approx(1 / 150.0)
    assert sc.road.kappa(30.0) == pytest.approx(0.0)          # lead-in straight
    assert sc.road.kappa(60.0 + 100.0) == pytest.approx(1 / 150.0)  # on the left arc
    assert (sc.y_right_edge_m, sc.y_left_edge_m) == (-1.75, 5.25)
    assert sc.ego_speed_mps == 20.0 and sc.v_ref_mps == 20.0
    (car,) = sc.obstacles
    assert (car.s0_m, car.y0_m, car.v_t_mps) == (160.0, 0.0, 0.0)
    sc.check_start()


def test_planner_has_one_obstacle_slot_per_obstacle(suv, tmp_path):
    """The scenario sizes the NLP's obstacle slots to its obstacles: no switched-off ellipse rows."""
    assert load_scenario("paper").planner.max_obstacles == 2
    assert load_scenario("curve").planner.max_obstacles == 1
    text = PAPER_TEXT[: PAPER_TEXT.index("[[obstacle]]")].replace("duration_s = 20.0", "duration_s = 0.3")
    path = tmp_path / "empty.toml"
    path.write_text(text, encoding="utf-8")
    sc = load_scenario(path)
    assert sc.obstacles == () and sc.planner.max_obstacles == 0
    log = simulate(sc.with_planner(model="kinematic", horizon=10))  # an NLP without ellipse rows
    assert log.n_steps == 3 and log.n_failed == 0


def test_unknown_built_in_name():
    with pytest.raises(InputError, match="unknown scenario"):
        load_scenario("papr")


def test_missing_file_names_it(tmp_path):
    with pytest.raises(InputError, match="file not found"):
        load_scenario(tmp_path / "nope.toml")


# ------------------------------------------------------------------------------------------
# bad scenario files: (mutation of paper.toml, expected fragments of the message)
# ------------------------------------------------------------------------------------------

def _sub(pattern: str, repl: str):
    """A mutation replacing exactly one match of ``pattern`` (multi-line regex)."""
    def mutate(text: str) -> str:
        new, n = re.subn(pattern, repl, text, count=1, flags=re.MULTILINE)
        assert n == 1, f"mutation {pattern!r} did not apply"
        return new
    return mutate


EGO_Y0 = r"^y0_m = 0\.0(?=\nspeed_mps)"          # the ego's y0 (not an obstacle's)
STATIC_S0 = r"^s0_m = 180\.0"

# (id, mutation, expected fragments, raised by the start check: a scenario checks its start when made)
BAD_FILES = [
    ("typo-ego-speed", _sub(r"^speed_mps = 20\.0", "sped_mps = 20.0"),
     ["ego.sped_mps", "unknown key", "did you mean 'speed_mps'"], False),
    ("typo-table", _sub(r"^\[planner\]", "[planer]"),
     ["planer", "unknown key", "did you mean 'planner'"], False),
    ("typo-obstacle-key", _sub(r"^width_m = 1\.9", "widht_m = 1.9"),
     ["obstacle[0].widht_m", "unknown key", "did you mean 'width_m'"], False),
    ("typo-planner-key", _sub(r"^horizon = 25", "horizn = 25"),
     ["planner.horizn", "unknown key", "did you mean 'horizon'"], False),
    ("missing-right-edge", _sub(r"^right_edge_m = .*\n", ""),
     ["road.right_edge_m", "missing required field"], False),
    ("missing-ego-table", _sub(r"^\[ego\]", "[vehicle_extra]"),
     ["vehicle_extra", "unknown key"], False),
    ("missing-obstacle-length", _sub(r"^length_m = 4\.8\n", ""),
     ["obstacle[0].length_m", "missing required field"], False),
    ("wrong-type-duration", _sub(r"^duration_s = 20\.0", 'duration_s = "20"'),
     ["scenario.duration_s", "must be a number"], False),
    ("wrong-type-horizon", _sub(r"^horizon = 25", "horizon = 25.0"),
     ["planner.horizon", "must be an integer"], False),
    ("wrong-type-name", _sub(r'^name = "paper"', "name = 3"),
     ["scenario.name", "must be a string"], False),
    ("negative-duration", _sub(r"^duration_s = 20\.0", "duration_s = -5.0"),
     ["scenario.duration_s = -5", "must be positive"], False),
    ("horizon-0", _sub(r"^horizon = 25", "horizon = 0"),
     ["planner.horizon = 0", "must be >= 1"], False),
    ("horizon-500", _sub(r"^horizon = 25", "horizon = 500"),
     ["planner.horizon = 500", "must be an integer from 1 to 200"], False),
    ("ts-0", _sub(r"^ts_s = 0\.1", "ts_s = 0.0"),
     ["planner.ts_s = 0", "must be positive"], False),
    ("left-below-right", _sub(r"^left_edge_m = 5\.25", "left_edge_m = -3.0"),
     ["road.left_edge_m = -3", "must exceed right_edge_m"], False),
    ("lane-centre-off-road", _sub(r"^lane_centre_m = 0\.0", "lane_centre_m = 9.0"),
     ["road.lane_centre_m = 9", "between the road edges"], False),
    ("unknown-planner", _sub(r'^model = "new"', 'model = "quantum"'),
     ["planner.model = 'quantum'", "unknown planner"], False),
    ("unknown-road-kind", _sub(r'^kind = "straight"', 'kind = "zigzag"'),
     ["road.kind = 'zigzag'", "must be one of"], False),
    ("key-of-other-road-kind", _sub(r"^length_m = 800\.0", "length_m = 800.0\nradius_m = 100.0"),
     ["road.radius_m", "unknown key"], False),
    ("negative-speed", _sub(r"^speed_mps = 20\.0", "speed_mps = -20.0"),
     ["ego.speed_mps = -20", "must be positive"], False),
    ("malformed-toml", _sub(r"^duration_s = 20\.0", "duration_s = = 20"),
     ["malformed TOML"], False),
    ("obstacle-overlaps-start", _sub(STATIC_S0, "s0_m = 2.0"),
     ["obstacle[0]", "static car", "overlaps the ego's start"], True),
    ("ego-outside-road", _sub(EGO_Y0, "y0_m = 6.0"),
     ["ego.y0_m = 6", "outside the road"], True),
    ("ego-half-off-road", _sub(EGO_Y0, "y0_m = -1.5"),
     ["ego.y0_m = -1.5", "outside the road"], True),
]


@pytest.mark.parametrize("mutate, fragments, at_start", [c[1:] for c in BAD_FILES],
                         ids=[c[0] for c in BAD_FILES])
def test_bad_scenario_file(tmp_path, suv, mutate, fragments, at_start):
    path = tmp_path / "bad_scenario.toml"
    path.write_text(mutate(PAPER_TEXT), encoding="utf-8")
    with pytest.raises(InputError) as info:
        load_scenario(path)
    if at_start:  # the start check's message: the file's field after a valid parse
        assert "outside the road" in info.value.message or "overlaps" in info.value.message
    msg = info.value.message
    assert msg.startswith("bad_scenario.toml: "), msg
    for fragment in fragments:
        assert fragment in msg, f"{fragment!r} not in {msg!r}"
    assert "\n" not in msg


def test_planner_behaviour_switches_load_and_a_bad_one_is_named(tmp_path):
    """blocked_road_stop and passing_restart in [planner]: read (default on), and a non-boolean
    value is rejected naming the key."""
    assert load_scenario("paper").planner.blocked_road_stop and load_scenario("paper").planner.passing_restart
    path = tmp_path / "switches.toml"
    path.write_text(PAPER_TEXT.replace("[planner]\n", "[planner]\nblocked_road_stop = false\npassing_restart = false\n", 1),
                    encoding="utf-8")
    planner = load_scenario(path).planner
    assert planner.blocked_road_stop is False and planner.passing_restart is False
    path.write_text(PAPER_TEXT.replace("[planner]\n", "[planner]\npassing_restart = 1\n", 1), encoding="utf-8")
    with pytest.raises(InputError, match="planner.passing_restart"):
        load_scenario(path)


def test_unmutated_paper_text_loads(tmp_path):
    """The table above starts from a valid file: without a mutation it loads and starts."""
    path = tmp_path / "good.toml"
    path.write_text(PAPER_TEXT, encoding="utf-8")
    sc = load_scenario(path)
    assert sc.source == "good.toml" and len(sc.obstacles) == 2


def test_a_scenario_made_in_code_checks_its_start(suv):
    """No Scenario with an impossible start exists, so nothing can be run or written from one."""
    sc = load_scenario("paper")
    with pytest.raises(InputError, match="outside the road"):
        dataclasses.replace(sc, ego_y0_m=6.0)
    with pytest.raises(InputError, match="overlaps the ego's start"):
        dataclasses.replace(sc, obstacles=(dataclasses.replace(sc.obstacles[0], s0_m=3.0),))
    with pytest.raises(InputError, match="narrower than the vehicle"):
        dataclasses.replace(sc, y_right_edge_m=-0.9, y_left_edge_m=0.9, ego_y0_m=0.0)


# ------------------------------------------------------------------------------------------
# spline road
# ------------------------------------------------------------------------------------------

X_PTS = np.arange(0.0, 481.0, 20.0)
Y_PTS = 15.0 * np.sin(X_PTS / 80.0)


def _spline_text(xs=X_PTS, ys=Y_PTS) -> str:
    fmt = lambda a: "[" + ", ".join(f"{v:.4f}" for v in a) + "]"  # noqa: E731
    return f"""
[scenario]
name = "spline"
duration_s = 1.5

[road]
kind = "points"
x_m = {fmt(xs)}
y_m = {fmt(ys)}
lane_centre_m = 0.0
right_edge_m = -1.75
left_edge_m = 5.25

[ego]
speed_mps = 20.0

[planner]
model = "particle"
horizon = 13

[[obstacle]]
name = "far car"
s0_m = 300.0
y0_m = 0.0
length_m = 4.8
width_m = 1.9
"""


def test_spline_road_scenario_loads_and_runs(tmp_path, suv):
    path = tmp_path / "spline.toml"
    path.write_text(_spline_text(), encoding="utf-8")
    sc = load_scenario(path)
    assert isinstance(sc.road, SplineRoad)
    # arc length of y = 15 sin(x/80) over 0..480 m: integral of sqrt(1 + y'^2) dx = 484.0047 m
    # (the spline interpolates the 25 points, so it is close to the sine)
    assert sc.road.length_m == pytest.approx(484.0047, abs=0.05)
    assert sc.road.kappa_max_abs == pytest.approx(15.0 / 80.0**2, rel=0.15)
    assert sc.road.point(0.0)[0] == pytest.approx(0.0, abs=1e-6)
    sc.check_start()
    log = simulate(sc)
    assert log.n_steps == 15
    assert log.n_failed == 0, f"{log.n_failed} non-converged steps"
    s = log.column("s")
    assert np.all(np.diff(s) > 1.9) and s[-1] == pytest.approx(14 * 0.1 * 20.0, abs=0.5)
    assert np.abs(log.column("y_e")).max() < 0.1  # follows the curved lane centre
    assert np.abs(log.column("speed") - 20.0).max() < 0.2
    # the ego follows the curve in Cartesian terms: on y = 15 sin(x/80), heading = its tangent angle
    x, y = log.column("x"), log.column("y")
    assert x[-1] > 25.0
    assert np.abs(y - 15.0 * np.sin(x / 80.0)).max() < 0.1
    assert np.abs(log.column("heading") - np.arctan(15.0 / 80.0 * np.cos(x / 80.0))).max() < 0.005
    assert np.abs(log.column("a_y")).max() < 0.3 * G


@pytest.mark.parametrize("xs, ys, fragment", [
    (X_PTS[:3], Y_PTS[:3], "road.x_m"),
    (X_PTS, Y_PTS[:-1], "road.y_m"),
], ids=["too-few-points", "length-mismatch"])
def test_bad_spline_points_name_the_file_keys(tmp_path, xs, ys, fragment):
    path = tmp_path / "spline.toml"
    path.write_text(_spline_text(xs, ys), encoding="utf-8")
    with pytest.raises(InputError) as info:
        load_scenario(path)
    assert info.value.message.startswith("spline.toml: " + fragment), info.value.message
