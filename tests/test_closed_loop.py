"""Closed loop: the tracking NMPC drives the 8-DOF vehicle along a planner's reference."""

from __future__ import annotations

import numpy as np
import pytest

from ltplan.closedloop import EightDofPlant, planner_state_from_plant, reference_table
from ltplan.models import build_model
from ltplan.problem import Plan
from ltplan.road import SegmentRoad, StraightRoad
from ltplan.vehicle import load_vehicle


@pytest.fixture(scope="module")
def suv():
    return load_vehicle("suv")


def _track_constant_reference(vehicle, road, y0: float, seconds: float = 8.0):
    """Hand the plant a double-track 'plan' that drives the lane centre at 20 m/s with the road's
    yaw rate, replanned every 0.1 s from the measured state, and return the plant."""
    model = build_model("double_track", vehicle)
    plant = EightDofPlant(vehicle, model, road)
    kappa = float(road.kappa(50.0))
    x = np.array([20.0, 0.0, y0, 0.0, 0.0, 20.0 * kappa, 0.0, 20.0])
    plant.reset(x)
    for k in range(int(seconds / 0.1)):
        states = np.zeros((26, model.nx))
        states[:, model.ix("v")] = 20.0
        states[:, model.ix("r")] = 20.0 * kappa
        states[:, model.ix("s")] = x[model.ix("s")] + 2.0 * np.arange(26)
        states[:, model.ix("zeta")] = 20.0
        plan = Plan(True, "test", 0, 0.0, 0.0, states, np.zeros((25, model.nu)))
        x = plant.advance(x, plan, 0.1 * k, 0.1)
    return plant


def test_tracking_a_straight_reference_converges(suv):
    """Starting 0.5 m off a straight reference, the 8-DOF SUV converges onto it."""
    plant = _track_constant_reference(suv, StraightRoad(1000.0), y0=0.5)
    x8 = plant.x8
    assert abs(x8[10]) < 0.01  # y_e [m]
    assert abs(x8[2]) < 1e-3  # yaw rate [rad/s]
    assert abs(x8[0] - 20.0) < 0.05  # speed held
    last = plant.trace[-20:]  # the final second
    assert max(abs(r.y_e - r.ref_y_e) for r in last) < 0.01


def test_tracking_a_constant_curvature_reference_converges(suv):
    """On a 100 m radius curve the SUV settles on the lane centre at r = v kappa (0.2 rad/s)."""
    plant = _track_constant_reference(suv, SegmentRoad.curve(100.0, 900.0, 0.0, 0.0), y0=0.5)
    x8 = plant.x8
    assert abs(x8[10]) < 0.02
    assert x8[2] == pytest.approx(0.2, abs=2e-3)
    final_lat_acc = np.mean([r.lat_acc for r in plant.trace[-20:]])
    assert final_lat_acc == pytest.approx(4.0, rel=0.03)  # v^2 / R at steady state
    m = plant.metrics()
    assert m["lateral_error_rms_m"] < 0.15 and m["collision"] is False and m["min_clearance_m"] == []


def test_reference_table_and_state_mapping(suv):
    """The kinematic planner's course angle includes beta; the mapping back inverts it."""
    model = build_model("kinematic", suv)
    states = np.zeros((3, model.nx))
    states[:, model.ix("v")] = 20.0
    states[:, model.ix("psi_e")] = 0.01
    inputs = np.full((2, model.nu), 0.02)
    ref = reference_table(states, inputs, model, 0.1)
    beta = np.arctan(suv.l_r_m * np.tan(0.02) / suv.wheelbase_m)
    assert ref["chi"] == pytest.approx(0.01 + beta)
    assert ref["yaw_rate"] == pytest.approx(20.0 * np.cos(beta) * np.tan(0.02) / suv.wheelbase_m)
    x8 = np.zeros(14)
    x8[0], x8[1], x8[9] = 20.0, 20.0 * np.tan(beta), 0.01  # velocity at beta to the body
    back = planner_state_from_plant(model, x8, 20.0, 0.02)
    assert back[model.ix("psi_e")] == pytest.approx(0.01, abs=1e-9)


def test_closed_loop_paper_scenario_new_planner_n25(suv, tmp_path):
    """Closed-loop paper scenario at N = 25 (0.3 g) with the new planner: no collision, the
    8-DOF SUV tracks the plan within centimetres, and the log has the open-loop columns plus the
    plant's states and the controller's commands."""
    from ltplan.closedloop import PLANT_UNITS
    from ltplan.csvlog import read_csv
    from ltplan.planner import Planner
    from ltplan.runner import run_to_dir
    from ltplan.scenario import load_scenario
    from ltplan.simulation import log_units

    sc = load_scenario("paper").with_planner(model="new", horizon=25, a_y_max_mps2=0.3 * 9.81)
    planner = Planner(suv, sc.planner)
    plant = EightDofPlant(suv, planner.model, sc.road)
    out = run_to_dir(sc, tmp_path, "cl", plots=False, planner=planner, plant=plant)
    m = plant.metrics()
    assert out.summary["outcome"] == "completed" and out.summary["non_converged_steps"] == 0
    # the default circle model keeps the lateral buffer (0.15 m; measured 0.42 m): the paper's
    # ellipse kept 0.85 m more beside the car, which this bound (0.5 m) used to rely on
    assert not m["collision"] and min(m["min_clearance_m"]) > sc.planner.y_buffer_m
    assert m["lateral_error_max_m"] < 0.05 and m["yaw_rate_error_max_radps"] < 0.05
    assert m["saturation_time_s"] == 0.0
    assert out.summary["final_s_m"] > 390
    columns = set(read_csv(out.csv_path))
    assert set(log_units(planner.model, 2)) | set(PLANT_UNITS) == columns


def test_one_tracking_nlp_serves_every_vehicle():
    """The tracker's NLP takes the vehicle's numbers as parameters: the SUV and the van share one
    built NLP, and the van's numbers change the command (a heavier car needs more force)."""
    from ltplan.tracking import TrackingMPC

    suv_tracker, van_tracker = TrackingMPC(load_vehicle("suv")), TrackingMPC(load_vehicle("van"))
    assert suv_tracker.solver is van_tracker.solver
    x = np.zeros(suv_tracker.model.nx)
    x[suv_tracker.model.ix("v")] = 20.0
    refs = np.zeros((4, suv_tracker.config.horizon + 1))
    refs[3] = 21.0  # accelerate by 1 m/s
    kappa = np.zeros(suv_tracker.config.horizon + 1)
    cmds = [t.command(x, np.zeros(2), refs, kappa) for t in (suv_tracker, van_tracker)]
    assert all(c.success for c in cmds)
    masses = [load_vehicle(n).mass_kg for n in ("suv", "van")]
    assert cmds[0].force_N > 0 and cmds[1].force_N > 0
    # the same speed step: the force scales with the mass (within the drag and limit terms)
    assert cmds[1].force_N / cmds[0].force_N == pytest.approx(masses[1] / masses[0], rel=0.25)
    assert cmds[1].force_N != pytest.approx(cmds[0].force_N, rel=1e-3)


def _closed_loop_entries():
    return [("exp3", 13, None, "particle", "particle", 1.05), ("exp3", 13, None, "new", "double_track", 0.95)]


def test_closed_loop_runs_on_two_processes_equal_one(tmp_path):
    """Experiment 5's runs give the same numbers in two worker processes as in this one, in plan order."""
    import dataclasses

    from ltplan.experiments.closed_loop import run_closed_loop
    from ltplan.experiments.paper import paper_mode
    from ltplan.scenario import load_scenario

    sc = dataclasses.replace(paper_mode(load_scenario("paper")), duration_s=4.0)
    runs = {}
    for workers in (1, 2):
        runs[workers] = run_closed_loop(sc, tmp_path / str(workers), False, lambda msg: None, _closed_loop_entries(),
                                        [], workers=workers)
    assert [(r.planner_label, r.cg_factor) for r in runs[2]] == [("particle", 1.05), ("new", 0.95)]
    for serial, parallel in zip(runs[1], runs[2]):
        assert parallel.summary["steps"] == serial.summary["steps"] == 40
        for key in ("lateral_error_max_m", "yaw_rate_error_max_radps", "peak_load_transfer_ratio"):
            assert parallel.metrics[key] == pytest.approx(serial.metrics[key], rel=1e-6, abs=1e-9), key
        assert (tmp_path / "2" / parallel.csv).exists()


def test_interrupted_parallel_closed_loop_stops_its_workers(tmp_path):
    """A Ctrl-C noted while the runs are in the worker processes ends the experiment: the
    interrupt propagates, no run is reported twice and no worker process is left behind."""
    import dataclasses
    import multiprocessing
    import time

    from ltplan.experiments.closed_loop import run_closed_loop
    from ltplan.experiments.paper import paper_mode
    from ltplan.scenario import load_scenario

    sc = dataclasses.replace(paper_mode(load_scenario("paper")), duration_s=20.0)
    start = time.monotonic()

    def check():  # the latch's check: a signal noted 3 s into the runs
        if time.monotonic() - start > 3.0:
            raise KeyboardInterrupt

    runs: list = []
    with pytest.raises(KeyboardInterrupt):
        run_closed_loop(sc, tmp_path, False, lambda msg: None, _closed_loop_entries(), runs, check=check, workers=2)
    assert runs == []  # 20 s runs cannot have finished in 3 s
    assert multiprocessing.active_children() == []


def test_closed_loop_soft_constraints_change_only_the_constraint_handling():
    """``ltplan paper --closed-loop-constraints soft``: experiment 5's planners get soft constraints
    and the road bound on the body's corners (the soft form of the bound); every other setting
    stays the paper's, and ``hard`` leaves the paper's scenario as it is."""
    import dataclasses

    from ltplan.experiments.closed_loop import closed_loop_scenario
    from ltplan.experiments.paper import paper_mode
    from ltplan.scenario import load_scenario

    paper = paper_mode(load_scenario("paper"))
    assert closed_loop_scenario(paper, "hard") is paper
    soft = closed_loop_scenario(paper, "soft")
    assert (soft.planner.constraints, soft.planner.road_bound) == ("soft", "corners")
    changed = {f.name for f in dataclasses.fields(paper.planner)
               if getattr(paper.planner, f.name) != getattr(soft.planner, f.name)}
    assert changed == {"constraints", "road_bound"}
    assert soft.solver == paper.solver and soft.vehicle == paper.vehicle
    with pytest.raises(ValueError):
        closed_loop_scenario(paper, "loose")


def test_paper_command_takes_the_closed_loop_constraints(capsys):
    from ltplan.cli import build_parser, main

    args = build_parser().parse_args(["paper", "--closed-loop-constraints", "soft"])
    assert args.closed_loop_constraints == "soft"
    assert build_parser().parse_args(["paper"]).closed_loop_constraints == "hard"
    assert main(["paper", "--closed-loop-constraints", "loose"]) == 2
    assert "--closed-loop-constraints" in capsys.readouterr().err
