"""benchmarks/speed_table.py, the one command behind the README's speed figures, runs and prints
its table with the machine and the date (a smoke run: no timing is asserted, numbers depend on
the machine)."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _module():
    spec = importlib.util.spec_from_file_location("speed_table", ROOT / "benchmarks" / "speed_table.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_speed_table_prints_the_rows_with_machine_and_date(capsys) -> None:
    mod = _module()
    assert mod.main(["--quick", "--only", "python_master", "controller_python"]) == 0
    out = capsys.readouterr().out
    head = out.splitlines()[0]
    assert head.startswith("Speed on ") and re.search(r"\d{4}-\d\d-\d\d \d\d:\d\d UTC", head)
    assert "CPUs" in head and "load average" in head and "commit " in head
    rows = {ln.split("|")[1].strip(): ln for ln in out.splitlines() if ln.startswith("| ") and "---" not in ln}
    assert set(rows) == {"what", "Python master", "controller step, Python"}
    assert "x real time" in rows["Python master"] and "us per step" in rows["controller step, Python"]
    best = float(rows["Python master"].split("|")[2].replace(",", ""))
    assert best > 0

