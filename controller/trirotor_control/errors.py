"""Exceptions raised by the controller package.

Every exception is a ``ValueError`` subclass so callers that only care about
"bad input" can catch ``ValueError``; the specific classes let an integrator
react differently (e.g. hold the last command on :class:`NonFiniteInputError`).

Whenever :meth:`SmcTdeController.step` raises one of the step-time errors
below, the controller state (TDE buffer, last values, sample clock) is left
exactly as it was before the call.
"""

from __future__ import annotations

__all__ = [
    "ParameterError",
    "NonFiniteInputError",
    "NonFiniteOutputError",
    "EulerSingularityError",
    "SampleTimeError",
]


class ParameterError(ValueError):
    """A controller parameter is invalid (raised at construction only)."""


class NonFiniteInputError(ValueError):
    """A measurement, reference, time or reported torque is NaN or +-inf.

    ``argument`` names the offending argument (e.g. ``"x2"``) and
    ``component`` its index (``None`` for the scalar ``t``).
    """

    def __init__(self, argument: str, component: int | None, value: object) -> None:
        where = argument if component is None else f"{argument}[{component}]"
        super().__init__(f"non-finite input {where} = {value!r}; controller state left untouched")
        self.argument = argument
        self.component = component
        self.value = value


class NonFiniteOutputError(ValueError):
    """All inputs were finite but so large that the torque overflowed."""


class EulerSingularityError(ValueError):
    """|cos(theta)| of the measurement is below ``params.cos_theta_min``.

    The ZYX Euler matrix W of eq. (2) has det(W) = cos(theta); near
    theta = +-pi/2 its inverse (needed for f and g of eq. (8)) blows up.
    """


class SampleTimeError(ValueError):
    """The sample time ``t`` did not advance by ``Ts`` since the previous step."""
