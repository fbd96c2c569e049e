"""The result type of the sine-steer comparison (experiment 1) and its peak metric.

It lives here, below :mod:`ltplan.experiments` (which produces it) and :mod:`ltplan.plots`
(which draws it), so neither has to import the other.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .metrics import peak_abs_g


@dataclass
class SineSteerResult:
    """Time histories of one sine-steer run (SI units) and the error metrics.

    ``planner`` and ``eight_dof`` map signal names (``yaw_rate`` [rad/s], ``lat_acc`` [m/s^2],
    ``v_y`` [m/s], ``roll`` [rad], ``Fz`` (n x 4) [N], ``speed`` [m/s], ``F_X`` [N]) to arrays
    over ``t`` [s]; ``nrmse`` holds :func:`ltplan.analysis.metrics.nrmse` per compared signal.
    """

    vehicle: str
    amplitude_rad: float
    frequency_hz: float
    speed_mps: float
    t: np.ndarray
    delta: np.ndarray
    planner: dict[str, np.ndarray]
    eight_dof: dict[str, np.ndarray]
    nrmse: dict[str, float] = field(default_factory=dict)

    @property
    def peak_lat_acc_g(self) -> float:
        """Peak |lateral acceleration| of the 8-DOF model [g]."""
        return peak_abs_g(self.eight_dof["lat_acc"])


def peak_lat_acc_g(result: SineSteerResult) -> tuple[float, float]:
    """Peak |lateral acceleration| [g] of (8-DOF model, planner model)."""
    return peak_abs_g(result.eight_dof["lat_acc"]), peak_abs_g(result.planner["lat_acc"])
