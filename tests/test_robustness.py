"""Robustness: bad input, failing solves, infeasible scenarios, numerics and interrupted runs.

1. Bad input through the CLI: one table of bad vehicle, .tir and scenario files and options, each
   ending as ONE stderr line naming file, field and reason, exit status 2, no traceback.
2. Failing solves: shifted previous plan, then the emergency plan after ``max_fallback_steps``
   consecutive failures (warm start reset), then recovery; the emergency plan for all planners.
3. Infeasible scenario: a wall of cars across the road ends in a stop before it, outcome
   ``stopped: no collision-free plan``.
4. Numerics: no non-finite state is ever simulated; slips defined at standstill; wheel lift.
5. Interrupted runs: SIGTERM (like Ctrl-C) keeps the CSV rows so far and says where.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import math
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

import ltplan
from ltplan.cli import main
from ltplan.csvlog import read_csv
from ltplan.models.eight_dof import initial_state
from ltplan.problem import Plan
from ltplan.solvers.ipopt import ipopt_options
from ltplan.planner import FALLBACK_EMERGENCY, FALLBACK_NONE, FALLBACK_SHIFTED, Planner
from ltplan.runner import summarise
from ltplan.scenario import load_scenario, parse_scenario, scenario_path
from ltplan.simulation import OwnModelPlant, simulate
from ltplan.tires import preset_tyre_path
from ltplan.vehicle import G, preset_path

SRC = Path(ltplan.__file__).resolve().parent.parent
SUV_TEXT = preset_path("suv").read_text(encoding="utf-8")
TIR_TEXT = preset_tyre_path("passenger_car").read_text(encoding="utf-8")
PAPER_TEXT = scenario_path("paper").read_text(encoding="utf-8")
PLANNERS = ("particle", "kinematic", "new")


def _replace(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


# ==============================================================================================
# 1. bad input: one table, driven through ltplan.cli.main
# ==============================================================================================

def _vehicle(old: str = "", new: str = "", *more: str, tir: str | None = None) -> callable:
    """A maker of a vehicle file (the SUV with ``old`` -> ``new``, and further old, new pairs)
    next to its tyre file."""
    def make(tmp: Path) -> Path:
        path = tmp / "car.toml"
        text = SUV_TEXT
        for a, b in zip((old, *more[::2]), (new, *more[1::2])):
            text = _replace(text, a, b) if a else text
        path.write_text(text, encoding="utf-8")
        (tmp / "passenger_car.tir").write_text(TIR_TEXT, encoding="utf-8")
        if tir is not None:
            (tmp / "broken.tir").write_text(tir, encoding="utf-8")
        return path
    return make


def _scenario(old: str, new: str) -> callable:
    def make(tmp: Path) -> Path:
        path = tmp / "sc.toml"
        path.write_text(_replace(PAPER_TEXT, old, new), encoding="utf-8")
        return path
    return make


def _raw(name: str, text: str) -> callable:
    def make(tmp: Path) -> Path:
        path = tmp / name
        path.write_text(text, encoding="utf-8")
        return path
    return make


TIR_WITHOUT_PKY1 = "\n".join(line for line in TIR_TEXT.splitlines() if not line.startswith("PKY1"))

# (id, argv with FILE for the made file, file maker or None, fragments of the one error line)
BAD_INPUT = [
    # -- vehicle files (ltplan vehicles FILE) --
    ("veh-malformed-toml", ["vehicles", "FILE"], _raw("car.toml", "[mass\ntotal_kg = 1\n"),
     ["car.toml", "malformed TOML"]),
    ("veh-misspelt-key", ["vehicles", "FILE"], _vehicle("total_kg =", "totl_kg ="),
     ["car.toml", "mass.totl_kg", "unknown key", "did you mean 'total_kg'"]),
    ("veh-unknown-table", ["vehicles", "FILE"], _vehicle("[wheel]", "[wheels]"),
     ["car.toml", "wheels", "unknown key"]),
    ("veh-missing-field", ["vehicles", "FILE"], _vehicle("yaw_kgm2 = 3438.5", ""),
     ["car.toml", "inertia.yaw_kgm2", "missing required field"]),
    ("veh-missing-table", ["vehicles", "FILE"], _vehicle("[limits]", "[vehicle_limits]"),
     ["car.toml", "vehicle_limits", "unknown key"]),
    ("veh-wrong-type", ["vehicles", "FILE"], _vehicle("total_kg = 1860.0", 'total_kg = "heavy"'),
     ["car.toml", "mass.total_kg = 'heavy'", "must be a number, not str"]),
    ("veh-bool", ["vehicles", "FILE"], _vehicle("radius_m = 0.39", "radius_m = true"),
     ["car.toml", "wheel.radius_m = True", "must be a number, not bool"]),
    ("veh-nan", ["vehicles", "FILE"], _vehicle("cg_height_m = 0.67", "cg_height_m = nan"),
     ["car.toml", "geometry.cg_height_m = nan", "must be a finite number"]),
    ("veh-inf", ["vehicles", "FILE"], _vehicle("yaw_kgm2 = 3438.5", "yaw_kgm2 = inf"),
     ["car.toml", "inertia.yaw_kgm2 = inf", "must be a finite number"]),
    ("veh-huge", ["vehicles", "FILE"], _vehicle("max_power_W = 200000.0", "max_power_W = 1e300"),
     ["car.toml", "limits.max_power_W = 1e+300", "implausibly large"]),
    ("veh-negative-mass", ["vehicles", "FILE"], _vehicle("total_kg = 1860.0", "total_kg = -5"),
     ["car.toml: mass.total_kg = -5: must be positive"]),
    ("veh-zero-sprung-mass", ["vehicles", "FILE"], _vehicle("sprung_kg = 1590.0", "sprung_kg = 0.0"),
     ["car.toml", "mass.sprung_kg = 0", "must be positive"]),
    ("veh-zero-inertia", ["vehicles", "FILE"], _vehicle("roll_sprung_kgm2 = 894.4", "roll_sprung_kgm2 = 0.0"),
     ["car.toml", "inertia.roll_sprung_kgm2 = 0", "must be positive"]),
    ("veh-negative-inertia", ["vehicles", "FILE"], _vehicle("yaw_kgm2 = 3438.5", "yaw_kgm2 = -1.0"),
     ["car.toml", "inertia.yaw_kgm2 = -1", "must be positive"]),
    ("veh-zero-length", ["vehicles", "FILE"], _vehicle("length_m = 4.8", "length_m = 0.0"),
     ["car.toml", "geometry.length_m = 0", "must be positive"]),
    ("veh-negative-track", ["vehicles", "FILE"], _vehicle("track_rear_m = 1.60", "track_rear_m = -1.6"),
     ["car.toml", "geometry.track_rear_m = -1.6", "must be positive"]),
    ("veh-cg-below-roll-axis", ["vehicles", "FILE"], _vehicle("cg_height_m = 0.67", "cg_height_m = 0.1"),
     ["car.toml", "geometry.cg_height_m = 0.1", "CG is not above the roll axis"]),
    ("veh-roll-stiffness-too-low", ["vehicles", "FILE"],
     _vehicle("roll_stiffness_front_Nm_per_rad = 87000.0", "roll_stiffness_front_Nm_per_rad = 5000.0",
              "roll_stiffness_rear_Nm_per_rad = 58000.0", "roll_stiffness_rear_Nm_per_rad = 4000.0"),
     ["car.toml", "roll_stiffness", "roll stiffness cannot hold the body"]),
    ("veh-tir-missing-coefficient", ["vehicles", "FILE"],
     _vehicle('file = "passenger_car.tir"', 'file = "broken.tir"', tir=TIR_WITHOUT_PKY1),
     ["broken.tir", "PKY1", "missing required coefficient"]),
    ("veh-no-tyre-file", ["vehicles", "FILE"], _vehicle('file = "passenger_car.tir"', 'file = "nowhere.tir"'),
     ["car.toml", "tyre.file = 'nowhere.tir'", "no such tyre file"]),
    ("veh-unknown-preset", ["vehicles", "lorry"], None, ["'lorry'", "unknown preset"]),
    ("veh-cg-factor-nan", ["vehicles", "suv", "--cg-factor", "nan"], None, ["--cg-factor", "finite"]),
    # -- scenario files (ltplan run FILE) --
    ("sc-malformed-toml", ["run", "FILE"], _scenario("[road]", "[road"), ["sc.toml", "malformed TOML"]),
    ("sc-misspelt-key", ["run", "FILE"], _scenario("\nspeed_mps", "\nsped_mps"),
     ["sc.toml", "ego.sped_mps", "unknown key", "did you mean 'speed_mps'"]),
    ("sc-missing-field", ["run", "FILE"], _scenario("right_edge_m = -1.75", ""),
     ["sc.toml", "road.right_edge_m", "missing required field"]),
    ("sc-wrong-type", ["run", "FILE"], _scenario("horizon = 25", 'horizon = "ten"'),
     ["sc.toml", "planner.horizon = 'ten'", "must be an integer, not str"]),
    ("sc-nan", ["run", "FILE"], _scenario("speed_mps = 20.0", "speed_mps = nan"),
     ["sc.toml", "ego.speed_mps = nan", "must be a finite number"]),
    ("sc-inf", ["run", "FILE"], _scenario("s0_m = 180.0", "s0_m = -inf"),
     ["sc.toml", "obstacle[0].s0_m = -inf", "must be a finite number"]),
    ("sc-zero-obstacle-width", ["run", "FILE"], _scenario("width_m = 1.9", "width_m = 0.0"),
     ["sc.toml", "obstacle[0].width_m = 0", "must be positive"]),
    ("sc-obstacle-overlaps-start", ["run", "FILE"], _scenario("s0_m = 180.0", "s0_m = 1.0"),
     ["sc.toml", "obstacle[0]", "overlaps the ego's start"]),
    ("sc-ego-outside-road", ["run", "FILE"], _scenario("y0_m = 0.0", "y0_m = 10.0"),
     ["sc.toml", "ego.y0_m = 10", "ego starts outside the road"]),
    ("sc-horizon-0", ["run", "FILE"], _scenario("horizon = 25", "horizon = 0"),
     ["sc.toml", "planner.horizon = 0", "must be >= 1"]),
    ("sc-horizon-absurd", ["run", "FILE"], _scenario("ts_s = 0.1", "ts_s = 0.9"),
     ["sc.toml", "planner.horizon = 25", "absurdly long"]),
    ("sc-horizon-huge", ["run", "FILE"], _scenario("horizon = 25", "horizon = 100000"),
     ["sc.toml", "planner.horizon = 100000", "must be an integer from 1 to 200"]),
    ("sc-ts-0", ["run", "FILE"], _scenario("ts_s = 0.1", "ts_s = 0.0"),
     ["sc.toml", "planner.ts_s = 0", "must be positive"]),
    ("sc-unknown-planner", ["run", "FILE"], _scenario('model = "new"', 'model = "quantum"'),
     ["sc.toml", "planner.model = 'quantum'", "unknown planner"]),
    ("sc-unknown-vehicle-preset", ["run", "FILE"], _scenario('preset = "suv"', 'preset = "lorry"'),
     ["sc.toml", "vehicle.preset = 'lorry'", "must be one of suv, sedan, van"]),
    ("sc-unknown-name", ["run", "papr"], None, ["'papr'", "unknown scenario"]),
    # -- command-line options --
    ("opt-unknown-planner", ["run", "paper", "--planner", "quantum"], None,
     ["--planner = 'quantum'", "unknown planner"]),
    ("opt-horizon-0", ["run", "paper", "--horizon", "0"], None, ["--horizon = 0", "from 1 to 200"]),
    ("opt-horizon-absurd", ["run", "paper", "--horizon", "100000"], None, ["--horizon = 100000"]),
    ("opt-duration-0", ["run", "paper", "--duration", "0"], None, ["--duration = 0"]),
    ("opt-unknown-vehicle", ["run", "paper", "--vehicle", "lorry"], None, ["--vehicle = 'lorry'", "unknown preset"]),
    ("opt-bad-vehicle-file", ["run", "paper", "--vehicle", "FILE"], _vehicle("total_kg = 1860.0", "total_kg = -5"),
     ["car.toml: mass.total_kg = -5: must be positive"]),
    ("opt-speed-nan", ["validate", "--speed", "nan"], None, ["--speed", "finite"]),
    ("opt-unknown-option", ["run", "paper", "--warp-drive"], None, ["--warp-drive"]),
]


@pytest.mark.parametrize("argv, make, fragments", [c[1:] for c in BAD_INPUT], ids=[c[0] for c in BAD_INPUT])
def test_bad_input_is_one_line_with_exit_status_2(tmp_path, capsys, argv, make, fragments):
    path = make(tmp_path) if make else None
    argv = [str(path) if a == "FILE" else a for a in argv]
    out_dir = tmp_path / "never"
    if argv[0] in ("run", "validate"):
        argv += ["--out", str(out_dir)]
    status = main(argv)
    out, err = capsys.readouterr()
    assert status == 2, (status, out, err)
    assert "Traceback" not in out + err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("ltplan: error: "), lines[0]
    for fragment in fragments:
        assert fragment in lines[0], f"{fragment!r} not in {lines[0]!r}"
    assert not out_dir.exists()  # checked before anything is written


# ==============================================================================================
# 2. failing solves: shifted plan -> emergency plan -> recovery
# ==============================================================================================

def _straight(model: str, duration: float = 3.0, **changes):
    sc = dataclasses.replace(load_scenario("paper"), obstacles=(), duration_s=duration, **changes)
    return sc.with_planner(model=model, horizon=13)


def test_each_step_has_a_cpu_time_limit(suv):
    sc = _straight("particle").with_solver(max_cpu_time_s=0.25)
    assert ipopt_options(Planner(suv, sc.planner, sc.solver).options)["max_cpu_time"] == 0.25


def test_failure_chain_shifted_then_emergency_then_recovery(suv, monkeypatch):
    sc = _straight("particle", duration=3.0)
    planner = Planner(suv, sc.planner, max_fallback_steps=3)
    original = planner.backend.solve
    calls: list[dict] = []

    def failing(*args, **kwargs):
        k = len(calls)
        duals = args[4] if len(args) > 4 else kwargs.get("duals")
        calls.append({"duals": duals is not None, "prev": planner._prev is not None})
        if k == 5:
            raise RuntimeError("Error in Function::call for 'planner' [IpoptInterface] at .../casadi")
        plan, raw = original(*args, **kwargs)
        if k == 6:  # "success" with a NaN: must not be used
            plan.states[3, 0] = math.nan
            return plan, raw
        if k in (7, 8, 9, 10):
            status = "Maximum_CpuTime_Exceeded" if k % 2 else "Maximum_Iterations_Exceeded"
            return Plan(False, status, 200, 0.2, math.nan, plan.states + 3.0, plan.inputs * 0 + 0.7), raw
        return plan, raw

    monkeypatch.setattr(planner.backend, "solve", failing)
    log = simulate(sc, planner)
    assert log.n_steps == 30 and len(calls) == 30
    codes = log.column("fallback").astype(int).tolist()
    # failures at steps 5-10: three shifted plans, then the emergency plan while they go on
    assert codes == [0] * 5 + [1, 1, 1, 2, 2, 2] + [0] * 19
    assert planner.fallback_counts == {"shifted": 3, "emergency": 3} == log.fallback_counts
    assert [r["converged"] for r in log.rows] == [0 if 5 <= k <= 10 else 1 for k in range(30)]
    assert "solver error" in log.rows[5]["status"] and "non-finite" in log.rows[6]["status"]
    assert "shifted plan" in log.rows[7]["status"] and "emergency plan" in log.rows[8]["status"]
    assert "Maximum_Iterations_Exceeded" in log.rows[8]["status"]
    # the shifted plans apply the last good plan's inputs (never a failed solve's)
    a = log.column("a")
    assert np.all(np.isfinite(a)) and not np.any(np.isclose(a, 0.7))
    # the emergency plan brakes at 0.8 mu g
    np.testing.assert_allclose(a[8:11], -0.8 * suv.mu * G, rtol=1e-9)
    v = log.column("speed")
    assert np.all(np.diff(v[8:12]) < -0.7)
    # a shifted plan is the next guess (without multipliers); the emergency plan resets the
    # warm start, so the solves after it start cold, until one succeeds
    assert [c["prev"] for c in calls[4:13]] == [True] * 5 + [False] * 3 + [True]
    assert [c["duals"] for c in calls[4:13]] == [True] * 2 + [False] * 6 + [True]
    # ... and the run recovers: it converges again, back towards the reference speed
    assert all(r["converged"] for r in log.rows[11:])
    assert v[-1] > v[11] and abs(log.column("y_e")).max() < 0.05
    # the run summary counts the fallbacks per kind; a run that recovered completed
    sm = summarise(log, sc, suv)
    assert sm["outcome"] == "completed"
    assert sm["fallback_counts"] == {"shifted": 3, "emergency": 3} and sm["fallback_steps"] == 6


def test_real_ipopt_iteration_limit_falls_back(suv):
    """An iteration limit IPOPT really hits (max_iter = 1 from a cold start off the lane)."""
    sc = _straight("particle", duration=0.5, ego_y0_m=1.0).with_solver(max_iter=1)
    planner = Planner(suv, sc.planner, sc.solver, max_fallback_steps=2)
    log = simulate(sc, planner)
    assert "Maximum_Iterations_Exceeded" in log.rows[0]["status"]
    assert log.column("fallback").astype(int).tolist()[:4] == [1, 1, 2, 2]
    assert np.all(np.isfinite(log.column("s")))


def _always_failing(planner: Planner, monkeypatch) -> None:
    def fail(*args, **kwargs):
        raise RuntimeError("IPOPT: Invalid_Number_Detected")
    monkeypatch.setattr(planner.backend, "solve", fail)


@pytest.mark.parametrize("model", PLANNERS)
def test_emergency_plan_brakes_to_a_stop_holding_the_lane(suv, monkeypatch, model):
    sc = _straight(model, duration=6.0, ego_y0_m=1.0)
    planner = Planner(suv, sc.planner, max_fallback_steps=0)
    _always_failing(planner, monkeypatch)
    log = simulate(sc, planner)
    assert np.all(log.column("fallback") == FALLBACK_EMERGENCY)
    assert log.outcome == "stopped: no collision-free plan"
    v, y_e = log.column("speed"), log.column("y_e")
    # braking at ~0.8 g from 20 m/s: stopped after ~2.5 s and ~25 m, the speed never negative
    assert 22 <= log.n_steps <= 28
    assert np.all(np.diff(v) < 0) and v.min() >= 0.0
    assert 23.0 < log.rows[-1]["s"] < 28.0
    # lane keeping: towards the lane centre, without overshoot
    assert np.all(np.diff(y_e) <= 1e-9) and 0.0 < y_e[-1] < 0.6
    # within the friction limit, the steering angle and rate limits
    use = np.hypot(log.column("a_x"), log.column("a_y")) / (suv.mu * G)
    assert use.max() < 1.0
    plan = planner.emergency_plan(np.array(log.plans[0][0]), np.zeros(planner.model.nu), sc.road, 0.0)
    assert plan.states.shape == (sc.planner.horizon + 1, planner.model.nx)
    assert np.all(np.isfinite(plan.states)) and np.all(np.isfinite(plan.inputs))
    lat = np.concatenate([[0.0], plan.inputs[:, 0]])
    if model != "particle":
        assert np.abs(lat).max() <= suv.max_steer_rad
        assert np.abs(np.diff(lat)).max() <= suv.max_steer_rate_radps * sc.planner.ts_s + 1e-12
    # the planner state in the plan is the planner's own model simulated (x_t advances by T_s)
    np.testing.assert_allclose(np.diff(plan.states[:, planner.model.ix("x_t")]), sc.planner.ts_s)


# ==============================================================================================
# 3. infeasible scenario: a wall of cars across the road
# ==============================================================================================

WALL_TEXT = PAPER_TEXT.split("[[obstacle]]")[0].replace(
    'name = "paper"', 'name = "wall"').replace("ts_s = 0.1", "ts_s = 0.1\nmax_cpu_time_s = 0.3") + "".join(
    f'\n[[obstacle]]\nname = "wall {i}"\ns0_m = 120.0\ny0_m = {y}\nlength_m = 4.8\nwidth_m = 1.9\n'
    for i, y in enumerate((0.0, 1.75, 3.5)))


def _check_stopped_before_wall(rows_s, rows_v, clearances, outcome):
    assert outcome == "stopped: no collision-free plan"
    assert min(clearances) > 0.5  # stopped clear of the wall, no collision
    assert rows_s[-1] < 120.0 - 4.8  # the ego centre short of the wall by more than a car length
    assert rows_v[-1] < 2.0 and min(rows_v) >= 0.0


@pytest.mark.parametrize("model", ["particle", "kinematic"])
def test_blocked_road_reference_planners_stop(suv, model):
    sc = parse_scenario(tomllib.loads(WALL_TEXT), "wall.toml").with_planner(model=model)
    planner = Planner(suv, sc.planner)
    log = simulate(sc, planner)
    assert log.n_steps < 200  # stopped early
    clear = [log.column(f"clearance_{j}").min() for j in range(3)]
    _check_stopped_before_wall(log.column("s"), log.column("speed"), clear, log.outcome)
    assert log.rows[-1]["fallback"] == FALLBACK_EMERGENCY and not log.collided


@pytest.fixture(scope="module")
def wall_cli_run(tmp_path_factory):
    """``ltplan run wall.toml`` (new planner, N = 25), run once for the tests below."""
    tmp = tmp_path_factory.mktemp("wall")
    path = tmp / "wall.toml"
    path.write_text(WALL_TEXT, encoding="utf-8")
    out_dir = tmp / "out"
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(["run", str(path), "--no-plots", "--out", str(out_dir)])
    return status, out.getvalue(), err.getvalue(), out_dir


def test_blocked_road_new_planner_stops_and_says_so_in_the_summary(wall_cli_run):
    status, out, err, out_dir = wall_cli_run
    assert "Traceback" not in out + err
    label = "wall_double_track_N25_suv"
    data = read_csv(out_dir / f"{label}.csv")
    sm = json.loads((out_dir / f"{label}_summary.json").read_text())
    clear = [data[f"clearance_{j}"].min() for j in range(3)]
    _check_stopped_before_wall(data["s"], data["speed"], clear, sm["outcome"])
    assert sm["collision"] is False and sm["steps"] == len(data["t"]) < 200
    assert sm["fallback_counts"]["emergency"] >= 1 and data["fallback"][-1] == FALLBACK_EMERGENCY
    # the stop is the blocked-road braking (Planner.blocked_braking), logged as emergency plans
    assert any(str(st).startswith("road blocked ahead") for st in data["status"])
    assert set(np.unique(data["fallback"])) <= {FALLBACK_NONE, FALLBACK_SHIFTED, FALLBACK_EMERGENCY}


def test_blocked_road_cli_exits_1_and_prints_the_outcome(wall_cli_run):
    status, out, err, _ = wall_cli_run
    assert status == 1, (out, err)
    assert "stopped: no collision-free plan" in out + err


# ==============================================================================================
# 4. numerics
# ==============================================================================================

class _NaNPlant(OwnModelPlant):
    """The planner's own model, except that step ``bad`` returns a NaN state."""

    def __init__(self, model, dt, bad):
        super().__init__(model, dt)
        self.calls, self.bad = 0, bad

    def step(self, x, u, kappa, dt):
        assert np.all(np.isfinite(x)), "a non-finite state reached the plant"
        self.calls += 1
        out = super().step(x, u, kappa, dt)
        if self.calls - 1 == self.bad:
            out[0] = math.nan
        return out


def test_numerical_failure_stops_the_run_naming_the_step(suv, tmp_path):
    sc = _straight("particle", duration=2.0)
    planner = Planner(suv, sc.planner)
    plant = _NaNPlant(planner.model, sc.planner.ts_s, bad=4)
    log = simulate(sc, planner, plant=plant)
    assert log.n_steps == 5 and plant.calls == 5
    assert log.outcome == "numerical failure at step 4"
    assert "non-finite state" in log.rows[4]["status"]
    for name in ("s", "y_e", "speed", "psi_e"):
        assert np.all(np.isfinite(log.column(name)))
    # the summary reports it; the planner never saw a non-finite state
    assert summarise(log, sc, suv)["outcome"] == "numerical failure at step 4"


def test_planner_survives_a_non_finite_state(suv):
    sc = _straight("kinematic")
    planner = Planner(suv, sc.planner, max_fallback_steps=1)
    x = np.zeros(planner.model.nx)
    x[planner.model.ix("v")] = x[planner.model.ix("zeta")] = 20.0
    ok = planner.step(x, np.zeros(3), [], sc.road, 0.0, 20.0, (-0.8, 4.3))
    assert ok.fallback == FALLBACK_NONE and ok.fallback_kind == "none"
    x[planner.model.ix("y_e")] = math.nan
    r1 = planner.step(x, np.zeros(3), [], sc.road, 0.0, 20.0, (-0.8, 4.3))
    assert r1.fallback_kind == "shifted" and "non-finite state" in r1.plan.status
    r2 = planner.step(x, np.zeros(3), [], sc.road, 0.0, 20.0, (-0.8, 4.3))
    assert r2.fallback_kind == "emergency" and np.all(np.isfinite(r2.first_input))


def test_low_speed_start_below_the_nlp_minimum(suv):
    """v < 0.5 m/s cannot be posed to the NLP: no solve, straight to the fallback chain."""
    sc = _straight("new")
    planner = Planner(suv, sc.planner, max_fallback_steps=0)
    x = np.zeros(planner.model.nx)
    x[planner.model.ix("v")] = 0.2
    r = planner.step(x, np.zeros(3), [], sc.road, 0.0, 20.0, (-0.8, 4.3))
    assert r.solved is None and r.fallback_kind == "emergency" and "below the planner's minimum" in r.plan.status
    v = r.plan.states[:, planner.model.ix("v")]
    assert np.all(np.isfinite(r.plan.states)) and v.min() >= 0.0 and v[-1] < 0.05


@pytest.mark.parametrize("v", [0.0, 0.01, -0.01])
@pytest.mark.parametrize("name", ["double_track", "eight_dof"])
def test_models_are_finite_at_standstill(models, suv, name, v):
    import casadi as ca

    model = models[name]
    if name == "eight_dof":
        x = np.array(initial_state(suv, v))
        x[model.ix("r")] = 0.05
        u = np.array([0.05, -100.0, -100.0, -100.0, -100.0])
    else:
        x = np.zeros(model.nx)
        x[model.ix("v")], x[model.ix("r")] = v, 0.05
        u = np.array([0.05, -0.8 * suv.mass_kg * G, 0.0])
    for value in model.output_values(x, u, 0.0).values():
        assert np.all(np.isfinite(value))
    alpha = model.output_values(x, u, 0.0)["alpha"]
    assert np.all(np.abs(alpha) < math.pi / 2)  # defined and bounded, not atan2's +-pi flips
    assert np.all(np.isfinite(model.xdot(x, u, 0.0)))
    xs, us = ca.SX.sym("x", model.nx), ca.SX.sym("u", model.nu)
    jac = ca.Function("j", [xs, us], [ca.jacobian(model.dynamics(xs, us, 0.0), ca.vertcat(xs, us))])
    assert np.all(np.isfinite(np.asarray(jac(x, u))))
    # straight-ahead standstill without yaw: the rear wheels have no slip at all
    x[model.ix("r")] = 0.0
    np.testing.assert_allclose(model.output_values(x, u, 0.0)["alpha"][2:], 0.0, atol=1e-12)


def test_double_track_slip_angles_unchanged_at_normal_speed(models, suv):
    """The low-speed regularisation leaves eq. 4's slip angles exact (1e-9) in normal driving."""
    model = models["double_track"]
    rng = np.random.default_rng(7)
    l_f, l_r, t_f, t_r = suv.l_f_m, suv.l_r_m, suv.track_front_m, suv.track_rear_m
    for _ in range(200):
        v_x, v_y = rng.uniform(1.0, 40.0), rng.uniform(-1.5, 1.5)
        r, delta = rng.uniform(-0.5, 0.5), rng.uniform(-0.4, 0.4)
        if v_x - max(t_f, t_r) * abs(r) / 2 < 0.5:
            continue
        x = np.zeros(model.nx)
        x[model.ix("v")], x[model.ix("v_y")], x[model.ix("r")] = v_x, v_y, r
        alpha = model.output_values(x, np.array([delta, 0.0, 0.0]), 0.0)["alpha"]
        expected = [delta - math.atan2(v_y + l_f * r, v_x - t_f * r / 2),
                    delta - math.atan2(v_y + l_f * r, v_x + t_f * r / 2),
                    -math.atan2(v_y - l_r * r, v_x - t_r * r / 2),
                    -math.atan2(v_y - l_r * r, v_x + t_r * r / 2)]
        np.testing.assert_allclose(alpha, expected, rtol=0, atol=1e-12)


def test_eight_dof_lifted_wheel_has_no_force_and_is_flagged(models, suv):
    model = models["eight_dof"]
    x = np.array(initial_state(suv, 15.0))
    x[model.ix("a_y_lt")], x[model.ix("phi")], x[model.ix("r")] = 3.0 * G, 0.2, 0.6  # far past rollover
    u = np.array([0.08, 300.0, 300.0, 300.0, 300.0])
    out = model.output_values(x, u, 0.0)
    lifted = out["Fz"] < 0
    assert lifted.any() and not lifted.all()
    np.testing.assert_array_equal(out["lift"], lifted.astype(float))
    assert np.all(out["fx"][lifted] == 0.0) and np.all(out["fy"][lifted] == 0.0)
    assert np.all(np.abs(out["fy"][~lifted]) > 0.0)
    assert np.all(np.isfinite(model.xdot(x, u, 0.0)))


# ==============================================================================================
# 5. interrupted runs
# ==============================================================================================

def test_main_restores_the_sigterm_handler(capsys):
    before = signal.getsignal(signal.SIGTERM)
    assert main(["vehicles"]) == 0
    assert signal.getsignal(signal.SIGTERM) is before


def test_sigterm_keeps_the_csv_so_far_and_says_where(tmp_path):
    out_dir = tmp_path / "run"
    env = {**os.environ, "PYTHONPATH": str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.Popen([sys.executable, "-m", "ltplan.cli", "run", "paper", "--out", str(out_dir)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path)
    csv_path = out_dir / "paper_double_track_N25_suv.csv"
    try:
        deadline = time.monotonic() + 120.0
        seen = 0
        while time.monotonic() < deadline and proc.poll() is None:
            if csv_path.exists():
                seen = csv_path.read_text(encoding="utf-8").count("\n") - 1  # complete rows
                if seen >= 5:
                    break
            time.sleep(0.05)
        assert proc.poll() is None and seen >= 5, "the run ended or never wrote its CSV"
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, (out, err)
    assert "Traceback" not in err
    assert f"interrupted; outputs written so far are in {out_dir}/" in err and csv_path.name in err
    text = csv_path.read_text(encoding="utf-8")
    assert text.endswith("\n")  # a complete last line
    lines = text.splitlines()
    assert len({line.count(",") for line in lines}) == 1  # every row complete
    data = read_csv(csv_path)
    assert seen <= len(data["t"]) < 200
    np.testing.assert_allclose(data["t"], 0.1 * np.arange(len(data["t"])), atol=1e-9)
    sm = json.loads((out_dir / "paper_double_track_N25_suv_summary.json").read_text())
    assert sm["outcome"] == "interrupted" and sm["steps"] == len(data["t"])
