"""Shared fixtures for the vehicle, tyre and model tests."""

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
