"""Imports in the harness flow one way: no module imports a higher layer, not even inside a function.

The package ``trirotor`` (folder harness/trirotor/) has one subpackage a layer, bottom up:
spec (what users write) -> fmi (FMU building and loading) -> sim (one run) -> analysis -> outputs ->
app (front ends). ``errors`` sits below them all, ``__init__``/``__main__`` above. Every module must be in
a layer (a new subpackage declares its place here), no private name (``_x``) is imported from another
package, and the import graph has no cycle, so each layer can be read, tested and replaced without the
ones above it.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

HARNESS = Path(__file__).resolve().parents[1] / "harness" / "trirotor"
PACKAGE = "trirotor"

#: the layer of each subpackage (and of the top-level modules)
LAYERS = {"errors": 0, "spec": 1, "fmi": 2, "sim": 3, "analysis": 4, "outputs": 5, "app": 6,
          "__init__": 7, "__main__": 7}


def _modules() -> list[str]:
    """Dotted names below trirotor: 'errors', 'spec.scenario', ..."""
    return sorted(".".join(p.relative_to(HARNESS).with_suffix("").parts) for p in HARNESS.rglob("*.py"))


def _layer(module: str) -> int | None:
    head = module.split(".")[0]
    return LAYERS.get(head)


def _path(module: str) -> Path:
    return HARNESS.joinpath(*module.split(".")).with_suffix(".py")


def _imports(module: str, path: Path | None = None) -> list[tuple[int, str, list[str]]]:
    """(line, imported module below trirotor, names taken from it) for every import, at any depth."""
    tree = ast.parse((path or _path(module)).read_text(encoding="utf-8"))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [(a.name, []) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            if node.level:
                raise AssertionError(f"{module}:{node.lineno}: relative import; use {PACKAGE}.<module>")
            names = [a.name for a in node.names]
            targets = [(node.module, names)] + [(f"{node.module}.{n}", []) for n in names]
        else:
            continue
        for name, taken in targets:
            parts = name.split(".")
            if parts[0] == PACKAGE and len(parts) > 1 and parts[1] in LAYERS:
                out.append((node.lineno, ".".join(parts[1:]), taken))
    return out


def test_every_module_has_a_layer() -> None:
    missing = [m for m in _modules() if _layer(m) is None]
    assert not missing, f"put these modules in a layer's subpackage (LAYERS in {Path(__file__).name}): {missing}"


@pytest.mark.parametrize("module", _modules())
def test_no_module_imports_a_higher_layer(module: str) -> None:
    if _layer(module) is None:
        pytest.skip("no layer declared (see test_every_module_has_a_layer)")
    up = [f"{module}:{line} imports {PACKAGE}.{target} (layer {_layer(target)} > {_layer(module)})"
          for line, target, _ in _imports(module) if (_layer(target) or 0) > _layer(module)]
    assert not up, "\n".join(up)


@pytest.mark.parametrize("module", _modules())
def test_no_private_name_crosses_a_package(module: str) -> None:
    """``from trirotor.x.y import _z`` only inside the subpackage x."""
    own = module.split(".")[0]
    bad = [f"{module}:{line} imports {n} from {PACKAGE}.{target}"
           for line, target, names in _imports(module) for n in names
           if n.startswith("_") and target.split(".")[0] != own]
    assert not bad, "\n".join(bad)


def test_the_import_graph_has_no_cycle() -> None:
    mods = set(_modules())
    graph = {m: {t for _, t, _ in _imports(m) if t != m and t in mods} for m in mods}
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
    f.write_text("class A:\n    def f(self):\n        from trirotor.app.cli import main\n"
                 "        import trirotor.outputs.report\n        from trirotor.app import sweep_run\n")
    found = [(line, target) for line, target, _ in _imports("sim.master", f)]
    assert (3, "app.cli") in found and (4, "outputs.report") in found and (5, "app.sweep_run") in found
    assert all(_layer(t) > _layer("sim.master") for _, t in found)


def _controller_imports(path: Path) -> list[tuple[int, str, list[str]]]:
    """(line, module, names) of every import of the controller package trirotor_control, at any depth."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name, []) for a in node.names if a.name.split(".")[0] == "trirotor_control"]
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "trirotor_control":
            out.append((node.lineno, node.module, [a.name for a in node.names]))
    return out


@pytest.mark.parametrize("module", _modules())
def test_no_private_name_of_the_controller_package_is_imported(module: str) -> None:
    """The controller distribution (trirotor_control) is another package: the harness imports
    neither its private modules (``trirotor_control._x``) nor its private names."""
    bad = [f"{module}:{line} imports {target}" + (f": {', '.join(names)}" if names else "")
           for line, target, names in _controller_imports(_path(module))
           if any(p.startswith("_") for p in target.split(".")) or any(n.startswith("_") for n in names)]
    assert not bad, "\n".join(bad)
