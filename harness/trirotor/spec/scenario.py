"""Scenario files: a TOML schema (pydantic v2) and a loader whose errors name the file and the field.

A scenario file is marked by ``kind = "trirotor.scenario"`` at its top level, so that tools (the
pytest plugin, ``trirotor check``) can tell it from any other TOML file. Every quantity is SI; angles
are in rad. See ``docs/scenarios.md`` for a field-by-field description.
"""

from __future__ import annotations

import functools
import math
import re
import tomllib
from pathlib import Path
from typing import Annotated, Any, Callable, ClassVar, Literal, Union

from pydantic import BaseModel, BeforeValidator, Field, PlainValidator, PrivateAttr, ValidationError, field_validator, model_validator

from trirotor_control import DEFAULT_MASS, ParameterError, SmcTdeParams
from trirotor.errors import BadInput
from trirotor.spec.plugins import PluginError, check_controller_class
from trirotor.spec.schema import MAX_FILE_BYTES, FileProblem, StrictModel, check_folder_name, did_you_mean, read_text_file
from trirotor.spec.signals import SignalSpec, for_axis

SCENARIO_KIND = "trirotor.scenario"
SWEEP_KIND = "trirotor.sweep"

AXES = ("phi", "theta", "psi")
STATE_NAMES = ("phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot")
DISTURBANCE_INPUTS = ("h_phi", "h_theta", "h_psi", "tau_d_phi", "tau_d_theta", "tau_d_psi")

# Table I of the paper (kg m^2, m), from the controller's defaults so that there is one copy in
# Python; the tail tilt alpha is not given there, pi/6 is our documented choice.
_PAPER = SmcTdeParams()
TABLE_I = {name: getattr(_PAPER, name) for name in ("Ix", "Iy", "Iz", "l1", "l2", "l3")}
DEFAULT_ALPHA = _PAPER.alpha

PositiveFloat = Annotated[float, Field(gt=0)]

# --- angles and rates with units: "45 deg", "0.5 rad", "30 deg/s", converted once at load ----------

_UNIT_RE = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([A-Za-z°/]+(?:\s*/\s*s)?)\s*$")
_ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180, "degree": math.pi / 180, "degrees": math.pi / 180,
                "°": math.pi / 180, "mrad": 1e-3}
_RATE_UNITS = {f"{u}/s": f for u, f in _ANGLE_UNITS.items()} | {"rpm": 2 * math.pi / 60}


def _with_unit(units: dict[str, float], kind: str, si: str):
    def convert(value: Any) -> Any:
        if not isinstance(value, str):
            return value  # a number is SI already (rad, rad/s); the field's own checks follow
        m = _UNIT_RE.match(value)
        unit = re.sub(r"\s+", "", m.group(2)) if m else ""
        if not m or unit not in units:
            examples = '"45 deg" or "0.5 rad"' if si == "rad" else '"30 deg/s" or "0.5 rad/s"'
            raise ValueError(f"{value!r} is not {kind}: write a number in {si} or a string such as "
                             f"{examples} (units: {', '.join(units)})")
        number = float(m.group(1)) * units[unit]
        if not math.isfinite(number):
            raise ValueError(f"{value!r} is not a finite {kind}")
        return number

    return BeforeValidator(convert)


#: An angle [rad]: a number in rad, or a string with its unit ("45 deg", "0.5 rad"), converted at load.
Angle = Annotated[float, _with_unit(_ANGLE_UNITS, "an angle", "rad")]
#: A rate [rad/s]: a number in rad/s, or a string with its unit ("30 deg/s", "0.5 rad/s").
Rate = Annotated[float, _with_unit(_RATE_UNITS, "an angular rate", "rad/s")]

#: Every metric a run reports: unit and one line of description (harness/trirotor/analysis/metrics.py computes them;
#: all but reaching_bound can be a criterion).
METRIC_INFO = {
    "rms_error": ("rad", "RMS of the tracking error e = angle - reference from metrics.start_time"),
    "iae": ("rad s", "integral of |e| dt from metrics.start_time"),
    "itae": ("rad s^2", "integral of t |e| dt from metrics.start_time"),
    "max_error": ("rad", "largest |e| from metrics.start_time"),
    "final_error": ("rad", "|e| at the last sample"),
    "settling_time": ("s", "time from the last reference jump (else t = 0) until |e| stays within metrics.settling_band"),
    "reaching_time": ("s", "first sample where the sliding variable S reached zero (SMC controllers)"),
    "reaching_bound": ("s", "the reaching-time bound (17) where its premise holds"),
    "reaching_margin": ("s", "reaching_bound + Ts - reaching_time (>= 0: the bound held)"),
    "control_tv": ("N m", "total variation of the applied torque, sum |u_k+1 - u_k| (chattering)"),
    "peak_torque": ("N m", "largest |applied torque|"),
    "h_error_rms": ("rad/s^2", "RMS of h_total - h_hat from metrics.start_time; h_total = h + the effect of "
                               "tau_d and of the model mismatch (controllers with h_hat; docs/reports.md)"),
}
METRIC_UNITS = {name: unit for name, (unit, _) in METRIC_INFO.items()}

# A run is recorded in memory (one 31-value row per sample) and its stage grid precomputed, so its
# length is bounded: 1e6 samples is 50 min at Ts = 3 ms, about 1 GB of rows.
MAX_SAMPLES = 1_000_000
#: Sample time bounds [s]: below MIN_TS no controller runs (and t = k Ts loses its digits); a
#: scenario beyond PLAUSIBLE_TS or longer than PLAUSIBLE_SAMPLES samples is valid but warned about.
MIN_TS = 1e-6
MAX_TS = 3600.0
PLAUSIBLE_TS = 0.1
PLAUSIBLE_SAMPLES = 200_000
#: The largest plausible |angle| [rad] of a field in rad: beyond it the number is likely in degrees.
PLAUSIBLE_ANGLE = 2 * math.pi
MAX_STAGE_STEPS = 4_000_000  # samples x RK4 substeps


def _positive_vec3(value: Any) -> tuple[float, float, float]:
    """A positive number (broadcast to the three axes) or a list of three positive numbers."""
    items = [value] * 3 if isinstance(value, (int, float)) and not isinstance(value, bool) else value
    if not isinstance(items, (list, tuple)) or len(items) != 3:
        raise ValueError(f"must be a positive number or a list of 3 positive numbers, got {value!r}")
    out = []
    for i, v in enumerate(items):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            where = f"[{i}] " if isinstance(value, (list, tuple)) else ""
            raise ValueError(f"{where}must be a finite number > 0, got {v!r}")
        out.append(float(v))
    return (out[0], out[1], out[2])


PositiveVec3 = Annotated[Any, PlainValidator(_positive_vec3)]


def _vec3_of(kind: str, ok) -> Any:
    def check(value: Any) -> tuple[float, float, float]:
        items = [value] * 3 if isinstance(value, (int, float)) and not isinstance(value, bool) else value
        if not isinstance(items, (list, tuple)) or len(items) != 3:
            raise ValueError(f"must be {kind} or a list of 3, got {value!r}")
        for i, v in enumerate(items):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not ok(v):
                where = f"[{i}] " if isinstance(value, (list, tuple)) else ""
                raise ValueError(f"{where}must be {kind}, got {v!r}")
        return (float(items[0]), float(items[1]), float(items[2]))

    return Annotated[Any, PlainValidator(check)]


NonNegativeVec3 = _vec3_of("a finite number >= 0", lambda v: v >= 0)
RealVec3 = _vec3_of("a finite number", lambda v: True)


class ScenarioError(BadInput, ValueError):
    """A scenario (or sweep) file is unreadable or invalid; ``str()`` is the user-facing message."""

    prefix = ""

    def __init__(self, path: Path | str, problems: list[str]):
        self.path = Path(path)
        self.problems = problems
        super().__init__("\n".join(f"{self.path}: {p}" for p in problems))


_Strict = StrictModel


class InitialState(_Strict):
    """Initial state of the plant: Euler angles [rad] and their rates [rad/s]."""

    phi: Angle = 0.0
    theta: Angle = 0.0
    psi: Angle = 0.0
    phi_dot: Rate = 0.0
    theta_dot: Rate = 0.0
    psi_dot: Rate = 0.0

    def as_tuple(self) -> tuple[float, ...]:
        return tuple(getattr(self, n) for n in STATE_NAMES)


class _InertiaGeometry(_Strict):
    """Inertias [kg m^2], arm lengths [m] and tail tilt [rad]; defaults are Table I and pi/6."""

    Ix: PositiveFloat = TABLE_I["Ix"]
    Iy: PositiveFloat = TABLE_I["Iy"]
    Iz: PositiveFloat = TABLE_I["Iz"]
    l1: PositiveFloat = TABLE_I["l1"]
    l2: PositiveFloat = TABLE_I["l2"]
    l3: PositiveFloat = TABLE_I["l3"]
    alpha: Annotated[Angle, Field(gt=0, lt=math.pi)] = DEFAULT_ALPHA


class PlantSpec(_InertiaGeometry):
    """Plant parameter overrides; defaults are Table I. ``alpha`` [rad] is the plant's tail tilt input.
    ``fmu``: "fmi2" (our FMI 2.0 FMU, the default), "fmi3" (our FMI 3.0 FMU) or the path of another
    FMU with the same variables (relative to the scenario's folder)."""

    pitch_limit: Annotated[Angle, Field(gt=0, lt=math.pi / 2)] | None = None
    fmu: str = "fmi2"
    # The real actuators, inside the plant FMU (docs/fmu.md): the controller does not know them.
    f_min: float | None = Field(None, description="rotor thrust lower limit [N]")
    f_max: float | None = Field(None, description="rotor thrust upper limit [N]")
    tau_motor: Annotated[float, Field(ge=0)] | None = Field(None, description="motor time constant [s]")
    alpha_min: Angle | None = Field(None, description="tail-servo lower limit [rad]")
    alpha_max: Angle | None = Field(None, description="tail-servo upper limit [rad]")
    alpha_rate_max: Annotated[Rate, Field(gt=0)] | None = Field(None, description="tail-servo rate limit [rad/s]")
    tau_servo: Annotated[float, Field(ge=0)] | None = Field(None, description="tail-servo time constant [s]")

    ACTUATOR_FIELDS: ClassVar[tuple[str, ...]] = ("f_min", "f_max", "tau_motor", "alpha_min", "alpha_max",
                                                 "alpha_rate_max", "tau_servo")

    @property
    def ideal_actuators(self) -> bool:
        """True when the plant's rotors and servo are the paper's (no limit, no lag: the defaults)."""
        return all(getattr(self, n) is None for n in self.ACTUATOR_FIELDS)

    @model_validator(mode="after")
    def _actuator_limits(self) -> "PlantSpec":
        for lo, hi in (("f_min", "f_max"), ("alpha_min", "alpha_max")):
            a, b = getattr(self, lo), getattr(self, hi)
            if a is not None and b is not None and a >= b:
                raise ValueError(f"{lo} ({a}) must be < {hi} ({b})")
        if self.alpha_rate_max is not None and not self.tau_servo:
            raise ValueError("alpha_rate_max needs tau_servo > 0 (the rate limit acts on the servo's lag)")
        return self

    @field_validator("fmu")
    @classmethod
    def _fmu_name(cls, v: str) -> str:
        if v not in ("fmi2", "fmi3") and not v.endswith(".fmu"):
            raise ValueError(f"{v!r}: must be 'fmi2', 'fmi3' or the path of an .fmu file")
        return v


class NominalModel(_InertiaGeometry):
    """The controller's own model of the plant. Defaults are Table I, *not* the plant overrides, so a
    scenario that changes the plant creates a model mismatch for the TDE to absorb."""


class SmcTdeSpec(_Strict):
    """The paper's SMC+TDE law (section III)."""

    type: Literal["smc_tde"]
    lam: PositiveVec3 = (10.0, 10.0, 10.0)
    K: PositiveVec3 = (2.0, 2.0, 2.0)
    L: PositiveFloat | None = Field(None, description="TDE delay [s]; default Ts")
    switching: Literal["sign", "sat", "tanh"] = "sign"
    phi_b: PositiveFloat | None = Field(None, description="boundary layer width for sat/tanh")
    use_tde: bool = True
    tde_filter_tau: Annotated[float, Field(ge=0)] | None = Field(
        None, description="time constant [s] of the optional low-pass on h_hat (docs/controller.md); none: off")
    implementation: Literal["python", "c"] = Field(
        "python",
        description="python: trirotor_control.SmcTdeController; c: the C library (controller/trirotor_control/c)")
    nominal: NominalModel = NominalModel()


class NoControlSpec(_Strict):
    """Zero torque: open loop, for checking the plant and the master."""

    type: Literal["none"]


class PythonControllerSpec(_Strict):
    """A controller class written by a user (docs/controllers.md): ``class = "package.module:Name"``,
    imported from the scenario's folder, the current folder or the installed packages, built with
    ``params`` as keyword arguments (and ``Ts``). ``nominal`` is the geometry the harness allocates a
    torque command with."""

    type: Literal["python"]
    class_: str = Field(alias="class", description="'package.module:ClassName'")
    params: dict[str, Any] = {}
    nominal: NominalModel = NominalModel()


class FmuControllerSpec(_Strict):
    """A controller FMU (FMI 2.0 or 3.0 Co-Simulation) in the loop: ``path`` (relative to the scenario's
    folder; default: ours, build/SmcTdeController.fmu, built from controller/trirotor_control/c), its ``params`` by
    variable name, and ``mapping`` from our names (phi, phi_ref, tau_phi, ...) to the FMU's
    (docs/controller_fmu.md). ``nominal`` is the geometry for allocating its torque command."""

    type: Literal["fmu"]
    path: str | None = None
    fmi_version: Literal["2.0", "3.0"] = Field(
        "2.0", description="which of our controller FMUs when path is not given (a given FMU says its own)")
    params: dict[str, float | int | bool | str] = {}
    mapping: dict[str, str | None] = {}
    nominal: NominalModel = NominalModel()


ControllerSpec = Annotated[Union[SmcTdeSpec, NoControlSpec, PythonControllerSpec, FmuControllerSpec],
                           Field(discriminator="type")]


class ActuationSpec(_Strict):
    """How commands reach the plant: rotor thrusts through an allocation, or body torques (tau_d inputs).

    ``allocation = "fixed_tilt"`` (the paper's): the exact inverse of (6) at the nominal tail tilt,
    thrusts clipped to [f_min, f_max] with the achieved torque reported to the controller.
    ``allocation = "tail_servo"``: the thrust-aware allocator (trirotor_control.ThrustAllocator):
    three torques and a total thrust ``thrust`` [N] (default ``mass`` g, hover) give f1, f2, f3 and
    the tail tilt alpha, which becomes a commanded input; limits f_min, f_max [N] and alpha_min,
    alpha_max [rad] saturate with roll and pitch before yaw before total thrust."""

    mode: Literal["thrust", "torque"] = "thrust"
    allocation: Literal["fixed_tilt", "tail_servo"] = "fixed_tilt"
    f_min: float | None = Field(None, description="lower thrust limit [N]")
    f_max: float | None = Field(None, description="upper thrust limit [N]")
    alpha_min: Annotated[Angle, Field(ge=-math.pi / 2, le=math.pi / 2)] | None = None
    alpha_max: Annotated[Angle, Field(ge=-math.pi / 2, le=math.pi / 2)] | None = None
    mass: PositiveFloat = Field(DEFAULT_MASS, description="vehicle mass [kg] for the hover thrust m g")
    thrust: PositiveFloat | None = Field(None, description="total thrust demand [N]; default mass * g")
    # What an SSP engine that exchanges values after each step does (docs/ssp.md): the command computed
    # at t_k acts on [t_(k+d), t_(k+d+1)); the first command u_0 also acts on the first d intervals
    # (the engines pass u_0 to the plant at initialization).
    delay_samples: Annotated[int, Field(ge=0, le=1000)] = Field(
        0, description="actuation delay d [samples]: u_k acts on [t_(k+d), t_(k+d+1)); u_0 before that")
    delay_compensation: bool = Field(
        False, description="tell the controller at each sample which command acts (report_applied), so "
                           "its TDE subtracts that one; needs delay_samples > 0")

    @model_validator(mode="after")
    def _limits_ordered(self) -> "ActuationSpec":
        if self.f_min is not None and self.f_max is not None and self.f_min >= self.f_max:
            raise ValueError(f"f_min ({self.f_min}) must be < f_max ({self.f_max})")
        if self.mode == "torque" and (self.f_min is not None or self.f_max is not None):
            raise ValueError("thrust limits f_min/f_max apply only with mode = 'thrust'")
        if self.allocation == "tail_servo" and self.mode != "thrust":
            raise ValueError("allocation = 'tail_servo' needs mode = 'thrust'")
        if self.delay_compensation and not self.delay_samples:
            raise ValueError("delay_compensation needs delay_samples > 0 (without a delay the command acts)")
        servo_only = [n for n in ("alpha_min", "alpha_max", "thrust") if getattr(self, n) is not None]
        if servo_only and self.allocation != "tail_servo":
            raise ValueError(f"{', '.join(servo_only)} apply only with allocation = 'tail_servo'")
        if self.alpha_min is not None and self.alpha_max is not None and self.alpha_min >= self.alpha_max:
            raise ValueError(f"alpha_min ({self.alpha_min}) must be < alpha_max ({self.alpha_max})")
        return self


class SolverSpec(_Strict):
    """Integration of the FMU between samples: fixed-step RK4 (default), adaptive scipy DOP853, or
    ``fmu``: the FMU's own Co-Simulation step over each Ts (thrusts held; disturbances set at each
    sample with their first derivative where the FMU interpolates inputs, else held)."""

    method: Literal["rk4", "scipy", "fmu"] = "rk4"
    engine: Literal["python", "native", "auto"] = Field(
        "python", description="python: the master's loop; native: the compiled closed loop (docs/native.md), "
                              "refused where it lacks a feature; auto: native where it can, else python")
    substeps: Annotated[int, Field(ge=1, le=1000)] = 1
    hold_inputs: bool = Field(
        False, description="hold each disturbance at its value at t_k over [t_k, t_k+1) (zero-order hold, "
                           "as an SSP engine holds a signal-source FMU's output) instead of evaluating it "
                           "at every integrator stage")
    rtol: PositiveFloat = 1e-10
    atol: PositiveFloat = 1e-12


class MetricsSpec(_Strict):
    """Metric settings: error metrics are computed from ``start_time`` [s]; the settling band [rad]."""

    start_time: Annotated[float, Field(ge=0)] = 0.0
    settling_band: PositiveFloat = 0.01


class BoundsSpec(_Strict):
    """A run whose state leaves these bounds ends with status ``diverged``."""

    max_abs_angle: Annotated[Angle, Field(gt=0)] = 2 * math.pi
    max_abs_rate: Annotated[Rate, Field(gt=0)] = 100.0


class SensorsSpec(_Strict):
    """What the controller measures: per axis (a number or a list of 3), noise (standard deviation,
    white, one draw per sample), a constant bias, quantization (step), and a delay in samples; with
    ``gyro = true`` the rates are measured as body rates p, q, r and converted to Euler rates with the
    measured angles, as an autopilot does. Defaults: ideal sensors (the paper's)."""

    angle_noise: NonNegativeVec3 = (0.0, 0.0, 0.0)
    rate_noise: NonNegativeVec3 = (0.0, 0.0, 0.0)
    angle_bias: RealVec3 = (0.0, 0.0, 0.0)
    rate_bias: RealVec3 = (0.0, 0.0, 0.0)
    angle_quantization: NonNegativeVec3 = (0.0, 0.0, 0.0)
    rate_quantization: NonNegativeVec3 = (0.0, 0.0, 0.0)
    delay: Annotated[int, Field(ge=0, le=1000)] = 0
    gyro: bool = False
    seed: Annotated[int, Field(ge=0)] = 0

    @property
    def ideal(self) -> bool:
        """True when the controller sees the plant's state exactly (the defaults)."""
        zero = (0.0, 0.0, 0.0)
        return (self.delay == 0 and not self.gyro and all(
            getattr(self, n) == zero for n in ("angle_noise", "rate_noise", "angle_bias", "rate_bias",
                                               "angle_quantization", "rate_quantization")))


class CompareSpec(_Strict):
    """Controllers ``trirotor compare`` runs on this scenario besides its own (docs/compare.md)."""

    controllers: list[str] = Field(default_factory=list, description="NAME[:param=value,...] each")


MetricName = Literal[tuple(m for m in METRIC_UNITS if m != "reaching_bound")]  # type: ignore[valid-type]


class Criterion(_Strict):
    """An acceptance criterion: ``metric`` on ``axis`` must lie in [min, max]. ``undefined``: what
    a metric the run cannot define means (shown as ``undefined: <reason>``): ``"fail"`` (the
    default: no verdict is a failed one) or ``"skip"`` (the criterion is skipped, said as such)."""

    metric: MetricName
    axis: Literal["phi", "theta", "psi"]
    max: float | None = None
    min: float | None = None
    description: str = ""
    undefined: Literal["fail", "skip"] = "fail"

    @model_validator(mode="after")
    def _has_bound(self) -> "Criterion":
        if self.max is None and self.min is None:
            raise ValueError("a criterion needs 'max' or 'min'")
        if self.max is not None and self.min is not None and self.min > self.max:
            raise ValueError(f"min ({self.min:g}) is greater than max ({self.max:g}): no value can pass")
        return self


_REQUIREMENT_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_.-]*$")


class Requirement(_Strict):
    """A requirement in Signal Temporal Logic (docs/falsification.md): ``stl`` in rtamt's
    discrete-time syntax over the recorded columns and e_phi, e_theta, e_psi (reference - angle),
    time bounds in seconds; its robustness at t = 0 must be >= 0."""

    name: str = Field(description="letters, digits, '_', '.', '-'; unique in the scenario")
    stl: str = Field(description="e.g. always[2:10](abs(e_psi) <= 0.001)")
    description: str = ""

    @field_validator("name")
    @classmethod
    def _name_ok(cls, v: str) -> str:
        if not _REQUIREMENT_NAME.match(v):
            raise ValueError(f"{v!r}: a requirement name starts with a letter or '_' and holds letters, "
                             "digits, '_', '.', '-'")
        return v


class Scenario(_Strict):
    """One co-simulation scenario."""

    kind: Literal["trirotor.scenario"]
    name: str = ""
    description: str = ""
    duration: PositiveFloat
    Ts: Annotated[float, Field(gt=0, description="sample time [s], in [MIN_TS, MAX_TS]")]
    initial: InitialState = InitialState()
    plant: PlantSpec = PlantSpec()
    controller: ControllerSpec
    actuation: ActuationSpec = ActuationSpec()
    reference: dict[Literal["phi", "theta", "psi"], SignalSpec] = {}
    disturbance: dict[
        Literal["h_phi", "h_theta", "h_psi", "tau_d_phi", "tau_d_theta", "tau_d_psi"], SignalSpec
    ] = {}
    solver: SolverSpec = SolverSpec()
    metrics: MetricsSpec = MetricsSpec()
    bounds: BoundsSpec = BoundsSpec()
    sensors: SensorsSpec = SensorsSpec()
    compare: CompareSpec = CompareSpec()
    expect_status: Literal["ok", "diverged", "fmu-error", "controller-error"] = Field(
        "ok", description="the status the run must end with; anything but ok makes the scenario a "
                          "negative control (no criteria: a run that ended early has no metrics to judge)")
    criteria: list[Criterion] = []
    requirement: list[Requirement] = []

    # Folder of the scenario file: relative table paths resolve against it.
    _base_dir: Path = PrivateAttr(default_factory=Path.cwd)
    # What later layers derive once per scenario (the controller's sliding law for bound (17)).
    _cache: dict = PrivateAttr(default_factory=dict)
    _warnings: list = PrivateAttr(default_factory=list)

    @property
    def warnings(self) -> list[str]:
        """Implausible but valid values found at load (``field: why``); ``check --strict`` refuses them."""
        return self._warnings

    @property
    def cache(self) -> dict:
        """A per-object dict for values derived from this scenario (keyed by what they depend on)."""
        return self._cache

    @property
    def base_dir(self) -> Path:
        """Folder that relative paths in this scenario (table files) are resolved against."""
        return self._base_dir

    @field_validator("name")
    @classmethod
    def _folder_name(cls, v: str) -> str:
        return check_folder_name(v) if v else v

    @field_validator("Ts")
    @classmethod
    def _sample_time(cls, v: float) -> float:
        if not MIN_TS <= v <= MAX_TS:
            raise ValueError(f"Ts = {v!r} s is outside [{MIN_TS:g}, {MAX_TS:g}] s, the sample times a run may have")
        return v

    @field_validator("reference")
    @classmethod
    def _reference_axes(cls, v: dict[str, Any]) -> dict[str, Any]:
        # a ulog reference's quaternion angle defaults to its axis (signals.for_axis)
        return {axis: for_axis(spec, axis) for axis, spec in v.items()}

    @model_validator(mode="after")
    def _consistent(self) -> "Scenario":
        if self.duration < self.Ts:
            raise ValueError(f"duration ({self.duration} s) is shorter than Ts ({self.Ts} s)")
        ratio = self.duration / self.Ts
        if not ratio <= MAX_SAMPLES + 1:  # an overflow to inf too: checked before math.ceil sees it
            raise ValueError(f"duration/Ts = {ratio:.3g} samples (duration {self.duration:g} s, Ts {self.Ts:g} s) "
                             f"is more than the {MAX_SAMPLES} a run may have")
        n = math.ceil(ratio - 1e-9)
        if n > MAX_SAMPLES:
            raise ValueError(f"duration/Ts = {n} samples (duration {self.duration:g} s, Ts {self.Ts:g} s) "
                             f"is more than the {MAX_SAMPLES} a run may have")
        if self.solver.method == "rk4" and n * self.solver.substeps > MAX_STAGE_STEPS:
            raise ValueError(f"{n} samples x {self.solver.substeps} substeps is more than the "
                             f"{MAX_STAGE_STEPS} integration steps a run may have")
        if not isinstance(self.controller, (SmcTdeSpec, PythonControllerSpec, FmuControllerSpec)) and (
                self.actuation.f_min is not None or self.actuation.f_max is not None):
            raise ValueError("actuation.f_min/f_max need a controller to allocate thrusts; "
                             "controller.type = 'none' applies zero thrust")
        if isinstance(self.controller, NoControlSpec) and self.actuation.allocation == "tail_servo":
            raise ValueError("actuation.allocation = 'tail_servo' needs a controller with a nominal geometry "
                             "to allocate with; controller.type = 'none' applies zero thrust (use fixed_tilt)")
        if isinstance(self.controller, SmcTdeSpec) and self.controller.L is not None:
            m = self.controller.L / self.Ts
            if round(m) < 1 or abs(m - round(m)) > 1e-9 * max(1.0, m):
                raise ValueError(f"controller.L must be a positive integer multiple of Ts (L/Ts = {m:.6g})")
        if self.actuation.mode == "torque" and any(k.startswith("tau_d_") for k in self.disturbance):
            raise ValueError("actuation.mode = 'torque' drives the tau_d_* inputs; a tau_d_* disturbance "
                             "cannot be used with it")
        h = self.Ts / (self.solver.substeps if self.solver.method == "rk4" else 1)
        for name in ("tau_motor", "tau_servo"):
            tau = getattr(self.plant, name)
            # RK4's stability limit on a first-order lag is h / tau < 2.785: past it the integration,
            # not the plant, blows up. The FMU's own CS step divides by cs_max_step instead.
            if tau and self.solver.method == "rk4" and h / tau > 2.5:
                need = math.ceil(self.Ts / (2.5 * tau))
                raise ValueError(f"plant.{name} = {tau:g} s is too fast for RK4 steps of {h:g} s (unstable for "
                                 f"h / tau > 2.785): set solver.substeps >= {need}")
        if self.expect_status != "ok" and self.criteria:
            raise ValueError(f"expect_status = '{self.expect_status}' takes no criteria: a run that ends "
                             "early has no metrics to judge")
        if self.metrics.start_time >= self.duration:
            raise ValueError("metrics.start_time must be before the end of the run")
        names = [r.name for r in self.requirement]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"several requirements are named {', '.join(dup)}")
        if self.expect_status != "ok" and self.requirement:
            raise ValueError(f"expect_status = '{self.expect_status}' takes no requirements: a run that "
                             "ends early has no complete trace to judge")
        return self

    @property
    def n_samples(self) -> int:
        """Number of sample intervals: the run covers [0, n_samples Ts] with n_samples Ts >= duration."""
        return int(math.ceil(self.duration / self.Ts - 1e-9))


# --- field-name vocabulary for "did you mean" suggestions -------------------------------------------

def _vocabulary() -> set[str]:
    words: set[str] = set()
    seen: set[type] = set()

    def walk(model: type[BaseModel]) -> None:
        if model in seen:
            return
        seen.add(model)
        for name, field in model.model_fields.items():
            words.add(name)
            for sub in models_in(field.annotation):
                walk(sub)

    walk(Scenario)
    words.update(AXES, DISTURBANCE_INPUTS)
    return words


def models_in(annotation: Any) -> list[type[BaseModel]]:
    out: list[type[BaseModel]] = []
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    for arg in getattr(annotation, "__args__", ()) or ():
        out.extend(models_in(arg))
    meta = getattr(annotation, "__metadata__", None)
    if meta is not None:
        out.extend(models_in(getattr(annotation, "__origin__", None)))
    return out


@functools.cache
def _scenario_vocabulary() -> frozenset[str]:
    return frozenset(_vocabulary())


@functools.cache
def _union_tags() -> frozenset[str]:
    """The ``type`` tags of the discriminated unions (signals, controllers), read off the models."""
    tags: set[str] = set()
    for union in (SignalSpec, ControllerSpec):
        for model in models_in(union):
            tags.update(getattr(model.model_fields["type"].annotation, "__args__", ()))
    return frozenset(tags)


def _loc_str(loc: tuple[Any, ...]) -> str:
    parts: list[str] = []
    for item in loc:
        if isinstance(item, int):
            parts.append(f"[{item}]")
        elif item in ("[key]",):
            continue
        else:
            # Union members show up in loc under their tag name; they are noise to a user.
            if parts and item in _union_tags() and not str(parts[-1]).startswith("["):
                continue
            parts.append(("." if parts else "") + str(item))
    return "".join(parts) or "(top level)"


def format_validation_error(err: ValidationError, vocabulary: frozenset[str] | None = None) -> list[str]:
    """Turn a pydantic error into lines of the form ``field.path: what is wrong (did you mean ...)``.
    ``vocabulary``: the field names to suggest from (default: the scenario schema's)."""
    words = _scenario_vocabulary() if vocabulary is None else vocabulary
    lines: list[str] = []
    for e in err.errors(include_url=False):
        loc = tuple(e.get("loc", ()))
        kind = e.get("type", "")
        msg = e.get("msg", "invalid")
        if kind == "extra_forbidden":
            bad = loc[-1] if loc else "?"
            lines.append(f"{_loc_str(loc)}: unknown field '{bad}'{did_you_mean(bad, words)}")
        elif kind == "literal_error":
            bad = e.get("input")
            expected = re.findall(r"'([^']*)'", str(e.get("ctx", {}).get("expected", "")))
            hint = did_you_mean(bad, expected) if isinstance(bad, str) else ""
            if "[key]" in loc:
                lines.append(f"{_loc_str(loc[:-1])}: unknown name '{bad}'{hint}; "
                             f"expected one of {', '.join(expected)}")
            else:
                lines.append(f"{_loc_str(loc)}: {_plain(msg)}{hint}")
        elif kind == "union_tag_invalid":
            bad = e.get("input", {}).get("type") if isinstance(e.get("input"), dict) else None
            expected = re.findall(r"'([^']*)'", str(e.get("ctx", {}).get("expected_tags", "")))
            hint = did_you_mean(bad, expected) if bad is not None else ""
            lines.append(f"{_loc_str(loc)}.type: unknown type '{bad}'{hint}; expected one of "
                         f"{', '.join(expected)}")
        elif kind == "missing":
            lines.append(f"{_loc_str(loc)}: required field is missing")
        else:
            lines.append(f"{_loc_str(loc)}: {_plain(msg)}")
    return lines


def _plain(msg: str) -> str:
    return msg.removeprefix("Value error, ").removeprefix("Assertion failed, ")


def read_toml(path: Path) -> dict[str, Any]:
    """Read a TOML file, raising ScenarioError with the file name and the parser's line/column."""
    try:
        text = read_text_file(path)
    except FileProblem as exc:
        raise ScenarioError(path, [str(exc)]) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(path, [f"TOML syntax error: {exc}"]) from None
    except RecursionError:
        raise ScenarioError(path, ["TOML syntax error: arrays or tables nested too deeply"]) from None


_KIND_HINTS = {
    SCENARIO_KIND: "a scenario file; run it with `trirotor run`",
    SWEEP_KIND: "a sweep file; run it with `trirotor sweep`",
    "trirotor.falsification": "a falsification file; run it with `trirotor falsify`",
}


def require_kind(data: dict[str, Any], path: Path, expected: str) -> None:
    """Raise ScenarioError unless the file's top-level ``kind`` is ``expected``."""
    kind = data.get("kind")
    if kind == expected:
        return
    if kind is None:
        raise ScenarioError(path, [f"kind: missing; the file must start with kind = \"{expected}\""])
    if kind in _KIND_HINTS:
        raise ScenarioError(path, [f"kind: this is {_KIND_HINTS[kind]}"])
    raise ScenarioError(path, [f"kind: expected \"{expected}\", got {kind!r}"])


def parse_scenario(data: dict[str, Any], path: Path | str = "<scenario>", check_buildable: bool = True,
                   checked: dict | None = None) -> Scenario:
    """Validate a scenario dictionary; ``path`` is used for messages and for the default name.
    ``check_buildable=False`` skips building every signal and the controller once (for a sweep
    worker: the client validated the same dict when it planned the run). ``checked``: a dict that
    the parses of one sweep's planning share, so that a signal every draw has unchanged is built
    and sampled once, not once per draw."""
    path = Path(path)
    require_kind(data, path, SCENARIO_KIND)
    written, data = data, reference_units(data)
    try:
        scenario = Scenario.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(path, format_validation_error(exc)) from None
    if not scenario.name:
        try:
            check_folder_name(path.stem)
        except ValueError as exc:
            raise ScenarioError(path, [f"name: not given, and the file name cannot be used instead: {exc}"]) from None
        scenario = scenario.model_copy(update={"name": path.stem})
    scenario._base_dir = path.parent.resolve()
    scenario._warnings = plausibility_warnings(written, scenario)  # as written: "400 deg" is meant
    problems = _check_buildable(scenario, checked) if check_buildable else []
    if problems:
        raise ScenarioError(path, problems)
    return scenario


def data_files(data: Any) -> list[str]:
    """The ``file`` of every signal (table, flight log) in a raw scenario dict's references and
    disturbances, sums' terms included, as written."""
    found: list[str] = []
    stack = [data.get(k) for k in ("reference", "disturbance")] if isinstance(data, dict) else []
    while stack:
        node = stack.pop()
        if isinstance(node, dict):
            if isinstance(node.get("file"), str):
                found.append(node["file"])
            stack.extend(node.values())
        elif isinstance(node, list):
            stack.extend(node)
    return sorted(set(found))


def resolve_data_path(folder: Path, name: str) -> Path:
    """A data path as the signals resolve it: ``~`` expanded, relative to the scenario's folder."""
    try:
        p = Path(name).expanduser()
    except RuntimeError:
        p = Path(name)
    return p if p.is_absolute() else folder / p


def files_read(sc: Scenario) -> dict[str, Path]:
    """The files a run of ``sc`` reads besides its own file, by the name the scenario gives them:
    signal data files, a plant FMU given by path, a controller FMU given by path (a Python
    plugin's modules: :func:`trirotor.spec.plugins.plugin_files`)."""
    data = sc.model_dump(mode="json", by_alias=True)
    out = {n: resolve_data_path(sc.base_dir, n) for n in data_files(data)}
    if sc.plant.fmu not in ("fmi2", "fmi3"):
        out[sc.plant.fmu] = sc.base_dir / sc.plant.fmu
    path = getattr(sc.controller, "path", None)
    if isinstance(sc.controller, FmuControllerSpec) and path is not None:
        out[path] = sc.base_dir / path
    return out


#: Fields in rad (by path in the file) whose plain numbers are checked for plausibility.
ANGLE_PATHS = ("initial.phi", "initial.theta", "initial.psi", "plant.alpha", "plant.alpha_min", "plant.alpha_max",
                "controller.nominal.alpha", "bounds.max_abs_angle")
#: Keys of a reference signal that hold an angle [rad], and a rate [rad/s].
_REFERENCE_ANGLE_KEYS = ("amplitude", "value", "offset", "initial", "final", "level", "low", "high", "values",
                         "phase", "mean", "std")
_REFERENCE_RATE_KEYS = ("slope",)


def _angle_or_rate(text: str, units: dict[str, float]) -> float | None:
    m = _UNIT_RE.match(text)
    unit = re.sub(r"\s+", "", m.group(2)) if m else ""
    if not m or unit not in units:
        return None
    value = float(m.group(1)) * units[unit]
    return value if math.isfinite(value) else None


def reference_units(data: dict[str, Any]) -> dict[str, Any]:
    """``data`` with the reference signals' angle and rate values given as unit strings
    (``final = "10 deg"``, ``slope = "5 deg/s"``) converted to rad and rad/s, once, at load; a
    string that is not one stays as it is (validation then names the field)."""
    refs = data.get("reference")
    if not isinstance(refs, dict):
        return data

    def convert(node: Any) -> Any:
        if isinstance(node, list):
            return [convert(x) for x in node]
        if not isinstance(node, dict):
            return node
        out = {}
        for k, v in node.items():
            units = _ANGLE_UNITS if k in _REFERENCE_ANGLE_KEYS else _RATE_UNITS if k in _REFERENCE_RATE_KEYS else None
            if isinstance(v, str) and units is not None:
                got = _angle_or_rate(v, units)
                out[k] = v if got is None else got
            else:
                out[k] = convert(v)
        return out

    return {**data, "reference": {axis: convert(spec) for axis, spec in refs.items()}}


def _numbers(node: Any) -> list[float]:
    if isinstance(node, bool):
        return []
    if isinstance(node, (int, float)):
        return [float(node)]
    if isinstance(node, list):
        return [x for item in node for x in _numbers(item)]
    return []


def _raw(data: dict, path: str) -> Any:
    node: Any = data
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def plausibility_warnings(data: dict[str, Any], sc: Scenario) -> list[str]:
    """Valid but implausible values of a scenario file (``field: why`` lines): an angle beyond 2 pi
    rad written as a plain number (likely degrees), Ts beyond PLAUSIBLE_TS, a run of more than
    PLAUSIBLE_SAMPLES samples, a scenario that judges nothing (no criterion, no requirement). A value written with its unit ("45 deg") is taken as meant."""
    out: list[str] = []

    def angle(where: str, v: float, units: bool = True) -> None:
        if abs(v) > PLAUSIBLE_ANGLE:
            # a signal's fields take plain numbers only: suggest the number in rad there
            hint = f'"{v:g} deg"' if units else f"{math.radians(v):.6g} (rad; {v:g} deg)"
            out.append(f"{where} = {v:g}: beyond 2 pi rad; degrees? write {hint}")

    for path in ANGLE_PATHS:
        for v in _numbers(_raw(data, path)):
            angle(path, v)
    stack = [(f"reference.{axis}", spec) for axis, spec in (data.get("reference") or {}).items()
             if isinstance(spec, dict)]
    while stack:
        where, node = stack.pop()
        for k, v in node.items():
            if isinstance(v, dict):
                stack.append((f"{where}.{k}", v))
            elif isinstance(v, list) and all(isinstance(x, dict) for x in v):
                stack.extend((f"{where}.{k}[{i}]", x) for i, x in enumerate(v))
            elif k in _REFERENCE_ANGLE_KEYS:
                for x in _numbers(v)[:1] if k != "values" else [max(_numbers(v), key=abs, default=0.0)]:
                    angle(f"{where}.{k}", x, units=False)
    if sc.Ts > PLAUSIBLE_TS:
        out.append(f"Ts = {sc.Ts:g} s: beyond {PLAUSIBLE_TS:g} s, slow for an attitude loop (the paper's is "
                   "0.003 s); milliseconds? write 0.003 for 3 ms")
    if not sc.criteria and not sc.requirement and sc.expect_status == "ok":
        out.append("no [[criteria]] and no [[requirement]]: nothing is judged, the run passes whenever it "
                   "finishes (add a criterion, or expect_status for a negative control)")
    if sc.n_samples > PLAUSIBLE_SAMPLES:
        out.append(f"duration/Ts = {sc.n_samples} samples: beyond {PLAUSIBLE_SAMPLES} (the bound is {MAX_SAMPLES}); "
                   "a long run in time and memory")
    return out


def tde_delay(scenario: Scenario) -> float:
    """The TDE delay L [s] of a scenario's smc_tde controller: ``controller.L``, default Ts."""
    L = getattr(scenario.controller, "L", None)
    return scenario.Ts if L is None else L


def smc_tde_params(scenario: Scenario) -> SmcTdeParams:
    """The trirotor_control.SmcTdeParams of a scenario's smc_tde controller (raises ParameterError)."""
    return SmcTdeParams(**_smc_tde_kwargs(scenario))


def _smc_tde_kwargs(scenario: Scenario) -> dict[str, Any]:
    spec = scenario.controller
    nom = spec.nominal
    kwargs = dict(
        lam=spec.lam, K=spec.K, Ts=scenario.Ts, L=tde_delay(scenario),
        Ix=nom.Ix, Iy=nom.Iy, Iz=nom.Iz, l1=nom.l1, l2=nom.l2, l3=nom.l3, alpha=nom.alpha,
        switching=spec.switching, use_tde=spec.use_tde,
    )
    if spec.phi_b is not None:
        kwargs["phi_b"] = spec.phi_b
    if spec.tde_filter_tau is not None:
        kwargs["tde_filter_tau"] = spec.tde_filter_tau
    return kwargs


#: Outcomes a planning's ``checked`` dict remembers (signals, SMC+TDE parameters: the first draws'
#: unchanged ones; a drawn one differs in every draw and is not worth keeping).
_CHECKED_MAX = 256


def _remembered(checked: dict | None, key: tuple, check: Callable[[], list[str]]) -> list[str]:
    """``check()``'s problems, from ``checked`` when the same key was checked before (and kept
    there while it holds fewer than _CHECKED_MAX outcomes); ``checked`` None: always checked."""
    if checked is None:
        return check()
    found = checked.get(key)
    if found is None:
        found = check()
        if len(checked) < _CHECKED_MAX:
            checked[key] = found
    return list(found)


def _check_buildable(sc: Scenario, checked: dict | None = None) -> list[str]:
    """What validation alone cannot see: every signal builds (table files, noise horizons) and is
    finite on the run's sample grid, with finite reference derivatives; the controller accepts its
    parameters. Returns problems as ``field.path: message`` lines. ``checked`` (see
    parse_scenario) holds the problems of signals already checked on the same grid."""
    problems: list[str] = []
    grid = (sc.n_samples, sc.Ts, sc.duration, str(sc.base_dir))
    for group, table in (("reference", sc.reference), ("disturbance", sc.disturbance)):
        for name, spec in table.items():
            key = (group, name, spec.model_dump_json(), grid) if checked is not None else ()
            problems += _remembered(checked, key, lambda g=group, n=name, s=spec: _check_signal(sc, g, n, s))
    problems += _check_controller(sc, checked)
    problems += _check_requirements(sc)
    fmu = sc.plant.fmu
    if fmu not in ("fmi2", "fmi3") and not (sc.base_dir / fmu).is_file():
        problems.append(f"plant.fmu: file not found: {sc.base_dir / fmu}")
    elif fmu not in ("fmi2", "fmi3"):
        from trirotor.spec.schema import FmuArchiveProblem, check_fmu_archive

        try:
            check_fmu_archive(sc.base_dir / fmu)
        except FmuArchiveProblem as exc:
            problems.append(f"plant.fmu: {exc}")
    problems += _check_controller_fmu(sc)
    return problems


def _check_requirements(sc: Scenario) -> list[str]:
    """Every requirement is STL that reads known signals, with bounds that hold a sample of the run."""
    from trirotor.spec.stl import StlProblem, compile_stl

    problems = []
    plugin = getattr(sc.controller, "type", "") not in ("smc_tde", "none")  # may record its own columns
    for i, req in enumerate(sc.requirement):
        try:
            compiled = compile_stl(req.stl, sc.Ts, known=None if not plugin else _ANY_NAME)
        except StlProblem as exc:
            problems.append(f"requirement[{i}].stl: {exc}")
            continue
        if compiled.horizon > sc.n_samples * sc.Ts + 1e-9:
            problems.append(f"requirement[{i}].stl: a time bound reaches {compiled.horizon:g} s, past the end "
                            f"of the run ({sc.duration:g} s)")
    return problems


class _AnyName(frozenset):
    """Every identifier (a plugin controller's telemetry columns are known only when it runs)."""

    def __contains__(self, item: object) -> bool:
        return True


_ANY_NAME = _AnyName()


def _check_signal(sc: Scenario, group: str, name: str, spec: Any) -> list[str]:
    """One signal of ``sc`` builds and is finite on the run's sample grid (a reference's first and
    second derivatives too)."""
    import numpy as np

    from trirotor.spec.signals import BuildContext, SignalError

    ctx = BuildContext(base_dir=sc.base_dir, duration=sc.duration + sc.Ts)
    try:
        sig = spec.build(ctx)
    except SignalError as exc:
        return [f"{group}.{name}: {exc}"]
    t = np.arange(sc.n_samples + 1) * sc.Ts
    with np.errstate(all="ignore"):
        arrays = sig.sample_derivs(t) if group == "reference" else (sig.sample(t),)
    for order, arr in enumerate(arrays):
        bad = np.nonzero(~np.isfinite(arr))[0]
        if len(bad):
            what = ("value", "first derivative", "second derivative")[order]
            return [f"{group}.{name}: the {what} is not finite at t = {t[bad[0]]:g} s"]
    return []


def _check_controller(sc: Scenario, checked: dict | None = None) -> list[str]:
    """The controller can be built: SMC+TDE parameters, or a plugin class that imports, satisfies
    the protocol and accepts its params. ``checked`` (see parse_scenario) holds the outcome of
    SMC+TDE parameters already checked (by their repr: the same doubles)."""
    if isinstance(sc.controller, SmcTdeSpec):
        kwargs = _smc_tde_kwargs(sc)

        def check() -> list[str]:
            try:
                SmcTdeParams(**kwargs)
            except ParameterError as exc:
                return [f"controller: {exc}"]
            return []

        return _remembered(checked, ("controller", repr(sorted(kwargs.items()))), check)
    elif isinstance(sc.controller, PythonControllerSpec):
        try:
            impl = check_controller_class(sc.controller.class_, sc.controller.params, sc.Ts, sc.base_dir)
        except PluginError as exc:
            return [f"controller.{exc.field}: {exc}"]
        if getattr(impl, "output", "torque") == "thrust" and sc.actuation.mode == "torque":
            return [f"controller.class: {sc.controller.class_} returns thrusts (output = 'thrust'); "
                    "it needs actuation.mode = 'thrust'"]
    return []


#: FMI versions a controller FMU may have (fmi/controller_fmu.FmuController drives these); the
#: check below is a function of the model description alone, so that a new version is one entry.
CONTROLLER_FMI_VERSIONS = ("2.", "3.")
_CTL_INPUTS = (*AXES, *(f"{a}_dot" for a in AXES), *(f"{a}_ref" for a in AXES),
               *(f"{a}_dot_ref" for a in AXES), *(f"{a}_ddot_ref" for a in AXES))
_CTL_REQUIRED = _CTL_INPUTS[:9]  # the state and the reference angles
_CTL_OUTPUTS = {"torque": tuple(f"tau_{a}" for a in AXES), "thrust": ("f1", "f2", "f3"),
                "S": tuple(f"S_{a}" for a in AXES), "h_hat": tuple(f"h_hat_{a}" for a in AXES)}
_CTL_APPLIED = (*(f"tau_{a}_applied" for a in AXES), "tau_applied_valid")


def controller_fmu_problems(md: Any, mapping: dict[str, str | None], params: dict[str, Any]) -> list[str]:
    """Why the harness cannot drive a controller FMU of model description ``md`` (fmpy's) with
    ``mapping`` and ``params`` (the scenario's), as ``field: message`` lines; [] when it can. Found
    before anything runs or moves: the FMI version and interface, the mapped inputs (the state
    and the references must be inputs), torque or thrust outputs, the parameters' names."""
    version = str(getattr(md, "fmiVersion", ""))
    if not version.startswith(CONTROLLER_FMI_VERSIONS):
        return [f"controller.path: an FMI {version} FMU; the controller FMU must be FMI "
                f"{' or '.join(v.rstrip('.') + '.x' for v in CONTROLLER_FMI_VERSIONS)} Co-Simulation"]
    if getattr(md, "coSimulation", None) is None:
        return ["controller.path: the FMU has no Co-Simulation interface; a controller FMU is stepped with DoStep"]
    variables = {v.name: v for v in md.modelVariables}
    known = set(_CTL_INPUTS) | {n for g in _CTL_OUTPUTS.values() for n in g} | set(_CTL_APPLIED) | {"Ts"}
    problems = [f"controller.mapping: unknown key {k!r}{did_you_mean(k, known)}" for k in mapping if k not in known]
    name = lambda key: mapping.get(key, key) if key in mapping else key  # noqa: E731
    wrong = []
    for key in _CTL_REQUIRED:
        var = variables.get(name(key)) if name(key) is not None else None
        if var is None:
            problems.append(f"controller.mapping: the FMU has no variable for {key} ({name(key)!r}); map it")
        elif var.causality != "input":
            wrong.append(f"{key} -> {var.name!r} is an {var.causality}")
    if wrong:
        problems.append("controller.mapping: " + "; ".join(wrong) + ": the state and references must be the "
                        "controller's inputs" + (" (is this a plant FMU?)" if len(wrong) > 3 else ""))
    has = {g: all(name(k) is not None and getattr(variables.get(name(k)), "causality", None) == "output" for k in keys)
           for g, keys in _CTL_OUTPUTS.items()}
    if not (has["torque"] or has["thrust"]):
        problems.append("controller.mapping: the FMU has neither torque outputs (tau_phi, tau_theta, tau_psi) nor "
                        "thrust outputs (f1, f2, f3)")
    for pname in params:
        var = variables.get(pname)
        if var is None:
            problems.append(f"controller.params: the FMU has no variable {pname!r}{did_you_mean(pname, variables)}")
        elif var.causality not in ("parameter", "input"):
            problems.append(f"controller.params: {pname!r} is an {var.causality}; only parameters and inputs can be given")
    return problems


def _check_controller_fmu(sc: Scenario) -> list[str]:
    """A controller FMU given by path can be driven: its archive may be extracted and its model
    description fits (:func:`controller_fmu_problems`). The default (ours, built on demand) fits.
    Remembered per file state, mapping and params: a sweep's draws read the FMU once."""
    spec = sc.controller
    if not isinstance(spec, FmuControllerSpec) or spec.path is None:
        return []
    path = sc.base_dir / spec.path
    try:
        st = path.stat()
    except OSError:
        return [f"controller.path: file not found: {path}"]
    if not path.is_file():
        return [f"controller.path: not a file: {path}"]
    key = (str(path), st.st_mtime_ns, st.st_size, repr(sorted(spec.mapping.items())), repr(sorted(spec.params.items())))
    if key not in _FMU_CHECKS:
        if len(_FMU_CHECKS) >= 64:
            _FMU_CHECKS.clear()
        _FMU_CHECKS[key] = tuple(_read_controller_fmu(path, spec))
    return list(_FMU_CHECKS[key])


_FMU_CHECKS: dict[tuple, tuple[str, ...]] = {}


def _read_controller_fmu(path: Path, spec: FmuControllerSpec) -> list[str]:
    from fmpy import read_model_description

    from trirotor.spec.schema import FmuArchiveProblem, check_fmu_archive

    try:
        check_fmu_archive(path)
        md = read_model_description(str(path))
    except FmuArchiveProblem as exc:
        return [f"controller.path: {exc}"]
    except Exception as exc:  # noqa: BLE001 - XML and schema errors of a file we do not own
        return [f"controller.path: {path}: not a readable FMU: {type(exc).__name__}: {exc}"]
    return controller_fmu_problems(md, dict(spec.mapping), dict(spec.params))


def load_scenario(path: Path | str) -> Scenario:
    """Load and validate a scenario file. Raises ScenarioError (never a bare traceback) on bad input."""
    path = Path(path)
    return parse_scenario(read_toml(path), path)


def is_scenario_file(path: Path) -> bool:
    """True when a .toml file declares ``kind = "trirotor.scenario"``: read as TOML, or, when it does
    not parse, by its text, so that a file with a syntax error is still recognised (and reported).
    A file that cannot be read at all is not recognised (see :func:`scenario_file_problem`)."""
    return declares_kind(path, SCENARIO_KIND)


def scenario_file_problem(path: Path) -> str | None:
    """Why a ``.toml`` file cannot even be examined (unreadable, not a regular file), else None."""
    if path.suffix != ".toml":
        return None
    try:
        _sniff_text(path)
    except FileProblem as exc:
        return str(exc)
    return None


def _sniff_text(path: Path) -> str:
    """The file's text for recognising its kind: UTF-16 decoded too (loading it then says why not)."""
    try:
        return read_text_file(path)
    except FileProblem as exc:
        why = str(exc)
        encoding = "utf-16" if "UTF-16" in why else "utf-8" if "UTF-8" in why or "limited to" in why else None
        if encoding is None:
            raise
    with open(path, "rb") as fh:  # a regular file: its head is enough to recognise the kind
        return fh.read(64 * 1024).decode(encoding, errors="replace")


def declares_kind(path: Path, kind: str) -> bool:
    if path.suffix != ".toml":
        return False
    try:
        text = _sniff_text(path)
    except (FileProblem, OSError):
        return False
    try:
        return tomllib.loads(text).get("kind") == kind
    except (tomllib.TOMLDecodeError, RecursionError):
        pass
    pattern = re.compile(r"""^\s*(kind|"kind"|'kind')\s*=\s*(["'])""" + re.escape(kind) + r"""\2\s*(#.*)?$""")
    for line in text.lstrip("\ufeff").splitlines():
        stripped = line.strip()
        if stripped.startswith("["):
            return False  # the kind key lives in the top-level table, before any [table]
        if pattern.match(line):
            return True
    return False
