"""Every metric against a known answer, on small synthetic trajectories (no FMU needed).

A trajectory here is a parsed scenario plus a data array built column by column, so each metric's
value can be worked out by hand: a constant error, a ramp, a sine over whole periods, an exponential
decay, a step reference, a square-wave torque, a linear S and h.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from trirotor.sim.master import COLUMNS, Trajectory
from trirotor.analysis.metrics import (
    METRIC_UNITS, Verdict, compute_metrics, evaluate_criteria, lumped_disturbance, model_acceleration,
    reaching_time, reference_jumps, settling_start, settling_time, worst_verdict,
)
from trirotor.spec.scenario import TABLE_I, load_scenario, parse_scenario

ROOT = Path(__file__).resolve().parents[1]
Ts = 0.001
N = 2000  # samples 0..N: t in [0, 2] s


def make(columns: dict[str, Any], **scenario: Any) -> Trajectory:
    """A trajectory on t = k Ts, k = 0..N: the given columns, every other one zero."""
    spec = {"kind": "trirotor.scenario", "name": "synthetic", "duration": N * Ts, "Ts": Ts,
            "controller": {"type": "smc_tde"}, **scenario}
    sc = parse_scenario(spec)
    t = np.arange(N + 1) * Ts
    data = np.zeros((N + 1, len(COLUMNS)))
    data[:, 0] = t
    for name, value in columns.items():
        data[:, COLUMNS.index(name)] = value(t) if callable(value) else value
    return Trajectory(sc, "ok", "", float(t[-1]), data, "0" * 64, 0.0, COLUMNS)


def phi(traj: Trajectory) -> dict[str, Any]:
    return compute_metrics(traj)["phi"]


T = np.arange(N + 1) * Ts

#: Every metric is checked by at least one test below (test names list them).
CHECKED = {"rms_error", "iae", "itae", "max_error", "final_error", "settling_time", "reaching_time",
           "reaching_bound", "reaching_margin", "control_tv", "peak_torque", "h_error_rms"}


def test_every_metric_has_a_known_answer_test() -> None:
    assert CHECKED == set(METRIC_UNITS), "add a known-answer test for the new metric"


# -- error metrics: rms_error, iae, itae, max_error, final_error ---------------------------------------

def test_rms_and_iae_of_a_sine_over_whole_periods() -> None:
    A = 0.02
    m = phi(make({"phi": lambda t: A * np.sin(2 * np.pi * 2.0 * t)}))  # 4 whole periods
    # sum of sin^2 over k = 0..N-1 is N/2 and the last sample is 0: the mean over N+1 samples
    assert m["rms_error"] == pytest.approx(A * math.sqrt(0.5 * N / (N + 1)), rel=1e-12)
    assert m["iae"] == pytest.approx(A * (2 / math.pi) * 2.0, rel=2e-5)  # mean |sin| = 2/pi
    # exactly the trapezoid rule's value: 8 half periods of n = 250 samples, each Ts A cot(pi / 2n)
    assert m["iae"] == pytest.approx(8 * Ts * A / math.tan(math.pi / 500), rel=1e-12)
    assert m["max_error"] == pytest.approx(A, rel=1e-12)
    assert m["final_error"] == pytest.approx(0.0, abs=1e-15)


def test_iae_and_itae_of_a_ramp_error_from_the_metrics_start() -> None:
    c, a, b = 0.01, 0.5, 2.0
    m = phi(make({"phi": lambda t: -c * t}, metrics={"start_time": a}))
    assert m["iae"] == pytest.approx(c * (b**2 - a**2) / 2, rel=1e-12)  # trapezoid exact on a line
    # integral c t^2 dt, plus the trapezoid's known error (b - a) Ts^2 f'' / 12 with f'' = 2c
    assert m["itae"] == pytest.approx(c * (b**3 - a**3) / 3 + (b - a) * Ts**2 * 2 * c / 12, rel=1e-10)
    assert m["rms_error"] == pytest.approx(math.sqrt(np.mean((c * T[T >= a]) ** 2)), rel=1e-12)
    assert m["max_error"] == pytest.approx(c * b, rel=1e-12)
    assert m["final_error"] == pytest.approx(c * b, rel=1e-12)


def test_itae_of_a_constant_error_is_exact() -> None:
    m = phi(make({"phi_ref": 0.25, "phi": 0.2}))  # e = -0.05
    assert m["itae"] == pytest.approx(0.05 * 2.0**2 / 2, rel=1e-12)
    assert m["iae"] == pytest.approx(0.05 * 2.0, rel=1e-12)
    assert m["rms_error"] == pytest.approx(0.05, rel=1e-12)


def test_max_error_ignores_the_transient_before_the_metrics_start_and_final_error_is_the_last() -> None:
    e = np.where(T < 1.0, 0.5, 0.001)
    e[1500] = -0.003
    e[-1] = 0.0007
    m = phi(make({"phi": e}, metrics={"start_time": 1.0}))
    assert m["max_error"] == pytest.approx(0.003, rel=1e-12)
    assert m["final_error"] == pytest.approx(0.0007, rel=1e-12)


# -- settling_time -------------------------------------------------------------------------------------

def test_settling_time_of_an_exponential_decay() -> None:
    tau, band = 0.2, 0.01
    m = phi(make({"phi": lambda t: 0.1 * np.exp(-t / tau)}, metrics={"settling_band": band}))
    expected = math.ceil(tau * math.log(0.1 / band) / Ts - 1e-9) * Ts  # first sample inside for good
    assert m["settling_time"] == pytest.approx(expected, abs=1e-12)


def test_settling_time_after_a_step_at_1_s_is_counted_from_the_step() -> None:
    tau, band, step = 0.1, 0.005, 0.2
    ref = np.where(T >= 1.0, step, 0.0)
    angle = np.where(T >= 1.0, step * (1 - np.exp(-(T - 1.0) / tau)), 0.0)
    traj = make({"phi_ref": ref, "phi": angle}, metrics={"settling_band": band, "start_time": 0.5})
    assert settling_start(traj, "phi") == pytest.approx(1.0, abs=1e-12)
    expected = math.ceil(tau * math.log(step / band) / Ts - 1e-9) * Ts
    assert phi(traj)["settling_time"] == pytest.approx(expected, abs=1e-9)  # about 0.369 s, not 1.369 s


def test_settling_time_helper_and_its_undefined_cases() -> None:
    t = np.arange(0, 5.0001, 0.01)
    assert settling_time(t, np.exp(-t), 0.01) == pytest.approx(4.61, abs=1e-9)  # ln(100) = 4.605
    assert settling_time(T, np.zeros_like(T), 0.01) == 0.0
    assert settling_time(T, np.ones_like(T), 0.01) is None  # never inside at the end
    assert settling_time(T, np.where(T < 1.2, 1.0, 0.0), 0.01, t0=1.0) == pytest.approx(0.2, abs=1e-12)
    assert settling_time(T, np.zeros_like(T), 0.01, t0=5.0) is None  # no sample after t0


def test_reference_jumps_are_steps_not_smooth_motion() -> None:
    chirp = 0.3 * np.sin(2 * np.pi * (0.2 * T + 0.45 * T**2))
    chirp_dot = 0.3 * np.cos(2 * np.pi * (0.2 * T + 0.45 * T**2)) * 2 * np.pi * (0.2 + 0.9 * T)
    assert len(reference_jumps(T, chirp, chirp_dot, 0.005)) == 0
    ramp = np.clip(T - 0.5, 0, 1)  # kinks, no jump
    assert len(reference_jumps(T, ramp, np.where((T >= 0.5) & (T < 1.5), 1.0, 0.0), 0.005)) == 0
    square = np.where((T >= 0.4) & (T < 1.3), 0.1, 0.0)
    assert reference_jumps(T, square, np.zeros_like(T), 0.005) == pytest.approx([0.4, 1.3], abs=1e-12)
    assert len(reference_jumps(T, 0.001 * square, np.zeros_like(T), 0.005)) == 0  # inside the band
    # a sine reference settles from the start of the run
    assert settling_start(make({"phi_ref": np.sin(T), "phi_dot_ref": np.cos(T)}), "phi") == 0.0


# -- reaching_time, reaching_bound (17), reaching_margin --------------------------------------------------

def test_reaching_time_bound_17_and_margin_on_a_linear_S() -> None:
    S0, K, c = 3.0, 2.0, 50.0  # h = c t: max |dh/dt| = c exactly (np.gradient of a line)
    S = S0 - 2.0 * T  # reaches |S| <= K Ts at t = (S0 - K Ts) / 2
    m = phi(make({"S_phi": S, "h_phi": lambda t: c * t}))
    t_reach = math.ceil((S0 - K * Ts) / 2.0 / Ts - 1e-9) * Ts
    assert m["reaching_time"] == pytest.approx(t_reach, abs=1e-12)
    delta = Ts * c  # L = Ts by default
    assert m["reaching_bound"] == pytest.approx(S0 / (K - delta), rel=1e-12)
    assert m["reaching_margin"] == pytest.approx(S0 / (K - delta) + Ts - t_reach, rel=1e-12)


def test_reaching_bound_is_undefined_where_its_premise_fails_or_the_gain_condition_does() -> None:
    m = phi(make({"S_phi": 3.0 - 2.0 * T, "h_phi": lambda t: 5000.0 * t}))  # L max|dh/dt| = 5 > K
    assert m["reaching_bound"] is None and m["reaching_margin"] is None and m["reaching_time"] is not None
    m = phi(make({"S_phi": 3.0 - 2.0 * T}, controller={"type": "smc_tde", "nominal": {"Ix": 0.2}}))
    assert m["reaching_bound"] is None
    m = phi(make({"S_phi": 3.0 - 2.0 * T}, controller={"type": "none"}))
    assert m["reaching_time"] is None and m["reaching_bound"] is None


def test_reaching_time_sign_change_and_band() -> None:
    t = np.arange(0, 3.0001, 0.003)
    S = 4.0 - 2.0 * t  # crosses zero at t = 2
    assert reaching_time(t, S, K=2.0, Ts=0.003) == pytest.approx(1.998, abs=1e-9)  # |S| <= K Ts
    S2 = -(1.0 - t)
    assert reaching_time(t, S2, K=1e-9, Ts=0.003) == pytest.approx(1.0, abs=0.0031)
    assert reaching_time(t, np.full_like(t, 5.0), K=2.0, Ts=0.003) is None


# -- control_tv, peak_torque ----------------------------------------------------------------------------

def test_control_tv_and_peak_torque_of_a_square_wave() -> None:
    a = 0.3
    u = a * np.where(np.arange(N + 1) % 2 == 0, 1.0, -1.0)
    u[700] = -1.25  # was +a between two -a: the peak is taken on |u|
    m = phi(make({"tau_phi": u}))
    tv = 2 * a * N - 2 * (2 * a) + 2 * (1.25 - a)  # the two steps around sample 700 change
    assert m["control_tv"] == pytest.approx(tv, rel=1e-12)
    assert m["peak_torque"] == pytest.approx(1.25, rel=1e-12)
    assert phi(make({"tau_phi": 0.4}))["control_tv"] == 0.0


# -- h_error_rms and h_total --------------------------------------------------------------------------

def test_h_error_rms_of_a_constant_estimate_error_from_the_metrics_start() -> None:
    h = lambda t: 2.0 * np.sin(t)  # noqa: E731
    hh = np.where(T < 0.5, 0.0, h(T) - 0.03)  # the estimate starts late, which start_time excludes
    m = phi(make({"h_phi": h, "h_hat_phi": hh}, metrics={"start_time": 0.5}))
    assert m["h_error_rms"] == pytest.approx(0.03, rel=1e-9)


def test_h_total_adds_tau_d_through_g_with_the_plants_inertia() -> None:
    # at zero attitude and rates W = I and f = 0: g tau_d = tau_d / Ix on roll
    tau_d = 0.3
    traj = make({"h_phi": 1.0, "tau_d_phi": tau_d, "h_hat_phi": 1.0 + tau_d / TABLE_I["Ix"]})
    assert lumped_disturbance(traj)[:, 0] == pytest.approx(1.0 + tau_d / TABLE_I["Ix"], rel=1e-14)
    assert phi(traj)["h_error_rms"] == pytest.approx(0.0, abs=1e-12)


def test_h_total_with_a_nominal_inertia_off_the_plant() -> None:
    # torque actuation: the controller believes its command acted through its own J
    Ix_n, tau = 1.3 * TABLE_I["Ix"], 0.2
    traj = make({"tau_phi": tau}, actuation={"mode": "torque"},
                controller={"type": "smc_tde", "nominal": {"Ix": Ix_n}})
    expected = tau / TABLE_I["Ix"] - tau / Ix_n
    assert lumped_disturbance(traj)[:, 0] == pytest.approx(expected, rel=1e-12)
    assert phi(traj)["h_error_rms"] == pytest.approx(expected, rel=1e-12)  # h_hat recorded as 0


def test_h_total_with_a_nominal_geometry_off_the_plant() -> None:
    # thrust actuation: the applied roll torque is l2_plant (f1 - f2), the believed one l2_nom (f1 - f2)
    l2_n = 0.5
    traj = make({"f1": 1.0, "f2": -1.0, "tau_phi": 2.0 * TABLE_I["l2"]},
                controller={"type": "smc_tde", "nominal": {"l2": l2_n}})
    expected = 2.0 * (TABLE_I["l2"] - l2_n) / TABLE_I["Ix"]
    assert lumped_disturbance(traj)[:, 0] == pytest.approx(expected, rel=1e-12)


def test_h_total_is_h_itself_when_the_models_agree() -> None:
    traj = make({"h_phi": np.sin(T), "tau_phi": np.cos(T), "f1": np.cos(T) / (2 * TABLE_I["l2"]),
                 "f2": -np.cos(T) / (2 * TABLE_I["l2"])})
    assert np.array_equal(lumped_disturbance(traj)[:, 0], np.sin(T))


def test_model_acceleration_equals_f_plus_g_v_of_the_controller_model() -> None:
    from trirotor_control import f_and_g

    rng = np.random.default_rng(3)
    x = rng.uniform(-1.2, 1.2, (50, 6))
    v = rng.uniform(-2, 2, (50, 3))
    J = (0.11, 0.13, 0.25)
    got = model_acceleration(x, v, *J)
    for k in range(50):
        f, g = f_and_g(tuple(x[k, :3]), tuple(x[k, 3:]), *J)
        want = [f[i] + sum(g[i][j] * v[k, j] for j in range(3)) for i in range(3)]
        assert got[k] == pytest.approx(want, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("name", ["constant_disturbance_torque", "nominal_inertia_plus30", "nominal_inertia_minus30"])
def test_h_total_is_what_the_tde_measures_one_sample_later(name: str) -> None:
    """On the pinned traces of real runs: the TDE's estimate at t_k+1 is the lumped disturbance at
    t_k (it differences the rates over [t_k, t_k+1]), within the O(Ts) variation of h over a sample,
    the same residual as where h is the whole disturbance; h alone misses by far more."""
    ref = np.load(ROOT / "tests" / "reference" / f"{name}.npz")
    sc = load_scenario(ROOT / "scenarios" / f"{name}.toml")
    data = np.column_stack([ref[c] for c in COLUMNS])
    traj = Trajectory(sc, "ok", "", float(data[-1, 0]), data, "0" * 64, 0.0, COLUMNS)
    h_total = lumped_disturbance(traj)[700:-1]
    h = np.column_stack([traj.column(f"h_{a}") for a in ("phi", "theta", "psi")])[700:-1]
    h_hat_next = np.column_stack([traj.column(f"h_hat_{a}") for a in ("phi", "theta", "psi")])[701:]
    assert np.all(np.sqrt(np.mean((h_total - h_hat_next) ** 2, axis=0)) < 0.01)
    assert np.all(np.sqrt(np.mean((h - h_hat_next) ** 2, axis=0)) > 0.5)


# -- verdicts and margins ---------------------------------------------------------------------------

def test_margins_are_signed_distances_to_the_nearer_bound() -> None:
    v = Verdict("max_error", "phi", 0.0003, None, 0.0005, True)
    assert v.margin == pytest.approx(0.0002) and v.relative_margin == pytest.approx(0.4)
    v = Verdict("settling_time", "phi", 2.0, None, 1.5, False)
    assert v.margin == pytest.approx(-0.5) and v.relative_margin == pytest.approx(-1 / 3)
    v = Verdict("rms_error", "phi", 0.03, 0.01, 0.1, True)  # min 0.01 is nearer
    assert v.margin == pytest.approx(0.02) and v.relative_margin == pytest.approx(2.0)
    v = Verdict("reaching_margin", "phi", 0.01, 0.0, None, True)
    assert v.margin == pytest.approx(0.01) and v.relative_margin is None  # no scale for a 0 bound
    assert Verdict("iae", "phi", None, None, 1.0, False).margin is None


def test_worst_verdict_ranks_failures_then_the_smallest_relative_margin() -> None:
    a = Verdict("max_error", "phi", 0.0004, None, 0.0005, True)  # 20 %
    b = Verdict("settling_time", "theta", 0.5, None, 1.5, True)  # 67 %
    c = Verdict("reaching_margin", "psi", 1e-6, 0.0, None, True)  # no relative margin
    d = Verdict("rms_error", "psi", 0.2, None, 0.1, False)
    e = Verdict("iae", "psi", None, None, 0.1, False)
    assert worst_verdict([b, a, c]) is a
    assert worst_verdict([b, c]) is b
    assert worst_verdict([c]) is c
    assert worst_verdict([a, d, b]) is d
    assert worst_verdict([a, d, e]) is e
    assert worst_verdict([]) is None


def test_criteria_fail_on_undefined_values_and_unfinished_runs() -> None:
    sc = parse_scenario({"kind": "trirotor.scenario", "name": "c", "duration": 1.0, "Ts": 0.01, "controller": {"type": "none"},
                         "criteria": [{"metric": "iae", "axis": "phi", "max": 1.0}]})
    assert not evaluate_criteria(sc, {"phi": {"iae": None}}, "ok")[0].passed
    assert not evaluate_criteria(sc, {"phi": {"iae": 0.1}}, "diverged")[0].passed
    assert evaluate_criteria(sc, {"phi": {"iae": 0.1}}, "ok")[0].passed


def test_bound_17_applies_only_where_its_premise_is_known() -> None:
    from trirotor.analysis.metrics import bound_17_applicability

    root = ROOT / "scenarios"
    assert bound_17_applicability(load_scenario(root / "paper_tracking.toml")) is None
    assert bound_17_applicability(load_scenario(root / "tde_delay_2Ts.toml")) is None
    reasons = {name: bound_17_applicability(load_scenario(root / f"{name}.toml")) for name in (
        "nominal_inertia_plus30", "constant_disturbance_torque", "smc_without_tde",
        "tanh_boundary_layer", "fast_reference")}
    assert "nominal model differs" in reasons["nominal_inertia_plus30"]
    assert "tau_d" in reasons["constant_disturbance_torque"]
    assert "use_tde = false" in reasons["smc_without_tde"]
    assert "boundary layer" in reasons["tanh_boundary_layer"]
    assert "thrust limits" in reasons["fast_reference"]


@pytest.mark.parametrize("chunk", [None, 10**7])
def test_a_batch_of_runs_gives_each_runs_metrics_bit_for_bit(monkeypatch, chunk) -> None:
    """compute_metrics_batch computes runs of one kind together along a runs axis (chunks of
    BATCH_SAMPLES samples); every run's metrics are the same doubles as compute_metrics alone:
    runs of two kinds interleaved, a model mismatch (the lumped disturbance), a reference step, a
    truncated and an empty run."""
    from trirotor.analysis import metrics
    from trirotor.analysis.metrics import compute_metrics_batch

    if chunk is not None:  # every run of a kind in one chunk
        monkeypatch.setattr(metrics, "BATCH_SAMPLES", chunk)
    rng = np.random.default_rng(3)

    def noisy(scale: float):
        return lambda t: scale * rng.standard_normal(len(t))

    runs = []
    for i in range(12):
        cols = {"phi": noisy(1e-3), "theta": noisy(1e-3), "psi_ref": np.where(T >= 1.0, 0.1, 0.0),
                "psi": lambda t: np.where(t >= 1.0, 0.1 * (1 - np.exp(-(t - 1) / 0.05)), 0.0),
                "S_phi": lambda t: 0.5 - t, "h_phi": lambda t: np.sin(3 * t), "h_hat_phi": noisy(0.1),
                "tau_phi": noisy(0.01), "f1": noisy(1.0), "f2": noisy(1.0), "f3": noisy(1.0),
                "phi_dot": noisy(0.1), "theta_dot": noisy(0.1)}
        extra = {"plant": {"Ix": 0.03 * (1 + 0.1 * i)}} if i % 3 else {"actuation": {"mode": "torque"}}
        runs.append(make(cols, metrics={"start_time": 0.2 * (i % 2)}, **extra))
    short = runs[4]
    runs.append(Trajectory(short.scenario, "diverged", "", 1.0, short.data[:1001].copy(), "0" * 64, 0.0, COLUMNS))
    runs.append(Trajectory(short.scenario, "fmu-error", "", 0.0, short.data[:0].copy(), "0" * 64, 0.0, COLUMNS))
    alone = [compute_metrics(r) for r in runs]
    together = compute_metrics_batch(runs)
    assert together == alone
    assert any(m["phi"]["h_error_rms"] is not None for m in alone)
    assert all(v is None for v in alone[-1]["phi"].values())
