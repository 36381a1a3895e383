"""Sweeps (trirotor.sweep): the file schema and its errors, client-side draws, and sweeps run end to
end on local Dask clusters (streamed results, resume, failing runs, determinism across worker
counts, a killed worker)."""

from __future__ import annotations

import csv
import functools
import json
import os
import signal
import sys
from pathlib import Path

import pytest

from trirotor.app.cli import main
from fmpy.util import sha256_checksum as sha256_of

from trirotor.spec.scenario import ScenarioError
from trirotor.outputs.sweep_report import read_runs
from trirotor.app.sweep_run import run_sweep, run_task, worker_simulator
from trirotor.spec.sweep_spec import LOST, load_any, load_sweep, plan_runs

ROOT = Path(__file__).resolve().parents[1]

TINY_BASE = """\
kind = "trirotor.scenario"
name = "tiny"
duration = 0.3
Ts = 0.003

[initial]
phi = 0.1

[controller]
type = "smc_tde"
lam = 10.0
K = 2.0

[disturbance.h_phi]
type = "sine"
amplitude = 1.0
frequency = 1.0

[disturbance.h_theta]
type = "noise"
std = 0.5
sample_time = 0.03
seed = 1

[[criteria]]
metric = "max_error"
axis = "phi"
max = 0.2
"""

# 2 grid points x 3 random repeats; the grid point max_abs_angle = 1e-3 diverges at t = 0.
TINY_SWEEP = """\
kind = "trirotor.sweep"
name = "{name}"
base = "base.toml"
runs = 3
seed = {seed}

[[dimension]]
path = "bounds.max_abs_angle"
values = [10.0, 0.001]

[[dimension]]
path = "plant.Ix"
uniform = {{ low = 0.7, high = 1.3 }}
relative = true

[[dimension]]
path = "disturbance.h_phi.amplitude"
normal = {{ mean = 1.0, std = 0.5, low = 0.0, high = 2.0 }}

[[dimension]]
path = "disturbance.h_theta.seed"
seeds = true
"""


def write_sweep(folder: Path, text: str | None = None, name: str = "tiny_sweep", seed: int = 7) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "base.toml").write_text(TINY_BASE)
    path = folder / f"{name}.toml"
    path.write_text(text if text is not None else TINY_SWEEP.format(name=name, seed=seed))
    return path


def comparable(rows: list[dict[str, str]]) -> list[dict[str, str]]:
    """Rows without the wall-clock column, in run order."""
    return [{k: v for k, v in r.items() if k != "wall_time"}
            for r in sorted(rows, key=lambda r: int(r["run_id"]))]


@pytest.fixture(scope="module")
def fmu() -> Path:
    from trirotor.fmi.fmu_build import ensure_fmu

    return ensure_fmu()


def _client(n: int):
    from trirotor.app.sweep_run import _local_cluster

    from distributed import Client

    cluster = _local_cluster(n)
    return cluster, Client(cluster)


@pytest.fixture(scope="module")
def client2():
    cluster, client = _client(2)
    yield client
    client.close()
    cluster.close()


@pytest.fixture(scope="module")
def client1():
    cluster, client = _client(1)
    yield client
    client.close()
    cluster.close()


# --------------------------------------------------------------------------------------------
# Schema and planning (no cluster)
# --------------------------------------------------------------------------------------------

def test_plan_grid_times_runs_relative_and_seeds(tmp_path):
    sweep = load_sweep(write_sweep(tmp_path))
    plans = plan_runs(sweep)
    assert sweep.n_runs == len(plans) == 6
    assert [p.run_id for p in plans] == list(range(6))
    assert [p.drawn["bounds.max_abs_angle"] for p in plans] == [10.0] * 3 + [0.001] * 3
    for p in plans:
        f = p.drawn["plant.Ix"]
        assert 0.7 <= f < 1.3
        assert p.applied["plant.Ix:value"] == pytest.approx(0.111132 * f)  # Table I default
        assert p.data["plant"]["Ix"] == p.applied["plant.Ix:value"]
        assert 0.0 <= p.drawn["disturbance.h_phi.amplitude"] <= 2.0
        assert isinstance(p.data["disturbance"]["h_theta"]["seed"], int)
    # The same file gives the same draws; another seed other draws.
    assert [p.data for p in plan_runs(load_sweep(write_sweep(tmp_path)))] == [p.data for p in plans]
    other = plan_runs(load_sweep(write_sweep(tmp_path / "b", seed=8)))
    assert [p.drawn for p in other] != [p.drawn for p in plans]


def test_check_command_accepts_shipped_sweeps(capsys):
    files = sorted((ROOT / "scenarios").glob("sweep_*.toml"))
    assert len(files) >= 2
    assert main(["check", *map(str, files)]) == 0
    out = capsys.readouterr().out
    for f in files:
        kind, sweep = load_any(f)
        assert kind == "sweep" and sweep.name in out
        assert 1 <= len(plan_runs(sweep)) <= 300  # modest: a minute or two on 2 cores


BAD = {
    "unknown field": (
        'kind = "trirotor.sweep"\nbase = "base.toml"\nseed = 1\n[[dimension]]\npath = "plant.Ix"\n'
        'valeus = [1.0]\n',
        ["dimension[0].valeus: unknown field 'valeus' (did you mean 'values'?)"]),
    "unknown top-level field": (
        'kind = "trirotor.sweep"\nbase = "base.toml"\nseeed = 1\n[[dimension]]\npath = "plant.Ix"\n'
        'values = [0.1]\n',
        ["seeed: unknown field 'seeed' (did you mean 'seed'?)"]),
    "bad path: unknown scenario field": (
        'kind = "trirotor.sweep"\nbase = "base.toml"\n[[dimension]]\npath = "plant.Ixx"\n'
        'values = [0.1]\n',
        ["dimension[0] (plant.Ixx = 0.1): plant.Ixx: unknown field 'Ixx' (did you mean 'Ix'?)"]),
    "bad path: not in the base": (
        'kind = "trirotor.sweep"\nbase = "base.toml"\n[[dimension]]\n'
        'path = "disturbance.h_phy.amplitude"\nvalues = [0.1]\n',
        ["dimension[0] (disturbance.h_phy.amplitude = 0.1): disturbance.h_phy is not in the base "
         "scenario (did you mean 'h_phi'?)"]),
    "bad path: index out of range": (
        'kind = "trirotor.sweep"\nbase = "base.toml"\n[[dimension]]\npath = "criteria[4].max"\n'
        'values = [0.1]\n',
        ["criteria has 1 entries in the base scenario; [4] is out of range"]),
    "bad path syntax": (
        'kind = "trirotor.sweep"\nbase = "base.toml"\n[[dimension]]\npath = "plant..Ix"\n'
        'values = [0.1]\n',
        ["dimension[0].path: ", "is not a field path"]),
    "bad grid value": (
        'kind = "trirotor.sweep"\nbase = "base.toml"\n[[dimension]]\npath = "plant.Ix"\n'
        'values = [0.1, -0.1]\n',
        ["dimension[0] (plant.Ix = -0.1): plant.Ix: Input should be greater than 0"]),
    "bad distribution: low >= high": (
        'kind = "trirotor.sweep"\nbase = "base.toml"\nseed = 1\n[[dimension]]\npath = "plant.Ix"\n'
        'uniform = {low = 1.3, high = 0.7}\nrelative = true\n',
        ["dimension[0].uniform: ", "low (1.3) must be < high (0.7)"]),
    "bad distribution: std": (
        'kind = "trirotor.sweep"\nbase = "base.toml"\nseed = 1\n[[dimension]]\npath = "plant.Ix"\n'
        'normal = {mean = 1.0, std = 0.0}\n',
        ["dimension[0].normal.std: Input should be greater than 0"]),
    "bad distribution: two kinds": (
        'kind = "trirotor.sweep"\nbase = "base.toml"\nseed = 1\n[[dimension]]\npath = "plant.Ix"\n'
        'values = [0.1]\nuniform = {low = 0.1, high = 0.2}\n',
        ["dimension[0]: ", "give exactly one of values", "(got values, uniform)"]),
    "bad draw": (
        'kind = "trirotor.sweep"\nbase = "base.toml"\nseed = 1\nruns = 20\n[[dimension]]\n'
        'path = "plant.Ix"\nnormal = {mean = 0.1, std = 0.1}\n',
        ["(plant.Ix = -", "plant.Ix: Input should be greater than 0", "hint: bound a normal draw"]),
    "no seed for random draws": (
        'kind = "trirotor.sweep"\nbase = "base.toml"\n[[dimension]]\npath = "plant.Ix"\n'
        'uniform = {low = 0.1, high = 0.2}\n',
        ["seed is required"]),
    "missing base": (
        'kind = "trirotor.sweep"\nbase = "nope.toml"\n[[dimension]]\npath = "plant.Ix"\n'
        'values = [0.1]\n',
        ["base: scenario file 'nope.toml' not found"]),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_sweep_files_exit_2_with_clear_errors(tmp_path, capsys, case):
    text, expected = BAD[case]
    path = write_sweep(tmp_path, text, name="bad")
    rc = main(["sweep", str(path), "-o", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert err.startswith(f"{path}: "), err
    for part in expected:
        assert part in err, err
    assert not (tmp_path / "out").exists()  # nothing ran
    with pytest.raises(ScenarioError) as exc:  # `trirotor check` sees the same errors
        load_any(path)
    assert str(exc.value) == err.strip()


def test_worker_simulator_is_cached_per_fmu(fmu):

    sha = sha256_of(fmu)
    assert worker_simulator(str(fmu), sha) is worker_simulator(str(fmu), sha)
    with pytest.raises(RuntimeError, match="not the client's"):
        worker_simulator(str(fmu), "0" * 64)


def test_run_task_records_errors_instead_of_raising(fmu):

    res = run_task(str(fmu), sha256_of(fmu), {"kind": "trirotor.scenario"}, "x.toml", 3)
    assert res["run_id"] == 3 and res["status"] == "error" and not res["passed"]
    assert "ScenarioError" in res["message"]


# --------------------------------------------------------------------------------------------
# On clusters
# --------------------------------------------------------------------------------------------

@pytest.mark.slow
def test_sweep_end_to_end_on_two_local_workers(tmp_path, fmu, capsys):
    path = write_sweep(tmp_path)
    out = tmp_path / "results"
    rc = main(["sweep", str(path), "-o", str(out), "--workers", "2", "--fmu", str(fmu)])
    captured = capsys.readouterr()
    assert rc == 1, captured.err  # the diverging grid point fails
    d = out / "tiny_sweep"
    rows = read_runs(d / "runs.csv")
    assert sorted(int(r["run_id"]) for r in rows) == list(range(6))
    for r in rows:
        if float(r["bounds.max_abs_angle"]) == 10.0:
            assert (r["status"], r["passed"]) == ("ok", "True"), r
            assert float(r["max_error.phi"]) <= 0.2
        else:  # a failing run is recorded with its reason
            assert (r["status"], r["passed"]) == ("diverged", "False")
            assert "state left the bounds at t=0" in r["message"]
            assert r["failed"] == "max_error.phi"
    summary = json.loads((d / "summary.json").read_text())
    assert summary["runs_recorded"] == 6 and summary["passed"] == 3 and summary["pass_rate"] == 0.5
    assert summary["status_counts"] == {"ok": 3, "diverged": 3}
    assert summary["metrics"]["max_error.phi"]["n"] == 3
    assert set(summary["metrics"]["max_error.phi"]) >= {"p5", "p50", "p95", "min", "max", "mean"}
    assert summary["worst_runs"][0]["runs"][0]["run_id"] in (0, 1, 2)
    assert {"hist_max_error.png", "vs_plant.Ix.png"} <= set(summary["figures"])
    assert all((d / f).stat().st_size > 1000 for f in summary["figures"])
    assert json.loads((d / "sweep.json").read_text())["hash"] == summary["hash"]
    assert "3 passed (50.0 %)" in captured.out and "diverged 3" in captured.out
    assert "6/6 done, 3 failed, 0 remaining" in captured.err  # progress


@pytest.mark.slow
def test_resume_runs_only_what_is_missing(tmp_path, fmu, client2, capsys):
    path = write_sweep(tmp_path)
    sweep = load_sweep(path)
    out = tmp_path / "res"
    full = run_sweep(sweep, out, fmu, client=client2, figures=False, progress=False)
    assert full.ran == 6
    # Simulate an interruption: three finished rows, one lost run, a row cut off mid-write.
    runs_csv = out / "runs.csv"
    lines = runs_csv.read_text().splitlines(keepends=True)
    header, body = lines[0], sorted(lines[1:], key=lambda s: int(s.split(",")[0]))
    lost = body[3].split(",")
    lost[sweep.columns.index("status")] = LOST
    runs_csv.write_text(header + "".join(body[:3]) + ",".join(lost) + body[4][: len(body[4]) // 2])
    again = run_sweep(load_sweep(path), out, fmu, client=client2, resume=True, figures=False,
                      progress=False)
    assert again.ran == 3  # runs 3 (lost), 4 (cut off) and 5
    assert "resuming: 3 of 6 runs already done, 3 to go" in capsys.readouterr().err
    assert sorted(int(r["run_id"]) for r in again.rows) == list(range(6))
    assert comparable(again.rows) == comparable(full.rows)
    before = {r["run_id"]: r["wall_time"] for r in full.rows}
    after = {r["run_id"]: r["wall_time"] for r in again.rows}
    assert all(after[i] == before[i] for i in ("0", "1", "2"))  # kept, not redone
    # Nothing left to do: a second resume runs nothing and starts no cluster.
    third = run_sweep(load_sweep(path), out, fmu, resume=True, figures=False, progress=False)
    assert third.ran == 0 and len(third.rows) == 6


def test_resume_refuses_a_different_sweep_definition(tmp_path, fmu, capsys):
    path = write_sweep(tmp_path)
    out = tmp_path / "res" / "tiny_sweep"
    out.mkdir(parents=True)
    sweep = load_sweep(path)
    (out / "sweep.json").write_text(json.dumps({"sweep": sweep.name, "hash": sweep.definition_hash(),
                                                "runs": sweep.n_runs}))
    with open(out / "runs.csv", "w", newline="") as fh:
        csv.writer(fh).writerow(sweep.columns)
    write_sweep(tmp_path, seed=8)  # the sweep file changed since
    rc = main(["sweep", str(path), "-o", str(tmp_path / "res"), "--resume", "--fmu", str(fmu)])
    err = capsys.readouterr().err
    assert rc == 2
    assert "cannot resume: it comes from a different sweep definition" in err
    assert (out / "runs.csv").exists()  # untouched


@pytest.mark.slow
def test_same_results_with_one_and_two_workers(tmp_path, fmu, client1, client2):
    sweep = load_sweep(write_sweep(tmp_path))
    one = run_sweep(sweep, tmp_path / "one", fmu, client=client1, figures=False, progress=False)
    two = run_sweep(sweep, tmp_path / "two", fmu, client=client2, figures=False, progress=False)
    assert len(one.rows) == len(two.rows) == 6
    assert comparable(one.rows) == comparable(two.rows)


def _kill_worker_on_first_attempt(fmu_path, fmu_sha, data, scenario_path, run_id, *, marker: str, victim: int):
    """run_task, except that the first attempt of run ``victim`` kills its worker process."""
    if run_id == victim:
        try:
            fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            pass
        else:
            os.write(fd, str(os.getpid()).encode())
            os.close(fd)
            os.kill(os.getpid(), signal.SIGKILL)
    return run_task(fmu_path, fmu_sha, data, scenario_path, run_id)


@pytest.mark.slow
def test_a_killed_worker_does_not_kill_the_sweep(tmp_path, fmu, client2):
    import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    try:
        sweep = load_sweep(write_sweep(tmp_path))
        marker = tmp_path / "killed"
        task = functools.partial(_kill_worker_on_first_attempt, marker=str(marker), victim=1)
        res = run_sweep(sweep, tmp_path / "res", fmu, client=client2, task=task, figures=False,
                        progress=False)
    finally:
        cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
    assert marker.exists()  # a worker really died
    assert sorted(int(r["run_id"]) for r in res.rows) == list(range(6))
    assert {r["run_id"]: r["status"] for r in res.rows}["1"] == "ok"  # rescheduled and finished
    assert not any(r["status"] == LOST for r in res.rows)


@pytest.mark.slow
def test_sweep_on_an_existing_scheduler(tmp_path, fmu, client2, capsys):
    path = write_sweep(tmp_path)
    address = client2.scheduler.address
    rc = main(["sweep", str(path), "-o", str(tmp_path / "res"), "--scheduler", address,
               "--fmu", str(fmu)])
    out = capsys.readouterr().out
    assert rc == 1
    assert f"on {address}" in out
    assert len(read_runs(tmp_path / "res" / "tiny_sweep" / "runs.csv")) == 6


def _rows_of(text: str, columns: list[str]) -> list[dict[str, str]]:
    return list(csv.DictReader(text.splitlines(), fieldnames=columns))


@pytest.mark.parametrize("runs", [24])
def test_a_workers_batch_gives_the_rows_of_each_run_alone(tmp_path, fmu, runs):
    """sweep_run.run_batch without a task runs the native draws in batches into C with their
    metrics computed together: every row equals the row of the same run alone (run_task: evaluate
    on the engine the scenario names), the wall time aside: the shipped inertia sweep and the tiny
    sweep, whose grid point max_abs_angle = 1e-3 diverges at t = 0."""
    import pickle

    from trirotor.app import sweep_run

    tiny = write_sweep(tmp_path)
    for path in (ROOT / "scenarios" / "sweep_inertia_mismatch.toml", tiny):
        sweep = load_sweep(path)
        plan_runs(sweep)
        blob = pickle.dumps(sweep)
        ids = list(range(min(runs, sweep.n_runs)))
        got = sweep_run.run_batch(str(fmu), sha256_of(fmu), blob, ids, str(sweep.base_path))
        alone = sweep_run.run_batch(str(fmu), sha256_of(fmu), blob, ids, str(sweep.base_path), task=run_task)
        a, b = _rows_of(got["csv"], sweep.columns), _rows_of(alone["csv"], sweep.columns)
        assert len(a) == len(ids) and got["passed"] == alone["passed"]
        for x, y in zip(a, b):
            x.pop("wall_time"), y.pop("wall_time")
            assert x == y
        assert any(r["status"] == "ok" for r in a)


@pytest.mark.slow
def test_a_workers_batch_gives_the_rows_of_each_run_alone_for_the_whole_sweep(tmp_path, fmu):
    """The slow sibling: all 200 runs of the shipped inertia sweep."""
    test_a_workers_batch_gives_the_rows_of_each_run_alone(tmp_path, fmu, 200)


# --------------------------------------------------------------------------------------------
# How the local workers start
# --------------------------------------------------------------------------------------------

def test_worker_start_method_is_the_fork_server_on_linux_and_can_be_chosen(monkeypatch):
    from trirotor.app.sweep_run import SweepRefused, worker_start_method

    monkeypatch.delenv("TRIROTOR_WORKER_START", raising=False)
    assert worker_start_method() == ("forkserver" if sys.platform.startswith("linux") else "spawn")
    monkeypatch.setenv("TRIROTOR_WORKER_START", " Spawn ")
    assert worker_start_method() == "spawn"
    for bad in ("vfork", "fork"):  # fork: the client has threads; a forked worker can hang
        monkeypatch.setenv("TRIROTOR_WORKER_START", bad)
        with pytest.raises(SweepRefused, match=f"TRIROTOR_WORKER_START = '{bad}'"):
            worker_start_method()


@pytest.mark.slow
def test_fork_server_and_spawned_workers_give_the_same_rows(tmp_path, fmu, monkeypatch):
    sweep = load_sweep(write_sweep(tmp_path))
    rows = {}
    for method in ("forkserver", "spawn"):
        monkeypatch.setenv("TRIROTOR_WORKER_START", method)
        out = run_sweep(sweep, tmp_path / method, fmu, workers=2, figures=False, progress=False)
        rows[method] = comparable(out.rows)
    assert len(rows["forkserver"]) == 6 and rows["forkserver"] == rows["spawn"]


def test_the_workers_environment_is_dasks_without_the_trim_threshold():
    """MALLOC_TRIM_THRESHOLD_ fixes glibc's mmap threshold: every large numpy array of the metrics
    was mapped afresh (a worker's run 1.5x as long): the local workers start without it."""
    import dask

    from trirotor.app.sweep_run import worker_environ

    env = worker_environ()
    assert "MALLOC_TRIM_THRESHOLD_" not in env and env["OMP_NUM_THREADS"] == "1"
    with dask.config.set({"distributed.nanny.pre-spawn-environ": {"MALLOC_TRIM_THRESHOLD_": 5, "FOO": 2, "BAR": None}}):
        assert worker_environ() == {"FOO": "2"}  # None: not set, as Dask's nanny does
    with dask.config.set({"distributed.nanny.pre-spawn-environ": {}}):
        assert worker_environ() == {}  # the user's empty environment, not Dask's default


@pytest.mark.slow
def test_local_workers_start_without_the_trim_threshold(monkeypatch):
    from distributed import Client

    from trirotor.app.sweep_run import _local_cluster

    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    for method in ("forkserver", "spawn"):
        monkeypatch.setenv("TRIROTOR_WORKER_START", method)
        with _local_cluster(1) as cluster, Client(cluster) as client:
            seen = list(client.run(os.environ.get, "MALLOC_TRIM_THRESHOLD_").values())
            threads = list(client.run(os.environ.get, "OMP_NUM_THREADS").values())
        assert seen == [None] and threads == ["1"], method


def test_a_drawn_controller_parameter_is_checked_in_every_run(tmp_path):
    """The planning remembers SMC+TDE parameters already checked (by value): a run whose drawn
    L is no multiple of Ts is refused, the valid ones around it are not."""
    text = ('kind = "trirotor.sweep"\nbase = "base.toml"\n[[dimension]]\npath = "Ts"\n'
            'values = [0.003, 0.004]\n[[dimension]]\npath = "controller.L"\nvalues = [0.006, 0.012]\n'
            '[[dimension]]\npath = "plant.Ix"\nvalues = [0.03, 0.04]\n')
    with pytest.raises(ScenarioError) as err:  # each value is valid alone; Ts = 0.004 with L = 0.006 is not
        load_sweep(write_sweep(tmp_path, text))
    problems = err.value.problems
    assert [p.split(" (")[0] for p in problems] == ["run 4", "run 5"], problems
    assert all("L must be a positive integer multiple of Ts" in p for p in problems)


def test_a_refused_large_sweep_leaves_nothing(tmp_path, capsys, monkeypatch):
    """A sweep whose draws are checked on the workers (the CLI leaves them to run_sweep), or the
    first of them on the client while the cluster starts and the rest on the workers, and found
    bad: exit 2 with the same problems in run order, and no folder made for its lock left behind."""
    import re

    from trirotor.app import sweep_run

    monkeypatch.setattr(sweep_run, "PLAN_ON_WORKERS_MIN", 10)
    monkeypatch.setattr(sweep_run, "PLAN_LOCAL_CHUNK", 5)
    text, expected = BAD["bad draw"]
    path = write_sweep(tmp_path, text, name="bad")
    reported = {}
    for local_chunks in (0, 1, 2):  # the cluster is "up" after that many of the client's chunks
        looks = iter([True] * local_chunks)
        monkeypatch.setattr(sweep_run._Connection, "starting", lambda self, looks=looks: next(looks, False))
        rc = main(["sweep", str(path), "-o", str(tmp_path / "out" / "deeper"), "--workers", "1"])
        err = capsys.readouterr().err
        assert rc == 2 and all(part in err for part in expected), err
        assert not (tmp_path / "out").exists()
        reported[local_chunks] = [int(n) for n in re.findall(r"run (\d+) \(plant", err)]
    assert reported[0] == sorted(reported[0]) and min(reported[0]) < 5 <= max(reported[0]), reported  # both sides
    assert reported[1] == reported[0] == reported[2], reported


def test_a_native_call_holds_the_runs_the_metrics_compute_at_once():
    """C writes the rows of as many runs as the metrics then read together (cache-hot), 1 to 16."""
    from trirotor.analysis.metrics import BATCH_SAMPLES
    from trirotor.app.sweep_run import NATIVE_BATCH, native_batch_size
    from trirotor.spec.scenario import load_scenario

    sc = load_scenario(ROOT / "scenarios" / "paper_tracking.toml")
    assert native_batch_size(sc) == BATCH_SAMPLES // (sc.n_samples + 1) == 4
    short = sc.model_copy(update={"duration": 0.1})
    assert native_batch_size(short) == NATIVE_BATCH
    long = sc.model_copy(update={"duration": 100.0})
    assert native_batch_size(long) == 1
