"""The command line as a control engineer uses it: help with examples, `run DIR` with -k, -x,
--junitxml and --json, `new NAME`, `list signals|controllers`, plugins from the current folder and
a scheduler that is not there."""

from __future__ import annotations

import json
import re
import socket
import textwrap
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from trirotor.app.cli import _COMMANDS, _parser, main
from trirotor.app.run_select import KeywordExpression
from trirotor.errors import BadInput

SHORT = """
kind = "trirotor.scenario"
name = "{name}"
duration = 0.3
Ts = 0.003
[initial]
phi = 0.1
[controller]
type = "{ctrl}"
{extra}
[[criteria]]
metric = "peak_torque"
axis = "phi"
max = {bound}
"""


def write(folder: Path, name: str, bound: float = 100.0, ctrl: str = "smc_tde", extra: str = "") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / f"{name}.toml"
    p.write_text(textwrap.dedent(SHORT.format(name=name, bound=bound, ctrl=ctrl, extra=extra)), encoding="utf-8")
    return p


# --- help -------------------------------------------------------------------------------------

def test_top_level_help_has_examples_and_no_rest_markup() -> None:
    text = _parser().format_help()
    assert "``" not in text and ":func:" not in text
    assert "examples:" in text and "trirotor run scenarios/" in text and "exit codes:" in text
    for name, (line, _) in _COMMANDS.items():
        assert name in text and line[:30] in " ".join(text.split())


def _subparsers():
    p = _parser()
    action = next(a for a in p._actions if a.__class__.__name__ == "_SubParsersAction")
    return action.choices


def test_every_subcommand_has_a_description_an_example_and_help_on_each_argument() -> None:
    subs = _subparsers()
    assert set(subs) == set(_COMMANDS)
    for name, sp in subs.items():
        text = sp.format_help()
        assert "examples:" in text and f"trirotor {name}" in text.split("examples:")[1], name
        assert "``" not in text
        for action in sp._actions:
            if action.dest == "help":
                continue
            assert action.help, f"trirotor {name}: {action.option_strings or action.dest} has no help"
        for example in _COMMANDS[name][1]:  # the examples parse
            argv = [a.strip('"') for a in re.findall(r'"[^"]*"|\S+', example)][1:]
            _parser().parse_args(argv)


# --- run DIR, -k, -x, --junitxml, --json ----------------------------------------------------

def test_keyword_expression() -> None:
    e = KeywordExpression("tracking and not (paper or fast)")
    assert e.matches("my_tracking") and not e.matches("paper_tracking") and not e.matches("fast_tracking")
    assert KeywordExpression("Inertia").matches("x", "scenarios/nominal_inertia_plus30.toml")
    for bad in ("", "a and", "(a", "or b", "a b"):
        with pytest.raises(BadInput):
            KeywordExpression(bad)


def test_run_a_folder_recursively_with_k_and_result_files(tmp_path: Path, capsys) -> None:
    root = tmp_path / "cases"
    write(root, "alpha_ok")
    write(root / "sub", "beta_ok")
    write(root / "sub", "beta_fail", bound=1e-9)
    (root / "sub" / "notes.toml").write_text('title = "not a scenario"\n')
    (root / "sub" / "sw.toml").write_text('kind = "trirotor.sweep"\nbase = "beta_ok.toml"\n')
    write(root / ".hidden", "hidden_one")
    out, js, xml = tmp_path / "r", tmp_path / "o" / "run.json", tmp_path / "o" / "junit.xml"
    code = main(["run", str(root), "-o", str(out), "--no-figures", "--json", str(js), "--junitxml", str(xml)])
    captured = capsys.readouterr()
    assert code == 1
    assert sorted(p.name for p in out.iterdir()) == ["alpha_ok", "beta_fail", "beta_ok"]
    assert captured.out.strip().splitlines()[-1] == "3 scenarios: 2 passed, 1 failed, 0 errors (runs that ended early)"
    doc = json.loads(js.read_text())
    assert doc["totals"] == {"scenarios": 3, "passed": 2, "failed": 1, "errors": 0, "not_run": 0}
    by = {s["name"]: s for s in doc["scenarios"]}
    assert by["beta_fail"]["verdict"] == "fail" and by["beta_fail"]["criteria"][0]["passed"] is False
    assert by["alpha_ok"]["results"] == str(out / "alpha_ok") and by["alpha_ok"]["file"].endswith("alpha_ok.toml")
    suite = ET.parse(xml).getroot().find("testsuite")
    assert suite.get("tests") == "3" and suite.get("failures") == "1" and suite.get("errors") == "0"
    cases = {c.get("name"): c for c in suite.iter("testcase")}
    assert cases["beta_fail"].find("failure") is not None and "peak_torque" in cases["beta_fail"].find("failure").text
    props = {p.get("name"): p.get("value") for p in cases["alpha_ok"].iter("property")}
    assert props["verdict"] == "pass" and props["peak_torque[phi].pass"] == "true"

    assert main(["run", str(root), "-k", "beta and not fail", "-o", str(out), "--no-figures"]) == 0
    text = capsys.readouterr().out
    assert "-k 'beta and not fail': 1 scenario of 3 selected" in text and "== beta_ok" in text
    assert text.strip().splitlines()[-1].startswith("1 scenario: 1 passed")
    assert main(["run", str(root), "-k", "nothing_like_it", "-o", str(out)]) == 2
    assert "selects none of the 3 scenarios" in capsys.readouterr().err


def test_exitfirst_stops_and_records_the_rest_as_not_run(tmp_path: Path, capsys) -> None:
    root = tmp_path / "cases"
    write(root, "a_fail", bound=1e-9)
    write(root, "b_ok")
    xml = tmp_path / "j.xml"
    assert main(["run", str(root), "-x", "-o", str(tmp_path / "r"), "--no-figures", "--junitxml", str(xml)]) == 1
    text = capsys.readouterr().out
    assert "== b_ok" not in text and "1 not run (-x stopped at the first failure)" in text
    suite = ET.parse(xml).getroot().find("testsuite")
    assert suite.get("skipped") == "1" and not (tmp_path / "r" / "b_ok").exists()


def test_run_of_a_missing_path_or_an_empty_folder_is_bad_input(tmp_path: Path, capsys) -> None:
    assert main(["run", str(tmp_path / "nope")]) == 2
    assert "no such file or folder" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["run", str(tmp_path / "empty")]) == 2
    assert "no scenario file" in capsys.readouterr().err


def test_a_short_native_run_prints_a_readable_wall_time() -> None:
    from trirotor.app.cli import _run_summary, _wall
    from trirotor.app.run_select import Outcome

    assert _wall(0.0048) == "4.8 ms" and _wall(1.234) == "1.23 s"
    assert _run_summary([Outcome("a", "a.toml", "error")], False).startswith("1 scenario: 0 passed, 0 failed, 1 error ")


# --- new --------------------------------------------------------------------------------------

@pytest.mark.parametrize("template", ["tracking", "stabilization", "step"])
def test_new_writes_a_commented_scenario_that_checks_and_runs(template: str, tmp_path: Path, capsys,
                                                              monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["new", f"my_{template}", "--template", template]) == 0
    path = tmp_path / f"my_{template}.toml"
    text = path.read_text()
    assert text.count("#") > 15 and f'name = "my_{template}"' in text
    assert main(["check", str(path)]) == 0
    if template == "tracking":  # the default, run in full: it passes
        assert main(["run", str(path), "-o", "res", "--no-figures"]) == 0
        assert "PASS" in capsys.readouterr().out
    assert main(["new", f"my_{template}"]) == 2  # never overwrites
    assert "--force" in capsys.readouterr().err


def test_new_refuses_a_bad_name(tmp_path: Path, capsys) -> None:
    assert main(["new", "../x y", "-d", str(tmp_path)]) == 2
    assert "a scenario name is" in capsys.readouterr().err


# --- list -------------------------------------------------------------------------------------

def test_list_signals_gives_fields_and_units(capsys) -> None:
    assert main(["list", "signals"]) == 0
    out = capsys.readouterr().out
    sine = out.split("\nsine ")[1].split("\nsquare ")[0]
    assert re.search(r"frequency\s+required\s+Frequency \[Hz\]", sine)
    assert re.search(r"phase\s+default 0.0\s+Phase at t = 0 \[rad\]", sine)
    assert "[u] is the signal's unit" in out and "``" not in out


def test_list_controllers_names_what_compare_accepts(capsys) -> None:
    from trirotor.app.compare import BASELINES

    assert main(["list", "controllers"]) == 0
    out = capsys.readouterr().out
    assert "compare --controller" in out
    for name in ("scenario", *BASELINES):
        assert re.search(rf"^  {name}\s", out, flags=re.M), name


# --- plugins from the current folder ------------------------------------------------------------

PLUGIN = """
class Zero:
    def __init__(self, *, Ts, gain=0.0):
        self.gain = gain
    def step(self, t, x1, x2, x1d, x2d, x2d_dot):
        return (0.0, 0.0, 0.0)
    def report_applied(self, tau):
        pass
    def reset(self):
        pass
"""


def test_a_plugin_in_the_current_folder_imports_without_pythonpath(tmp_path: Path, monkeypatch, capsys) -> None:
    work = tmp_path / "work"
    work.mkdir()
    (work / "cwd_only_plugin_mod.py").write_text(PLUGIN)
    scen = write(tmp_path / "elsewhere", "plug", ctrl="python", extra='class = "cwd_only_plugin_mod:Zero"')
    monkeypatch.chdir(work)
    assert main(["check", str(scen)]) == 0
    missing = write(tmp_path / "elsewhere", "plug2", ctrl="python", extra='class = "cwd_absent_plugin_mod:Zero"')
    assert main(["check", str(missing)]) == 2
    err = capsys.readouterr().err
    assert f"looked in {scen.parent}, {work} and the installed packages" in err


# --- an unreachable scheduler -------------------------------------------------------------------

def test_a_refused_scheduler_connection_fails_within_seconds(tmp_path: Path, capsys) -> None:
    with socket.socket() as s:  # a port where nothing listens
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    sweep = tmp_path / "sw.toml"
    write(tmp_path, "base")
    sweep.write_text('kind = "trirotor.sweep"\nname = "sw"\nbase = "base.toml"\n[[dimension]]\n'
                     'path = "plant.Ix"\nvalues = [0.1, 0.12]\n')
    t0 = time.perf_counter()
    code = main(["sweep", str(sweep), "--scheduler", f"tcp://127.0.0.1:{port}", "-o", str(tmp_path / "r")])
    took = time.perf_counter() - t0
    assert code == 2 and "cannot reach the Dask scheduler" in capsys.readouterr().err
    assert took < 10.0, f"a refused connection took {took:.1f} s to report"


# --- glitches -----------------------------------------------------------------------------------

def test_the_sweep_summary_table_lines_up_with_long_criterion_names() -> None:
    from trirotor.outputs.sweep_report import format_summary

    crit = [{"metric": "reaching_time", "axis": "theta", "max": 0.271, "min": None, "pass_rate": 1.0},
            {"metric": "max_error", "axis": "phi", "max": 0.001, "min": None, "pass_rate": 0.5},
            {"metric": "reaching_margin", "axis": "theta", "max": None, "min": 0.0, "pass_rate": 1.0}]
    stats = {"p5": 0.1, "p50": 0.2, "p95": 0.3, "max": 0.4, "min": 0.05, "n": 10}
    summary = {"sweep": "s", "runs_recorded": 10, "runs_total": 10, "passed": 5, "pass_rate": 0.5,
               "status_counts": {"ok": 10}, "throughput_runs_per_s": 0, "criteria": crit,
               "metrics": {f"{c['metric']}.{c['axis']}": stats for c in crit}, "worst_runs": [],
               "not_finished_count": 0}
    lines = format_summary(summary).splitlines()
    table = [ln for ln in lines if "pass rate" in ln or "%" in ln and ln.startswith("   ") and "." in ln.split()[0]]
    header, rows = table[0], table[1:]
    assert len(rows) == 3
    end = header.index("pass rate") + len("pass rate")
    for row in rows:
        assert row[end - 1] == "%", (header, row)  # the pass rate column ends under its header
        assert len(row) == len(header), (header, row)


def test_the_exported_run_is_named_as_the_help_says(tmp_path: Path, capsys) -> None:
    write(tmp_path, "base")
    sweep = tmp_path / "sweep_file.toml"
    sweep.write_text('kind = "trirotor.sweep"\nname = "mismatch"\nbase = "base.toml"\n[[dimension]]\n'
                     'path = "plant.Ix"\nvalues = [' + ", ".join(f"{0.1 + 0.001 * i}" for i in range(12)) + ']\n')
    sub = _subparsers()["sweep"]
    help_text = " ".join(sub.format_help().split())
    assert "<output>/<name>/<name>-<N>.toml" in help_text and "zero-padded" in help_text
    assert main(["sweep", str(sweep), "--export-run", "7", "-o", str(tmp_path / "r")]) == 0
    path = Path(capsys.readouterr().out.strip().splitlines()[-1])
    assert path == tmp_path / "r" / "mismatch" / "mismatch-07.toml" and path.is_file()
    assert main(["check", str(path)]) == 0
