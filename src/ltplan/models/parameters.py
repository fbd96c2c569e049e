"""Vehicle numbers as NLP parameters: one compiled planner serves every vehicle.

A planner model is built either from a numeric :class:`~ltplan.vehicle.VehicleParams` (the
vehicle's numbers become constants of the model's CasADi functions: simulation, logging) or from
:class:`VehicleSymbols` (the numbers are entries of a symbolic parameter vector, which the
model's functions take as a fourth input ``veh``: the NLP). Both go through the same model code,
so the two cannot disagree. :func:`vehicle_vector` gives the numeric vector for a vehicle, in
the order of :data:`VEHICLE_FIELDS` then :data:`TYRE_FIELDS`.

The eq. 7 tyre of the double-track model (``c1``, ``c2`` fitted to the vehicle's Magic Formula
tyre, ``p_Dy1``, ``p_Dy2``, ``F_z0``) is part of the vector, so a tyre change re-uses the
compiled solver too.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..tires import SimplifiedTyre
from ..vehicle import VehicleParams

#: The vehicle attributes the planner models read, in vector order (units as in VehicleParams).
VEHICLE_FIELDS = (
    "mass_kg", "yaw_inertia_kgm2", "l_f_m", "l_r_m", "h_cg_m", "h_rc_front_m", "h_rc_rear_m",
    "track_front_m", "track_rear_m", "roll_stiffness_front_Nm_per_rad", "roll_stiffness_rear_Nm_per_rad",
    "max_power_W", "max_steer_rad", "max_steer_rate_radps", "mu",
)
#: The eq. 7 tyre's coefficients (:class:`~ltplan.tires.SimplifiedTyre`), after the vehicle fields.
TYRE_FIELDS = ("c1", "c2", "pdy1", "pdy2", "fz0")
#: Length of the vehicle parameter vector.
N_VEHICLE_PARAMETERS = len(VEHICLE_FIELDS) + len(TYRE_FIELDS)


def planner_tyre(vehicle: VehicleParams) -> SimplifiedTyre:
    """The eq. 7 tyre for ``vehicle``: c1, c2 fitted to its Magic Formula K_y(Fz) (F5).

    Fit range: 0.25 x the lightest to 1.75 x the heaviest static wheel load, which covers the
    loads reached up to about 0.8 g for the presets.
    """
    fz_f, fz_r = vehicle.static_wheel_loads_N()
    return vehicle.tyre.fit_simplified((0.25 * min(fz_f, fz_r), 1.75 * max(fz_f, fz_r)))


class _VehicleView:
    """The derived quantities of a vehicle (wheelbase, roll-axis height, h', static wheel loads)
    from the fields of :data:`VEHICLE_FIELDS`: the same property code as VehicleParams."""

    wheelbase_m = VehicleParams.wheelbase_m
    h_roll_axis_m = VehicleParams.h_roll_axis_m
    h_prime_m = VehicleParams.h_prime_m
    static_wheel_loads_N = VehicleParams.static_wheel_loads_N


class VehicleSymbols(_VehicleView):
    """The attributes of a vehicle that the planner models read, as entries of a symbolic vector.

    Duck-types the part of :class:`~ltplan.vehicle.VehicleParams` the planner models use:
    every name in :data:`VEHICLE_FIELDS`, the derived quantities and :attr:`planner_tyre`.
    ``vector`` is the symbol itself (``ca.SX`` or ``ca.MX``), an input of the model's functions.
    """

    def __init__(self, sym=ca.SX, name: str = "veh"):
        self.vector = sym.sym(name, N_VEHICLE_PARAMETERS)
        for i, field in enumerate(VEHICLE_FIELDS):
            setattr(self, field, self.vector[i])
        n = len(VEHICLE_FIELDS)
        self.planner_tyre = SimplifiedTyre(*(self.vector[n + i] for i in range(len(TYRE_FIELDS))))
        self.name = name


class VehicleNumbers(_VehicleView):
    """The same attributes as :class:`VehicleSymbols`, as plain floats read from a numeric
    vehicle vector: a model built from it has the vehicle's numbers as constants (no ``veh``
    input), as a formulation written by hand with the numbers in it would."""

    def __init__(self, vector, name: str = "veh"):
        vector = np.asarray(vector, dtype=float).ravel()
        for i, field in enumerate(VEHICLE_FIELDS):
            setattr(self, field, float(vector[i]))
        n = len(VEHICLE_FIELDS)
        self.planner_tyre = SimplifiedTyre(*(float(vector[n + i]) for i in range(len(TYRE_FIELDS))))
        self.name = name


def vehicle_vector(vehicle: VehicleParams) -> np.ndarray:
    """The numeric parameter vector of ``vehicle`` (order: VEHICLE_FIELDS, TYRE_FIELDS)."""
    tyre = planner_tyre(vehicle)
    return np.array([float(getattr(vehicle, f)) for f in VEHICLE_FIELDS]
                    + [float(getattr(tyre, f)) for f in TYRE_FIELDS])


def is_symbolic(vehicle) -> bool:
    """True for :class:`VehicleSymbols` (models then take ``veh`` as a function input)."""
    return isinstance(vehicle, VehicleSymbols)


def tyre_of(vehicle) -> SimplifiedTyre:
    """The eq. 7 tyre of a vehicle (VehicleParams: fitted; VehicleSymbols / VehicleNumbers: its own)."""
    return vehicle.planner_tyre if isinstance(vehicle, _VehicleView) else planner_tyre(vehicle)
