"""Vehicle parameters: an immutable, validated, SI-unit parameter set, its TOML files and presets.

Vehicle file format (TOML; every key carries its unit in its name; all tables and keys below are
required except ``[vehicle]`` text fields and ``[tyre].friction_mu``; unknown keys are errors)::

    [vehicle]     name, description, source                 (strings)
    [mass]        total_kg, sprung_kg
    [inertia]     yaw_kgm2 (total, about CG), roll_sprung_kgm2 (sprung mass about its CG)
    [geometry]    cg_to_front_axle_m (l_f), cg_to_rear_axle_m (l_r), cg_height_m (h_cg),
                  sprung_cg_height_m, roll_centre_height_front_m, roll_centre_height_rear_m,
                  track_front_m, track_rear_m, length_m, width_m
    [suspension]  roll_stiffness_front_Nm_per_rad, roll_stiffness_rear_Nm_per_rad,
                  roll_damping_front_Nms_per_rad, roll_damping_rear_Nms_per_rad
    [wheel]       radius_m, spin_inertia_kgm2
    [limits]      max_power_W, max_steer_rad, max_steer_rate_radps
    [tyre]        file (preset tyre name or .tir path, relative to the vehicle file),
                  friction_mu (road friction, default 1.0)

The presets ``suv``, ``sedan`` and ``van`` live in ``ltplan/data/vehicles``; each cites its source.

Roll stiffness and damping are the suspension's, per axle, about the roll axis: springs and
anti-roll bars (stiffness) and dampers (damping).  They do not include the tyres' vertical or
lateral compliance, which the models do not represent (the wheels do not deflect vertically), so
a vehicle measured as a whole (suspension and tyres in series) should be given its measured
total roll stiffness here, knowing that the tyre share is then lumped into the suspension.  The
presets give suspension-only values (CommonRoad: springs and anti-roll bars; SUV: assumed).

Loading a vehicle reads its tyre file: what the reader converted (sign convention, units, clamped
curvature, ...) is in ``tyre.notes`` and what ltplan ignores in the file in
``tyre.unmodelled_description``; :meth:`VehicleParams.describe` prints both.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from .errors import InputError
from .fields import Table, load_toml
from .tires import MagicFormulaTyre, load_tyre

from .constants import G  # noqa: F401  (re-exported: ltplan.vehicle.G)

PRESETS = ("suv", "sedan", "van")


@dataclass(frozen=True)
class VehicleParams:
    """Everything the four vehicle models need, in SI units.

    Attributes (symbol of ``docs/model.md`` §1 in brackets)
    -------------------------------------------------------
    mass_kg [m], sprung_mass_kg [m_s]; yaw_inertia_kgm2 [I_z];
    roll_inertia_sprung_kgm2 [I_xs, sprung mass about its own CG];
    l_f_m, l_r_m [CG to front / rear axle]; h_cg_m [total CG height];
    h_cg_sprung_m [sprung CG height above ground]; h_rc_front_m, h_rc_rear_m [roll-centre heights];
    track_front_m, track_rear_m [t_f, t_r]; length_m, width_m [body footprint];
    roll_stiffness_front/rear_Nm_per_rad [K_phi_f, K_phi_r];
    roll_damping_front/rear_Nms_per_rad [C_phi_f, C_phi_r];
    wheel_radius_m [R_e]; wheel_inertia_kgm2 [I_w]; max_power_W [P_max];
    max_steer_rad [delta_max]; max_steer_rate_radps [deltadot_max]; mu [road friction];
    tyre [Magic Formula tyre shared by all four wheels].
    """

    name: str
    mass_kg: float
    sprung_mass_kg: float
    yaw_inertia_kgm2: float
    roll_inertia_sprung_kgm2: float
    l_f_m: float
    l_r_m: float
    h_cg_m: float
    h_cg_sprung_m: float
    h_rc_front_m: float
    h_rc_rear_m: float
    track_front_m: float
    track_rear_m: float
    length_m: float
    width_m: float
    roll_stiffness_front_Nm_per_rad: float
    roll_stiffness_rear_Nm_per_rad: float
    roll_damping_front_Nms_per_rad: float
    roll_damping_rear_Nms_per_rad: float
    wheel_radius_m: float
    wheel_inertia_kgm2: float
    max_power_W: float
    max_steer_rad: float
    max_steer_rate_radps: float
    mu: float
    tyre: MagicFormulaTyre = field(repr=False)
    description: str = ""
    source: str = ""
    source_file: str = ""

    def __post_init__(self) -> None:
        self._validate()

    # -- derived quantities ---------------------------------------------------------------
    @property
    def wheelbase_m(self) -> float:
        """L = l_f + l_r [m]."""
        return self.l_f_m + self.l_r_m

    @property
    def unsprung_mass_kg(self) -> float:
        return self.mass_kg - self.sprung_mass_kg

    @property
    def h_roll_axis_m(self) -> float:
        """Roll-axis height under the CG, h_ra = (h_rf l_r + h_rr l_f) / L [m] (F3)."""
        return (self.h_rc_front_m * self.l_r_m + self.h_rc_rear_m * self.l_f_m) / self.wheelbase_m

    @property
    def h_prime_m(self) -> float:
        """CG height above the roll axis, h' = h_cg - h_ra [m] (F3)."""
        return self.h_cg_m - self.h_roll_axis_m

    @property
    def h_sprung_arm_m(self) -> float:
        """Sprung-CG height above the roll axis [m] (8-DOF roll arm)."""
        return self.h_cg_sprung_m - self.h_roll_axis_m

    @property
    def roll_stiffness_Nm_per_rad(self) -> float:
        return self.roll_stiffness_front_Nm_per_rad + self.roll_stiffness_rear_Nm_per_rad

    def static_wheel_loads_N(self) -> tuple[float, float]:
        """Static vertical load per wheel (front, rear) [N], eq. 5 with a_x = a_y = 0."""
        L = self.wheelbase_m
        return (self.mass_kg * G * self.l_r_m / (2 * L), self.mass_kg * G * self.l_f_m / (2 * L))

    def understeer_gradient_rad_per_mps2(self) -> float:
        """Linear-bicycle understeer gradient K_us = m/L (l_r/C_f - l_f/C_r) [rad/(m/s^2)].

        C_f, C_r are the axle cornering stiffnesses (two wheels) of the Magic Formula tyre at the
        static loads.
        """
        fz_f, fz_r = self.static_wheel_loads_N()
        c_f = 2 * self.tyre.cornering_stiffness(fz_f, self.mu)
        c_r = 2 * self.tyre.cornering_stiffness(fz_r, self.mu)
        return self.mass_kg / self.wheelbase_m * (self.l_r_m / c_f - self.l_f_m / c_r)

    # -- variants ---------------------------------------------------------------------------
    def with_cg_height_factor(self, factor: float) -> "VehicleParams":
        """The same vehicle with its CG height scaled, h_cg -> factor * h_cg (paper: 0.95, 1.05).

        Only the CG height changes: mass, inertias and roll-centre heights stay. The sprung CG
        moves with it so that the total CG stays consistent with an unchanged unsprung mass:
        ``dh_sprung = (m / m_s) dh_cg``.
        """
        if not (isinstance(factor, (int, float)) and math.isfinite(factor) and factor > 0):
            raise InputError("", "cg_height_factor", "must be a positive number", factor)
        dh = (factor - 1.0) * self.h_cg_m
        return dataclasses.replace(
            self,
            name=f"{self.name}@{factor:g}h_cg",
            h_cg_m=self.h_cg_m + dh,
            h_cg_sprung_m=self.h_cg_sprung_m + dh * self.mass_kg / self.sprung_mass_kg,
            description=f"{self.description} (CG height x {factor:g})",
        )

    # -- validation -------------------------------------------------------------------------
    def _validate(self) -> None:
        src = self.source_file
        positive = {
            "mass.total_kg": self.mass_kg,
            "mass.sprung_kg": self.sprung_mass_kg,
            "inertia.yaw_kgm2": self.yaw_inertia_kgm2,
            "inertia.roll_sprung_kgm2": self.roll_inertia_sprung_kgm2,
            "geometry.cg_height_m": self.h_cg_m,
            "geometry.sprung_cg_height_m": self.h_cg_sprung_m,
            "geometry.track_front_m": self.track_front_m,
            "geometry.track_rear_m": self.track_rear_m,
            "geometry.length_m": self.length_m,
            "geometry.width_m": self.width_m,
            "suspension.roll_stiffness_front_Nm_per_rad": self.roll_stiffness_front_Nm_per_rad,
            "suspension.roll_stiffness_rear_Nm_per_rad": self.roll_stiffness_rear_Nm_per_rad,
            "wheel.radius_m": self.wheel_radius_m,
            "wheel.spin_inertia_kgm2": self.wheel_inertia_kgm2,
            "limits.max_power_W": self.max_power_W,
            "limits.max_steer_rad": self.max_steer_rad,
            "limits.max_steer_rate_radps": self.max_steer_rate_radps,
            "tyre.friction_mu": self.mu,
        }
        nonnegative = {
            "suspension.roll_damping_front_Nms_per_rad": self.roll_damping_front_Nms_per_rad,
            "suspension.roll_damping_rear_Nms_per_rad": self.roll_damping_rear_Nms_per_rad,
            "geometry.roll_centre_height_front_m": self.h_rc_front_m,
            "geometry.roll_centre_height_rear_m": self.h_rc_rear_m,
        }
        anything = {"geometry.cg_to_front_axle_m": self.l_f_m, "geometry.cg_to_rear_axle_m": self.l_r_m}
        for key, value in {**positive, **nonnegative, **anything}.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InputError(src, key, "must be a finite number", value)
        for key, value in positive.items():
            if value <= 0:
                raise InputError(src, key, "must be positive", value)
        for key, value in nonnegative.items():
            if value < 0:
                raise InputError(src, key, "must not be negative", value)
        if self.sprung_mass_kg >= self.mass_kg:
            raise InputError(src, "mass.sprung_kg", f"must be less than mass.total_kg = {self.mass_kg:g}",
                             self.sprung_mass_kg)
        if self.wheelbase_m <= 0:
            raise InputError(src, "geometry.cg_to_front_axle_m + cg_to_rear_axle_m",
                             "the wheelbase l_f + l_r must be positive", self.wheelbase_m)
        if self.l_f_m <= 0 or self.l_r_m <= 0:
            key = "geometry.cg_to_front_axle_m" if self.l_f_m <= 0 else "geometry.cg_to_rear_axle_m"
            raise InputError(src, key, "the CG must lie between the axles (must be positive)",
                             self.l_f_m if self.l_f_m <= 0 else self.l_r_m)
        if self.h_prime_m <= 0:
            raise InputError(src, "geometry.cg_height_m",
                             f"CG is not above the roll axis (roll-axis height under the CG is "
                             f"{self.h_roll_axis_m:.3f} m)", self.h_cg_m)
        if self.h_sprung_arm_m <= 0:
            raise InputError(src, "geometry.sprung_cg_height_m",
                             f"sprung CG is not above the roll axis ({self.h_roll_axis_m:.3f} m)",
                             self.h_cg_sprung_m)
        m_g_h = self.mass_kg * G * self.h_prime_m
        if self.roll_stiffness_Nm_per_rad <= m_g_h:
            raise InputError(src, "suspension.roll_stiffness_front_Nm_per_rad + roll_stiffness_rear_Nm_per_rad",
                             f"roll stiffness cannot hold the body: K_phi_f + K_phi_r must exceed "
                             f"m g h' = {m_g_h:.0f} N m/rad", self.roll_stiffness_Nm_per_rad)
        if self.max_steer_rad >= math.pi / 2:
            raise InputError(src, "limits.max_steer_rad", "must be below pi/2 rad", self.max_steer_rad)
        if self.width_m > 2 * min(self.track_front_m, self.track_rear_m) + 1.0:
            raise InputError(src, "geometry.width_m", "is implausibly wide for the track widths", self.width_m)

    # -- presentation -----------------------------------------------------------------------
    def describe(self) -> str:
        """Multi-line listing of every value with its unit (for ``ltplan vehicles NAME``)."""
        fz_f, fz_r = self.static_wheel_loads_N()
        rows = [
            ("total mass", self.mass_kg, "kg"), ("sprung mass", self.sprung_mass_kg, "kg"),
            ("yaw inertia", self.yaw_inertia_kgm2, "kg m^2"),
            ("sprung roll inertia", self.roll_inertia_sprung_kgm2, "kg m^2"),
            ("CG to front axle l_f", self.l_f_m, "m"), ("CG to rear axle l_r", self.l_r_m, "m"),
            ("wheelbase L", self.wheelbase_m, "m"),
            ("CG height h_cg", self.h_cg_m, "m"), ("sprung CG height", self.h_cg_sprung_m, "m"),
            ("roll-centre height front", self.h_rc_front_m, "m"),
            ("roll-centre height rear", self.h_rc_rear_m, "m"),
            ("roll-axis height under CG", self.h_roll_axis_m, "m"),
            ("track front", self.track_front_m, "m"), ("track rear", self.track_rear_m, "m"),
            ("length", self.length_m, "m"), ("width", self.width_m, "m"),
            ("roll stiffness front", self.roll_stiffness_front_Nm_per_rad, "N m/rad"),
            ("roll stiffness rear", self.roll_stiffness_rear_Nm_per_rad, "N m/rad"),
            ("roll damping front", self.roll_damping_front_Nms_per_rad, "N m s/rad"),
            ("roll damping rear", self.roll_damping_rear_Nms_per_rad, "N m s/rad"),
            ("wheel radius", self.wheel_radius_m, "m"), ("wheel spin inertia", self.wheel_inertia_kgm2, "kg m^2"),
            ("max power", self.max_power_W / 1000, "kW"), ("max road-wheel angle", self.max_steer_rad, "rad"),
            ("max steering rate", self.max_steer_rate_radps, "rad/s"), ("road friction mu", self.mu, "-"),
            ("static load per front wheel", fz_f, "N"), ("static load per rear wheel", fz_r, "N"),
            ("understeer gradient", math.degrees(self.understeer_gradient_rad_per_mps2()) * G, "deg/g"),
        ]
        head = [f"{self.name}: {self.description}"]
        if self.source:
            head.append(f"source: {self.source}")
        head.append(f"tyre: {self.tyre.name}")
        width = max(len(r[0]) for r in rows)
        body = [f"  {label:<{width}}  {value:>12.6g}  {unit}" for label, value, unit in rows]
        tail = []
        if self.tyre.notes:
            tail.append(f"tyre file notes ({self.tyre.name}):")
            tail += [f"  - {note}" for note in self.tyre.notes]
        if self.tyre.unmodelled_description:
            tail.append(f"tyre coefficients: {self.tyre.unmodelled_description}")
        return "\n".join(head + body + tail)


# -- files ----------------------------------------------------------------------------------

def preset_path(name: str) -> Path:
    """Path of a preset vehicle file (``suv``, ``sedan``, ``van``)."""
    if name not in PRESETS:
        raise InputError("", "vehicle", f"unknown preset; choose one of {', '.join(PRESETS)} or give a .toml file",
                         name)
    return Path(str(resources.files("ltplan") / "data" / "vehicles" / f"{name}.toml"))


def load_vehicle(spec: str | Path, cg_height_factor: float = 1.0) -> VehicleParams:
    """Load a vehicle from a preset name or a TOML file, optionally with a CG-height variant."""
    text = str(spec)
    path = preset_path(text) if text in PRESETS else Path(text)
    if text not in PRESETS and not path.suffix:
        preset_path(text)  # raises "unknown preset" for a bare unknown name
    vehicle = _parse_vehicle(load_toml(path), path)
    return vehicle if cg_height_factor == 1.0 else vehicle.with_cg_height_factor(cg_height_factor)


#: The keys of every table of a vehicle file (checked before reading, see ``Table.expect``).
FILE_KEYS = {
    "vehicle": ("name", "description", "source"),
    "mass": ("total_kg", "sprung_kg"),
    "inertia": ("yaw_kgm2", "roll_sprung_kgm2"),
    "geometry": ("cg_to_front_axle_m", "cg_to_rear_axle_m", "cg_height_m", "sprung_cg_height_m",
                 "roll_centre_height_front_m", "roll_centre_height_rear_m", "track_front_m",
                 "track_rear_m", "length_m", "width_m"),
    "suspension": ("roll_stiffness_front_Nm_per_rad", "roll_stiffness_rear_Nm_per_rad",
                   "roll_damping_front_Nms_per_rad", "roll_damping_rear_Nms_per_rad"),
    "wheel": ("radius_m", "spin_inertia_kgm2"),
    "limits": ("max_power_W", "max_steer_rad", "max_steer_rate_radps"),
    "tyre": ("file", "friction_mu"),
}


def _parse_vehicle(data: dict, path: Path) -> VehicleParams:
    src = path.name
    top = Table(data, src).expect(tuple(FILE_KEYS))
    meta = top.table("vehicle", required=False, keys=FILE_KEYS["vehicle"]) or Table({}, src, "vehicle")
    mass, inertia, geo, susp, wheel, limits, tyre = (
        top.table(name, keys=FILE_KEYS[name])
        for name in ("mass", "inertia", "geometry", "suspension", "wheel", "limits", "tyre"))
    values = dict(
        name=meta.string("name", path.stem),
        description=meta.string("description", ""),
        source=meta.string("source", ""),
        mass_kg=mass.number("total_kg"),
        sprung_mass_kg=mass.number("sprung_kg"),
        yaw_inertia_kgm2=inertia.number("yaw_kgm2"),
        roll_inertia_sprung_kgm2=inertia.number("roll_sprung_kgm2"),
        l_f_m=geo.number("cg_to_front_axle_m"),
        l_r_m=geo.number("cg_to_rear_axle_m"),
        h_cg_m=geo.number("cg_height_m"),
        h_cg_sprung_m=geo.number("sprung_cg_height_m"),
        h_rc_front_m=geo.number("roll_centre_height_front_m"),
        h_rc_rear_m=geo.number("roll_centre_height_rear_m"),
        track_front_m=geo.number("track_front_m"),
        track_rear_m=geo.number("track_rear_m"),
        length_m=geo.number("length_m"),
        width_m=geo.number("width_m"),
        roll_stiffness_front_Nm_per_rad=susp.number("roll_stiffness_front_Nm_per_rad"),
        roll_stiffness_rear_Nm_per_rad=susp.number("roll_stiffness_rear_Nm_per_rad"),
        roll_damping_front_Nms_per_rad=susp.number("roll_damping_front_Nms_per_rad"),
        roll_damping_rear_Nms_per_rad=susp.number("roll_damping_rear_Nms_per_rad"),
        wheel_radius_m=wheel.number("radius_m"),
        wheel_inertia_kgm2=wheel.number("spin_inertia_kgm2"),
        max_power_W=limits.number("max_power_W"),
        max_steer_rad=limits.number("max_steer_rad"),
        max_steer_rate_radps=limits.number("max_steer_rate_radps"),
        mu=tyre.number("friction_mu", 1.0),
    )
    tyre_file = tyre.string("file")
    for table in (meta, mass, inertia, geo, susp, wheel, limits, tyre):
        table.finish()
    try:
        tyre_model = load_tyre(tyre_file, relative_to=path.parent)
    except InputError as exc:
        if exc.source:
            raise
        raise InputError(src, "tyre.file", exc.reason, tyre_file) from None
    return VehicleParams(**values, tyre=tyre_model, source_file=src)


def list_presets() -> list[VehicleParams]:
    return [load_vehicle(name) for name in PRESETS]
