"""Exact partial derivatives of both FMUs, every interface: fmi2/fmi3GetDirectionalDerivative and
fmi3GetAdjointDerivative against central finite differences at 100 random states and inputs in every
state and input direction (the actuator states included, with the ideal actuators and with every
limit and lag on), in the actuator parameters' directions, the adjoint against the directional
derivative, the sparsity against the ModelStructure (Initialization Mode for the InitialUnknowns), and
hostile calls."""

from __future__ import annotations

import ctypes
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi2 import fmi2EventInfo

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fmu_helpers as H  # noqa: E402
from fmu_helpers import ERROR, OK, VR  # noqa: E402

UNKNOWNS = H.ALL_DERIVATIVES + H.ALL_OUTPUTS
KNOWNS = H.STATES + H.INPUTS  # CS: the actuator states start at the clipped commands, not set directly
KNOWNS_ME = H.ALL_STATES + H.INPUTS
POINTS = 100
EPS = 1e-6
#: Every limit and lag on; the random commands and actuator states are often clipped / rate limited.
ACTUATED = {"f_min": -1.0, "f_max": 2.0, "tau_motor": 0.03, "alpha_min": -0.5, "alpha_max": 1.0,
            "alpha_rate_max": 3.0, "tau_servo": 0.05}
ACTUATORS = {"ideal": {}, "actuated": ACTUATED}


def _near_a_kink(x: np.ndarray, u: np.ndarray, act: dict, margin: float = 1e-4) -> bool:
    """A clamp within `margin` of its bound: central differences straddle the kink there."""
    if not act:
        return False
    lo = np.array([act["f_min"]] * 3 + [act["alpha_min"]])
    hi = np.array([act["f_max"]] * 3 + [act["alpha_max"]])
    cmd = u[:4]
    if np.any(np.abs(cmd - lo) < margin) or np.any(np.abs(cmd - hi) < margin):
        return True
    r = (np.clip(cmd[3], lo[3], hi[3]) - x[9]) / act["tau_servo"]
    return abs(abs(r) - act["alpha_rate_max"]) < margin / act["tau_servo"]


def random_point(rng: np.random.Generator, act: dict | None = None) -> tuple[list[float], list[float]]:
    """Attitude states, actuator states and inputs; with `act`, away from the clamps' kinks."""
    while True:
        x = rng.uniform(-1.0, 1.0, 10) * np.array([3.0, 1.3, 3.0, 2.0, 2.0, 2.0, 3, 3, 3, 1.5])  # |theta| < 1.3
        u = rng.uniform(-1.0, 1.0, 10) * np.array([3, 3, 3, 1.5, 0.3, 0.3, 0.3, 2, 2, 2])
        if not _near_a_kink(x, u, act or {}):
            return x.tolist(), u.tolist()


class Evaluator:
    """Values of the unknowns at (x, u) on one instance: ME sets all ten states, CS restarts from the
    six attitude states (its actuator states are the clipped default commands). `act`: the actuator
    parameters, set before every initialization (ME: `params` may add more and re-initializes)."""

    def __init__(self, inst, act: dict | None = None) -> None:
        self.inst, self.act = inst, act or {}

    def at(self, x: list[float], u: list[float], params: dict | None = None) -> None:
        inst = self.inst
        if inst.interface == "me" and params is None:
            assert inst.set_states(x if len(x) == H.NX else x[:6]) == OK
        else:
            assert inst.call(f"{inst.version}Reset") == OK
            assert inst.set_real(H.STATES, x[:6]) == OK
            assert inst.set(**{**self.act, **(params or {})}) == OK, inst.callbacks.text()
            inst.start()
            if inst.interface == "me":
                assert inst.set_states(x) == OK
        assert inst.set_real(H.INPUTS, u) == OK, inst.callbacks.text()

    def values(self, x: list[float], u: list[float], params: dict | None = None) -> np.ndarray:
        self.at(x, u, params)
        status, y = self.inst.get_real(UNKNOWNS)
        assert status == OK
        return np.array(y)


@pytest.mark.parametrize("actuators", ACTUATORS)
@pytest.mark.parametrize("version,interface", H.COMBINATIONS)
def test_directional_derivatives_match_central_differences(version, interface, actuators, record_property):
    rng = np.random.default_rng(20240610)
    act = ACTUATORS[actuators]
    knowns = KNOWNS_ME if interface == "me" else KNOWNS
    nx = H.NX if interface == "me" else 6
    worst = 0.0
    with H.make_instance(version, interface, "jacobian") as inst:
        inst.set(**act)
        inst.start()
        ev = Evaluator(inst, act)
        for _ in range(POINTS):
            x, u = random_point(rng, act)
            x = x[:nx]
            z = np.array(x + u)
            for j, known in enumerate(knowns):
                ev.at(x, u)
                status, exact = inst.directional(UNKNOWNS, [known], [1.0])
                assert status == OK, inst.callbacks.text()
                zp, zm = z.copy(), z.copy()
                zp[j] += EPS
                zm[j] -= EPS
                fd = (ev.values(list(zp[:nx]), list(zp[nx:])) - ev.values(list(zm[:nx]), list(zm[nx:]))) / (2 * EPS)
                err = np.abs(np.array(exact) - fd) / np.maximum(np.abs(fd), 1.0)
                worst = max(worst, float(err.max()))
                assert np.all(err < 1e-6), (version, interface, H.NAMES[known], x, u)
    record_property("max_relative_error_vs_central_differences", worst)


@pytest.mark.parametrize("version,interface", H.COMBINATIONS)
def test_derivatives_in_the_actuator_parameters_match_central_differences(version, interface, record_property):
    """d/d(f_min .. tau_servo) at points where the limits act: each perturbation re-initializes."""
    rng = np.random.default_rng(5)
    worst, nonzero = 0.0, set()
    with H.make_instance(version, interface, "params") as inst:
        inst.start()
        for k in range(30):
            # every other point: a fast servo rate, so that the servo's range acts where the rate limit does not
            act = {**ACTUATED, "alpha_rate_max": 40.0 if k % 2 else ACTUATED["alpha_rate_max"]}
            ev = Evaluator(inst, act)
            x, u = random_point(rng, act)
            for name in (H.NAMES[vr] for vr in H.ACTUATOR_PARAM_VRS):
                ev.at(x, u, {})
                status, exact = inst.directional(UNKNOWNS, [H.VR[name]], [1.0])
                assert status == OK, inst.callbacks.text()
                step = EPS * max(1.0, abs(act[name]))
                fd = (ev.values(x, u, {name: act[name] + step})
                      - ev.values(x, u, {name: act[name] - step})) / (2 * step)
                err = np.abs(np.array(exact) - fd) / np.maximum(np.abs(fd), 1.0)
                worst = max(worst, float(err.max()))
                assert np.all(err < 1e-6), (version, interface, name, x, u)
                if np.any(np.array(exact) != 0.0):
                    nonzero.add(name)
    record_property("max_relative_error_vs_central_differences", worst)
    assert nonzero == {H.NAMES[vr] for vr in H.ACTUATOR_PARAM_VRS}  # every parameter acted somewhere


@pytest.mark.parametrize("interface", H.INTERFACES)
def test_adjoint_is_the_transpose_of_the_directional_derivative(interface):
    rng = np.random.default_rng(7)
    with H.make_instance("fmi3", interface, "adjoint") as inst:
        inst.start()
        ev = Evaluator(inst)
        for _ in range(20):
            x, u = random_point(rng)
            ev.at(x, u)
            J = np.array([inst.directional(UNKNOWNS, [k], [1.0])[1] for k in KNOWNS]).T  # unknowns x knowns
            seed = rng.normal(size=len(UNKNOWNS))
            status, adj = inst.adjoint(UNKNOWNS, KNOWNS, seed.tolist())
            assert status == OK
            np.testing.assert_allclose(adj, seed @ J, rtol=1e-13, atol=1e-13)
            # a directional derivative with a full seed is J @ seed
            seed_k = rng.normal(size=len(KNOWNS))
            status, dd = inst.directional(UNKNOWNS, KNOWNS, seed_k.tolist())
            np.testing.assert_allclose(dd, J @ seed_k, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("version", H.VERSIONS)
def test_fmi3_and_fmi2_jacobians_are_identical(version):
    """Same core, same numbers: the FMI 3.0 Jacobian equals the FMI 2.0 one bit for bit."""
    rng = np.random.default_rng(3)
    with H.make_instance("fmi2", "me", "a") as a, H.make_instance("fmi3", "me", "b") as b:
        a.start()
        b.start()
        for _ in range(10):
            x, u = random_point(rng)
            for inst in (a, b):
                Evaluator(inst).at(x, u)
            assert a.directional(UNKNOWNS, KNOWNS, [1.0] * 16) == b.directional(UNKNOWNS, KNOWNS, [1.0] * 16)


def _enter_initialization(inst) -> None:
    if inst.version == "fmi2":
        assert inst.call("fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0) == OK
        assert inst.call("fmi2EnterInitializationMode") == OK
    else:
        assert inst.call("fmi3EnterInitializationMode", False, 0.0, 0.0, False, 0.0) == OK


def _leave_initialization(inst) -> None:
    """ExitInitializationMode, the (empty) event iteration and Continuous-Time Mode."""
    assert inst.call(f"{inst.version}ExitInitializationMode") == OK, inst.callbacks.text()
    if inst.version == "fmi2":
        assert inst.call("fmi2NewDiscreteStates", ctypes.byref(fmi2EventInfo())) == OK
    else:
        flags = [ctypes.c_bool() for _ in range(5)]
        assert inst.call("fmi3UpdateDiscreteStates", *map(ctypes.byref, flags), ctypes.byref(ctypes.c_double())) == OK
    assert inst.call(f"{inst.version}EnterContinuousTimeMode") == OK


@pytest.mark.parametrize("version", H.VERSIONS)
def test_model_structure_is_the_jacobians_sparsity(version):
    """An output or derivative depends on a known exactly when the declared dependencies say so:
    Outputs/Derivatives over the states and inputs in Continuous-Time Mode, InitialUnknowns over the
    states' start values, the inputs and the parameters in Initialization Mode (where the actuator
    states are functions of their commands; pitch_limit is declared for the singularity although it
    enters no value). The union over the ideal and the actuated configuration, at random points."""
    md = read_model_description(str(H.built_fmu(version)))
    declared = {u.variable.valueReference: {d.valueReference for d in u.dependencies}
                for u in [*md.outputs, *md.derivatives]}
    initial = {u.variable.valueReference: {d.valueReference for d in u.dependencies} for u in md.initialUnknowns}
    initial_knowns = H.STATES + H.INPUTS + H.PARAM_VRS + H.ACTUATOR_PARAM_VRS + H.INITIAL_STATE_PARAM_VRS
    rng = np.random.default_rng(11)
    seen: dict[int, set[int]] = {vr: set() for vr in declared}
    seen_initial: dict[int, set[int]] = {vr: set() for vr in initial}
    with H.make_instance(version, "me", "sparsity") as inst:
        for act in ACTUATORS.values():
            for _ in range(60 if act else 10):  # enough draws for every clipped / unclipped combination
                x, u = random_point(rng, act)
                assert inst.call(f"{version}Reset") == OK
                assert inst.set_real(H.STATES, x[:6]) == OK
                assert inst.set(**act) == OK
                assert inst.set_real(H.INPUTS, u) == OK
                _enter_initialization(inst)
                for known in initial_knowns:
                    status, col = inst.directional(list(initial), [known], [1.0])
                    assert status == OK, inst.callbacks.text()
                    seen_initial_add = {vr for vr, value in zip(initial, col) if value != 0.0}
                    for vr in seen_initial_add:
                        seen_initial[vr].add(known)
                _leave_initialization(inst)
                Evaluator(inst, act).at(x, u)  # Continuous-Time Mode at the same point
                for known in KNOWNS_ME:
                    status, col = inst.directional(list(declared), [known], [1.0])
                    assert status == OK, inst.callbacks.text()
                    for vr, value in zip(declared, col):
                        if value != 0.0:
                            seen[vr].add(known)
    assert seen == declared
    for vr, deps in initial.items():
        assert seen_initial[vr] == deps - {VR["pitch_limit"]}, H.NAMES[vr]


@pytest.mark.parametrize("version", H.VERSIONS)
def test_actuator_states_are_unknowns_in_initialization_mode_only(version):
    """In Initialization Mode an actuator state is calculated (the clipped command): an unknown, not a
    known; afterwards it is a state: a known, and (not being an output) no unknown."""
    with H.make_instance(version, "me", "init", logging_on=True) as inst:
        inst.set(f_max=1.0, f1=2.0, f2=0.5)
        _enter_initialization(inst)
        status, d = inst.directional([VR["f1_motor"], VR["f2_motor"]], [VR["f1"], VR["f2"], VR["f_max"]],
                                     [1.0, 10.0, 100.0])
        assert (status, d) == (OK, [100.0, 10.0])  # f1 clipped at f_max, f2 inside
        assert inst.directional([VR["p"]], [VR["f1_motor"]], [1.0])[0] == ERROR
        assert "calculated in Initialization Mode" in inst.last_error()
    with H.make_instance(version, "me", "ct", logging_on=True) as inst:
        inst.start()
        assert inst.directional([VR["f1_applied"]], [VR["f1_motor"]], [1.0]) == (OK, [0.0])  # no lag
        assert inst.directional([VR["f1_motor"]], [VR["f1"]], [1.0])[0] == ERROR
        assert "Initialization Mode only" in inst.last_error()


# -- hostile calls -----------------------------------------------------------------------------------

@pytest.mark.parametrize("version,interface", H.COMBINATIONS)
@pytest.mark.parametrize("unknowns,knowns,fragment", [
    ([VR["f1"]], [VR["phi"]], "is not an output or a state derivative"),
    ([VR["Ix"]], [VR["phi"]], "is not an output or a state derivative"),
    ([99], [VR["phi"]], "unknowns[0] = 99"),
    ([VR["p"]], [VR["der(phi)"]], "is not a state, an input or a parameter"),
    ([VR["p"]], [VR["tau_phi"]], "is not a state, an input or a parameter"),
    ([VR["p"]], [VR["time"]], "is not a state, an input or a parameter"),
])
def test_bad_value_references_are_refused(version, interface, unknowns, knowns, fragment):
    with H.make_instance(version, interface, "bad", logging_on=True) as inst:
        inst.start()
        assert inst.directional(unknowns, knowns, [1.0])[0] == ERROR
        assert fragment in inst.last_error()
        assert inst.call(f"{version}Reset") == OK


@pytest.mark.parametrize("version", H.VERSIONS)
def test_null_arguments_and_non_finite_seeds(version):
    with H.make_instance(version, "me", "null", logging_on=True) as inst:
        inst.start()
        one = (ctypes.c_uint * 1)(VR["der(phi_dot)"])
        val = (ctypes.c_double * 1)(1.0)
        nan = (ctypes.c_double * 1)(float("nan"))
        cases = {
            "unknowns": (None, 1, one, 1, val, val),
            "knowns": (one, 1, None, 1, val, val),
            "seed": (one, 1, one, 1, None, val),
            "sensitivity": (one, 1, one, 1, val, None),
        }
        for name, args in cases.items():
            if version == "fmi3":
                u, nu, k, nk, s, out = args
                args = (u, nu, k, nk, s, 1, out, 1)
            assert inst.call(f"{version}GetDirectionalDerivative", *args) == ERROR
            assert "NULL" in inst.last_error() and name in inst.last_error()
            assert inst.call(f"{version}Reset") == OK
            inst.start()
        status, _ = inst.directional([VR["der(phi_dot)"]], [VR["phi"]], [float("nan")])
        assert status == ERROR and "seed[0]" in inst.last_error() and nan


@pytest.mark.parametrize("function", ["fmi3GetDirectionalDerivative", "fmi3GetAdjointDerivative"])
def test_fmi3_sizes_must_count_the_scalars(function):
    with H.make_instance("fmi3", "cs", "sizes") as inst:
        inst.start()
        two = (ctypes.c_uint * 2)(VR["p"], VR["q"])
        one = (ctypes.c_uint * 1)(VR["phi"])
        buf = (ctypes.c_double * 4)(1.0, 1.0, 1.0, 1.0)
        # directional: nSeed = nKnowns (1), nSensitivity = nUnknowns (2); adjoint: the other way round
        good = (1, 2) if function.endswith("DirectionalDerivative") else (2, 1)
        assert inst.call(function, two, 2, one, 1, buf, good[0] + 1, buf, good[1]) == ERROR
        assert "nSeed" in inst.last_error()
        inst.call("fmi3Reset")
        inst.start()
        assert inst.call(function, two, 2, one, 1, buf, good[0], buf, good[1] + 1) == ERROR
        assert "nSensitivity" in inst.last_error()
        inst.call("fmi3Reset")
        inst.start()
        assert inst.call(function, two, 2, one, 1, buf, good[0], buf, good[1]) == OK


@pytest.mark.parametrize("version,interface", H.COMBINATIONS)
def test_illegal_modes_and_the_singularity(version, interface):
    with H.make_instance(version, interface, "modes", logging_on=True) as inst:
        # Instantiated: not yet allowed
        assert inst.directional([VR["p"]], [VR["phi"]], [1.0])[0] == ERROR
        assert "Illegal call sequence" in inst.last_error()
        inst.call(f"{version}Reset")
        inst.set(theta=1.0, pitch_limit=1.2)
        inst.start()
        assert inst.directional([VR["p"]], [VR["theta"]], [1.0])[0] == OK
        if interface == "me":  # at the limit: the derivatives' sensitivities are refused, outputs are not
            inst.set_states([0.0, 1.2, 0.0, 0.0, 0.0, 0.0])
            assert inst.directional([VR["q"]], [VR["theta"]], [1.0])[0] == OK
            assert inst.directional([VR["der(phi_dot)"]], [VR["theta"]], [1.0])[0] == ERROR
            assert "singular" in inst.last_error()
