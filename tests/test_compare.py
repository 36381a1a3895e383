"""`trirotor compare`: the same scenario for every controller, numbers equal to separate runs, the
paper's claim about K and TDE as a test, and bad controller names as bad input."""

from __future__ import annotations

import csv
import json
import textwrap
from pathlib import Path

import pytest

from trirotor.app.cli import main
from trirotor.app.compare import contenders, parse_contender
from trirotor.errors import BadInput

ROOT = Path(__file__).resolve().parents[1]
TRACKING = ROOT / "scenarios" / "paper_tracking.toml"

SHORT = """\
kind = "trirotor.scenario"
name = "cmp"
duration = 3.0
Ts = 0.003
[initial]
phi = 0.1
[controller]
type = "smc_tde"
[reference.psi]
type = "sine"
amplitude = 0.3
frequency = 0.5
[disturbance.h_phi]
type = "sine"
amplitude = 3.0
frequency = 0.5
[metrics]
start_time = 1.5
[[criteria]]
metric = "max_error"
axis = "phi"
max = 1e-3
[compare]
controllers = ["pid", "super_twisting:k1=3.0"]
"""


def rows(outdir: Path) -> list[dict[str, str]]:
    with open(outdir / "comparison.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def test_the_table_equals_separate_runs(tmp_path: Path) -> None:
    sc = tmp_path / "cmp.toml"
    sc.write_text(SHORT)
    assert main(["compare", str(sc), "-o", str(tmp_path / "r"), "--no-figures"]) in (0, 1)
    out = tmp_path / "r" / "cmp" / "compare"
    table = rows(out)
    assert {r["controller"] for r in table} == {"scenario", "pid", "super_twisting_k1=3.0"}
    # The same controllers as separate scenario files through `trirotor run`.
    separate = {
        "scenario": '[controller]\ntype = "smc_tde"',
        "pid": '[controller]\ntype = "python"\nclass = "trirotor_control.baselines:CascadedPid"',
        "super_twisting_k1=3.0": '[controller]\ntype = "python"\nclass = "trirotor_control.baselines:SuperTwistingTde"\n'
                                 '[controller.params]\nk1 = 3.0',
    }
    for label, ctrl in separate.items():
        text = SHORT.replace('[controller]\ntype = "smc_tde"', ctrl).split("[compare]")[0]
        name = label.replace("=", "_")
        f = tmp_path / f"{name}.toml"
        f.write_text(text.replace('name = "cmp"', f'name = "{name}"'))
        main(["run", str(f), "-o", str(tmp_path / "sep"), "--no-figures"])
        metrics = json.loads((tmp_path / "sep" / name / "metrics.json").read_text())["metrics"]
        for r in table:
            if r["controller"] == label and r["metric"] in metrics[r["axis"]]:
                want = metrics[r["axis"]][r["metric"]]
                assert (r["value"] == "" and want is None) or float(r["value"]) == want, (label, r)


def test_the_papers_claim_a_small_K_needs_the_TDE(tmp_path: Path) -> None:
    """With TDE, K = 2 meets the paper's tracking criteria under a disturbance of amplitude 3 rad/s^2;
    classical SMC (use_tde = false) with the same K does not: K must dominate |h| without TDE."""
    out = tmp_path / "r"
    code = main(["compare", str(TRACKING), "--controller", "scenario:use_tde=false", "-o", str(out), "--no-figures"])
    assert code == 1
    by = {}
    for r in rows(out / "paper_tracking" / "compare"):
        by.setdefault(r["controller"], {})[(r["metric"], r["axis"])] = float(r["value"]) if r["value"] else None
    tde, plain = by["scenario"], by["scenario_use_tde=False"]
    for axis in ("phi", "theta", "psi"):
        assert tde[("max_error", axis)] <= 5e-4  # the scenario's own tracking criterion
        assert plain[("max_error", axis)] > 10 * 5e-4


def test_the_report_and_figures(tmp_path: Path, capsys) -> None:
    import re

    sc = tmp_path / "cmp.toml"
    sc.write_text(SHORT)
    main(["compare", str(sc), "-o", str(tmp_path / "r")])
    out = tmp_path / "r" / "cmp" / "compare"
    md = (out / "comparison.md").read_text()
    assert "hf_torque_rms [N m]" in md and "Ranked by verdict (PASS first)" in md
    table = [ln for ln in md.splitlines() if re.match(r"^\| \d+ \|", ln)]
    assert [ln.split("|")[1].strip() for ln in table] == ["1", "2", "3"]  # one row per controller
    assert table[0].split("|")[2].strip().endswith("(best)") and md.count("(best)") == 1
    names = [ln.split("|")[2].strip().removeprefix("**").replace("** (best)", "") for ln in table]
    assert sorted(names) == ["pid", "scenario (smc_tde)", "super_twisting_k1=3.0"]
    # the ranking is the stated key: PASS first, then criteria met, then the worst rms_error
    key = []
    for ln in table:
        cells = [c.strip() for c in ln.strip("|").split("|")]
        met = int(cells[3].split("/")[0])
        rms = max(float(x) for x in cells[4].split(" / ") if x != "-")
        key.append((not cells[2].startswith("PASS"), -met, rms))
    assert key == sorted(key)
    printed = capsys.readouterr().out
    assert "(* best; ranked by verdict" in printed and "scenario (smc_tde)" in printed
    assert md.rstrip().endswith(")") and not md.rstrip().splitlines()[-1].startswith("|")
    for f in ("errors.png", "torques.png", "thrusts.png"):
        assert (out / f).stat().st_size > 5000 and f"({f})" in md
    for label in ("scenario", "pid", "super_twisting_k1_3.0"):
        assert (out / label / "metrics.json").is_file() and f"({label}/report.md)" in md


@pytest.mark.parametrize("spec, expected", [
    ("pdi", "unknown controller 'pdi' (did you mean 'pid'?)"),
    ("pid:Kp_angle", "'Kp_angle' is not param=value"),
    ("pid:Kp_angle=fast", "Kp_angle: 'fast' is not a TOML value"),
])
def test_bad_controller_names_are_bad_input(tmp_path: Path, capsys, spec: str, expected: str) -> None:
    sc = tmp_path / "cmp.toml"
    sc.write_text(SHORT)
    assert main(["compare", str(sc), "--controller", spec, "-o", str(tmp_path / "r")]) == 2
    assert expected in capsys.readouterr().err


def test_a_bad_parameter_is_found_before_anything_runs(tmp_path: Path, capsys) -> None:
    sc = tmp_path / "cmp.toml"
    sc.write_text(SHORT)
    assert main(["compare", str(sc), "--controller", "pid:Kp_angel=3", "-o", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert "--controller pid_Kp_angel=3: controller.params:" in err and "Kp_angel" in err
    assert not (tmp_path / "r").exists()


def test_contender_grammar() -> None:
    own = {"type": "smc_tde", "K": 2.0}
    assert parse_contender("scenario:K=1.5", own).controller == {"type": "smc_tde", "K": 1.5}
    c = parse_contender("mypkg.ctrl:Fancy:gain=[1, 2, 3]", own)
    assert c.controller == {"type": "python", "class": "mypkg.ctrl:Fancy", "params": {"gain": [1, 2, 3]}}
    assert [x.label for x in contenders({"controller": own}, ["pid"])] == ["scenario", "pid"]
    with pytest.raises(BadInput, match="names the same controller twice"):
        contenders({"controller": own}, ["pid", "pid"])


@pytest.mark.slow  # a sweep per contender on Dask; fast sibling: test_the_table_equals_separate_runs
def test_a_sweep_is_compared_on_the_same_draws(tmp_path: Path) -> None:
    (tmp_path / "cmp.toml").write_text(SHORT.split("[compare]")[0])
    sweep = tmp_path / "sw.toml"
    sweep.write_text(textwrap.dedent("""
        kind = "trirotor.sweep"
        name = "sw"
        base = "cmp.toml"
        runs = 3
        seed = 5
        [[dimension]]
        path = "plant.Ix"
        uniform = { low = 0.7, high = 1.3 }
        relative = true
    """))
    code = main(["compare", str(sweep), "--controller", "pid", "-o", str(tmp_path / "r"), "--workers", "1"])
    assert code in (0, 1)
    out = tmp_path / "r" / "sw" / "compare"
    drawn = {}
    for label in ("scenario", "pid"):
        with open(out / label / "runs.csv", newline="") as fh:
            drawn[label] = sorted((r["run_id"], r["plant.Ix"]) for r in csv.DictReader(fh))
    assert len(drawn["pid"]) == 3 and drawn["pid"] == drawn["scenario"]
    md = (out / "comparison.md").read_text()
    assert "Ranked by the pass rate" in md and md.count("(best)") == 1
    assert "| 1 | **" in md and ("| scenario |" in md or "| pid |" in md)


def test_figures_and_tables_name_each_contender_even_a_plugin(tmp_path: Path) -> None:
    import tomllib
    from types import SimpleNamespace

    from trirotor.app.compare import display_name, scenario_for

    text = SHORT.replace('type = "smc_tde"', 'type = "python"\nclass = "trirotor_control.baselines:SmcTde"')
    path = tmp_path / "plug.toml"
    path.write_text(text)
    data = tomllib.loads(text)
    own, pid = contenders(data, ["pid"])
    res = SimpleNamespace(scenario=scenario_for(data, path, own))
    assert display_name(own, res) == "scenario (trirotor_control.baselines:SmcTde)"
    assert display_name(pid, SimpleNamespace(scenario=scenario_for(data, path, pid))) == "pid"
