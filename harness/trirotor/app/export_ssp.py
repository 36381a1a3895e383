"""``trirotor export-ssp SCENARIO -o FILE.ssp``: a scenario as one SSP 1.0 archive (docs/ssp.md).

Components: ``plant`` (the scenario's plant FMU, Co-Simulation), ``controller`` (our controller
FMU, FMI 2.0 or 3.0) and, when a reference or disturbance varies in time, ``signals`` (the
signal-source FMU, playing the values the harness samples at t_k). Every value of the scenario is
bound at component level (:mod:`trirotor.fmi.ssp`): the plant's parameters, tail tilt, initial
state (as the parameters ``phi_0 .. psi_dot_0``), constant disturbances and RK4 substep; the
controller's Ts, gains, TDE delay, switching (as the Integer ``switching_code``), nominal model,
constant references: parameters, which libcosim and ecos set (they set no state start value and
no Enumeration).

What an engine running the archive computes: a master that exchanges values after each step
(libcosim, ecos, fmpy.ssp) hands the plant, on [t_k, t_k+1), the command computed at t_(k-1), and
every input held at its value at t_k. That is ``trirotor run`` of the same scenario with
``[actuation] delay_samples = 1`` and ``[solver] hold_inputs = true`` (:func:`engine_equivalent`).
With ``[actuation] delay_compensation = true`` in the scenario, the archive also feeds the
controller's torque command back to its ``tau_*_applied`` inputs (``tau_applied_valid = true``):
at each step the TDE is told the command that acted, which is the previous one.

Refused, with the reason (exit code 2): what the archive cannot carry. A harness-side limit or
allocation (``actuation.f_min/f_max``, ``tail_servo``: the harness clips and reports), non-ideal
sensors, a Python or no controller, an FMU controller with a mapping, ``tde_filter_tau`` (not an
FMU parameter), a delay of more than one sample (the engine's own delay is the only one an SSP has).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from fmpy import read_model_description

from trirotor.errors import EXIT_BUILD, EXIT_PASS, BadInput, TrirotorError, WriteError
from trirotor.fmi.controller_fmu import build_controller_fmu
from trirotor.fmi.fmu_build import build_fmu
from trirotor.fmi.source_fmu import SOURCE_OUTPUTS, ensure_source_fmu
from trirotor.fmi.ssp import SspComponent, SspConnection, SspError, write_ssp
from trirotor.sim.schedule import sample_inputs
from trirotor.spec.scenario import (
    AXES, DISTURBANCE_INPUTS, STATE_NAMES, FmuControllerSpec, Scenario, SmcTdeSpec, load_scenario, tde_delay,
)
from trirotor_control.cbuild import default_build_dir

__all__ = ["CONTROLLER_FMU_NAMES", "INITIAL_STATE_PARAMETERS", "ExportRefused", "add_export_arguments",
           "build_controller_fmus", "cmd_export_ssp", "engine_equivalent", "export_notes", "export_ssp", "unexportable",
           "with_delay_compensation"]

#: ``trirotor build-fmu`` names of the controller FMUs -> FMI versions.
CONTROLLER_FMU_NAMES: dict[str, tuple[str, ...]] = {
    "controller": ("2.0", "3.0"), "controller-fmi2": ("2.0",), "controller-fmi3": ("3.0",)}
_SWITCHING = {"sign": 1, "sat": 2, "tanh": 3}  # the controller FMU's switching_code
#: the plant FMU's initial-state parameters (the states' start values under a parameter's name)
INITIAL_STATE_PARAMETERS = tuple(f"{n}_0" for n in STATE_NAMES)
_TELEMETRY = tuple(f"{g}_{a}" for g in ("tau", "S", "h_hat") for a in AXES)
_THRUSTS = ("f1", "f2", "f3")
_REFERENCE_INPUTS = tuple(f"{a}{s}" for s in ("_ref", "_dot_ref", "_ddot_ref") for a in AXES)


class ExportRefused(BadInput):
    """The scenario holds something an SSP of our FMUs cannot carry (exit code 2)."""

    prefix = ""  # the message starts with the scenario's name


class FmuBuildFailed(TrirotorError):
    """The plant or controller FMU could not be built (exit code 3)."""

    exit_code = EXIT_BUILD


def unexportable(sc: Scenario) -> list[str]:
    """Why ``sc`` cannot be exported (one line each); empty when it can."""
    why = []
    ctrl, act = sc.controller, sc.actuation
    if isinstance(ctrl, SmcTdeSpec):
        if ctrl.tde_filter_tau is not None:
            why.append("controller.tde_filter_tau: the h_hat low-pass is not a parameter of the controller FMU")
    elif isinstance(ctrl, FmuControllerSpec):
        if ctrl.path is not None or ctrl.mapping:
            why.append("controller.path/mapping: only our controller FMU, with its own names, is exported")
        clash = [n for n in ("l1", "l2", "l3", "alpha") if n in ctrl.params
                 and ctrl.params[n] != getattr(ctrl.nominal, n)]
        if clash:
            why.append(f"controller.params {', '.join(clash)} differ from controller.nominal, which the harness "
                       "allocates with: the SSP's FMU would allocate with the params")
    else:
        why.append(f"controller.type = {ctrl.type!r}: only smc_tde and our controller FMU exist as FMUs")
    if act.f_min is not None or act.f_max is not None:
        why.append("actuation.f_min/f_max: the harness clips and reports the thrusts; use the plant's own "
                   "limits (plant.f_min/f_max), which the plant FMU applies")
    if act.allocation == "tail_servo":
        why.append("actuation.allocation = 'tail_servo': the allocator runs in the harness, not in an FMU")
    if act.delay_samples > 1:
        why.append(f"actuation.delay_samples = {act.delay_samples}: an SSP engine delays by one sample, "
                   "no more (the only delay an SSP of these FMUs has)")
    if not sc.sensors.ideal:
        why.append("sensors: noise, bias, quantization, delay and gyro are harness models, not FMUs")
    return why


def export_notes(sc: Scenario) -> list[str]:
    """What the measured engines do not apply of an exported ``sc`` (docs/ssp.md), one line each."""
    notes = []
    if any(sc.initial.as_tuple()) and sc.plant.fmu not in ("fmi2", "fmi3") and not _has_initial_state_parameters(
            sc.base_dir / sc.plant.fmu):
        notes.append("the plant FMU has no phi_0 .. psi_dot_0: the initial state is bound as the start values of its "
                     "state outputs, which libcosim does not set (it sets parameters and inputs only; it starts at "
                     "rest); ecos and fmpy.ssp apply them")
    notes.append("fmpy.ssp starts every connection at 0: on its first step the controller sees zeros and the "
                 "plant gets zero thrust and signals; later steps are the loop above")
    return notes


def with_delay_compensation(sc: Scenario) -> Scenario:
    """``sc`` with ``[actuation] delay_samples = 1, delay_compensation = true``: exported, the
    controller is told the command that acted, and the loop regulates in an after-the-step engine."""
    act = sc.actuation.model_copy(update={"delay_samples": 1, "delay_compensation": True})
    out = sc.model_copy(update={"actuation": act})
    out._base_dir = sc.base_dir
    return out


def engine_equivalent(sc: Scenario) -> Scenario:
    """The scenario whose ``trirotor run`` an engine that exchanges values after each step
    reproduces on the export of ``sc``: one sample of actuation delay, inputs held over a sample."""
    act = sc.actuation.model_copy(update={"delay_samples": 1})
    solver = sc.solver.model_copy(update={"hold_inputs": True})
    out = sc.model_copy(update={"actuation": act, "solver": solver})
    out._base_dir = sc.base_dir
    return out


def _controller_values(sc: Scenario) -> dict[str, float | int | bool | str]:
    ctrl = sc.controller
    if isinstance(ctrl, FmuControllerSpec):
        # the harness allocates the FMU's torque with controller.nominal; in the SSP the FMU's own f outputs do
        geometry = {n: getattr(ctrl.nominal, n) for n in ("l1", "l2", "l3", "alpha")}
        params = dict(ctrl.params)
        sw = params.get("switching")
        if isinstance(sw, int) or sw in _SWITCHING:  # bound as its Integer twin, which every engine sets
            del params["switching"]
            params["switching_code"] = _SWITCHING.get(sw, sw)  # an unknown item stays, refused by name
        return {"Ts": sc.Ts, **geometry, **params}
    nom = ctrl.nominal
    values: dict[str, float | int | bool | str] = {"Ts": sc.Ts}
    for i, a in enumerate(AXES):
        values[f"lam_{a}"], values[f"K_{a}"] = ctrl.lam[i], ctrl.K[i]
    values.update(Ix=nom.Ix, Iy=nom.Iy, Iz=nom.Iz, l1=nom.l1, l2=nom.l2, l3=nom.l3, alpha=nom.alpha)
    values["delay_samples"] = int(round(tde_delay(sc) / sc.Ts))
    # the Integer twin of the Enumeration `switching`: libcosim and ecos set no Enumeration
    values["switching_code"] = _SWITCHING[ctrl.switching]
    values["use_tde"] = ctrl.use_tde
    if ctrl.phi_b is not None:
        values["phi_b"] = ctrl.phi_b
    return values


def _has_initial_state_parameters(plant_fmu: Path) -> bool:
    """True when the plant FMU has phi_0 .. psi_dot_0 (ours since version 4; False for a missing file)."""
    try:
        names = {v.name for v in read_model_description(str(plant_fmu)).modelVariables}
    except Exception:  # noqa: BLE001 - not an FMU: the export refuses it later, naming the file
        return False
    return set(INITIAL_STATE_PARAMETERS) <= names


def _plant_values(sc: Scenario, substeps: int, plant_fmu: Path) -> dict[str, float]:
    p = sc.plant
    values: dict[str, float] = {"Ix": p.Ix, "Iy": p.Iy, "Iz": p.Iz, "l1": p.l1, "l2": p.l2, "l3": p.l3,
                                "alpha": p.alpha, "cs_max_step": sc.Ts / substeps}
    if p.pitch_limit is not None:
        values["pitch_limit"] = p.pitch_limit
    for name in p.ACTUATOR_FIELDS:
        if getattr(p, name) is not None:
            values[name] = getattr(p, name)
    # the initial state as parameters (phi_0 ..), which libcosim sets, where the plant FMU has them;
    # a plant FMU of the user's without them gets the states' start values (libcosim ignores those)
    initial = INITIAL_STATE_PARAMETERS if _has_initial_state_parameters(plant_fmu) else STATE_NAMES
    values.update(zip(initial, sc.initial.as_tuple()))
    return values


@dataclass
class _Signals:
    """The scenario's references and disturbances: constants (bound as start values) and the
    varying ones, as the harness samples them at t_k (played by the signal-source FMU)."""

    plant_constants: dict[str, float]
    controller_constants: dict[str, float]
    varying: dict[str, tuple[str, list[float]]]  # input name -> (component, values at t_0..t_N)


def _signals(sc: Scenario) -> _Signals:
    s = sample_inputs(sc, 1)
    plant_c: dict[str, float] = {}
    ctrl_c: dict[str, float] = {}
    varying: dict[str, tuple[str, list[float]]] = {}
    columns = {**{f"{a}_ref": s.x1d[:, i] for i, a in enumerate(AXES)},
               **{f"{a}_dot_ref": s.x2d[:, i] for i, a in enumerate(AXES)},
               **{f"{a}_ddot_ref": s.x2d_dot[:, i] for i, a in enumerate(AXES)}}
    for name, col in columns.items():
        if name.split("_")[0] not in sc.reference:
            continue
        if float(col.min()) == float(col.max()):
            ctrl_c[name] = float(col[0])
        else:
            varying[name] = ("controller", col.tolist())
    for name in sc.disturbance:
        col = s.at_samples[:, DISTURBANCE_INPUTS.index(name)]
        if name in s.constant:
            plant_c[name] = s.constant[name]
        else:
            varying[name] = ("plant", col.tolist())
    return _Signals(plant_c, ctrl_c, varying)


def _signal_source(sc: Scenario, varying: dict[str, tuple[str, list[float]]], fmi_version: str,
                   build_dir: Path, tmp: Path) -> SspComponent:
    """The signal-source FMU (trirotor.fmi.source_fmu) playing the varying signals at t_k = k Ts,
    held in between: its table has the harness's own samples (the other outputs at 0, unconnected)."""
    n = sc.n_samples + 1
    columns = {name: varying[name][1] if name in varying else [0.0] * n for name in SOURCE_OUTPUTS}
    time = [k * sc.Ts for k in range(n)]
    name = "SignalSource.fmu" if fmi_version == "2.0" else "SignalSource-fmi3.fmu"
    fmu = ensure_source_fmu((time, columns), tmp / name, fmi_version=fmi_version, build_dir=build_dir)
    return SspComponent("signals", fmu, (), tuple(varying))


def _fmus(sc: Scenario, fmi_version: str, build_dir: Path) -> tuple[Path, Path]:
    try:
        if sc.plant.fmu in ("fmi2", "fmi3"):
            plant = build_fmu(build_dir, variant=sc.plant.fmu)
        else:
            plant = sc.base_dir / sc.plant.fmu
        return plant, build_controller_fmu(build_dir, fmi_version=fmi_version)
    except Exception as exc:  # noqa: BLE001 - a compiler error, an unwritable build folder
        raise FmuBuildFailed(f"could not build the FMUs: {exc}") from None


def export_ssp(sc: Scenario, path: Path | str, *, fmi_version: str = "2.0",
               build_dir: Path | str | None = None) -> Path:
    """Write scenario ``sc`` as the SSP 1.0 archive ``path`` (see the module docstring) and return
    it. ``fmi_version``: the controller FMU's ("2.0" or "3.0"); the plant is the scenario's
    ``plant.fmu``. Raises :class:`ExportRefused` with every reason the scenario cannot be exported."""
    why = unexportable(sc)
    if why:
        raise ExportRefused("\n".join(f"{sc.name}: {w}" for w in why))
    if fmi_version not in ("2.0", "3.0"):
        raise ExportRefused(f"fmi_version {fmi_version!r}: the controller FMU exists for '2.0' and '3.0'")
    out = Path(build_dir) if build_dir is not None else default_build_dir()
    plant_fmu, controller_fmu = _fmus(sc, fmi_version, out)
    sig = _signals(sc)
    substeps = sc.solver.substeps if sc.solver.method == "rk4" else 1
    thrust = sc.actuation.mode == "thrust"
    command = _THRUSTS if thrust else tuple(f"tau_{a}" for a in AXES)
    plant_in = _THRUSTS if thrust else tuple(f"tau_d_{a}" for a in AXES)
    compensate = sc.actuation.delay_compensation
    applied = tuple(f"tau_{a}_applied" for a in AXES) if compensate else ()
    ctrl_values = {**_controller_values(sc), **sig.controller_constants}
    if compensate:
        ctrl_values["tau_applied_valid"] = True
    varying_in = {c: tuple(n for n, (comp, _) in sig.varying.items() if comp == c) for c in ("plant", "controller")}
    components = [
        SspComponent("controller", controller_fmu, STATE_NAMES + applied + varying_in["controller"],
                     tuple(dict.fromkeys(command + _THRUSTS + _TELEMETRY)), ctrl_values),
        SspComponent("plant", plant_fmu, plant_in + varying_in["plant"], STATE_NAMES + tuple(f"tau_{a}" for a in AXES),
                     {**_plant_values(sc, substeps, plant_fmu), **sig.plant_constants}),
    ]
    wires = [SspConnection("plant", n, "controller", n) for n in STATE_NAMES]
    wires += [SspConnection("controller", c, "plant", p) for c, p in zip(command, plant_in)]
    wires += [SspConnection("controller", f"tau_{a}", "controller", f"tau_{a}_applied") for a in AXES if compensate]
    with tempfile.TemporaryDirectory(prefix="trirotor-export-ssp-") as tmp:
        if sig.varying:
            try:
                source = _signal_source(sc, sig.varying, fmi_version, out, Path(tmp))
            except Exception as exc:  # noqa: BLE001 - the compiler, an unwritable build folder
                raise FmuBuildFailed(f"could not build the signal-source FMU: {exc}") from None
            components.append(source)
            wires += [SspConnection(source.name, n, comp, n) for n, (comp, _) in sig.varying.items()]
        try:
            return write_ssp(path, sc.name or "scenario", components, wires, stop_time=sc.n_samples * sc.Ts,
                             step_size=sc.Ts, description=(sc.description.strip().splitlines() or [""])[0][:200])
        except SspError as exc:
            raise ExportRefused(f"{sc.name}: {exc}") from None


def build_controller_fmus(names: list[str], build_dir: Path | str | None, force: bool = False) -> list[Path]:
    """Build the controller FMUs named in ``names`` (keys of :data:`CONTROLLER_FMU_NAMES`)."""
    versions = dict.fromkeys(v for n in names for v in CONTROLLER_FMU_NAMES[n])
    out = Path(build_dir) if build_dir is not None else default_build_dir()
    return [build_controller_fmu(out, force=force, fmi_version=v) for v in versions]


def add_export_arguments(p: argparse.ArgumentParser) -> None:
    """The arguments of ``trirotor export-ssp``."""
    p.add_argument("scenario", type=Path, metavar="SCENARIO", help="the scenario file to export (.toml)")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="FILE.ssp", help="the SSP file to write")
    p.add_argument("--fmi-version", choices=("2.0", "3.0"), default="2.0",
                   help="FMI version of the controller FMU (default 2.0; the plant is the scenario's plant.fmu)")
    p.add_argument("--delay-compensation", action="store_true",
                   help="export with [actuation] delay_samples = 1, delay_compensation = true: the controller's "
                        "TDE is told which command acted, so the loop regulates in engines that exchange values "
                        "after the step (libcosim, ecos, fmpy.ssp); not for engines that step the controller "
                        "first (OMSimulator), where the command acts at once")


def cmd_export_ssp(args: argparse.Namespace) -> int:
    """``trirotor export-ssp``: prints the file written and what an engine's run equals."""
    if args.output.suffix != ".ssp":
        raise BadInput(f"-o {args.output}: the file name must end in .ssp")
    sc = load_scenario(args.scenario)
    if args.delay_compensation:
        sc = with_delay_compensation(sc)
    try:
        path = export_ssp(sc, args.output, fmi_version=args.fmi_version)
    except OSError as exc:
        raise WriteError(f"{args.output}: {exc}") from None
    print(path)
    for note in export_notes(sc):
        print(f"note: {note}", file=sys.stderr)
    print(f"note: an engine that exchanges values after each step (libcosim, ecos, fmpy.ssp) runs this as "
          f"`trirotor run` of {args.scenario} with [actuation] delay_samples = 1"
          f"{', delay_compensation = true' if sc.actuation.delay_compensation else ''} and [solver] "
          "hold_inputs = true (docs/ssp.md)", file=sys.stderr)
    return EXIT_PASS
