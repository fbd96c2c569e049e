"""The four vehicle models: particle, kinematic, double track (the new planner) and 8-DOF."""

from __future__ import annotations

from ..errors import InputError
from ..vehicle import VehicleParams
from . import double_track, eight_dof, kinematic, particle
from .base import VehicleModel, rk4

PLANNER_MODELS = ("particle", "kinematic", "double_track")
#: Accepted spellings of the planner names on the command line and in scenario files.
PLANNER_ALIASES = {"particle": "particle", "kinematic": "kinematic", "double_track": "double_track",
                   "new": "double_track", "dt": "double_track"}


def planner_name(name: str, source: str = "", field: str = "planner") -> str:
    """Canonical planner-model name, or an :class:`InputError` naming the choices."""
    try:
        return PLANNER_ALIASES[name]
    except KeyError:
        raise InputError(source, field, "unknown planner; choose particle, kinematic or new (double_track)",
                         name) from None


def build_model(name: str, vehicle: VehicleParams, **options) -> VehicleModel:
    """Build a model by name (``particle``, ``kinematic``, ``double_track``/``new``, ``eight_dof``)."""
    if name == "eight_dof":
        return eight_dof.build(vehicle, **options)
    module = {"particle": particle, "kinematic": kinematic, "double_track": double_track}[planner_name(name)]
    return module.build(vehicle, **options)


__all__ = ["VehicleModel", "build_model", "planner_name", "PLANNER_MODELS", "rk4"]
