"""A PD attitude controller with feedforward, written as a harness plugin (docs/controllers.md).

Computed torque on the nominal model of eq. (1): the desired Euler-angle acceleration

    a = x2d' + kd (x2d - x2) + kp (x1d - x1)            [rad/s^2]

is turned into a torque with the nominal inertia, u = J W a + N(x) (N: gyroscopic and W' terms,
trirotor_control.model.nonlinear_torque), so that with an exact model the error obeys
e'' + kd e' + kp e = 0 on each axis. There is no disturbance estimate: a constant h leaves a steady
error of h / kp, which is what sets this controller apart from SMC+TDE.
"""

from __future__ import annotations

import math

from trirotor_control import ParameterError
from trirotor_control.model import euler_matrix, nonlinear_torque


def _gains(name: str, value) -> tuple[float, float, float]:
    v = (value,) * 3 if isinstance(value, (int, float)) else tuple(value)
    if len(v) != 3 or not all(isinstance(g, (int, float)) and math.isfinite(g) and g > 0 for g in v):
        raise ParameterError(f"{name} must be a positive number or 3 positive numbers, got {value!r}")
    return (float(v[0]), float(v[1]), float(v[2]))


class PdFeedforward:
    output = "torque"          # step returns (tau_phi, tau_theta, tau_psi) [N m]
    telemetry = ("e",)         # recorded as e_phi, e_theta, e_psi [rad]

    def __init__(self, *, Ts: float, kp=25.0, kd=10.0, Ix=0.111132, Iy=0.13282, Iz=0.249039) -> None:
        self.kp, self.kd = _gains("kp", kp), _gains("kd", kd)
        self.J = _gains("Ix, Iy, Iz", (Ix, Iy, Iz))
        self.Ts = Ts
        self.reset()

    def reset(self) -> None:
        self.e = (0.0, 0.0, 0.0)

    def report_applied(self, tau) -> None:
        pass  # no internal model to correct

    def step(self, t, x1, x2, x1d, x2d, x2d_dot):
        a = [x2d_dot[i] + self.kd[i] * (x2d[i] - x2[i]) + self.kp[i] * (x1d[i] - x1[i]) for i in range(3)]
        W = euler_matrix(x1[0], x1[1])
        N = nonlinear_torque(x1, x2, *self.J)
        self.e = tuple(x1[i] - x1d[i] for i in range(3))
        return tuple(self.J[i] * sum(W[i][j] * a[j] for j in range(3)) + N[i] for i in range(3))
