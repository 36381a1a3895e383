"""The numbers of docs/real_flight.md, measured: the paper's controller on the attitude of a PX4 log.

    python examples/px4_flight/measure.py

Prints markdown tables: the smoothing's residual against the log for several bandwidths; the shipped
scenarios px4_flight, px4_flight_gyro_noise and px4_flight_limits (tracking errors, torques,
thrusts, tilt); the gyro-noise scenario over 10 seeds; and which of issue 12's limits binds. Runs
in about a minute; writes nothing.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
AXES = ("phi", "theta", "psi")


def residuals() -> None:
    from pyulog import ULog
    from scipy.spatial.transform import Rotation

    from trirotor.spec.signals import BuildContext, parse_signal

    log = ROOT / "tests" / "data" / "px4" / "sample.ulg"
    d = ULog(str(log), ["vehicle_attitude"]).get_dataset("vehicle_attitude").data
    t = (d["timestamp"].astype(np.int64) - int(d["timestamp"][0])) * 1e-6
    psi, theta, phi = Rotation.from_quat(np.stack([d[f"q[{i}]"] for i in (1, 2, 3, 0)], axis=1)).as_euler("ZYX").T
    ang = {"phi": phi, "theta": theta, "psi": np.unwrap(psi)}
    m = (t >= 1.0) & (t <= 8.0)
    print("| bandwidth [Hz] | max (RMS) residual phi, theta, psi [mrad] "
          "| peak acceleration phi, theta, psi [rad/s^2] |")
    print("|---|---|---|")
    for bw in (2.0, 5.0, 10.0, 20.0, 40.0, 100.0):
        res, acc = [], []
        for ax in AXES:
            spec = parse_signal({"type": "ulog", "file": str(log), "topic": "vehicle_attitude", "field": "q",
                                 "angle": ax, "start": 1.0, "bandwidth": bw})
            sig = spec.build(BuildContext(duration=7.003))
            r = sig.sample(t[m] - 1.0) - ang[ax][m]
            res.append(f"{np.abs(r).max() * 1e3:.2f} ({np.sqrt(np.mean(r * r)) * 1e3:.2f})")
            acc.append(f"{np.abs(sig.sample_derivs(np.arange(0.0, 7.0, 0.003))[2]).max():.0f}")
        print(f"| {bw:g} | {', '.join(res)} | {', '.join(acc)} |")


def summary(res, sc) -> dict[str, str]:
    col = {n: res.data[:, i] for i, n in enumerate(res.columns)}
    m = col["time"] >= sc.metrics.start_time
    e = {ax: (col[ax] - col[f"{ax}_ref"])[m] for ax in AXES}
    f = np.stack([col[c] for c in ("f1", "f2", "f3")])
    out = {
        "status": res.status,
        "max error [mrad]": ", ".join(f"{np.abs(e[a]).max() * 1e3:.3g}" for a in AXES),
        "RMS error [mrad]": ", ".join(f"{np.sqrt(np.mean(e[a] ** 2)) * 1e3:.3g}" for a in AXES),
        "peak torque [N m]": ", ".join(f"{np.abs(col[f'tau_{a}']).max():.2f}" for a in AXES),
        "h - h_hat RMS [rad/s^2]": ", ".join(f"{np.sqrt(np.mean((col[f'h_{a}'] - col[f'h_hat_{a}'])[m] ** 2)):.3f}"
                                             for a in AXES),
        "thrusts [N]": f"{f.min():.2f} .. {f.max():.2f}",
        "total thrust [N]": f"{f.sum(axis=0).min():.1f} .. {f.sum(axis=0).max():.1f}",
    }
    if "alpha" in col:
        out["tilt [rad]"] = f"{col['alpha'].min():.2f} .. {col['alpha'].max():.2f}"
    return out


def table(rows: list[tuple[str, dict[str, str]]]) -> None:
    keys = list(dict.fromkeys(k for _, r in rows for k in r))
    print("| case | " + " | ".join(keys) + " |")
    print("|---" * (len(keys) + 1) + "|")
    for name, r in rows:
        print(f"| {name} | " + " | ".join(r.get(k, "-") for k in keys) + " |")


def variant(sc, **updates):
    """A copy of scenario ``sc`` with sub-models updated: updates = {"sensors": {...}, ...}."""
    return sc.model_copy(update={k: getattr(sc, k).model_copy(update=v) for k, v in updates.items()})


def main() -> int:
    from trirotor.sim.master import Simulator
    from trirotor.spec.scenario import load_scenario

    residuals()
    flight, noise, limits = (load_scenario(SCENARIOS / f"{n}.toml")
                             for n in ("px4_flight", "px4_flight_gyro_noise", "px4_flight_limits"))
    unlimited = variant(limits, actuation={"f_min": None, "f_max": None, "alpha_min": None, "alpha_max": None})
    with Simulator() as sim:
        print()
        table([(name, summary(sim.run(sc), sc)) for name, sc in (
            ("px4_flight (paper's allocation, ideal gyro)", flight),
            ("px4_flight_gyro_noise (the log's gyro)", noise),
            ("gyro noise only (no bias)", variant(noise, sensors={"rate_bias": (0.0, 0.0, 0.0)})),
            ("gyro bias only (no noise)", variant(noise, sensors={"rate_noise": (0.0, 0.0, 0.0)})),
            ("tail-servo allocation, no limits", unlimited),
            ("px4_flight_limits (f in [0.5, 8] N, tilt +-0.6 rad)", limits),
            ("thrust limits only", variant(limits, actuation={"alpha_min": None, "alpha_max": None})),
            ("tilt limits only", variant(limits, actuation={"f_min": None, "f_max": None})),
            ("f in [0.5, 12] N, tilt +-1.5 rad", variant(limits, actuation={"f_max": 12.0, "alpha_min": -1.5,
                                                                             "alpha_max": 1.5})),
        )])
        print()
        worst = []
        for seed in range(1, 11):
            sc = variant(noise, sensors={"seed": seed})
            res = sim.run(sc)
            col = {n: res.data[:, i] for i, n in enumerate(res.columns)}
            e = [(col[a] - col[f"{a}_ref"])[col["time"] >= sc.metrics.start_time] * 1e3 for a in AXES]
            worst.append([np.abs(x).max() for x in e] + [np.sqrt(np.mean(x * x)) for x in e])  # unrounded
        w = np.array(worst)
        print("gyro noise, seeds 1-10: max error phi, theta, psi [mrad] "
              + ", ".join(f"{lo:.3g}-{hi:.3g}" for lo, hi in zip(w[:, :3].min(0), w[:, :3].max(0)))
              + "; RMS error " + ", ".join(f"{lo:.3g}-{hi:.3g}" for lo, hi in zip(w[:, 3:].min(0), w[:, 3:].max(0)))
              + f"; seeds with a max error over 0.5 mrad: {int((w[:, :3] > 0.5).any(axis=1).sum())} of 10"
              + f", with an RMS error over 0.3 mrad: {int((w[:, 3:] > 0.3).any(axis=1).sum())} of 10")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
