"""House rules of the package layout, measured on the source: the import graph of ``src/ltplan``.

Every module's imports are read with :mod:`ast`, function-local ones included (a deferred import
still is an arrow), and resolved to modules of the package. The rules:

- no import cycles;
- ``plots`` never imports ``experiments`` (figures take arrays or result types from below);
- the planning modules (problem, solvers, planner, simulation, models) never import the pipeline
  layer (``experiments``, ``cli``, ``report``, ``runner``, ``plots``);
- ``experiments`` imports ``runner`` at module level only (no deferred import hiding an arrow).

Known violations in modules outside the pipeline layer are listed in ``KNOWN`` and marked
``xfail(strict=True)``, so the test turns red once they are fixed and the mark must go.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = "ltplan"

#: Modules of the planning core (and their future homes): prefixes of dotted module names.
PLANNING = ("ltplan.config", "ltplan.problem", "ltplan.solvers", "ltplan.collision", "ltplan.planner",
            "ltplan.simulation", "ltplan.closedloop", "ltplan.tracking", "ltplan.models", "ltplan.obstacles",
            "ltplan.scenario", "ltplan.codegen")
#: The pipeline layer the planning core must never import.
PIPELINE = ("ltplan.experiments", "ltplan.cli", "ltplan.report", "ltplan.runner", "ltplan.plots")

#: Known violations in modules the pipeline layer does not own: rule -> reason (empty: none known).
KNOWN: dict[str, str] = {}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted((SRC / PACKAGE).rglob("*.py"))}


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _within(name: str, prefixes: tuple[str, ...]) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def import_graph() -> dict[str, dict[str, list[tuple[int, bool]]]]:
    """``{module: {imported module: [(line, deferred), ...]}}`` over the package's own modules.

    ``from pkg import name`` counts as importing ``pkg.name`` when that is a module, else ``pkg``;
    ``deferred``: the import sits inside a function.
    """
    modules = _modules()
    graph: dict[str, dict[str, list[tuple[int, bool]]]] = {m: {} for m in modules}
    for module, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        is_package = path.name == "__init__.py"
        deferred_lines = {n.lineno for f in ast.walk(tree) if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
                          for n in ast.walk(f) if isinstance(n, (ast.Import, ast.ImportFrom))}
        for node in ast.walk(tree):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _resolve(module, is_package, node)
                subs = [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in modules]
                targets = subs if len(subs) == len(node.names) else subs + [base]
            for target in targets:
                while target and target not in modules:  # `import ltplan.x.y` where y is a name
                    target = target.rpartition(".")[0]
                if target and target != module:
                    graph[module].setdefault(target, []).append((node.lineno, node.lineno in deferred_lines))
    return graph


def find_cycles(graph: dict[str, dict]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each as one cycle
    through its modules (``a -> b -> ... -> a``)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, {}):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                components.append(comp)

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return [_cycle_in(graph, sorted(c)) for c in components]


def _cycle_in(graph: dict[str, dict], component: list[str]) -> list[str]:
    """One cycle through the first module of a strongly connected ``component`` (breadth-first)."""
    members, start = set(component), component[0]
    paths = {start: [start]}
    queue = [start]
    while queue:
        v = queue.pop(0)
        for w in sorted(graph[v]):
            if w == start:
                return paths[v] + [start]
            if w in members and w not in paths:
                paths[w] = paths[v] + [w]
                queue.append(w)
    return component


def _rule(name: str):
    """Mark a rule test xfail(strict) if ``KNOWN`` lists a violation for it."""
    if name in KNOWN:
        return pytest.mark.xfail(strict=True, reason=KNOWN[name])
    return lambda f: f


@pytest.fixture(scope="module")
def graph():
    return import_graph()


def _arrows(graph, source_prefixes, target_prefixes) -> list[str]:
    return [f"{m} -> {t} (line {', '.join(str(line) for line, _ in where)})"
            for m, targets in sorted(graph.items()) if _within(m, source_prefixes)
            for t, where in sorted(targets.items()) if _within(t, target_prefixes)]


def test_the_graph_sees_deferred_and_relative_imports(graph):
    """The parser itself: the CLI's deferred imports and the experiments' relative imports are found."""
    assert "ltplan.experiments.validation" in graph["ltplan.cli.validate"]
    assert any(deferred for _, deferred in graph["ltplan.cli.validate"]["ltplan.experiments.validation"])
    assert "ltplan.experiments.design" in graph["ltplan.experiments.paper"]
    assert "ltplan.cli.common" in graph["ltplan.cli"]


def test_cycle_finder_finds_a_planted_cycle():
    planted = {"a": {"b": []}, "b": {"c": []}, "c": {"a": []}, "d": {"a": []}}
    assert find_cycles(planted) == [["a", "b", "c", "a"]]
    assert find_cycles({"a": {"b": []}, "b": {}}) == []


@_rule("cycles")
def test_no_import_cycles(graph):
    cycles = find_cycles(graph)
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)


@_rule("plots->experiments")
def test_plots_never_import_experiments(graph):
    arrows = _arrows(graph, ("ltplan.plots",), ("ltplan.experiments",))
    assert not arrows, "plots import experiments:\n" + "\n".join(arrows)


@_rule("planning->pipeline")
def test_planning_never_imports_the_pipeline_layer(graph):
    arrows = _arrows(graph, PLANNING, PIPELINE)
    assert not arrows, "planning modules import the pipeline layer:\n" + "\n".join(arrows)


def test_experiments_import_the_runner_at_module_level(graph):
    hidden = [f"{m} (line {line})" for m, targets in graph.items() if _within(m, ("ltplan.experiments",))
              for t, where in targets.items() if _within(t, ("ltplan.runner",)) for line, deferred in where if deferred]
    assert not hidden, "deferred imports of ltplan.runner in experiments:\n" + "\n".join(hidden)


def test_no_cli_module_is_over_300_lines():
    long = {p.name: n for p in (SRC / PACKAGE / "cli").glob("*.py")
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > 300}
    assert not long, long


def test_cli_parser_imports_no_numerical_package():
    """``ltplan --help`` stays fast: building the parser (every command's module) loads neither
    numpy, casadi nor matplotlib."""
    import os
    import subprocess
    import sys

    code = ("import sys; from ltplan.cli import build_parser; build_parser(); "
            "print(sorted(m for m in ('numpy', 'casadi', 'matplotlib') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**os.environ, "PYTHONPATH": str(SRC)})
    assert out.stdout.strip() == "[]", out.stdout + out.stderr
