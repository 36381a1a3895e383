"""``trirotor new NAME``: a commented scenario file to start from, valid as written.

Each template is a complete scenario (it passes ``trirotor check`` and runs) whose comments say what
each field means, its unit and its default, so that a user edits rather than writes from scratch.
"""

from __future__ import annotations

import re
from pathlib import Path

from trirotor.errors import BadInput, WriteError
from trirotor.spec.schema import check_folder_name

_HEAD = '''# {name}: a trirotor scenario (written by `trirotor new {name} --template {template}`).
# Check it:  trirotor check {file}
# Run it:    trirotor run {file}          (results in results/{name}/: report.html, figures, CSV)
# Reference: trirotor list metrics | signals | controllers; docs/scenarios.md in the source tree.
# SI units throughout, angles in rad, frequencies in Hz.

kind = "trirotor.scenario"       # marks the file as a scenario (pytest collects it too)
name = "{name}"{pad}# results go to results/<name>/; default: the file name
'''

_CONTROLLER = '''
[controller]                     # the law under test; "smc_tde" is the paper's SMC + TDE, eqs. (9)-(15)
type = "smc_tde"                 # or "python" (class = "module:Class"), "fmu", "none"; `trirotor list controllers`
lam = 10.0                       # sliding-surface slope lambda [1/s]; a scalar or [phi, theta, psi]
K = 2.0                          # switching gain [rad/s^2]
L = 0.003                        # TDE delay [s], a whole multiple of Ts (default: Ts)
switching = "sign"               # "sign" (the paper), "sat" or "tanh" (boundary layer phi_b [rad/s])
'''

_DISTURBANCE = '''
# The lumped disturbance h on each Euler angle [rad/s^2], larger than K: only the TDE rejects it.
[disturbance.h_phi]
type = "sine"
amplitude = 3.0                  # rad/s^2
frequency = 0.25                 # Hz

[disturbance.h_theta]
type = "sine"
amplitude = 2.0
frequency = 0.15
offset = 1.0

[disturbance.h_psi]
type = "sine"
amplitude = 2.5
frequency = 0.2
phase = 1.5707963267948966       # rad
'''

_CRITERIA = '''
[metrics]
start_time = {start}                  # s: error metrics (rms, max, ...) are judged from here on
settling_band = 0.005            # rad: settled once |e| stays inside this band

# A criterion: the metric on an axis must lie within [min, max]. The run PASSes only when every
# criterion holds on a complete run. `trirotor list metrics` names them all, with units. The bounds
# here are about twice what this template measures: tighten them to what you need.
{reaching}[[criteria]]
metric = "settling_time"         # s, measured from the last reference jump (else t = 0)
axis = "psi"
max = {settle}
description = "error inside the band for good"

[[criteria]]
metric = "max_error"             # rad, the largest |e| from metrics.start_time on
axis = "psi"
max = {maxerr}

[[criteria]]
metric = "rms_error"             # rad
axis = "theta"
max = {rms}
'''

_TRACKING = '''description = """
Paper-like attitude tracking (Kali et al., section IV.B): sine references on the three angles from
rest, the SMC+TDE law with the paper's gains, Table I plant, a disturbance larger than K.
"""
duration = 10.0                  # s simulated
Ts = 0.003                       # controller sample time [s]

[initial]                        # plant initial state (rad, rad/s); default: all zero
phi = 0.0

# References per axis: constant, step, ramp, sine, square, chirp, pulse, 1-cos, sum, table, noise
# (`trirotor list signals` gives each type's fields and units).
[reference.phi]
type = "sine"
amplitude = 0.17                 # rad
frequency = 0.5                  # Hz

[reference.theta]
type = "sine"
amplitude = -0.17
frequency = 0.5

[reference.psi]
type = "sine"
amplitude = 0.52
frequency = 0.5
'''

_STABILIZATION = '''description = """
Paper-like attitude stabilization (Kali et al., section IV.A): from a tilted attitude back to
zero, the SMC+TDE law with the paper's gains, Table I plant, a disturbance larger than K.
"""
duration = 10.0                  # s simulated
Ts = 0.003                       # controller sample time [s]

[initial]                        # plant initial state (rad, rad/s); the references default to 0
phi = -0.4363
theta = 0.3142
psi = 0.3491
'''

_STEP = '''description = """
A step on each angle, the SMC+TDE law with a tanh boundary layer (no chattering), no disturbance:
a quick start for tuning lam, K and phi_b.
"""
duration = 5.0                   # s simulated
Ts = 0.003                       # controller sample time [s]

[reference.phi]
type = "step"
time = 0.5                       # s
final = 0.2                      # rad (initial = 0 before the step)

[reference.theta]
type = "step"
time = 0.5
final = -0.1

[reference.psi]
type = "step"
time = 0.5
final = 0.3
'''

_REACHING = '''[[criteria]]
metric = "reaching_margin"       # s: bound (17) + Ts - the reaching time of S; >= 0 is Theorem 3.1
axis = "phi"
min = 0.0
description = "S reaches 0 within bound (17) + Ts"

'''

#: Template name -> (one line for --help, body after the head, what follows the body).
TEMPLATES = {
    "tracking": ("sine references on three axes with a disturbance larger than K (the default)",
                 _TRACKING + _CONTROLLER + _DISTURBANCE, _CRITERIA.format(start="2.0", reaching=_REACHING, settle="1.5", maxerr="0.0005", rms="0.0003")),
    "stabilization": ("from a tilted attitude back to level, with the same disturbance",
                      _STABILIZATION + _CONTROLLER + _DISTURBANCE,
                      _CRITERIA.format(start="4.0", reaching=_REACHING, settle="4.0", maxerr="0.0005", rms="0.0003")),
    "step": ("steps on three axes, a tanh boundary layer, no disturbance",
             _STEP + _CONTROLLER.replace('switching = "sign"  ', 'switching = "tanh"  ')
             + "phi_b = 0.5                      # boundary-layer width [rad/s]\n",
             _CRITERIA.format(start="4.0", reaching="", settle="4.0", maxerr="3e-05", rms="2e-07")),
}


def scenario_text(name: str, template: str, file: str) -> str:
    """The text of template ``template`` for a scenario called ``name`` in ``file``."""
    if template not in TEMPLATES:
        raise BadInput(f"--template {template}: unknown; known: {', '.join(TEMPLATES)}")
    pad = " " * max(1, 33 - len(f'name = "{name}"'))
    _, body, tail = TEMPLATES[template]
    return _HEAD.format(name=name, template=template, file=file, pad=pad) + body + tail


def new_scenario(name: str, template: str = "tracking", directory: Path = Path("."), force: bool = False) -> Path:
    """Write ``<directory>/<name>.toml`` (``name`` may end in .toml) and return its path; refuses
    to overwrite an existing file unless ``force``."""
    stem = name[:-5] if name.endswith(".toml") else name
    if not re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.-]*", stem):
        raise BadInput(f"{name!r}: a scenario name is letters, digits, '_', '-' and '.' (it names "
                       "the file and the results folder)")
    try:
        check_folder_name(stem)  # the results folder's rules, its length included
    except ValueError as exc:
        raise BadInput(str(exc)) from None
    path = directory / f"{stem}.toml"
    if path.exists() and not force:
        raise BadInput(f"{path} exists; choose another NAME or pass --force to overwrite it")
    text = scenario_text(stem, template, str(path))
    try:
        directory.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise WriteError(f"cannot write {path}: {exc}") from None
    return path
