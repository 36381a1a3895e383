"""Requirements in Signal Temporal Logic: the ``[[requirement]]`` text, checked and compiled with rtamt.

A requirement is rtamt's discrete-time STL (https://github.com/nickovic/rtamt) over the recorded
columns of a run, by their timeseries.csv names (``phi``, ``psi_ref``, ``tau_phi``, ``f1``, ...), plus
the tracking errors ``e_phi``, ``e_theta``, ``e_psi`` = reference - angle [rad]. Time bounds are in
seconds (``always[2:10](abs(e_psi) <= 0.001)``; a unit ``s``, ``ms``, ``us`` or ``ns`` may follow a
number).

rtamt's discrete-time semantics wants every bound to be a multiple of the sampling period, which a
bound in seconds seldom is (2 s / 0.003 s). So the bounds are turned into sample offsets here: a
window [a, b] from sample j holds the samples i with a <= (i - j) Ts <= b, that is the offsets
ceil(a / Ts) .. floor(b / Ts) (to 1e-9 of a sample, so that 0.3 s at Ts = 0.003 s is 100, not 99),
and rtamt evaluates over the sample index with a period of 1. That is exact at every nesting depth,
and makes ``always[a:b](c - abs(x) >= 0)`` at t = 0 the minimum of c - |x| over the samples in [a, b].
"""

from __future__ import annotations

import logging
import math
import re
from dataclasses import dataclass

from trirotor.spec.schema import did_you_mean

_AXES = ("phi", "theta", "psi")
#: Every column a run can record (timeseries.csv), less ``time``: the master's COLUMNS and its
#: optional columns (tests/test_requirements.py checks that the two lists agree).
RECORDED_NAMES = frozenset(
    [*_AXES, *(f"{a}_dot" for a in _AXES), *(f"{a}_ref" for a in _AXES), *(f"tau_{a}" for a in _AXES),
     "f1", "f2", "f3", *(f"h_{a}" for a in _AXES), *(f"tau_d_{a}" for a in _AXES),
     *(f"h_hat_{a}" for a in _AXES), *(f"S_{a}" for a in _AXES), *(f"{a}_dot_ref" for a in _AXES),
     "f1_applied", "f2_applied", "f3_applied", "alpha_applied", "alpha",
     *(f"{a}_meas" for a in _AXES), *(f"{a}_dot_meas" for a in _AXES)])
#: The tracking errors e = reference - angle [rad] a requirement may read besides the columns.
TRACKING_ERRORS = frozenset(f"e_{a}" for a in _AXES)

__all__ = ["StlProblem", "CompiledStl", "compile_stl", "stl_signals", "RECORDED_NAMES", "TRACKING_ERRORS"]

#: rtamt's operator words and type names: never signals.
KEYWORDS = frozenset("""
    always eventually historically once since until unless next prev and or not implies iff xor
    rise fall abs sqrt exp pow true false TRUE FALSE G F H O S U W X Y s ms us ns ps
    const real float long complex int bool input output internal assertion specification from import topic
""".split())

_UNITS = {"": 1.0, "s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9, "ps": 1e-12}
_NUMBER = r"[0-9]+(?:\.[0-9]*)?(?:[eE][+-]?[0-9]+)?|\.[0-9]+(?:[eE][+-]?[0-9]+)?"
_BOUND = re.compile(rf"\[\s*({_NUMBER})\s*(ps|ns|us|ms|s)?\s*:\s*({_NUMBER}|inf)?\s*(ps|ns|us|ms|s)?\s*\]")
_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


class StlProblem(ValueError):
    """A requirement's text cannot be used: syntax, an unknown signal, a bound holding no sample."""


@dataclass(frozen=True)
class CompiledStl:
    """A requirement ready to evaluate: its text with the bounds in samples (``sample_text``), the
    signals it reads, and the longest time it looks ahead of its evaluation instant [s]."""

    text: str
    sample_text: str
    signals: tuple[str, ...]
    horizon: float

    def monitor(self):
        """A fresh rtamt.StlDiscreteTimeSpecification of the requirement over the sample index."""
        return _parse(self.sample_text, self.signals)


def stl_signals(text: str) -> list[str]:
    """The signal names a requirement reads (identifiers that are not rtamt words), in order."""
    found: list[str] = []
    for word in _IDENT.findall(_BOUND.sub(" ", text)):
        if word not in KEYWORDS and word not in found:
            found.append(word)
    return found


def _to_samples(match: re.Match, Ts: float, horizon: list[float]) -> str:
    lo_s = float(match.group(1)) * _UNITS[match.group(2) or ""]
    if match.group(3) in (None, "inf"):
        raise StlProblem(f"the bound {match.group(0)} has no finite end: write an end time in seconds "
                         "(or leave the bound out for the whole run)")
    hi_s = float(match.group(3)) * _UNITS[match.group(4) or ""]
    if hi_s < lo_s:
        raise StlProblem(f"the bound {match.group(0)} ends before it starts")
    lo = math.ceil(lo_s / Ts - 1e-9)
    hi = math.floor(hi_s / Ts + 1e-9)
    if hi < lo:
        raise StlProblem(f"the bound {match.group(0)} holds no sample at Ts = {Ts:g} s")
    horizon.append(hi_s)
    return f"[{lo}:{hi}]"


def compile_stl(text: str, Ts: float, known: frozenset[str] | None = None) -> CompiledStl:
    """Check a requirement's text for a run sampled every ``Ts`` [s] and compile it; ``known``:
    the signal names it may read (default: every recorded column and the tracking errors).
    Raises StlProblem with what is wrong."""
    if not text.strip():
        raise StlProblem("the requirement is empty")
    names = stl_signals(text)
    allowed = (RECORDED_NAMES | TRACKING_ERRORS) if known is None else known
    unknown = [n for n in names if n not in allowed]
    if unknown:
        raise StlProblem(f"unknown signal '{unknown[0]}'{did_you_mean(unknown[0], allowed)}; a requirement "
                         "reads the recorded columns (timeseries.csv names) and e_phi, e_theta, e_psi")
    if not names:
        raise StlProblem("the requirement reads no signal")
    horizon: list[float] = []
    sample_text = _BOUND.sub(lambda m: _to_samples(m, Ts, horizon), text)
    _parse(sample_text, tuple(names))  # raises StlProblem on a syntax error
    return CompiledStl(text, sample_text, tuple(names), max(horizon, default=0.0))


def _parse(sample_text: str, signals: tuple[str, ...]):
    try:
        import rtamt
    except ImportError as exc:  # rtamt 0.4 runs on Python < 3.13 (its parser needs typing.io)
        raise StlProblem(f"[[requirement]] needs the package rtamt, which cannot be imported here ({exc}); "
                         f"it installs with trirotor on Python 3.11 and 3.12") from None

    spec = rtamt.StlDiscreteTimeSpecification()
    for name in signals:
        spec.declare_var(name, "float")
    spec.spec = sample_text
    spec.set_sampling_period(1, "s", 0.1)
    logger = logging.getLogger()
    level = logger.level
    try:
        logger.setLevel(logging.ERROR)  # rtamt warns on the root logger about what we handle here
        spec.parse()
    except Exception as exc:  # noqa: BLE001 - rtamt's parser raises RTAMTException and others
        message = str(exc).replace("RTAMT Exception: ", "").split("\n")[0]
        message = message.split(" expecting ")[0]  # rtamt lists every token it could take
        raise StlProblem(f"not rtamt STL: {message}") from None
    finally:
        logger.setLevel(level)
    return spec
