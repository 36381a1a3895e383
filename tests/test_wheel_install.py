"""A non-editable install builds and finds the FMUs: both wheels (``pip wheel --no-deps ./controller .``)
installed into a fresh venv, run from an unrelated folder with a fresh home. The C sources come from
the package data (site-packages/trirotor/_fmu_src), the builds go to the per-user cache (or to
$TRIROTOR_BUILD_DIR, or to an explicit folder), and nothing is written into site-packages or the
current folder.

To avoid downloading the dependencies again, the new venv sees this venv's site-packages through a
.pth file (a plain path line: that folder's own .pth files, the editable installs among them, are not
run), and the two wheels are installed with --no-deps. Building the wheels uses pip's build isolation
(it fetches setuptools, as any user's pip does)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.slow  # about 30 s: two wheel builds and a venv

SCRIPT = r"""
import json, os, sys
from pathlib import Path
import trirotor, trirotor_control
from trirotor.fmi import fmu_build
from trirotor.fmi.fmu_build import build_all, build_fmu, ensure_fmu
import fmpy

paths = build_all()                                    # the default folder
explicit = build_fmu(Path(sys.argv[1]), variant="fmi3")  # an explicit one
results = {}
for path in paths:
    r = fmpy.simulate_fmu(str(path), fmi_type="CoSimulation", stop_time=0.3, output_interval=0.003,
                          start_values={"theta_dot": 0.5}, output=["theta"])
    results[path.name] = float(r["theta"][-1])
print(json.dumps({
    "trirotor": trirotor.__file__, "control": trirotor_control.__file__, "src": str(fmu_build.FMU_SRC),
    "paths": [str(p) for p in paths], "explicit": str(explicit), "ensure": str(ensure_fmu("fmi3")),
    "results": results,
}))
"""


def _site_packages(python: Path) -> Path:
    out = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                         capture_output=True, text=True, check=True).stdout.strip()
    return Path(out)


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> tuple[Path, Path]:
    """(python of the fresh venv, its site-packages) with the two wheels installed."""
    root = tmp_path_factory.mktemp("wheel")
    # a copy of what the wheels are made of: setuptools builds in the project's build/ folder, which
    # must stay the checkout's FMU folder (and could hand stale files to the next wheel)
    project = root / "project"
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", "*.pyc")
    for name in ("harness", "fmu_src", "controller"):
        shutil.copytree(REPO / name, project / name, ignore=ignore)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(REPO / name, project / name)
    wheels = root / "wheels"
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(wheels),
                            str(project / "controller"), str(project)], capture_output=True, text=True, cwd=root)
    assert build.returncode == 0, build.stdout + build.stderr
    names = sorted(p.name for p in wheels.glob("*.whl"))
    assert names == ["trirotor-0.2.0-py3-none-any.whl", "trirotor_control-0.2.0-py3-none-any.whl"], names

    env_dir = root / "venv"
    venv.create(env_dir, with_pip=False)
    python = env_dir / "bin" / "python"
    site = _site_packages(python)
    (site / "outer-deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    install = subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "-q", "--no-deps",
                              *map(str, sorted(wheels.glob("*.whl")))], capture_output=True, text=True, cwd=root)
    assert install.returncode == 0, install.stdout + install.stderr
    return python, site


def _run(python: Path, cwd: Path, env_extra: dict[str, str], *args: str) -> dict:
    env = {k: v for k, v in os.environ.items()
           if k not in ("TRIROTOR_BUILD_DIR", "XDG_CACHE_HOME", "PYTHONPATH", "VIRTUAL_ENV")}
    env.update(env_extra)
    result = subprocess.run([str(python), "-c", SCRIPT, *args], capture_output=True, text=True, cwd=cwd, env=env,
                            timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    return json.loads(result.stdout.strip().splitlines()[-1])


def _files(folder: Path) -> set[Path]:
    return {p for p in folder.rglob("*") if "__pycache__" not in p.parts}


def test_the_installed_package_builds_into_the_user_cache(installed, tmp_path):
    python, site = installed
    home, cwd = tmp_path / "home", tmp_path / "elsewhere"
    home.mkdir()
    cwd.mkdir()
    before = _files(site)
    out = _run(python, cwd, {"HOME": str(home)}, str(tmp_path / "explicit"))
    assert Path(out["trirotor"]).is_relative_to(site) and Path(out["control"]).is_relative_to(site)
    assert Path(out["src"]) == site / "trirotor" / "_fmu_src"
    cache = home / ".cache" / "trirotor" / "0.2.0"
    assert out["paths"] == [str(cache / "TriRotorAttitude.fmu"), str(cache / "TriRotorAttitude-fmi3.fmu")]
    assert out["explicit"] == str(tmp_path / "explicit" / "TriRotorAttitude-fmi3.fmu")
    assert out["ensure"] == str(cache / "TriRotorAttitude-fmi3.fmu")
    a, b = out["results"].values()
    assert a == b and 0.14 < a < 0.16  # both FMUs ran (theta ~ 0.5 rad/s * 0.3 s) and agree
    assert _files(site) == before  # nothing written into site-packages
    assert list(cwd.iterdir()) == []  # nor into the current folder


def test_the_build_folder_can_be_chosen_by_environment(installed, tmp_path):
    python, _ = installed
    home, cwd, chosen = tmp_path / "home", tmp_path / "cwd", tmp_path / "chosen"
    home.mkdir()
    cwd.mkdir()
    out = _run(python, cwd, {"HOME": str(home), "TRIROTOR_BUILD_DIR": str(chosen)}, str(tmp_path / "x"))
    assert out["paths"] == [str(chosen / "TriRotorAttitude.fmu"), str(chosen / "TriRotorAttitude-fmi3.fmu")]
    assert not (home / ".cache").exists() and list(cwd.iterdir()) == []
