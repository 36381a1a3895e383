"""SMC + TDE attitude controller of a tri-rotor UAV (Kali et al., section III).

Pure Python (``math`` only); imports neither fmpy nor the harness.

    >>> from trirotor_control import SmcTdeParams, SmcTdeController
    >>> ctl = SmcTdeController(SmcTdeParams())          # the paper's gains, Table I
    >>> tau = ctl.step(0.0, (0.1, 0.0, 0.0), (0.0, 0.0, 0.0),
    ...                (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

API: ``SmcTdeController(params).step(t, x1, x2, x1d, x2d, x2d_dot)`` returns the body torques
(tau_phi, tau_theta, tau_psi) [N m] from the Euler angles x1 [rad], their rates x2 [rad/s] and the
reference with its first two derivatives; call it every ``Ts`` seconds (a time that does not advance
by Ts raises SampleTimeError), then ``report_applied(tau)`` with the torque the plant really got
(after saturation), which the time-delay estimate uses at the next step. ``reset()`` restarts the
estimate. Bad parameters raise ParameterError naming the parameter; a non-finite input raises
NonFiniteInputError and leaves the state untouched. ``CSmcTdeController`` is the same law from the
C library (compiled from the shipped sources on first use), equal bit for bit. SI units, radians.
The full reference (timing diagram, the C API, error policy) is in the source repository's
docs/controller.md.
"""

__version__ = "0.2.0"

from .allocation import thrusts_to_torques, torques_to_thrusts
from .baselines import CascadedPid, ClassicalSmc, SmcTde, SmcTdeBoundaryLayer, SuperTwistingTde
from .errors import (
    EulerSingularityError,
    NonFiniteInputError,
    NonFiniteOutputError,
    ParameterError,
    SampleTimeError,
)
from .model import body_to_euler_rates, euler_to_body_rates, euler_matrix, euler_matrix_dot, euler_matrix_inv, f_and_g, nonlinear_torque
from .params import SWITCHING_MODES, SmcTdeParams
from .smc_tde import SmcTdeController
from .theory import gain_condition, reaching_time_bound, tde_error_bound
from .thrust_allocation import DEFAULT_MASS, ThrustAllocation, ThrustAllocator

__all__ = [
    "__version__",
    "CSmcTdeController",
    "CThrustAllocator",
    "SmcTde",
    "SmcTdeBoundaryLayer",
    "ClassicalSmc",
    "CascadedPid",
    "SuperTwistingTde",
    "DEFAULT_MASS",
    "ThrustAllocation",
    "ThrustAllocator",
    "SmcTdeParams",
    "SmcTdeController",
    "SWITCHING_MODES",
    "ParameterError",
    "NonFiniteInputError",
    "NonFiniteOutputError",
    "EulerSingularityError",
    "SampleTimeError",
    "torques_to_thrusts",
    "thrusts_to_torques",
    "reaching_time_bound",
    "gain_condition",
    "tde_error_bound",
    "euler_matrix",
    "body_to_euler_rates",
    "euler_to_body_rates",
    "euler_matrix_dot",
    "euler_matrix_inv",
    "nonlinear_torque",
    "f_and_g",
]


def __dir__() -> list[str]:
    # The C classes are in __all__ but loaded lazily: dir() and completion list them too.
    return sorted(set(globals()) | set(__all__))


def __getattr__(name: str):
    # The C binding is loaded on first use only: importing the package stays free of ctypes and
    # never starts a compiler.
    if name in ("CSmcTdeController", "CThrustAllocator"):
        from . import c_binding

        return getattr(c_binding, name)
    raise AttributeError(f"module 'trirotor_control' has no attribute {name!r}")
