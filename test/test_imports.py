"""The package's imports point one way (no cycles, late imports included) and the offline commands stay light.

The import graph is read from the source with ast: every `import`/`from ... import` anywhere in a module (inside
functions too: a late import does not make a cycle harmless, it hides it) and `importlib.import_module("...")` with a
literal name. An edge goes to the submodule when `from package import name` names one, else to the package.
"""
from __future__ import annotations

import ast
import json
import subprocess
import sys

import pytest

from conftest import ROOT

PACKAGE = ROOT / "cinecopter_ros"

#: Cycles another change is removing (none left: planning/backends <-> planning/bilevel/backend is gone).
KNOWN_CYCLES: list = []


def module_files() -> dict[str, object]:
    files = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        files[".".join(parts)] = path
    return files


def imports_of(name: str, path, modules) -> set[str]:
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package[:len(package) - (node.level - 1)] + ([base] if base else []))
            for alias in node.names:
                found.add(f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base)
        elif (isinstance(node, ast.Call) and isinstance(node.func, (ast.Attribute, ast.Name))
              and getattr(node.func, "attr", getattr(node.func, "id", None)) == "import_module"
              and node.args and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)):
            found.add(node.args[0].value)
    return {m for m in found if m in modules and m != name}


def import_graph() -> dict[str, set[str]]:
    modules = module_files()
    return {name: imports_of(name, path, modules) for name, path in modules.items()}


def cycles(graph: dict[str, set[str]]) -> list[frozenset[str]]:
    """Strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, edges = work[-1]
            w = next(edges, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                component = set()
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    component.add(w)
                    if w == v:
                        break
                if len(component) > 1:
                    found.append(frozenset(component))
    return found


def test_the_cycle_finder_finds_cycles_and_only_cycles():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [frozenset("abc")]
    assert cycles({"a": {"b", "c"}, "b": {"c"}, "c": set()}) == []
    assert sorted(map(sorted, cycles({"a": {"b"}, "b": {"a"}, "c": {"d"}, "d": {"c", "a"}}))) == [["a", "b"],
                                                                                                   ["c", "d"]]


def test_the_graph_sees_late_relative_and_importlib_imports():
    graph = import_graph()
    assert len(graph) > 100
    assert "cinecopter_ros.feasibility" in graph["cinecopter_ros.profiles"]  # a top-level import
    assert "cinecopter_ros.planning.bilevel.backend" in graph["cinecopter_ros.planning.backends"]
    assert "cinecopter_ros.planning.bilevel.window" in graph["cinecopter_ros.planning.bilevel.backend"]  # relative


def test_no_import_cycles():
    unexpected = [sorted(c) for c in cycles(import_graph()) if c not in KNOWN_CYCLES]
    assert unexpected == [], f"import cycles: {unexpected}"


HEAVY = ("scipy", "casadi", "rclpy", "osqp", "daqp", "matplotlib", "rerun", "mcap")


@pytest.mark.parametrize("argv", [["plan", "validate", "config/plans/example1.yaml", "--json"],
                                  ["plan", "validate", "config/plans/benchmark2.yaml"]])
def test_plan_validate_imports_no_solver_no_ros(argv):
    probe = ("import json, sys, contextlib, io\n"
             "from cinecopter_ros.cli.main import main\n"
             "with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):\n"
             f"    code = main({argv!r})\n"
             "print(json.dumps({'code': code, 'modules': sorted({m.split('.')[0] for m in sys.modules})}))\n")
    out = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert doc["code"] == 0
    assert "yaml" in doc["modules"] and "numpy" in doc["modules"]  # it did validate (the probe sees imports)
    assert [m for m in HEAVY if m in doc["modules"]] == []
