"""Falsification, the ARCH-COMP way: falsification rate and median simulations to the first violation.

For each shipped falsification problem with a small violation region (scenarios/falsify_tde_rate.toml,
scenarios/falsify_motor_lag.toml) and each method at the same budget (the file's), over N seeds
(default 10): the search runs with stop_at_violation on the sweep's Dask workers (a LocalCluster of
--workers processes, native engine), and the table gives how many seeds found a violation and the
median (and range) of the simulations to the first one, over the seeds that found one. The problem
without a violation (scenarios/falsify_within_bound.toml) is run once per method, for its best
robustness.

    python benchmarks/bench_falsification.py                  # cma vs random, 10 seeds, 2 workers
    python benchmarks/bench_falsification.py --candidates     # + nevergrad and scipy (the choice)

--candidates adds the optimisers the choice was made among: nevergrad's CMA, TwoPointsDE and
PSO (``pip install nevergrad``: not a dependency of the project) and scipy's differential_evolution
(its population evaluated in batches through ``workers=``). nevergrad's default NGOpt is not among
them: with numpy 2.4 its metamodel raises TypeError ("only 0-dimensional arrays can be converted to
Python scalars", nevergrad 1.0.12) a few batches into a search. Methods that found no violation
show "-" as their median.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ["falsify_tde_rate", "falsify_motor_lag"]
NO_VIOLATION = "falsify_within_bound"


class NevergradSearch:
    """A nevergrad optimiser on [0, 1]^d, asked for a batch at a time (num_workers = batch)."""

    def __init__(self, which: str, dim: int, seed: int, batch: int, budget: int) -> None:
        import nevergrad as ng

        param = ng.p.Array(shape=(dim,), lower=0.0, upper=1.0)
        param.random_state = np.random.RandomState(seed)
        self.opt = ng.optimizers.registry[which](parametrization=param, budget=budget, num_workers=batch)
        self.name, self.seed, self._asked = f"nevergrad-{which}", seed, []

    def ask(self, n: int) -> list[list[float]]:
        self._asked = [self.opt.ask() for _ in range(n)]
        return [list(map(float, c.value)) for c in self._asked]

    def tell(self, points: list[list[float]], values: list[float]) -> None:
        for c, v in zip(self._asked, values):
            self.opt.tell(c, v)

    def settings(self) -> dict[str, Any]:
        import nevergrad as ng

        return {"library": f"nevergrad {ng.__version__}", "seed": self.seed}


def scipy_de(fal, runner, seed: int, budget: int):
    """scipy.optimize.differential_evolution with its population evaluated as one batch (workers=),
    stopped at the first violation or the budget."""
    from scipy.optimize import differential_evolution

    from trirotor.outputs.falsify_report import Evaluation, Search

    out = Search(fal, "scipy-de", seed)
    lows = np.array([lo for lo, _ in fal.bounds()])
    spans = np.array([hi - lo for lo, hi in fal.bounds()])

    class Stop(Exception):
        pass

    def mapper(func: Callable, population) -> list[float]:
        pop = [list(map(float, u)) for u in population][: budget - len(out.evaluations)]
        if not pop or out.falsified:
            raise Stop
        points = [(lows + spans * np.asarray(u)).tolist() for u in pop]
        for p, r in zip(points, runner([fal.scenario_data(p) for p in points])):
            out.evaluations.append(Evaluation(len(out.evaluations), 0, p, r["robustness"], bool(r["violated"]),
                                              r["status"], r["message"], r["engine"], r["wall_time"]))
        values = [e.value for e in out.evaluations[-len(points):]]
        return values + [1e9] * (len(population) - len(values))

    try:
        differential_evolution(lambda x: 0.0, [(0.0, 1.0)] * len(fal.dimension), workers=mapper, updating="deferred",
                               popsize=max(2, fal.batch // len(fal.dimension)), maxiter=budget, polish=False,
                               seed=seed, tol=0, init="latinhypercube")
    except Stop:
        pass
    return out


def run_method(method: str, fal, runner, seed: int):
    from trirotor.app.falsify import search

    if method in ("cma", "random"):
        return search(fal, runner, seed=seed, optimizer=method)
    if method == "scipy-de":
        return scipy_de(fal, runner, seed, fal.budget)
    which = method.split("-", 1)[1]
    return search(fal, runner, seed=seed,
                  searcher=NevergradSearch(which, len(fal.dimension), seed, fal.batch, fal.budget))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--candidates", action="store_true", help="also nevergrad (CMA, TwoPointsDE, PSO) and scipy DE")
    ap.add_argument("--methods", default=None, help="comma-separated methods instead (e.g. cma,scipy-de)")
    args = ap.parse_args(argv)

    from trirotor.app.falsify import dask_runners
    from trirotor.fmi.plant import resolve_fmu
    from trirotor.spec.falsification import load_falsification

    methods = ["cma", "random"]
    if args.candidates:
        methods += ["nevergrad-CMA", "nevergrad-TwoPointsDE", "nevergrad-PSO", "scipy-de"]
    if args.methods:
        methods = args.methods.split(",")
    seeds = list(range(1, args.seeds + 1))
    t_start = time.perf_counter()
    rows, sims = [], 0
    with dask_runners(resolve_fmu(), workers=args.workers) as runner_for:
        for name in PROBLEMS:
            fal = load_falsification(ROOT / "scenarios" / f"{name}.toml")
            runner = runner_for(fal)
            for method in methods:
                t0 = time.perf_counter()
                firsts, n_sims, by_seed = [], 0, []
                for seed in seeds:
                    res = run_method(method, fal, runner, seed)
                    n_sims += len(res.evaluations)
                    by_seed.append("-" if res.first_violation is None else str(res.first_violation))
                    if res.first_violation is not None:
                        firsts.append(res.first_violation)
                sims += n_sims
                med = f"{statistics.median(firsts):g}" if firsts else "-"
                span = f"{min(firsts)}-{max(firsts)}" if firsts else "-"
                rows.append((name, method, fal.budget, f"{len(firsts)}/{len(seeds)}", med, span, n_sims,
                             time.perf_counter() - t0, " ".join(by_seed)))
                print(f"  {name} {method}: {len(firsts)}/{len(seeds)} falsified, median {med}", file=sys.stderr)
        fal = load_falsification(ROOT / "scenarios" / f"{NO_VIOLATION}.toml")
        runner = runner_for(fal)
        bests = []
        for method in methods:
            res = run_method(method, fal, runner, seeds[0])
            sims += len(res.evaluations)
            rob = min((e.robustness for e in res.evaluations if e.robustness is not None), default=None)
            bests.append((method, res.falsified, len(res.evaluations), rob))
    wall = time.perf_counter() - t_start

    print(f"\nFalsification over {len(seeds)} seeds ({seeds[0]}..{seeds[-1]}), stop at the first violation, "
          f"{args.workers} Dask workers, native engine")
    print("| problem | optimiser | budget | falsified | median sims to 1st violation | range | sims run | wall [s] |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r[0]} | {r[1]} | {r[2]} | {r[3]} | {r[4]} | {r[5]} | {r[6]} | {r[7]:.1f} |")
    print("\nSimulations to the first violation, seed by seed ('-': none within the budget):")
    for r in rows:
        print(f"  {r[0]} {r[1]}: {r[8]}")
    print(f"\n{NO_VIOLATION} (no violation expected), seed {seeds[0]}:")
    print("| optimiser | falsified | sims | best robustness |")
    print("|---|---|---|---|")
    for method, falsified, n, rob in bests:
        print(f"| {method} | {'yes' if falsified else 'no'} | {n} | {'undefined' if rob is None else f'{rob:+.6g}'} |")
    print(f"\n{sims} simulations in {wall:.1f} s ({sims / wall:.1f} per second, cluster start included)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
