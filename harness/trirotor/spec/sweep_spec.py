"""Sweep files: the schema, paths into the base scenario, loading, and planning (the draws).

A sweep file (``kind = "trirotor.sweep"``) names a base scenario and the dimensions to vary. Each
dimension addresses a field of the base scenario's raw TOML dict by a dotted path (``plant.Ix``,
``controller.lam[1]``, ``disturbance.h_phi.amplitude``) and gives either a grid (``values``) or a
random draw (``uniform``, ``normal``, ``seeds``); ``relative = true`` makes the number a factor on
the base value. Grids combine as a cartesian product, except grids of one ``zip`` group, which step
together; each grid point is repeated ``runs`` times with fresh random draws. See docs/sweeps.md.

Determinism: run ``i``'s draws come from ``SeedSequence(entropy=seed, spawn_key=(i,))``, which is
exactly ``SeedSequence(seed).spawn(n)[i]`` without making the n children, so any run's scenario
can be derived alone, on demand: a plan of 10^6 runs streams (:func:`iter_runs`,
:func:`validate_runs`) instead of holding every run in memory, and a sweep gives the same per-run
scenarios, and therefore the same results, with one worker or many.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Literal, Sequence, Union

import numpy as np
from pydantic import (
    Field,
    PrivateAttr,
    StrictBool,
    StrictFloat,
    StrictInt,
    ValidationError,
    field_validator,
    model_validator,
)

from trirotor.spec.scenario import (
    ANGLE_PATHS,
    AXES,
    METRIC_UNITS,
    PLAUSIBLE_ANGLE,
    SCENARIO_KIND,
    SWEEP_KIND,
    Scenario,
    ScenarioError,
    format_validation_error,
    parse_scenario,
    read_toml,
    require_kind,
    resolve_data_path,
)
from trirotor.spec.schema import StrictModel, check_folder_name, did_you_mean
from trirotor.spec.plugins import local_import_closure

#: Metric names in the order of the CSV columns.
METRICS = tuple(METRIC_UNITS)
#: Run statuses: those of RunResult, plus "error" (the task raised) and "worker-error" (the run was
#: lost with its worker more often than Dask allows; such runs are redone by --resume).
LOST = "worker-error"
MAX_RUNS = 1_000_000
PLAN_AT_LOAD = 10_000  # sweeps up to this size have every draw validated when loaded
FORMAT_VERSION = 3  # 2: the hash covers the files the base scenario reads, and zip groups; 3: a
# plugin's local import closure and the FMUs given by path, hashed in parts (definition_parts)

_PATH_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\[\d+\])*(\.[A-Za-z_][A-Za-z0-9_]*(\[\d+\])*)*$")
_TOKEN_RE = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)|\[(\d+)\]")


# --------------------------------------------------------------------------------------------
# The sweep file schema
# --------------------------------------------------------------------------------------------

_Strict = StrictModel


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
    zip: str | None = Field(None, description="grid dimensions of one zip group step together "
                                              "(same number of values) instead of forming a product")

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
        if self.zip is not None and self.values is None:
            raise ValueError(f"zip = {self.zip!r} needs values = [...]: only grid dimensions step "
                             "together (random draws are independent per run anyway)")
        if self.zip is not None and not re.fullmatch(r"[A-Za-z0-9_.-]+", self.zip):
            raise ValueError(f"zip = {self.zip!r}: a group name is letters, digits, '_', '-', '.'")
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
    _validated: bool = PrivateAttr(default=False)
    _hash: str | None = PrivateAttr(default=None)
    _parts: dict | None = PrivateAttr(default=None)

    @field_validator("name")
    @classmethod
    def _dir_name(cls, v: str) -> str:
        return check_folder_name(v) if v else v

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
        for group, dims in self._zip_groups().items():
            if len(dims) < 2:
                raise ValueError(f"zip group {group!r} has only one dimension ({dims[0].path}); a zip "
                                 "group makes several grid dimensions step together")
            sizes = {len(d.values) for d in dims}
            if len(sizes) > 1:
                lens = ", ".join(f"{d.path} has {len(d.values)}" for d in dims)
                raise ValueError(f"zip group {group!r}: its dimensions step together, so they need "
                                 f"the same number of values ({lens})")
        if self.n_runs > MAX_RUNS:
            raise ValueError(f"the sweep has {self.n_runs} runs; at most {MAX_RUNS} are allowed")
        return self

    def _zip_groups(self) -> dict[str, list[Dimension]]:
        groups: dict[str, list[Dimension]] = {}
        for d in self.dimension:
            if d.zip is not None:
                groups.setdefault(d.zip, []).append(d)
        return groups

    # -- derived -------------------------------------------------------------------------------

    @property
    def path(self) -> Path:
        return self._path

    @property
    def base_path(self) -> Path:
        return self._base_path

    @property
    def validated(self) -> bool:
        """Every run's draws were checked (validate_runs, at load or since)."""
        return self._validated

    @property
    def base_data(self) -> dict:
        """The base scenario's raw dict with ``override`` merged in (a copy)."""
        return _copy_data(self._base_data)

    @property
    def grid(self) -> list[Dimension]:
        return [d for d in self.dimension if d.is_grid]

    @property
    def grid_axes(self) -> list[list[Dimension]]:
        """The axes of the grid, in the order of their first dimension: one dimension each, or the
        dimensions of one zip group (stepping together). The first axis varies slowest."""
        axes: list[list[Dimension]] = []
        seen: dict[str, list[Dimension]] = {}
        for d in self.grid:
            if d.zip is None:
                axes.append([d])
            elif d.zip in seen:
                seen[d.zip].append(d)
            else:
                seen[d.zip] = [d]
                axes.append(seen[d.zip])
        return axes

    @property
    def n_grid(self) -> int:
        return math.prod(len(ax[0].values) for ax in self.grid_axes)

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

    @property
    def warnings(self) -> list[str]:
        """Implausible values: the base scenario's (trirotor.spec.scenario.plausibility_warnings)
        and a dimension's on an angle field [rad] (values or bounds beyond 2 pi: degrees?)."""
        base = self._base_scenario
        out = [f"base scenario {self._base_path.name}: {w}" for w in (base.warnings if base is not None else [])]
        for i, d in enumerate(self.dimension):
            if d.relative or d.path not in ANGLE_PATHS:
                continue
            nums = [v for v in (d.values or []) if isinstance(v, (int, float)) and not isinstance(v, bool)]
            for dist in (d.uniform, d.normal):
                nums += [getattr(dist, k) for k in ("low", "high", "mean") if getattr(dist, k, None) is not None]
            big = [v for v in nums if abs(v) > PLAUSIBLE_ANGLE]
            if big:
                out.append(f"dimension[{i}] ({d.path}) = {big[0]:g}: beyond 2 pi rad; degrees? the sweep's "
                           "values are in rad")
        return out

    def definition_parts(self) -> dict[str, Any]:
        """The parts of :meth:`definition_hash`, each hashed: ``sweep`` (the sweep file's fields,
        less its description and plot), ``base_scenario`` (the base scenario's dict with the
        override merged) and ``files`` (name -> sha256 of every file the runs read). --resume
        names the part that changed."""
        if self._parts is None:
            def digest(obj: Any) -> str:
                text = json.dumps(obj, sort_keys=True, default=str, separators=(",", ":"))
                return hashlib.sha256(text.encode()).hexdigest()

            self._parts = {
                "format": FORMAT_VERSION,
                "sweep": digest(self.model_dump(mode="json", exclude={"description", "plot"})),
                "base_scenario": digest(self._base_data),
                "files": {name: _file_sha256(path) for name, path in self.files_read().items()},
            }
        return self._parts

    def definition_hash(self) -> str:
        """sha256 of everything that decides the runs: the sweep (less its description and plot),
        the base scenario's dict, and the content of every file the runs read (table CSVs, FMUs
        given by path, a Python plugin's local import closure: its module and every module it
        imports from outside the Python installation). Stored with the results; --resume refuses
        another hash (the plant FMU and the C library are added by the sweep runner)."""
        if self._hash is None:
            text = json.dumps(self.definition_parts(), sort_keys=True, separators=(",", ":"))
            self._hash = hashlib.sha256(text.encode()).hexdigest()
        return self._hash

    def files_read(self) -> dict[str, Path]:
        """The files the runs read, by the name they are given in the scenario: data files of
        the base scenario (and of grid values of a ``...file`` path), resolved against the base
        scenario's folder, FMUs given by path, and every module of a Python controller plugin's
        local import closure (:func:`trirotor.spec.plugins.local_import_closure`)."""
        folder = self._base_path.parent
        names = [t["file"] for t in table_dicts(self._base_data)]
        names += [v for d in self.grid if d.path.endswith("file") for v in d.values if isinstance(v, str)]
        out = {n: resolve_data_path(folder, n) for n in names}
        plant = self._base_data.get("plant", {})
        if isinstance(plant, dict) and isinstance(plant.get("fmu"), str) and plant["fmu"] not in ("fmi2", "fmi3"):
            out[plant["fmu"]] = folder / plant["fmu"]
        ctrl = self._base_data.get("controller")
        if isinstance(ctrl, dict) and ctrl.get("type") == "fmu" and isinstance(ctrl.get("path"), str):
            out[ctrl["path"]] = folder / ctrl["path"]
        classes = [ctrl.get("class")] if isinstance(ctrl, dict) and ctrl.get("type") == "python" else []
        classes += [v for d in self.grid if d.path == "controller.class" for v in d.values]
        for ref in classes:
            if isinstance(ref, str):
                for f in local_import_closure(ref.split(":")[0], folder):
                    try:
                        name = str(f.resolve().relative_to(folder.resolve()))
                    except ValueError:
                        name = str(f.resolve())
                    out[name] = f
        return out


_SWEEP_WORDS: frozenset[str] = frozenset(
    set(Sweep.model_fields) | set(Dimension.model_fields) | set(Uniform.model_fields)
    | set(Normal.model_fields)
)


def _format_sweep_error(err: ValidationError) -> list[str]:
    """format_validation_error's lines, with "did you mean" taken from the sweep's own field names."""
    return format_validation_error(err, vocabulary=_SWEEP_WORDS)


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
    choices = set(node)
    try:
        d = defaults
        for t in prefix:
            d = d[t]
        if isinstance(d, dict):
            choices |= set(d)
    except (KeyError, IndexError, TypeError):
        pass
    return did_you_mean(word, map(str, choices))


def table_dicts(data: Any) -> Iterator[dict]:
    """Every signal that reads a file (``type = "table"`` or ``"ulog"`` with a string ``file``) in a
    raw scenario dict's references and disturbances, sums' terms included."""
    stack = [data.get(k) for k in ("reference", "disturbance")] if isinstance(data, dict) else []
    while stack:
        node = stack.pop()
        if isinstance(node, dict):
            if node.get("type") in ("table", "ulog") and isinstance(node.get("file"), str):
                yield node
            stack.extend(node.values())
        elif isinstance(node, list):
            stack.extend(node)


def _file_sha256(path: Path) -> str:
    """sha256 of a file's content (the files were read when the base was validated, so they are
    regular files within the table size limit); an unreadable file hashes as its error."""
    try:
        with open(path, "rb") as fh:
            return hashlib.file_digest(fh, "sha256").hexdigest()
    except OSError as exc:
        return f"unreadable: {type(exc).__name__}"


def _copy_data(v: Any) -> Any:
    """A deep copy of TOML data (dicts, lists, scalars): several times faster than copy.deepcopy,
    which matters when a plan of 10^6 runs derives every run's dict."""
    if isinstance(v, dict):
        return {k: _copy_data(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_copy_data(x) for x in v]
    return v


def _deep_merge(base: dict, extra: dict) -> dict:
    """``extra`` merged into a copy of ``base``, table by table. A table whose ``type`` differs from
    the base's replaces it whole: another type is another schema (a python controller in place of
    smc_tde keeps none of its fields)."""
    out = copy.deepcopy(base)
    for k, v in extra.items():
        if (isinstance(v, dict) and isinstance(out.get(k), dict)
                and ("type" not in v or v["type"] == out[k].get("type"))):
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
    if isinstance(v, str) and sweep._defaults is not None:  # "45 deg": the value as loaded, in rad
        try:
            v = get_path(sweep._defaults, dim.path)
        except KeyError:
            pass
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

def parse_sweep(data: dict[str, Any], path: Path | str = "<sweep>", validate: bool = True) -> Sweep:
    """Validate a sweep dict and its base scenario; every dimension is tried on the base (grid
    values, a typical draw) so that bad paths are found here. Raises ScenarioError. ``validate``:
    every draw too, for sweeps of up to PLAN_AT_LOAD runs (False: left to :func:`validate_runs`,
    which a sweep's run calls before anything is written, on the workers for large sweeps)."""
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
    sweep.definition_hash()  # reads the files the runs read, as they are now
    if validate and sweep.n_runs <= PLAN_AT_LOAD:  # every draw validated here too, so `trirotor check` sees it
        validate_runs(sweep)
    return sweep


def load_sweep(path: Path | str, validate: bool = True) -> Sweep:
    """The sweep file ``path``, checked (:func:`parse_sweep`; ``validate`` as there)."""
    path = Path(path)
    return parse_sweep(read_toml(path), path, validate)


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
    applied absolute values of relative dimensions, and the raw scenario dict (None once it is no
    longer needed)."""

    run_id: int
    grid_index: int
    repeat: int
    drawn: dict[str, Any]
    applied: dict[str, Any]
    data: dict | None


def run_name(sweep: Sweep, run_id: int) -> str:
    """The scenario name of run ``run_id``: ``<sweep>-<id>``, zero-padded to the largest id."""
    return f"{sweep.name}-{run_id:0{len(str(sweep.n_runs - 1))}d}"


def _run_values(sweep: Sweep, run_id: int) -> tuple[int, int, list[tuple[Dimension, Any]]]:
    """(grid index, repeat, [(dimension, drawn value)] in the dimensions' order) of one run."""
    g, rep = divmod(run_id, sweep.runs)
    values: dict[int, Any] = {}
    rest = g
    for axis in reversed(sweep.grid_axes):  # mixed radix: the first axis varies slowest
        rest, k = divmod(rest, len(axis[0].values))
        for d in axis:
            values[id(d)] = d.values[k]
    random = [d for d in sweep.dimension if not d.is_grid]
    if random:
        # The same child as SeedSequence(seed).spawn(n_runs)[run_id], without making n children.
        rng = np.random.default_rng(np.random.SeedSequence(entropy=sweep.seed, spawn_key=(run_id,)))
        for d in random:
            values[id(d)] = d.draw(rng)
    return g, rep, [(d, values[id(d)]) for d in sweep.dimension]


def planned_run(sweep: Sweep, run_id: int) -> PlannedRun:
    """Run ``run_id`` of the sweep, derived alone (raises PathError on a path the run cannot set;
    the scenario dict is not validated here, see :func:`validate_runs`)."""
    if not 0 <= run_id < sweep.n_runs:
        raise IndexError(f"run {run_id} is not in the sweep (runs 0..{sweep.n_runs - 1})")
    g, rep, ordered = _run_values(sweep, run_id)
    data, applied = _scenario_dict(sweep, ordered)
    data["name"] = run_name(sweep, run_id)
    return PlannedRun(run_id, g, rep, {d.column: v for d, v in ordered}, applied, data)


def iter_runs(sweep: Sweep, run_ids: Iterable[int] | None = None) -> Iterator[PlannedRun]:
    """The runs (all, or ``run_ids``), derived one at a time: memory does not grow with the sweep."""
    for rid in (range(sweep.n_runs) if run_ids is None else run_ids):
        yield planned_run(sweep, rid)


def plan_runs(sweep: Sweep) -> list[PlannedRun]:
    """All runs of the sweep, validated, in a list (for small sweeps and scripts; a large sweep
    is better walked with :func:`iter_runs`)."""
    validate_runs(sweep)
    return list(iter_runs(sweep))


#: Runs per chunk when the draws are checked elsewhere (validate_runs' ``map_chunks``).
PLAN_CHUNK = 2_000
#: Problems a validation reports before it stops.
MAX_PROBLEMS = 5

Chunk = tuple[int, int]


def validate_runs(sweep: Sweep, progress: Callable[[int, int], None] | None = None,
                  map_chunks: Callable[[list[Chunk]], Iterable[tuple[Chunk, list[str]]]] | None = None,
                  chunk: int | None = None, start: int = 0, found: Sequence[str] = ()) -> None:
    """Build and validate every run's scenario with parse_scenario, streaming (nothing is kept);
    ScenarioError with up to 5 bad draws. ``progress(done, total)`` is called as runs are checked.
    ``map_chunks(chunks)``, given, checks the chunks [start, stop) of run ids elsewhere (with
    :func:`check_runs`: on a Dask cluster's workers) and yields ``(chunk, problems)`` as each
    finishes; the problems are reported in run order either way; ``chunk``: runs per chunk
    (default PLAN_CHUNK). ``start``, ``found``: runs 0 .. start-1 were checked already (with
    check_runs) and had the problems ``found``. Done once per Sweep object."""
    if sweep._validated:
        return
    n = sweep.n_runs
    if len(found) >= MAX_PROBLEMS:
        problems = list(found[:MAX_PROBLEMS])
    elif map_chunks is None:
        problems = [*found, *check_runs(sweep, start, n, progress)][:MAX_PROBLEMS]
    else:
        by_chunk: dict[int, list[str]] = {}
        size = max(1, chunk or PLAN_CHUNK)
        chunks = [(a, min(a + size, n)) for a in range(start, n, size)]
        done = start
        for (a, b), chunk_problems in map_chunks(chunks):
            by_chunk[a] = chunk_problems
            done += b - a
            if progress is not None:
                progress(done, n)
        problems = [*found, *(p for a in sorted(by_chunk) for p in by_chunk[a])][:MAX_PROBLEMS]
    if len(problems) >= MAX_PROBLEMS:
        problems.append("(further runs not checked)")
    if problems:
        raise ScenarioError(sweep.path, problems)
    sweep._validated = True


def check_runs(sweep: Sweep, start: int, stop: int, progress: Callable[[int, int], None] | None = None) -> list[str]:
    """The problems of runs start..stop-1 (``run N (values): message``), in run order, stopping
    at the MAX_PROBLEMS-th; ``progress(done, n_runs)`` after each run."""
    problems: list[str] = []
    checked: dict = {}  # signals the draws leave unchanged are sampled once (parse_scenario)
    for rid in range(start, stop):
        msg = _check_run(sweep, rid, checked)
        if msg:
            problems.append(msg)
            if len(problems) >= MAX_PROBLEMS:
                break
        if progress is not None:
            progress(rid + 1, sweep.n_runs)
    return problems


def _check_run(sweep: Sweep, run_id: int, checked: dict | None = None) -> str | None:
    _, _, ordered = _run_values(sweep, run_id)
    try:
        data, _ = _scenario_dict(sweep, ordered)
        data["name"] = run_name(sweep, run_id)
        parse_scenario(data, sweep.base_path, checked=checked)
    except (PathError, ScenarioError) as exc:
        what = ", ".join(f"{d.column} = {format_value(v)}" for d, v in ordered)
        msg = "; ".join(exc.problems) if isinstance(exc, ScenarioError) else str(exc)
        if any(d.normal is not None and d.normal.low is None and d.normal.high is None
               for d in sweep.dimension):
            msg += " (hint: bound a normal draw with low/high)"
        return f"run {run_id} ({what}): {msg}"
    return None


def format_value(v: Any) -> str:
    return f"{v:.6g}" if isinstance(v, float) else repr(v)


def load_any(path: Path | str) -> tuple[str, Any]:
    """Load a scenario or a sweep file, by its ``kind``; returns ("scenario"|"sweep", the object)."""
    path = Path(path)
    data = read_toml(path)
    if data.get("kind") == SWEEP_KIND:
        return "sweep", parse_sweep(data, path)
    return "scenario", parse_scenario(data, path)
