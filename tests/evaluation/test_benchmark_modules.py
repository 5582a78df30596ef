"""The benchmark's modules import one way: no module of ``cfr_gym.evaluation`` imports one that imports it
back, directly or around a longer circle (imports inside functions count, as they run too)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
EVALUATION = ROOT / "cfr_gym" / "evaluation"
PACKAGE = "cfr_gym.evaluation"
#: the benchmark's modules, from the bottom up: each may import only those before it
BENCHMARK = ("benchmark_jobs", "benchmark_backends", "ray_backend", "benchmark_report", "benchmark")


def _modules() -> dict[str, Path]:
    """Every module of cfr_gym.evaluation by its short name (``__init__`` for the package itself)."""
    return {file.stem: file for file in sorted(EVALUATION.glob("*.py"))}


def _imports(file: Path, known: set[str]) -> set[str]:
    """The modules of cfr_gym.evaluation (short names) ``file`` imports, anywhere in it."""
    found = set()
    for node in ast.walk(ast.parse(file.read_text(), filename=str(file))):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module == PACKAGE:  # from cfr_gym.evaluation import benchmark (a module) or scenario_from_dict
                found.update(alias.name if alias.name in known else "__init__" for alias in node.names)
                continue
            names = [node.module]
        elif isinstance(node, ast.ImportFrom) and node.level > 0:
            raise AssertionError(f"{file.name}: relative import (the package imports absolutely)")
        else:
            continue
        for name in names:
            if name.startswith(PACKAGE + "."):
                found.add(name.removeprefix(PACKAGE + ".").split(".")[0])
    return found & known


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    known = set(modules)
    return {name: _imports(file, known) - {name} for name, file in modules.items()}


def _circle_through(graph: dict[str, set[str]], start: str) -> list[str] | None:
    """A shortest import circle from ``start`` back to itself, or None (breadth first)."""
    paths = [[start]]
    seen = {start}
    while paths:
        longer = []
        for path in paths:
            for imported in sorted(graph[path[-1]]):
                if imported == start:
                    return [*path, start]
                if imported not in seen:
                    seen.add(imported)
                    longer.append([*path, imported])
        paths = longer
    return None


def test_the_benchmark_modules_exist_and_are_parsed():
    graph = _graph()
    assert set(BENCHMARK) <= set(graph)
    assert "benchmark_jobs" in graph["ray_backend"]  # the parser sees imports inside functions
    assert {"benchmark_jobs", "benchmark_backends", "benchmark_report"} <= graph["benchmark"]


def test_no_module_of_the_evaluation_imports_one_that_imports_it_back():
    graph = _graph()
    circles = [" -> ".join(circle) for name in graph if (circle := _circle_through(graph, name))]
    assert circles == []


def test_each_benchmark_module_imports_only_those_below_it():
    graph = _graph()
    for level, name in enumerate(BENCHMARK):
        above = set(BENCHMARK[level + 1 :])
        assert graph[name] & above == set(), f"{name} imports {sorted(graph[name] & above)}"
    assert "benchmark" not in graph["ray_backend"]


def test_the_circle_check_finds_a_circle():
    # the check above could pass by finding nothing: a circle of three is found from each of its modules
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _circle_through(graph, "a") == ["a", "b", "c", "a"]
    assert _circle_through(graph, "d") is None
