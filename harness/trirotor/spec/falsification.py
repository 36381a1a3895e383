"""Falsification files: search a box of scenario fields for the point that minimises a robustness.

A falsification file (``kind = "trirotor.falsification"``, docs/falsification.md) names a ``base``
scenario (with an optional ``override``, deep-merged as in a sweep), the ``[[dimension]]`` tables of
the search box in the sweep syntax for continuous ranges (``path``, ``uniform = {low, high}``,
``relative``, ``name``: any field of the scenario), the ``objective`` (a requirement's name, or a
criterion's: ``<metric>[<axis>]`` or ``criteria[<i>]``) whose robustness is minimised, a ``budget``
of simulations, the ``optimizer``, its ``seed``, ``batch`` (simulations run side by side, the
population of the optimiser) and ``stop_at_violation``.

Fields are set with the sweep's machinery (trirotor.spec.sweep_spec: the same paths, defaults,
relative factors and messages); the box is checked at load at its centre and at both ends of
every range, so that a bad path or a value the schema refuses is bad input before anything runs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import Field, PrivateAttr, ValidationError, field_validator, model_validator

from trirotor.spec.scenario import (
    SWEEP_KIND,
    Scenario,
    ScenarioError,
    format_validation_error,
    parse_scenario,
    read_toml,
    require_kind,
)
from trirotor.spec.schema import StrictModel, check_folder_name, did_you_mean
from trirotor.spec.sweep_spec import Dimension, PathError, Sweep, parse_sweep
from trirotor.spec import sweep_spec

FALSIFICATION_KIND = "trirotor.falsification"
#: The optimisers: CMA-ES (the ``cma`` package; chosen by measurement, docs/falsification.md) and
#: uniform random sampling (the baseline ARCH-COMP compares against).
OPTIMIZERS = ("cma", "random")
MAX_BUDGET = 100_000
#: The columns of evaluations.csv besides one per dimension.
EVALUATION_COLUMNS = ("index", "batch", "robustness", "violated", "status", "engine", "wall_time", "message")

__all__ = ["FALSIFICATION_KIND", "OPTIMIZERS", "Falsification", "load_falsification", "parse_falsification",
           "criterion_name", "objective_names"]


class Falsification(StrictModel):
    """A falsification file."""

    kind: Literal["trirotor.falsification"]
    name: str = Field("", description="results go to <output>/<name>/ (default: the file's stem)")
    description: str = ""
    base: str = Field(description="base scenario, relative to this file")
    override: dict[str, Any] = Field(default_factory=dict, description="deep-merged into the base")
    dimension: list[Dimension] = Field(min_length=1)
    objective: str = Field(description="a requirement name or a criterion (<metric>[<axis>], criteria[i])")
    budget: int = Field(ge=1, le=MAX_BUDGET, description="simulations at most")
    optimizer: Literal["cma", "random"] = "cma"
    seed: int = Field(ge=0, lt=2**32, description="the search is reproducible from it")
    stop_at_violation: bool = True
    batch: int = Field(8, ge=2, le=1000, description="simulations per batch (the optimiser's population)")
    sigma0: float = Field(0.3, gt=0, le=1, description="CMA-ES initial step, a fraction of each range")
    engine: Literal["auto", "native", "python"] = Field(
        "auto", description="solver.engine of every evaluation (auto: native where the scenario allows)")

    _path: Path = PrivateAttr(default=Path("<falsification>"))
    _sweep: Sweep | None = PrivateAttr(default=None)
    _objective_kind: tuple[str, int] = PrivateAttr(default=("requirement", 0))

    @field_validator("name")
    @classmethod
    def _dir_name(cls, v: str) -> str:
        return check_folder_name(v) if v else v

    @model_validator(mode="after")
    def _continuous(self) -> "Falsification":
        for i, d in enumerate(self.dimension):
            if d.uniform is None:
                raise ValueError(f"dimension[{i}] ({d.path}): a falsification dimension is a continuous range, "
                                 "uniform = {low = ..., high = ...} (values, normal and seeds are for sweeps)")
        paths = [d.path for d in self.dimension]
        dup = sorted({p for p in paths if paths.count(p) > 1})
        if dup:
            raise ValueError(f"several dimensions vary the same path: {', '.join(dup)}")
        cols = [d.column for d in self.dimension]
        taken = sorted({c for c in cols if cols.count(c) > 1 or c in EVALUATION_COLUMNS})
        if taken:
            raise ValueError(f"dimension column name {taken[0]!r} is taken (evaluations.csv has one column per "
                             "dimension besides " + ", ".join(EVALUATION_COLUMNS) + ")")
        return self

    @property
    def path(self) -> Path:
        return self._path

    @property
    def base_path(self) -> Path:
        assert self._sweep is not None
        return self._sweep.base_path

    @property
    def base_scenario(self) -> Scenario:
        assert self._sweep is not None and self._sweep._base_scenario is not None
        return self._sweep._base_scenario

    @property
    def objective_kind(self) -> tuple[str, int]:
        """("requirement" or "criterion", its index in the scenario's list)."""
        return self._objective_kind

    @property
    def columns(self) -> list[str]:
        return [d.column for d in self.dimension]

    def bounds(self) -> list[tuple[float, float]]:
        """(low, high) of every dimension, as written (factors for relative ones)."""
        return [(d.uniform.low, d.uniform.high) for d in self.dimension]

    def scenario_data(self, point: list[float], name: str | None = None) -> dict[str, Any]:
        """The raw scenario dict of one point of the box (one value per dimension, as written),
        with ``solver.engine`` set to :attr:`engine`. Raises PathError."""
        assert self._sweep is not None
        data, _ = sweep_spec._scenario_dict(self._sweep, list(zip(self.dimension, point)))
        sweep_spec.set_path(data, "solver.engine", self.engine, self._sweep._defaults)
        data["name"] = name or self.name
        return data

    def applied(self, point: list[float]) -> dict[str, float]:
        """The absolute values a point sets (a relative dimension's factor times its base value)."""
        assert self._sweep is not None
        return {d.path: sweep_spec._applied(self._sweep, d, v) for d, v in zip(self.dimension, point)}

    def scenario(self, point: list[float], name: str | None = None) -> Scenario:
        """The validated scenario of one point (raises ScenarioError naming this file)."""
        data = self.scenario_data(point, name)
        try:
            return parse_scenario(data, self.base_path)
        except ScenarioError as exc:
            raise ScenarioError(self.path, exc.problems) from None


def criterion_name(scenario: Scenario, index: int) -> str:
    """The name of criterion ``index`` as an objective: ``<metric>[<axis>]`` (as in the JUnit
    properties), or ``criteria[<index>]`` when several criteria share that metric and axis."""
    c = scenario.criteria[index]
    same = [k for k, o in enumerate(scenario.criteria) if (o.metric, o.axis) == (c.metric, c.axis)]
    return f"{c.metric}[{c.axis}]" if len(same) == 1 else f"criteria[{index}]"


def objective_names(scenario: Scenario) -> dict[str, tuple[str, int]]:
    """Every name an objective may give: requirement names -> ("requirement", i), criterion names
    (and ``criteria[i]`` always) -> ("criterion", i)."""
    names: dict[str, tuple[str, int]] = {r.name: ("requirement", i) for i, r in enumerate(scenario.requirement)}
    for i in range(len(scenario.criteria)):
        names[criterion_name(scenario, i)] = ("criterion", i)
        names[f"criteria[{i}]"] = ("criterion", i)
    return names


_WORDS = frozenset(set(Falsification.model_fields) | set(Dimension.model_fields) | {"low", "high"})


def parse_falsification(data: dict[str, Any], path: Path | str = "<falsification>") -> Falsification:
    """Validate a falsification dict, its base scenario, its box (the centre and both ends of every
    range) and its objective. Raises ScenarioError naming the file and the field."""
    path = Path(path)
    require_kind(data, path, FALSIFICATION_KIND)
    try:
        fal = Falsification.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(path, format_validation_error(exc, vocabulary=_WORDS)) from None
    if not fal.name:
        fal = fal.model_copy(update={"name": path.stem})
    sweep_data = {"kind": SWEEP_KIND, "name": fal.name, "base": fal.base, "override": fal.override, "seed": fal.seed,
                  "dimension": [d.model_dump(exclude_none=True, exclude_defaults=True) | {"path": d.path}
                                for d in fal.dimension]}
    sweep = parse_sweep(sweep_data, path)  # base found and valid, every path settable at the centre
    fal._path, fal._sweep = path, sweep
    problems = []
    for i, dim in enumerate(fal.dimension):
        centre = [0.5 * (lo + hi) for lo, hi in fal.bounds()]
        for end in (dim.uniform.low, dim.uniform.high):
            point = centre[:i] + [end] + centre[i + 1:]
            msg = _try_point(fal, point)
            if msg:
                problems.append(f"dimension[{i}] ({dim.path} = {end:g}): {msg}")
                break
    if problems:
        raise ScenarioError(path, problems)
    names = objective_names(fal.base_scenario)
    if fal.objective not in names:
        known = ", ".join(names) or "none: the base scenario has no requirement and no criterion"
        raise ScenarioError(path, [f"objective: '{fal.objective}' is not a requirement or criterion of the base "
                                   f"scenario{did_you_mean(fal.objective, names)}; known: {known}"])
    fal._objective_kind = names[fal.objective]
    if fal.base_scenario.expect_status != "ok":
        raise ScenarioError(path, ["base: a negative control (expect_status) has nothing to falsify"])
    return fal


def _try_point(fal: Falsification, point: list[float]) -> str | None:
    try:
        data = fal.scenario_data(point)
        parse_scenario(data, fal.base_path)
    except PathError as exc:
        return str(exc)
    except ScenarioError as exc:
        return "; ".join(exc.problems)
    return None


def load_falsification(path: Path | str) -> Falsification:
    """Load and validate a falsification file (raises ScenarioError, never a bare traceback)."""
    path = Path(path)
    return parse_falsification(read_toml(path), path)

