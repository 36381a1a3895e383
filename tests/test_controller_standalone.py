"""The controller installs alone: ``pip install ./controller`` into a fresh venv, nothing else.

The venv starts with only what ``python -m venv`` puts there (pip, and setuptools on Python 3.11);
after the install the only new distribution is trirotor-control. From an unrelated folder it then
imports as ``trirotor_control`` with its ``__version__``, ships the C sources, runs the Python law
and builds the C library with ``cc`` into the per-user cache, whose step equals the Python one.

pip builds the package in an isolated build environment, for which it fetches the build backend
(setuptools, see controller/pyproject.toml) from the package index; without one the test skips
and says so. The source is copied first, so that the build writes nothing into the checkout.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# The fresh-venv install takes about 12 s on a quiet 2-core machine (a venv, an isolated build, a C
# compile) and much longer on a busy one: it is in the slow tier; its fast sibling runs the same check
# in this interpreter, with the package as installed here.
LIST_DISTRIBUTIONS = "import importlib.metadata as m, json; print(json.dumps(sorted({d.metadata['Name'].lower() for d in m.distributions()})))"

#: Makes the harness and the third-party packages unimportable, for a check in an interpreter that has them.
BLOCK_THIRD_PARTY = textwrap.dedent(
    """
    import sys
    class _Blocked:
        NAMES = {"numpy", "scipy", "fmpy", "pydantic", "trirotor"}
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in self.NAMES:
                raise ImportError(f"{name} is blocked for this check")
            return None
    sys.meta_path.insert(0, _Blocked())
    """
)

CHECK = textwrap.dedent(
    """
    import importlib.resources, json, math, os, sys
    import trirotor_control
    from trirotor_control import SmcTdeController, SmcTdeParams, __version__
    from trirotor_control.c_binding import CSmcTdeController

    import importlib.metadata
    assert __version__ == importlib.metadata.version("trirotor-control"), __version__
    pkg = importlib.resources.files("trirotor_control")
    assert (pkg / "c" / "smc_tde.c").is_file() and (pkg / "c" / "smc_tde.h").is_file()
    try:
        import trirotor  # the harness must not come along
    except ImportError:
        pass
    else:
        raise AssertionError("trirotor importable: " + trirotor.__file__)
    p = SmcTdeParams(L=0.006, switching="tanh", phi_b=0.1)
    py, c = SmcTdeController(p), CSmcTdeController(p)
    for k in range(200):
        x1 = (0.3 * math.sin(0.05 * k), -0.2, 0.1)
        x2 = (0.1, 0.2 * math.cos(0.05 * k), -0.3)
        assert py.step(k * p.Ts, x1, x2, (0.0,) * 3, (0.0,) * 3, (0.0,) * 3) == c.step(
            k * p.Ts, x1, x2, (0.0,) * 3, (0.0,) * 3, (0.0,) * 3)
        assert py.h_hat == c.h_hat and py.S == c.S
    third_party = sorted({m.split(".")[0] for m in sys.modules} & {"numpy", "scipy", "fmpy", "pydantic", "trirotor"})
    print(json.dumps({"file": trirotor_control.__file__, "version": __version__,
                      "library": str(c.library_path), "third_party_modules": third_party}))
    """
)


def _copy_source(dest: Path) -> Path:
    src = dest / "controller"
    shutil.copytree(ROOT / "controller", src,
                    ignore=shutil.ignore_patterns("__pycache__", "*.egg-info", "build", "*.pyc"))
    return src


def _clean_env(tmp: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV", "TRIROTOR_BUILD_DIR", "PYTHONSTARTUP")}
    env["XDG_CACHE_HOME"] = str(tmp / "cache")
    env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"
    return env


def test_the_controller_runs_without_the_harness_or_third_party_modules(tmp_path: Path) -> None:
    """Fast sibling of the fresh-venv install: the same check, isolated (-I), in this interpreter, with the
    harness and the third-party packages made unimportable (they are installed here)."""
    env = _clean_env(tmp_path)
    r = subprocess.run([sys.executable, "-I", "-c", BLOCK_THIRD_PARTY + CHECK], cwd=tmp_path, env=env, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["version"] == __import__("trirotor_control").__version__
    assert out["third_party_modules"] == []


@pytest.mark.slow
def test_pip_install_controller_alone_in_a_fresh_venv(tmp_path: Path) -> None:
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=True, clear=True).create(env_dir)
    python = env_dir / ("Scripts/python.exe" if sys.platform == "win32" else "bin/python")
    env = _clean_env(tmp_path)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()

    def run(*args: str, check: bool = True) -> subprocess.CompletedProcess:
        r = subprocess.run([str(python), *args], cwd=elsewhere, env=env, capture_output=True, text=True,
                           timeout=300)
        if check:
            assert r.returncode == 0, f"{args}\n{r.stdout}\n{r.stderr}"
        return r

    before = set(json.loads(run("-c", LIST_DISTRIBUTIONS).stdout))
    source = _copy_source(tmp_path / "src")
    r = run("-m", "pip", "install", str(source), check=False)
    if r.returncode != 0 and "satisfies the requirement setuptools" in (r.stdout + r.stderr):
        pytest.skip("pip cannot fetch the build backend (setuptools) for the isolated build: no package index")
    assert r.returncode == 0, r.stdout + r.stderr

    after = set(json.loads(run("-c", LIST_DISTRIBUTIONS).stdout))
    assert after - before == {"trirotor-control"}, f"installed besides trirotor-control: {after - before}"
    assert before <= {"pip", "setuptools"}, before

    out = json.loads(run("-I", "-c", CHECK).stdout.strip().splitlines()[-1])
    site = Path(run("-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])").stdout.strip())
    assert Path(out["file"]).parent == site / "trirotor_control"
    assert out["version"] == __import__("trirotor_control").__version__
    assert Path(out["library"]).parent == tmp_path / "cache" / "trirotor" / out["version"]
    assert out["third_party_modules"] == []
