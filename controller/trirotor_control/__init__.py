"""SMC + TDE attitude controller of a tri-rotor UAV (Kali et al., section III).

Pure Python (``math`` only); imports neither fmpy nor the harness.

    >>> from trirotor_control import SmcTdeParams, SmcTdeController
    >>> ctl = SmcTdeController(SmcTdeParams())          # the paper's gains, Table I
    >>> tau = ctl.step(0.0, (0.1, 0.0, 0.0), (0.0, 0.0, 0.0),
    ...                (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

See docs/controller.md for the API, units, timing and error policy.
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


def __getattr__(name: str):
    # The C binding is loaded on first use only: importing the package stays free of ctypes and
    # never starts a compiler.
    if name in ("CSmcTdeController", "CThrustAllocator"):
        from . import c_binding

        return getattr(c_binding, name)
    raise AttributeError(f"module 'trirotor_control' has no attribute {name!r}")
