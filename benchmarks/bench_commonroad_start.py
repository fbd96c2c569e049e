"""Start-up of a CommonRoad run: import ltplan, read a CommonRoad scenario and plan its first
step from a cached solver, in a fresh interpreter (the target of the CommonRoad issue: under 5 s).

Runs the measurement ``--repeats`` times in new processes and prints each one's wall and CPU time
and the median against the target. The first repeat also builds (or loads) the solver, so that
every measured repeat starts from the cache (with ``--codegen``: the compiled NLP, whose first
compile takes about a minute; without: CasADi builds the NLP in memory at each start).
``--planner`` picks the planner model as ``ltplan run --planner`` does (default: the scenario's).

    python benchmarks/bench_commonroad_start.py [--scenario FILE.xml] [--planner MODEL] [--codegen] [--repeats 5]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_SCENARIO = ROOT / "tests" / "data" / "commonroad" / "public" / "USA_US101-1_1_T-1.xml"
TARGET_S = 5.0

#: The measured program: wall and CPU time from before ``import ltplan`` to the first plan.
PROGRAM = """
import time
t, c = time.perf_counter(), time.process_time()
import dataclasses, numpy as np, ltplan
from ltplan.simulation import initial_planner_state
sc = ltplan.load_scenario({path!r})
if {planner!r} is not None:
    sc = dataclasses.replace(sc, planner=dataclasses.replace(sc.planner, model={planner!r}))
pl = ltplan.Planner(sc.vehicle, sc.planner, dataclasses.replace(sc.solver, codegen={codegen!r}))
x = initial_planner_state(pl.model, sc)
r = pl.step(x, np.zeros(pl.model.nu), list(sc.obstacles), sc.road, sc.y_ref_m, sc.v_ref_mps,
            sc.ego_bounds(sc.vehicle.width_m))
print(time.perf_counter() - t, time.process_time() - c, r.plan.success)
"""


def measure(scenario: Path, planner: str | None = None, codegen: bool = False) -> tuple[float, float, bool]:
    """(wall [s], CPU [s], first plan solved) of one fresh-process start."""
    program = PROGRAM.format(path=str(scenario), planner=planner, codegen=codegen)
    res = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True, timeout=600,
                         env={**os.environ})
    if res.returncode != 0:
        raise SystemExit(f"the measured program failed:\n{res.stderr[-1500:]}")
    wall, cpu, ok = res.stdout.split()[-3:]
    return float(wall), float(cpu), ok == "True"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", type=Path, default=DEFAULT_SCENARIO, help="a CommonRoad XML file")
    parser.add_argument("--repeats", type=int, default=5, help="measured starts (default 5)")
    parser.add_argument("--planner", default=None, help="planner model (particle, kinematic, double_track or new; "
                                                        "default: the scenario's)")
    parser.add_argument("--codegen", action="store_true", help="the compiled (cached) NLP, as ltplan run --codegen")
    args = parser.parse_args()
    if args.planner == "new":
        args.planner = "double_track"
    if args.planner not in (None, "particle", "kinematic", "double_track"):
        parser.error(f"--planner: must be particle, kinematic, double_track or new, not {args.planner!r}")
    if not args.scenario.is_file():
        parser.error(f"--scenario: no such file: {args.scenario}")
    if args.repeats < 1:
        parser.error("--repeats: must be at least 1")
    model = args.planner or "the scenario's"
    print(f"{args.scenario.name}, planner {model}, codegen {'on' if args.codegen else 'off'}")
    print(f"load average at start: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"warm-up (builds or loads the solver): wall {measure(args.scenario, args.planner, args.codegen)[0]:.2f} s")
    walls = []
    for i in range(args.repeats):
        wall, cpu, ok = measure(args.scenario, args.planner, args.codegen)
        walls.append(wall)
        print(f"  start {i + 1}: wall {wall:.2f} s, CPU {cpu:.2f} s, first plan {'solved' if ok else 'NOT solved'}")
    median = statistics.median(walls)
    print(f"median wall {median:.2f} s against the target < {TARGET_S:g} s: {'met' if median < TARGET_S else 'MISSED'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
