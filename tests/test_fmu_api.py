"""FMI 2.0 behaviour of TriRotorAttitude: call sequence, argument checks, logging, reset,
independent instances and FMU state."""

from __future__ import annotations

import ctypes
import math
import sys
from pathlib import Path

import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2EventInfo

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fmu_helpers as H  # noqa: E402
from fmu_helpers import ERROR, OK, VR, WARNING  # noqa: E402

NULL = None
NAN, INF = float("nan"), float("inf")


@pytest.fixture
def inst():
    with H.Instance("unit") as i:
        yield i


@pytest.fixture
def ct(inst):
    """An instance in Continuous-Time Mode."""
    inst.to_continuous_time()
    return inst


def last_error(inst: H.Instance) -> str:
    errors = [r for r in inst.callbacks.records if r[2] == ERROR]
    assert errors, "no error was logged"
    return errors[-1][4]


# -- call sequence -----------------------------------------------------------------------------

def _x():
    return (ctypes.c_double * H.NX)()


CALLS = {
    "fmi2SetupExperiment": lambda i: i.call("fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0),
    "fmi2EnterInitializationMode": lambda i: i.call("fmi2EnterInitializationMode"),
    "fmi2ExitInitializationMode": lambda i: i.call("fmi2ExitInitializationMode"),
    "fmi2EnterEventMode": lambda i: i.call("fmi2EnterEventMode"),
    "fmi2NewDiscreteStates": lambda i: i.call("fmi2NewDiscreteStates", ctypes.byref(fmi2EventInfo())),
    "fmi2EnterContinuousTimeMode": lambda i: i.call("fmi2EnterContinuousTimeMode"),
    "fmi2CompletedIntegratorStep": lambda i: i.call(
        "fmi2CompletedIntegratorStep", 1, ctypes.byref(ctypes.c_int()), ctypes.byref(ctypes.c_int())),
    "fmi2SetTime": lambda i: i.call("fmi2SetTime", 0.5),
    "fmi2SetContinuousStates": lambda i: i.call("fmi2SetContinuousStates", _x(), H.NX),
    "fmi2GetDerivatives": lambda i: i.call("fmi2GetDerivatives", _x(), H.NX),
    "fmi2GetContinuousStates": lambda i: i.call("fmi2GetContinuousStates", _x(), H.NX),
    "fmi2GetReal": lambda i: i.get_real([0])[0],
    "fmi2SetReal": lambda i: i.set_real([VR["f1"]], [1.0]),
    "fmi2Terminate": lambda i: i.call("fmi2Terminate"),
}


def _instantiated(i):
    pass


def _initialization(i):
    assert i.call("fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0) == OK
    assert i.call("fmi2EnterInitializationMode") == OK


def _event(i):
    i.initialize()


def _continuous(i):
    i.to_continuous_time()


def _terminated(i):
    i.to_continuous_time()
    assert i.call("fmi2Terminate") == OK


MODES = {"Instantiated": _instantiated, "Initialization Mode": _initialization,
         "Event Mode": _event, "Continuous-Time Mode": _continuous, "Terminated": _terminated}

# (mode, function) pairs the FMI 2.0 state machine forbids
ILLEGAL = [
    ("Instantiated", "fmi2ExitInitializationMode"), ("Instantiated", "fmi2EnterEventMode"),
    ("Instantiated", "fmi2NewDiscreteStates"), ("Instantiated", "fmi2SetTime"),
    ("Instantiated", "fmi2SetContinuousStates"), ("Instantiated", "fmi2GetDerivatives"),
    ("Instantiated", "fmi2GetReal"), ("Instantiated", "fmi2Terminate"),
    ("Instantiated", "fmi2CompletedIntegratorStep"),
    ("Initialization Mode", "fmi2SetupExperiment"), ("Initialization Mode", "fmi2EnterInitializationMode"),
    ("Initialization Mode", "fmi2SetContinuousStates"), ("Initialization Mode", "fmi2EnterEventMode"),
    ("Initialization Mode", "fmi2SetTime"), ("Initialization Mode", "fmi2Terminate"),
    ("Event Mode", "fmi2SetContinuousStates"), ("Event Mode", "fmi2CompletedIntegratorStep"),
    ("Event Mode", "fmi2ExitInitializationMode"), ("Event Mode", "fmi2SetupExperiment"),
    ("Continuous-Time Mode", "fmi2NewDiscreteStates"), ("Continuous-Time Mode", "fmi2EnterContinuousTimeMode"),
    ("Continuous-Time Mode", "fmi2EnterInitializationMode"),
    ("Terminated", "fmi2SetReal"), ("Terminated", "fmi2SetTime"), ("Terminated", "fmi2EnterEventMode"),
    ("Terminated", "fmi2SetContinuousStates"), ("Terminated", "fmi2Terminate"),
]

LEGAL = [
    ("Instantiated", "fmi2SetupExperiment"), ("Instantiated", "fmi2SetReal"),
    ("Initialization Mode", "fmi2GetReal"), ("Initialization Mode", "fmi2ExitInitializationMode"),
    ("Initialization Mode", "fmi2GetContinuousStates"),
    ("Event Mode", "fmi2SetTime"), ("Event Mode", "fmi2GetDerivatives"), ("Event Mode", "fmi2EnterEventMode"),
    ("Event Mode", "fmi2NewDiscreteStates"), ("Event Mode", "fmi2EnterContinuousTimeMode"),
    ("Continuous-Time Mode", "fmi2SetTime"), ("Continuous-Time Mode", "fmi2SetContinuousStates"),
    ("Continuous-Time Mode", "fmi2CompletedIntegratorStep"), ("Continuous-Time Mode", "fmi2EnterEventMode"),
    ("Continuous-Time Mode", "fmi2SetReal"), ("Continuous-Time Mode", "fmi2Terminate"),
    ("Terminated", "fmi2GetReal"), ("Terminated", "fmi2GetContinuousStates"),
]


@pytest.mark.parametrize("mode,function", ILLEGAL, ids=[f"{m}-{f}" for m, f in ILLEGAL])
def test_illegal_call_sequence(inst, mode, function):
    MODES[mode](inst)
    assert CALLS[function](inst) == ERROR
    message = last_error(inst)
    assert "Illegal call sequence" in message and function in message and mode in message
    # an error puts the instance into the Error state: only getters, reset and free remain
    assert inst.call("fmi2EnterEventMode") == ERROR
    assert inst.get_real([VR["phi"]])[0] == OK
    assert inst.call("fmi2Reset") == OK
    inst.to_continuous_time()  # usable again


@pytest.mark.parametrize("mode,function", LEGAL, ids=[f"{m}-{f}" for m, f in LEGAL])
def test_legal_call_sequence(inst, mode, function):
    MODES[mode](inst)
    assert CALLS[function](inst) == OK, inst.callbacks.text()


def test_fmpy_raises_FMICallException_for_errors(inst):
    with pytest.raises(FMICallException) as info:
        inst.model.exitInitializationMode()
    assert info.value.status == ERROR and info.value.function == "fmi2ExitInitializationMode"


def test_version_and_platform(inst):
    assert inst.model.getVersion() == "2.0"
    assert inst.model.getTypesPlatform() == "default"


# -- NULL pointers, counts, value references -------------------------------------------------------

def test_null_component_is_refused_without_crash():
    model = H.load()
    try:
        dll = model.dll
        assert dll.fmi2EnterInitializationMode(None) == ERROR
        assert dll.fmi2GetDerivatives(None, _x(), H.NX) == ERROR
        assert dll.fmi2SetReal(None, (ctypes.c_uint * 1)(0), 1, (ctypes.c_double * 1)(0.0)) == ERROR
        assert dll.fmi2Reset(None) == ERROR
        dll.fmi2FreeInstance(None)  # no-op
        cb = H.Callbacks()
        assert not dll.fmi2Instantiate(b"x", 0, H.GUID.encode(), None, None, 0, 0)  # no callbacks
        assert not dll.fmi2Instantiate(None, 0, H.GUID.encode(), None, ctypes.byref(cb.struct), 0, 0)
        assert not dll.fmi2Instantiate(b"", 0, H.GUID.encode(), None, ctypes.byref(cb.struct), 0, 0)
        assert len(cb.records) == 2 and all("instanceName" in m for m in cb.messages)
    finally:
        model.freeLibrary()


@pytest.mark.parametrize("call,fragment", [
    (lambda i: i.call("fmi2GetReal", None, 1, (ctypes.c_double * 1)()), "vr"),
    (lambda i: i.call("fmi2GetReal", (ctypes.c_uint * 1)(0), 1, None), "value"),
    (lambda i: i.call("fmi2SetReal", None, 1, (ctypes.c_double * 1)()), "vr"),
    (lambda i: i.call("fmi2SetReal", (ctypes.c_uint * 1)(12), 1, None), "value"),
    (lambda i: i.call("fmi2GetDerivatives", None, H.NX), "derivatives"),
    (lambda i: i.call("fmi2SetContinuousStates", None, H.NX), "x"),
    (lambda i: i.call("fmi2GetContinuousStates", None, H.NX), "x"),
    (lambda i: i.call("fmi2GetNominalsOfContinuousStates", None, H.NX), "x_nominal"),
    (lambda i: i.call("fmi2CompletedIntegratorStep", 1, None, ctypes.byref(ctypes.c_int())), "enterEventMode"),
    (lambda i: i.call("fmi2GetFMUstate", None), "FMUstate"),
    (lambda i: i.call("fmi2SetFMUstate", None), "FMUstate"),
    (lambda i: i.call("fmi2GetInteger", (ctypes.c_uint * 1)(0), 1, None), "value"),
])
def test_null_pointer_arguments(ct, call, fragment):
    assert call(ct) == ERROR
    message = last_error(ct)
    assert "NULL" in message and fragment in message


def test_null_eventinfo(inst):
    inst.initialize()
    assert inst.call("fmi2NewDiscreteStates", None) == ERROR
    assert "eventInfo" in last_error(inst)


def test_zero_length_calls_accept_null(ct):
    assert ct.call("fmi2GetReal", None, 0, None) == OK
    assert ct.call("fmi2SetReal", None, 0, None) == OK
    assert ct.call("fmi2GetEventIndicators", None, 0) == OK
    assert ct.call("fmi2GetInteger", None, 0, None) == OK


@pytest.mark.parametrize("function,n", [
    ("fmi2GetContinuousStates", 5), ("fmi2SetContinuousStates", 11), ("fmi2GetDerivatives", 0),
    ("fmi2GetNominalsOfContinuousStates", 3), ("fmi2GetEventIndicators", 1),
    ("fmi2SetContinuousStates", 6), ("fmi2GetDerivatives", 6),  # the attitude states alone are not enough
])
def test_wrong_counts(ct, function, n):
    buf = (ctypes.c_double * 12)()
    assert ct.call(function, buf, n) == ERROR
    assert f"= {n}" in last_error(ct)


def test_nominals(inst):
    buf = (ctypes.c_double * H.NX)()
    assert inst.call("fmi2GetNominalsOfContinuousStates", buf, H.NX) == OK
    assert list(buf) == [1.0] * H.NX


@pytest.mark.parametrize("vr", [62, 99, 2**32 - 1])
def test_unknown_value_reference(ct, vr):
    assert ct.get_real([0, vr])[0] == ERROR
    assert f"unknown value reference {vr}" in last_error(ct)
    ct.call("fmi2Reset")
    assert ct.set_real([vr], [1.0]) == ERROR
    assert f"unknown value reference {vr}" in last_error(ct)


def test_no_integer_boolean_string_variables(ct):
    vr = (ctypes.c_uint * 1)(0)
    assert ct.call("fmi2GetInteger", vr, 1, (ctypes.c_int * 1)()) == ERROR
    assert "no Integer variables" in last_error(ct)
    ct.call("fmi2Reset")
    assert ct.call("fmi2SetBoolean", vr, 1, (ctypes.c_int * 1)()) == ERROR
    assert "no Boolean variables" in last_error(ct)
    ct.call("fmi2Reset")
    ct.initialize()
    assert ct.call("fmi2GetString", vr, 1, (ctypes.c_char_p * 1)()) == ERROR


def test_directional_derivative_is_provided(ct):
    """d der(phi) / d phi_dot = 1 exactly (the full check against finite differences is in
    test_fmu_jacobian.py)."""
    status, value = ct.directional([VR["der(phi)"]], [VR["phi_dot"]], [1.0])
    assert status == OK and value == [1.0]


# -- values: non-finite, causality, parameters ---------------------------------------------------

@pytest.mark.parametrize("name", ["f1", "alpha", "tau_d_theta", "h_psi", "phi", "Ix", "pitch_limit"])
@pytest.mark.parametrize("bad", [NAN, INF, -INF])
def test_non_finite_set_real_is_refused(inst, name, bad):
    assert inst.set(**{name: bad}) == ERROR
    message = last_error(inst)
    assert name in message and "not a finite number" in message


def test_refused_set_real_changes_nothing(inst):
    assert inst.set_real([VR["f1"], VR["f2"]], [3.0, NAN]) == ERROR
    inst.call("fmi2Reset")
    inst.initialize()
    assert inst.get("f1", "f2") == [0.0, 0.0]


@pytest.mark.parametrize("index", range(H.NX))
def test_non_finite_state_is_refused(ct, index):
    x = [0.1] * H.NX
    x[index] = NAN
    assert ct.set_states(x) == ERROR
    message = last_error(ct)
    assert H.NAMES[H.ALL_STATES[index]] in message and f"x[{index}]" in message


def test_non_finite_time_is_refused(ct):
    assert ct.call("fmi2SetTime", NAN) == ERROR
    assert "time" in last_error(ct)


def test_non_finite_start_time_is_refused(inst):
    assert inst.call("fmi2SetupExperiment", 0, 0.0, INF, 0, 0.0) == ERROR
    assert "startTime" in last_error(inst)


@pytest.mark.parametrize("name", ["tau_phi", "tau_theta", "tau_psi", "p", "q", "r", "der(phi)", "der(psi_dot)"])
def test_calculated_variables_cannot_be_set(inst, name):
    assert inst.set_real([VR[name]], [1.0]) == ERROR
    assert name in last_error(inst) and "cannot be set" in last_error(inst)


@pytest.mark.parametrize("name", ["Ix", "l2", "pitch_limit", "phi", "theta_dot"])
@pytest.mark.parametrize("mode", ["Event Mode", "Continuous-Time Mode"])
def test_parameters_and_state_starts_are_fixed_after_initialization(inst, name, mode):
    MODES[mode](inst)
    assert inst.set(**{name: 0.3}) == ERROR
    message = last_error(inst)
    assert name in message and mode in message


@pytest.mark.parametrize("name", ["f1", "f2", "f3", "alpha", "tau_d_phi", "tau_d_psi", "h_theta"])
def test_inputs_can_be_set_in_continuous_time_mode(ct, name):
    assert ct.set(**{name: 0.25}) == OK
    assert ct.get(name) == [0.25]


@pytest.mark.parametrize("value", [0.0, -0.1, math.pi / 2, 2.0])
def test_bad_pitch_limit_is_refused(inst, value):
    assert inst.set(pitch_limit=value) == ERROR
    assert "0 < pitch_limit < pi/2" in last_error(inst)


@pytest.mark.parametrize("name", ["Ix", "Iy", "Iz", "l1", "l2", "l3"])
def test_non_positive_geometry_is_refused(inst, name):
    assert inst.set(**{name: 0.0}) == ERROR
    assert name in last_error(inst) and "> 0" in last_error(inst)


def test_good_parameters_are_accepted_in_initialization_mode(inst):
    _initialization(inst)
    assert inst.set(pitch_limit=1.2, Ix=0.2, l3=0.6, phi=0.1) == OK
    assert inst.get("pitch_limit", "Ix", "l3", "phi") == [1.2, 0.2, 0.6, 0.1]


# -- Euler singularity ---------------------------------------------------------------------------

@pytest.mark.parametrize("theta", [H.PARAMS["pitch_limit"], -H.PARAMS["pitch_limit"], math.pi / 2, 2.0])
def test_singularity_is_an_error_not_nan(ct, theta):
    assert ct.set_states([0.1, theta, 0.0, 0.1, 0.1, 0.1]) == OK  # storing is fine
    status, dx = ct.derivatives()
    assert status == ERROR
    message = last_error(ct)
    assert "singular" in message and "pitch_limit" in message and "fmi2GetDerivatives" in message
    # the state where it failed can still be read in the Error state
    assert ct.get_real([VR["theta"]]) == (OK, [theta])


def test_singularity_through_get_real_of_a_derivative(ct):
    ct.set_states([0.0, 1.56, 0.0, 0.0, 0.0, 0.0])
    assert ct.get_real([VR["der(phi_dot)"]])[0] == ERROR
    assert "fmi2GetReal" in last_error(ct) and "singular" in last_error(ct)


def test_custom_pitch_limit(inst):
    inst.set(pitch_limit=0.5, theta=0.49)
    inst.to_continuous_time()
    assert inst.derivatives()[0] == OK
    inst.set_states([0.0, 0.5, 0.0, 0.0, 0.0, 0.0])
    assert inst.derivatives()[0] == ERROR


def test_singular_start_fails_at_exit_initialization(inst):
    inst.set(theta=-1.56)
    _initialization(inst)
    assert inst.call("fmi2ExitInitializationMode") == ERROR
    assert "singular" in last_error(inst)


# -- instantiation and logging -------------------------------------------------------------------

def test_wrong_guid_returns_null_and_logs_reason():
    model = H.load()
    try:
        cb = H.Callbacks()
        c = model.dll.fmi2Instantiate(b"bad", 0, b"{not-our-guid}", None, ctypes.byref(cb.struct), 0, 0)
        assert not c
        (env, name, status, category, message), = cb.records
        assert status == ERROR and name == "bad" and category == "logStatusError"
        assert "GUID" in message and "{not-our-guid}" in message and H.GUID in message
        assert not model.dll.fmi2Instantiate(b"bad", 0, None, None, ctypes.byref(cb.struct), 0, 0)
    finally:
        model.freeLibrary()


def test_percent_in_logged_text_is_safe():
    model = H.load()
    try:
        cb = H.Callbacks()
        assert not model.dll.fmi2Instantiate(b"x", 0, b"{%s%n%d}", None, ctypes.byref(cb.struct), 0, 0)
        assert "{%s%n%d}" in cb.messages[0]
    finally:
        model.freeLibrary()


def test_unknown_fmu_type_is_refused():
    model = H.load()
    try:
        cb = H.Callbacks()
        assert not model.dll.fmi2Instantiate(b"se", 2, H.GUID.encode(), None, ctypes.byref(cb.struct), 0, 0)
        assert "fmuType 2" in cb.messages[0]
        c = model.dll.fmi2Instantiate(b"cs", H.CO_SIMULATION, H.GUID.encode(), None, ctypes.byref(cb.struct), 0, 0)
        assert c  # Co-Simulation is provided (tests/test_fmu_cosim.py)
        model.dll.fmi2FreeInstance(c)
    finally:
        model.freeLibrary()


def test_logger_gets_environment_and_a_copy_of_the_instance_name():
    model = H.load()
    cb = H.Callbacks(environment=0xC0FFEE)
    name = ctypes.create_string_buffer(b"original-name")
    c = model.dll.fmi2Instantiate(name, 0, H.GUID.encode(), None, ctypes.byref(cb.struct), 0, 0)
    try:
        assert c
        name.value = b"overwritten!!"
        assert model.dll.fmi2ExitInitializationMode(c) == ERROR
        env, instance, status, category, _ = cb.records[-1]
        assert env == 0xC0FFEE and instance == "original-name" and category == "logStatusError"
    finally:
        model.dll.fmi2FreeInstance(c)
        model.freeLibrary()


def test_errors_are_logged_even_with_logging_off(inst):
    assert inst.call("fmi2Terminate") == ERROR
    assert len(inst.callbacks.records) == 1


def test_debug_logging_categories(inst):
    inst.initialize()
    assert inst.callbacks.records == []  # logging off: no event messages
    cats = (ctypes.c_char_p * 1)(b"logEvents")
    assert inst.call("fmi2SetDebugLogging", 1, 1, cats) == OK
    assert inst.call("fmi2EnterContinuousTimeMode") == OK
    assert [r[3] for r in inst.callbacks.records] == ["logEvents"]
    assert inst.call("fmi2SetDebugLogging", 0, 0, None) == OK
    assert inst.call("fmi2EnterEventMode") == OK
    assert len(inst.callbacks.records) == 1
    assert inst.call("fmi2SetDebugLogging", 1, 1, (ctypes.c_char_p * 1)(b"logAll")) == OK
    assert inst.call("fmi2EnterContinuousTimeMode") == OK
    assert len(inst.callbacks.records) == 2


def test_unknown_log_category_is_a_warning(inst):
    inst.call("fmi2SetDebugLogging", 1, 0, None)
    cats = (ctypes.c_char_p * 2)(b"logEvents", b"logNoSuchThing")
    assert inst.call("fmi2SetDebugLogging", 1, 2, cats) == WARNING
    assert "logNoSuchThing" in inst.callbacks.messages[-1]
    assert inst.call("fmi2SetDebugLogging", 1, 1, None) == ERROR


def test_a_warning_is_logged_even_with_logging_off(inst):
    """fmi2Warning promises a log message (FMI 2.0 section 2.1.3), whatever the categories."""
    cats = (ctypes.c_char_p * 1)(b"bogus")
    assert inst.call("fmi2SetDebugLogging", 0, 1, cats) == WARNING
    assert inst.callbacks.records and inst.callbacks.records[-1][2] == WARNING
    assert "bogus" in inst.callbacks.messages[-1]


def test_hash_and_percent_are_escaped_in_messages(inst):
    """Loggers read the message as a format ('%') and '#' starts a variable reference (2.1.5)."""
    cats = (ctypes.c_char_p * 1)(b"no#such%category")
    assert inst.call("fmi2SetDebugLogging", 1, 1, cats) == WARNING
    assert "no##such%category" in inst.callbacks.messages[-1]  # the helper already undoes "%%"


def test_logging_on_at_instantiation():
    with H.Instance("verbose", logging_on=True) as i:
        i.to_continuous_time()
        assert any(r[3] == "logEvents" for r in i.callbacks.records)


# -- reset, independence, FMU state ----------------------------------------------------------------

def test_reset_restores_start_values():
    from fmpy import read_model_description

    md = read_model_description(str(H.built_fmu()))
    starts = {v.valueReference: float(v.start) for v in md.modelVariables if v.start is not None}
    with H.Instance("reset") as i:
        changed = {vr: 0.1 + 0.01 * vr for vr in starts}
        changed[VR["pitch_limit"]] = 1.0
        assert i.set_real(list(changed), list(changed.values())) == OK
        i.to_continuous_time(start_time=3.0)
        i.set_states([0.3] * 6)
        assert i.call("fmi2Reset") == OK
        i.initialize()
        status, values = i.get_real(list(starts))
        assert status == OK
        assert values == list(starts.values())


def test_two_instances_are_independent():
    a, b = H.Instance("a"), H.Instance("b")
    try:
        a.set(phi=0.2, theta=0.1, f1=2.0, Ix=0.2)
        b.set(phi=-0.3, psi_dot=1.0, f3=1.0)
        a.to_continuous_time()
        b.to_continuous_time()
        sa, da = a.derivatives()
        sb, db = b.derivatives()
        assert sa == sb == OK and da != db
        a.set_states([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        assert b.get_states()[0] == -0.3
        assert a.get("Ix") == [0.2] and b.get("Ix") == [H.PARAMS["Ix"]]
        a.close()  # freeing one leaves the other working
        assert b.derivatives() == (OK, db)
        assert b.call("fmi2ExitInitializationMode") == ERROR  # logged to b's logger only
        assert [r[1] for r in b.callbacks.records] == ["b"] and a.callbacks.records == []
    finally:
        a.close()
        b.close()


def test_get_set_fmu_state(ct):
    ct.set(f1=1.5, h_phi=0.2)
    ct.set_states([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    ct.call("fmi2SetTime", 1.25)
    state = ctypes.c_void_p()
    assert ct.call("fmi2GetFMUstate", ctypes.byref(state)) == OK and state.value
    _, before = ct.derivatives()
    ct.set(f1=-3.0, h_phi=0.0)
    ct.set_states([0.0] * 6)
    assert ct.call("fmi2SetFMUstate", state) == OK
    assert ct.get_states()[:6] == [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    assert ct.get("f1", "h_phi") == [1.5, 0.2]
    assert ct.derivatives() == (OK, before)
    # overwrite in place, then free
    assert ct.call("fmi2GetFMUstate", ctypes.byref(state)) == OK
    assert ct.call("fmi2FreeFMUstate", ctypes.byref(state)) == OK and not state.value
    assert ct.call("fmi2FreeFMUstate", ctypes.byref(state)) == OK  # NULL: ignored


def test_fmu_state_restores_after_an_error(ct):
    ct.set_states([0.1, 0.2, 0.0, 0.0, 0.0, 0.0])
    state = ctypes.c_void_p()
    ct.call("fmi2GetFMUstate", ctypes.byref(state))
    ct.set_states([0.0, 1.57, 0.0, 0.0, 0.0, 0.0])
    assert ct.derivatives()[0] == ERROR  # now in Error
    assert ct.call("fmi2SetFMUstate", state) == OK
    assert ct.derivatives()[0] == OK
    assert ct.set_states([0.0] * 6) == OK  # back in Continuous-Time Mode
    ct.call("fmi2FreeFMUstate", ctypes.byref(state))


def test_serialize_and_deserialize_into_another_instance(ct):
    ct.set(f2=0.7, tau_d_psi=0.05)
    ct.set_states([0.3, -0.2, 0.1, 0.0, 0.4, -0.5])
    state = ct.model.getFMUstate()
    data = ct.model.serializeFMUstate(state)
    ct.model.freeFMUstate(state)
    _, expected = ct.derivatives()
    with H.Instance("other") as other:
        other.to_continuous_time()
        restored = other.model.deSerializeFMUstate(data)
        other.model.setFMUstate(restored)
        assert other.get_states()[:6] == [0.3, -0.2, 0.1, 0.0, 0.4, -0.5]
        assert other.derivatives() == (OK, expected)
        other.model.freeFMUstate(restored)


def test_corrupt_serialized_state_is_refused(ct):
    state = ct.model.getFMUstate()
    data = bytearray(ct.model.serializeFMUstate(state))
    ct.model.freeFMUstate(state)
    out = ctypes.c_void_p()
    assert ct.call("fmi2DeSerializeFMUstate", (ctypes.c_char * 10)(), 10, ctypes.byref(out)) == ERROR
    assert "size" in last_error(ct)
    ct.call("fmi2Reset")
    bad = bytes(8) + bytes(data[8:])
    assert ct.call("fmi2DeSerializeFMUstate", ctypes.create_string_buffer(bad, len(bad)), len(bad),
                   ctypes.byref(out)) == ERROR
    assert not out.value


def test_foreign_pointer_is_not_an_fmu_state(ct):
    junk = ctypes.create_string_buffer(256)
    assert ct.call("fmi2SetFMUstate", ctypes.cast(junk, ctypes.c_void_p)) == ERROR
    assert "not a state of this FMU" in last_error(ct)
