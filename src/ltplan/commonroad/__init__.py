"""CommonRoad scenarios in and out (needs the ``ltplan[commonroad]`` extra: commonroad-io and
commonroad-drivability-checker).

- :func:`load_commonroad` (:mod:`.reader`): a CommonRoad XML scenario as an ltplan
  :class:`~ltplan.scenario.Scenario` (also reached by ``ltplan.load_scenario("x.xml")``);
- :func:`write_outputs` (:mod:`.outputs`): after a run, the driven trajectory as a CommonRoad
  solution file, a rendered picture and the drivability checker's verdicts;
- :func:`export_scenario` (:mod:`.writer`): an ltplan scenario as a CommonRoad XML file
  (``ltplan export-commonroad``, :mod:`.command`).

The CommonRoad modules are imported here only when one of these is called, so importing ltplan
never needs them.
"""

from __future__ import annotations

from ..errors import InputError

__all__ = ["export_scenario", "load_commonroad", "write_outputs"]


def require() -> None:
    """Raise a one-line InputError if commonroad-io or the drivability checker is missing."""
    try:
        import commonroad  # noqa: F401
        import commonroad_dc  # noqa: F401
    except ImportError as exc:
        raise InputError("", "commonroad", f"CommonRoad support needs the extra: pip install 'ltplan[commonroad]' "
                                           f"({exc.name} is missing)") from None


def load_commonroad(path, vehicle_id: int | None = None, planning_problem_id: int | None = None):
    """A CommonRoad XML scenario as an ltplan Scenario (:func:`ltplan.commonroad.reader.read_scenario`)."""
    require()
    from .reader import read_scenario

    return read_scenario(path, vehicle_id=vehicle_id, planning_problem_id=planning_problem_id)


def export_scenario(scenario, out_path, **kwargs):
    """Write an ltplan Scenario as a CommonRoad XML file (:func:`ltplan.commonroad.writer.export_scenario`)."""
    require()
    from .writer import export_scenario as _export

    return _export(scenario, out_path, **kwargs)


def write_outputs(log, scenario, out_dir, label: str, render: bool = True) -> dict:
    """CommonRoad outputs of a finished run (:func:`ltplan.commonroad.outputs.write_outputs`)."""
    require()
    from .outputs import write_outputs as _write

    return _write(log, scenario, out_dir, label, render=render)
