"""Where compiled artefacts (FMUs, the C controller library) go: one rule for every build.

1. ``$TRIROTOR_BUILD_DIR`` when set;
2. in a source checkout (this package sits in ``<checkout>/controller`` next to ``fmu_src/``):
   ``<checkout>/build`` (git-ignored);
3. otherwise, for an installed package: the per-user cache ``$XDG_CACHE_HOME/trirotor/<version>``
   (``~/.cache/trirotor/<version>`` without XDG_CACHE_HOME), never site-packages or the current folder.

Standard library only: the controller package has no third-party dependency.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["default_build_dir", "source_checkout"]

_VERSION = "0.2.0"  # kept equal to trirotor_control.__version__ (a test checks)


def source_checkout() -> Path | None:
    """The root of the source checkout this package runs from, or None when it is installed."""
    root = Path(__file__).resolve().parent.parent
    if (root / "fmu_src").is_dir() and (root / "controller" / "_build.py").is_file():
        return root
    return None


def default_build_dir() -> Path:
    """The folder builds go to by default (see the module docstring for the rule)."""
    env = os.environ.get("TRIROTOR_BUILD_DIR", "").strip()
    if env:
        return Path(env).expanduser()
    root = source_checkout()
    if root is not None:
        return root / "build"
    cache = os.environ.get("XDG_CACHE_HOME", "").strip() or str(Path.home() / ".cache")
    return Path(cache).expanduser() / "trirotor" / _VERSION
