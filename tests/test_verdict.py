"""A verdict that is never wrong (issue 20): plugin code contained, results that say what made them,
one writer per folder, names that never collide silently, output paths that cannot be subverted,
bad input found before anything moves, undefined metrics said out loud, plausible values checked.
One test (or a parametrized family) per class of failure, each with hostile variants."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import pytest

from trirotor.app.cli import main

pytest_plugins = ["pytester"]

ROOT = Path(__file__).resolve().parents[1]

BASE = """\
kind = "trirotor.scenario"
name = "{name}"
duration = {duration}
Ts = 0.003
[initial]
phi = 0.1
{controller}
[[criteria]]
metric = "peak_torque"
axis = "phi"
max = 100.0
"""
SMC = '[controller]\ntype = "smc_tde"'

PLUGIN = '''
import os, sys

class C:
    telemetry = ()
    def __init__(self, *, Ts, mode="ok", **kw):
        self.mode = mode
        if mode == "init_exit":
            sys.exit(0)
        if mode == "init_chdir":
            os.chdir(kw["to"])
    def reset(self):
        pass
    def report_applied(self, tau):
        if self.mode == "report_exit":
            sys.exit(3)
    def step(self, t, x1, x2, x1d, x2d, x2d_dot):
        m = self.mode
        if m == "exit":
            sys.exit(0)
        if m == "step_chdir":
            os.chdir(os.path.dirname(__file__))
        returns = {"str": "abc", "two": (0.0, 0.0), "four": (0.0, 0.0, 0.0, 0.0), "none": None,
                   "big": (1e308, 0.0, 0.0), "nan": (float("nan"), 0.0, 0.0), "inf": (0.0, float("inf"), 0.0),
                   "bool": (True, 0.0, 0.0), "strs": ("1", "2", "3"), "dict": {"a": 1, "b": 2, "c": 3},
                   "list": [0.0, 0.0, 0.0]}
        return returns.get(m, (0.0, 0.0, 0.0))

class Tel(C):
    telemetry = ("e",)
    def __init__(self, *, Ts, kind="pair"):
        self.mode = "ok"
        self.kind = kind
        if kind in ("pair", "float", "str", "inf"):
            self.e = {"pair": (1.0, 2.0), "float": 1.0, "str": "abc", "inf": (float("inf"), 0.0, 0.0)}[kind]
    def step(self, *args):
        if self.kind == "late_pair":
            self.e = (1.0, 2.0)
        if self.kind == "raise":
            raise SystemExit(0)
        return (0.0, 0.0, 0.0)
    @property
    def S(self):
        if self.kind == "prop_exit":
            sys.exit(0)
        return (0.0, 0.0, 0.0)

class TelS(Tel):
    telemetry = ("S",)

class BadTel(C):
    telemetry = "e"

class Reserved(C):
    telemetry = ("tau",)
'''


def scenario(folder: Path, name: str = "s", controller: str = SMC, duration: float = 0.03) -> Path:
    p = folder / f"{name}.toml"
    p.write_text(BASE.format(name=name, duration=duration, controller=controller), encoding="utf-8")
    return p


def plugin_scenario(folder: Path, name: str, cls: str = "C", params: str = "{}") -> Path:
    (folder / "plug.py").write_text(PLUGIN, encoding="utf-8")
    return scenario(folder, name, f'[controller]\ntype = "python"\nclass = "plug:{cls}"\nparams = {params}')


def run(*args) -> int:
    return main(["run", *map(str, args), "--no-figures"])


# -- plugin code is contained ------------------------------------------------------------------------

@pytest.mark.parametrize("mode,expected", [
    ("exit", "step (t = 0 s) called sys.exit(0) (SystemExit)"),
    ("report_exit", None),  # report_applied is only called with thrust limits: the run passes
    ("str", "step returned 'abc': a str, not 3 numbers"),
    ("two", "step returned (0.0, 0.0): 2 values, not 3"),
    ("four", "4 values, not 3"),
    ("none", "step returned None: a NoneType, not 3 numbers"),
    ("big", "item 0 = 1e+308 is finite but out of range"),
    ("nan", "non-finite command"),
    ("inf", "non-finite command"),
    ("bool", "item 0 is a bool, not a number"),
    ("strs", "item 0 is a str, not a number"),
    ("dict", "a dict, not 3 numbers"),
])
def test_what_step_does_is_a_controller_error_never_exit_0(tmp_path: Path, capsys, mode: str, expected) -> None:
    p = plugin_scenario(tmp_path, "p", params=f'{{mode = "{mode}"}}')
    rc = run(p, "-o", tmp_path / "out")
    out = capsys.readouterr().out
    if expected is None:
        assert rc == 0, out
        return
    assert rc == 1, out
    assert "controller-error" in out and expected in out, out
    summary = json.loads((tmp_path / "out" / "p" / "metrics.json").read_text())
    assert summary["status"] == "controller-error" and summary["passed"] is False


def test_a_list_of_three_numbers_is_a_valid_command(tmp_path: Path) -> None:
    assert run(plugin_scenario(tmp_path, "p", params='{mode = "list"}'), "-o", tmp_path / "out") == 0


def test_report_applied_exiting_is_a_controller_error(tmp_path: Path, capsys) -> None:
    (tmp_path / "plug.py").write_text(PLUGIN)
    p = scenario(tmp_path, "p", '[controller]\ntype = "python"\nclass = "plug:C"\nparams = {mode = "report_exit"}\n'
                               '[actuation]\nf_min = 1.0')
    assert run(p, "-o", tmp_path / "out") == 1
    assert "report_applied called sys.exit(3)" in capsys.readouterr().out


@pytest.mark.parametrize("module", ["import sys\nsys.exit(0)\n", "raise SystemExit(None)\n",
                                    "raise GeneratorExit\n", "1 / 0\n"])
def test_a_module_that_exits_or_fails_at_import_is_bad_input_at_load(tmp_path: Path, capsys, module: str) -> None:
    (tmp_path / "bad_import.py").write_text(module)
    p = scenario(tmp_path, "p", '[controller]\ntype = "python"\nclass = "bad_import:X"')
    for cmd in (["check", str(p)], ["run", str(p), "-o", str(tmp_path / "out")]):
        assert main(cmd) == 2
        err = capsys.readouterr().err
        assert "controller.class: importing 'bad_import' failed" in err, err
    assert not (tmp_path / "out" / "p").exists()


def test_init_that_exits_is_bad_input_naming_controller_class(tmp_path: Path, capsys) -> None:
    p = plugin_scenario(tmp_path, "p", params='{mode = "init_exit"}')
    assert main(["check", str(p)]) == 2
    assert "controller.class: plug:C(...) raised SystemExit" in capsys.readouterr().err


@pytest.mark.parametrize("kind,where,expected", [
    ("pair", "load", "telemetry 'e' = (1.0, 2.0): must be 3 numbers (one per axis), got 2 values"),
    ("float", "load", "telemetry 'e' = 1.0: must be 3 numbers"),
    ("str", "load", "telemetry 'e' = 'abc'"),
    ("inf", "load", "item 0 is inf"),
    ("late_pair", "run", "telemetry 'e' = (1.0, 2.0): must be 3 numbers"),
    ("raise", "run", "called sys.exit(0)"),
])
def test_telemetry_is_checked_before_a_row_is_written(tmp_path: Path, capsys, kind: str, where: str,
                                                      expected: str) -> None:
    p = plugin_scenario(tmp_path, "p", "Tel", f'{{kind = "{kind}"}}')
    rc = run(p, "-o", tmp_path / "out")
    captured = capsys.readouterr()
    if where == "load":
        assert rc == 2 and expected in captured.err, captured.err
        assert not (tmp_path / "out" / "p").exists()
        return
    assert rc == 1 and expected in captured.out, captured.out
    lines = (tmp_path / "out" / "p" / "timeseries.csv").read_text().splitlines()
    assert len(lines) == 1  # the header only: no row with a wrong number of fields
    assert {len(x.split(",")) for x in lines} == {len(lines[0].split(","))}


def test_a_telemetry_property_that_exits_is_refused_at_load(tmp_path: Path, capsys) -> None:
    assert run(plugin_scenario(tmp_path, "p", "TelS", '{kind = "prop_exit"}'), "-o", tmp_path / "out") == 2
    assert "controller.class: plug:TelS.S raised SystemExit" in capsys.readouterr().err


@pytest.mark.parametrize("cls,expected", [("BadTel", "must be a tuple of attribute names"),
                                          ("Reserved", "would record columns tau_phi")])
def test_a_telemetry_declaration_that_cannot_be_recorded_is_refused(tmp_path: Path, capsys, cls: str,
                                                                     expected: str) -> None:
    assert main(["check", str(plugin_scenario(tmp_path, "p", cls))]) == 2
    assert expected in capsys.readouterr().err


def test_a_plugin_that_changes_directory_cannot_move_the_results(tmp_path: Path, monkeypatch) -> None:
    work, elsewhere = tmp_path / "work", tmp_path / "elsewhere"
    work.mkdir()
    elsewhere.mkdir()
    p = plugin_scenario(work, "p", params=f'{{mode = "init_chdir", to = "{elsewhere}"}}')
    q = plugin_scenario(work, "q", params='{mode = "step_chdir"}')
    monkeypatch.chdir(work)
    assert main(["run", "p.toml", "q.toml", "-o", "out", "--no-figures"]) == 0
    assert (work / "out" / "p" / "metrics.json").is_file() and (work / "out" / "q" / "metrics.json").is_file()
    assert not (elsewhere / "out").exists() and not any(elsewhere.iterdir())


def test_the_plugin_contract_under_pytest_fails_never_passes(pytester: pytest.Pytester) -> None:
    (pytester.path / "plug.py").write_text(PLUGIN)
    pytester.makefile(".toml", s=BASE.format(name="s", duration=0.03, controller=(
        '[controller]\ntype = "python"\nclass = "plug:C"\nparams = {mode = "exit"}')))
    result = pytester.runpytest_subprocess("-p", "trirotor")
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(["*controller-error*sys.exit(0)*"])


# -- one writer per results folder ----------------------------------------------------------------------

HOLDER = """
import sys, time
from trirotor.outputs.lock import FolderLock
lock = FolderLock(sys.argv[1])
lock.acquire()
print("held", flush=True)
time.sleep(60)
"""


def _hold(folder: Path) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(folder)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "held"
    return proc


SWEEP = """\
kind = "trirotor.sweep"
name = "sw"
base = "s.toml"
seed = 1
[[dimension]]
path = "initial.phi"
values = [0.1, 0.2]
"""


@pytest.mark.parametrize("command", ["run", "compare", "sweep"])
def test_a_second_writer_refuses_at_once_with_exit_4_and_the_holders_pid(tmp_path: Path, capsys, command: str) -> None:
    sc = scenario(tmp_path, "s")
    (tmp_path / "sw.toml").write_text(SWEEP)
    out = tmp_path / "out"
    target = {"run": out / "s", "compare": out / "s" / "compare", "sweep": out / "sw"}[command]
    holder = _hold(target)
    try:
        args = {"run": ["run", str(sc), "--no-figures"], "compare": ["compare", str(sc), "--no-figures"],
                "sweep": ["sweep", str(tmp_path / "sw.toml"), "--workers", "1"]}[command]
        assert main([*args, "-o", str(out)]) == 4
        assert f"another trirotor process (pid {holder.pid})" in capsys.readouterr().err
        assert not target.exists()
    finally:
        holder.kill()
        holder.wait()
    if command == "run":  # the holder died: its lock is stale and taken over
        assert run(sc, "-o", out) == 0
        assert not (out / "s.lock").exists()


def test_a_lock_of_a_dead_process_is_taken_over(tmp_path: Path) -> None:
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    out = tmp_path / "out"
    out.mkdir()
    (out / "s.lock").write_text(dead.stdout)
    assert run(scenario(tmp_path, "s"), "-o", out) == 0
    assert sorted(p.name for p in out.iterdir()) == ["s"]


def test_the_lock_is_exclusive_within_one_process_too(tmp_path: Path) -> None:
    from trirotor.outputs.lock import FolderBusy, FolderLock

    first = FolderLock(tmp_path / "x")
    first.acquire()
    with pytest.raises(FolderBusy, match=f"pid {os.getpid()}"):
        FolderLock(tmp_path / "x").acquire()
    first.release()
    FolderLock(tmp_path / "x").acquire()


# -- names never collide silently ----------------------------------------------------------------------

def test_compare_labels_that_map_to_one_folder_get_distinct_folders(tmp_path: Path, capsys) -> None:
    (tmp_path / "plug.py").write_text(PLUGIN)
    sc = scenario(tmp_path, "s")
    rc = main(["compare", str(sc), "--controller", 'plug:C:tag="a b"', "--controller", 'plug:C:tag="a_b"',
               "--controller", 'plug:C:tag="A_B"', "-o", str(tmp_path / "out"), "--no-figures"])
    assert rc == 0, capsys.readouterr()
    out = tmp_path / "out" / "s" / "compare"
    folders = sorted(p.name for p in out.iterdir() if p.is_dir())
    assert len(folders) == 4, folders  # scenario and the three, none overwritten
    assert len({f.casefold() for f in folders}) == 4
    text = (out / "comparison.md").read_text()
    for label in ("plug.C_tag=a b", "plug.C_tag=a_b", "plug.C_tag=A_B"):
        assert label in text
    for f in folders:
        assert json.loads((out / f / "metrics.json").read_text())["scenario"] == f


def test_compare_label_folders_avoid_the_comparison_files(tmp_path: Path) -> None:
    from trirotor.app.compare import distinct_folders

    got = distinct_folders(["comparison.md", "x", "x.partial", "y" * 300, "y" * 299 + "z"])
    assert got[0] != "comparison.md" and got[2] != "x.partial"
    assert len(set(got)) == 5 and all(len(g) <= 100 for g in got)


def test_the_pytest_plugin_keeps_both_results_of_a_x_and_b_x(pytester: pytest.Pytester) -> None:
    for sub in ("a", "b"):
        (pytester.path / sub).mkdir()
        (pytester.path / sub / "x.toml").write_text(BASE.replace('name = "{name}"\n', "").format(
            duration=0.03, controller=SMC))
    result = pytester.runpytest("-p", "trirotor", "--trirotor-results", "out")
    result.assert_outcomes(passed=2)
    assert (pytester.path / "out" / "a" / "x" / "metrics.json").is_file()
    assert (pytester.path / "out" / "b" / "x" / "metrics.json").is_file()


def test_the_pytest_plugin_reports_two_scenarios_of_one_name(pytester: pytest.Pytester) -> None:
    for stem in ("one", "two"):
        pytester.makefile(".toml", **{stem: BASE.format(name="same", duration=0.03, controller=SMC)})
    result = pytester.runpytest("-p", "trirotor", "--trirotor-results", "out")
    result.assert_outcomes(failed=2)
    result.stdout.fnmatch_lines(["*same folder as those of*"])


# -- output paths ------------------------------------------------------------------------------------

def test_a_dangling_symlink_at_the_results_folder_is_replaced_never_written_through(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    target = tmp_path / "nowhere"
    for name in ("s", "s.partial", "s.previous"):
        (out / name).symlink_to(target / name)
    assert run(scenario(tmp_path, "s"), "-o", out) == 0
    assert (out / "s").is_dir() and not (out / "s").is_symlink()
    assert (out / "s" / "metrics.json").is_file()
    assert not target.exists()
    assert sorted(p.name for p in out.iterdir()) == ["s"]


def test_a_symlink_to_a_folder_is_refused_with_exit_4(tmp_path: Path, capsys) -> None:
    out, elsewhere = tmp_path / "out", tmp_path / "elsewhere"
    out.mkdir()
    elsewhere.mkdir()
    (out / "s").symlink_to(elsewhere)
    assert run(scenario(tmp_path, "s"), "-o", out) == 4
    assert f"{out / 's'}: the results folder is a symbolic link" in capsys.readouterr().err
    assert not any(elsewhere.iterdir())


@pytest.mark.parametrize("command,in_the_way", [("run", "s"), ("compare", "s/compare"), ("compare", "s"),
                                                ("run", "")])
def test_a_file_where_a_folder_is_expected_is_exit_4_with_the_path(tmp_path: Path, capsys, command: str,
                                                                   in_the_way: str) -> None:
    out = tmp_path / "out"
    blocker = out / in_the_way if in_the_way else out
    blocker.parent.mkdir(parents=True, exist_ok=True)
    blocker.write_text("not a folder")
    args = ["run", "--no-figures"] if command == "run" else ["compare", "--no-figures"]
    assert main([args[0], str(scenario(tmp_path, "s")), args[1], "-o", str(out)]) == 4
    err = capsys.readouterr().err
    assert str(blocker) in err and "internal error" not in err, err
    assert blocker.read_text() == "not a folder"


def test_pytest_results_option_naming_a_file_is_one_line(pytester: pytest.Pytester) -> None:
    pytester.makefile(".toml", s=BASE.format(name="s", duration=0.03, controller=SMC))
    (pytester.path / "taken").write_text("a file")
    result = pytester.runpytest_subprocess("-p", "trirotor", "--trirotor-results", "taken")
    assert result.ret != 0
    text = result.stderr.str() + result.stdout.str()
    assert "--trirotor-results taken: is a file, not a folder" in text and "Traceback" not in text, text


def test_an_interrupted_compare_rerun_leaves_no_old_comparison(tmp_path: Path, monkeypatch) -> None:
    sc = scenario(tmp_path, "s")
    out = tmp_path / "out"
    assert main(["compare", str(sc), "--controller", "pid", "-o", str(out), "--no-figures"]) in (0, 1)
    cmp = out / "s" / "compare"
    assert (cmp / "comparison.md").is_file()
    from trirotor.app import compare

    real, calls = compare.evaluate, []

    def interrupted(sim, scn, *a, **k):
        calls.append(scn.name)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(sim, scn, *a, **k)

    monkeypatch.setattr(compare, "evaluate", interrupted)
    assert main(["compare", str(sc), "--controller", "pid", "-o", str(out), "--no-figures"]) == 130
    assert not (cmp / "comparison.md").exists() and not (cmp / "comparison.csv").exists()
    assert (out / "s" / "compare.previous" / "comparison.md").is_file()  # the old one, named as such
    assert not (out / "s" / "compare.lock").exists() and not (out / "s.lock").exists()
    monkeypatch.undo()
    assert main(["compare", str(sc), "--controller", "pid", "-o", str(out), "--no-figures"]) in (0, 1)
    assert sorted(p.name for p in (out / "s").iterdir()) == ["compare"]


# -- a result says what made it -------------------------------------------------------------------------

GAIN_PLUGIN = '''
from helper import KP
from pkg.sub import KD
import numpy

class Pd:
    telemetry = ()
    def __init__(self, *, Ts):
        pass
    def reset(self):
        pass
    def report_applied(self, tau):
        pass
    def step(self, t, x1, x2, x1d, x2d, x2d_dot):
        return tuple(-KP * (a - b) - KD * v for a, b, v in zip(x1, x1d, x2))
'''


def _gain_plugin(folder: Path) -> Path:
    (folder / "gains.py").write_text(GAIN_PLUGIN)
    (folder / "helper.py").write_text("KP = 1.0\n")
    (folder / "pkg").mkdir()
    (folder / "pkg" / "__init__.py").write_text("")
    (folder / "pkg" / "sub.py").write_text("from .deep import KD\n")
    (folder / "pkg" / "deep.py").write_text("KD = 0.1\n")
    return scenario(folder, "s", '[controller]\ntype = "python"\nclass = "gains:Pd"')


def test_the_local_import_closure_holds_every_local_module_and_nothing_installed(tmp_path: Path) -> None:
    from trirotor.spec.plugins import plugin_files

    _gain_plugin(tmp_path)
    files = plugin_files("gains:Pd", tmp_path)
    assert set(files) == {"gains.py", "helper.py", "pkg/__init__.py", "pkg/sub.py", "pkg/deep.py"}, files


def test_metrics_json_records_the_hashes_and_versions(tmp_path: Path) -> None:
    sc = _gain_plugin(tmp_path)
    assert run(sc, "-o", tmp_path / "a") == 0
    first = json.loads((tmp_path / "a" / "s" / "metrics.json").read_text())
    prov = first["provenance"]
    assert {"definition_hash", "plant_fmu_sha256", "controller_files", "files"} <= set(prov)
    assert prov["plant_fmu_sha256"] == first["fmu_sha256"] and "helper.py" in prov["controller_files"]
    assert first["versions"]["trirotor"]
    (tmp_path / "pkg" / "deep.py").write_text("KD = 0.2\n")
    assert run(sc, "-o", tmp_path / "b") == 0
    second = json.loads((tmp_path / "b" / "s" / "metrics.json").read_text())["provenance"]
    assert second["definition_hash"] != prov["definition_hash"]
    assert second["controller_files"]["pkg/deep.py"] != prov["controller_files"]["pkg/deep.py"]


def _resume_setup(tmp_path: Path):
    from fmpy.util import sha256_checksum

    from trirotor.app.sweep_run import _start_outdir
    from trirotor.fmi.plant import resolve_fmu
    from trirotor.spec.sweep_spec import load_sweep

    _gain_plugin(tmp_path)
    (tmp_path / "sw.toml").write_text(SWEEP)
    sweep = load_sweep(tmp_path / "sw.toml")
    fmu = resolve_fmu(None)
    out = tmp_path / "res" / "sw"
    _start_outdir(sweep, out, False, sha256_checksum(str(fmu)))
    (out / "runs.csv").write_text(",".join(sweep.columns) + "\n")
    manifest = json.loads((out / "sweep.json").read_text())
    assert "helper.py" in manifest["provenance"]["parts"]["definition"]["files"]
    assert manifest["versions"]["python"]
    return out, fmu


@pytest.mark.parametrize("change,expected", [
    ("helper", "the file helper.py changed"),
    ("deep", "the file pkg/deep.py changed"),
    ("fmu", "the plant FMU changed"),
    ("base", "the base scenario changed"),
])
def test_resume_refuses_a_changed_definition_naming_what_changed(tmp_path: Path, capsys, change: str,
                                                                   expected: str) -> None:
    out, fmu = _resume_setup(tmp_path)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    args = ["sweep", str(tmp_path / "sw.toml"), "-o", str(tmp_path / "res"), "--resume"]
    if change == "helper":
        (tmp_path / "helper.py").write_text("KP = 2.0\n")
    elif change == "deep":
        (tmp_path / "pkg" / "deep.py").write_text("KD = 0.3\n")
    elif change == "base":
        text = (tmp_path / "s.toml").read_text()
        (tmp_path / "s.toml").write_text(text.replace("max = 100.0", "max = 99.0"))
    else:
        other = tmp_path / "other.fmu"
        other.write_bytes(fmu.read_bytes())
        with zipfile.ZipFile(other, "a") as zf:
            zf.comment = b"a different build"
        args += ["--fmu", str(other)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "cannot resume" in err and expected in err, err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # untouched
