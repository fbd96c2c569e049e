"""Scenarios from every supported source: a built-in name, an ltplan TOML file, or a CommonRoad
XML file (:mod:`ltplan.commonroad`, needs the ``commonroad`` extra).

This is ``ltplan.load_scenario``. It sits above both readers: :mod:`ltplan.scenario` reads
TOML and knows nothing of CommonRoad, whose reader builds :class:`~ltplan.scenario.Scenario`
objects.
"""

from __future__ import annotations

from pathlib import Path

from .scenario import Scenario
from .scenario import load_scenario as load_toml_scenario


def load_scenario(spec: str | Path) -> Scenario:
    """A built-in scenario by name (``paper``, ``curve``), a TOML scenario file, or a CommonRoad
    XML scenario (``.xml``: :func:`ltplan.commonroad.load_commonroad`)."""
    if str(spec).lower().endswith(".xml"):
        from .commonroad import load_commonroad

        return load_commonroad(str(spec))
    return load_toml_scenario(spec)
