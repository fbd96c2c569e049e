"""Shared fixtures for the vehicle, tyre and model tests, and the built-in scenarios' own runs."""

from __future__ import annotations

import numpy as np
import pytest

from ltplan.models import build_model
from ltplan.vehicle import VehicleParams, load_vehicle


@pytest.fixture(scope="session")
def suv() -> VehicleParams:
    """The SUV preset (the paper's vehicle type)."""
    return load_vehicle("suv")


@pytest.fixture(scope="session")
def models(suv):
    """The four models of the SUV, built once (double track with the smooth tyre)."""
    return {
        "particle": build_model("particle", suv),
        "kinematic": build_model("kinematic", suv),
        "double_track": build_model("double_track", suv, tyre="smooth"),
        "double_track_exact": build_model("double_track", suv, tyre="exact"),
        "eight_dof": build_model("eight_dof", suv),
    }


@pytest.fixture(scope="session")
def wheel_torque_share(suv) -> np.ndarray:
    """Fraction of the total drive force per wheel (fl, fr, rl, rr), split by static axle load."""
    fz_f, fz_r = suv.static_wheel_loads_N()
    return np.array([fz_f, fz_f, fz_r, fz_r]) / (2 * (fz_f + fz_r))


@pytest.fixture(scope="session")
def scenario_run(tmp_path_factory):
    """``scenario_run(name, model="new")``: ``(scenario, run)`` of the built-in scenario ``name``
    as it is loaded, with the planner ``model`` (at the scenario's N = 25, over its own duration;
    ``run``: the RunOutput of :func:`ltplan.runner.run_to_dir`, i.e. the log and ``ltplan run``'s
    CSV ``{name}_{canonical model name}.csv``, summary and plan side file, without plots). Each run once per
    session: these runs are driven by more than one test (the viewer's target pages, the
    CommonRoad round trips, the planner's curve test), which used to simulate them each on their own."""
    from ltplan.runner import run_to_dir
    from ltplan.scenario import load_scenario

    runs = {}

    def get(name: str, model: str = "new"):
        sc = load_scenario(name).with_planner(model=model)
        key = (name, sc.planner.model)
        if key not in runs:
            runs[key] = (sc, run_to_dir(sc, tmp_path_factory.mktemp(f"scenario_{name}"), f"{name}_{key[1]}",
                                        plots=False))
        return runs[key]

    return get
