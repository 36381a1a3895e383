"""Plugin code that forks: the child that returns into the harness ends there, so the scenario
runs, prints and writes once (was: two verdicts, two summaries, the child writing into the parent's
results under its inherited lock)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

PLUGIN = textwrap.dedent('''
    import os

    class Forker:
        output = "torque"
        telemetry = ()

        def __init__(self, *, Ts):
            self.n = 0

        def reset(self):
            pass

        def report_applied(self, tau):
            pass

        def step(self, t, x1, x2, x1d, x2d, x2d_dot):
            self.n += 1
            if self.n == 3:
                os.fork()  # the child carries on as if nothing happened
            return (0.0, 0.0, 0.0)
''')

SCENARIO = """
kind = "trirotor.scenario"
name = "forker"
duration = 0.3
Ts = 0.003
[controller]
type = "python"
class = "forker_plugin:Forker"
[[criteria]]
metric = "max_error"
axis = "phi"
max = 1.0
"""


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs os.fork")
def test_a_forked_child_never_runs_the_rest_of_the_scenario(tmp_path: Path) -> None:
    (tmp_path / "forker_plugin.py").write_text(PLUGIN)
    (tmp_path / "s.toml").write_text(SCENARIO)
    r = subprocess.run([sys.executable, "-m", "trirotor", "run", "s.toml", "-o", "out", "--no-figures"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.count("-> PASS") == 1 and r.stdout.count("1 scenario:") == 1, r.stdout
    assert "forked in the controller's step returned into the harness" in r.stderr
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["forker"]
    assert (tmp_path / "out" / "forker" / "metrics.json").is_file()
