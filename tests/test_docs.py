"""Docs that run: every ```toml example in README.md and docs/*.md passes `trirotor check`.

A block that declares its ``kind`` (a whole scenario or sweep file) is checked as it stands; a
fragment (``[reference.psi]``, ``[[dimension]]``, ...) is checked inside a minimal scenario (or a
minimal sweep over a minimal base scenario), where the fragment's own tables and keys replace the
minimal ones. The files an example names are provided in its folder: the shipped scenarios (a
sweep's ``base``), the example plugin modules (examples/*/*.py), a small CSV for a ``table``
signal's ``file`` and the shipped PX4 log for a ``ulog`` signal's.
"""

from __future__ import annotations

import re
import shutil
import tomllib
from pathlib import Path

import pytest

from trirotor.app.cli import main

REPO = Path(__file__).resolve().parents[1]
PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
_BLOCK = re.compile(r"^```toml[ \t]*\n(.*?)^```", flags=re.S | re.M)

#: What a scenario fragment is completed with (each key only where the fragment has none).
MINIMAL_SCENARIO = {"kind": 'kind = "trirotor.scenario"', "name": 'name = "doc_example"',
                    "duration": "duration = 10.0", "Ts": "Ts = 0.003"}  # checked only: long enough for any documented time bound
MINIMAL_CONTROLLER = '[controller]\ntype = "smc_tde"\n'
#: The base of a sweep fragment: every field a documented dimension may name has a table here.
SWEEP_BASE = """kind = "trirotor.scenario"
name = "doc_base"
duration = 1.0
Ts = 0.003
[controller]
type = "smc_tde"
[disturbance.h_phi]
type = "1-cos"
start = 0.5
duration = 0.2
amplitude = 1.0
"""
MINIMAL_SWEEP = {"kind": 'kind = "trirotor.sweep"', "name": 'name = "doc_sweep"', "base": 'base = "doc_base.toml"'}


def examples() -> list[tuple[str, str]]:
    out = []
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        for m in _BLOCK.finditer(text):
            line = text[:m.start()].count("\n") + 1
            out.append((f"{page.relative_to(REPO)}:{line}", m.group(1)))
    return out


def test_the_docs_have_toml_examples() -> None:
    found = examples()
    assert len(found) >= 10
    assert any(w.startswith("README.md") for w, _ in found)
    assert any(w.startswith("docs/signals.md") for w, _ in found)


def _complete(block: str) -> str:
    """The example as a whole file: as it stands when it declares its kind, else completed."""
    data = tomllib.loads(block)
    if "kind" in data:
        return block
    sweep = "dimension" in data
    minimal = MINIMAL_SWEEP if sweep else MINIMAL_SCENARIO
    head = "\n".join(v for k, v in minimal.items() if k not in data)
    tail = "" if sweep or "controller" in data else "\n" + MINIMAL_CONTROLLER
    return head + "\n" + block + tail  # the fragment's bare keys stay top-level: before any table


def _provide_files(folder: Path, text: str) -> None:
    """``folder`` stands where the docs are (``folder/..`` is the repository's root): a file an
    example names relative to it (``../tests/data/px4/sample.ulg``) is copied from the repository."""
    for name in re.findall(r'^\s*file\s*=\s*"([^"]+)"', text, flags=re.M):
        src, dest = (REPO / "docs" / name).resolve(), (folder / name).resolve()
        if src.is_file() and dest.is_relative_to(folder.parent):
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(src, dest)
    for f in (REPO / "scenarios").glob("*.toml"):
        shutil.copy(f, folder / f.name)
    for f in (REPO / "examples").glob("*/*.py"):
        shutil.copy(f, folder / f.name)
    (folder / "doc_base.toml").write_text(SWEEP_BASE, encoding="utf-8")
    for name in re.findall(r'^\s*file\s*=\s*"([^"]+\.csv)"', text, flags=re.M):
        csv = folder / name
        if csv.exists():
            continue
        csv.parent.mkdir(parents=True, exist_ok=True)
        csv.write_text("time,value\n0,0\n1,0.1\n2,0.15\n4,0.15\n5,0\n", encoding="utf-8")
    for name in re.findall(r'^\s*file\s*=\s*"([^"]+\.ulg)"', text, flags=re.M):  # a ulog signal's: the shipped log
        log = folder / name
        log.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(REPO / "tests" / "data" / "px4" / "sample.ulg", log)


@pytest.mark.parametrize("where,block", examples(), ids=[w for w, _ in examples()])
def test_every_toml_example_passes_check(where: str, block: str, tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str], monkeypatch) -> None:
    try:
        text = _complete(block)
    except tomllib.TOMLDecodeError as exc:
        pytest.fail(f"{where}: the example is not TOML: {exc}")
    folder = tmp_path / "docs"
    folder.mkdir()
    _provide_files(folder, text)
    path = folder / "doc_example.toml"
    path.write_text(text, encoding="utf-8")
    monkeypatch.chdir(folder)
    code = main(["check", str(path)])
    err = capsys.readouterr().err
    assert code == 0, f"{where}: `trirotor check` refuses the example:\n{err}\n--- as checked:\n{text}"
