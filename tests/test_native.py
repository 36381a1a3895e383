"""The native engine (trirotor.sim.native_engine) against the Python master (trirotor.sim.master.Simulator).

Every recorded column must equal the Python engine's: to 1e-13 relative everywhere (the issue's
bound), and bit for bit on Linux/glibc, where both call the same libm with the same operations in
the same order. A mismatch is a bug in the engine, never a tolerance to widen. Compared: every
shipped scenario, draws of the shipped sweeps and random perturbations of the shipped scenarios
(controllers, switching modes, delays, actuation modes, thrust limits and the tail-servo allocation,
sensors, the plant's actuator limits and lags, substeps, bounds), the statuses and messages of
every failure class, and the refusals.
"""

from __future__ import annotations

import copy
import math
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from trirotor.sim.master import APPLIED_COLUMNS, COLUMNS, Simulator
from trirotor.sim.native_engine import NativeEngine, NativeUnsupported, native_columns, unsupported
from trirotor.sim.sensors import MEASURED_COLUMNS
from trirotor.spec.scenario import ScenarioError, SmcTdeSpec, is_scenario_file, load_scenario, parse_scenario, read_toml
from trirotor.spec.sweep_spec import iter_runs, load_sweep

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
    """Largest |got - want| / |want| over all cells (NaN cells must coincide; equal cells, infinite
    ones included, count as 0)."""
    assert got.shape == want.shape, f"{got.shape} rows, Python {want.shape}"
    nan = np.isnan(want)
    assert np.array_equal(np.isnan(got), nan), "NaN cells differ"
    equal = nan | (got == want)  # infinities included
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        diff = np.abs(np.where(equal, 0.0, got - want))
        rel = np.where(equal, 0.0, diff / np.abs(np.where(equal, 1.0, want)))
    return float(rel.max()) if rel.size else 0.0


def assert_same_run(engines, sc) -> tuple[str, float]:
    """Run ``sc`` on both engines; same status, message and columns. Returns (status, max rel diff)."""
    sim, native = engines
    data, status, message = native.run(sc)
    ref = sim.run(sc)
    assert native.columns == ref.columns, sc.name
    assert (status, message) == (ref.status, ref.message), sc.name
    rel = max_relative_difference(data, ref.data)
    assert rel <= REL_TOL, f"{sc.name}: max relative difference {rel:.3g}"
    if BIT_IDENTICAL:
        same = (data == ref.data) | (np.isnan(data) & np.isnan(ref.data))
        if not same.all():
            k, j = (int(v[0]) for v in np.nonzero(~same))
            pytest.fail(f"{sc.name}: {ref.columns[j]} differs first at sample {k}: {data[k, j]!r} != {ref.data[k, j]!r}")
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
    each)."""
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
    for key in ("criteria", "metrics", "sensors", "expect_status", "actuation"):
        d.pop(key, None)
    d["name"] = f"draw-{i}"
    d["Ts"] = float(rng.choice([0.001, 0.002, 0.003, 0.005]))
    d["duration"] = float(rng.uniform(0.2, 1.5))
    d["plant"] = {n: v * float(rng.uniform(0.7, 1.3)) for n, v in
                  (("Ix", 0.111132), ("Iy", 0.13282), ("Iz", 0.249039))}
    if rng.random() < 0.3:
        d["plant"].update(_plant_actuators(rng))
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
    elif mode < 0.5 and d["controller"]["type"] != "none":
        limit = float(rng.uniform(0.5, 20.0))
        d["actuation"] = {"f_min": -limit, "f_max": limit} if rng.random() < 0.7 else {"f_max": limit}
    elif mode < 0.7 and d["controller"]["type"] != "none":
        d["actuation"] = _tail_servo(rng)
    else:
        d["actuation"] = {}
    if rng.random() < 0.35:
        d["sensors"] = _sensors(rng)
    for spec in d.get("disturbance", {}).values():
        if "amplitude" in spec:
            spec["amplitude"] *= float(rng.uniform(0.5, 2.0))
    if rng.random() < 0.15:
        d["bounds"] = {"max_abs_rate": float(rng.uniform(0.5, 3.0))}  # some runs diverge
    return d


def _plant_actuators(rng: np.random.Generator) -> dict:
    """The plant's real actuators (inside the FMU): a motor lag, thrust limits, a servo."""
    d: dict = {}
    if rng.random() < 0.7:
        d["tau_motor"] = float(rng.uniform(0.001, 0.03))
    if rng.random() < 0.4:
        d["f_min"], d["f_max"] = float(rng.uniform(-1.0, 1.0)), float(rng.uniform(4.0, 12.0))
    if rng.random() < 0.4:
        d["tau_servo"] = float(rng.uniform(0.002, 0.03))
        if rng.random() < 0.6:
            d["alpha_rate_max"] = float(rng.uniform(1.0, 8.0))
    if rng.random() < 0.3:
        d["alpha_min"], d["alpha_max"] = -float(rng.uniform(0.2, 0.9)), float(rng.uniform(0.2, 0.9))
    return d or {"tau_motor": 0.0}  # tau_motor = 0 is not ideal: the applied columns are recorded


def _tail_servo(rng: np.random.Generator) -> dict:
    """The thrust-aware allocation: limits on either side or none, the tilt range, the thrust."""
    d: dict = {"allocation": "tail_servo"}
    if rng.random() < 0.7:
        d["f_min"] = float(rng.uniform(-0.5, 1.5))
    if rng.random() < 0.7:
        d["f_max"] = float(rng.uniform(3.0, 10.0))
    if rng.random() < 0.6:
        d["alpha_min"] = -float(rng.uniform(0.1, 1.2))
    if rng.random() < 0.6:
        d["alpha_max"] = float(rng.uniform(0.1, 1.2))
    if rng.random() < 0.3:
        d["thrust"] = float(rng.uniform(5.0, 25.0))
    if rng.random() < 0.3:
        d["mass"] = float(rng.uniform(0.8, 2.5))
    return d


def _sensors(rng: np.random.Generator) -> dict:
    """Noise, bias, quantization (coarse steps too, where ties of round() occur), delay, gyro."""
    d: dict = {"gyro": bool(rng.random() < 0.5), "seed": int(rng.integers(0, 1000))}
    if rng.random() < 0.5:
        d["angle_noise"] = [float(v) for v in rng.uniform(0.0, 0.003, 3)]
    if rng.random() < 0.5:
        d["rate_noise"] = float(rng.uniform(0.0, 0.05))
    if rng.random() < 0.3:
        d["angle_bias"] = [float(v) for v in rng.uniform(-0.01, 0.01, 3)]
    if rng.random() < 0.3:
        d["rate_bias"] = float(rng.uniform(-0.05, 0.05))
    if rng.random() < 0.3:
        d["angle_quantization"] = float(rng.choice([2.0**-12, 1e-4, 1e-3]))
    if rng.random() < 0.3:
        d["rate_quantization"] = [float(v) for v in rng.choice([2.0**-8, 1e-3, 0.01], 3)]
    if rng.random() < 0.3:
        d["delay"] = int(rng.integers(1, 4))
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
    draws = list(perturbed_draws(60))
    statuses = [assert_same_run(engines, sc)[0] for sc in draws]
    assert "ok" in statuses
    # the draws cover what the engine has to match: sensors (gyro and delay), actuators, tail servo
    assert any(not sc.sensors.ideal and sc.sensors.gyro for sc in draws)
    assert any(sc.sensors.delay for sc in draws)
    assert any(not sc.plant.ideal_actuators for sc in draws)
    assert any(sc.actuation.allocation == "tail_servo" for sc in draws)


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
    print(f"{n} sweep runs, {1000 - n} perturbations: {statuses}")


# -- batches: many runs in one call into C, each equal to the same run alone and to the master -----

def assert_batch_equals_alone_and_python(engines, draws) -> dict[str, int]:
    """NativeEngine.run_batch of ``draws``: every run's rows, status, message and columns equal the
    same run alone (NativeEngine.run) and the Python master's, bit for bit. Returns the statuses."""
    sim, native = engines
    draws = [sc for sc in draws if native.unsupported(sc) is None]
    batch = native.run_batch(draws)
    statuses: dict[str, int] = {}
    for sc, (data, status, message, columns) in zip(draws, batch):
        alone, st_alone, msg_alone = native.run(sc)
        assert (status, message, columns) == (st_alone, msg_alone, native.columns), sc.name
        assert data.shape == alone.shape and np.array_equal(data, alone, equal_nan=True), sc.name
        ref = sim.run(sc)
        assert (status, message, columns) == (ref.status, ref.message, ref.columns), sc.name
        assert max_relative_difference(data, ref.data) <= REL_TOL, sc.name
        if BIT_IDENTICAL:
            assert np.array_equal(data, ref.data, equal_nan=True), sc.name
        statuses[status] = statuses.get(status, 0) + 1
    return statuses


def test_a_batch_equals_each_run_alone_and_the_python_engine(engines) -> None:
    """Sweep draws and random perturbations in one batch (the FMU restarted in C between runs),
    failures among them (a run the master words, redone alone), each as run alone."""
    failing = [_variant(**{"plant.pitch_limit": 0.05, "reference.theta.amplitude": 0.2}),  # fmu-error mid-run
               _variant(**{"reference.theta": {"type": "ramp", "slope": 2.0}, "bounds.max_abs_rate": 1e3}),
               _variant(**{"plant.pitch_limit": 0.01, "initial.theta": 0.3}),  # refused at initialisation
               _variant(**{"bounds.max_abs_angle": 0.01, "initial.phi": 0.02})]  # diverged
    draws = (failing[:1] + list(sweep_draws(limit=3))[:4] + failing[1:3] + list(perturbed_draws(30, seed=5))
             + failing[3:])
    statuses = assert_batch_equals_alone_and_python(engines, draws)
    assert statuses.get("ok", 0) > 10 and statuses.get("diverged", 0) >= 1 and statuses.get("fmu-error", 0) >= 2, statuses


def test_a_reused_block_gives_each_batch_the_rows_of_its_runs_alone(engines) -> None:
    """run_batch(reuse=True) writes its rows where the previous such call wrote (a sweep worker's
    batches): each call's rows are still those of its runs alone, a shorter batch in the same block."""
    sim, native = engines
    first = [_variant(**{"plant.Ix": 0.03 + 0.004 * i}) for i in range(5)]
    first.insert(2, _variant(**{"bounds.max_abs_angle": 0.01, "initial.phi": 0.02}))  # diverged
    second = [_variant(**{"plant.Iy": 0.05 + 0.003 * i, "initial.theta": 0.05}) for i in range(3)]
    base = None
    for part in (first, second):
        batch = native.run_batch(part, reuse=True)
        for sc, (data, status, message, _) in zip(part, batch):
            alone, st_alone, msg_alone = native.run(sc)
            assert (status, message) == (st_alone, msg_alone), sc.name
            assert np.array_equal(data, alone, equal_nan=True), sc.name
        if base is None:
            base = batch[0][0]
        elif batch[0][1] == "ok":
            assert np.shares_memory(batch[0][0], base)  # the first call's block, written again


@pytest.mark.slow
def test_a_thousand_draws_in_batches_equal_each_run_alone_and_the_python_engine(engines) -> None:
    """The slow sibling: every run of the shipped sweeps plus perturbations, 1,000 in batches of 50."""
    draws = list(sweep_draws()) + list(perturbed_draws(400, seed=2))
    draws = draws[:1000]
    total: dict[str, int] = {}
    for i in range(0, len(draws), 50):
        for k, v in assert_batch_equals_alone_and_python(engines, draws[i:i + 50]).items():
            total[k] = total.get(k, 0) + v
    assert total.get("ok", 0) > 500, total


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


@pytest.mark.parametrize("changes, message", [
    ({"sensors.angle_quantization": 1e-310}, "OverflowError: cannot convert float infinity to integer (t = "),
    ({"sensors.gyro": True, "sensors.angle_bias": 1.7e308, "sensors.angle_noise": 1e307},
     "ValueError: math domain error (t = "),
    ({"sensors.angle_bias": 1.7e308, "sensors.angle_noise": 1e307}, "NonFiniteInputError: "),
], ids=["round-overflow", "gyro-domain", "non-finite-measurement"])
def test_a_sensor_error_is_reported_as_by_the_python_engine(engines, changes, message) -> None:
    """What trirotor.sim.sensors (round() of an infinite quotient, math.sin of an infinite angle) or the
    controller (an infinite measurement) raises, with the time; the rows before it kept."""
    sc = _variant(**changes)
    assert assert_same_run(engines, sc)[0] == "controller-error"
    data, _, got = engines[1].run(sc)
    assert got.startswith(message), got
    if "quantization" in str(changes):  # |phi| / 1e-310 overflows once |phi| > 0.018 rad: mid-run
        assert 0 < len(data) < sc.n_samples + 1


@pytest.mark.parametrize("changes", [
    {"sensors.rate_noise": 0.01, "sensors.gyro": True, "sensors.delay": 2},
    {"actuation": {"allocation": "tail_servo", "f_min": 0.5, "f_max": 8.0}},
    {"actuation": {"allocation": "tail_servo"}, "sensors.angle_noise": 0.001, "plant.tau_motor": 0.01},
], ids=["sensors", "tail-servo", "all-three"])
def test_a_history_dependent_controller_error_with_the_new_features(engines, changes) -> None:
    """The overflowing torque (a controller failure whose words the Python controller's history
    decides): replayed through the measured inputs and the tail-servo allocation."""
    sc = _variant(**changes, **{"initial.phi_dot": 1e160, "initial.theta_dot": 1e160, "bounds.max_abs_rate": 1e300})
    assert assert_same_run(engines, sc)[0] == "controller-error"
    assert engines[1].run(sc)[2].startswith("NonFiniteOutputError: ")


def test_an_fmu_error_with_actuator_lags_keeps_the_applied_columns(engines) -> None:
    sc = _variant(**{"plant.pitch_limit": 0.05, "reference.theta.amplitude": 0.2, "plant.tau_motor": 0.02,
                     "plant.tau_servo": 0.01, "actuation": {"allocation": "tail_servo"}, "sensors.delay": 1})
    status, _ = assert_same_run(engines, sc)
    assert status == "fmu-error"
    assert engines[1].columns == COLUMNS + MEASURED_COLUMNS + APPLIED_COLUMNS + ("alpha",)


def test_quantization_rounds_half_to_even_and_records_positive_zeros(engines) -> None:
    """Angles on exact half steps: round() goes to the even neighbour (0.5 -> 0, 1.5 -> 2) and a
    zero is Python's int 0, so -0.125 quantizes to +0.0, not -0.0."""
    sc = _variant(**{"initial.phi": 0.125, "initial.theta": 0.375, "initial.psi": -0.125,
                     "sensors.angle_quantization": 0.25, "duration": 0.05})
    assert_same_run(engines, sc)
    data = engines[1].run(sc)[0]
    meas = data[0, len(COLUMNS):len(COLUMNS) + 3]
    assert meas.tolist() == [0.0, 0.5, 0.0] and not np.signbit(meas).any()


def test_the_columns_are_the_python_masters(engines) -> None:
    """COLUMNS, then the measured state, the applied actuator values and the commanded tilt."""
    sc = _variant(**{"sensors.delay": 1, "plant.tau_motor": 0.01, "actuation": {"allocation": "tail_servo"},
                     "duration": 0.05})
    assert native_columns(sc) == COLUMNS + MEASURED_COLUMNS + APPLIED_COLUMNS + ("alpha",)
    assert native_columns(_variant()) == COLUMNS
    assert_same_run(engines, sc)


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
    assert unsupported(_variant(**{"sensors.angle_noise": 0.001, "sensors.gyro": True})) is None
    assert unsupported(_variant(**{"actuation.allocation": "tail_servo"})) is None
    assert unsupported(_variant(**{"plant.tau_motor": 0.02, "plant.alpha_rate_max": 3.0,
                                   "plant.tau_servo": 0.01})) is None
    assert unsupported(_variant(**{"sensors.seed": 3})) is None  # ideal sensors, explicitly
    with pytest.raises(ScenarioError, match="nominal geometry"):  # refused at load, for both engines
        _variant(**{"actuation": {"allocation": "tail_servo"}, "controller": {"type": "none"}})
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


def test_run_refuses_what_it_cannot_run(engines) -> None:
    plugin = load_scenario(ROOT / "examples" / "pd_controller" / "pd_tracking.toml")
    with pytest.raises(NativeUnsupported, match="Python plugin controller"):
        engines[1].run(plugin)
    assert math.isfinite(engines[1].run(load_scenario(SCENARIOS[0]))[0][-1, 0])  # still usable


def test_evaluate_records_the_native_columns() -> None:
    """engine = 'auto' on a scenario with sensors, actuator lags and the tail servo: the same
    columns and rows as the Python master through trirotor.analysis.evaluate."""
    from trirotor.analysis.evaluate import simulate

    sc = _variant(**{"sensors.rate_noise": 0.01, "plant.tau_motor": 0.01, "actuation": {"allocation": "tail_servo"},
                     "solver.engine": "auto"})
    with Simulator() as sim:
        native = simulate(sim, sc)
        python = simulate(sim, sc.model_copy(update={"solver": sc.solver.model_copy(update={"engine": "python"})}))
    assert native.engine == "native"
    assert native.columns == python.columns
    assert np.array_equal(native.data, python.data, equal_nan=True)


def test_the_noise_is_reused_only_for_the_same_seed_length_and_deviations(engines) -> None:
    """The engine keeps the last run's noise (a sweep's runs share it); any change draws it anew."""
    base = {"sensors.rate_noise": 0.01, "sensors.seed": 4, "duration": 0.3}
    for changes in ({}, {"sensors.rate_noise": 0.02}, {"sensors.seed": 5}, {"duration": 0.4},
                    {"sensors.angle_noise": 0.001}, {}):
        assert_same_run(engines, _variant(**{**base, **changes}))


def test_a_configuration_failure_gives_no_rows_and_no_alpha_column(engines) -> None:
    """The FMU refuses to initialise (theta beyond the pitch limit): fmu-error before the loop, no
    rows, and no alpha column (the master's actuation, which records it, is made after)."""
    sc = _variant(**{"plant.pitch_limit": 0.01, "initial.theta": 0.3, "actuation": {"allocation": "tail_servo"},
                     "sensors.delay": 1, "plant.tau_motor": 0.01})
    assert assert_same_run(engines, sc)[0] == "fmu-error"
    data, _, message = engines[1].run(sc)
    assert message.startswith("fmi2ExitInitializationMode returned fmi2Error (3)")
    assert data.shape == (0, len(COLUMNS) + 10) and engines[1].columns == COLUMNS + MEASURED_COLUMNS + APPLIED_COLUMNS
