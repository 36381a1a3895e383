"""The gyro's noise density and bias from a PX4 flight log, as a scenario's [sensors] table.

    python examples/px4_flight/gyro_noise.py [LOG] [--window A B] [--band F1 F2] [--Ts TS]
                                             [--seed N] [-o FILE]

LOG: a ULog file (default: tests/data/px4/sample.ulg, pyulog's test log). The gyro is
sensor_combined.gyro_rad (--topic, --field to change); the steady segment is found as the longest
run of 1 s blocks whose noise is within 2x the quietest block's (--window A B: seconds after the
topic's first sample, instead). The method (Welch spectrum, median over the band, bias and drift
from a straight-line fit) is in trirotor.analysis.gyro_noise; docs/real_flight.md has the numbers
of the shipped log and compares them with scenarios/gyro_noise_*.toml.

Prints the estimate and the [sensors] table (rate_noise = density / sqrt(2 Ts), rate_bias = the
mean) to stdout, or writes the table to FILE with -o (an existing file is not overwritten).
Exit codes: 0 done, 2 bad input (missing file, not a ULog, unknown topic or field, bad window),
with a message naming the file, the topic and what exists.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_LOG = ROOT / "tests" / "data" / "px4" / "sample.ulg"


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("log", nargs="?", type=Path, default=DEFAULT_LOG, help="ULog file")
    p.add_argument("--topic", default="sensor_combined")
    p.add_argument("--field", default="gyro_rad", help="3-element body-rate field [rad/s]")
    p.add_argument("--instance", type=int, default=0, help="topic instance (multi_id)")
    p.add_argument("--window", type=float, nargs=2, metavar=("A", "B"), help="steady segment [s after first sample]")
    p.add_argument("--band", type=float, nargs=2, metavar=("F1", "F2"), default=(1.0, 20.0),
                   help="band of the density [Hz] (default 1 20)")
    p.add_argument("--Ts", type=float, default=0.003, help="controller sample time of the scenario [s]")
    p.add_argument("--seed", type=int, default=1, help="seed of the [sensors] table")
    p.add_argument("-o", "--output", type=Path, help="write the [sensors] table to this new file")
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    from trirotor.analysis.gyro_noise import estimate_gyro_noise
    from trirotor.spec.signals import SignalError

    if not (args.Ts > 0.0) or args.seed < 0:
        print(f"--Ts must be > 0 s and --seed >= 0 (got {args.Ts}, {args.seed})", file=sys.stderr)
        return 2
    try:
        est = estimate_gyro_noise(args.log, tuple(args.window) if args.window else None, tuple(args.band),
                                  args.topic, args.field, args.instance)
    except SignalError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    table = est.sensors_table(args.Ts, args.seed)
    if args.output is None:
        print(table, end="")
        return 0
    try:
        with open(args.output, "x", encoding="utf-8") as fh:
            fh.write(table)
    except OSError as exc:
        print(f"error: {args.output}: cannot write it ({exc.strerror or type(exc).__name__})", file=sys.stderr)
        return 2
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
