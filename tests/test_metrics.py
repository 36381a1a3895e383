"""Metric helpers on synthetic signals with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from trirotor.metrics import reaching_time, settling_time


def test_settling_time() -> None:
    t = np.arange(0, 5.0001, 0.01)
    e = np.exp(-t)  # |e| <= 0.01 from t = ln(100) = 4.605 on
    assert settling_time(t, e, 0.01) == pytest.approx(4.61, abs=1e-9)
    assert settling_time(t, np.zeros_like(t), 0.01) == 0.0
    assert settling_time(t, np.ones_like(t), 0.01) is None  # never inside at the end


def test_reaching_time_sign_change_and_band() -> None:
    t = np.arange(0, 3.0001, 0.003)
    S = 4.0 - 2.0 * t  # crosses zero at t = 2
    assert reaching_time(t, S, K=2.0, Ts=0.003) == pytest.approx(1.998, abs=1e-9)  # |S| <= K Ts
    S2 = -(1.0 - t)
    assert reaching_time(t, S2, K=1e-9, Ts=0.003) == pytest.approx(1.0, abs=0.0031)
    assert reaching_time(t, np.full_like(t, 5.0), K=2.0, Ts=0.003) is None


def test_bound_17_applies_only_where_its_premise_is_known() -> None:
    from pathlib import Path

    from trirotor.metrics import bound_17_applicability
    from trirotor.scenario import load_scenario

    root = Path(__file__).resolve().parents[1] / "scenarios"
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
