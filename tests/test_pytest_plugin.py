"""The pytest plugin collects scenario files (and only those) and prints the criteria on failure."""

from __future__ import annotations

import textwrap

import pytest

pytest_plugins = ["pytester"]

GOOD = """
kind = "trirotor.scenario"
duration = 0.3
Ts = 0.003
[initial]
phi = 0.1
[controller]
type = "smc_tde"
[[criteria]]
metric = "peak_torque"
axis = "phi"
max = {bound}
"""


def test_collects_only_scenarios_and_reports_criteria(pytester: pytest.Pytester) -> None:
    pytester.makefile(".toml", good=textwrap.dedent(GOOD.format(bound=100.0)),
                      bad=textwrap.dedent(GOOD.format(bound=1e-9)),
                      other="[tool.something]\nkind = 'x'\n",
                      pyproject="[project]\nname = 'demo'\n")
    pytester.makefile(".toml", broken='kind = "trirotor.scenario"\nduration = 1.0\nTs = 0.003\n'
                      '[controller]\ntype = "smc_tde"\nlamda = 1\n')
    result = pytester.runpytest("-p", "trirotor", "-v")
    result.assert_outcomes(passed=1, failed=2)
    result.stdout.fnmatch_lines(["*bad.toml::bad FAILED*"])
    result.stdout.fnmatch_lines(["*good.toml::good PASSED*"])
    result.stdout.fnmatch_lines(["*scenario bad.toml failed:*", "*metric*axis*value*",
                                 "*peak_torque*phi*<= 1e-09*FAIL*"])
    result.stdout.fnmatch_lines(["*broken.toml: controller.lamda: unknown field 'lamda' (did you mean 'lam'?)*"])
    assert "other.toml::" not in result.stdout.str() and "pyproject.toml::" not in result.stdout.str()
