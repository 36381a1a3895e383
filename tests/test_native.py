"""The native engine (trirotor.native_engine) against the Python master (trirotor.master.Simulator).

Every recorded column must equal the Python engine's: to 1e-13 relative everywhere (the issue's
bound), and bit for bit on Linux/glibc, where both call the same libm with the same operations in
the same order. A mismatch is a bug in the engine, never a tolerance to widen. Compared: every
shipped scenario, draws of the shipped sweeps and random perturbations of the shipped scenarios
(controllers, switching modes, delays, actuation modes and thrust limits, substeps, bounds), the
statuses and messages of every failure class, and the refusals.
"""

from __future__ import annotations

import copy
import math
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from trirotor.master import COLUMNS, Simulator
from trirotor.native_engine import NativeEngine, NativeUnsupported, unsupported
from trirotor.scenario import ScenarioError, SmcTdeSpec, is_scenario_file, load_scenario, parse_scenario, read_toml
from trirotor.sweep_spec import iter_runs, load_sweep

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = sorted(p for p in (ROOT / "scenarios").glob("*.toml") if is_scenario_file(p))
SWEEPS = sorted(p for p in (ROOT / "scenarios").glob("sweep_*.toml") if not is_scenario_file(p))
BIT_IDENTICAL = sys.platform.startswith("linux")  # glibc's libm on both sides
REL_TOL = 1e-13


@pytest.fixture(scope="module")
def engines():
    """A Python master and a native engine on the same FMU instance (each run reconfigures it)."""
    with Simulator() as sim:
        yield sim, NativeEngine(sim.plant)


def max_relative_difference(got: np.ndarray, want: np.ndarray) -> float:
    """Largest |got - want| / |want| over all cells (NaN cells must coincide; 0/0 counts as 0)."""
    assert got.shape == want.shape, f"{got.shape} rows, Python {want.shape}"
    nan = np.isnan(want)
    assert np.array_equal(np.isnan(got), nan), "NaN cells differ"
    diff = np.abs(np.where(nan, 0.0, got - want))
    scale = np.abs(np.where(nan, 1.0, want))
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(diff == 0.0, 0.0, diff / scale)
    return float(rel.max()) if rel.size else 0.0


def assert_same_run(engines, sc) -> tuple[str, float]:
    """Run ``sc`` on both engines; same status, message and columns. Returns (status, max rel diff)."""
    sim, native = engines
    data, status, message = native.run(sc)
    ref = sim.run(sc)
    assert ref.columns == COLUMNS
    assert (status, message) == (ref.status, ref.message), sc.name
    rel = max_relative_difference(data, ref.data)
    assert rel <= REL_TOL, f"{sc.name}: max relative difference {rel:.3g}"
    if BIT_IDENTICAL:
        same = (data == ref.data) | (np.isnan(data) & np.isnan(ref.data))
        if not same.all():
            k, j = (int(v[0]) for v in np.nonzero(~same))
            pytest.fail(f"{sc.name}: {COLUMNS[j]} differs first at sample {k}: {data[k, j]!r} != {ref.data[k, j]!r}")
    return status, rel


# -- shipped scenarios ---------------------------------------------------------------------------

@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_every_shipped_scenario_equals_the_python_engine(engines, path: Path) -> None:
    sc = load_scenario(path)
    why = unsupported(sc)
    if why is not None:  # a feature only the Python master has: refused, with the reason
        with pytest.raises(NativeUnsupported, match="engine = 'python'"):
            engines[1].run(sc)
        return
    assert_same_run(engines, sc)


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_the_c_implementation_setting_gives_the_same_run(engines, path: Path) -> None:
    """[controller] implementation = "c" is the same law: native equals the Python master with it."""
    sc = load_scenario(path)
    if unsupported(sc) is not None:
        pytest.skip(f"Python engine only: {unsupported(sc)}")
    sc = sc.model_copy(update={"controller": sc.controller.model_copy(update={"implementation": "c"})})
    assert_same_run(engines, sc)


# -- random draws: the shipped sweeps and perturbations of the shipped scenarios ---------------------

def sweep_draws(limit: int | None = None):
    """Scenarios of the shipped sweeps' runs that the native engine runs (the first ``limit`` of
    each); a sweep of what only the Python master runs (e.g. actuator lags) is skipped here."""
    for path in SWEEPS:
        sweep = load_sweep(path)
        n = sweep.n_runs if limit is None else min(limit, sweep.n_runs)
        for run in iter_runs(sweep, range(n)):
            sc = parse_scenario(run.data, sweep.base_path)
            if unsupported(sc) is None:
                yield sc


def _perturbed(rng: np.random.Generator, i: int) -> dict:
    """A shipped scenario with random controller, plant, actuation, solver and bounds settings."""
    d = read_toml(SCENARIOS[int(rng.integers(len(SCENARIOS)))])
    for key in ("criteria", "metrics", "sensors", "expect_status"):
        d.pop(key, None)
    d["name"] = f"draw-{i}"
    d["Ts"] = float(rng.choice([0.001, 0.002, 0.003, 0.005]))
    d["duration"] = float(rng.uniform(0.2, 1.5))
    d["plant"] = {n: v * float(rng.uniform(0.7, 1.3)) for n, v in
                  (("Ix", 0.111132), ("Iy", 0.13282), ("Iz", 0.249039))}
    d["initial"] = {n: float(rng.uniform(-0.3, 0.3)) for n in ("phi", "theta", "psi")}
    d["initial"].update({n: float(rng.uniform(-1.0, 1.0)) for n in ("phi_dot", "theta_dot", "psi_dot")})
    d["solver"] = {"substeps": int(rng.choice([1, 1, 2, 3, 5]))}
    if rng.random() < 0.1:
        d["controller"] = {"type": "none"}
    else:
        switching = str(rng.choice(["sign", "sat", "tanh"]))
        d["controller"] = {
            "type": "smc_tde", "switching": switching, "use_tde": bool(rng.random() < 0.85),
            "lam": [float(v) for v in rng.uniform(2.0, 40.0, 3)], "K": [float(v) for v in rng.uniform(0.5, 8.0, 3)],
            "L": d["Ts"] * int(rng.choice([1, 1, 2, 3, 20])), "implementation": str(rng.choice(["python", "c"])),
            "nominal": {"Ix": 0.111132 * float(rng.uniform(0.7, 1.3)), "alpha": float(rng.uniform(0.3, 1.2))},
        }
        if switching != "sign":
            d["controller"]["phi_b"] = float(rng.uniform(0.01, 1.0))
        if "tde_filter_tau" in SmcTdeSpec.model_fields and rng.random() < 0.2:  # once the schema has it
            d["controller"]["tde_filter_tau"] = d["Ts"] * float(rng.uniform(0.5, 5.0))
    mode = rng.random()
    if mode < 0.2:
        d["actuation"] = {"mode": "torque"}
        d["disturbance"] = {k: v for k, v in d.get("disturbance", {}).items() if not k.startswith("tau_d_")}
    elif mode < 0.55 and d["controller"]["type"] != "none":
        limit = float(rng.uniform(0.5, 20.0))
        d["actuation"] = {"f_min": -limit, "f_max": limit} if rng.random() < 0.7 else {"f_max": limit}
    else:
        d["actuation"] = {}
    for spec in d.get("disturbance", {}).values():
        if "amplitude" in spec:
            spec["amplitude"] *= float(rng.uniform(0.5, 2.0))
    if rng.random() < 0.15:
        d["bounds"] = {"max_abs_rate": float(rng.uniform(0.5, 3.0))}  # some runs diverge
    return d


def perturbed_draws(n: int, seed: int = 20240615):
    """``n`` valid random scenarios (a draw the schema refuses is replaced by the next one)."""
    rng = np.random.default_rng(seed)
    made = tries = 0
    while made < n:
        tries += 1
        assert tries < 3 * n + 20, "most random draws are refused by the schema: fix _perturbed"
        try:
            sc = parse_scenario(_perturbed(rng, tries), ROOT / "scenarios" / "draw.toml")
        except ScenarioError:
            continue
        made += 1
        yield sc


def test_sweep_draws_equal_the_python_engine(engines) -> None:
    for sc in sweep_draws(limit=3):
        assert_same_run(engines, sc)


def test_random_perturbations_equal_the_python_engine(engines) -> None:
    statuses = [assert_same_run(engines, sc)[0] for sc in perturbed_draws(40)]
    assert "ok" in statuses


@pytest.mark.slow
def test_a_thousand_random_draws_equal_the_python_engine(engines) -> None:
    """Every run of the shipped sweeps plus random perturbations: 1,000 scenarios in all."""
    n = 0
    for sc in sweep_draws():
        assert_same_run(engines, sc)
        n += 1
    statuses: dict[str, int] = {}
    for sc in perturbed_draws(1000 - n, seed=1):
        status, _ = assert_same_run(engines, sc)
        statuses[status] = statuses.get(status, 0) + 1
    assert sum(statuses.values()) + n == 1000
    assert statuses.get("ok", 0) > 500 and statuses.get("diverged", 0) > 0, statuses


# -- failures: the same status, message and rows as the Python engine ---------------------------------

def _variant(**changes) -> object:
    """paper_tracking, 1 s, without criteria, with dotted-path changes."""
    d = read_toml(ROOT / "scenarios" / "paper_tracking.toml")
    for key in ("criteria", "metrics"):
        d.pop(key, None)
    d["duration"] = 1.0
    for path, value in changes.items():
        node = d
        *parents, leaf = path.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return parse_scenario(d, ROOT / "scenarios" / "variant.toml")


def test_an_fmu_error_is_reported_as_by_the_python_engine(engines) -> None:
    """The plant refuses |theta| >= pitch_limit in fmi2GetDerivatives: fmu-error with the status
    text and the FMU's own log line, the rows before it kept."""
    sc = _variant(**{"plant.pitch_limit": 0.05, "reference.theta.amplitude": 0.2})
    status, _ = assert_same_run(engines, sc)
    assert status == "fmu-error"
    data, _, message = engines[1].run(sc)
    assert message.startswith("fmi2GetDerivatives at t=") and "returned fmi2Error (3)" in message
    assert "pitch_limit" in message  # the FMU's log line
    assert 0 < len(data) < sc.n_samples + 1


def test_a_divergence_is_reported_as_by_the_python_engine(engines) -> None:
    sc = _variant(**{"bounds.max_abs_rate": 0.3})
    assert assert_same_run(engines, sc)[0] == "diverged"
    assert engines[1].run(sc)[2].startswith("state left the bounds at t=0.018 s: ")


def test_a_non_finite_state_is_reported_as_by_the_python_engine(engines) -> None:
    sc = _variant(**{"controller": {"type": "none"}, "initial.psi_dot": 1e200, "initial.phi_dot": 1e200,
                     "bounds.max_abs_rate": 1e300})
    assert assert_same_run(engines, sc)[0] == "diverged"
    assert engines[1].run(sc)[2] == "the state became non-finite at t=0.0015 s"


@pytest.mark.parametrize("implementation", ["python", "c"])
@pytest.mark.parametrize("changes, exception", [
    ({"initial.theta": 1.53}, "EulerSingularityError"),
    ({"initial.phi_dot": 1e160, "initial.theta_dot": 1e160, "bounds.max_abs_rate": 1e300}, "NonFiniteOutputError"),
], ids=["euler-singularity", "torque-overflow"])
def test_a_controller_error_is_reported_as_by_the_python_engine(engines, changes, exception, implementation) -> None:
    """The exception text of the scenario's controller implementation, and the time."""
    sc = _variant(**changes, **{"controller.implementation": implementation})
    assert assert_same_run(engines, sc)[0] == "controller-error"
    message = engines[1].run(sc)[2]
    assert message.startswith(exception + ": ") and message.endswith("(t = 0 s)")


def test_a_controller_error_later_in_the_run(engines) -> None:
    """theta driven towards 90 degrees: the Euler check of the step refuses mid-run."""
    sc = _variant(**{"reference.theta": {"type": "ramp", "slope": 2.0}, "bounds.max_abs_rate": 1e3})
    status, _ = assert_same_run(engines, sc)
    assert status in {"controller-error", "fmu-error"}


# -- progress, reuse and the build ---------------------------------------------------------------

def test_progress_is_reported_at_the_python_engines_points(engines) -> None:
    sim, native = engines
    sc = load_scenario(ROOT / "scenarios" / "paper_stabilization.toml")
    seen_py: list[float] = []
    seen_c: list[float] = []
    ref = sim.run(sc, progress=seen_py.append)
    data, status, _ = native.run(sc, progress=seen_c.append)
    assert status == ref.status and np.array_equal(data, ref.data, equal_nan=True)
    assert seen_c == seen_py and seen_c[-1] == 1.0


def test_a_long_tde_delay_builds_a_wider_controller(engines, tmp_path) -> None:
    """L = 40 Ts exceeds SMC_TDE_MAX_DELAY = 16: the library is built with a larger one."""
    sc = _variant(**{"controller.L": 40 * 0.003})
    assert_same_run(engines, sc)


def test_the_library_is_built_once_into_the_build_folder(engines, tmp_path) -> None:
    NativeEngine(engines[0].plant, build_dir=tmp_path)
    built = sorted(p.name for p in tmp_path.glob("libtrirotor_native-*"))
    assert len(built) == 1
    NativeEngine(engines[0].plant, build_dir=tmp_path)  # cached: no second file
    assert sorted(p.name for p in tmp_path.glob("libtrirotor_native-*")) == built


# -- refusals ------------------------------------------------------------------------------------

def test_refusal_reasons() -> None:
    plugin = load_scenario(ROOT / "examples" / "pd_controller" / "pd_tracking.toml")
    assert "Python plugin controller" in unsupported(plugin)
    base = load_scenario(ROOT / "scenarios" / "paper_tracking.toml")
    scipy = base.model_copy(update={"solver": base.solver.model_copy(update={"method": "scipy"})})
    assert "scipy" in unsupported(scipy)
    noisy = _variant(**{"sensors.angle_noise": 0.001})
    assert "sensor" in unsupported(noisy)
    servo = _variant(**{"actuation.allocation": "tail_servo"})
    assert "tail-servo allocator" in unsupported(servo)
    assert unsupported(_variant(**{"sensors.seed": 3})) is None  # ideal sensors, explicitly
    assert unsupported(_variant(**{"controller": {"type": "none"}})) is None
    if "fmu" in type(base.plant).model_fields:  # plant.fmu: which FMU the scenario runs on
        assert "FMI 2.0 Model Exchange" in unsupported(_variant(**{"plant.fmu": "fmi3"}))
    other = types.SimpleNamespace(needs_completed_integrator_step=False, fmu_path=Path("other.fmu"),
                                  fmi3=True, interface="me")
    assert "FMI 2.0 Model Exchange" in unsupported(base, other)
    needs_completed = types.SimpleNamespace(needs_completed_integrator_step=True, fmu_path=Path("other.fmu"))
    assert "fmi2CompletedIntegratorStep" in unsupported(base, needs_completed)
    for nx, ok in ((5, False), (6, True), (10, True), (16, True), (17, False)):
        plant = types.SimpleNamespace(needs_completed_integrator_step=False, fmu_path=Path("other.fmu"), nx=nx)
        assert (unsupported(base, plant) is None) == ok, nx
        if not ok:
            assert f"has {nx} continuous states" in unsupported(base, plant)
    if "tau_motor" in type(base.plant).model_fields:  # the plant's actuators, once the schema has them
        assert "actuator limits and lags" in unsupported(_variant(**{"plant.tau_motor": 0.02}))


def test_run_refuses_what_it_cannot_run(engines) -> None:
    plugin = load_scenario(ROOT / "examples" / "pd_controller" / "pd_tracking.toml")
    with pytest.raises(NativeUnsupported, match="Python plugin controller"):
        engines[1].run(plugin)
    assert math.isfinite(engines[1].run(load_scenario(SCENARIOS[0]))[0][-1, 0])  # still usable
