"""Typed, validated parameter sets for the plant, the controllers and the reference.

Every field carries its unit and the paper's equation number.  The dataclasses are
frozen; they are filled from the same YAML files under ``config/`` that the ROS nodes
load as parameters (see :mod:`hover_afsmc.core.config`).
"""

from dataclasses import dataclass, field, fields
import enum
import math
from typing import Any, ClassVar, Dict, Mapping, Optional, Protocol, Tuple, Type, TypeVar


class _Dataclass(Protocol):
    """Any dataclass (what :func:`dataclasses.fields` takes)."""

    __dataclass_fields__: ClassVar[Dict[str, Any]]


#: A parameter dataclass (:func:`from_mapping`).
_P = TypeVar('_P', bound=_Dataclass)


class ParameterError(ValueError):
    """A parameter value is out of its allowed range; the message names it."""


@dataclass(frozen=True)
class Range:
    """The allowed values of a numeric parameter: ``low <(=) v <= high``.

    ``low_open`` excludes ``low`` itself (a quantity that must be > 0).  The same bounds
    become the ROS parameter's FloatingPointRange or IntegerRange.
    """

    low: float
    high: float
    low_open: bool = False

    def check(self, name: str, value: Any) -> float:
        """Return ``float(value)``; raise :class:`ParameterError` naming ``name`` if outside."""
        v = require_finite(name, value)
        if self.low_open and v <= self.low:
            raise ParameterError(f'{name} must be > {self.low:g}, got {value!r}')
        if v < self.low:
            raise ParameterError(f'{name} must be >= {self.low:g}, got {value!r}')
        if v > self.high:
            raise ParameterError(f'{name} must be <= {self.high:g}, got {value!r}')
        return v

    def describe(self) -> str:
        """Return the range as text, e.g. ``(0, 1000]``."""
        return f'{"(" if self.low_open else "["}{self.low:g}, {self.high:g}]'


def param(default: Any, description: str, unit: str = '', low: Optional[float] = None,
          high: Optional[float] = None, low_open: bool = False,
          choices: Optional[Tuple[str, ...]] = None) -> Any:
    """Declare a dataclass field with its description, unit and allowed values.

    Parameters
    ----------
    default
        The default value (a tuple for a fixed-length list).
    description : str
        One line for users; the equation number of the paper where there is one.
    unit : str
        SI unit, or '' for a dimensionless value.
    low, high : float, optional
        Bounds of a number, or of every element of a list of numbers.
    low_open : bool
        ``low`` itself is excluded (the value must be > low).
    choices : tuple of str, optional
        The allowed values of a string.

    """
    meta = {'description': description, 'unit': unit, 'choices': choices,
            'range': (Range(low, high, low_open)  # type: ignore[arg-type]  # high comes with low
                      if low is not None else None)}
    return field(default=default, metadata=meta)


def field_info(cls: Any, name: str) -> Mapping[str, Any]:
    """Return the metadata of field ``name`` of dataclass ``cls`` (description, unit, ...)."""
    return {f.name: f for f in fields(cls)}[name].metadata


def check_fields(obj: Any) -> None:
    """Validate every field of a dataclass instance against its :func:`param` metadata."""
    for f in fields(obj):
        value = getattr(obj, f.name)
        rng, choices = f.metadata.get('range'), f.metadata.get('choices')
        if rng is not None:
            if isinstance(value, tuple):
                for i, v in enumerate(value):
                    rng.check(f'{f.name}[{i}]', v)
            else:
                rng.check(f.name, value)
        if choices and value not in choices:
            raise ParameterError(f'{f.name} must be one of {list(choices)}, got {value!r}')


def require_finite(name: str, value: Any) -> float:
    """Return ``float(value)``, or raise :class:`ParameterError` if it is not finite."""
    if isinstance(value, bool):
        raise ParameterError(f'{name} must be a number, got {value!r}')
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f'{name} must be a number, got {value!r}') from None
    if not math.isfinite(v):
        raise ParameterError(f'{name} must be a finite number, got {value!r}')
    return v


def require_positive(name: str, value: Any) -> float:
    """Return ``float(value)``, or raise if it is not finite and > 0."""
    return Range(0.0, math.inf, low_open=True).check(name, value)


def require_nonnegative(name: str, value: Any) -> float:
    """Return ``float(value)``, or raise if it is not finite and >= 0."""
    return Range(0.0, math.inf).check(name, value)


def from_mapping(cls: Type[_P], mapping: Mapping[str, Any], context: str = '') -> _P:
    """Build dataclass ``cls`` from a mapping, refusing unknown keys.

    Tuple fields accept lists.  Raises :class:`ParameterError` naming the key.
    """
    known = {f.name: f for f in fields(cls)}
    where = f' in {context}' if context else ''
    unknown = sorted(map(str, set(mapping) - set(known)))
    if unknown:
        raise ParameterError(
            f'unknown key(s) {unknown}{where}; allowed: {sorted(known)}')
    kwargs: Dict[str, Any] = {}
    for key, value in mapping.items():
        default = getattr(cls, key, None)
        if isinstance(default, tuple):
            if not isinstance(value, (list, tuple)) or len(value) != len(default):
                raise ParameterError(
                    f'{key}{where} must be a list of {len(default)} numbers, got {value!r}')
            value = tuple(require_finite(f'{key}[{i}]', v) for i, v in enumerate(value))
        elif isinstance(default, bool):
            if not isinstance(value, bool):
                raise ParameterError(f'{key}{where} must be true or false, got {value!r}')
        elif isinstance(default, float):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f'{key}{where} must be a number, got {value!r}')
            value = float(value)
        elif isinstance(default, str):
            if not isinstance(value, str):
                raise ParameterError(f'{key}{where} must be a string, got {value!r}')
        kwargs[key] = value
    try:
        return cls(**kwargs)
    except ParameterError as exc:
        raise ParameterError(f'{exc}{where}') from None


@dataclass(frozen=True)
class PlantParams:
    """Physical constants of the attitude model (11), (15)-(17); values of (43).

    The ``paper`` preset uses (43) exactly as printed.  See :data:`PLANT_PRESETS`.
    """

    J_phi: float = param(0.0552, 'roll inertia, (3), (43)', 'kg m^2', 0.0, 100.0, True)
    J_theta: float = param(0.0552, 'pitch inertia, (3), (43)', 'kg m^2', 0.0, 100.0, True)
    J_psi: float = param(0.11, 'yaw inertia, (3), (43) (printed J_varphi)', 'kg m^2', 0.0,
                         100.0, True)
    l: float = param(0.197, 'rotor arm, (8), (43)', 'm', 0.0, 10.0, True)
    J_r: float = param(0.1188, 'rotor inertia of the gyroscopic term, (10), (43)', 'kg m^2',
                       0.0, 100.0)
    K_p: float = param(0.0036, 'lift coefficient F = K_p w^2, (5), (43)', 'N/(rad/s)^2',
                       0.0, 100.0, True)
    C_D: float = param(0.0036, 'drag-moment coefficient, (8), (43)', 'N m/(rad/s)^2', 0.0,
                       100.0, True)
    K_fax: float = param(0.0080, 'aerodynamic friction, roll, (9), (43)', 'N m s^2', 0.0,
                         100.0)
    K_fay: float = param(0.0080, 'aerodynamic friction, pitch, (9), (43)', 'N m s^2', 0.0,
                         100.0)
    K_faz: float = param(0.0091, 'aerodynamic friction, yaw, (9), (43)', 'N m s^2', 0.0,
                         100.0)
    input_limit: float = param(0.0, 'per-rotor force limit K_p w_max^2 of (13); 0 = no upper '
                                    'limit', 'N', 0.0, 1000.0)
    input_limit_mode: str = param(
        'symmetric', 'how (13) bounds each rotor: symmetric = |F_i| <= input_limit (a '
        'reversible rotor), one_sided = 0 <= F_i <= input_limit (thrust only, the bounds of '
        '(13) on U_phi and U_psi)', choices=('symmetric', 'one_sided'))
    signed_drag: bool = param(False, 'friction -K w|w| (always opposes) instead of the '
                                     '-K w^2 printed in (11)')

    def __post_init__(self) -> None:
        """Validate every constant against its range."""
        check_fields(self)

    @property
    def yaw_ratio(self) -> float:
        """C_D / K_p, the yaw row of L in (12) (dimensionless: N m per N of lift / m)."""
        return self.C_D / self.K_p

    def coefficients(self) -> Dict[str, float]:
        """Return the a_1..a_8, b_1..b_3 of (17) as a dict."""
        return {
            'a1': (self.J_theta - self.J_psi) / self.J_phi,
            'a2': -self.K_fax / self.J_phi,
            'a3': -self.J_r / self.J_phi,
            'a4': (self.J_psi - self.J_phi) / self.J_theta,
            'a5': -self.K_fay / self.J_theta,
            'a6': self.J_r / self.J_theta,
            'a7': (self.J_phi - self.J_theta) / self.J_psi,
            'a8': -self.K_faz / self.J_psi,
            'b1': self.l / self.J_phi,
            'b2': self.l / self.J_theta,
            'b3': self.C_D / (self.J_psi * self.K_p),
        }


#: Named plant parameter sets.  ``paper``: (43) as printed, the constants used as the
#: paper's model (11) uses them.  ``quanser``: the same numbers read as what they are in
#: Quanser's 3-DOF Hover documentation: 0.1188 is the thrust constant K_f (N/V) and 0.0036
#: the thrust-torque constant K_t (N m/V).  The input is then K_f-scaled thrust, so
#: K_p := K_f, C_D := K_t (yaw ratio K_t/K_f), and the rotor inertia, which Quanser does
#: not give, is taken as 0 (no gyroscopic term).
PLANT_PRESETS: Dict[str, PlantParams] = {
    'paper': PlantParams(),
    'quanser': PlantParams(J_r=0.0, K_p=0.1188, C_D=0.0036),
}


class SurfaceForm(str, enum.Enum):
    """The sliding-surface form of (23)."""

    #: s = e + k*de, literally (23).  With k = 10 the surface time constant is 10 s.
    PAPER = 'e_plus_k_de'
    #: s = de + k*e, the usual form (a scaled e + de/k); the project default.
    STANDARD = 'de_plus_k_e'


class UpdateOrder(str, enum.Enum):
    """Where the explicit Euler step of the adaptation law (32) falls in a control period."""

    #: theta_hat_k = theta_hat_(k-1) + dt (32)(s_k), then v0_k = xi_k theta_hat_k; the default.
    BEFORE = 'before_output'
    #: v0_k = xi_k theta_hat_(k-1), then the Euler step: (31)-(32) read in the order printed.
    AFTER = 'after_output'


@dataclass(frozen=True)
class AfsmcParams:
    """Design values of the adaptive fuzzy sliding-mode controller, (20)-(32), (45), (46)."""

    k: Tuple[float, float, float] = param(
        (10.0, 10.0, 10.0), 'sliding-surface gain per axis, (23), (46); 1/s in the standard '
        'form, s in the literal one', '', 0.0, 1000.0, True)
    gamma: float = param(1.0, 'gamma of (27)-(32), (46)', '', 0.0, 100.0, True)
    tau: float = param(0.001, 'leakage of the adaptation law (32), (46)', '', 0.0, 100.0,
                       True)
    eta: float = param(20.0, 'adaptation rate of (32), (46)', '', 0.0, 10000.0, True)
    c: Tuple[float, float, float] = param(
        (1.0, 1.0, 1.0), 'proportional actuation gain of (20) per axis; not given by the '
        'paper', '', 0.0, 100.0, True)
    surface: str = param(SurfaceForm.STANDARD.value, 'form of the sliding surface (23): '
                         'de_plus_k_e (s = de + k e, standard) or e_plus_k_de (literal)',
                         choices=tuple(f.value for f in SurfaceForm))
    # Not given by the paper: 0.1 rad (5.7 deg) is the model's small-angle range
    # (assumption 3), so a few degrees of error reach past the centre set.
    e_scale: float = param(0.1, 'fuzzy input scaling of e: z1 = e / e_scale enters the sets '
                                '(45) that span +-1', 'rad', 0.0, 10.0, True)
    de_scale: float = param(1.0, 'fuzzy input scaling of de: z2 = de / de_scale', 'rad/s',
                            0.0, 100.0, True)
    sdot_filter: float = param(0.0, 'time constant of the low-pass on the backward-difference '
                                    'ds/dt of (32); 0 = none', 's', 0.0, 10.0)
    update: str = param(UpdateOrder.BEFORE.value, 'order of the Euler step of (32) and the '
                        'output (31) in one control period: before_output (theta_hat_k from '
                        's_k, then v0_k) or after_output (v0_k from theta_hat_(k-1), the plain '
                        'reading)', choices=tuple(f.value for f in UpdateOrder))
    anti_windup: bool = param(True, 'freeze the gradient term of (32) on an axis while its '
                                    'output is beyond its bound of (13) and the step would '
                                    'push further; no effect without a limit')
    sigma: float = param(0.14, 'width of every Gaussian set of (45)', '', 0.0, 10.0, True)
    centers: Tuple[float, ...] = param(
        (-1.0, -0.67, -0.33, 0.0, 0.33, 0.67, 1.0), 'centres of the Gaussian sets of (45)', '',
        -10.0, 10.0)

    def __post_init__(self) -> None:
        """Validate every value against its range; at least two fuzzy sets."""
        check_fields(self)
        if len(self.centers) < 2:
            raise ParameterError('centers needs at least 2 values')


#: The LQR gain of (44), rows [U_phi, U_theta, U_psi], columns in the state order
#: [psi, theta, phi, dpsi, dtheta, dphi] that (44) is written in.
PAPER_LQR_GAIN: Tuple[Tuple[float, ...], ...] = (
    (0.0, 0.0, 158.1139, 0.0, 0.0, 41.7939),
    (0.0, 158.1139, 0.0, 0.0, 41.7939, 0.0),
    (122.4745, 0.0, 0.0, 86.6881, 0.0, 0.0),
)


@dataclass(frozen=True)
class LqrParams:
    """LQR design, (44), and the units its output is read in.

    ``gain``: ``paper`` uses (44) as printed; ``design`` solves the continuous ARE for Q, R
    on Quanser's voltage model (:func:`hover_afsmc.core.controllers.lqr.design_model`),
    which reproduces (44); ``plant`` solves it for the same Q, R on the linearization at
    rest of the plant the controller drives.  ``output``: ``force`` takes the LQR output as
    the virtual input of (12) in N (N m for yaw); ``volts`` takes it as Quanser voltages and
    maps it through K_f (roll, pitch) and K_t (yaw).
    """

    gain: str = param('paper', 'paper = the gain (44) as printed; design = solve the '
                               'continuous ARE for Q and R on the design model; plant = '
                               'solve it on the linearized plant it drives',
                      choices=('paper', 'design', 'plant'))
    output: str = param('force', 'units of the LQR output: force = the virtual input of (12) '
                                 'directly; volts = Quanser voltages, U_phi = K_f V_phi, '
                                 'U_theta = K_f V_theta, U_psi = K_t V_psi',
                        choices=('force', 'volts'))
    # (44) prints Q(1,1) = 125, but 150 reproduces the printed gain (docs/paper.md).
    Q: Tuple[float, ...] = param(
        (150.0, 250.0, 250.0, 0.0, 10.0, 10.0), 'state weights of the LQR design on '
        '[psi, theta, phi, dpsi, dtheta, dphi], (44)', '', 0.0, 1e6)
    R: Tuple[float, float, float] = param(
        (0.01, 0.01, 0.01), 'input weights of the LQR design on [U_phi, U_theta, U_psi], (44)',
        '', 0.0, 1e6, True)
    b_roll: float = param(0.4240, 'roll input gain l K_f / J of the design model', 'rad/s^2/V',
                          0.0, 1000.0, True)
    b_pitch: float = param(0.4240, 'pitch input gain l K_f / J of the design model',
                           'rad/s^2/V', 0.0, 1000.0, True)
    b_yaw: float = param(0.0327, 'yaw input gain K_t / J_psi of the design model',
                         'rad/s^2/V', 0.0, 1000.0, True)
    K_f: float = param(0.1188, "Quanser's thrust-force constant, for output = volts (printed "
                               'J_r in (43))', 'N/V', 0.0, 100.0, True)
    K_t: float = param(0.0036, "Quanser's thrust-torque constant, for output = volts "
                               '(printed K_p, C_D in (43))', 'N m/V', 0.0, 100.0, True)

    def __post_init__(self) -> None:
        """Validate the choices, Q >= 0, R > 0."""
        check_fields(self)


@dataclass(frozen=True)
class LqiParams:
    """LQR with integral action, designed on the linearized plant it drives.

    The state of the design is ``[z, y, dy]`` per axis [roll, pitch, yaw], with
    ``z = integral of (y - y_d)``; the law is ``nu = K_z int(e) + K_y e + K_dy de``.
    The default weights make K_z, K_y, K_dy the PID gains of the AFSMC's small-signal
    equivalent at rest on every axis (:func:`hover_afsmc.core.linear.pid_equivalent`):
    Q_int = r K_i^2, Q_angle = r (K_p^2 - 2 K_i K_d), Q_rate = r (K_d^2 - 2 K_p / b), the
    inverse of :func:`hover_afsmc.core.linear.lqi_weights_for_poles`.
    """

    Q_int: Tuple[float, float, float] = param(
        (16153.0, 16153.0, 16153.0), 'weights on the integral of the error, [roll, pitch, '
        'yaw]', '1/(rad^2 s^2)', 0.0, 1e9)
    Q_angle: Tuple[float, float, float] = param(
        (323.06, 323.06, 323.06), 'weights on the angle error, [roll, pitch, yaw]', '1/rad^2',
        0.0, 1e9)
    Q_rate: Tuple[float, float, float] = param(
        (0.191, 0.191, 1.056), 'weights on the rate error, [roll, pitch, yaw]', 's^2/rad^2', 0.0,
        1e9)
    R: Tuple[float, float, float] = param(
        (0.01, 0.01, 0.01), 'weights on [U_phi, U_theta, U_psi]', '', 0.0, 1e6, True)
    anti_windup: bool = param(True, 'hold the integrator of an axis while its output is '
                                    'beyond its bound of (13) and the error would push '
                                    'further; no effect without a limit')

    def __post_init__(self) -> None:
        """Validate every weight against its range."""
        check_fields(self)


@dataclass(frozen=True)
class ReferenceParams:
    """Square-wave reference per axis [roll, pitch, yaw] (Section 4).

    The paper gives amplitudes 2, 2, 0 deg and no period; we use 8 s so that the fault
    at 10 s falls mid-plateau, 2 s after a step, and is not confounded with one.
    """

    amplitude: Tuple[float, float, float] = param(
        (2.0, 2.0, 0.0), 'square-wave amplitude on [roll, pitch, yaw] (Section 4)', 'deg',
        -45.0, 45.0)
    period: Tuple[float, float, float] = param(
        (8.0, 8.0, 8.0), 'square-wave period on [roll, pitch, yaw]; not given by the paper',
        's', 0.0, 3600.0, True)
    phase: Tuple[float, float, float] = param(
        (0.0, 0.0, 0.0), 'shift of each wave: +A on [phase, phase + period/2)', 's', -3600.0,
        3600.0)
    offset: Tuple[float, float, float] = param(
        (0.0, 0.0, 0.0), 'offset added to each wave', 'deg', -45.0, 45.0)

    def __post_init__(self) -> None:
        """Validate every value against its range."""
        check_fields(self)


#: The longest run in steps (10,000 s at 1 ms): its trajectory arrays stay in memory.
MAX_STEPS: int = 10_000_000


@dataclass(frozen=True)
class SimParams:
    """Timing of a run."""

    dt: float = param(0.001, 'step of RK4 and of the controller (Section 4)', 's', 1e-6, 0.1)
    duration: float = param(30.0, 'length of the run (Section 4)', 's', 0.0, 1e6, True)

    def __post_init__(self) -> None:
        """Validate: dt and duration in range, duration >= dt, at most MAX_STEPS steps."""
        check_fields(self)
        if self.duration < self.dt:
            raise ParameterError(f'duration ({self.duration}) must be >= dt ({self.dt})')
        if self.duration / self.dt > MAX_STEPS:
            raise ParameterError(f'duration / dt must be at most {MAX_STEPS:g} steps, got '
                                 f'{self.duration / self.dt:.3g}')

    @property
    def steps(self) -> int:
        """Number of steps, round(duration / dt)."""
        return int(round(self.duration / self.dt))
