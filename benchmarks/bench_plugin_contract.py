"""What the plugin contract costs: a Python plugin controller's run with its step, report_applied and
telemetry checked (the default, sim/controllers.py) against the same run with the plugin's methods
called raw, side by side in one process (interleaved repeats, medians).

    python benchmarks/bench_plugin_contract.py [--duration S] [--repeats N]
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import replace
from pathlib import Path

from trirotor.analysis.evaluate import evaluate
from trirotor.sim import controllers, master
from trirotor.sim.master import Simulator
from trirotor.spec.scenario import parse_scenario

SCENARIO = {
    "kind": "trirotor.scenario", "name": "bench", "duration": 3.0, "Ts": 0.003,
    "initial": {"phi": 0.1}, "reference": {"psi": {"type": "sine", "amplitude": 0.3, "frequency": 0.5}},
    "controller": {"type": "python", "class": "trirotor_control.baselines:SmcTde"},
}


def unchecked(sc):
    """make_controller with the plugin's own methods, as before the contract."""
    ctrl = real(sc)
    impl = ctrl.impl
    names = tuple(getattr(impl, "telemetry", ()))
    extra = tuple(n for n in names if n not in controllers.BUILTIN_TELEMETRY)
    return replace(ctrl, step=impl.step, report_applied=impl.report_applied,
                   telemetry=controllers._telemetry_reader(impl, names),
                   extra=controllers._extra_reader(impl, extra))


real = controllers.make_controller


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=3.0)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    sc = parse_scenario({**SCENARIO, "duration": args.duration}, Path("bench.toml"))
    times: dict[str, list[float]] = {"checked (default)": [], "raw (no contract)": []}
    with Simulator() as sim:
        evaluate(sim, sc)  # warm-up
        for _ in range(args.repeats):
            for label, make in (("checked (default)", real), ("raw (no contract)", unchecked)):
                master.make_controller = make
                t0 = time.perf_counter()
                res = evaluate(sim, sc)
                times[label].append(time.perf_counter() - t0)
                assert res.status == "ok"
        master.make_controller = real
    n = sc.n_samples + 1
    base = statistics.median(times["raw (no contract)"])
    print(f"{'loop':<20} {'median s':>9} {'us/sample':>10} {'vs raw':>7}   ({n} samples, {args.repeats} repeats)")
    for label, ts in times.items():
        m = statistics.median(ts)
        print(f"{label:<20} {m:9.4f} {1e6 * m / n:10.2f} {m / base:7.3f}")


if __name__ == "__main__":
    main()
