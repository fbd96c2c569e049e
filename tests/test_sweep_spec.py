"""Sweep files, their checks, the sampled cases and the case scenarios (no case is run here)."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

for _extra in ("pandas", "pyarrow", "distributed"):  # the sweep extra (the command checks for it)
    pytest.importorskip(_extra)

from ltplan.constants import G
from ltplan.errors import InputError
from ltplan.sweep.cases import axis_points, make_cases
from ltplan.sweep.command import main, prepare
from ltplan.sweep.keys import known_keys, parse_key
from ltplan.sweep.spec import load_sweep

BASE = """
[sweep]
name = "t"
scenario = "paper"
planners = ["particle", "new"]
horizons = [13]
plants = ["own"]
"""


def write(tmp_path, text: str, name: str = "s.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def error_of(path) -> str:
    with pytest.raises(InputError) as info:
        prepare(str(path))
    message = info.value.message
    assert "\n" not in message
    return message


def test_builtin_sweeps_have_the_promised_cases():
    quick = make_cases(load_sweep("quick"))
    assert 6 <= len(quick) <= 8
    env = load_sweep("envelope")
    cases = make_cases(env)
    assert {c.planner for c in cases} == {"particle", "kinematic", "double_track"}
    assert {c.horizon.n for c in cases} == {13, 25} and {c.plant for c in cases} == {"eight_dof"}
    speeds = sorted({dict(c.values)["ego.speed_mps"] for c in cases})
    cgs = sorted({dict(c.values)["vehicle.cg_height_factor"] for c in cases})
    assert speeds[0] == 15.0 and speeds[-1] == 30.0 and cgs[0] == 0.9 and cgs[-1] == 1.3
    assert len(cases) == len(speeds) * len(cgs) * 3 * 2
    assert len({c.case_id for c in cases}) == len(cases)


def test_case_ids_are_stable_and_name_the_settings():
    a, b = make_cases(load_sweep("quick")), make_cases(load_sweep("quick"))
    assert [c.case_id for c in a] == [c.case_id for c in b]
    assert len({c.case_id for c in a}) == len(a)


def test_grid_ranges_step_and_count(tmp_path):
    path = write(tmp_path, BASE + """
        [axes]
        "ego.speed_mps" = {from = 15, to = 30, step = 2.5}
        vehicle.cg_height_factor = {from = 0.9, to = 1.3, count = 3}
    """)
    spec = load_sweep(path)
    assert spec.axis_names == ("ego.speed_mps", "vehicle.cg_height_factor")  # dotted key read as the same key
    pts = axis_points(spec)
    assert len(pts) == 7 * 3
    assert sorted({p[0] for p in pts}) == [15.0, 17.5, 20.0, 22.5, 25.0, 27.5, 30.0]
    assert sorted({p[1] for p in pts}) == pytest.approx([0.9, 1.1, 1.3])
    assert len(make_cases(spec)) == 21 * 2


@pytest.mark.parametrize("method", ["random", "lhs"])
def test_samples_are_seeded_and_inside_the_ranges(tmp_path, method):
    def spec_with(seed):
        return load_sweep(write(tmp_path, BASE + f"""
            [axes]
            "ego.speed_mps" = {{from = 15, to = 30}}
            "vehicle.friction_mu" = {{from = 0.5, to = 1.0}}
            "vehicle.cg_height_factor" = [0.9, 1.0, 1.1]
            [sample]
            method = "{method}"
            size = 12
            seed = {seed}
        """, f"s{seed}.toml"))

    a, b, c = axis_points(spec_with(1)), axis_points(spec_with(1)), axis_points(spec_with(2))
    assert a == b and a != c and len(a) == 12
    pts = np.array(a)
    assert np.all((pts[:, 0] >= 15) & (pts[:, 0] <= 30) & (pts[:, 1] >= 0.5) & (pts[:, 1] <= 1.0))
    assert set(pts[:, 2]) <= {0.9, 1.0, 1.1}
    if method == "lhs":  # one point in each of the 12 strata of every continuous axis
        for col, (lo, hi) in ((0, (15, 30)), (1, (0.5, 1.0))):
            strata = np.floor((pts[:, col] - lo) / (hi - lo) * 12).astype(int)
            assert sorted(strata) == list(range(12))


def test_case_scenarios_carry_the_values(tmp_path):
    path = write(tmp_path, BASE + """
        [set]
        "scenario.duration_s" = 5.0
        [axes]
        "ego.speed_mps" = {values = [18.0, 26.0], also = ["ego.reference_speed_mps"]}
        "vehicle.friction_mu" = [0.7]
        "vehicle.mass.total_kg" = [2000.0]
        "vehicle.cg_height_factor" = [1.2]
        "obstacle[0].s0_m" = [150.0]
    """)
    spec, tasks, scenarios = prepare(str(path))
    assert len(tasks) == 2 * 2
    for task, sc in zip(tasks, scenarios):
        v = dict(task.case.values)
        assert sc.ego_speed_mps == sc.v_ref_mps == v["ego.speed_mps"]
        assert sc.duration_s == 5.0 and sc.obstacles[0].s0_m == 150.0
        assert sc.vehicle.mu == 0.7 and sc.vehicle.mass_kg == 2000.0
        assert sc.cg_height_factor == 1.2 and sc.vehicle.h_cg_m == pytest.approx(1.2 * 0.67)
        assert sc.planner.model == task.case.planner and sc.planner.horizon == 13
        assert sc.planner.max_obstacles == 2 and sc.solver.codegen


def test_horizon_limit_reaches_the_planner(tmp_path):
    path = write(tmp_path, BASE.replace("horizons = [13]", "horizons = [13, {n = 25, a_y_max_g = 0.3}]"))
    _, tasks, scenarios = prepare(str(path))
    limits = {(t.case.horizon.n, sc.planner.a_y_max_mps2 and round(sc.planner.a_y_max_mps2, 3))
              for t, sc in zip(tasks, scenarios)}
    assert limits == {(13, None), (25, round(0.3 * G, 3))}


@pytest.mark.parametrize("body, expected", [
    ('[axes]\n"ego.sped_mps" = [20.0]', ["s.toml", "axes.ego.sped_mps", "did you mean 'ego.speed_mps'"]),
    ('[axes]\n"planner.horizon" = [13, 25]', ["axes.planner.horizon", "sweep.horizons"]),
    ('[axes]\n"ego.speed_mps" = [20.0, 90.0]', ["s.toml", "axes.ego.speed_mps = 90", "<= 80"]),
    ('[axes]\n"vehicle.friction_mu" = [-0.5]', ["axes.vehicle.friction_mu = -0.5", "positive"]),
    ('[axes]\n"obstacle[0].s0_m" = [1.0]', ["axes.obstacle[0].s0_m = 1", "overlaps the ego's start"]),
    ('[axes]\n"obstacle[5].s0_m" = [1.0]', ["axes.obstacle[5].s0_m", "2 obstacles"]),
    ('[axes]\n"ego.speed_mps" = {from = 30, to = 15, step = 1}', ["axes.ego.speed_mps.to = 15", ">= from"]),
    ('[axes]\n"ego.speed_mps" = {from = 15, to = 30}', ["axes.ego.speed_mps", "a grid needs"]),
    ('[axes]\n"ego.speed_mps" = [20.0]\n[sample]\nmethod = "lhs"', ["sample.size", "required"]),
    ('[axes]\n"ego.speed_mps" = [20.0]\n[map]\nx = "ego.y0_m"', ["map.x", "must be one of the axes"]),
    ('[axis]\n"ego.speed_mps" = [20.0]', ["s.toml", "axis", "did you mean 'axes'"]),
])
def test_bad_sweep_files_are_one_line_errors(tmp_path, body, expected):
    message = error_of(write(tmp_path, BASE + body))
    for part in expected:
        assert part in message, message


def test_bad_sweep_section(tmp_path):
    assert "sweep.plants" in error_of(write(tmp_path, BASE.replace('["own"]', '["carsim"]')))
    assert "sweep.planners" in error_of(write(tmp_path, BASE.replace('"particle", "new"', '"rocket"')))


def test_every_known_key_parses():
    for key in known_keys():
        parse_key(key.replace("[I]", "[0]"))
    with pytest.raises(ValueError):
        parse_key("vehicle.mass.total_lb")


def test_check_prints_the_case_count_and_runs_nothing(tmp_path, capsys):
    assert main(["quick", "--check", "--out", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out
    assert "sweep quick: 8 cases" in out and not (tmp_path / "o").exists()


def test_command_reports_bad_input_in_one_line(tmp_path, capsys):
    path = write(tmp_path, BASE + '[axes]\n"ego.speed_mps" = [20.0, 90.0]')
    assert main([str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "axes.ego.speed_mps = 90" in err[0]
    assert not (tmp_path / "o").exists()
    assert main(["nosuchsweep"]) == 2
    assert main(["quick", "--workers", "0"]) == 2
