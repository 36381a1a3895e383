"""Results are pinned: every shipped scenario's recorded columns equal the reference traces bit for bit.

The references in tests/reference/ were recorded by tests/reference/record.py. A change that must move
them re-records them and says which columns changed, and why, in its commit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from trirotor.sim.master import COLUMNS, Simulator
from trirotor.spec.scenario import is_scenario_file, load_scenario

ROOT = Path(__file__).resolve().parents[1]
REFERENCES = ROOT / "tests" / "reference"
SCENARIOS = sorted(p for p in (ROOT / "scenarios").rglob("*.toml") if is_scenario_file(p))


@pytest.fixture(scope="module")
def sim():
    with Simulator() as s:
        yield s


def test_every_shipped_scenario_has_a_reference() -> None:
    assert SCENARIOS, "no shipped scenarios found"
    missing = [p.stem for p in SCENARIOS if not (REFERENCES / f"{p.stem}.npz").is_file()]
    assert not missing, f"no pinned reference for {missing}: run tests/reference/record.py"


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_recorded_columns_are_bit_identical(sim: Simulator, path: Path) -> None:
    ref = np.load(REFERENCES / f"{path.stem}.npz")
    res = sim.run(load_scenario(path))
    assert res.status == str(ref["status"]), res.message
    for i, name in enumerate(res.columns):
        if name not in ref.files:
            continue  # a column added after the references were recorded
        got, want = res.data[:, i], ref[name]
        assert got.shape == want.shape, f"{name}: {got.shape} samples, pinned {want.shape}"
        same = (got == want) | (np.isnan(got) & np.isnan(want))
        if not same.all():
            k = int(np.nonzero(~same)[0][0])
            diff = np.nanmax(np.abs(got - want))
            pytest.fail(f"{name} differs from the pinned trace first at sample {k} "
                        f"(t = {res.data[k, 0]:.6g} s): {got[k]!r} != {want[k]!r}; max |diff| {diff:.3g}")
    missing = [name for name in ref.files if name != "status" and name not in res.columns]
    assert not missing, f"pinned columns no longer recorded: {missing}"


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_the_c_controller_in_the_loop_gives_the_pinned_columns(sim: Simulator, path: Path) -> None:
    """[controller] implementation = "c": the C library in the loop, every recorded column equal to
    the Python controller's pinned trace to 1e-12 relative (bit for bit on this platform)."""
    sc = load_scenario(path)
    if getattr(sc.controller, "implementation", None) is None:
        pytest.skip("not an smc_tde controller")
    sc = sc.model_copy(update={"controller": sc.controller.model_copy(update={"implementation": "c"})})
    ref = np.load(REFERENCES / f"{path.stem}.npz")
    res = sim.run(sc)
    assert res.status == str(ref["status"]), res.message
    for i, name in enumerate(COLUMNS):
        got, want = res.data[:, i], ref[name]
        scale = np.maximum(np.abs(want), 1e-300)
        rel = np.nanmax(np.abs(got - want) / scale) if np.isfinite(want).any() else 0.0
        assert np.array_equal(np.isnan(got), np.isnan(want)) and rel <= 1e-12, (name, rel)
