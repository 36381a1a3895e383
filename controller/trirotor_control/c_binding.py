"""ctypes binding of the C controller (controller/trirotor_control/c/smc_tde.c): :class:`CSmcTdeController`.

The same API as :class:`trirotor_control.SmcTdeController` (step, report_applied, reset and the
read-only properties), the same exception classes (:mod:`trirotor_control.errors`) and the same
numbers: the C step is a transcription of the Python one and agrees with it bit for bit on
glibc (tests/test_controller_c.py replays every shipped scenario through both).

The shared library is compiled on first use with the system C compiler (``$CC``, default ``cc``)
by :func:`trirotor_control.cbuild.build_shared_library` into the build folder of the FMUs
(:func:`trirotor_control.cbuild.default_build_dir`, or ``build_dir``), and rebuilt only when a
source or flag changes. Standard library only.

    >>> from trirotor_control import SmcTdeParams
    >>> from trirotor_control.c_binding import CSmcTdeController
    >>> ctl = CSmcTdeController(SmcTdeParams())
    >>> tau = ctl.step(0.0, (0.1, 0.0, 0.0), (0.0,) * 3, (0.0,) * 3, (0.0,) * 3, (0.0,) * 3)

Per step the binding packs the 16 inputs into one preallocated C array with a precompiled
``struct.Struct`` and calls ``smc_tde_step_packed`` without ``argtypes`` (no per-argument
conversion); the results are read from the controller's own memory, so the properties cost no
C call.
"""

from __future__ import annotations

import ctypes
import math
import struct
from pathlib import Path

from .cbuild import build_shared_library
from .errors import (
    EulerSingularityError,
    NonFiniteInputError,
    NonFiniteOutputError,
    ParameterError,
    SampleTimeError,
)
from .params import SmcTdeParams
from .thrust_allocation import DEFAULT_MASS, STANDARD_GRAVITY, ThrustAllocation, ThrustAllocator

__all__ = [
    "AllocParams",
    "C_SOURCE_DIR",
    "CSmcTdeController",
    "CThrustAllocator",
    "load_allocation_library",
    "body_to_euler_rates",
    "allocation_sources",
    "c_params",
    "c_sources",
    "euler_to_body_rates",
    "load_library",
    "reaching_time_bound",
    "thrusts_to_torques",
    "torques_to_thrusts",
]

#: Folder of smc_tde.h/.c and thrust_allocation.h/.c (shipped inside the installed package).
C_SOURCE_DIR: Path = Path(__file__).resolve().parent / "c"
_DEFAULT_MAX_DELAY = 16  # SMC_TDE_MAX_DELAY of smc_tde.h
_MODE = {"sign": 0, "sat": 1, "tanh": 2}
_ARGS = ("x1", "x2", "x1d", "x2d", "x2d_dot")
_NONFINITE = {-40: "t", -41: "x1", -42: "x2", -43: "x1d", -44: "x2d", -45: "x2d_dot"}
_ERR_NONFINITE_TAU_APPLIED = -46
_ERR_NONFINITE_OUTPUT = -47
_ERR_EULER = -48
_ERR_SAMPLE_TIME = -49
_ERR_NO_STEP = -50
_ERR_GAIN_CONDITION = -63

_PACK_INPUTS = struct.Struct("16d")
_VEC3 = struct.Struct("3d")
# Offsets [bytes] in smc_tde_result: u, S, e, h_hat, u_applied (3 doubles each).
_U, _S, _E, _HH, _UA = (24 * i for i in range(5))


class _Params(ctypes.Structure):
    """struct smc_tde_params of smc_tde.h (init only; a test checks it against the C validation)."""

    _fields_ = [
        ("lam", ctypes.c_double * 3), ("K", ctypes.c_double * 3), ("Ts", ctypes.c_double),
        ("L", ctypes.c_double), ("Ix", ctypes.c_double), ("Iy", ctypes.c_double), ("Iz", ctypes.c_double),
        ("l1", ctypes.c_double), ("l2", ctypes.c_double), ("l3", ctypes.c_double),
        ("alpha", ctypes.c_double), ("phi_b", ctypes.c_double), ("cos_theta_min", ctypes.c_double),
        ("switching", ctypes.c_int), ("use_tde", ctypes.c_int), ("tde_filter_tau", ctypes.c_double),
    ]


def c_params(p: SmcTdeParams) -> _Params:
    """The struct smc_tde_params of a validated :class:`SmcTdeParams` (None becomes 0: not given)."""
    return _Params(
        (ctypes.c_double * 3)(*p.lam), (ctypes.c_double * 3)(*p.K), p.Ts, p.L, p.Ix, p.Iy, p.Iz,
        p.l1, p.l2, p.l3, p.alpha, 0.0 if p.phi_b is None else p.phi_b, p.cos_theta_min,
        _MODE[p.switching], int(p.use_tde), 0.0 if p.tde_filter_tau is None else p.tde_filter_tau,
    )


_libraries: dict[Path, ctypes.CDLL] = {}


def c_sources() -> tuple[Path, Path]:
    """Paths of ``smc_tde.h`` and ``smc_tde.c`` (copy them into flight software; see docs)."""
    return (C_SOURCE_DIR / "smc_tde.h", C_SOURCE_DIR / "smc_tde.c")


def load_library(build_dir: Path | str | None = None, *, max_delay: int = _DEFAULT_MAX_DELAY,
                 force: bool = False) -> ctypes.CDLL:
    """Build (if needed) and load the C controller library; one load per library file.

    ``max_delay`` is the compile-time SMC_TDE_MAX_DELAY. Raises
    :class:`trirotor_control.cbuild.CBuildError` when compiling fails.
    """
    header, source = c_sources()
    defines = () if max_delay == _DEFAULT_MAX_DELAY else (f"SMC_TDE_MAX_DELAY={int(max_delay)}",)
    path = build_shared_library("smc_tde", [source], depends=[header], build_dir=build_dir,
                                defines=defines, force=force)
    lib = _libraries.get(path)
    if lib is None:
        lib = ctypes.CDLL(str(path))
        lib.smc_tde_sizeof.restype = ctypes.c_ulong
        lib.smc_tde_last.restype = ctypes.c_void_p
        lib.smc_tde_steps.restype = ctypes.c_ulonglong
        lib.smc_tde_last_time.restype = ctypes.c_double
        lib.smc_tde_status_string.restype = ctypes.c_char_p
        if lib.smc_tde_max_delay() != max_delay:
            raise RuntimeError(f"{path} was built with SMC_TDE_MAX_DELAY = {lib.smc_tde_max_delay()}, "
                               f"expected {max_delay}")
        _libraries[path] = lib
    return lib


def _status_text(lib: ctypes.CDLL, status: int) -> str:
    return lib.smc_tde_status_string(status).decode()


class CSmcTdeController:
    """The C implementation of :class:`trirotor_control.SmcTdeController`, same API and numbers.

    Parameters
    ----------
    params:
        A validated :class:`SmcTdeParams` (default: the paper's).
    time_tolerance:
        As for SmcTdeController: allowed deviation of ``t_k - t_{k-1}`` from Ts as a fraction of Ts;
        ``None`` disables the check.
    build_dir:
        Where the shared library is built and cached (default: ``default_build_dir()``).
    """

    __slots__ = ("_p", "_lib", "_mem", "_in", "_tau", "_f", "_res", "_step", "_report", "_thrusts",
                 "library_path")

    def __init__(self, params: SmcTdeParams | None = None, *, time_tolerance: float | None = 1e-3,
                 build_dir: Path | str | None = None) -> None:
        p = SmcTdeParams() if params is None else params
        if not isinstance(p, SmcTdeParams):
            raise TypeError(f"params must be SmcTdeParams, got {type(p).__name__}")
        if time_tolerance is None:
            tol = math.inf
        else:
            tol = float(time_tolerance)
            if not (math.isfinite(tol) and tol > 0.0):
                raise ValueError(f"time_tolerance must be finite and > 0 or None, got {time_tolerance!r}")
        max_delay = _DEFAULT_MAX_DELAY if p.n <= _DEFAULT_MAX_DELAY else -(-p.n // 16) * 16
        lib = load_library(build_dir, max_delay=max_delay)
        self._p = p
        self._lib = lib
        self._mem = (ctypes.c_double * -(-lib.smc_tde_sizeof() // 8))()  # 8-byte aligned, zeroed
        cp = c_params(p)
        st = lib.smc_tde_init(self._mem, ctypes.byref(cp), ctypes.c_double(tol))
        if st != 0:  # SmcTdeParams validated already: only a disagreement of the two rule sets
            raise ParameterError(f"the C controller refused the parameters: {_status_text(lib, st)}")
        self._res = (ctypes.c_double * 15).from_address(lib.smc_tde_last(self._mem))  # a view into _mem
        self._in = (ctypes.c_double * 16)()
        self._tau = (ctypes.c_double * 3)()
        self._f = (ctypes.c_double * 3)()
        self._step = lib.smc_tde_step_packed
        self._thrusts = lib.smc_tde_thrusts
        self._report = lib.smc_tde_report_applied
        self.library_path = Path(lib._name)

    # ------------------------------------------------------------------ API
    @property
    def params(self) -> SmcTdeParams:
        return self._p

    def reset(self) -> None:
        """Forget the TDE history, the sample clock and the last values."""
        self._lib.smc_tde_reset(self._mem)

    @property
    def S(self) -> tuple[float, float, float]:
        """Sliding variable S of the last step [rad/s]."""
        return _VEC3.unpack_from(self._res, _S)

    @property
    def e(self) -> tuple[float, float, float]:
        """Angle error x1 - x1d of the last step [rad]."""
        return _VEC3.unpack_from(self._res, _E)

    @property
    def h_hat(self) -> tuple[float, float, float]:
        """TDE estimate h_hat used in the last step [rad/s^2] (0 before n samples exist)."""
        return _VEC3.unpack_from(self._res, _HH)

    @property
    def u(self) -> tuple[float, float, float]:
        """Torque commanded by the last step (tau_phi, tau_theta, tau_psi) [N m]."""
        return _VEC3.unpack_from(self._res, _U)

    @property
    def u_applied(self) -> tuple[float, float, float]:
        """Torque the TDE will use for the last step: the reported one, else the command."""
        return _VEC3.unpack_from(self._res, _UA)

    @property
    def steps(self) -> int:
        """Number of successful steps since construction / :meth:`reset`."""
        return int(self._lib.smc_tde_steps(self._mem))

    @property
    def thrusts(self) -> tuple[float, float, float]:
        """(f1, f2, f3) [N] of the last command via the exact inverse of eq. (6)."""
        self._thrusts(self._mem, self._f)  # read every step by the master in thrust mode
        return _VEC3.unpack_from(self._f)

    def report_applied(self, tau_applied) -> None:
        """Tell the TDE which torque was actually applied after the LAST step (see SmcTdeController)."""
        a1, a2, a3 = tau_applied
        try:
            _VEC3.pack_into(self._tau, 0, a1, a2, a3)
        except struct.error:
            raise TypeError(f"tau_applied must hold 3 real numbers, got {tau_applied!r}") from None
        st = self._report(self._mem, self._tau)
        if st:
            if st == _ERR_NO_STEP:
                raise RuntimeError("report_applied() called before the first step() (or after reset())")
            if st == _ERR_NONFINITE_TAU_APPLIED:
                i = next(i for i, v in enumerate((a1, a2, a3)) if not math.isfinite(v))
                raise NonFiniteInputError("tau_applied", i, (a1, a2, a3)[i])
            raise RuntimeError(f"smc_tde_report_applied: {_status_text(self._lib, st)}")

    # ------------------------------------------------------------ hot path
    def step(self, t, x1, x2, x1d, x2d, x2d_dot) -> tuple[float, float, float]:
        """One control sample; returns the torque (tau_phi, tau_theta, tau_psi) [N m].

        Arguments and errors as :meth:`trirotor_control.SmcTdeController.step`; on any error the
        controller state is unchanged.
        """
        try:
            _PACK_INPUTS.pack_into(self._in, 0, t, *x1, *x2, *x1d, *x2d, *x2d_dot)
        except struct.error:
            _raise_shape_error(t, (x1, x2, x1d, x2d, x2d_dot))
        st = self._step(self._mem, self._in, None)
        if st:
            self._raise(st, t, (x1, x2, x1d, x2d, x2d_dot))
        return _VEC3.unpack_from(self._res, _U)

    def _raise(self, st: int, t, vecs: tuple) -> None:
        """Turn a refused step into the exception SmcTdeController raises (same class, same words)."""
        name = _NONFINITE.get(st)
        if name == "t":
            raise NonFiniteInputError("t", None, t)
        if name is not None:
            v = vecs[_ARGS.index(name)]
            i = next(i for i, c in enumerate(v) if not math.isfinite(c))
            raise NonFiniteInputError(name, i, v[i])
        p = self._p
        if st == _ERR_SAMPLE_TIME:
            raise SampleTimeError(
                f"t must advance by Ts = {p.Ts!r} per step: t = {t!r} after {self._lib.smc_tde_last_time(self._mem)!r}"
                " (state untouched; call reset() after a gap)"
            )
        if st == _ERR_EULER:
            th = float(vecs[0][1])
            raise EulerSingularityError(
                f"|cos(theta)| = {abs(math.cos(th)):.3g} < cos_theta_min = {p.cos_theta_min!r} at theta = {th!r} rad:"
                " Euler matrix W (2) not safely invertible (state untouched)"
            )
        if st == _ERR_NONFINITE_OUTPUT:
            raise NonFiniteOutputError("torque overflowed to a non-finite value from finite inputs (state untouched)")
        raise RuntimeError(f"smc_tde_step: {_status_text(self._lib, st)}")


def _raise_shape_error(t, vecs: tuple) -> None:
    """The inputs could not be packed: name the argument that is not 3 real numbers."""
    if isinstance(t, (str, bytes)) or not hasattr(t, "__float__"):
        raise TypeError(f"t must be a real number, got {t!r}")
    for name, v in zip(_ARGS, vecs):
        items = list(v)
        if len(items) != 3:
            raise ValueError(f"{name} must have 3 components, got {len(items)}")
        for c in items:
            if isinstance(c, (str, bytes)) or not hasattr(c, "__float__"):
                raise TypeError(f"{name} must hold real numbers, got {c!r}")
    raise TypeError("step() inputs must be real numbers")


# ----------------------------------------------------------------- helpers
def _vec(v) -> ctypes.Array:
    a, b, c = v
    return (ctypes.c_double * 3)(a, b, c)


def torques_to_thrusts(tau, l1: float, l2: float, l3: float, alpha: float) -> tuple[float, float, float]:
    """The C smc_tde_torques_to_thrusts (exact inverse of eq. (6)): torques [N m] -> thrusts [N]."""
    out = (ctypes.c_double * 3)()
    d = ctypes.c_double
    st = load_library().smc_tde_torques_to_thrusts(_vec(tau), d(l1), d(l2), d(l3), d(alpha), out)
    if st:
        raise ValueError("allocation (6) is singular: need sin(alpha) != 0 and l1, l2, l3 != 0")
    return _VEC3.unpack_from(out)


def thrusts_to_torques(f, l1: float, l2: float, l3: float, alpha: float) -> tuple[float, float, float]:
    """The C smc_tde_thrusts_to_torques, eq. (6): thrusts [N] -> torques [N m]."""
    out = (ctypes.c_double * 3)()
    d = ctypes.c_double
    load_library().smc_tde_thrusts_to_torques(_vec(f), d(l1), d(l2), d(l3), d(alpha), out)
    return _VEC3.unpack_from(out)


def body_to_euler_rates(phi: float, theta: float, pqr, cos_theta_min: float = 0.05) -> tuple[float, float, float]:
    """The C smc_tde_body_to_euler_rates: gyro rates (p, q, r) [rad/s] -> Euler rates [rad/s]."""
    out = (ctypes.c_double * 3)()
    d = ctypes.c_double
    st = load_library().smc_tde_body_to_euler_rates(d(phi), d(theta), _vec(pqr), d(cos_theta_min), out)
    if st:
        raise EulerSingularityError(f"|cos(theta)| < cos_theta_min = {cos_theta_min!r} at theta = {theta!r} rad")
    return _VEC3.unpack_from(out)


def euler_to_body_rates(phi: float, theta: float, euler_rates) -> tuple[float, float, float]:
    """The C smc_tde_euler_to_body_rates: Euler rates [rad/s] -> body rates (p, q, r) [rad/s]."""
    out = (ctypes.c_double * 3)()
    d = ctypes.c_double
    load_library().smc_tde_euler_to_body_rates(d(phi), d(theta), _vec(euler_rates), out)
    return _VEC3.unpack_from(out)


def reaching_time_bound(S0, K, delta) -> tuple[float, float, float]:
    """The C smc_tde_reaching_time_bound, eq. (17), 3-vectors only; ValueError as theory.py's."""
    out = (ctypes.c_double * 3)()
    axis = ctypes.c_int(-1)
    st = load_library().smc_tde_reaching_time_bound(_vec(S0), _vec(K), _vec(delta), out, ctypes.byref(axis))
    if st:
        i = axis.value
        if st == _ERR_GAIN_CONDITION:
            raise ValueError(f"gain condition (16) violated on axis {i}: K[{i}] = {K[i]!r} <= delta[{i}] = {delta[i]!r}")
        raise ValueError(f"axis {i}: {_status_text(load_library(), st)}")
    return _VEC3.unpack_from(out)


# ------------------------------------------------------------- thrust allocation
_ALLOC_RESULT = struct.Struct("8dii")  # struct thrust_alloc_result: f[3], alpha, tau[3], T, limited, reserved
_LIMITED_NAMES = ((1, "roll"), (2, "pitch"), (4, "yaw"), (8, "thrust"))
_ALLOC_ERR_NONFINITE_TAU = -40
_ALLOC_ERR_NONFINITE_T = -41


class AllocParams(ctypes.Structure):
    """struct thrust_alloc_params of thrust_allocation.h (an infinity stands for None): the
    parameters of thrust_alloc_init, for a C caller of the allocator such as the native engine."""

    _fields_ = [(name, ctypes.c_double) for name in
                ("l1", "l2", "l3", "mass", "g", "f_min", "f_max", "alpha_min", "alpha_max", "alpha_rest")]


def allocation_sources() -> tuple[Path, Path]:
    """Paths of ``thrust_allocation.h`` and ``thrust_allocation.c``."""
    return (C_SOURCE_DIR / "thrust_allocation.h", C_SOURCE_DIR / "thrust_allocation.c")


def load_allocation_library(build_dir: Path | str | None = None, *, force: bool = False) -> ctypes.CDLL:
    """Build (if needed) and load the C thrust allocator (its own library: thrust_allocation.c)."""
    header, source = allocation_sources()
    path = build_shared_library("thrust_allocation", [source], depends=[header], build_dir=build_dir,
                                force=force)
    lib = _libraries.get(path)
    if lib is None:
        lib = ctypes.CDLL(str(path))
        lib.thrust_alloc_hover_thrust.restype = ctypes.c_double
        lib.thrust_alloc_status_string.restype = ctypes.c_char_p
        _libraries[path] = lib
    return lib


class CThrustAllocator:
    """The C implementation of :class:`trirotor_control.ThrustAllocator`: same keywords, attributes,
    methods, result class (:class:`ThrustAllocation`) and exceptions.

    The parameters are validated by ThrustAllocator's rules (same messages), then by the C
    library's own (thrust_alloc_init). ``build_dir`` as for :class:`CSmcTdeController`.
    """

    __slots__ = ("l1", "l2", "l3", "mass", "g", "f_min", "f_max", "alpha_min", "alpha_max", "alpha_rest",
                 "limited", "_lib", "_mem", "_tau", "_f", "_out", "_alloc", "library_path")

    def __init__(self, *, l1: float = 0.275, l2: float = 0.42, l3: float = 0.52, mass: float = DEFAULT_MASS,
                 g: float = STANDARD_GRAVITY, f_min: float | None = None, f_max: float | None = None,
                 alpha_min: float | None = None, alpha_max: float | None = None, alpha_rest: float = 0.0,
                 build_dir: Path | str | None = None) -> None:
        ref = ThrustAllocator(l1=l1, l2=l2, l3=l3, mass=mass, g=g, f_min=f_min, f_max=f_max,
                              alpha_min=alpha_min, alpha_max=alpha_max, alpha_rest=alpha_rest)
        for name in ("l1", "l2", "l3", "mass", "g", "f_min", "f_max", "alpha_min", "alpha_max", "alpha_rest",
                     "limited"):
            setattr(self, name, getattr(ref, name))
        lib = load_allocation_library(build_dir)
        inf = math.inf
        cp = AllocParams(ref.l1, ref.l2, ref.l3, ref.mass, ref.g,
                          -inf if f_min is None else ref.f_min, inf if f_max is None else ref.f_max,
                          -inf if alpha_min is None else ref.alpha_min, inf if alpha_max is None else ref.alpha_max,
                          float(alpha_rest))
        self._lib = lib
        self._mem = (ctypes.c_double * 16)()  # struct thrust_alloc: 10 doubles and 2 ints, 8-byte aligned
        st = lib.thrust_alloc_init(self._mem, ctypes.byref(cp))
        if st != 0:  # ThrustAllocator accepted them: only a disagreement of the two rule sets
            raise ParameterError(f"the C allocator refused the parameters: {lib.thrust_alloc_status_string(st).decode()}")
        self._tau = (ctypes.c_double * 3)()
        self._f = (ctypes.c_double * 3)()
        self._out = (ctypes.c_char * _ALLOC_RESULT.size)()
        self._alloc = lib.thrust_alloc_allocate
        self._alloc.argtypes = (ctypes.c_void_p, ctypes.c_void_p, ctypes.c_double, ctypes.c_void_p)
        self.library_path = Path(lib._name)

    @property
    def hover_thrust(self) -> float:
        """m g [N]."""
        return self.mass * self.g

    def forward(self, f, alpha: float) -> tuple[tuple[float, float, float], float]:
        """Thrusts [N] and tilt [rad] -> (torques [N m], total vertical thrust [N]) (C thrust_alloc_forward)."""
        tau = (ctypes.c_double * 3)()
        T = ctypes.c_double()
        d = ctypes.c_double
        self._lib.thrust_alloc_forward(_vec(f), d(alpha), d(self.l1), d(self.l2), d(self.l3), tau, ctypes.byref(T))
        return _VEC3.unpack_from(tau), T.value

    def allocate(self, tau, T: float | None = None) -> ThrustAllocation:
        """Torque demand [N m] and total thrust demand T [N] (default m g) -> :class:`ThrustAllocation`."""
        t3 = tuple(tau)
        if len(t3) != 3:
            raise ValueError(f"tau must have 3 components, got {len(t3)}")
        T = self.hover_thrust if T is None else T
        try:
            _VEC3.pack_into(self._tau, 0, *t3)
            Tc = float(T)
        except (struct.error, TypeError):
            raise TypeError(f"tau and T must be real numbers, got {tau!r}, {T!r}") from None
        st = self._alloc(self._mem, self._tau, Tc, self._out)
        if st:
            if st == _ALLOC_ERR_NONFINITE_TAU:
                i = next(i for i, v in enumerate(t3) if not math.isfinite(v))
                raise NonFiniteInputError("tau", i, t3[i])
            if st == _ALLOC_ERR_NONFINITE_T:
                raise NonFiniteInputError("T", None, T)
            raise RuntimeError(f"thrust_alloc_allocate: {self._lib.thrust_alloc_status_string(st).decode()}")
        f1, f2, f3, alpha, a1, a2, a3, T_ach, bits, _ = _ALLOC_RESULT.unpack_from(self._out)
        return ThrustAllocation((f1, f2, f3), alpha, (a1, a2, a3), T_ach,
                                tuple(name for bit, name in _LIMITED_NAMES if bits & bit))
