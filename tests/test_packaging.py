"""Fast sibling of tests/test_wheel_install.py (slow: two wheel builds and a venv): what a wheel would carry.

Every subpackage of the harness is listed in pyproject.toml, and every source file the builds need (the
FMU sources under fmu_src/, the native engine's C, the controller's C) is matched by a package-data
pattern, so that an installed package finds what a checkout has.
"""

from __future__ import annotations

import fnmatch
import subprocess
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA_SUFFIXES = {".c", ".h", ".xml", ".html", ".txt"}


def _setuptools(pyproject: Path) -> dict:
    return tomllib.loads(pyproject.read_text(encoding="utf-8"))["tool"]["setuptools"]


def _package_dir(cfg: dict, package: str, base: Path) -> Path:
    dirs = cfg.get("package-dir", {})
    if package in dirs:
        return base / dirs[package]
    return base / dirs.get("", ".") / package.replace(".", "/")


def _tracked(folder: Path) -> list[Path]:
    out = subprocess.run(["git", "ls-files", "."], cwd=folder, capture_output=True, text=True, check=True).stdout
    return [folder / line for line in out.splitlines()]


CASES = [(ROOT / "pyproject.toml", "trirotor._fmu_src"), (ROOT / "pyproject.toml", "trirotor.sim"),
         (ROOT / "controller" / "pyproject.toml", "trirotor_control")]


@pytest.mark.parametrize("pyproject,package", CASES, ids=[c[1] for c in CASES])
def test_every_needed_source_file_is_package_data(pyproject: Path, package: str) -> None:
    cfg = _setuptools(pyproject)
    folder = _package_dir(cfg, package, pyproject.parent)
    patterns = cfg.get("package-data", {}).get(package, [])
    needed = [p.relative_to(folder).as_posix() for p in _tracked(folder) if p.suffix in DATA_SUFFIXES]
    assert needed, f"no source files found under {folder}"
    missing = [f for f in needed if not any(fnmatch.fnmatchcase(f, pat) and f.count("/") == pat.count("/")
                                            for pat in patterns)]
    assert not missing, f"{pyproject.name} [tool.setuptools] package-data for {package} misses {missing}"


def test_every_harness_subpackage_is_listed() -> None:
    cfg = _setuptools(ROOT / "pyproject.toml")
    base = ROOT / "harness"
    found = {".".join(p.parent.relative_to(base).parts) for p in (base / "trirotor").rglob("__init__.py")}
    assert found <= set(cfg["packages"]), f"not in pyproject.toml packages: {sorted(found - set(cfg['packages']))}"
