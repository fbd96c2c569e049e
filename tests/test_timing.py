"""ltplan.experiments.timing: interleaved repeats and what finding 5 makes of them."""

from __future__ import annotations

from types import SimpleNamespace

import ltplan.experiments.timing as timing
from ltplan.experiments.findings import finding, measure_finding5


def test_interleaved_timing_rotates_the_order_every_repeat(monkeypatch):
    calls = []
    monkeypatch.setattr(timing, "mean_solve_ms", lambda planner, scenario, vehicle: calls.append(planner) or
                        {"a": 1.0, "b": 2.0, "c": 3.0}[planner])
    checks = []
    out = timing.interleaved_timing({k: (k, None, None) for k in "abc"}, 3, check=lambda: checks.append(1))
    assert calls == list("abc" "bca" "cab")
    assert out == {"a": [1.0] * 3, "b": [2.0] * 3, "c": [3.0] * 3}
    assert len(checks) == 9  # an interrupt is looked for before every pass


def test_finding5_from_repeats_is_a_median_ratio_with_spread():
    rep = {"new 0.95 h_cg": [10.0, 11.0, 30.0, 10.0, 10.0], "new 1.05 h_cg": [10.0, 11.0, 30.0, 10.0, 10.0],
           "particle": [4.0, 5.0, 6.0, 5.0, 5.0], "kinematic": [5.0, 5.0, 5.0, 6.0, 5.0]}
    numbers = measure_finding5(SimpleNamespace(timing_repeats=rep))
    assert numbers["ratios"] == [2.0, 2.2, 5.0, 10 / 6, 2.0]  # per pass: new / the slower reference
    f = finding(5, numbers)
    assert f["verdict"] == "undecided"  # middle half 2.00x to 2.20x straddles <= 2.00x
    assert "median 2.00x over 5 repeats (middle half 2.00x to 2.20x" in f["reason"]
    assert measure_finding5(SimpleNamespace(timing_repeats={})) is None
