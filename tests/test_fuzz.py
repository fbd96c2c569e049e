"""Property-based tests of the input loaders: random and mutated vehicle, scenario and .tir files.

For every input the only outcomes are a valid object or an :class:`InputError` (which the CLI
prints as one line with exit status 2); any other exception is a loader bug. Mutations of the
shipped files: delete a key or a table, set a value to a random type (string, bool, list, table,
nan, inf, huge, negative, zero, ...), rename a key; plus random bytes as the file text.

Example counts are kept modest (the whole file runs in well under 30 s).
"""

from __future__ import annotations

import copy
import math
import tomllib

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from ltplan.errors import InputError  # noqa: E402
from ltplan.scenario import Scenario, parse_scenario, scenario_path  # noqa: E402
from ltplan.tir import TirData, read_tir  # noqa: E402
from ltplan.tires import preset_tyre_path  # noqa: E402
from ltplan.vehicle import PRESETS, VehicleParams, _parse_vehicle, load_vehicle, preset_path  # noqa: E402

FUZZ = settings(max_examples=150, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
FUZZ_FILES = settings(FUZZ, max_examples=60)

VEHICLE_DATA = {name: tomllib.loads(preset_path(name).read_text(encoding="utf-8")) for name in PRESETS}
SCENARIO_DATA = {name: tomllib.loads(scenario_path(name).read_text(encoding="utf-8")) for name in ("paper", "curve")}
#: a third base: the paper scenario on a road through points (spline)
SCENARIO_DATA["points"] = copy.deepcopy(SCENARIO_DATA["paper"])
SCENARIO_DATA["points"]["road"] = {"kind": "points", "x_m": [0.0, 100.0, 200.0, 300.0, 400.0, 500.0],
                                   "y_m": [0.0, 0.0, 5.0, 15.0, 20.0, 20.0], "smoothing": 0.0,
                                   "lane_centre_m": 0.0, "right_edge_m": -1.75, "left_edge_m": 5.25}
TIR_TEXT = preset_tyre_path("passenger_car").read_text(encoding="utf-8")

# -- strategies -------------------------------------------------------------------------------

SPECIAL_NUMBERS = [math.nan, math.inf, -math.inf, 0, 0.0, -0.0, -1, -5.0, 1e308, -1e308, 1e-308,
                   2**63 - 1, -(2**63), 10**400, 1e6, 0.5]

scalars = st.one_of(
    st.sampled_from(SPECIAL_NUMBERS),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(),
    st.booleans(),
    st.text(max_size=20),
    st.sampled_from(["", "suv", "nan", "inf", "new", "straight", "curve", "points", "left", "right",
                     "passenger_car", "passenger_car.tir", "../vehicles/suv.toml", ".", "\x00"]),
    st.lists(st.floats(-1e3, 1e3), max_size=8),
    st.lists(st.sampled_from(SPECIAL_NUMBERS), min_size=1, max_size=4),
)
values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                       st.dictionaries(st.text(max_size=8), inner, max_size=3)),
                      max_leaves=6)


def _paths(data, prefix=()):
    """Every (path of keys / indices) into a nested dict/list."""
    out = []
    items = data.items() if isinstance(data, dict) else enumerate(data) if isinstance(data, list) else ()
    for key, value in items:
        out.append(prefix + (key,))
        out.extend(_paths(value, prefix + (key,)))
    return out


def _container(data, path):
    for key in path[:-1]:
        data = data[key]
    return data


@st.composite
def mutated(draw, bases: dict) -> dict:
    """One of ``bases`` (parsed TOML) with 1-3 random mutations."""
    data = copy.deepcopy(bases[draw(st.sampled_from(sorted(bases)))])
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(data)
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent, key = _container(data, path), path[-1]
        op = draw(st.sampled_from(["delete", "value", "value", "rename", "scale"]))
        if op == "delete":
            del parent[key]
        elif op == "value":
            parent[key] = draw(values)
        elif op == "rename" and isinstance(parent, dict):
            new = draw(st.one_of(st.text(min_size=1, max_size=12),
                                 st.just(str(key) + "x"), st.just(str(key).upper()), st.just(str(key)[:-1] or "_")))
            parent[new] = parent.pop(key)
        elif op == "scale" and isinstance(parent[key], (int, float)) and not isinstance(parent[key], bool):
            parent[key] = parent[key] * draw(st.sampled_from([-1, 0, 1e-9, 1e9, 1e300, math.inf, math.nan]))
    return data


def _outcome_is_valid_or_input_error(fn, *args):
    """Call ``fn``; return its result or None for an InputError; anything else fails the test."""
    try:
        return fn(*args)
    except InputError as exc:
        assert exc.message and "\n" not in exc.message
        return None


# -- vehicle files ----------------------------------------------------------------------------

@FUZZ
@given(data=mutated(VEHICLE_DATA))
def test_mutated_vehicle_data(data):
    result = _outcome_is_valid_or_input_error(_parse_vehicle, data, preset_path("suv"))
    if result is not None:
        assert isinstance(result, VehicleParams)
        assert result.mass_kg > result.sprung_mass_kg > 0 and result.h_prime_m > 0


@FUZZ_FILES
@given(blob=st.one_of(st.binary(max_size=400),
                      st.builds(lambda text, cut, junk: text[:cut] + junk + text[cut:],
                                st.just(preset_path("suv").read_bytes()), st.integers(0, 2000),
                                st.binary(min_size=1, max_size=20))))
def test_random_bytes_as_vehicle_file(tmp_path_factory, blob):
    path = tmp_path_factory.mktemp("veh") / "fuzz.toml"
    path.write_bytes(blob)
    (path.parent / "passenger_car.tir").write_text(TIR_TEXT, encoding="utf-8")
    result = _outcome_is_valid_or_input_error(load_vehicle, path)
    assert result is None or isinstance(result, VehicleParams)


# -- scenario files ---------------------------------------------------------------------------

@FUZZ
@given(data=mutated(SCENARIO_DATA))
def test_mutated_scenario_data(data):
    result = _outcome_is_valid_or_input_error(parse_scenario, data, "fuzz.toml")
    if result is not None:
        assert isinstance(result, Scenario)
        assert result.planner.horizon * result.planner.ts_s <= 20.0
        # the start check ran when the scenario was made (an InputError otherwise): it holds
        result.check_start()


@FUZZ_FILES
@given(blob=st.one_of(st.binary(max_size=400),
                      st.builds(lambda text, cut, junk: text[:cut] + junk + text[cut:],
                                st.just(scenario_path("paper").read_bytes()), st.integers(0, 2000),
                                st.binary(min_size=1, max_size=20))))
def test_random_bytes_as_scenario_file(tmp_path_factory, blob):
    from ltplan.scenario import load_scenario

    path = tmp_path_factory.mktemp("sc") / "fuzz.toml"
    path.write_bytes(blob)
    result = _outcome_is_valid_or_input_error(load_scenario, path)
    assert result is None or isinstance(result, Scenario)


# -- .tir files -------------------------------------------------------------------------------

TIR_LINES = TIR_TEXT.splitlines()
tir_line = st.one_of(
    st.sampled_from(TIR_LINES),
    st.text(max_size=40),
    st.builds(lambda k, v: f"{k} = {v}", st.sampled_from(["PKY1", "FNOMIN", "PCY1", "LENGTH", "TYRESIDE",
                                                          "FITTYP", "PROPERTY_FILE_FORMAT", "RBY1", "X"]),
              st.one_of(st.sampled_from(["nan", "inf", "-1", "0", "1e999", "'mm'", "'RIGHT'", "'x", "1d3",
                                         "{", "", "$", "'PAC89'", "21", "62"]), st.floats().map(repr))),
    st.sampled_from(["[UNITS]", "[MODEL]", "[LATERAL_COEFFICIENTS]", "[", "[]", "{table}", "(sub)", "$ c"]),
)


@st.composite
def mutated_tir(draw) -> str:
    lines = list(TIR_LINES)
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(lines)))
        op = draw(st.sampled_from(["delete", "insert", "replace"]))
        if op == "delete" and i < len(lines):
            del lines[i]
        elif op == "insert":
            lines.insert(i, draw(tir_line))
        elif i < len(lines):
            lines[i] = draw(tir_line)
    return "\n".join(lines)


@FUZZ
@given(text=mutated_tir())
def test_mutated_tir_file(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("tir") / "fuzz.tir"
    path.write_text(text, encoding="utf-8")
    result = _outcome_is_valid_or_input_error(read_tir, path)
    if result is not None:
        assert isinstance(result, TirData)
        assert all(math.isfinite(v) for v in result.coefficients.values())


@FUZZ_FILES
@given(blob=st.binary(max_size=600))
def test_random_bytes_as_tir_file(tmp_path_factory, blob):
    path = tmp_path_factory.mktemp("tirb") / "fuzz.tir"
    path.write_bytes(blob)
    result = _outcome_is_valid_or_input_error(read_tir, path)
    assert result is None or isinstance(result, TirData)


# -- regressions found by the fuzzers ---------------------------------------------------------

@pytest.mark.parametrize("mutate, fragment", [
    (lambda d: d["mass"].update(total_kg=10**400), "mass.total_kg"),          # int beyond float range
    (lambda d: d["limits"].update(max_power_W=1e300), "limits.max_power_W"),  # overflow downstream
    (lambda d: d["tyre"].update(file="passenger\x00car.tir"), "tyre.file"),   # NUL in a path
    (lambda d: d["mass"].update({"a\nb": 1.0}), 'mass."a\\nb"'),              # key breaking the line
], ids=["huge-int", "huge-float", "nul-in-path", "newline-in-key"])
def test_fuzz_regressions_vehicle(mutate, fragment):
    data = copy.deepcopy(VEHICLE_DATA["suv"])
    mutate(data)
    with pytest.raises(InputError) as info:
        _parse_vehicle(data, preset_path("suv"))
    assert fragment in info.value.message and "\n" not in info.value.message


def test_fuzz_regression_huge_obstacle_position():
    import dataclasses

    data = copy.deepcopy(SCENARIO_DATA["paper"])
    data["obstacle"][1]["s0_m"] = 4e302
    with pytest.raises(InputError, match=r"obstacle\[1\]\.s0_m = 4e\+302: is implausibly large"):
        parse_scenario(data, "fuzz.toml")
    # the start check itself does not overflow either (a Scenario built in code checks its start)
    sc = parse_scenario(SCENARIO_DATA["paper"], "paper.toml")
    far = dataclasses.replace(sc.obstacles[1], s0_m=4e302)
    dataclasses.replace(sc, obstacles=(sc.obstacles[0], far)).check_start()


def test_fuzz_regression_tyre_file_name_too_long():
    data = copy.deepcopy(VEHICLE_DATA["suv"])
    data["tyre"]["file"] = "t" * 300 + ".tir"
    with pytest.raises(InputError):
        _parse_vehicle(data, preset_path("suv"))
