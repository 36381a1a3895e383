"""Monte Carlo and parameter sweeps of a scenario, run on Dask.

A sweep file (``kind = "trirotor.sweep"``) names a base scenario and the dimensions to vary. Each
dimension addresses a field of the base scenario's raw TOML dict by a dotted path (``plant.Ix``,
``controller.lam[1]``, ``disturbance.h_phi.amplitude``) and gives either a grid (``values``) or a
random draw (``uniform``, ``normal``, ``seeds``); ``relative = true`` makes the number a factor on
the base value. Grids combine as a cartesian product; each grid point is repeated ``runs`` times
with fresh random draws. See docs/sweeps.md.

Determinism: every run's draws come from its own child of ``numpy.random.SeedSequence(seed)``
(``spawn``), made on the client before anything is submitted, so a sweep gives the same per-run
scenarios, and therefore the same results, with one worker or many.

Execution: one task per run. Only paths, dicts and numbers cross process boundaries; each worker
process keeps one :class:`trirotor.master.Simulator` per FMU (path, sha256) and reuses it (the
Simulator resets the FMU instance at every run). Results stream to ``runs.csv`` as they arrive
(flushed per row), so an interrupted sweep loses nothing and ``--resume`` redoes only what is
missing; a worker killed mid-run is replaced by Dask and its task rescheduled.
"""

from __future__ import annotations

import argparse
import atexit
import copy
import csv
import hashlib
import itertools
import json
import math
import os
import re
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Literal, Union

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    StrictBool,
    StrictFloat,
    StrictInt,
    ValidationError,
    field_validator,
    model_validator,
)

from trirotor.scenario import (
    AXES,
    SCENARIO_KIND,
    SWEEP_KIND,
    Scenario,
    ScenarioError,
    format_validation_error,
    parse_scenario,
    read_toml,
    require_kind,
)

from trirotor.cli import EXIT_BAD_INPUT, EXIT_BUILD, EXIT_FAIL, EXIT_PASS
from trirotor.metrics import METRIC_UNITS

#: Metric names in the order of the CSV columns.
METRICS = tuple(METRIC_UNITS)
#: Run statuses: those of RunResult, plus "error" (the task raised) and "worker-error" (the run was
#: lost with its worker more often than Dask allows; such runs are redone by --resume).
LOST = "worker-error"
MAX_RUNS = 1_000_000
PLAN_AT_LOAD = 10_000  # sweeps up to this size are planned (all draws validated) when loaded
FORMAT_VERSION = 1

_PATH_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\[\d+\])*(\.[A-Za-z_][A-Za-z0-9_]*(\[\d+\])*)*$")
_TOKEN_RE = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)|\[(\d+)\]")


# --------------------------------------------------------------------------------------------
# The sweep file schema
# --------------------------------------------------------------------------------------------

class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


class Uniform(_Strict):
    """Uniform draw on [low, high)."""

    low: float
    high: float

    @model_validator(mode="after")
    def _ordered(self) -> "Uniform":
        if not self.low < self.high:
            raise ValueError(f"low ({self.low:g}) must be < high ({self.high:g})")
        return self


class Normal(_Strict):
    """Normal draw N(mean, std^2), truncated to [low, high] when either bound is given."""

    mean: float
    std: float = Field(gt=0)
    low: float | None = None
    high: float | None = None

    @model_validator(mode="after")
    def _bounds(self) -> "Normal":
        if self.low is not None and self.high is not None and not self.low < self.high:
            raise ValueError(f"low ({self.low:g}) must be < high ({self.high:g})")
        pa, pb = self.cdf_bounds()
        if pb - pa < 1e-9:
            raise ValueError(f"the bounds [{self.low}, {self.high}] hold almost none of the "
                             f"distribution's mass (mean {self.mean:g}, std {self.std:g})")
        return self

    def cdf_bounds(self) -> tuple[float, float]:
        from scipy.special import ndtr

        pa = 0.0 if self.low is None else float(ndtr((self.low - self.mean) / self.std))
        pb = 1.0 if self.high is None else float(ndtr((self.high - self.mean) / self.std))
        return pa, pb


PlotMetric = Literal[METRICS]  # type: ignore[valid-type]
GridValue = Union[StrictBool, StrictInt, StrictFloat, str, list[float]]


class Dimension(_Strict):
    """One varied field of the base scenario."""

    path: str = Field(description="dotted path into the scenario's TOML dict, e.g. plant.Ix or "
                                  "controller.lam[1]")
    name: str | None = Field(None, description="column name in runs.csv (default: the path)")
    values: list[GridValue] | None = Field(None, min_length=1, description="grid values")
    uniform: Uniform | None = None
    normal: Normal | None = None
    seeds: StrictBool | None = Field(None, description="draw an integer seed in [0, 2**31 - 1)")
    relative: bool = Field(False, description="the number is a factor on the base value")

    @field_validator("path")
    @classmethod
    def _path_syntax(cls, v: str) -> str:
        if not _PATH_RE.match(v):
            raise ValueError(f"'{v}' is not a field path (names joined by dots, optional [index], "
                             "e.g. plant.Ix, controller.lam[1], criteria[0].max)")
        return v

    @field_validator("name")
    @classmethod
    def _name_ok(cls, v: str | None) -> str | None:
        if v is not None and (not v or v in _FIXED_COLUMNS or ":" in v):
            raise ValueError(f"'{v}' cannot be used as a column name")
        return v

    @model_validator(mode="after")
    def _one_kind(self) -> "Dimension":
        given = [k for k in ("values", "uniform", "normal", "seeds") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of values = [...], uniform = {low, high}, normal = "
                             "{mean, std, low, high} or seeds = true"
                             + (f" (got {', '.join(given)})" if given else ""))
        if self.seeds is False:
            raise ValueError("seeds = false means nothing; remove the dimension or write seeds = true")
        if self.relative:
            if self.seeds:
                raise ValueError("relative = true does not apply to seeds")
            if self.values is not None and not all(_is_number(v) for v in self.values):
                raise ValueError("relative = true needs numeric values (factors on the base value)")
        return self

    @property
    def column(self) -> str:
        return self.name or self.path

    @property
    def is_grid(self) -> bool:
        return self.values is not None

    def draw(self, rng: np.random.Generator) -> Any:
        """One random draw (not for grids)."""
        if self.uniform is not None:
            return float(rng.uniform(self.uniform.low, self.uniform.high))
        if self.normal is not None:
            n = self.normal
            if n.low is None and n.high is None:
                return float(rng.normal(n.mean, n.std))
            from scipy.special import ndtri

            pa, pb = n.cdf_bounds()  # inverse-CDF truncation: one uniform number per draw
            x = n.mean + n.std * float(ndtri(rng.uniform(pa, pb)))
            lo = -math.inf if n.low is None else n.low
            hi = math.inf if n.high is None else n.high
            return min(max(x, lo), hi)
        return int(rng.integers(0, 2**31 - 1))

    def probe_values(self) -> list[Any]:
        """Values checked against the base scenario when the sweep file is loaded."""
        if self.values is not None:
            return list(self.values)
        if self.uniform is not None:
            return [0.5 * (self.uniform.low + self.uniform.high)]
        if self.normal is not None:
            n = self.normal
            lo = -math.inf if n.low is None else n.low
            hi = math.inf if n.high is None else n.high
            return [min(max(n.mean, lo), hi)]
        return [0]


_FIXED_COLUMNS = ("run_id", "grid_index", "repeat", "status", "passed", "failed", "message",
                  "wall_time", "t_end")


class Sweep(_Strict):
    """A sweep file."""

    kind: Literal["trirotor.sweep"]
    name: str = Field("", description="results go to <output>/<name>/ (default: the file's stem)")
    description: str = ""
    base: str = Field(description="base scenario, relative to the sweep file")
    runs: int = Field(1, ge=1, le=MAX_RUNS, description="random repeats per grid point")
    seed: int | None = Field(None, ge=0, description="root of numpy.random.SeedSequence")
    override: dict[str, Any] = Field(default_factory=dict, description="deep-merged into the base")
    dimension: list[Dimension] = Field(min_length=1)
    plot: list[PlotMetric] | None = Field(None, description="metrics in the figures (default: the "
                                                            "criteria's metrics and rms_error)")

    _path: Path = PrivateAttr(default=Path("<sweep>"))
    _base_path: Path = PrivateAttr(default=Path("<base>"))
    _base_data: dict = PrivateAttr(default_factory=dict)
    _base_scenario: Scenario | None = PrivateAttr(default=None)
    _defaults: dict | None = PrivateAttr(default=None)
    _plans: list | None = PrivateAttr(default=None)

    @field_validator("name")
    @classmethod
    def _dir_name(cls, v: str) -> str:
        if v and not re.match(r"^[A-Za-z0-9_.-]+$", v) or v in (".", ".."):
            raise ValueError(f"'{v}' is used as a folder name: letters, digits, '_', '-' and '.' only")
        return v

    @model_validator(mode="after")
    def _consistent(self) -> "Sweep":
        random = [d for d in self.dimension if not d.is_grid]
        if random and self.seed is None:
            raise ValueError("seed is required when a dimension is drawn at random "
                             "(uniform, normal, seeds): write e.g. seed = 1")
        if not random and self.runs > 1:
            raise ValueError(f"runs = {self.runs} would repeat identical runs: no dimension is "
                             "drawn at random (a grid-only sweep runs each grid point once)")
        paths = [d.path for d in self.dimension]
        dup = sorted({p for p in paths if paths.count(p) > 1})
        if dup:
            raise ValueError(f"several dimensions vary the same path: {', '.join(dup)}")
        cols = [d.column for d in self.dimension]
        dup = sorted({c for c in cols if cols.count(c) > 1})
        if dup:
            raise ValueError(f"several dimensions have the same column name: {', '.join(dup)}")
        if self.n_runs > MAX_RUNS:
            raise ValueError(f"the sweep has {self.n_runs} runs; at most {MAX_RUNS} are allowed")
        return self

    # -- derived -------------------------------------------------------------------------------

    @property
    def path(self) -> Path:
        return self._path

    @property
    def base_path(self) -> Path:
        return self._base_path

    @property
    def base_data(self) -> dict:
        """The base scenario's raw dict with ``override`` merged in (a copy)."""
        return copy.deepcopy(self._base_data)

    @property
    def grid(self) -> list[Dimension]:
        return [d for d in self.dimension if d.is_grid]

    @property
    def n_grid(self) -> int:
        return math.prod(len(d.values) for d in self.grid) if self.grid else 1

    @property
    def n_runs(self) -> int:
        return self.n_grid * self.runs

    @property
    def columns(self) -> list[str]:
        """Columns of runs.csv."""
        cols = ["run_id", "grid_index", "repeat"]
        for d in self.dimension:
            cols.append(d.column)
            if d.relative:
                cols.append(f"{d.column}:value")
        cols += ["status", "passed", "failed", "message", "wall_time", "t_end"]
        cols += [f"{m}.{a}" for m in METRICS for a in AXES]
        return cols

    def definition_hash(self) -> str:
        """sha256 of everything that decides the runs: the sweep (less its description) and the
        base scenario's dict. Stored with the results; --resume refuses another hash."""
        blob = {
            "format": FORMAT_VERSION,
            "sweep": self.model_dump(mode="json", exclude={"description", "plot"}),
            "base": self._base_data,
        }
        text = json.dumps(blob, sort_keys=True, default=str, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()


_SWEEP_WORDS: list[str] = sorted(
    set(Sweep.model_fields) | set(Dimension.model_fields) | set(Uniform.model_fields)
    | set(Normal.model_fields)
)


def _format_sweep_error(err: ValidationError) -> list[str]:
    """format_validation_error's lines, with "did you mean" taken from the sweep's own field names."""
    import difflib

    lines = format_validation_error(err)
    out = []
    for e, line in zip(err.errors(include_url=False), lines):
        if e.get("type") == "extra_forbidden":
            bad = str(e["loc"][-1]) if e.get("loc") else "?"
            close = difflib.get_close_matches(bad, _SWEEP_WORDS, n=1, cutoff=0.6)
            line = line.split(": unknown field")[0] + f": unknown field '{bad}'" + (
                f" (did you mean '{close[0]}'?)" if close else "")
        elif e.get("type") == "literal_error" and isinstance(e.get("input"), str):
            expected = re.findall(r"'([^']*)'", str(e.get("ctx", {}).get("expected", "")))
            close = difflib.get_close_matches(e["input"], expected, n=1, cutoff=0.6)
            if close:
                line += f" (did you mean '{close[0]}'?)"
        out.append(line)
    return out


# --------------------------------------------------------------------------------------------
# Paths into the raw scenario dict
# --------------------------------------------------------------------------------------------

def _tokens(path: str) -> list[str | int]:
    return [name if name else int(idx) for name, idx in _TOKEN_RE.findall(path)]


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


class PathError(ValueError):
    """A path does not address a settable field of the scenario dict."""


def _where(tokens: list[str | int], n: int) -> str:
    out = ""
    for t in tokens[:n]:
        out += f"[{t}]" if isinstance(t, int) else (("." if out else "") + t)
    return out or "(top level)"


def get_path(data: Any, path: str) -> Any:
    """The value at ``path`` in ``data``; KeyError/PathError when it is not there."""
    toks = _tokens(path)
    node = data
    for i, t in enumerate(toks):
        if isinstance(t, int):
            if not isinstance(node, list):
                raise PathError(f"{_where(toks, i)} is not a list, so [{t}] cannot index it")
            if t >= len(node):
                raise PathError(f"{_where(toks, i)} has {len(node)} entries; [{t}] is out of range")
            node = node[t]
        else:
            if not isinstance(node, dict):
                raise PathError(f"{_where(toks, i)} is a {type(node).__name__}, not a table")
            if t not in node:
                raise KeyError(t)
            node = node[t]
    return node


def set_path(data: dict, path: str, value: Any, defaults: dict | None = None) -> None:
    """Set ``path`` in ``data`` to ``value``. A missing intermediate table is created when
    ``defaults`` (the validated scenario's full dict) has a table there, e.g. ``plant`` for
    ``plant.Ix`` in a file without ``[plant]``; otherwise it is an error (with a suggestion)."""
    toks = _tokens(path)
    node: Any = data
    dnode: Any = defaults
    for i, t in enumerate(toks):
        if dnode is not None:
            try:
                dnode = dnode[t]
            except (KeyError, IndexError, TypeError):
                dnode = None
        last = i == len(toks) - 1
        if isinstance(t, int):
            if not isinstance(node, list):
                raise PathError(f"{_where(toks, i)} is not a list in the base scenario, so [{t}] "
                                "cannot index it")
            if t >= len(node):
                raise PathError(f"{_where(toks, i)} has {len(node)} entries in the base scenario; "
                                f"[{t}] is out of range")
            if last:
                node[t] = value
            else:
                node = node[t]
        else:
            if not isinstance(node, dict):
                raise PathError(f"{_where(toks, i)} is a {type(node).__name__} in the base scenario, "
                                "not a table")
            if last:
                node[t] = value
            else:
                if t not in node:
                    if isinstance(toks[i + 1], int):
                        raise PathError(f"{_where(toks, i + 1)} is not in the base scenario, so "
                                        f"[{toks[i + 1]}] cannot index it")
                    if defaults is not None and not isinstance(dnode, dict):
                        if dnode is not None:
                            raise PathError(f"{_where(toks, i + 1)} is a {type(dnode).__name__} "
                                            f"(default {dnode!r}), not a table")
                        raise PathError(f"{_where(toks, i + 1)} is not in the base scenario"
                                        + _suggest_key(t, node, defaults, toks[:i])
                                        + "; a path can only change what the base defines "
                                        "(or a field with a default)")
                    node[t] = {}
                node = node[t]


def _suggest_key(word: str, node: dict, defaults: dict, prefix: list) -> str:
    import difflib

    choices = set(node)
    try:
        d = defaults
        for t in prefix:
            d = d[t]
        if isinstance(d, dict):
            choices |= set(d)
    except (KeyError, IndexError, TypeError):
        pass
    close = difflib.get_close_matches(word, sorted(map(str, choices)), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def _deep_merge(base: dict, extra: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in extra.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _base_value(sweep: Sweep, dim: Dimension) -> float:
    """The base value a relative dimension scales: from the file, else the schema's default."""
    try:
        v = get_path(sweep._base_data, dim.path)
    except KeyError:
        assert sweep._base_scenario is not None
        try:
            v = get_path(sweep._defaults, dim.path)
        except KeyError:
            raise PathError("is not set in the base scenario and has no default, so relative = true "
                            "has nothing to scale") from None
    if not _is_number(v):
        what = "unset (no default)" if v is None else f"{v!r}, not a number"
        raise PathError(f"the base value is {what}, so relative = true has nothing to scale")
    return float(v)


def _applied(sweep: Sweep, dim: Dimension, drawn: Any) -> Any:
    if dim.relative:
        return _base_value(sweep, dim) * float(drawn)
    return drawn


# --------------------------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------------------------

def parse_sweep(data: dict[str, Any], path: Path | str = "<sweep>") -> Sweep:
    """Validate a sweep dict and its base scenario; every dimension is tried on the base (grid
    values, a typical draw) so that bad paths are found here. Raises ScenarioError."""
    path = Path(path)
    require_kind(data, path, SWEEP_KIND)
    try:
        sweep = Sweep.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(path, _format_sweep_error(exc)) from None
    if not sweep.name:
        sweep = sweep.model_copy(update={"name": path.stem})
    base_path = (path.parent / sweep.base).resolve() if not Path(sweep.base).is_absolute() \
        else Path(sweep.base)
    if base_path.is_dir():
        raise ScenarioError(path, [f"base: '{sweep.base}' is a directory, not a scenario file"])
    if not base_path.is_file():
        raise ScenarioError(path, [f"base: scenario file '{sweep.base}' not found (looked for {base_path})"])
    base_raw = read_toml(base_path)  # raises ScenarioError naming the base file
    if base_raw.get("kind") != SCENARIO_KIND:
        raise ScenarioError(path, [f"base: '{sweep.base}' is not a scenario file "
                                   f"(kind = \"{SCENARIO_KIND}\")"])
    merged = _deep_merge(base_raw, sweep.override)
    try:
        base_sc = parse_scenario(merged, base_path)
    except ScenarioError as exc:
        where = "override: " if sweep.override else ""
        raise ScenarioError(path, [f"{where}base scenario {base_path.name}: {p}" for p in exc.problems]) \
            from None
    sweep._path = path
    sweep._base_path = base_path
    sweep._base_data = merged
    sweep._base_scenario = base_sc
    sweep._defaults = base_sc.model_dump(mode="python")

    problems: list[str] = []
    for i, dim in enumerate(sweep.dimension):
        for v in dim.probe_values():
            msg = _try_values(sweep, [(dim, v)])
            if msg:
                label = f"dimension[{i}] ({dim.path}"
                label += f" = {v!r})" if dim.is_grid else ")"
                problems.append(f"{label}: {msg}")
                break
    if problems:
        raise ScenarioError(path, problems)
    if sweep.n_runs <= PLAN_AT_LOAD:  # every draw validated here too, so `trirotor check` sees it
        sweep._plans = _plan(sweep)
    return sweep


def load_sweep(path: Path | str) -> Sweep:
    path = Path(path)
    return parse_sweep(read_toml(path), path)


def _scenario_dict(sweep: Sweep, values: list[tuple[Dimension, Any]]) -> tuple[dict, dict[str, Any]]:
    """The raw scenario dict of one run and the applied values of its relative dimensions."""
    data = sweep.base_data
    applied: dict[str, Any] = {}
    for dim, v in values:
        a = _applied(sweep, dim, v)
        if dim.relative:
            applied[f"{dim.column}:value"] = a
        set_path(data, dim.path, a, sweep._defaults)
    return data, applied


def _try_values(sweep: Sweep, values: list[tuple[Dimension, Any]]) -> str | None:
    try:
        data, _ = _scenario_dict(sweep, values)
    except PathError as exc:
        return str(exc)
    try:
        parse_scenario(data, sweep.base_path)
    except ScenarioError as exc:
        return "; ".join(exc.problems)
    return None


# --------------------------------------------------------------------------------------------
# Planning: draws on the client
# --------------------------------------------------------------------------------------------

@dataclass
class PlannedRun:
    """One run: its id, the values drawn for each dimension (the factor for relative ones), the
    applied absolute values of relative dimensions, and the raw scenario dict."""

    run_id: int
    grid_index: int
    repeat: int
    drawn: dict[str, Any]
    applied: dict[str, Any]
    data: dict


def plan_runs(sweep: Sweep) -> list[PlannedRun]:
    """All runs of the sweep, each validated with parse_scenario (ScenarioError on a bad draw).
    Sweeps of up to PLAN_AT_LOAD runs are planned once, when loaded."""
    if sweep._plans is not None:
        return sweep._plans
    return _plan(sweep)


def _plan(sweep: Sweep) -> list[PlannedRun]:
    grid = sweep.grid
    grid_idx = [i for i, d in enumerate(sweep.dimension) if d.is_grid]
    random_idx = [i for i, d in enumerate(sweep.dimension) if not d.is_grid]
    random = bool(random_idx)
    combos = list(itertools.product(*[d.values for d in grid])) if grid else [()]
    children = (np.random.SeedSequence(sweep.seed).spawn(sweep.n_runs) if random
                else [None] * sweep.n_runs)
    plans: list[PlannedRun] = []
    problems: list[str] = []
    for g, combo in enumerate(combos):
        for rep in range(sweep.runs):
            rid = g * sweep.runs + rep
            values: dict[int, Any] = dict(zip(grid_idx, combo))
            if random:
                rng = np.random.default_rng(children[rid])
                for i in random_idx:
                    values[i] = sweep.dimension[i].draw(rng)
            ordered = [(d, values[i]) for i, d in enumerate(sweep.dimension)]
            try:
                data, applied = _scenario_dict(sweep, ordered)
                data["name"] = f"{sweep.name}-{rid:0{len(str(sweep.n_runs - 1))}d}"
                parse_scenario(data, sweep.base_path)
            except (PathError, ScenarioError) as exc:
                what = ", ".join(f"{d.column} = {_fmt(v)}" for d, v in ordered)
                msg = "; ".join(exc.problems) if isinstance(exc, ScenarioError) else str(exc)
                if any(d.normal is not None and d.normal.low is None and d.normal.high is None
                       for d in sweep.dimension):
                    msg += " (hint: bound a normal draw with low/high)"
                problems.append(f"run {rid} ({what}): {msg}")
                if len(problems) >= 5:
                    problems.append("(further runs not checked)")
                    raise ScenarioError(sweep.path, problems) from None
                continue
            plans.append(PlannedRun(rid, g, rep, {d.column: v for d, v in ordered}, applied, data))
    if problems:
        raise ScenarioError(sweep.path, problems)
    return plans


def _fmt(v: Any) -> str:
    return f"{v:.6g}" if isinstance(v, float) else repr(v)


# --------------------------------------------------------------------------------------------
# The worker side
# --------------------------------------------------------------------------------------------

_SIMULATORS: dict[tuple[str, str], Any] = {}


def _close_simulators() -> None:
    while _SIMULATORS:
        _, sim = _SIMULATORS.popitem()
        try:
            sim.close()
        except Exception:  # pragma: no cover - best effort at exit
            pass


def worker_simulator(fmu_path: str, fmu_sha: str):
    """This process's Simulator for an FMU (loaded once per process and FMU sha256)."""
    key = (fmu_path, fmu_sha)
    sim = _SIMULATORS.get(key)
    if sim is None:
        from trirotor.master import Simulator

        for old in [k for k in _SIMULATORS if k[0] == fmu_path]:  # the file was rebuilt
            _SIMULATORS.pop(old).close()
        if not _SIMULATORS:
            atexit.register(_close_simulators)
        sim = Simulator(Path(fmu_path))
        if sim.plant.sha256 != fmu_sha:
            sim.close()
            raise RuntimeError(f"the FMU at {fmu_path} on this worker (sha256 {sim.plant.sha256[:12]}) "
                               f"is not the client's ({fmu_sha[:12]}); workers need the same file")
        _SIMULATORS[key] = sim
    return sim


def worker_probe(fmu_path: str, fmu_sha: str) -> dict[str, Any]:
    """Run on every worker before a sweep: import the harness and load the FMU once."""
    worker_simulator(fmu_path, fmu_sha)
    return {"pid": os.getpid()}


def run_task(fmu_path: str, fmu_sha: str, scenario_data: dict, scenario_path: str, run_id: int) -> dict:
    """One run on a worker: parse the scenario dict, simulate, return plain numbers and strings.
    Never raises: an unexpected exception becomes status 'error' with its message."""
    t0 = time.perf_counter()
    try:
        sim = worker_simulator(fmu_path, fmu_sha)
        sc = parse_scenario(scenario_data, scenario_path)
        res = sim.run(sc)
        failed = [f"{v.metric}.{v.axis}" for v in res.verdicts if not v.passed]
        return {"run_id": run_id, "status": res.status, "message": res.message,
                "passed": bool(res.passed), "failed": failed, "wall_time": res.wall_time,
                "t_end": res.t_end, "metrics": res.metrics, "pid": os.getpid()}
    except Exception as exc:  # noqa: BLE001 - recorded, never lost
        return {"run_id": run_id, "status": "error", "message": f"{type(exc).__name__}: {exc}",
                "passed": False, "failed": [], "wall_time": time.perf_counter() - t0, "t_end": 0.0,
                "metrics": {}, "pid": os.getpid()}


# --------------------------------------------------------------------------------------------
# The results folder
# --------------------------------------------------------------------------------------------

def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "True" if v else "False"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, list):
        return json.dumps(v)
    return str(v).replace("\r", " ").replace("\n", " | ")


def _row(plan: PlannedRun, res: dict) -> dict[str, str]:
    row: dict[str, Any] = {"run_id": plan.run_id, "grid_index": plan.grid_index, "repeat": plan.repeat}
    row.update(plan.drawn)
    row.update(plan.applied)
    row.update(status=res["status"], passed=res["passed"], failed=";".join(res.get("failed", [])),
               message=res.get("message", ""), wall_time=res.get("wall_time"), t_end=res.get("t_end"))
    metrics = res.get("metrics") or {}
    for m in METRICS:
        for a in AXES:
            row[f"{m}.{a}"] = (metrics.get(a) or {}).get(m)
    return {k: _cell(v) for k, v in row.items()}


def read_runs(path: Path, columns: list[str] | None = None) -> list[dict[str, str]]:
    """The complete rows of a runs.csv (a row cut short by an interruption is dropped)."""
    if not path.is_file():
        return []
    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if header is None:
            return []
        if columns is not None and header != columns:
            raise ValueError("its columns differ from this sweep's")
        rows = []
        for rec in reader:
            if len(rec) != len(header):
                continue
            row = dict(zip(header, rec))
            if not row["run_id"].isdigit() or row["status"] == "":
                continue
            rows.append(row)
    return rows


class RunsWriter:
    """runs.csv, one row per finished run, flushed as each arrives."""

    def __init__(self, path: Path, columns: list[str], keep: list[dict[str, str]] | None = None):
        self.path = path
        self.columns = columns
        tmp = path.with_suffix(".csv.tmp")
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            w = csv.DictWriter(fh, fieldnames=columns)
            w.writeheader()
            for row in keep or []:
                w.writerow(row)
        os.replace(tmp, path)
        self._fh = open(path, "a", newline="", encoding="utf-8")
        self._w = csv.DictWriter(self._fh, fieldnames=columns)

    def write(self, row: dict[str, str]) -> None:
        self._w.writerow(row)
        self._fh.flush()

    def close(self) -> None:
        self._fh.close()


# --------------------------------------------------------------------------------------------
# Progress
# --------------------------------------------------------------------------------------------

class Progress:
    """``done / failed / remaining`` on stderr: a live line on a terminal, else about every 10 %."""

    def __init__(self, total: int, already: int = 0, stream=None, enabled: bool = True):
        self.total, self.done, self.failed = total, already, 0
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0 = time.perf_counter()
        self._next = already + max(1, total // 10)

    def update(self, ok: bool) -> None:
        self.done += 1
        self.failed += 0 if ok else 1
        if not self.enabled:
            return
        line = (f"runs: {self.done}/{self.total} done, {self.failed} failed, "
                f"{self.total - self.done} remaining ({time.perf_counter() - self.t0:.1f} s)")
        if self.tty:
            self.stream.write("\r" + line + ("\n" if self.done == self.total else ""))
            self.stream.flush()
        elif self.done >= self._next or self.done == self.total:
            self._next = self.done + max(1, self.total // 10)
            print(line, file=self.stream, flush=True)


# --------------------------------------------------------------------------------------------
# Running
# --------------------------------------------------------------------------------------------

@dataclass
class SweepOutcome:
    outdir: Path
    total: int
    rows: list[dict[str, str]]
    summary: dict[str, Any]
    ran: int = 0
    wall_time: float = 0.0

    @property
    def all_passed(self) -> bool:
        return len(self.rows) == self.total and all(r["passed"] == "True" for r in self.rows)


class SweepRefused(ValueError):
    """The results folder holds something this sweep must not overwrite or continue."""


def _prepare_outdir(sweep: Sweep, outdir: Path, resume: bool, fmu_sha: str) -> list[dict[str, str]]:
    """Check/initialise the results folder; returns the rows already finished (for --resume)."""
    outdir.mkdir(parents=True, exist_ok=True)
    runs_csv, manifest = outdir / "runs.csv", outdir / "sweep.json"
    h = sweep.definition_hash()
    keep: list[dict[str, str]] = []
    if resume and runs_csv.exists():
        if not manifest.is_file():
            raise SweepRefused(f"{runs_csv}: cannot resume: {manifest.name} (the sweep's hash) is missing")
        try:
            old = json.loads(manifest.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise SweepRefused(f"{manifest}: unreadable ({exc})") from None
        if old.get("hash") != h:
            raise SweepRefused(
                f"{runs_csv}: cannot resume: it comes from a different sweep definition (hash "
                f"{str(old.get('hash'))[:12]}, this sweep {h[:12]}); the sweep file or its base "
                f"scenario changed. Remove {outdir} or write to another folder with -o.")
        try:
            rows = read_runs(runs_csv, sweep.columns)
        except ValueError as exc:
            raise SweepRefused(f"{runs_csv}: cannot resume: {exc}") from None
        seen: set[int] = set()
        for r in rows:
            rid = int(r["run_id"])
            if r["status"] != LOST and rid < sweep.n_runs and rid not in seen:
                seen.add(rid)
                keep.append(r)
        if old.get("fmu_sha256") not in (None, fmu_sha):
            print(f"warning: {outdir}: the FMU changed since the sweep started "
                  f"({str(old.get('fmu_sha256'))[:12]} -> {fmu_sha[:12]}); earlier runs used the old one",
                  file=sys.stderr)
    elif runs_csv.exists():
        prev = runs_csv.with_name("runs.prev.csv")
        os.replace(runs_csv, prev)
        print(f"note: {runs_csv} existed; moved to {prev.name} (use --resume to continue a sweep)",
              file=sys.stderr)
    manifest.write_text(json.dumps({
        "sweep": sweep.name, "hash": h, "sweep_file": str(sweep.path), "base": str(sweep.base_path),
        "runs": sweep.n_runs, "fmu_sha256": fmu_sha, "definition": sweep.model_dump(mode="json"),
    }, indent=2) + "\n")
    return keep


def _local_cluster(workers: int | None):
    import logging

    from distributed import LocalCluster

    n = workers if workers else (os.cpu_count() or 1)
    return LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                        silence_logs=logging.ERROR)


def run_sweep(
    sweep: Sweep,
    outdir: Path,
    fmu: Path,
    *,
    client=None,
    scheduler: str | None = None,
    workers: int | None = None,
    resume: bool = False,
    task: Callable[..., dict] | None = None,
    figures: bool = True,
    progress: bool = True,
    plans: list[PlannedRun] | None = None,
) -> SweepOutcome:
    """Run a sweep and write ``outdir``: runs.csv (streamed), sweep.json, summary.json, figures.

    ``client``: an existing distributed.Client (kept open); else ``scheduler`` (an address) or a
    LocalCluster of ``workers`` processes (default: one per core) is started and closed here.
    ``task`` replaces :func:`run_task` (same signature; for tests). Raises SweepRefused and
    ScenarioError on bad input, RuntimeError when the workers cannot run the FMU.
    """
    from trirotor.plant import sha256_of

    fmu = Path(fmu).resolve()
    sha = sha256_of(fmu)
    plans = plans if plans is not None else plan_runs(sweep)
    keep = _prepare_outdir(sweep, outdir, resume, sha)
    done_ids = {int(r["run_id"]) for r in keep}
    todo = [p for p in plans if p.run_id not in done_ids]
    writer = RunsWriter(outdir / "runs.csv", sweep.columns, keep)
    if resume and keep:
        print(f"resuming: {len(keep)} of {sweep.n_runs} runs already done, {len(todo)} to go",
              file=sys.stderr)
    t0 = time.perf_counter()
    cluster = own_client = None
    try:
        if todo:
            if client is None:
                from distributed import Client

                if scheduler:
                    try:
                        own_client = Client(scheduler, timeout="20s")
                    except OSError as exc:
                        raise SweepRefused(f"cannot reach the Dask scheduler {scheduler}: {exc}") \
                            from None
                else:
                    cluster = _local_cluster(workers)
                    own_client = Client(cluster)
                client = own_client
            _check_workers(client, str(fmu), sha)
            _execute(client, sweep, todo, writer, str(fmu), sha, task or run_task,
                     Progress(sweep.n_runs, len(keep), enabled=progress))
    finally:
        writer.close()
        if own_client is not None:
            own_client.close()
        if cluster is not None:
            cluster.close()
    wall = time.perf_counter() - t0
    rows = sorted(read_runs(outdir / "runs.csv", sweep.columns), key=lambda r: int(r["run_id"]))
    summary = summarize(sweep, rows, wall_time=wall, ran=len(todo))
    (outdir / "summary.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    if figures:
        summary["figures"] = write_figures(sweep, rows, outdir)
        (outdir / "summary.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    return SweepOutcome(outdir, sweep.n_runs, rows, summary, len(todo), wall)


def _check_workers(client, fmu: str, sha: str) -> None:
    """Every worker must import the harness and load this FMU (a shared file system)."""
    try:
        client.wait_for_workers(1, timeout=60)
        client.run(worker_probe, fmu, sha)
    except Exception as exc:
        raise RuntimeError(f"the Dask workers cannot run the FMU: {type(exc).__name__}: {exc} "
                           "(each worker needs this project installed and the FMU file at the same "
                           "path; see docs/sweeps.md)") from None


def _execute(client, sweep: Sweep, todo: list[PlannedRun], writer: RunsWriter, fmu: str, sha: str,
             task: Callable[..., dict], progress: Progress) -> None:
    from distributed import as_completed

    by_key: dict[str, PlannedRun] = {}
    futures = []
    tag = sweep.definition_hash()[:10]
    base = str(sweep.base_path)
    for p in todo:
        key = f"trirotor-run-{tag}-{p.run_id}"
        by_key[key] = p
        futures.append(client.submit(task, fmu, sha, p.data, base, p.run_id, key=key, pure=False))
    try:
        for fut in as_completed(futures):
            plan = by_key[fut.key]
            try:
                res = fut.result()
            except Exception as exc:  # KilledWorker after Dask's allowed failures, a lost client...
                res = {"status": LOST, "message": f"{type(exc).__name__}: {exc}", "passed": False,
                       "failed": [], "wall_time": None, "t_end": None, "metrics": {}}
            writer.write(_row(plan, res))
            progress.update(bool(res["passed"]))
            fut.release()
    except BaseException:
        client.cancel(futures)
        raise


# --------------------------------------------------------------------------------------------
# Summary and figures
# --------------------------------------------------------------------------------------------

def _num(s: str) -> float | None:
    if s == "":
        return None
    try:
        v = float(s)
    except ValueError:
        return None
    return v if math.isfinite(v) else None


def _criteria(sweep: Sweep) -> list[tuple[str, str, float | None, float | None]]:
    sc = sweep._base_scenario
    return [(c.metric, c.axis, c.min, c.max) for c in sc.criteria] if sc is not None else []


def summarize(sweep: Sweep, rows: list[dict[str, str]], wall_time: float = 0.0, ran: int = 0,
              n_worst: int = 3) -> dict[str, Any]:
    """Pass rate, percentiles of each metric (runs that finished), the worst runs per criterion."""
    n = len(rows)
    status_counts: dict[str, int] = {}
    for r in rows:
        status_counts[r["status"]] = status_counts.get(r["status"], 0) + 1
    passed = sum(r["passed"] == "True" for r in rows)
    ok_rows = [r for r in rows if r["status"] == "ok"]
    dims = [d.column for d in sweep.dimension]

    metrics: dict[str, Any] = {}
    for m in METRICS:
        for a in AXES:
            col = f"{m}.{a}"
            vals = np.array([v for v in (_num(r[col]) for r in ok_rows) if v is not None])
            if len(vals) == 0:
                metrics[col] = {"n": 0}
                continue
            q = np.percentile(vals, [0, 5, 25, 50, 75, 95, 100])
            metrics[col] = {"n": int(len(vals)), "mean": float(vals.mean()),
                            **dict(zip(("min", "p5", "p25", "p50", "p75", "p95", "max"), map(float, q)))}

    def brief(r: dict[str, str], col: str | None = None) -> dict[str, Any]:
        out: dict[str, Any] = {"run_id": int(r["run_id"]), "status": r["status"]}
        if col is not None:
            out[col] = _num(r[col])
        out.update({d: r[d] for d in dims})
        return out

    crit_out, worst = [], []
    crits = _criteria(sweep)
    for metric, axis, lo, hi in crits:
        col, label = f"{metric}.{axis}", f"{metric}.{axis}"
        n_pass = sum(1 for r in rows if r["status"] == "ok" and label not in r["failed"].split(";"))
        crit_out.append({"metric": metric, "axis": axis, "min": lo, "max": hi, "passed": n_pass,
                         "pass_rate": n_pass / n if n else None})
        sign = 1.0 if hi is not None else -1.0  # worst = largest for an upper bound, else smallest

        def badness(r: dict[str, str]) -> float:
            v = _num(r[col])
            return math.inf if v is None else sign * v

        ranked = sorted(ok_rows, key=badness, reverse=True)[:n_worst]
        worst.append({"criterion": f"{col} {'<= ' + format(hi, 'g') if hi is not None else '>= ' + format(lo, 'g')}",
                      "runs": [brief(r, col) for r in ranked]})
    if not crits:
        for a in AXES:
            col = f"rms_error.{a}"
            ranked = sorted(ok_rows, key=lambda r: -(_num(r[col]) or math.inf))[:n_worst]
            worst.append({"criterion": f"largest {col}", "runs": [brief(r, col) for r in ranked]})
    unfinished = [dict(brief(r), message=r["message"]) for r in rows if r["status"] != "ok"]
    sim_wall = [v for v in (_num(r["wall_time"]) for r in rows) if v is not None]
    return {
        "sweep": sweep.name,
        "hash": sweep.definition_hash(),
        "base": str(sweep.base_path),
        "runs_total": sweep.n_runs,
        "runs_recorded": n,
        "runs_this_session": ran,
        "passed": passed,
        "pass_rate": passed / n if n else None,
        "status_counts": status_counts,
        "criteria": crit_out,
        "metrics": metrics,
        "worst_runs": worst,
        "not_finished": unfinished[:50],
        "not_finished_count": len(unfinished),
        "wall_time_s": wall_time,
        "throughput_runs_per_s": ran / wall_time if wall_time > 0 and ran else None,
        "mean_run_wall_time_s": float(np.mean(sim_wall)) if sim_wall else None,
    }


def format_summary(summary: dict[str, Any], outdir: Path | None = None) -> str:
    """The printed summary."""
    s = summary
    lines = [f"== sweep {s['sweep']}: {s['runs_recorded']}/{s['runs_total']} runs recorded, "
             f"{s['passed']} passed ({100 * (s['pass_rate'] or 0):.1f} %)"]
    lines.append("   status: " + ", ".join(f"{k} {v}" for k, v in sorted(s["status_counts"].items())))
    if s["throughput_runs_per_s"]:
        lines.append(f"   {s['runs_this_session']} runs in {s['wall_time_s']:.1f} s "
                     f"({s['throughput_runs_per_s']:.2f} runs/s)")
    if s["criteria"]:
        lines.append(f"   {'criterion':<26} {'pass rate':>9} {'p5':>11} {'p50':>11} {'p95':>11} {'worst':>11}")
        for c in s["criteria"]:
            col = f"{c['metric']}.{c['axis']}"
            st = s["metrics"].get(col, {})
            bound = f"<= {c['max']:g}" if c["max"] is not None else f">= {c['min']:g}"
            worst = st.get("max") if c["max"] is not None else st.get("min")

            def g(x):
                return f"{x:11.4g}" if isinstance(x, float) else f"{'-':>11}"

            lines.append(f"   {col + ' ' + bound:<26} {100 * (c['pass_rate'] or 0):8.1f}% "
                         f"{g(st.get('p5'))} {g(st.get('p50'))} {g(st.get('p95'))} {g(worst)}")
    crit_rates = {f"{c['metric']}.{c['axis']}": c["pass_rate"] for c in s["criteria"]}
    for w in s["worst_runs"]:
        if not w["runs"]:
            continue
        col = w["criterion"].split()[0]
        if crit_rates.get(col, 0.0) == 1.0:
            continue  # every run met it; summary.json still lists its worst runs
        first, rest = w["runs"][0], w["runs"][1:]
        val = next((v for k, v in first.items() if k not in ("run_id", "status")), None)
        drawn = ", ".join(f"{k} = {_fmt(_num(v) if _num(v) is not None else v)}"
                          for k, v in list(first.items())[3:])
        more = (", then " + ", ".join(f"#{r['run_id']}" for r in rest)) if rest else ""
        lines.append(f"   worst for {w['criterion']}: #{first['run_id']} "
                     f"({_fmt(val) if val is not None else 'undefined'}; {drawn}){more}")
    if s["not_finished_count"]:
        lines.append(f"   {s['not_finished_count']} runs did not finish, e.g.:")
        for r in s["not_finished"][:5]:
            lines.append(f"     #{r['run_id']} {r['status']}: {r['message'][:110]}")
    if outdir is not None:
        lines.append(f"   results in {outdir}")
    return "\n".join(lines)


def _plot_metrics(sweep: Sweep) -> list[str]:
    if sweep.plot:
        return list(dict.fromkeys(sweep.plot))[:8]
    names = []
    for metric, _, _, _ in _criteria(sweep):
        if metric not in names:
            names.append(metric)
    if "rms_error" not in names:
        names.insert(0, "rms_error")
    return names[:6]


def write_figures(sweep: Sweep, rows: list[dict[str, str]], outdir: Path) -> list[str]:
    """Histograms of the criteria metrics (and rms_error) and each metric against each drawn value."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r["status"] == "ok"]
    if not ok:
        return []
    metrics = _plot_metrics(sweep)
    written: list[str] = []
    for m in metrics:
        fig, axs = plt.subplots(1, 3, figsize=(11, 3.2), constrained_layout=True)
        for ax, a in zip(axs, AXES):
            vals = [v for v in (_num(r[f"{m}.{a}"]) for r in ok) if v is not None]
            if vals:
                ax.hist(vals, bins=min(30, max(5, len(vals) // 3)), color="tab:blue", alpha=0.8)
            ax.set_title(f"{m} ({a})")
            ax.set_xlabel(m)
        axs[0].set_ylabel("runs")
        fig.suptitle(f"{sweep.name}: {len(ok)} finished runs")
        name = f"hist_{m}.png"
        fig.savefig(outdir / name, dpi=90)
        plt.close(fig)
        written.append(name)
    for d in sweep.dimension:
        if d.seeds:
            continue
        xs = [_num(r[d.column]) for r in ok]
        if any(x is None for x in xs):
            continue  # non-numeric grid values
        fig, axs = plt.subplots(len(metrics), 3, figsize=(11, 2.6 * len(metrics)), squeeze=False,
                                constrained_layout=True)
        for i, m in enumerate(metrics):
            for j, a in enumerate(AXES):
                ax = axs[i][j]
                for passed, color, mk in (("True", "tab:green", "o"), ("False", "tab:red", "x")):
                    pts = [(x, _num(r[f"{m}.{a}"])) for x, r in zip(xs, ok) if r["passed"] == passed]
                    pts = [p for p in pts if p[1] is not None]
                    if pts:
                        ax.scatter(*zip(*pts), s=12, c=color, marker=mk,
                                   label="passed" if passed == "True" else "failed")
                ax.set_title(f"{m} ({a})", fontsize=9)
                if i == len(metrics) - 1:
                    ax.set_xlabel(d.column + (" (factor)" if d.relative else ""))
        axs[0][0].legend(fontsize=8)
        safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", d.column)
        name = f"vs_{safe}.png"
        fig.savefig(outdir / name, dpi=80)
        plt.close(fig)
        written.append(name)
    return written


# --------------------------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------------------------

def main_sweep(args: argparse.Namespace) -> int:
    """``trirotor sweep``: 0 all runs passed, 1 some failed, 2 bad input, 3 FMU problem."""
    try:
        sweep = load_sweep(args.sweep)
        plans = plan_runs(sweep)
    except ScenarioError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.workers is not None and args.workers < 1:
        print("error: --workers must be >= 1", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.fmu is not None:
        if not Path(args.fmu).is_file():
            print(f"error: --fmu {args.fmu}: no such file", file=sys.stderr)
            return EXIT_BAD_INPUT
        fmu = Path(args.fmu)
    else:
        try:
            from trirotor.fmu_build import ensure_fmu

            fmu = ensure_fmu()
        except Exception as exc:  # FmuBuildError and compiler problems
            print(f"error: could not build the FMU: {exc}", file=sys.stderr)
            return EXIT_BUILD
    outdir = Path(args.output) / sweep.name
    where = args.scheduler or f"{args.workers or os.cpu_count()} local workers"
    print(f"== sweep {sweep.name}: {sweep.n_runs} runs of {sweep.base_path.name} on {where}", flush=True)
    try:
        outcome = run_sweep(sweep, outdir, fmu, scheduler=args.scheduler, workers=args.workers,
                            resume=args.resume, plans=plans)
    except SweepRefused as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except RuntimeError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BUILD
    except OSError as exc:  # the results folder cannot be written
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"\ninterrupted: finished runs are in {outdir / 'runs.csv'}; continue with --resume",
              file=sys.stderr)
        raise
    print(format_summary(outcome.summary, outdir))
    return EXIT_PASS if outcome.all_passed else EXIT_FAIL
