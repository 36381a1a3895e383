"""No text a user or a script reads names a module path of before the layout (issue 19): the
controller's C sources are under controller/trirotor_control/c, modules under trirotor.<layer>."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Old names, each with what replaced it.
STALE = {
    r"controller/c\b(?!_)": "controller/trirotor_control/c",
    # (not the kind string "trirotor.scenario")
    r"(?<![\"\w.])trirotor\.(?:cli|master|plant|scenario|report|metrics|evaluate|signals|sweep_run)\b(?![.\"])":
        "trirotor.<layer>.<module>",
    r"\btrirotor_control\._build\b": "trirotor_control.cbuild",
    r"\bharness/(?!trirotor\b)[a-z_]+\.py\b": "harness/trirotor/<layer>/<module>.py",
    r"\bcontroller/(?!trirotor_control\b)[a-z_]+\.py\b": "controller/trirotor_control/<module>.py",
}


def _files() -> list[Path]:
    out = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    for folder in ("harness/trirotor", "controller/trirotor_control", "benchmarks", "examples"):
        out += sorted((ROOT / folder).rglob("*.py"))
    return out


@pytest.mark.parametrize("pattern", sorted(STALE))
def test_no_stale_module_path(pattern: str) -> None:
    rx = re.compile(pattern)
    hits = []
    for f in _files():
        text = f.read_text(encoding="utf-8")
        for i, line in enumerate(text.splitlines(), 1):
            # bench_master's fallback imports name the old modules on purpose (a baseline revision
            # from before the layout)
            baseline_import = f.name == "bench_master.py" and re.match(r"\s*from trirotor\.\w+ import", line)
            if rx.search(line) and "before the layout" not in line and not baseline_import:
                hits.append(f"{f.relative_to(ROOT)}:{i}: {line.strip()[:100]}")
    assert not hits, f"stale path (now {STALE[pattern]}):\n" + "\n".join(hits)
