"""The sweep file (TOML): what is varied, how it is sampled, and how it is run (format: docs/sweep.md).

::

    [sweep]
    name = "envelope"
    scenario = "paper"                 # built-in scenario or a .toml file (relative to this file)
    planners = ["particle", "kinematic", "new"]
    horizons = [13, {n = 25, a_y_max_g = 0.3}]   # N, optionally with its |a_y| limit [g]
    plants = ["eight_dof"]             # "own" (the planner's own model) and/or "eight_dof"
    codegen = true                     # compiled solvers (default true)

    [set]                              # fixed changes to the base scenario, by file key
    "scenario.duration_s" = 20.0

    [axes]                             # the varied keys (docs/sweep.md lists them)
    "ego.speed_mps" = {from = 15, to = 30, step = 2.5, also = ["ego.reference_speed_mps"]}
    "vehicle.cg_height_factor" = [0.9, 1.0, 1.1, 1.2, 1.3]

    [sample]
    method = "grid"                    # grid | random | lhs (Latin hypercube)
    size = 20                          # points for random / lhs
    seed = 1

    [map]
    x = "ego.speed_mps"                # the two axes of the outcome maps
    y = "vehicle.cg_height_factor"

Everything is checked when the file is read (:func:`load_sweep`); problems are one-line
:class:`~ltplan.errors.InputError` naming the sweep file, the key and the reason.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from ..errors import InputError
from ..fields import Table, load_toml
from ..models import planner_name
from .keys import FieldKey, parse_key

BUILT_IN = ("quick", "envelope")
PLANTS = ("own", "eight_dof")
METHODS = ("grid", "random", "lhs")
AXIS_KEYS = ("values", "from", "to", "step", "count", "also")
#: Most points one axis may hold and most cases one sweep may have (a guard against typos).
MAX_AXIS_POINTS = 10_000
MAX_CASES = 1_000_000


@dataclass(frozen=True)
class Horizon:
    """A planner horizon N and its optional lateral-acceleration limit [g] (None: no limit)."""

    n: int
    a_y_max_g: float | None = None


@dataclass(frozen=True)
class Axis:
    """One varied key: either explicit ``values`` or a range ``[lo, hi]`` (random / lhs only);
    ``also``: further keys set to the same value (e.g. the reference speed with the speed)."""

    key: FieldKey
    values: tuple[float, ...] | None = None
    lo: float | None = None
    hi: float | None = None
    also: tuple[FieldKey, ...] = ()

    @property
    def name(self) -> str:
        return self.key.text


@dataclass(frozen=True)
class SweepSpec:
    """A checked sweep file. ``scenario``: the base scenario's TOML data, ``scenario_source`` its
    path (or built-in name); ``digest``: SHA-256 of the sweep file's text (a resumed sweep must
    be the same sweep)."""

    name: str
    source: str
    description: str
    scenario_source: str
    scenario: dict
    planners: tuple[str, ...]
    horizons: tuple[Horizon, ...]
    plants: tuple[str, ...]
    solver: str
    codegen: bool
    fixed: tuple[tuple[FieldKey, float], ...]
    axes: tuple[Axis, ...]
    method: str = "grid"
    size: int | None = None
    seed: int = 0
    map_x: str | None = None
    map_y: str | None = None
    digest: str = ""
    text: str = field(default="", repr=False)

    @property
    def axis_names(self) -> tuple[str, ...]:
        return tuple(a.name for a in self.axes)

    def error(self, key: str, reason: str, value: object = ...) -> InputError:
        return InputError(self.source, key, reason, value)


def sweep_path(name: str) -> Path:
    return Path(str(resources.files("ltplan.sweep") / "data" / f"{name}.toml"))


def load_sweep(spec: str | Path) -> SweepSpec:
    """A built-in sweep by name (``quick``, ``envelope``) or a sweep file."""
    text = str(spec)
    if text in BUILT_IN:
        path = sweep_path(text)
    else:
        path = Path(text)
        if not path.suffix and not path.exists():
            raise InputError("", "sweep", f"unknown sweep; built in: {', '.join(BUILT_IN)}, or give a .toml file", text)
    data = load_toml(path)
    raw = path.read_text(encoding="utf-8")
    return parse_sweep(data, path.name, path.parent, raw, builtin=text in BUILT_IN)


def parse_sweep(data: dict, src: str, base_dir: Path, raw: str = "", builtin: bool = False) -> SweepSpec:
    """Check a parsed sweep file (``src`` names it in messages; relative paths from ``base_dir``)."""
    from ..scenario import BUILT_IN as SCENARIOS, scenario_path
    from ..solvers import available_solvers

    top = Table(data, src).expect(("sweep", "set", "axes", "sample", "map"))
    sw = top.table("sweep", keys=("name", "description", "scenario", "planners", "horizons", "plants", "solver",
                                  "codegen"))
    name = sw.string("name")
    description = sw.string("description", "")
    scenario = sw.string("scenario", "paper")
    if scenario in SCENARIOS:
        scenario_file = scenario_path(scenario)
        scenario_source = scenario
    else:
        scenario_file = Path(scenario) if Path(scenario).is_absolute() else base_dir / scenario
        if scenario_file.suffix != ".toml":
            raise sw.error("scenario", f"must be a built-in scenario ({', '.join(SCENARIOS)}) or a .toml file",
                           scenario)
        if not scenario_file.exists():
            raise sw.error("scenario", f"file not found ({scenario_file})", scenario)
        scenario_source = str(scenario_file.resolve())
    scenario_data = load_toml(scenario_file)

    planners = _strings(sw, "planners", ["new"])
    try:
        planners = tuple(dict.fromkeys(planner_name(p) for p in planners))
    except InputError as exc:
        raise sw.error("planners", exc.reason, exc.value) from None
    horizons = _horizons(sw)
    plants = tuple(dict.fromkeys(_strings(sw, "plants", ["own"])))
    for p in plants:
        if p not in PLANTS:
            raise sw.error("plants", f"unknown plant; choose from {', '.join(PLANTS)}", p)
    solver = sw.string("solver", "ipopt", choices=available_solvers())
    codegen = sw.boolean("codegen", True)
    sw.finish()

    fixed = []
    set_t = top.table("set", required=False)
    for key, value in _flatten(set_t.data if set_t else {}, set_t):
        fk = _key(src, f"set.{key}", key)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise InputError(src, f"set.{key}", "must be a finite number", value)
        fixed.append((fk, _integral(src, f"set.{key}", fk, value)))

    axes = []
    axes_t = top.table("axes", required=False)
    for key, value in _flatten(axes_t.data if axes_t else {}, axes_t):
        axes.append(_axis(src, key, value))
    names = [a.name for a in axes] + [k.text for a in axes for k in a.also]
    for key in names:
        if names.count(key) > 1:
            raise InputError(src, f"axes.{key}", "is varied twice (as an axis or in another axis's also)")
        if key in [k.text for k, _ in fixed]:
            raise InputError(src, f"axes.{key}", "is also fixed in [set]")

    sample = top.table("sample", required=False, keys=("method", "size", "seed")) or Table({}, src, "sample")
    method = sample.string("method", "grid", choices=METHODS)
    size = sample.integer("size", None, lo=1, hi=MAX_CASES) if method != "grid" else None
    if method == "grid" and sample.has("size"):
        raise sample.error("size", "is only for method = random or lhs (a grid has every combination)",
                           sample.data["size"])
    if method != "grid" and size is None:
        raise sample.error("size", f"is required for method = {method}")
    seed = sample.integer("seed", 0, lo=0)
    sample.finish()
    for a in axes:
        if method == "grid" and a.values is None:
            raise InputError(src, f"axes.{a.name}", "a grid needs values or a step or count, not only from/to")
        if method == "lhs" and a.values is None and a.lo == a.hi:
            raise InputError(src, f"axes.{a.name}", "from and to must differ")

    map_t = top.table("map", required=False, keys=("x", "y")) or Table({}, src, "map")
    defaults = [a.name for a in axes]
    map_x = map_t.string("x", defaults[0] if defaults else None)
    map_y = map_t.string("y", defaults[1] if len(defaults) > 1 else None)
    for key, value in (("x", map_x), ("y", map_y)):
        if value is not None and value not in defaults:
            raise map_t.error(key, f"must be one of the axes ({', '.join(defaults) or 'none'})", value)
    if map_x is not None and map_x == map_y:
        raise map_t.error("y", "must differ from map.x", map_y)
    map_t.finish()
    top.finish()

    digest = hashlib.sha256(raw.encode("utf-8")).hexdigest()
    return SweepSpec(name=name, source=src, description=description, scenario_source=scenario_source,
                     scenario=scenario_data, planners=planners, horizons=horizons, plants=plants, solver=solver,
                     codegen=codegen, fixed=tuple(fixed), axes=tuple(axes), method=method, size=size, seed=seed,
                     map_x=map_x, map_y=map_y, digest=digest, text=raw)


# -- pieces -----------------------------------------------------------------------------------

def _strings(t: Table, key: str, default: list[str]) -> list[str]:
    value = t.data.get(key, default)
    t._get(key, default)
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
        raise t.error(key, "must be a non-empty list of names", value)
    return value


def _horizons(t: Table) -> tuple[Horizon, ...]:
    from ..config import MAX_HORIZON

    value = t.data.get("horizons", [25])
    t._get("horizons", None)
    if not isinstance(value, list) or not value:
        raise t.error("horizons", "must be a non-empty list of N or {n = N, a_y_max_g = G}", value)
    out = []
    for item in value:
        ay = None
        if isinstance(item, dict):
            h = Table(item, t.source, "sweep.horizons[]").expect(("n", "a_y_max_g"))
            n = h.integer("n", lo=1, hi=MAX_HORIZON)
            ay = h.number("a_y_max_g", None, positive=True, hi=2.0)
            h.finish()
        elif isinstance(item, int) and not isinstance(item, bool):
            n = item
        else:
            raise t.error("horizons", "entries must be integers N or tables {n = N, a_y_max_g = G}", item)
        if not 1 <= n <= MAX_HORIZON:
            raise t.error("horizons", f"N must be from 1 to {MAX_HORIZON}", n)
        out.append(Horizon(n, ay))
    if len(set(out)) != len(out):
        raise t.error("horizons", "lists the same horizon twice", value)
    return tuple(out)


def _flatten(data: dict, table: Table | None, prefix: str = ""):
    """``(key, value)`` pairs of a table whose keys may be quoted (``"ego.speed_mps" = ...``) or
    dotted (``ego.speed_mps = ...``, which TOML reads as nested tables)."""
    for key, value in data.items():
        full = f"{prefix}{key}"
        if isinstance(value, dict) and value and not set(value) & set(AXIS_KEYS):
            yield from _flatten(value, table, full + ".")
        else:
            yield full, value


def _key(src: str, where: str, text: str) -> FieldKey:
    try:
        return parse_key(text)
    except ValueError as exc:
        raise InputError(src, where, str(exc)) from None


def _number(src: str, where: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
        raise InputError(src, where, "must be a finite number", value)
    return float(value)


def _integral(src: str, where: str, key: FieldKey, value: float):
    if key.integer:
        if float(value) != int(value):
            raise InputError(src, where, "must be an integer", value)
        return int(value)
    return float(value)


def _axis(src: str, name: str, value) -> Axis:
    where = f"axes.{name}"
    key = _key(src, where, name)
    also: tuple[FieldKey, ...] = ()
    if isinstance(value, list):
        spec = {"values": value}
    elif isinstance(value, dict):
        spec = value
        t = Table(value, src, where).expect(AXIS_KEYS)
        if "also" in value:
            names = value["also"]
            if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
                raise t.error("also", "must be a list of keys", names)
            also = tuple(_key(src, f"{where}.also", n) for n in names)
    else:
        raise InputError(src, where, "must be a list of values or a table {from, to, step | count} or {values}",
                         value)
    if "values" in spec:
        if set(spec) - {"values", "also"}:
            raise InputError(src, where, "give either values or from/to, not both")
        vals = spec["values"]
        if not isinstance(vals, list) or not vals:
            raise InputError(src, f"{where}.values" if isinstance(value, dict) else where,
                             "must be a non-empty list of numbers", vals)
        values = tuple(_integral(src, where, key, _number(src, where, v)) for v in vals)
        if len(set(values)) != len(values):
            raise InputError(src, where, "lists a value twice", list(vals))
        if len(values) > MAX_AXIS_POINTS:
            raise InputError(src, where, f"has more than {MAX_AXIS_POINTS} values", len(values))
        return Axis(key, values=values, also=also)
    for need in ("from", "to"):
        if need not in spec:
            raise InputError(src, f"{where}.{need}", "missing (a range needs from and to)")
    lo, hi = _number(src, f"{where}.from", spec["from"]), _number(src, f"{where}.to", spec["to"])
    if hi < lo:
        raise InputError(src, f"{where}.to", f"must be >= from = {lo:g}", hi)
    if "step" in spec and "count" in spec:
        raise InputError(src, where, "give step or count, not both")
    if "step" in spec:
        step = _number(src, f"{where}.step", spec["step"])
        if step <= 0:
            raise InputError(src, f"{where}.step", "must be positive", step)
        n = int(math.floor((hi - lo) / step + 1e-6)) + 1
        if n > MAX_AXIS_POINTS:
            raise InputError(src, f"{where}.step", f"gives more than {MAX_AXIS_POINTS} values", step)
        values = tuple(round(lo + i * step, 10) for i in range(n))
    elif "count" in spec:
        count = spec["count"]
        if isinstance(count, bool) or not isinstance(count, int) or not 1 <= count <= MAX_AXIS_POINTS:
            raise InputError(src, f"{where}.count", f"must be an integer from 1 to {MAX_AXIS_POINTS}", count)
        if count == 1 and hi != lo:
            raise InputError(src, f"{where}.count", "must be at least 2 when from and to differ", count)
        values = tuple(round(lo + (hi - lo) * i / max(count - 1, 1), 10) for i in range(count))
    else:
        return Axis(key, lo=lo, hi=hi, also=also)
    values = tuple(dict.fromkeys(_integral(src, where, key, v) if key.integer else v for v in values))
    return Axis(key, values=values, also=also)
