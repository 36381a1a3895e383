"""Record the pinned reference traces of every shipped scenario (tests/test_pinned_results.py).

Run only when a change of the recorded columns is intended, and say so in the commit:
    python tests/reference/record.py
Each file holds the recorded columns of one scenario as float64 arrays, compressed.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent


def main() -> int:
    from trirotor.master import COLUMNS, Simulator
    from trirotor.scenario import is_scenario_file, load_scenario

    with Simulator() as sim:
        for path in sorted((ROOT / "scenarios").glob("*.toml")):
            if not is_scenario_file(path):
                continue
            sc = load_scenario(path)
            res = sim.run(sc)
            cols = {name: res.data[:, i] for i, name in enumerate(COLUMNS)}
            np.savez_compressed(HERE / f"{path.stem}.npz", status=np.array(res.status), **cols)
            print(f"{path.stem}: {res.status}, {res.data.shape[0]} samples")
    return 0


if __name__ == "__main__":
    sys.exit(main())
