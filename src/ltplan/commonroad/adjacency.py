"""Lanelet neighbours' driving-direction flags checked against the geometry.

A CommonRoad lanelet names its left and right neighbours and whether each one runs the same
way (``adjacentLeft/Right drivingDir``). Some files get the flag wrong: commonroad-io's tutorial
``ZAM_Tutorial-1_2_T-1`` (an older version of it) marks lanelets 1 and 2 as opposite-direction
neighbours although their bounds run the same way, and the drivability checker's road
boundary construction then does not return. Here the flag is compared with the centre lines:
at each vertex of a lanelet's centre line the local direction is compared with the direction
of the neighbour's nearest centre-line segment; the mean of these cosines (in [-1, 1]) says
"same" above :data:`CLEAR_COSINE` and "opposite" below ``-CLEAR_COSINE``; in between (a
neighbour that is neither, e.g. a tangled digitisation) the flag is left as it is.

:func:`adjacency_contradictions` lists the contradicted flags; :func:`repaired_copy` returns a
copy of the scenario with them corrected, for the checker's road boundary only: the scenario
the outputs are written from keeps the file's flags.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

#: Mean cosine between a lanelet's and its neighbour's centre-line directions beyond which the
#: geometry clearly says "same" (above) or "opposite" (below the negative) [-].
CLEAR_COSINE = 0.5


@dataclass(frozen=True)
class AdjacencyContradiction:
    """A neighbour flag that the centre lines contradict.

    lanelet_id, neighbour_id : the lanelet and the neighbour it names;
    side                     : ``"left"`` or ``"right"`` (the lanelet's ``adjacentLeft/Right``);
    marked_same              : the file's flag (``drivingDir="same"``);
    mean_cosine              : mean cosine of the two centre lines' directions [-] (the geometry).
    """

    lanelet_id: int
    side: str
    neighbour_id: int
    marked_same: bool
    mean_cosine: float

    def describe(self) -> str:
        marked, actual = ("same", "opposite") if self.marked_same else ("opposite", "same")
        return (f"lanelet {self.lanelet_id}'s {self.side} neighbour {self.neighbour_id} is marked {marked}-direction "
                f"but their centre lines run the {actual} way (mean cosine {self.mean_cosine:+.2f})")


def _unit_segments(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Segment midpoints [m] and unit directions [-] of a polyline (zero-length segments dropped)."""
    v = np.asarray(vertices, float)[:, :2]
    d = np.diff(v, axis=0)
    n = np.hypot(d[:, 0], d[:, 1])
    keep = n > 1e-9
    return (0.5 * (v[:-1] + v[1:]))[keep], d[keep] / n[keep, None]


def direction_cosine(centre_a: np.ndarray, centre_b: np.ndarray) -> float:
    """Mean cosine [-] between centre line ``a``'s local directions and those of ``b``'s nearest
    segments: near +1 when the two run the same way, near -1 when they run opposite."""
    mid_a, dir_a = _unit_segments(centre_a)
    mid_b, dir_b = _unit_segments(centre_b)
    if not len(mid_a) or not len(mid_b):
        return 0.0
    nearest = np.concatenate([np.argmin(((blk[:, None, :] - mid_b[None, :, :]) ** 2).sum(axis=2), axis=1)
                              for blk in np.array_split(mid_a, max(1, len(mid_a) // 256))])  # bounded memory
    return float(np.mean(np.sum(dir_a * dir_b[nearest], axis=1)))


def adjacency_contradictions(lanelet_network) -> list[AdjacencyContradiction]:
    """Every neighbour flag of ``lanelet_network`` that the centre lines clearly contradict."""
    out = []
    for ll in lanelet_network.lanelets:
        for side in ("left", "right"):
            nid = getattr(ll, f"adj_{side}")
            same = getattr(ll, f"adj_{side}_same_direction")
            nb = lanelet_network.find_lanelet_by_id(nid) if nid is not None else None
            if nb is None or same is None:
                continue
            cos = direction_cosine(ll.center_vertices, nb.center_vertices)
            if (same and cos < -CLEAR_COSINE) or (not same and cos > CLEAR_COSINE):
                out.append(AdjacencyContradiction(int(ll.lanelet_id), side, int(nid), bool(same), cos))
    return out


def repaired_copy(cr_scenario, contradictions: list[AdjacencyContradiction] | None = None):
    """``cr_scenario`` itself if no flag is contradicted, else a deep copy with the contradicted
    flags set to what the geometry says (the given scenario is not changed)."""
    if contradictions is None:
        contradictions = adjacency_contradictions(cr_scenario.lanelet_network)
    if not contradictions:
        return cr_scenario
    fixed = copy.deepcopy(cr_scenario)
    net = fixed.lanelet_network
    for c in contradictions:
        setattr(net.find_lanelet_by_id(c.lanelet_id), f"adj_{c.side}_same_direction", not c.marked_same)
    return fixed


def repair_warning(contradictions: list[AdjacencyContradiction]) -> str:
    """One line naming the repaired flags (for stderr and the run summary's warnings)."""
    return ("contradicted lanelet direction flags, corrected for the drivability checker's road boundary only: "
            + "; ".join(c.describe() for c in contradictions))
