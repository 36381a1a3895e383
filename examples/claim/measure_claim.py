"""Does SMC+TDE deliver what the paper claims? The numbers of docs/compare.md, measured.

    python examples/claim/measure_claim.py [-o results/claim]

1. Every shipped baseline next to the paper's controller on the paper's two scenarios and the
   probing ones, through `trirotor compare` (the same evaluation path as `trirotor run`).
2. How small K can be with and without TDE: the grid of scenarios/sweep_K_tde.toml (K x use_tde on
   paper_tracking), run here one by one, and the smallest K meeting the tracking criteria.
Prints markdown tables (pasted into docs/compare.md) and writes the comparison folders.
"""

from __future__ import annotations

import argparse
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

SCENARIOS = ("paper_stabilization", "paper_tracking", "nominal_inertia_plus30", "constant_disturbance_torque",
             "gyro_noise_rest", "hover_tail_servo")
CONTROLLERS = ["boundary_layer", "classical_smc", "pid", "super_twisting", "scenario:use_tde=false"]
TRACKING = ("max_error", "rms_error", "settling_time")


def worst(res, metric: str) -> float | None:
    vals = [res.metrics[a][metric] for a in ("phi", "theta", "psi")]
    return None if any(v is None for v in vals) else max(vals)


def tracking_ok(res) -> bool:
    """The scenario's tracking criteria (error and settling) only: what every controller can meet."""
    return res.status == "ok" and all(v.passed for v in res.verdicts if v.metric in TRACKING)


def comparisons(out: Path) -> None:
    from trirotor.app.compare import run_comparison, table_metrics

    print("| scenario | controller | tracking criteria | max error [mrad] | RMS error [mrad] | hf torque RMS > 20 Hz [N m] | control TV [N m] | peak torque [N m] |")
    print("|---|---|---|---|---|---|---|---|")
    for name in SCENARIOS:
        results, _ = run_comparison(ROOT / "scenarios" / f"{name}.toml", CONTROLLERS, out, figures=True)
        for c, res in results:
            m = table_metrics(res)
            hf = max(m[a]["hf_torque_rms"] for a in m)
            me, rms = worst(res, "max_error"), worst(res, "rms_error")
            print(f"| {name} | {c.label} | {'met' if tracking_ok(res) else 'missed'} | "
                  f"{me * 1e3:.3g} | {rms * 1e3:.3g} | {hf:.3g} | {worst(res, 'control_tv'):.4g} | "
                  f"{worst(res, 'peak_torque'):.3g} |" if me is not None else f"| {name} | {c.label} | {res.status} | - | - | - | - | - |")


def k_boundary() -> None:
    from trirotor.analysis.evaluate import evaluate
    from trirotor.sim.master import Simulator
    from trirotor.spec.scenario import parse_scenario
    from trirotor.spec.sweep_spec import load_sweep

    sweep = load_sweep(ROOT / "scenarios" / "sweep_K_tde.toml")
    grid = {d.path: d.values for d in sweep.dimension}
    base = ROOT / "scenarios" / "paper_tracking.toml"
    print("\n| K [rad/s^2] | " + " | ".join(f"use_tde = {str(u).lower()}" for u in grid["controller.use_tde"]) + " |")
    print("|---|" + "---|" * len(grid["controller.use_tde"]))
    smallest = {}
    with Simulator() as sim:
        for K in grid["controller.K"]:
            cells = []
            for use in grid["controller.use_tde"]:
                d = tomllib.loads(base.read_text())
                d["controller"].update(K=K, use_tde=use)
                res = evaluate(sim, parse_scenario(d, base))
                ok = tracking_ok(res)
                if ok and use not in smallest:
                    smallest[use] = K
                me = worst(res, "max_error")
                cells.append(f"{'met' if ok else 'missed'}, max error {me * 1e3:.3g} mrad, TV {worst(res, 'control_tv'):.4g}"
                             if me is not None else res.status)
            print(f"| {K:g} | " + " | ".join(cells) + " |")
    print("\nsmallest K meeting the tracking criteria:", {f"use_tde={k}": v for k, v in smallest.items()})


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-o", "--output", type=Path, default=Path("results/claim"))
    args = ap.parse_args(argv)
    comparisons(args.output)
    k_boundary()
    return 0


if __name__ == "__main__":
    sys.exit(main())
