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


def test_the_pytest_plugin_keeps_both_results_of_a_x_and_b_x(pytester: pytest.Pytester, monkeypatch) -> None:
    from trirotor.outputs import report

    monkeypatch.setattr(report, "write_figures", lambda result, outdir: [])  # (in-process: no figures, faster)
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
    blocker = out / in_the_way if in_the_way else out  # (-o naming a file: exit 4 too)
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


# -- checked before anything moves --------------------------------------------------------------------

def _previous_result(tmp_path: Path) -> tuple[Path, bytes]:
    """A result of scenario s in out/s, to see that a refused rerun does not move it."""
    out = tmp_path / "out"
    assert run(scenario(tmp_path, "s"), "-o", out) == 0
    return out, (out / "s" / "metrics.json").read_bytes()


def _without_cosimulation(src: Path, dest: Path) -> Path:
    """A copy of a controller FMU whose model description declares no Co-Simulation interface."""
    import re

    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "modelDescription.xml":
                data = re.sub(rb"<CoSimulation\b[^>]*?/>|<CoSimulation\b.*?</CoSimulation>", b"", data, flags=re.S)
            zout.writestr(item, data)
    return dest


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_a_controller_fmu_it_cannot_drive_is_refused_at_load_before_the_old_result_moves(
        tmp_path: Path, capsys, version: str) -> None:
    from trirotor.fmi.controller_fmu import ensure_controller_fmu

    out, old = _previous_result(tmp_path)
    _without_cosimulation(ensure_controller_fmu(version), tmp_path / "ctl.fmu")
    scenario(tmp_path, "s", '[controller]\ntype = "fmu"\npath = "ctl.fmu"')
    for cmd in (["check", str(tmp_path / "s.toml")], ["run", str(tmp_path / "s.toml"), "-o", str(out)]):
        assert main(cmd) == 2
        assert "controller.path: the FMU has no Co-Simulation interface" in capsys.readouterr().err
    assert (out / "s" / "metrics.json").read_bytes() == old and not (out / "s.previous").exists()


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_a_controller_fmu_it_can_drive_passes_check(tmp_path: Path, capsys, version: str) -> None:
    import shutil

    from trirotor.fmi.controller_fmu import ensure_controller_fmu

    shutil.copy(ensure_controller_fmu(version), tmp_path / "ctl.fmu")
    scenario(tmp_path, "s", '[controller]\ntype = "fmu"\npath = "ctl.fmu"')
    assert main(["check", "--strict", str(tmp_path / "s.toml")]) == 0, capsys.readouterr().err


def test_check_refuses_a_plant_fmu_given_as_controller(tmp_path: Path, capsys) -> None:
    import shutil

    from trirotor.fmi.plant import resolve_fmu

    shutil.copy(resolve_fmu(None), tmp_path / "plant.fmu")
    scenario(tmp_path, "s", '[controller]\ntype = "fmu"\npath = "plant.fmu"')
    assert main(["check", str(tmp_path / "s.toml")]) == 2
    err = capsys.readouterr().err
    assert "controller.mapping:" in err and "must be the controller's inputs (is this a plant FMU?)" in err, err


def _bomb(path: Path, size: int) -> Path:
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
        zf.writestr("modelDescription.xml", "<fmiModelDescription/>")
        with zf.open("binaries/linux64/huge.so", "w", force_zip64=True) as fh:
            chunk = bytes(1 << 20)
            for _ in range(size >> 20):
                fh.write(chunk)
    return path


def test_an_fmu_archive_member_beyond_the_limit_is_refused_before_extraction(tmp_path: Path, capsys,
                                                                             monkeypatch) -> None:
    from trirotor.spec import schema

    bomb = _bomb(tmp_path / "bomb.fmu", 3 << 20)
    monkeypatch.setattr(schema, "MAX_FMU_MEMBER_BYTES", 2 << 20)  # the stated limit, scaled for a test
    monkeypatch.setattr(schema.check_fmu_archive, "__defaults__", (2 << 20, schema.MAX_FMU_TOTAL_BYTES))
    import fmpy

    def no_extraction(*args, **kwargs):
        raise AssertionError("extracted")

    monkeypatch.setattr(fmpy, "extract", no_extraction)
    assert run(scenario(tmp_path, "s"), "--fmu", bomb, "-o", tmp_path / "out") == 3
    assert "'binaries/linux64/huge.so' declares 3145728 bytes" in capsys.readouterr().err
    scenario(tmp_path, "c", '[controller]\ntype = "fmu"\npath = "bomb.fmu"')
    assert main(["check", str(tmp_path / "c.toml")]) == 2
    assert "refused before extraction" in capsys.readouterr().err


def test_the_stated_member_limit_refuses_a_512_mib_member(tmp_path: Path) -> None:
    from trirotor.spec.schema import MAX_FMU_MEMBER_BYTES, FmuArchiveProblem, check_fmu_archive

    assert MAX_FMU_MEMBER_BYTES < 512 * 1024 * 1024
    bomb = _bomb(tmp_path / "big.fmu", MAX_FMU_MEMBER_BYTES + (1 << 20))
    with pytest.raises(FmuArchiveProblem, match="refused before extraction"):
        check_fmu_archive(bomb)


@pytest.mark.parametrize("ts,duration,expected", [
    ("5e-324", "0.03", "Ts = 5e-324 s is outside [1e-06, 3600] s"),
    ("1e-6", "1e308", "more than the 1000000 a run may have"),
    ("4000.0", "8000.0", "Ts = 4000.0 s is outside"),
])
def test_ts_and_the_sample_count_have_bounds_and_check_goes_on(tmp_path: Path, capsys, ts: str, duration: str,
                                                               expected: str) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(BASE.format(name="bad", duration=duration, controller=SMC).replace("Ts = 0.003", f"Ts = {ts}"))
    good = scenario(tmp_path, "good")
    assert main(["check", str(bad), str(good)]) == 2
    captured = capsys.readouterr()
    assert expected in captured.err and "internal error" not in captured.err, captured.err
    assert f"{good}: ok" in captured.out
    assert run(bad, "-o", tmp_path / "out") == 2


def test_check_goes_on_after_a_bug_of_ours(tmp_path: Path, capsys, monkeypatch) -> None:
    from trirotor.spec import sweep_spec

    real = sweep_spec.load_any

    def flaky(path):
        if Path(path).name == "a.toml":
            raise OverflowError("cannot convert float infinity to integer")
        return real(path)

    monkeypatch.setattr(sweep_spec, "load_any", flaky)
    a, b = scenario(tmp_path, "a"), scenario(tmp_path, "b")
    assert main(["check", str(a), str(b)]) == 70
    captured = capsys.readouterr()
    assert "a.toml: internal error: OverflowError" in captured.err and f"{b}: ok" in captured.out


# -- plausible values ---------------------------------------------------------------------------------

PLAUSIBLE = """\
kind = "trirotor.scenario"
name = "p"
duration = {duration}
Ts = {ts}
[initial]
phi = {phi}
phi_dot = {rate}
[controller]
type = "smc_tde"
[reference.theta]
type = "step"
time = 0.1
final = {ref}
[[criteria]]
metric = "max_error"
axis = "theta"
max = 1.0
"""


def _plausible(tmp_path: Path, phi="0.1", ts="0.003", duration="0.3", rate="0.0", ref="0.1") -> Path:
    p = tmp_path / "p.toml"
    p.write_text(PLAUSIBLE.format(phi=phi, ts=ts, duration=duration, rate=rate, ref=ref))
    return p


@pytest.mark.parametrize("kw,expected", [
    ({"phi": "45"}, 'initial.phi = 45: beyond 2 pi rad; degrees? write "45 deg"'),
    ({"phi": "-90.0"}, 'degrees? write "-90 deg"'),
    ({"ts": "3", "duration": "30"}, "Ts = 3 s: beyond 0.1 s"),
    ({"duration": "900"}, "300000 samples: beyond 200000"),
    ({"ref": "30"}, 'reference.theta.final = 30: beyond 2 pi rad'),
])
def test_check_warns_on_implausible_values_and_strict_refuses_them(tmp_path: Path, capsys, kw, expected) -> None:
    p = _plausible(tmp_path, **kw)
    assert main(["check", str(p)]) == 0
    captured = capsys.readouterr()
    assert f"{p}: warning: " in captured.err and expected in captured.err, captured.err
    assert "1 warning" in captured.out
    assert main(["check", "--strict", str(p)]) == 2
    assert f"{p}: error: " in capsys.readouterr().err


def test_plausible_values_pass_without_warning(tmp_path: Path, capsys) -> None:
    assert main(["check", "--strict", str(_plausible(tmp_path, phi='"45 deg"', rate='"30 deg/s"'))]) == 0
    assert "warning" not in capsys.readouterr().err
    assert main(["check", "--strict", *map(str, sorted((ROOT / "scenarios").glob("*.toml")))]) == 0


def test_angle_and_rate_fields_take_units_converted_once_at_load(tmp_path: Path) -> None:
    import math

    from trirotor.spec.scenario import load_scenario

    sc = load_scenario(_plausible(tmp_path, phi='"45 deg"', rate='"30 deg/s"'))
    assert sc.initial.phi == math.radians(45) and sc.initial.phi_dot == math.radians(30)
    assert load_scenario(_plausible(tmp_path, phi='"0.5 rad"')).initial.phi == 0.5
    dumped = sc.model_dump(mode="json")
    assert dumped["initial"]["phi"] == math.radians(45)  # stored in rad, once


@pytest.mark.parametrize("value", ['"45 degs"', '"deg"', '"45 deg/s"', '"1e999 deg"', '"45"'])
def test_a_bad_unit_string_is_bad_input_naming_the_field(tmp_path: Path, capsys, value: str) -> None:
    assert main(["check", str(_plausible(tmp_path, phi=value))]) == 2
    err = capsys.readouterr().err
    assert "initial.phi:" in err and ("is not an angle" in err or "not a finite" in err), err


# -- engines ------------------------------------------------------------------------------------------

def test_engine_auto_without_a_compiler_falls_back_with_a_note_and_the_same_results(tmp_path: Path, capsys,
                                                                                     monkeypatch) -> None:
    import numpy as np

    from trirotor.analysis import evaluate as ev
    from trirotor_control.cbuild import CBuildError

    def no_compiler(plant):
        raise CBuildError("cannot run the C compiler 'cc': No such file or directory")

    auto = scenario(tmp_path, "auto")
    auto.write_text(auto.read_text() + "[solver]\nengine = \"auto\"\n")
    native = scenario(tmp_path, "native")
    native.write_text(native.read_text() + "[solver]\nengine = \"native\"\n")
    python = scenario(tmp_path, "python")
    assert run(python, "-o", tmp_path / "out") == 0
    assert run(native, "-o", tmp_path / "out") == 0
    old_native = (tmp_path / "out" / "native" / "metrics.json").read_bytes()
    monkeypatch.setattr(ev, "NativeEngine", no_compiler)
    monkeypatch.setattr(ev, "_ENGINES", type(ev._ENGINES)())
    monkeypatch.setattr(ev, "_NOTED", set())
    assert run(auto, "-o", tmp_path / "out") == 0
    assert "the native engine could not be built" in capsys.readouterr().err
    a = np.genfromtxt(tmp_path / "out" / "auto" / "timeseries.csv", delimiter=",", skip_header=1)
    p = np.genfromtxt(tmp_path / "out" / "python" / "timeseries.csv", delimiter=",", skip_header=1)
    assert np.array_equal(a, p, equal_nan=True)
    assert run(native, "-o", tmp_path / "out") == 3
    assert "could not build the native engine" in capsys.readouterr().err
    assert (tmp_path / "out" / "native" / "metrics.json").read_bytes() == old_native  # not moved


def test_a_worker_killed_while_the_cluster_starts_does_not_end_the_sweep(tmp_path: Path, capsys,
                                                                         monkeypatch) -> None:
    import distributed

    real, calls = distributed.LocalCluster, []

    def killed_once(*args, **kwargs):
        calls.append(1)
        if len(calls) == 1:
            raise RuntimeError("Cluster failed to start: Nanny failed to start.")
        return real(*args, **kwargs)

    monkeypatch.setattr(distributed, "LocalCluster", killed_once)
    scenario(tmp_path, "s")
    (tmp_path / "sw.toml").write_text(SWEEP)
    assert main(["sweep", str(tmp_path / "sw.toml"), "-o", str(tmp_path / "out"), "--workers", "1",
                 "--no-figures"]) == 0
    assert "starting it again" in capsys.readouterr().err and len(calls) == 2
    assert (tmp_path / "out" / "sw" / "summary.json").is_file()


# -- undefined metrics said out loud; the same law, the same verdict -----------------------------------

UNDEFINED = """\
kind = "trirotor.scenario"
name = "u"
duration = 0.3
Ts = 0.003
[initial]
phi = 0.1
[controller]
type = "python"
class = "trirotor_control.baselines:CascadedPid"
[[criteria]]
metric = "reaching_margin"
axis = "phi"
min = 0.0
{extra}
[[criteria]]
metric = "peak_torque"
axis = "phi"
max = 100.0
"""


def test_an_undefined_metric_shows_its_reason_in_every_table(tmp_path: Path, capsys) -> None:
    p = tmp_path / "u.toml"
    p.write_text(UNDEFINED.format(extra=""))
    assert run(p, "-o", tmp_path / "out") == 1
    out = capsys.readouterr().out
    assert "FAIL  (undefined: the controller states no sliding-mode law" in out, out
    summary = json.loads((tmp_path / "out" / "u" / "metrics.json").read_text())
    crit = summary["criteria"][0]
    assert crit["value"] is None and crit["reason"].startswith("the controller states no sliding-mode law")
    assert summary["undefined"]["phi"]["reaching_margin"] == crit["reason"]
    report = (tmp_path / "out" / "u" / "report.md").read_text()
    assert "undefined: the controller states no sliding-mode law" in report


def test_the_junit_properties_show_the_reason(pytester: pytest.Pytester) -> None:
    pytester.makefile(".toml", u=UNDEFINED.format(extra=""))
    result = pytester.runpytest("-p", "trirotor", "--junitxml=report.xml")
    result.assert_outcomes(failed=1)
    xml = (pytester.path / "report.xml").read_text()
    assert 'value="undefined: the controller states no sliding-mode law' in xml
    result.stdout.fnmatch_lines(["*undefined: the controller states no sliding-mode law*"])


def test_a_criterion_may_skip_an_undefined_metric_and_says_so(tmp_path: Path, capsys) -> None:
    p = tmp_path / "u.toml"
    p.write_text(UNDEFINED.format(extra='undefined = "skip"'))
    assert run(p, "-o", tmp_path / "out") == 0
    out = capsys.readouterr().out
    assert "skipped  (undefined: the controller states no sliding-mode law" in out, out
    summary = json.loads((tmp_path / "out" / "u" / "metrics.json").read_text())
    assert summary["passed"] is True and summary["criteria"][0]["skipped"] is True
    assert "1 of 1 criteria met, 1 skipped" in summary["summary"]


def test_a_run_whose_criteria_were_all_skipped_judged_nothing_and_fails(tmp_path: Path, capsys) -> None:
    """undefined = "skip" on every criterion, all undefined: nothing was evaluated, so no PASS."""
    only_skipped = UNDEFINED.format(extra='undefined = "skip"').split("[[criteria]]\nmetric = \"peak_torque\"")[0]
    p = tmp_path / "u.toml"
    p.write_text(only_skipped)
    assert run(p, "-o", tmp_path / "out") == 1
    summary = json.loads((tmp_path / "out" / "u" / "metrics.json").read_text())
    assert summary["passed"] is False and [c["skipped"] for c in summary["criteria"]] == [True]


def test_check_warns_when_a_scenario_judges_nothing(tmp_path: Path, capsys) -> None:
    """No criterion and no requirement (and not a negative control): a warning, an error with --strict."""
    p = tmp_path / "n.toml"
    p.write_text('kind = "trirotor.scenario"\nname = "n"\nduration = 0.3\nTs = 0.003\n'
                 '[initial]\npsi = 0.3\n[controller]\ntype = "none"\n')
    assert main(["check", str(p)]) == 0
    assert "nothing is judged" in capsys.readouterr().err
    assert main(["check", "--strict", str(p)]) == 2


def test_skip_never_passes_a_run_that_ended_early(tmp_path: Path) -> None:
    p = tmp_path / "u.toml"
    p.write_text(UNDEFINED.format(extra='undefined = "skip"') + "[bounds]\nmax_abs_angle = 0.05\n")
    assert run(p, "-o", tmp_path / "out") == 1
    summary = json.loads((tmp_path / "out" / "u" / "metrics.json").read_text())
    assert summary["status"] == "diverged" and summary["passed"] is False
    assert all(c["skipped"] is False for c in summary["criteria"])


def test_undefined_is_fail_or_skip_only(tmp_path: Path, capsys) -> None:
    p = tmp_path / "u.toml"
    p.write_text(UNDEFINED.format(extra='undefined = "pass"'))
    assert main(["check", str(p)]) == 2
    assert "criteria[0].undefined" in capsys.readouterr().err


def _short_tracking(tmp_path: Path) -> Path:
    text = (ROOT / "scenarios" / "paper_tracking.toml").read_text()
    p = tmp_path / "paper_tracking.toml"
    p.write_text(text)
    return p


def test_compare_gives_the_smc_tde_contender_the_scenarios_verdict(tmp_path: Path, capsys) -> None:
    p = _short_tracking(tmp_path)
    assert main(["compare", str(p), "--controller", "smc_tde", "-o", str(tmp_path / "out"), "--no-figures"]) == 0
    out = capsys.readouterr().out
    lines = [x for x in out.splitlines() if x.startswith(("scenario ", "smc_tde "))]
    assert len(lines) == 2 and all("PASS" in x and "15/15" in x and "undefined" not in x for x in lines), out
    cmp = tmp_path / "out" / "paper_tracking" / "compare"
    a = json.loads((cmp / "scenario" / "metrics.json").read_text())
    b = json.loads((cmp / "smc_tde" / "metrics.json").read_text())
    assert a["metrics"]["phi"]["reaching_margin"] == b["metrics"]["phi"]["reaching_margin"] is not None


def test_the_controller_fmu_gets_the_same_verdict_on_the_same_columns(tmp_path: Path) -> None:
    from trirotor.analysis.evaluate import evaluate
    from trirotor.sim.master import Simulator
    from trirotor.spec.scenario import parse_scenario, read_toml

    p = _short_tracking(tmp_path)
    data = read_toml(p)
    with Simulator() as sim:
        own = evaluate(sim, parse_scenario(data, p))
        for version in ("2.0", "3.0"):
            fmu = dict(data, controller={"type": "fmu", "fmi_version": version})
            via_fmu = evaluate(sim, parse_scenario(fmu, p))
            assert own.passed and via_fmu.passed, version
            assert [(v.metric, v.axis, v.value, v.passed) for v in own.verdicts] == \
                [(v.metric, v.axis, v.value, v.passed) for v in via_fmu.verdicts], version


def test_a_plugin_declaring_its_sliding_law_gets_bound_17(tmp_path: Path) -> None:
    from trirotor.analysis.evaluate import evaluate
    from trirotor.sim.master import Simulator
    from trirotor.spec.scenario import parse_scenario, read_toml

    (tmp_path / "law.py").write_text(textwrap.dedent('''
        from trirotor_control.baselines import SmcTde

        class Declared(SmcTde):
            pass

        class Silent(SmcTde):
            sliding_law = None
    '''))
    p = _short_tracking(tmp_path)
    data = read_toml(p)
    with Simulator() as sim:
        results = {cls: evaluate(sim, parse_scenario(dict(data, controller={"type": "python", "class": f"law:{cls}",
                                                                            "params": {"K": 2.0, "lam": 10.0}}), p))
                   for cls in ("Declared", "Silent")}
    assert results["Declared"].passed
    silent = [v for v in results["Silent"].verdicts if v.metric == "reaching_margin"]
    assert silent and all(not v.passed and "states no sliding-mode law" in v.reason for v in silent)


@pytest.mark.parametrize("second", ["S", "s.partial", "s.previous", "s.lock"])
def test_run_refuses_names_whose_folders_collide(tmp_path: Path, capsys, second: str) -> None:
    a = scenario(tmp_path, "s")
    b = tmp_path / "b.toml"
    b.write_text(BASE.format(name=second, duration=0.03, controller=SMC))
    assert run(a, b, "-o", tmp_path / "out") == 2
    assert "distinct 'name'" in capsys.readouterr().err
    assert not (tmp_path / "out" / "s").exists()


def test_check_warns_on_a_sweep_dimension_in_degrees(tmp_path: Path, capsys) -> None:
    scenario(tmp_path, "s")
    (tmp_path / "sw.toml").write_text(SWEEP.replace("values = [0.1, 0.2]", "values = [0.1, 45]"))
    assert main(["check", str(tmp_path / "sw.toml")]) == 0
    assert "dimension[0] (initial.phi) = 45: beyond 2 pi rad" in capsys.readouterr().err
    assert main(["check", "--strict", str(tmp_path / "sw.toml")]) == 2


def test_reference_angles_and_rates_take_units_too(tmp_path: Path, capsys) -> None:
    import math

    from trirotor.spec.scenario import load_scenario

    p = _plausible(tmp_path, ref='"10 deg"')
    assert load_scenario(p).reference["theta"].final == math.radians(10)
    assert main(["check", "--strict", str(p)]) == 0
    p.write_text(p.read_text().replace('final = "10 deg"', 'final = "10 degs"'))
    assert main(["check", str(p)]) == 2
    assert "reference.theta.final" in capsys.readouterr().err


@pytest.mark.parametrize("mode", ["exit", "init_exit", "none"])
def test_a_sweep_run_of_a_plugin_that_exits_is_a_controller_error_row(tmp_path: Path, mode: str) -> None:
    from fmpy.util import sha256_checksum

    from trirotor.app.sweep_run import run_task
    from trirotor.fmi.plant import resolve_fmu
    from trirotor.spec.scenario import read_toml

    p = plugin_scenario(tmp_path, "p", params=f'{{mode = "{mode}"}}')
    fmu = resolve_fmu(None)
    row = run_task(str(fmu), sha256_checksum(str(fmu)), read_toml(p), str(p), 0)  # as a worker runs it
    assert row["status"] == "controller-error" and row["passed"] is False, row


def test_the_pytest_plugin_reports_a_results_folder_inside_another(pytester: pytest.Pytester) -> None:
    (pytester.path / "a").mkdir()
    (pytester.path / "a" / "x.toml").write_text(BASE.format(name="x", duration=0.03, controller=SMC))
    pytester.makefile(".toml", top=BASE.format(name="a", duration=0.03, controller=SMC))
    result = pytester.runpytest("-p", "trirotor", "--trirotor-results", "out")
    result.assert_outcomes(failed=2)
    result.stdout.fnmatch_lines(["*a folder inside that of*"])
    result.stdout.fnmatch_lines(["*a folder that holds those of*"])


def test_a_rerun_keeps_the_scenarios_comparison(tmp_path: Path) -> None:
    sc, out = scenario(tmp_path, "s"), tmp_path / "out"
    assert main(["compare", str(sc), "-o", str(out), "--no-figures"]) == 0
    table = (out / "s" / "compare" / "comparison.md").read_text()
    assert run(sc, "-o", out) == 0
    assert (out / "s" / "metrics.json").is_file()
    assert (out / "s" / "compare" / "comparison.md").read_text() == table
    assert sorted(p.name for p in out.iterdir()) == ["s"]


def test_a_run_and_a_sweep_of_one_name_never_replace_each_other(tmp_path: Path, capsys) -> None:
    scenario(tmp_path, "s")
    (tmp_path / "sw.toml").write_text(SWEEP.replace('name = "sw"', 'name = "s"'))
    out = tmp_path / "out"
    assert run(tmp_path / "s.toml", "-o", out) == 0
    assert main(["sweep", str(tmp_path / "sw.toml"), "-o", str(out), "--workers", "1"]) == 4
    assert "holds the results of a run" in capsys.readouterr().err
    other = tmp_path / "out2"
    assert main(["sweep", str(tmp_path / "sw.toml"), "-o", str(other), "--workers", "1", "--no-figures"]) == 0
    before = sorted(p.name for p in (other / "s").iterdir())
    assert run(tmp_path / "s.toml", "-o", other) == 4
    assert "holds the results of a sweep" in capsys.readouterr().err
    assert sorted(p.name for p in (other / "s").iterdir()) == before
