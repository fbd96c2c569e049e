"""``ltplan vehicles``: list the presets, show one vehicle's parameters and its tyre's
unmodelled coefficients, or export a preset's file to start a new vehicle from."""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from ..errors import InputError
from .common import EXIT_OK, add_cg_factor_option, format_table, load_vehicle_option, make_subparser


def add_parser(subparsers) -> None:
    p = make_subparser(
        subparsers, "vehicles", help="list the preset vehicles, show one vehicle, or export a preset's file",
        description="Without NAME_OR_FILE: list the preset vehicles (name, description, mass, CG height, "
                    "source).\nWith it: every parameter of that vehicle, with units, and the tyre file's "
                    "coefficients\nthat ltplan does not model. With --export FILE: write the vehicle's .toml "
                    "file (a byte copy)\nto FILE, and its tyre file beside it, to start a new vehicle from.",
        epilog="examples:\n  ltplan vehicles\n  ltplan vehicles suv --cg-factor 1.05\n"
               "  ltplan vehicles my_car.toml\n  ltplan vehicles suv --export my_suv.toml")
    p.add_argument("vehicle", nargs="?", metavar="NAME_OR_FILE",
                   help="preset name (suv, sedan, van) or a vehicle .toml file")
    add_cg_factor_option(p)
    p.add_argument("--export", metavar="FILE", default=None,
                   help="write the vehicle file to FILE (and its tyre file into FILE's directory)")
    p.set_defaults(handler=cmd_vehicles)


def cmd_vehicles(args: argparse.Namespace) -> int:
    from ..vehicle import list_presets

    if args.vehicle is None:
        for option, value, default in (("--cg-factor", args.cg_factor, 1.0), ("--export", args.export, None)):
            if value != default:
                raise InputError("", option, f"needs a vehicle: ltplan vehicles NAME_OR_FILE {option} ...", value)
        rows = [(v.name, v.description, f"{v.mass_kg:.0f}", f"{v.h_cg_m:.3f}", v.source) for v in list_presets()]
        print(format_table(("name", "description", "mass [kg]", "h_cg [m]", "source"), rows,
                           right=(False, False, True, True, False), indent=""))
        print("\nDetails: ltplan vehicles NAME; a file to start from: ltplan vehicles NAME --export FILE")
        return EXIT_OK
    vehicle = load_vehicle_option(args.vehicle, args.cg_factor, option="NAME_OR_FILE")
    source = vehicle_file(args.vehicle)
    if args.export is not None:
        if args.cg_factor != 1.0:
            raise InputError("", "--cg-factor", "cannot be exported (the file holds the unscaled CG height; "
                                                "pass --cg-factor where the vehicle is used)", args.cg_factor)
        return _export(source, Path(args.export))
    print(vehicle.describe())
    tir = tyre_file(source)
    if tir is not None:
        from ..tir import describe_unmodelled, read_tir

        print(f"\nTyre file {tir.name}: {describe_unmodelled(read_tir(tir))}")
    return EXIT_OK


def vehicle_file(spec: str) -> Path:
    """The file a ``NAME_OR_FILE`` argument names (a preset's shipped file, or the path)."""
    from ..vehicle import PRESETS, preset_path

    return preset_path(spec) if spec in PRESETS else Path(spec)


def tyre_file(vehicle_file: Path) -> Path | None:
    """The ``.tir`` file a vehicle file names in ``[tyre] file`` (resolved as the loader does:
    relative to the vehicle file, else a preset tyre name), or None if it cannot be found."""
    import tomllib

    from ..tires import TYRE_PRESETS, preset_tyre_path

    try:
        spec = str(tomllib.loads(vehicle_file.read_text(encoding="utf-8"))["tyre"]["file"])
    except (OSError, KeyError, TypeError, ValueError):
        return None
    if spec in TYRE_PRESETS:
        return preset_tyre_path(spec)
    path = Path(spec)
    path = path if path.is_absolute() else vehicle_file.parent / path
    if not path.is_file() and Path(spec).stem in TYRE_PRESETS:
        return preset_tyre_path(Path(spec).stem)
    return path if path.is_file() else None


def _export(source: Path, target: Path) -> int:
    if target.suffix != ".toml":
        raise InputError("", "--export", "must name a .toml file", str(target))
    if target.resolve() == source.resolve():
        raise InputError("", "--export", "is the vehicle file itself", str(target))
    tir = tyre_file(source)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(source, target)
        written = [target]
        if tir is not None and tir.parent.resolve() != target.parent.resolve():
            beside = target.parent / tir.name
            if not beside.exists():
                shutil.copyfile(tir, beside)
                written.append(beside)
    except OSError as exc:
        raise InputError("", "--export", f"cannot write ({exc.strerror or exc})", str(target)) from None
    print(f"Wrote {', '.join(str(p) for p in written)} (copy of {source.name}"
          + (f" and its tyre file {tir.name}" if tir is not None else "") + ").")
    print(f"Edit it and use it with: ltplan vehicles {target}  /  ltplan run paper --vehicle {target}")
    return EXIT_OK
