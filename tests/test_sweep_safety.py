"""Sweeps keep what they have (issue 9): every check that can fail before the first run happens
before the results folder changes; a fresh rerun moves the old results aside; bad scheduler
addresses and non-Dask servers are exit 2 within a bounded time; --resume drops a cut last line,
refuses a malformed sweep.json and a changed table or plugin file; plans stream (per-run seeds)."""

from __future__ import annotations

import http.server
import json
import socket
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from fmpy.util import sha256_checksum

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_sweep import TINY_BASE, comparable, write_sweep  # noqa: E402

from trirotor.app import sweep_run  # noqa: E402
from trirotor.app.cli import main  # noqa: E402
from trirotor.outputs.sweep_report import RunsWriter, read_runs, run_row, scan_runs  # noqa: E402
from trirotor.app.sweep_run import Progress, _start_outdir, run_sweep  # noqa: E402
from trirotor.spec.sweep_spec import (  # noqa: E402
    PLAN_AT_LOAD, iter_runs, load_sweep, plan_runs, planned_run, validate_runs,
)

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def fmu() -> Path:
    from trirotor.fmi.fmu_build import ensure_fmu

    return ensure_fmu()


@pytest.fixture(scope="module")
def client2():
    from distributed import Client

    cluster = sweep_run._local_cluster(2)
    client = Client(cluster)
    yield client
    client.close()
    cluster.close()


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def finished(tmp_path_factory, fmu, client2):
    """A finished tiny sweep: (sweep file, results root, results folder)."""
    root = tmp_path_factory.mktemp("finished")
    path = write_sweep(root)
    run_sweep(load_sweep(path), root / "res" / "tiny_sweep", fmu, client=client2, progress=False)
    return path, root / "res", root / "res" / "tiny_sweep"


def fake_result(plan, ok: bool = True) -> dict:
    return {"status": "ok" if ok else "diverged", "passed": ok, "failed": [] if ok else ["max_error.phi"],
            "message": "", "wall_time": 0.01, "t_end": 0.3,
            "metrics": {a: {"max_error": 0.01 * (plan.run_id + 1)} for a in ("phi", "theta", "psi")}}


# --------------------------------------------------------------------------------------------
# Nothing moves before every early check passed
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("address", ["http://127.0.0.1:8786", "garbage", "tcp://[::1", "tcp://host",
                                     "tcp://127.0.0.1:0", "inproc://x"])
def test_malformed_scheduler_address_is_exit_2_and_touches_nothing(finished, capsys, address):
    path, res, out = finished
    before = snapshot(out)
    rc = main(["sweep", str(path), "-o", str(res), "--scheduler", address])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert f"--scheduler {address!r}" in err
    assert snapshot(out) == before


def _free_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


@pytest.fixture
def http_server():
    srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.BaseHTTPRequestHandler)
    srv.daemon_threads = True
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    yield f"tcp://127.0.0.1:{srv.server_address[1]}"
    srv.shutdown()
    srv.server_close()


def test_a_server_that_never_speaks_dask_times_out_with_exit_2(finished, fmu, capsys, http_server, monkeypatch):
    monkeypatch.setattr(sweep_run, "SCHEDULER_TIMEOUT_S", 3.0)
    path, res, out = finished
    before = snapshot(out)
    t0 = time.monotonic()
    rc = main(["sweep", str(path), "-o", str(res), "--scheduler", http_server, "--fmu", str(fmu)])
    elapsed = time.monotonic() - t0
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "no Dask answer within 3 s" in err
    assert elapsed < 15
    assert snapshot(out) == before


@pytest.mark.slow
def test_the_default_scheduler_timeout_is_under_30_s(finished, fmu, capsys, http_server):
    path, res, out = finished
    t0 = time.monotonic()
    rc = main(["sweep", str(path), "-o", str(res), "--scheduler", http_server, "--fmu", str(fmu)])
    assert rc == 2 and time.monotonic() - t0 < 30
    assert "cannot reach the Dask scheduler" in capsys.readouterr().err


def test_nothing_listening_is_exit_2(finished, fmu, capsys, monkeypatch):
    monkeypatch.setattr(sweep_run, "SCHEDULER_TIMEOUT_S", 3.0)
    path, res, out = finished
    before = snapshot(out)
    rc = main(["sweep", str(path), "-o", str(res), "--scheduler", f"tcp://127.0.0.1:{_free_port()}",
               "--fmu", str(fmu)])
    assert rc == 2
    assert "cannot reach the Dask scheduler" in capsys.readouterr().err
    assert snapshot(out) == before


def test_a_bad_fmu_is_exit_3_before_the_folder_changes(finished, tmp_path, capsys):
    path, res, out = finished
    before = snapshot(out)
    bad = tmp_path / "broken.fmu"
    bad.write_bytes(b"PK\x03\x04 not really a zip")
    rc = main(["sweep", str(path), "-o", str(res), "--fmu", str(bad)])
    assert rc == 3, capsys.readouterr().err
    assert snapshot(out) == before


def test_workers_that_cannot_load_the_fmu_leave_the_folder_alone(finished, tmp_path, client2):
    path, res, out = finished
    before = snapshot(out)
    bad = tmp_path / "other.fmu"
    bad.write_bytes(b"not an fmu")
    with pytest.raises(RuntimeError, match="workers cannot run the FMU"):
        run_sweep(load_sweep(path), out, bad, client=client2, progress=False)
    assert snapshot(out) == before


def test_a_bad_draw_found_when_planning_leaves_the_folder_alone(finished, fmu, client2, monkeypatch):
    path, res, out = finished
    before = snapshot(out)
    sweep = load_sweep(path)
    sweep._validated = False
    monkeypatch.setattr("trirotor.spec.sweep_spec._check_run", lambda s, rid, checked=None: "run 4 (x = 1): bad" if rid == 4 else None)
    from trirotor.spec.scenario import ScenarioError

    with pytest.raises(ScenarioError, match="run 4"):
        run_sweep(sweep, out, fmu, client=client2, progress=False)
    assert snapshot(out) == before


# --------------------------------------------------------------------------------------------
# A fresh rerun never sits next to the old summary
# --------------------------------------------------------------------------------------------

def test_a_fresh_start_moves_the_finished_sweep_into_previous(finished, tmp_path, fmu):
    import shutil

    path, _, out = finished
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    before = snapshot(copy)
    assert {"summary.json", "report.html", "runs.csv"} <= set(before)
    _start_outdir(load_sweep(path), copy, resume=False, fmu_sha=sha256_checksum(fmu))
    left = {p.name for p in copy.iterdir()}
    assert left == {"previous", "sweep.json"}  # no summary, figure or report of the old sweep
    assert snapshot(copy / "previous") == before  # moved whole, byte for byte


def test_a_resume_removes_the_old_summary_before_new_rows(finished, tmp_path, fmu):
    import shutil

    path, _, out = finished
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    _start_outdir(load_sweep(path), copy, resume=True, fmu_sha=sha256_checksum(fmu))
    left = {p.name for p in copy.iterdir()}
    assert "summary.json" not in left and "report.md" not in left and "report.html" not in left
    assert not any(n.endswith(".png") for n in left) and "runs.csv" in left


@pytest.mark.slow
def test_a_complete_fresh_rerun_keeps_the_previous_one(tmp_path, fmu, client2, capsys):
    path = write_sweep(tmp_path)
    out = tmp_path / "res"
    first = run_sweep(load_sweep(path), out, fmu, client=client2, figures=False, progress=False)
    old = snapshot(out)
    second = run_sweep(load_sweep(path), out, fmu, client=client2, figures=False, progress=False)
    assert snapshot(out / "previous") == old
    assert "moved to" in capsys.readouterr().err
    assert comparable(second.rows) == comparable(first.rows)


# --------------------------------------------------------------------------------------------
# --resume
# --------------------------------------------------------------------------------------------

def _csv_with_rows(tmp_path: Path, n_ok: int) -> tuple[Path, object]:
    path = write_sweep(tmp_path)
    sweep = load_sweep(path)
    csv_path = tmp_path / "runs.csv"
    w = RunsWriter(csv_path, sweep.columns)
    for plan in list(iter_runs(sweep))[:n_ok]:
        w.write(run_row(plan, fake_result(plan)))
    w.close()
    return csv_path, sweep


def test_a_last_line_without_its_newline_is_cut(tmp_path):
    csv_path, sweep = _csv_with_rows(tmp_path, 4)
    text = csv_path.read_text()
    assert text.endswith("\n")
    csv_path.write_text(text[:-1].rstrip("\r"))  # complete-looking, but its newline never came
    assert len(read_runs(csv_path, sweep.columns)) == 3
    assert list(scan_runs(csv_path, sweep.columns, sweep.n_runs)) == [1, 1, 1, 0, 0, 0]


def _manifest_case(tmp_path: Path, fmu: Path, content: str, capsys) -> tuple[int, str]:
    path = write_sweep(tmp_path)
    out = tmp_path / "res" / "tiny_sweep"
    out.mkdir(parents=True)
    (out / "runs.csv").write_text(",".join(load_sweep(path).columns) + "\n")
    (out / "sweep.json").write_text(content)
    before = snapshot(out)
    rc = main(["sweep", str(path), "-o", str(tmp_path / "res"), "--resume", "--fmu", str(fmu)])
    assert snapshot(out) == before
    return rc, capsys.readouterr().err


@pytest.mark.parametrize("content,expected", [
    ("[1, 2]", "a JSON list, not an object"),
    ('{"hash": "abc"}', "missing or wrong sweep, runs"),
    ('{"sweep": "x", "hash": 3, "runs": 6}', "missing or wrong hash"),
    ("{not json", "unreadable"),
])
def test_resume_refuses_a_malformed_manifest(tmp_path, fmu, capsys, content, expected):
    rc, err = _manifest_case(tmp_path, fmu, content, capsys)
    assert rc == 2, err
    assert "cannot resume" in err and expected in err, err


TABLE_BASE = TINY_BASE.replace('''[disturbance.h_phi]
type = "sine"
amplitude = 1.0
frequency = 1.0''', '''[disturbance.h_phi]
type = "table"
file = "gust.csv"''')


def _table_sweep(tmp_path: Path) -> Path:
    path = write_sweep(tmp_path)
    (tmp_path / "base.toml").write_text(TABLE_BASE)
    (tmp_path / "gust.csv").write_text("time,value\n0,0\n0.1,1\n0.3,0\n")
    text = path.read_text().replace("disturbance.h_phi.amplitude", "disturbance.h_theta.std")
    path.write_text(text.replace("mean = 1.0, std = 0.5, low = 0.0, high = 2.0",
                                 "mean = 0.5, std = 0.1, low = 0.0, high = 1.0"))
    return path


def test_the_hash_covers_table_files_and_a_resume_refuses_an_edited_table(tmp_path, fmu, capsys):
    path = _table_sweep(tmp_path)
    sweep = load_sweep(path)
    assert set(sweep.files_read()) == {"gust.csv"}
    out = tmp_path / "res" / "tiny_sweep"
    out.mkdir(parents=True)
    (out / "runs.csv").write_text(",".join(sweep.columns) + "\n")
    (out / "sweep.json").write_text(json.dumps({"sweep": sweep.name, "hash": sweep.definition_hash(),
                                                "runs": sweep.n_runs}))
    h = sweep.definition_hash()
    (tmp_path / "gust.csv").write_text("time,value\n0,0\n0.1,1.5\n0.3,0\n")  # same size class, other data
    assert load_sweep(path).definition_hash() != h
    rc = main(["sweep", str(path), "-o", str(tmp_path / "res"), "--resume", "--fmu", str(fmu)])
    err = capsys.readouterr().err
    assert rc == 2 and "a file they read changed" in err, err


def test_the_hash_covers_a_plugin_module_in_the_scenario_folder(tmp_path):
    path = write_sweep(tmp_path)
    (tmp_path / "my_ctrl.py").write_text(
        "class Zero:\n    def __init__(self, *, Ts):\n        pass\n"
        "    def step(self, t, x1, x2, x1d, x2d, x2d_dot):\n        return (0.0, 0.0, 0.0)\n"
        "    def report_applied(self, tau):\n        pass\n    def reset(self):\n        pass\n")
    base = TINY_BASE.replace('type = "smc_tde"\nlam = 10.0\nK = 2.0', 'type = "python"\nclass = "my_ctrl:Zero"')
    (tmp_path / "base.toml").write_text(base)
    sweep = load_sweep(path)
    assert set(sweep.files_read()) == {"my_ctrl.py"}
    h = sweep.definition_hash()
    (tmp_path / "my_ctrl.py").write_text((tmp_path / "my_ctrl.py").read_text() + "# edited\n")
    assert load_sweep(path).definition_hash() != h


# --------------------------------------------------------------------------------------------
# Plans stream
# --------------------------------------------------------------------------------------------

def test_per_run_seeds_give_the_draws_of_spawn_on_the_shipped_sweep():
    sweep = load_sweep(ROOT / "scenarios" / "sweep_inertia_mismatch.toml")
    children = np.random.SeedSequence(sweep.seed).spawn(sweep.n_runs)  # how plans were drawn before
    random = [d for d in sweep.dimension if not d.is_grid]
    for plan in plan_runs(sweep):
        rng = np.random.default_rng(children[plan.run_id])
        assert [plan.drawn[d.column] for d in random] == [d.draw(rng) for d in random]
    # Pinned: the draws of the shipped sweep as they were before plans streamed.
    assert planned_run(sweep, 0).drawn["plant.Ix"] == 0.8057518190238996
    assert planned_run(sweep, 199).drawn["disturbance.h_psi.amplitude"] == 1.2913211680350032
    assert planned_run(sweep, 57).applied["plant.Iz:value"] == 0.3158307857929321


def test_a_plan_of_a_million_runs_streams(tmp_path):
    path = write_sweep(tmp_path, TINY_SWEEP_1E6)
    t0 = time.perf_counter()
    sweep = load_sweep(path)  # over PLAN_AT_LOAD: the draws are not all validated at load
    assert sweep.n_runs == 1_000_000 > PLAN_AT_LOAD and not sweep._validated
    assert time.perf_counter() - t0 < 10
    last = planned_run(sweep, 999_999)  # derived alone, without making 10^6 seed children
    # the 999,999th child of SeedSequence(3).spawn(10^6), made directly (spawning 10^6 children takes ~10 s)
    rng = np.random.default_rng(np.random.SeedSequence(3, spawn_key=(999_999,)))
    assert last.drawn["plant.Ix"] == sweep.dimension[0].draw(rng)
    assert last.data["name"] == "big-999999"
    it = iter_runs(sweep)
    assert [next(it).run_id for _ in range(3)] == [0, 1, 2]


TINY_SWEEP_1E6 = """\
kind = "trirotor.sweep"
name = "big"
base = "base.toml"
runs = 1000000
seed = 3

[[dimension]]
path = "plant.Ix"
uniform = { low = 0.7, high = 1.3 }
relative = true
"""


def test_planning_reports_progress_while_it_validates(tmp_path):
    path = write_sweep(tmp_path, TINY_SWEEP_1E6.replace("1000000", "3000"))
    sweep = load_sweep(path)
    seen = []
    sweep._validated = False
    validate_runs(sweep, lambda done, total: seen.append((done, total)))
    assert seen[-1] == (3000, 3000) and len(seen) == 3000


def test_validation_goes_on_from_the_runs_checked_before(tmp_path, monkeypatch):
    """validate_runs(start, found): runs below start are not checked again, their problems come
    first, in run order with the others, elsewhere (map_chunks) as here."""
    from trirotor.spec.scenario import ScenarioError
    from trirotor.spec.sweep_spec import check_runs

    sweep = load_sweep(write_sweep(tmp_path, TINY_SWEEP_1E6.replace("1000000", "40")))
    seen = []

    def check(s, rid, checked=None):
        seen.append(rid)
        return f"run {rid}: bad" if rid == 30 else None

    monkeypatch.setattr("trirotor.spec.sweep_spec._check_run", check)
    elsewhere = lambda chunks: [(c, check_runs(sweep, *c)) for c in reversed(chunks)]  # noqa: E731
    for map_chunks in (None, elsewhere):
        seen.clear()
        sweep._validated = False
        with pytest.raises(ScenarioError) as err:
            validate_runs(sweep, map_chunks=map_chunks, chunk=7, start=20, found=["run 3: bad"])
        assert err.value.problems == ["run 3: bad", "run 30: bad"]
        assert sorted(seen) == list(range(20, 40))
    sweep._validated = False
    validate_runs(sweep, start=40, found=[])  # all checked before, none bad
    assert sweep.validated


class _Starting:
    """A _Connection whose local cluster is starting for the first ``n`` looks."""

    def __init__(self, n: int):
        self.n = n

    def starting(self) -> bool:
        self.n -= 1
        return self.n >= 0


def test_the_client_checks_draws_while_the_cluster_starts(tmp_path, monkeypatch):
    sweep = load_sweep(write_sweep(tmp_path, TINY_SWEEP_1E6.replace("1000000", "3000")))
    assert sweep_run._check_while_starting(sweep, _Starting(3), lambda d, n: None) == (0, [])  # validated at load
    sweep._validated = False
    monkeypatch.setattr(sweep_run, "PLAN_LOCAL_CHUNK", 100)
    switches = []

    def check(s, rid, checked=None):
        switches.append(sys.getswitchinterval())
        return f"run {rid}: bad" if rid in (5, 250) else None

    monkeypatch.setattr("trirotor.spec.sweep_spec._check_run", check)
    switch = sys.getswitchinterval()
    progress = []
    checked, found = sweep_run._check_while_starting(sweep, _Starting(3), lambda d, n: progress.append(d))
    assert (checked, found) == (300, ["run 5: bad", "run 250: bad"]) and progress == [100, 200, 300]
    assert switches and all(abs(v - 1e-4) < 1e-9 for v in switches)  # lowered meanwhile (stored in us)
    assert sys.getswitchinterval() == switch  # and restored

    def fail(s, rid, checked=None):
        raise RuntimeError("boom")

    monkeypatch.setattr("trirotor.spec.sweep_spec._check_run", fail)
    with pytest.raises(RuntimeError):
        sweep_run._check_while_starting(sweep, _Starting(3), lambda d, n: None)
    assert sys.getswitchinterval() == switch
    monkeypatch.setattr("trirotor.spec.sweep_spec._check_run", check)
    assert sweep_run._check_while_starting(sweep, _Starting(0), lambda d, n: None) == (0, [])
    # five problems are enough: no more draws are checked
    monkeypatch.setattr("trirotor.spec.sweep_spec._check_run", lambda s, rid, checked=None: f"run {rid}: bad")
    checked, found = sweep_run._check_while_starting(sweep, _Starting(10), lambda d, n: None)
    assert checked == 100 and len(found) == 5


def test_sweeps_in_two_threads_share_the_lowered_switch_interval():
    """The last of two overlapping holders restores the interval the first found."""
    switch = sys.getswitchinterval()
    a, b = sweep_run._fast_thread_switch(), sweep_run._fast_thread_switch()
    a.__enter__()
    b.__enter__()
    a.__exit__(None, None, None)  # A finishes first: B still wants it low
    assert abs(sys.getswitchinterval() - 1e-4) < 1e-9
    b.__exit__(None, None, None)
    assert sys.getswitchinterval() == switch


def test_progress_lines_every_few_seconds_without_a_terminal():
    import io

    now = [0.0]
    stream = io.StringIO()
    p = Progress(100, stream=stream, interval=5.0, clock=lambda: now[0])
    for i in range(100):
        now[0] = 0.2 * (i + 1)  # 20 s in all: a line at 5, 10, 15 s and the last one
        p.update(ok=i % 10 != 0)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 4, lines
    assert lines[0].startswith("runs: 25/100 done, 3 failed, 75 remaining (5.0 s, 5.0 runs/s, ETA 15 s)")
    assert lines[-1].startswith("runs: 100/100 done, 10 failed, 0 remaining (20.0 s, 5.0 runs/s")


CROSSED_LIMITS = """\
kind = "trirotor.sweep"
name = "crossed"
base = "base.toml"
runs = 12
seed = 3

[[dimension]]
path = "actuation.f_min"
uniform = { low = 0.0, high = 4.0 }

[[dimension]]
path = "actuation.f_max"
uniform = { low = 1.0, high = 5.0 }
"""


def test_draws_validated_on_the_workers_report_the_client_s_problems(tmp_path, fmu, client2, monkeypatch):
    # A sweep too large to validate at load has its draws checked on the workers in chunks: the
    # same problems, in run order, as the client finds alone, and the folder untouched.
    monkeypatch.setattr("trirotor.spec.sweep_spec.PLAN_AT_LOAD", 0)  # as for a sweep of 10^5 runs
    path = write_sweep(tmp_path, CROSSED_LIMITS, name="crossed")
    sweep = load_sweep(path)
    with pytest.raises(Exception) as on_client:
        validate_runs(sweep)
    assert "run " in str(on_client.value) and "f_min" in str(on_client.value)
    monkeypatch.setattr(sweep_run, "PLAN_ON_WORKERS_MIN", 1)
    monkeypatch.setattr("trirotor.spec.sweep_spec.PLAN_CHUNK", 5)
    out = tmp_path / "res"
    with pytest.raises(Exception) as on_workers:
        run_sweep(load_sweep(path), out, fmu, client=client2, progress=False)
    assert str(on_workers.value) == str(on_client.value)
    assert not out.exists()


def test_a_sweep_validated_on_the_workers_runs(tmp_path, fmu, client2, monkeypatch):
    monkeypatch.setattr(sweep_run, "PLAN_ON_WORKERS_MIN", 1)
    monkeypatch.setattr("trirotor.spec.sweep_spec.PLAN_CHUNK", 2)
    path = write_sweep(tmp_path)
    sweep = load_sweep(path)
    sweep._validated = False  # as a sweep over PLAN_AT_LOAD runs is after loading
    res = run_sweep(sweep, tmp_path / "res", fmu, client=client2, figures=False, progress=False)
    assert res.summary["runs_recorded"] == sweep.n_runs
