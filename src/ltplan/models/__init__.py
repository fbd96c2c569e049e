"""The vehicle models: three planner models (particle, kinematic, double track = the new planner)
and the 8-DOF model, and the registry of planner models.

A planner model is a ``build`` function plus a :class:`~ltplan.models.traits.PlannerTraits`
object (see that module for the contract). Add one with :func:`register_planner_model`; the
planner, its solvers and the simulation then take it by name like the built-in ones.
"""

from __future__ import annotations

from ..errors import InputError
from . import double_track, eight_dof, kinematic, particle
from .base import VehicleModel, rk4
from .traits import REQUIRED_STATES, PlannerTraits

#: Registered planner models by canonical name, and the accepted spellings of their names.
_PLANNER_MODELS: dict[str, PlannerTraits] = {}
_ALIASES: dict[str, str] = {}


def register_planner_model(traits: PlannerTraits) -> None:
    """Register a planner model under ``traits.name`` (and ``traits.aliases``)."""
    if not traits.name:
        raise ValueError("a planner model needs a name (PlannerTraits.name)")
    _PLANNER_MODELS[traits.name] = traits
    for alias in (traits.name, *traits.aliases):
        _ALIASES[alias] = traits.name


for _module in (particle, kinematic, double_track):
    register_planner_model(_module.TRAITS)


def planner_models() -> tuple[str, ...]:
    """Names of the registered planner models."""
    return tuple(_PLANNER_MODELS)


def planner_name(name: str, source: str = "", field: str = "planner") -> str:
    """Canonical planner-model name, or an :class:`InputError` naming the choices."""
    try:
        return _ALIASES[name]
    except (KeyError, TypeError):
        choices = ", ".join(f"{n} ({'/'.join(t.aliases)})" if t.aliases else n for n, t in _PLANNER_MODELS.items())
        raise InputError(source, field, f"unknown planner; choose {choices}", name) from None


def planner_traits(name: str) -> PlannerTraits:
    """The traits of a registered planner model (any accepted spelling)."""
    return _PLANNER_MODELS[planner_name(name)]


def build_model(name: str, vehicle, **options) -> VehicleModel:
    """Build a model by name (a registered planner model, or ``eight_dof``).

    ``options``: ``sym`` (``ca.SX`` or ``ca.MX``), and the model's own (``tyre`` for the double
    track)."""
    if name == "eight_dof":
        return eight_dof.build(vehicle, **options)
    return planner_traits(name).build(vehicle, None, **options)


__all__ = ["VehicleModel", "PlannerTraits", "REQUIRED_STATES", "build_model", "planner_models", "planner_name",
           "planner_traits", "register_planner_model", "rk4"]
