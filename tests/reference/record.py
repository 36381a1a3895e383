"""Record the pinned reference traces of every shipped scenario (tests/test_pinned_results.py).

Run only when a change of the recorded columns is intended, and say so in the commit:
    python tests/reference/record.py            # scenarios without a reference yet
    python tests/reference/record.py NAME ...   # (re-)record these
Each file holds the recorded columns of one scenario as float64 arrays, compressed.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent


def main(names: list[str]) -> int:
    from trirotor.sim.master import Simulator
    from trirotor.spec.scenario import is_scenario_file, load_scenario

    with Simulator() as sim:
        for path in sorted((ROOT / "scenarios").rglob("*.toml")):
            if not is_scenario_file(path):
                continue
            if (names and path.stem not in names) or (not names and (HERE / f"{path.stem}.npz").exists()):
                continue
            sc = load_scenario(path)
            res = sim.run(sc)
            cols = {name: res.data[:, i] for i, name in enumerate(res.columns)}
            np.savez_compressed(HERE / f"{path.stem}.npz", status=np.array(res.status), **cols)
            print(f"{path.stem}: {res.status}, {res.data.shape[0]} samples")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
