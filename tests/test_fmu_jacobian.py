"""Exact partial derivatives of both FMUs, every interface: fmi2/fmi3GetDirectionalDerivative and
fmi3GetAdjointDerivative against central finite differences at 100 random states and inputs in every
state and input direction, the adjoint against the directional derivative, the sparsity against the
ModelStructure, and hostile calls."""

from __future__ import annotations

import ctypes
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fmu_helpers as H  # noqa: E402
from fmu_helpers import ERROR, OK, VR  # noqa: E402

UNKNOWNS = H.DERIVATIVES + H.OUTPUTS
KNOWNS = H.STATES + H.INPUTS
POINTS = 100
EPS = 1e-6


def random_point(rng: np.random.Generator) -> tuple[list[float], list[float]]:
    x = rng.uniform(-1.0, 1.0, 6) * np.array([3.0, 1.3, 3.0, 2.0, 2.0, 2.0])  # |theta| < 1.3 < pitch_limit
    u = rng.uniform(-1.0, 1.0, 10) * np.array([3, 3, 3, 1.5, 0.3, 0.3, 0.3, 2, 2, 2])
    return x.tolist(), u.tolist()


class Evaluator:
    """Values of the unknowns at (x, u) on one instance: ME sets the states, CS restarts from them."""

    def __init__(self, inst) -> None:
        self.inst = inst

    def at(self, x: list[float], u: list[float]) -> None:
        inst = self.inst
        if inst.interface == "me":
            assert inst.set_states(x) == OK
        else:
            assert inst.call(f"{inst.version}Reset") == OK
            assert inst.set_real(H.STATES, x) == OK
            inst.start()
        assert inst.set_real(H.INPUTS, u) == OK, inst.callbacks.text()

    def values(self, x: list[float], u: list[float]) -> np.ndarray:
        self.at(x, u)
        status, y = self.inst.get_real(UNKNOWNS)
        assert status == OK
        return np.array(y)


@pytest.mark.parametrize("version,interface", H.COMBINATIONS)
def test_directional_derivatives_match_central_differences(version, interface, record_property):
    rng = np.random.default_rng(20240610)
    worst = 0.0
    with H.make_instance(version, interface, "jacobian") as inst:
        inst.start()
        ev = Evaluator(inst)
        for _ in range(POINTS):
            x, u = random_point(rng)
            z = np.array(x + u)
            for j, known in enumerate(KNOWNS):
                ev.at(x, u)
                status, exact = inst.directional(UNKNOWNS, [known], [1.0])
                assert status == OK, inst.callbacks.text()
                zp, zm = z.copy(), z.copy()
                zp[j] += EPS
                zm[j] -= EPS
                fd = (ev.values(list(zp[:6]), list(zp[6:])) - ev.values(list(zm[:6]), list(zm[6:]))) / (2 * EPS)
                err = np.abs(np.array(exact) - fd) / np.maximum(np.abs(fd), 1.0)
                worst = max(worst, float(err.max()))
                assert np.all(err < 1e-6), (version, interface, H.NAMES[known], x, u)
    record_property("max_relative_error_vs_central_differences", worst)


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


@pytest.mark.parametrize("version", H.VERSIONS)
def test_model_structure_is_the_jacobians_sparsity(version):
    """An output or derivative depends on a known exactly when the declared dependencies say so
    (Outputs/Derivatives over states and inputs; InitialUnknowns also over the parameters, where
    pitch_limit is declared for the singularity although it enters no value)."""
    md = read_model_description(str(H.built_fmu(version)))
    declared = {u.variable.valueReference: {d.valueReference for d in u.dependencies}
                for u in [*md.outputs, *md.derivatives]}
    initial = {u.variable.valueReference: {d.valueReference for d in u.dependencies} for u in md.initialUnknowns}
    rng = np.random.default_rng(11)
    seen: dict[int, set[int]] = {vr: set() for vr in declared}
    seen_initial: dict[int, set[int]] = {vr: set() for vr in initial}
    with H.make_instance(version, "me", "sparsity") as inst:
        inst.start()
        for _ in range(10):
            x, u = random_point(rng)
            Evaluator(inst).at(x, u)
            for known in KNOWNS + H.PARAM_VRS:
                status, col = inst.directional(list(declared), [known], [1.0])
                assert status == OK
                for vr, value in zip(declared, col):
                    if value != 0.0:
                        (seen[vr] if known in KNOWNS else seen_initial.setdefault(vr, set())).add(known)
                        if vr in initial:
                            seen_initial[vr].add(known)
    assert seen == declared
    for vr, deps in initial.items():
        assert seen_initial[vr] == deps - {VR["pitch_limit"]}, H.NAMES[vr]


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
