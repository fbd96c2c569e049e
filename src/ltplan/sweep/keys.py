"""Field keys a sweep may vary: scenario-file keys and vehicle-file keys, by their file names.

Grammar (a key is a string in the sweep file's ``[axes]`` or ``[set]`` tables):

- ``TABLE.KEY``: a numeric key of a scenario file (:data:`ltplan.scenario.FILE_KEYS`), e.g.
  ``ego.speed_mps``, ``vehicle.cg_height_factor``, ``planner.a_y_max_g``, ``scenario.duration_s``;
- ``obstacle[I].KEY``: a numeric key of the scenario's obstacle ``I`` (from 0), e.g.
  ``obstacle[0].s0_m``;
- ``vehicle.TABLE.KEY``: a numeric key of the scenario's vehicle file
  (:data:`ltplan.vehicle.FILE_KEYS`), e.g. ``vehicle.mass.total_kg``; ``vehicle.friction_mu``
  is short for ``vehicle.tyre.friction_mu`` (the road friction coefficient mu).

Keys the sweep sets itself (``planner.model``, ``planner.horizon``, ``planner.solver``) and text
keys (names, road kind, point lists, weights) cannot be varied.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from ..scenario import FILE_KEYS as SCENARIO_KEYS
from ..vehicle import FILE_KEYS as VEHICLE_KEYS

#: Scenario-file keys that are not single numbers.
TEXT_KEYS = {
    "scenario": ("name", "description"),
    "road": ("kind", "direction", "x_m", "y_m"),
    "vehicle": ("preset", "file"),
    "planner": ("tyre", "weights"),
    "obstacle": ("name",),
}
#: Scenario-file keys the sweep file sets through ``[sweep]`` (planners, horizons, solver).
SET_BY_SWEEP = {"planner.model": "sweep.planners", "planner.horizon": "sweep.horizons",
                "planner.solver": "sweep.solver"}
#: Keys whose values must be integers.
INTEGER_KEYS = ("planner.max_iter",)
#: Vehicle-file keys that are not numbers.
VEHICLE_TEXT_KEYS = {"vehicle": ("name", "description", "source"), "tyre": ("file",)}
ALIASES = {"vehicle.friction_mu": "vehicle.tyre.friction_mu"}

_OBSTACLE = re.compile(r"obstacle\[(\d+)\]\.(\w+)")


@dataclass(frozen=True)
class FieldKey:
    """A parsed key: ``kind`` is ``scenario`` or ``vehicle``; ``table``/``name`` the file's table
    and key; ``index`` the obstacle number (``None`` for other tables); ``text`` the key as given."""

    text: str
    kind: str
    table: str
    name: str
    index: int | None = None

    @property
    def integer(self) -> bool:
        return self.text in INTEGER_KEYS


def known_keys() -> list[str]:
    """Every key a sweep may vary (obstacle keys with index ``I``), for messages and docs."""
    out = [f"{t}.{k}" for t, keys in SCENARIO_KEYS.items() if t != "obstacle" for k in keys
           if k not in TEXT_KEYS.get(t, ()) and f"{t}.{k}" not in SET_BY_SWEEP]
    out += [f"obstacle[I].{k}" for k in SCENARIO_KEYS["obstacle"] if k not in TEXT_KEYS["obstacle"]]
    out += [f"vehicle.{t}.{k}" for t, keys in VEHICLE_KEYS.items() for k in keys
            if k not in VEHICLE_TEXT_KEYS.get(t, ())]
    return out + list(ALIASES)


def parse_key(text: str) -> FieldKey:
    """The :class:`FieldKey` of ``text``; raises ``ValueError`` with the reason if it is unknown."""
    canonical = ALIASES.get(text, text)
    if canonical in SET_BY_SWEEP:
        raise ValueError(f"is set by {SET_BY_SWEEP[canonical]}, not as an axis")
    m = _OBSTACLE.fullmatch(canonical)
    if m:
        name = m.group(2)
        if name not in SCENARIO_KEYS["obstacle"] or name in TEXT_KEYS["obstacle"]:
            raise ValueError(_unknown(text))
        return FieldKey(text, "scenario", "obstacle", name, int(m.group(1)))
    parts = canonical.split(".")
    if len(parts) == 3 and parts[0] == "vehicle":
        table, name = parts[1], parts[2]
        if name in VEHICLE_KEYS.get(table, ()) and name not in VEHICLE_TEXT_KEYS.get(table, ()):
            return FieldKey(text, "vehicle", table, name)
        raise ValueError(_unknown(text))
    if len(parts) == 2:
        table, name = parts
        if table != "obstacle" and name in SCENARIO_KEYS.get(table, ()) and name not in TEXT_KEYS.get(table, ()):
            return FieldKey(text, "scenario", table, name)
    raise ValueError(_unknown(text))


def _unknown(text: str) -> str:
    import difflib

    keys = known_keys()
    hint = difflib.get_close_matches(text, keys, n=1)
    return "unknown key" + (f" (did you mean '{hint[0]}'?)" if hint else "") + \
        "; a numeric scenario key (ego.speed_mps, obstacle[0].s0_m, ...) or vehicle key (vehicle.mass.total_kg, ...)"
