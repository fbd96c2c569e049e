"""Display labels of runs: the names a user types and reads, for console output, plots and report."""

from __future__ import annotations

#: The planner names of the command line (``ltplan run --planner``) per planner model.
PLANNER_NAMES = {"particle": "particle", "kinematic": "kinematic", "double_track": "new"}


def planner_display_name(model: str) -> str:
    """The command-line name of a planner model (``double_track`` -> ``new``)."""
    return PLANNER_NAMES.get(model, model)
