"""The cases of a sweep: axis points (full grid, seeded random or Latin-hypercube sample) crossed
with every planner, horizon and plant.

A point of the axes is the same for every planner, horizon and plant, so the planners are
compared on the same scenarios. Sampling (``[sample] method``):

- ``grid``: every combination of the axes' values (itertools order: the last axis varies fastest);
- ``random``: ``size`` points, each axis drawn independently: uniform on ``[from, to]`` or
  uniformly from its list of values (numpy ``default_rng(seed)``);
- ``lhs``: ``size`` points of a Latin hypercube (``scipy.stats.qmc.LatinHypercube(d, seed)``):
  on each axis every one of the ``size`` equal strata of ``[0, 1)`` holds exactly one point,
  mapped to ``from + u (to - from)`` or to the list entry ``floor(u n)``.

A case's id is the first 12 hex digits of the SHA-256 of its settings (planner, horizon, limit,
plant and axis values as JSON), so it names the same case in every run of the sweep.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass

import numpy as np

from .spec import MAX_CASES, Axis, Horizon, SweepSpec


@dataclass(frozen=True)
class Case:
    """One run of a sweep: ``values`` maps each axis key to its value."""

    index: int
    planner: str
    horizon: Horizon
    plant: str
    values: tuple[tuple[str, float], ...]

    @property
    def case_id(self) -> str:
        settings = {"planner": self.planner, "horizon": self.horizon.n, "a_y_max_g": self.horizon.a_y_max_g,
                    "plant": self.plant, "values": [[k, v] for k, v in self.values]}
        return hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()[:12]

    def columns(self) -> dict:
        """The case's own columns of the result table."""
        return {"case_id": self.case_id, "case": self.index, "planner": self.planner, "horizon": self.horizon.n,
                "a_y_max_g": math.nan if self.horizon.a_y_max_g is None else self.horizon.a_y_max_g,
                "plant": self.plant, **dict(self.values)}

    def label(self) -> str:
        limit = f", |a_y| <= {self.horizon.a_y_max_g:g} g" if self.horizon.a_y_max_g else ""
        values = ", ".join(f"{k} = {v:g}" for k, v in self.values)
        name = {"double_track": "new"}.get(self.planner, self.planner)
        return f"{name} N = {self.horizon.n}{limit}, {self.plant}" + (f": {values}" if values else "")


def axis_points(spec: SweepSpec) -> list[tuple[float, ...]]:
    """The points of the axes (one value per axis, in the order of ``spec.axes``)."""
    axes = spec.axes
    if not axes:
        return [()]
    if spec.method == "grid":
        n = math.prod(len(a.values) for a in axes)
        if n > MAX_CASES:
            raise spec.error("axes", f"the grid has {n} points, more than {MAX_CASES}")
        return list(itertools.product(*(a.values for a in axes)))
    if spec.method == "random":
        rng = np.random.default_rng(spec.seed)
        u = rng.random((spec.size, len(axes)))
    else:
        from scipy.stats import qmc

        u = qmc.LatinHypercube(d=len(axes), seed=spec.seed).random(spec.size)
    return [tuple(_map(a, float(ui)) for a, ui in zip(axes, row)) for row in u]


def _map(axis: Axis, u: float) -> float:
    """The value of ``axis`` at the unit coordinate ``u`` in [0, 1)."""
    if axis.values is not None:
        return axis.values[min(int(u * len(axis.values)), len(axis.values) - 1)]
    value = axis.lo + u * (axis.hi - axis.lo)
    return int(round(value)) if axis.key.integer else round(value, 10)


def make_cases(spec: SweepSpec) -> list[Case]:
    """Every case of ``spec``, numbered from 0: for each axis point, each planner, horizon and plant."""
    points = axis_points(spec)
    total = len(points) * len(spec.planners) * len(spec.horizons) * len(spec.plants)
    if total > MAX_CASES:
        raise spec.error("axes", f"the sweep has {total} cases, more than {MAX_CASES}")
    names = spec.axis_names
    cases = []
    for point in points:
        for planner in spec.planners:
            for horizon in spec.horizons:
                for plant in spec.plants:
                    cases.append(Case(len(cases), planner, horizon, plant, tuple(zip(names, point))))
    ids = [c.case_id for c in cases]
    if len(set(ids)) != len(ids):  # a random sample of a discrete axis can repeat a point
        seen, unique = set(), []
        for c in cases:
            if c.case_id not in seen:
                seen.add(c.case_id)
                unique.append(Case(len(unique), c.planner, c.horizon, c.plant, c.values))
        cases = unique
    return cases


def describe(spec: SweepSpec, cases: list[Case]) -> str:
    """One line: how many cases and where they come from."""
    n_points = len({c.values for c in cases})
    how = {"grid": "grid points", "random": "random points", "lhs": "Latin-hypercube points"}[spec.method]
    def n(count: int, what: str) -> str:
        return f"{count} {what}" + ("s" if count != 1 else "")

    return (f"sweep {spec.name}: {len(cases)} cases = {n_points} {how} x {n(len(spec.planners), 'planner')} x "
            f"{n(len(spec.horizons), 'horizon')} x {n(len(spec.plants), 'plant')}")
