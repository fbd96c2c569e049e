"""ltplan: vehicle-aware NMPC motion planning (Ahmed & Shim), with an 8-DOF vehicle model.

Run a scenario from Python::

    import ltplan
    scenario = ltplan.load_scenario("paper")        # or a .toml file
    log = ltplan.simulate(scenario)                 # SimLog: one row per planner step

The working set (see ``docs/api.md``):

- :func:`load_vehicle`, :func:`load_scenario`, :class:`Scenario` (with its vehicle resolved);
- :class:`PlannerConfig` (the problem: model, horizon, weights, limits), :class:`Weights`,
  :class:`SolverOptions` (the solver: back end, limits, code generation, warm start);
- :class:`Planner` (receding horizon with warm start and a fallback chain), :func:`simulate`,
  :class:`SimLog`, :class:`EightDofPlant` (closed loop on the 8-DOF vehicle);
- :func:`available_solvers` (the registered solver back ends);
- for scenarios written in code: :class:`Obstacle`, :class:`StraightRoad`, :class:`SegmentRoad`
  (``SegmentRoad.curve``), :class:`SplineRoad`, :class:`VehicleParams`.

Everything else is private by convention; the modules are documented for those who extend
ltplan (a planner model: :mod:`ltplan.models.traits`; a solver back end: :mod:`ltplan.solvers`).
Names are imported on first use, so ``import ltplan`` itself stays light.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

#: Public name -> module that defines it.
_PUBLIC = {
    "load_vehicle": "ltplan.vehicle",
    "VehicleParams": "ltplan.vehicle",
    "load_scenario": "ltplan.loading",
    "Scenario": "ltplan.scenario",
    "PlannerConfig": "ltplan.config",
    "Weights": "ltplan.config",
    "SolverOptions": "ltplan.config",
    "Planner": "ltplan.planner",
    "simulate": "ltplan.simulation",
    "SimLog": "ltplan.simulation",
    "EightDofPlant": "ltplan.closedloop",
    "available_solvers": "ltplan.solvers",
    "Obstacle": "ltplan.obstacles",
    "TrajectoryObstacle": "ltplan.obstacles",
    "StraightRoad": "ltplan.road",
    "SegmentRoad": "ltplan.road",
    "SplineRoad": "ltplan.road",
}

__all__ = sorted(_PUBLIC) + ["__version__"]


def __getattr__(name: str):
    if name in _PUBLIC:
        value = getattr(importlib.import_module(_PUBLIC[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'ltplan' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_PUBLIC))
