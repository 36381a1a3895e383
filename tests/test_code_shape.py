"""Functions stay short enough to read at once: at most 80 lines in the harness and the controller package.

A hot loop may be longer when a comment within the three lines above its ``def`` says so ("hot path" or
"hot loop") and why: splitting it would cost a call per sample.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = [ROOT / "harness" / "trirotor", ROOT / "controller" / "trirotor_control"]
MAX_LINES = 80
HOT = re.compile(r"#.*\bhot (path|loop)\b", re.I)


def _long_functions(path: Path, root: Path = ROOT) -> list[str]:
    lines = path.read_text(encoding="utf-8").splitlines()
    out = []
    for node in ast.walk(ast.parse("\n".join(lines))):
        if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        first = min([node.lineno] + [d.lineno for d in node.decorator_list])
        length = node.end_lineno - node.lineno + 1
        marked = any(HOT.search(lines[i]) for i in range(max(0, first - 4), first - 1))
        if length > MAX_LINES and not marked:
            out.append(f"{path.relative_to(root)}:{node.lineno} {node.name}: {length} lines")
    return out


@pytest.mark.parametrize("package", PACKAGES, ids=lambda p: p.name)
def test_functions_are_at_most_80_lines(package: Path) -> None:
    long = [f for p in sorted(package.rglob("*.py")) for f in _long_functions(p)]
    assert not long, "\n".join(long)


def test_the_checker_sees_a_long_function(tmp_path: Path) -> None:
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_LINES))
    f = tmp_path / "m.py"
    f.write_text(f"def f():\n{body}\n\n\n# hot loop: one call per sample\ndef g():\n{body}\n\n\n"
                 f"def h():\n{body[:-8]}\n")
    assert _long_functions(f, tmp_path) == [f"m.py:1 f: {MAX_LINES + 1} lines"]
