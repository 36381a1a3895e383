"""What ``trirotor run`` runs and what it writes for machines: the scenario files under folders
(as ``pytest scenarios/`` collects them), ``-k EXPR`` selection, and the ``--junitxml`` and
``--json`` result files."""

from __future__ import annotations

import json
import math
import os
import re
import socket
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

from trirotor.errors import BadInput, WriteError

#: Folders never searched for scenario files (as pytest's norecursedirs): version control, virtual
#: environments, build and results trees.
SKIP_DIRS = ("build", "dist", "node_modules", "results", "__pycache__", "venv")


def _skipped_dir(name: str) -> bool:
    return name.startswith(".") or name in SKIP_DIRS or name.endswith((".egg-info", ".partial", ".previous"))


def scenario_files(paths: Sequence[Path]) -> tuple[list[Path], list[str]]:
    """The files to run: each file argument as given; under each folder, every ``*.toml`` that
    declares ``kind = "trirotor.scenario"`` (sorted, recursively; hidden, build, results and
    virtual-environment folders skipped; sweep files and other TOML left alone, as the pytest plugin
    does). Returns (files, problems): a missing path or an unreadable ``.toml`` under a folder is a
    problem, never a silent skip."""
    from trirotor.spec.scenario import is_scenario_file, scenario_file_problem

    files, problems = [], []
    for p in paths:
        if not p.exists():
            problems.append(f"{p}: no such file or folder")
        elif not p.is_dir():
            files.append(p)
        else:
            for root, dirs, names in os.walk(p):
                dirs[:] = sorted(d for d in dirs if not _skipped_dir(d))
                for n in sorted(names):
                    f = Path(root) / n
                    if f.suffix != ".toml":
                        continue
                    if is_scenario_file(f):
                        files.append(f)
                    elif (why := scenario_file_problem(f)) is not None and why.startswith("cannot read"):
                        problems.append(f"{f}: {why}")
    seen: set[Path] = set()
    unique = []
    for f in files:  # `trirotor run scenarios scenarios/paper_tracking.toml` runs it once
        key = f.resolve()
        if key not in seen:
            seen.add(key)
            unique.append(f)
    return unique, problems


_TOKEN = re.compile(r"\s*(\(|\)|[^\s()]+)")


class KeywordExpression:
    """``-k EXPR`` as pytest reads it: words joined by ``and``, ``or``, ``not`` and parentheses; a
    word matches a scenario when it is a substring of the scenario's name or of its file's path
    (case-insensitive). ``-k "tracking and not paper"``, ``-k "inertia or delay"``."""

    def __init__(self, text: str) -> None:
        self.text = text
        self.tokens = [m.group(1) for m in _TOKEN.finditer(text)]
        if not self.tokens:
            raise BadInput("-k: empty expression")
        self._pos = 0
        self._words: set[str] = set()
        self._tree = self._or()
        if self._pos != len(self.tokens):
            raise BadInput(f"-k {text!r}: unexpected {self.tokens[self._pos]!r} "
                           "(expected: words joined by and, or, not, parentheses)")

    def _peek(self) -> str | None:
        return self.tokens[self._pos] if self._pos < len(self.tokens) else None

    def _take(self) -> str:
        tok = self._peek()
        if tok is None:
            raise BadInput(f"-k {self.text!r}: the expression ends too early")
        self._pos += 1
        return tok

    def _or(self) -> Any:
        node = self._and()
        while self._peek() == "or":
            self._take()
            node = ("or", node, self._and())
        return node

    def _and(self) -> Any:
        node = self._not()
        while self._peek() == "and":
            self._take()
            node = ("and", node, self._not())
        return node

    def _not(self) -> Any:
        if self._peek() == "not":
            self._take()
            return ("not", self._not())
        tok = self._take()
        if tok == "(":
            node = self._or()
            if self._take() != ")":
                raise BadInput(f"-k {self.text!r}: a '(' is not closed")
            return node
        if tok in (")", "and", "or"):
            raise BadInput(f"-k {self.text!r}: unexpected {tok!r}")
        return ("word", tok.lower())

    def matches(self, *names: str) -> bool:
        """True when the expression holds for an item called by any of ``names``."""
        hay = [n.lower() for n in names]

        def ev(node: Any) -> bool:
            op = node[0]
            if op == "word":
                return any(node[1] in h for h in hay)
            if op == "not":
                return not ev(node[1])
            return (ev(node[1]) and ev(node[2])) if op == "and" else (ev(node[1]) or ev(node[2]))

        return ev(self._tree)


@dataclass
class Outcome:
    """One scenario of a ``trirotor run``, as the result files record it."""

    name: str
    file: str
    verdict: str  # "pass", "fail" (a criterion not met), "error" (the run ended early) or "not run"
    status: str = ""
    summary: str = ""
    wall_time_s: float = 0.0
    t_end_s: float = 0.0
    results: str | None = None
    criteria: list[dict[str, Any]] = field(default_factory=list)
    table: str = ""


def outcome_of(result: Any, path: Path, results: Path | None, table: str, error: bool) -> Outcome:
    """An Outcome from an evaluated RunResult (``error``: it ended otherwise than expected)."""
    crit = [{"metric": v.metric, "axis": v.axis, "value": v.value, "min": v.min, "max": v.max,
             "margin": v.margin, "passed": v.passed} for v in result.verdicts]
    from trirotor.outputs.report import summary_line

    verdict = "error" if error else ("pass" if result.passed else "fail")
    return Outcome(result.scenario.name, str(path), verdict, result.status, summary_line(result),
                   float(result.wall_time), float(result.t_end), None if results is None else str(results),
                   crit, table)


def _write_atomic(path: Path, text: str, option: str) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".partial")
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    except OSError as exc:
        raise WriteError(f"{option} {path}: cannot write: {exc}") from None


def _finite(x: Any) -> Any:
    """JSON has no inf or nan: a non-finite number is written as null (as an undefined metric)."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    return x


def write_json(path: Path, outcomes: list[Outcome], started: float) -> None:
    """``--json FILE``: the run as one JSON document (totals, then one entry per scenario;
    non-finite numbers as null)."""
    counts = {k: sum(o.verdict == k for o in outcomes) for k in ("pass", "fail", "error", "not run")}
    doc = {"tool": "trirotor run", "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
           "wall_time_s": time.perf_counter() - started,
           "totals": {"scenarios": len(outcomes), "passed": counts["pass"], "failed": counts["fail"],
                      "errors": counts["error"], "not_run": counts["not run"]},
           "scenarios": [_finite({k: v for k, v in o.__dict__.items() if k != "table"}) for o in outcomes]}
    _write_atomic(path, json.dumps(doc, indent=2, allow_nan=False, default=str) + "\n", "--json")


def _prop(parent: ET.Element, name: str, value: Any) -> None:
    ET.SubElement(parent, "property", name=name, value="undefined" if value is None else str(value))


def write_junit(path: Path, outcomes: list[Outcome], started: float) -> None:
    """``--junitxml FILE``: one <testcase> per scenario (classname: its file), with <failure> for a
    criterion not met, <error> for a run that ended early and <skipped> for one not run after
    ``-x``; <properties> hold the criteria as the pytest plugin writes them."""
    suite = ET.Element("testsuite", name="trirotor", tests=str(len(outcomes)),
                       failures=str(sum(o.verdict == "fail" for o in outcomes)),
                       errors=str(sum(o.verdict == "error" for o in outcomes)),
                       skipped=str(sum(o.verdict == "not run" for o in outcomes)),
                       time=f"{time.perf_counter() - started:.3f}",
                       timestamp=time.strftime("%Y-%m-%dT%H:%M:%S"), hostname=socket.gethostname())
    for o in outcomes:
        case = ET.SubElement(suite, "testcase", classname=Path(o.file).with_suffix("").as_posix().replace("/", "."),
                             name=o.name, file=o.file, time=f"{o.wall_time_s:.3f}")
        props = ET.SubElement(case, "properties")
        _prop(props, "status", o.status)
        _prop(props, "verdict", o.verdict)
        _prop(props, "summary", o.summary)
        for c in o.criteria:
            key = f"{c['metric']}[{c['axis']}]"
            _prop(props, key, c["value"])
            _prop(props, f"{key}.bound", (f">= {c['min']:g} " if c["min"] is not None else "")
                  + (f"<= {c['max']:g}" if c["max"] is not None else ""))
            _prop(props, f"{key}.margin", c["margin"])
            _prop(props, f"{key}.pass", "true" if c["passed"] else "false")
        if o.verdict in ("fail", "error"):
            el = ET.SubElement(case, "failure" if o.verdict == "fail" else "error", message=o.summary)
            el.text = o.table
        elif o.verdict == "not run":
            ET.SubElement(case, "skipped", message="not run: -x stopped at the first failure")
    root = ET.Element("testsuites")
    root.append(suite)
    ET.indent(root)
    _write_atomic(path, '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n",
                  "--junitxml")
