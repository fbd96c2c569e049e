"""A case's scenario: the base scenario file with the case's values written in by file key, read
with the scenario loader (which checks every value), and its vehicle file changed the same way.

Scenario keys are written into a copy of the base file's TOML data and parsed by
:func:`ltplan.scenario.parse_scenario`; vehicle-file keys (``vehicle.TABLE.KEY``) into a copy of
the vehicle file's data, parsed by the vehicle loader, and the scenario's CG-height factor applied
to the result. A bad value is an :class:`~ltplan.errors.InputError` from those loaders.
"""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path

from ..errors import InputError
from ..fields import load_toml
from ..scenario import Scenario, parse_scenario
from ..vehicle import PRESETS, _parse_vehicle, preset_path
from .keys import FieldKey


def write_key(data: dict, key: FieldKey, value) -> None:
    """Set scenario-file ``key`` in the TOML data ``data`` (a dict, changed in place)."""
    if key.table == "obstacle":
        obstacles = data.get("obstacle", [])
        if not isinstance(obstacles, list) or key.index >= len(obstacles):
            raise InputError("", key.text, f"the scenario has {len(obstacles)} obstacles (numbered from 0)")
        obstacles[key.index][key.name] = value
        return
    table = data.setdefault(key.table, {})
    if not isinstance(table, dict):
        raise InputError("", key.text, f"[{key.table}] is not a table in the scenario")
    table[key.name] = value


def build_scenario(base: dict, source: str, settings: dict, values: list[tuple[FieldKey, object]],
                   codegen: bool) -> Scenario:
    """The scenario of one case.

    ``base``: the base scenario's TOML data (not changed); ``source``: its path or built-in
    name (relative vehicle files are found next to it); ``settings``: planner keys set by the
    sweep (``model``, ``horizon``, ``a_y_max_g``, ``solver``); ``values``: ``(key, value)``
    pairs (fixed values first, then the case's axis values).
    """
    data = copy.deepcopy(base)
    planner = data.setdefault("planner", {})
    planner.update(settings)
    vehicle_values = []
    for key, value in values:
        if key.kind == "vehicle":
            vehicle_values.append((key, value))
        else:
            write_key(data, key, value)
    src = source if source.endswith(".toml") else f"{source}.toml"
    sc = parse_scenario(data, src)
    if vehicle_values:
        sc = dataclasses.replace(sc, vehicle=_vehicle(sc, vehicle_values))
    # a case's result must not depend on the worker's load: a step budget of T_s (the real-time
    # default) would end slow steps on a busy worker in the fallback chain, so a case gets the
    # CPU-time limit as its budget unless its scenario sets one
    budget = sc.solver.time_budget_s if sc.solver.time_budget_s is not None else sc.solver.max_cpu_time_s
    return sc.with_solver(codegen=codegen, time_budget_s=budget)


def _vehicle(sc: Scenario, values: list[tuple[FieldKey, object]]):
    spec = sc.vehicle_spec
    path = preset_path(spec) if spec in PRESETS else Path(spec)
    data = copy.deepcopy(load_toml(path))
    for key, value in values:
        table = data.setdefault(key.table, {})
        table[key.name] = value
    vehicle = _parse_vehicle(data, path)
    return vehicle if sc.cg_height_factor == 1.0 else vehicle.with_cg_height_factor(sc.cg_height_factor)
