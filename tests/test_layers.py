"""Imports in the harness flow one way: no module imports a higher layer, not even inside a function.

Layers, bottom up: schema and signals -> simulation -> analysis -> outputs -> front ends. Every module
of the harness must be listed here (a new module declares its layer), and the import graph has no
cycle, so each layer can be read, tested and replaced without the ones above it.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

HARNESS = Path(__file__).resolve().parents[1] / "harness"
PACKAGE = "trirotor"

LAYERS = {
    # 0: schema, signals and leaf tools
    "errors": 0, "schema": 0, "signals": 0, "plugins": 0, "scenario": 0, "sweep_spec": 0, "fmu_build": 0,
    # 1: simulation
    "plant": 1, "schedule": 1, "sensors": 1, "native_engine": 1, "controller_fmu": 1, "integrators": 1, "controllers": 1, "master": 1,
    # 2: analysis
    "metrics": 2, "evaluate": 2, "spectra": 2,
    # 3: outputs
    "report": 3, "sweep_report": 3,
    # 4: front ends
    "cli": 4, "compare": 4, "pytest_plugin": 4, "sweep_run": 4, "cross_check": 4, "__main__": 4, "__init__": 4,
}


def _modules() -> list[str]:
    return sorted(p.stem for p in HARNESS.glob("*.py"))


def _imports(module: str, path: Path | None = None) -> list[tuple[int, str]]:
    """(line, imported harness module) for every import in the file, at any depth."""
    tree = ast.parse((path or HARNESS / f"{module}.py").read_text(encoding="utf-8"))
    out = []
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            if node.level:
                raise AssertionError(f"{module}.py:{node.lineno}: relative import; use {PACKAGE}.<module>")
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        found = {parts[1] for parts in (n.split(".") for n in names)
                 if parts[0] == PACKAGE and len(parts) > 1 and parts[1] in LAYERS}
        out += [(node.lineno, m) for m in sorted(found)]
    return out


def test_every_module_has_a_layer() -> None:
    missing = [m for m in _modules() if m not in LAYERS]
    assert not missing, f"add these harness modules to LAYERS in {Path(__file__).name}: {missing}"


@pytest.mark.parametrize("module", _modules())
def test_no_module_imports_a_higher_layer(module: str) -> None:
    if module not in LAYERS:
        pytest.skip("no layer declared (see test_every_module_has_a_layer)")
    up = [f"{module}.py:{line} imports {PACKAGE}.{target} (layer {LAYERS[target]} > {LAYERS[module]})"
          for line, target in _imports(module) if LAYERS[target] > LAYERS[module]]
    assert not up, "\n".join(up)


def test_the_import_graph_has_no_cycle() -> None:
    graph = {m: {t for _, t in _imports(m) if t != m} for m in _modules() if m in LAYERS}
    state: dict[str, int] = {}

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for t in sorted(graph.get(m, ())):
            if state.get(t) == 1:
                raise AssertionError("import cycle: " + " -> ".join(path[path.index(t):] + [t]))
            if t not in state:
                visit(t, path + [t])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])


def test_the_checker_sees_function_level_imports(tmp_path: Path) -> None:
    """The rule covers imports hidden inside functions and methods, in both import forms."""
    f = tmp_path / "hidden.py"
    f.write_text("class A:\n    def f(self):\n        from trirotor.cli import main\n"
                 "        import trirotor.report\n        from trirotor import sweep_run\n")
    assert _imports("master", f) == [(3, "cli"), (4, "report"), (5, "sweep_run")]
