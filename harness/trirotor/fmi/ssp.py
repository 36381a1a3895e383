"""SSP 1.0 archives of FMU components: the system structure, the FMUs and each component's
parameter values, bound where every engine we measured reads them (docs/ssp.md).

=====================  ==========================================================================
``SspComponent``       one FMU in the system: its connectors (inputs, outputs) and its start and
                       parameter values by variable name
``SspConnection``      output connector of one component -> input connector of another (or of
                       the same component: a value fed back at the next communication point)
``write_ssp``          ``SystemStructure.ssd`` + ``resources/<fmu>`` + ``resources/<component>.ssv``,
                       written atomically
=====================  ==========================================================================

Where the values are bound, and why there (SSP 1.0, section 5.3.9 ParameterBindings): each
component carries its own ``<ssd:ParameterBindings>`` with one binding whose source is
``resources/<component>.ssv``, a ``<ssv:ParameterSet>`` whose parameter names are the FMU's
variable names (relative to the component). libcosim applies component-level bindings and ignores
system-level ones; ecos applies a binding only when the set is selected by its name at
initialization (every .ssv here carries the same set name, :data:`PARAMETER_SET`); fmpy.ssp
applies none itself and takes one set, with names prefixed ``component.``, as an argument
(:func:`fmpy_parameter_set`).

Every value is typed from the FMU's model description (Real, Integer, Boolean; an Enumeration by
its item's integer value as ``ssv:Integer``, which is what ``fmi2SetInteger`` takes), and every name
is checked against it (a connector must be an input or output of the FMU, a bound value a
parameter, an input or a variable with ``initial="exact"``, such as the plant's initial state): a wrong name is an :class:`SspError`, never a silently unapplied value.

Layer: fmi (imports fmpy and trirotor.fmi.plant only).
"""

from __future__ import annotations

import os
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

from fmpy import read_model_description

from trirotor.fmi.fmu_build import add_zip_member
from trirotor.fmi.plant import FmuFileMissing

__all__ = ["PARAMETER_SET", "SspComponent", "SspConnection", "SspError", "fmpy_parameter_set", "write_ssp"]

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
#: The name of every component's parameter set (ecos: ``sim.init(parameter_set=PARAMETER_SET)``).
PARAMETER_SET = "scenario"

Value = float | int | bool


class SspError(ValueError):
    """A component, connection or value that does not fit its FMU (found before anything is written)."""


@dataclass(frozen=True)
class SspComponent:
    """One FMU of the system. ``name``: the component (instance) name; ``fmu``: the FMU file
    (stored as ``resources/<file name>``); ``inputs``/``outputs``: its connectors (FMU variable
    names); ``values``: start values of parameters and inputs by variable name, in SI units."""

    name: str
    fmu: Path
    inputs: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ()
    values: Mapping[str, Value] = field(default_factory=dict)


@dataclass(frozen=True)
class SspConnection:
    """``start_element.start_connector`` (an output) -> ``end_element.end_connector`` (an input)."""

    start_element: str
    start_connector: str
    end_element: str
    end_connector: str


def _q(ns: str, tag: str) -> str:
    return f"{{{ns}}}{tag}"


@dataclass(frozen=True)
class _Var:
    type: str  # Real, Integer, Boolean, Enumeration (FMI 3.0 Float64 -> Real, Int32/Int64 -> Integer)
    causality: str
    initial: str | None
    unit: str | None
    items: Mapping[str, int]  # an Enumeration's item name -> value


_FMI3_TYPES = {"Float64": "Real", "Float32": "Real", "Int32": "Integer", "Int64": "Integer", "Int16": "Integer",
               "Int8": "Integer", "UInt8": "Integer", "UInt16": "Integer", "UInt32": "Integer", "UInt64": "Integer"}


def _variables(fmu: Path) -> dict[str, _Var]:
    md = read_model_description(str(fmu), validate=False)
    out: dict[str, _Var] = {}
    for v in md.modelVariables:
        kind = _FMI3_TYPES.get(v.type, v.type)
        unit = v.unit or (v.declaredType.unit if v.declaredType is not None else None)
        items = {i.name: int(i.value) for i in (v.declaredType.items if v.declaredType is not None
                                                 and getattr(v.declaredType, "items", None) else ())}
        out[v.name] = _Var(kind, v.causality, v.initial, unit, items)
    return out


def _check(c: SspComponent, variables: Mapping[str, _Var]) -> None:
    for kind, names in (("input", c.inputs), ("output", c.outputs)):
        for n in names:
            v = variables.get(n)
            if v is None or v.causality != kind:
                raise SspError(f"component {c.name!r}: {c.fmu.name} has no {kind} {n!r}")
    for n, value in c.values.items():
        v = variables.get(n)
        if v is None or not (v.causality in ("parameter", "input") or v.initial == "exact"):
            raise SspError(f"component {c.name!r}: {c.fmu.name} has no parameter, input or variable with "
                           f"initial = 'exact' named {n!r}")
        if v.type == "Enumeration" and isinstance(value, str) and value not in v.items:
            raise SspError(f"component {c.name!r}: {n} = {value!r} is not an item of {sorted(v.items)}")


def _typed(v: _Var, value: Value | str) -> tuple[str, str]:
    """The ssv element and value attribute of one value."""
    if v.type == "Boolean":
        return "Boolean", "true" if value else "false"
    if v.type == "Enumeration":
        return "Integer", str(v.items[value] if isinstance(value, str) else int(value))
    if v.type == "Integer":
        return "Integer", str(int(value))
    return "Real", repr(float(value))


def _parameter_set(c: SspComponent, variables: Mapping[str, _Var]) -> bytes:
    root = ET.Element(_q(SSV_NS, "ParameterSet"), version="1.0", name=PARAMETER_SET)
    params = ET.SubElement(root, _q(SSV_NS, "Parameters"))
    for name, value in c.values.items():
        p = ET.SubElement(params, _q(SSV_NS, "Parameter"), name=name)
        tag, text = _typed(variables[name], value)
        attrs = {"value": text}
        if tag == "Real" and variables[name].unit:
            attrs["unit"] = variables[name].unit
        ET.SubElement(p, _q(SSV_NS, tag), attrs)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def _connectors(comp: ET.Element, c: SspComponent, variables: Mapping[str, _Var]) -> None:
    conns = ET.SubElement(comp, _q(SSD_NS, "Connectors"))
    for kind, names in (("input", c.inputs), ("output", c.outputs)):
        for n in names:
            v = variables[n]
            el = ET.SubElement(conns, _q(SSD_NS, "Connector"), name=n, kind=kind)
            tag = "Integer" if v.type == "Enumeration" else v.type
            ET.SubElement(el, _q(SSC_NS, tag), {"unit": v.unit} if tag == "Real" and v.unit else {})


def _system_structure(name: str, description: str, components: Sequence[SspComponent],
                      connections: Sequence[SspConnection], variables: Mapping[str, Mapping[str, _Var]],
                      stop_time: float, step_size: float) -> bytes:
    for prefix, ns in (("ssd", SSD_NS), ("ssc", SSC_NS), ("ssv", SSV_NS), ("osp", OSP_NS)):
        ET.register_namespace(prefix, ns)
    root = ET.Element(_q(SSD_NS, "SystemStructureDescription"), version="1.0", name=name,
                      generationTool="trirotor export-ssp")
    system = ET.SubElement(root, _q(SSD_NS, "System"), name=name, description=description)
    elements = ET.SubElement(system, _q(SSD_NS, "Elements"))
    for c in components:
        comp = ET.SubElement(elements, _q(SSD_NS, "Component"), name=c.name,
                             type="application/x-fmu-sharedlibrary", source=f"resources/{c.fmu.name}")
        _connectors(comp, c, variables[c.name])
        if c.values:
            binds = ET.SubElement(comp, _q(SSD_NS, "ParameterBindings"))
            ET.SubElement(binds, _q(SSD_NS, "ParameterBinding"), type="application/x-ssp-parameter-set",
                          source=f"resources/{c.name}.ssv")
    wires = ET.SubElement(system, _q(SSD_NS, "Connections"))
    for w in connections:
        ET.SubElement(wires, _q(SSD_NS, "Connection"), startElement=w.start_element,
                      startConnector=w.start_connector, endElement=w.end_element, endConnector=w.end_connector)
    # libcosim reads its fixed step from this annotation of the system (its ssp_parser); others ignore it
    notes = ET.SubElement(system, _q(SSD_NS, "Annotations"))
    note = ET.SubElement(notes, _q(SSC_NS, "Annotation"), type="org.open-simulation-platform")
    info = ET.SubElement(note, _q(OSP_NS, "SimulationInformation"))
    ET.SubElement(info, _q(OSP_NS, "FixedStepMaster"), description="FixedStepAlgorithm", stepSize=repr(step_size))
    ET.SubElement(root, _q(SSD_NS, "DefaultExperiment"), startTime="0", stopTime=repr(stop_time))
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def _check_connections(components: Sequence[SspComponent], connections: Sequence[SspConnection]) -> None:
    by_name = {c.name: c for c in components}
    fed: set[tuple[str, str]] = set()
    for w in connections:
        a, b = by_name.get(w.start_element), by_name.get(w.end_element)
        if a is None or w.start_connector not in a.outputs:
            raise SspError(f"connection from {w.start_element}.{w.start_connector}: no such output connector")
        if b is None or w.end_connector not in b.inputs:
            raise SspError(f"connection to {w.end_element}.{w.end_connector}: no such input connector")
        if (w.end_element, w.end_connector) in fed:
            raise SspError(f"{w.end_element}.{w.end_connector} is fed by two connections")
        fed.add((w.end_element, w.end_connector))



def write_ssp(path: Path | str, name: str, components: Sequence[SspComponent], connections: Sequence[SspConnection],
              *, stop_time: float, step_size: float, description: str = "") -> Path:
    """Write an SSP 1.0 archive at ``path`` and return it: ``SystemStructure.ssd`` (one system
    ``name``; ``DefaultExperiment`` from 0 to ``stop_time`` [s], ``step_size`` [s] in the system's
    OSP annotation, which libcosim reads), ``resources/<fmu file>`` for each component and ``resources/<component>.ssv``
    for each component with values. Every name is checked against the FMUs first
    (:class:`SspError`); the archive is written to a temporary file and renamed into place."""
    path = Path(path)
    names = [c.name for c in components]
    if len(set(names)) != len(names):
        raise SspError(f"component names must differ: {names}")
    files = [c.fmu.name for c in components]
    if len(set(files)) != len(files):
        raise SspError(f"the components' FMU files must have different names: {files}")
    variables = {}
    for c in components:
        if not Path(c.fmu).is_file():
            raise FmuFileMissing(f"{c.fmu}: no such FMU")
        variables[c.name] = _variables(Path(c.fmu))
        _check(c, variables[c.name])
    _check_connections(components, connections)
    ssd = _system_structure(name, description, components, connections, variables, stop_time, step_size)
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=path.parent, prefix=".ssp-") as tmp:
        partial = Path(tmp) / path.name
        with zipfile.ZipFile(partial, "w") as zf:
            add_zip_member(zf, "SystemStructure.ssd", ssd)
            for c in components:
                add_zip_member(zf, f"resources/{c.fmu.name}", Path(c.fmu).read_bytes(), stored=True)
                if c.values:
                    add_zip_member(zf, f"resources/{c.name}.ssv", _parameter_set(c, variables[c.name]))
        os.replace(partial, path)
    return path


def fmpy_parameter_set(path: Path | str):
    """The component-level parameter sets of an SSP written by :func:`write_ssp` as the one
    parameter set ``fmpy.ssp.simulate_ssp(..., parameter_set=...)`` applies (names
    ``component.variable``): fmpy reads bindings but applies only the set it is handed. Booleans
    become 1.0 / 0.0: fmpy sets a Boolean to ``value != 0.0``, which is true for the string
    ``"false"`` (fmpy 0.3.32, simulation.set_value)."""
    from fmpy.ssp.ssd import ParameterSet, read_ssd

    ssd = read_ssd(str(path))
    merged = ParameterSet(name=PARAMETER_SET)
    merged.parameters = []
    for element in ssd.system.elements:
        for binding in element.parameterBindings:
            for values in binding.parameterValues:
                for p in values.parameters:
                    p.name = f"{element.name}.{p.name}"
                    if p.type == "Boolean":
                        p.value = 1.0 if p.value in ("true", "1") else 0.0
                    merged.parameters.append(p)
    return merged
