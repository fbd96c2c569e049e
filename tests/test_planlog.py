"""The plan side file (ltplan.planlog): every step's plan and the road, written and read back."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ltplan.csvlog import read_csv
from ltplan.errors import InputError
from ltplan.planlog import plans_path, read_plans, road_fingerprint, road_polylines, write_plans
from ltplan.planner import Planner
from ltplan.road import SegmentRoad
from ltplan.vehicle import load_vehicle

import run_helpers

HORIZON = 10


def make_run(out, scenario="paper", model="particle", duration=3.0, label=None, s0=None, side=True):
    """A short real run into ``out`` (CSV, summary, side file); returns (csv, log, scenario)."""
    return run_helpers.make_run(out, scenario, model, duration, HORIZON, label, side, s0)


@pytest.fixture(scope="module")
def curve_run(tmp_path_factory):
    """Particle planner on the curve scenario, starting on the arc (s = 80 m), 3 s."""
    return make_run(tmp_path_factory.mktemp("curve"), "curve", "particle", 3.0, s0=80.0)


def test_plans_path_names_the_side_file(tmp_path):
    assert plans_path(tmp_path / "exp3_particle_N13_suv.csv") == tmp_path / "exp3_particle_N13_suv_plans.npz"


def test_side_file_holds_every_step_plan_in_frenet_and_cartesian(curve_run):
    csv, log, sc = curve_run
    pf = read_plans(plans_path(csv))
    cols = read_csv(csv)
    n = len(cols["t"])
    assert pf.steps == n == len(log.plans) == 30
    assert pf.plans["plan_s"].shape == (n, HORIZON + 1)
    # node 0 of each plan is the state the step planned from: the CSV row (absolute s)
    np.testing.assert_allclose(pf.plans["plan_s"][:, 0], cols["s"], atol=1e-3)
    np.testing.assert_allclose(pf.plans["plan_y_e"][:, 0], cols["y_e"], atol=1e-5)
    np.testing.assert_allclose(pf.plans["plan_v"][:, 0], cols["speed"], atol=1e-4)
    # the plans run ahead along the road
    assert np.all(np.diff(pf.plans["plan_s"], axis=1) > 0)
    # every node's Cartesian point is the road's to_cartesian of its (s, y_e), on the arc too
    s = pf.plans["plan_s"].astype(float)
    assert s.min() > 60.0  # on the arc, where x, y differ from (s, y_e)
    x, y = sc.road.to_cartesian(s, pf.plans["plan_y_e"].astype(float))
    np.testing.assert_allclose(pf.plans["plan_x"], x, atol=1e-3)
    np.testing.assert_allclose(pf.plans["plan_y"], y, atol=1e-3)
    # and it matches the plans kept in the log
    for k in (0, 17, 29):
        np.testing.assert_allclose(pf.plans["plan_s"][k], log.plans[k][:, 3], rtol=1e-6)


def test_side_file_meta_holds_sizes_edges_and_fingerprint(curve_run):
    csv, _, sc = curve_run
    pf = read_plans(plans_path(csv))
    m = pf.meta
    suv = load_vehicle("suv")
    assert m["vehicle"]["length_m"] == suv.length_m and m["vehicle"]["width_m"] == suv.width_m
    assert [o["name"] for o in m["obstacles"]] == [o.name for o in sc.obstacles]
    assert m["obstacles"][0]["length_m"] == sc.obstacles[0].length_m
    assert m["y_edges_m"] == [sc.y_right_edge_m, sc.y_left_edge_m]
    assert m["state_names"] == list(Planner(suv, sc.planner).model.state_names)
    assert m["road_fingerprint"] == road_fingerprint(road_polylines(sc.road, (sc.y_right_edge_m, sc.y_left_edge_m)))


def test_road_edges_are_parallel_to_the_reference_line():
    road = SegmentRoad.curve(150.0, 200.0, 60.0, 100.0)
    lines = road_polylines(road, (-1.75, 5.25))
    d_right = np.hypot(lines["edge_right_x"] - lines["road_x"], lines["edge_right_y"] - lines["road_y"])
    d_left = np.hypot(lines["edge_left_x"] - lines["road_x"], lines["edge_left_y"] - lines["road_y"])
    np.testing.assert_allclose(d_right, 1.75, atol=1e-9)
    np.testing.assert_allclose(d_left, 5.25, atol=1e-9)
    # left edge on the left: cross product of the heading with the offset is positive
    th = lines["road_heading"]
    cross = np.cos(th) * (lines["edge_left_y"] - lines["road_y"]) - np.sin(th) * (lines["edge_left_x"] - lines["road_x"])
    assert np.all(cross > 0)
    # spacing: at most 1 m and 0.05 / kappa along s
    assert np.max(np.diff(lines["road_s"])) <= min(1.0, 0.05 * 150.0) + 1e-12
    assert lines["road_s"][0] < 0 < road.length_m < lines["road_s"][-1]


def test_fingerprint_tells_roads_apart():
    a = road_fingerprint(road_polylines(SegmentRoad.curve(150.0, 200.0, 60.0, 100.0), (-1.75, 5.25)))
    assert a == road_fingerprint(road_polylines(SegmentRoad.curve(150.0, 200.0, 60.0, 100.0), (-1.75, 5.25)))
    assert a != road_fingerprint(road_polylines(SegmentRoad.curve(151.0, 200.0, 60.0, 100.0), (-1.75, 5.25)))
    assert a != road_fingerprint(road_polylines(SegmentRoad.curve(150.0, 200.0, 60.0, 100.0), (-1.75, 5.0)))


def test_write_plans_needs_the_frenet_states(curve_run):
    _, log, sc = curve_run
    with pytest.raises(ValueError, match="lack s"):
        write_plans(log, ["v", "psi_e", "y_e", "q", "x_t", "zeta"], sc.road, "/nonexistent/x.npz")


def _rewrite(src, dst, **changes):
    with np.load(src) as z:
        data = {k: z[k] for k in z.files}
    for k, v in changes.items():
        if v is None:
            data.pop(k)
        else:
            data[k] = v
    np.savez(dst, **data)
    return dst


def test_bad_side_files_are_one_line_input_errors(curve_run, tmp_path):
    good = plans_path(curve_run[0])
    with pytest.raises(InputError, match="missing_plans.npz: no such file"):
        read_plans(tmp_path / "missing_plans.npz")
    junk = tmp_path / "junk_plans.npz"
    junk.write_text("not a zip")
    with pytest.raises(InputError, match="junk_plans.npz: not a plan side file"):
        read_plans(junk)
    with np.load(good) as z:
        meta = json.loads(str(z["meta"]))
    meta["format"] = 99
    with pytest.raises(InputError, match=r"v_plans.npz: meta.format = 99: unsupported"):
        read_plans(_rewrite(good, tmp_path / "v_plans.npz", meta=np.array(json.dumps(meta))))
    with pytest.raises(InputError, match="m_plans.npz: plan_x: missing"):
        read_plans(_rewrite(good, tmp_path / "m_plans.npz", plan_x=None))
    with pytest.raises(InputError, match="s_plans.npz: plan_y: has shape"):
        read_plans(_rewrite(good, tmp_path / "s_plans.npz", plan_y=np.zeros((3, 2), np.float32)))
    for exc_text in ("m_plans.npz", "s_plans.npz"):
        try:
            read_plans(tmp_path / exc_text)
        except InputError as exc:
            assert "\n" not in str(exc)


def test_a_run_interrupted_before_its_first_step_writes_an_empty_side_file(curve_run, tmp_path):
    from types import SimpleNamespace

    _, log, sc = curve_run
    empty = SimpleNamespace(plans=[], planner="particle", horizon=HORIZON)
    path = write_plans(empty, ["v", "psi_e", "y_e", "s", "x_t", "zeta"], sc.road, tmp_path / "e_plans.npz")
    pf = read_plans(path)
    assert pf.steps == 0 and pf.plans["plan_x"].shape == (0, 0)
    assert pf.fingerprint == road_fingerprint(road_polylines(sc.road))
