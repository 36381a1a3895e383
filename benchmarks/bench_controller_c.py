"""One controller step and one thrust allocation: the C library from a C loop, through the ctypes
binding, and in Python.

    .venv/bin/python benchmarks/bench_controller_c.py [--steps 20000] [--c-steps 400000] [--repeats 7]

Times (ns per step, best and median of ``repeats``):
- "C loop": a small C driver (written to a temporary folder, compiled with the library's own flags,
  trirotor_control.cbuild.C_FLAGS) calls smc_tde_step over a precomputed input sequence and reads
  CLOCK_MONOTONIC around the loop;
- "ctypes": CSmcTdeController.step from a Python loop (what the co-simulation master pays);
- "Python": SmcTdeController.step from the same loop.
The input sequence is the tracking trajectory of benchmarks/bench_controller.py.

The thrust allocator (ThrustAllocator / CThrustAllocator / thrust_alloc_allocate) is timed the same
way per call, on demands drawn around hover: without limits (the closed form only), with the
limits of scenarios/hover_tail_servo.toml and demands inside them (closed form and limit check),
and with demands that saturate (the three priority stages).

Floating-point operations per step are COUNTED, not estimated: the Python step is run on inputs of
a float subclass whose arithmetic, comparison and math-function calls increment counters (the C
step is a transcription of it, operation for operation, so the counts are the C's as well).
Operations on constants only (1/Ix, ... computed at construction) are not per-step and not
counted; the counts are for a step with the TDE active (k > n, so the optional h_hat filter, when
set, is active too). Not a test: numbers depend on
the machine and its load.
"""

from __future__ import annotations

import argparse
import collections
import gc
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from trirotor_control import SmcTdeController, SmcTdeParams  # noqa: E402
from trirotor_control import cbuild, smc_tde  # noqa: E402
from trirotor_control import ThrustAllocator  # noqa: E402
from trirotor_control.c_binding import CSmcTdeController, CThrustAllocator, allocation_sources, c_sources  # noqa: E402

CASES = [
    ("sign, L=Ts", dict()),
    ("tanh, L=Ts", dict(switching="tanh", phi_b=0.05)),
    ("sign, L=2Ts", dict(L=0.006)),
    ("sat, L=Ts", dict(switching="sat", phi_b=0.05)),
    ("sign, no TDE", dict(use_tde=False)),
    ("sign, filter", dict(tde_filter_tau=0.01)),
]
_MODES = {"sign": "SMC_TDE_SIGN", "sat": "SMC_TDE_SAT", "tanh": "SMC_TDE_TANH"}

C_DRIVER = r"""
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "smc_tde.h"

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

static int cmp(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv)
{
    int steps = argc == 8 ? atoi(argv[1]) : 1, repeats = argc == 8 ? atoi(argv[2]) : 1, r, k, i;
    double *in = malloc(sizeof(double) * 16 * (size_t)steps), times[64], sink = 0.0;
    const double amp[3] = {0.17, -0.17, 0.52}, pi = 3.14159265358979323846;
    smc_tde_params p;
    smc_tde_controller c;
    smc_tde_params_default(&p);
    if (argc != 8 || in == NULL || repeats > 64) return 2;
    p.L = atof(argv[3]);
    p.switching = atoi(argv[4]);
    p.phi_b = atof(argv[5]);
    p.use_tde = atoi(argv[6]);
    p.tde_filter_tau = atof(argv[7]);
    for (k = 0; k < steps; k++) { /* the trajectory of bench_controller.make_inputs */
        double t = k * p.Ts, s = sin(pi * t), co = cos(pi * t), *v = in + 16 * k;
        v[0] = t;
        for (i = 0; i < 3; i++) {
            v[7 + i] = amp[i] * s;
            v[10 + i] = amp[i] * pi * co;
            v[13 + i] = -amp[i] * pi * pi * s;
            v[1 + i] = v[7 + i] + 0.01 * sin(7.0 * t + i);
            v[4 + i] = v[10 + i] + 0.05 * cos(5.0 * t + i);
        }
    }
    for (r = 0; r < repeats; r++) {
        double t0, t1, u[3];
        if (smc_tde_init(&c, &p, 1e-3) != SMC_TDE_OK) return 3;
        t0 = now_ns();
        for (k = 0; k < steps; k++) {
            if (smc_tde_step_packed(&c, in + 16 * k, u) != SMC_TDE_OK) return 4;
            sink += u[0];
        }
        t1 = now_ns();
        times[r] = (t1 - t0) / steps;
    }
    qsort(times, (size_t)repeats, sizeof times[0], cmp);
    printf("%.3f %.3f %g\n", times[0], times[repeats / 2], sink);
    free(in);
    return 0;
}
"""


def make_inputs(p: SmcTdeParams, steps: int) -> list:
    """The tracking trajectory of benchmarks/bench_controller.py (the C driver builds the same)."""
    amp = (0.17, -0.17, 0.52)
    out = []
    for k in range(steps):
        t = k * p.Ts
        s, c = math.sin(math.pi * t), math.cos(math.pi * t)
        x1d = tuple(a * s for a in amp)
        x2d = tuple(a * math.pi * c for a in amp)
        x2dd = tuple(-a * math.pi**2 * s for a in amp)
        x1 = tuple(v + 0.01 * math.sin(7.0 * t + i) for i, v in enumerate(x1d))
        x2 = tuple(v + 0.05 * math.cos(5.0 * t + i) for i, v in enumerate(x2d))
        out.append((t, x1, x2, x1d, x2d, x2dd))
    return out


def time_python_loop(make_ctl, inputs) -> float:
    """Mean ns per step of one repeat (a fresh controller, the loop timed as a whole)."""
    step = make_ctl().step
    gc.disable()
    try:
        t0 = time.perf_counter_ns()
        for t, x1, x2, x1d, x2d, x2dd in inputs:
            step(t, x1, x2, x1d, x2d, x2dd)
        t1 = time.perf_counter_ns()
    finally:
        gc.enable()
    return (t1 - t0) / len(inputs)


def build_c_driver(folder: Path) -> Path:
    header, source = c_sources()
    driver = folder / "bench_driver.c"
    driver.write_text(C_DRIVER)
    exe = folder / "bench_driver"
    cc = cbuild.compiler()
    flags = [f for f in cbuild.C_FLAGS if f not in ("-fPIC", "-Wpedantic")]
    subprocess.run([*cc, *flags, f"-I{header.parent}", str(driver), str(source), "-o", str(exe), "-lm"],
                   check=True)
    return exe


def time_c_loop(exe: Path, p: SmcTdeParams, steps: int, repeats: int) -> tuple[float, float]:
    args = [str(steps), str(repeats), repr(p.L), str(smc_tde._MODE[p.switching]),
            repr(p.phi_b or 0.0), str(int(p.use_tde)), repr(p.tde_filter_tau or 0.0)]
    best, median, _ = subprocess.run([str(exe), *args], check=True, capture_output=True,
                                     text=True).stdout.split()
    return float(best), float(median)


# ---------------------------------------------------------------- flop count
class _Counter(collections.Counter):
    pass


COUNTS = _Counter()


def _binary(kind: str, name: str):
    op = getattr(float, name)

    def f(a, b):
        COUNTS[kind] += 1
        return CF(op(a, b))
    return f


def _compare(name: str):
    op = getattr(float, name)

    def f(a, b):
        COUNTS["compare"] += 1
        return op(a, b)
    return f


class CF(float):
    """A float that counts the operations done on it."""

    __add__ = _binary("add/sub", "__add__")
    __radd__ = _binary("add/sub", "__radd__")
    __sub__ = _binary("add/sub", "__sub__")
    __rsub__ = _binary("add/sub", "__rsub__")
    __mul__ = _binary("mul", "__mul__")
    __rmul__ = _binary("mul", "__rmul__")
    __truediv__ = _binary("div", "__truediv__")
    __rtruediv__ = _binary("div", "__rtruediv__")
    __lt__ = _compare("__lt__")
    __le__ = _compare("__le__")
    __gt__ = _compare("__gt__")
    __ge__ = _compare("__ge__")
    __eq__ = _compare("__eq__")
    __ne__ = _compare("__ne__")
    __hash__ = float.__hash__

    def __neg__(self):
        COUNTS["neg/abs"] += 1
        return CF(-float(self))

    def __abs__(self):
        COUNTS["neg/abs"] += 1
        return CF(abs(float(self)))


def _counted(fn):
    def f(x):
        COUNTS[fn.__name__] += 1
        return CF(fn(float(x)))
    return f


def count_flops(p: SmcTdeParams) -> dict:
    """Operations of one step with the TDE (and its filter, if set) active (the (n+2)-th step), by kind."""
    saved = (smc_tde.sin, smc_tde.cos, smc_tde.tanh)
    smc_tde.sin, smc_tde.cos, smc_tde.tanh = _counted(math.sin), _counted(math.cos), _counted(math.tanh)
    try:
        ctl = SmcTdeController(p)
        inputs = make_inputs(p, p.n + 2)
        for k, (t, *vecs) in enumerate(inputs):
            COUNTS.clear()
            ctl.step(CF(t), *(tuple(CF(v) for v in vec) for vec in vecs))
    finally:
        smc_tde.sin, smc_tde.cos, smc_tde.tanh = saved
    return dict(COUNTS)


# ---------------------------------------------------------------- thrust allocation
ALLOC_LIMITS = dict(f_min=0.5, f_max=8.0, alpha_min=-0.6, alpha_max=0.6)  # scenarios/hover_tail_servo.toml
ALLOC_CASES = [
    ("no limits", dict(), 0.3),
    ("limits, inside", ALLOC_LIMITS, 0.3),
    ("limits, saturated", ALLOC_LIMITS, 6.0),
]

ALLOC_DRIVER = r"""
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "thrust_allocation.h"

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

static int cmp(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* argv: calls repeats f_min f_max alpha_min alpha_max, then the demands (tau[3], T) on stdin */
int main(int argc, char **argv)
{
    int calls = argc == 7 ? atoi(argv[1]) : 1, repeats = argc == 7 ? atoi(argv[2]) : 1, n = 0, r, k;
    double *in = malloc(sizeof(double) * 4 * 4096), times[64], sink = 0.0;
    thrust_alloc_params p;
    thrust_alloc a;
    thrust_alloc_result out;
    if (argc != 7 || in == NULL || repeats > 64) return 2;
    thrust_alloc_params_default(&p);
    p.f_min = atof(argv[3]);
    p.f_max = atof(argv[4]);
    p.alpha_min = atof(argv[5]);
    p.alpha_max = atof(argv[6]);
    if (thrust_alloc_init(&a, &p) != THRUST_ALLOC_OK) return 3;
    while (n < 4096 && scanf("%lf %lf %lf %lf", in + 4 * n, in + 4 * n + 1, in + 4 * n + 2, in + 4 * n + 3) == 4) n++;
    if (n == 0) return 4;
    for (r = 0; r < repeats; r++) {
        double t0 = now_ns(), t1;
        for (k = 0; k < calls; k++) {
            const double *d = in + 4 * (k % n);
            if (thrust_alloc_allocate(&a, d, d[3], &out) != THRUST_ALLOC_OK) return 5;
            sink += out.f[2];
        }
        t1 = now_ns();
        times[r] = (t1 - t0) / calls;
    }
    qsort(times, (size_t)repeats, sizeof times[0], cmp);
    printf("%.3f %.3f %g\n", times[0], times[repeats / 2], sink);
    free(in);
    return 0;
}
"""


def allocation_demands(scale: float, count: int = 1024) -> list[tuple[tuple[float, float, float], float]]:
    """Torque demands of std ``scale`` N m around hover (T = 1.5 kg x g), deterministic."""
    import random

    rnd = random.Random(12)
    hover = 1.5 * 9.80665
    return [(tuple(rnd.gauss(0.0, scale) for _ in range(3)), hover * rnd.uniform(0.8, 1.2)) for _ in range(count)]


def time_allocation_c(exe: Path, kw: dict, demands, calls: int, repeats: int) -> tuple[float, float]:
    inf = math.inf
    args = [str(calls), str(repeats), repr(kw.get("f_min", -inf)), repr(kw.get("f_max", inf)),
            repr(kw.get("alpha_min", -inf)), repr(kw.get("alpha_max", inf))]
    text = "\n".join(" ".join(repr(v) for v in (*tau, T)) for tau, T in demands) + "\n"
    best, median, _ = subprocess.run([str(exe), *args], input=text, check=True, capture_output=True,
                                     text=True).stdout.split()
    return float(best), float(median)


def time_allocation_python(allocator, demands, repeats: int) -> tuple[float, float]:
    allocate = allocator.allocate
    runs = []
    for _ in range(repeats):
        gc.disable()
        try:
            t0 = time.perf_counter_ns()
            for tau, T in demands:
                allocate(tau, T)
            t1 = time.perf_counter_ns()
        finally:
            gc.enable()
        runs.append((t1 - t0) / len(demands))
    return min(runs), statistics.median(runs)


def bench_allocation(folder: Path, calls: int, repeats: int) -> None:
    header, source = allocation_sources()
    driver = folder / "bench_alloc.c"
    driver.write_text(ALLOC_DRIVER)
    exe = folder / "bench_alloc"
    cc = cbuild.compiler()
    flags = [f for f in cbuild.C_FLAGS if f not in ("-fPIC", "-Wpedantic")]
    subprocess.run([*cc, *flags, f"-I{header.parent}", str(driver), str(source), "-o", str(exe), "-lm"], check=True)
    hdr = f"{'allocation':<18} {'C loop ns':>17} {'ctypes ns':>17} {'Python ns':>17}  {'saturated':>9}"
    print("\n" + hdr)
    print(" " * 19 + f"{'best / median':>17} {'best / median':>17} {'best / median':>17}")
    print("-" * len(hdr))
    for name, kw, scale in ALLOC_CASES:
        demands = allocation_demands(scale)
        py = ThrustAllocator(**kw)
        sat = sum(py.allocate(tau, T).saturated for tau, T in demands) / len(demands)
        cells = [time_allocation_c(exe, kw, demands, calls, repeats),
                 time_allocation_python(CThrustAllocator(**kw), demands, repeats),
                 time_allocation_python(py, demands, repeats)]
        print(f"{name:<18} " + " ".join(f"{b:7.1f} / {m:7.1f}" for b, m in cells) + f"  {sat:9.0%}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000, help="steps per Python-loop repeat")
    ap.add_argument("--c-steps", type=int, default=400000, help="steps per C-loop repeat")
    ap.add_argument("--repeats", type=int, default=7)
    a = ap.parse_args(argv)

    print(f"python {platform.python_version()}, {os.cpu_count()} CPUs, {platform.machine()}; "
          f"C flags {' '.join(cbuild.C_FLAGS)}")
    print(f"C loop: {a.c_steps} steps x {a.repeats}; Python loops: {a.steps} steps x {a.repeats}\n")
    hdr = (f"{'case':<13} {'C loop ns':>17} {'ctypes ns':>17} {'Python ns':>17}   "
           f"{'flops':>5} {'(+-, *, /)':>13} {'libm':>5} {'cmp':>4}")
    print(hdr)
    print(" " * 14 + f"{'best / median':>17} {'best / median':>17} {'best / median':>17}")
    print("-" * len(hdr))
    with tempfile.TemporaryDirectory() as tmp:
        exe = build_c_driver(Path(tmp))
        for name, kw in CASES:
            p = SmcTdeParams(**kw)
            inputs = make_inputs(p, a.steps)
            c_best, c_med = time_c_loop(exe, p, a.c_steps, a.repeats)
            row = [f"{c_best:7.1f} / {c_med:7.1f}"]
            for make in (lambda p=p: CSmcTdeController(p), lambda p=p: SmcTdeController(p)):
                runs = [time_python_loop(make, inputs) for _ in range(a.repeats)]
                row.append(f"{min(runs):7.1f} / {statistics.median(runs):7.1f}")
            n = count_flops(p)
            arith = (n.get("add/sub", 0), n.get("mul", 0), n.get("div", 0))
            libm = n.get("sin", 0) + n.get("cos", 0) + n.get("tanh", 0)
            print(f"{name:<13} {row[0]:>17} {row[1]:>17} {row[2]:>17}   {sum(arith):5d} "
                  f"{'(%d, %d, %d)' % arith:>13} {libm:5d} {n.get('compare', 0):4d}")
        bench_allocation(Path(tmp), a.c_steps, a.repeats)
    print("\nflops: additions/subtractions, multiplications and divisions per step, TDE active, including the "
          "finiteness guards\n(16 +- on the inputs, 3 on the torque) and the time check (2); libm: sin/cos/tanh "
          "calls; cmp: comparisons.")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
