"""Typed, validated parameter sets for the plant, the controllers and the reference.

Every field carries its unit and the paper's equation number.  The dataclasses are
frozen; they are filled from the same YAML files under ``config/`` that the ROS nodes
load as parameters (see :mod:`hover_afsmc.core.config`).
"""

from dataclasses import dataclass, fields
import enum
import math
from typing import Tuple


class ParameterError(ValueError):
    """A parameter value is out of its allowed range; the message names it."""


def require_finite(name, value):
    """Return ``float(value)``, or raise :class:`ParameterError` if it is not finite."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f'{name} must be a number, got {value!r}') from None
    if isinstance(value, bool) or not math.isfinite(v):
        raise ParameterError(f'{name} must be a finite number, got {value!r}')
    return v


def require_positive(name, value):
    """Return ``float(value)``, or raise if it is not finite and > 0."""
    v = require_finite(name, value)
    if v <= 0.0:
        raise ParameterError(f'{name} must be > 0, got {value!r}')
    return v


def require_nonnegative(name, value):
    """Return ``float(value)``, or raise if it is not finite and >= 0."""
    v = require_finite(name, value)
    if v < 0.0:
        raise ParameterError(f'{name} must be >= 0, got {value!r}')
    return v


def _validate_fields(obj, positive=(), nonnegative=(), finite=()):
    for name in positive:
        require_positive(name, getattr(obj, name))
    for name in nonnegative:
        require_nonnegative(name, getattr(obj, name))
    for name in finite:
        require_finite(name, getattr(obj, name))


def from_mapping(cls, mapping, context=''):
    """Build dataclass ``cls`` from a mapping, refusing unknown keys.

    Tuple fields accept lists.  Raises :class:`ParameterError` naming the key.
    """
    known = {f.name: f for f in fields(cls)}
    where = f' in {context}' if context else ''
    unknown = sorted(set(mapping) - set(known))
    if unknown:
        raise ParameterError(
            f'unknown key(s) {unknown}{where}; allowed: {sorted(known)}')
    kwargs = {}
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

    J_phi: float = 0.0552      # kg m^2, roll inertia, (3), (43)
    J_theta: float = 0.0552    # kg m^2, pitch inertia, (3), (43)
    J_psi: float = 0.11        # kg m^2, yaw inertia, (3), (43) (printed "J_varphi")
    l: float = 0.197           # m, rotor arm, (8), (43)
    J_r: float = 0.1188        # kg m^2, rotor inertia of the gyroscopic term, (10), (43)
    K_p: float = 0.0036        # N/(rad/s)^2, lift coefficient F = K_p w^2, (5), (43)
    C_D: float = 0.0036        # N m/(rad/s)^2, drag-moment coefficient, (8), (43)
    K_fax: float = 0.0080      # N m s^2, aerodynamic friction, roll, (9), (43)
    K_fay: float = 0.0080      # N m s^2, aerodynamic friction, pitch, (9), (43)
    K_faz: float = 0.0091      # N m s^2, aerodynamic friction, yaw, (9), (43)
    # Per-rotor force limit |F_i| <= input_limit (N), our reading of (13); 0 = no limit.
    input_limit: float = 0.0
    # False: friction -K*w^2 exactly as printed in (11); True: -K*w*|w| (always opposes).
    signed_drag: bool = False

    def __post_init__(self):
        """Validate: inertias, arm and coefficients > 0, others >= 0."""
        _validate_fields(self, positive=('J_phi', 'J_theta', 'J_psi', 'l', 'K_p', 'C_D'),
                         nonnegative=('J_r', 'K_fax', 'K_fay', 'K_faz', 'input_limit'))

    @property
    def yaw_ratio(self):
        """C_D / K_p, the yaw row of L in (12) (dimensionless: N m per N of lift / m)."""
        return self.C_D / self.K_p

    def coefficients(self):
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
PLANT_PRESETS = {
    'paper': PlantParams(),
    'quanser': PlantParams(J_r=0.0, K_p=0.1188, C_D=0.0036),
}


class SurfaceForm(str, enum.Enum):
    """The sliding-surface form of (23)."""

    #: s = e + k*de, literally (23).  With k = 10 the surface time constant is 10 s.
    PAPER = 'e_plus_k_de'
    #: s = de + k*e, the usual form (a scaled e + de/k); the project default.
    STANDARD = 'de_plus_k_e'


@dataclass(frozen=True)
class AfsmcParams:
    """Design values of the adaptive fuzzy sliding-mode controller, (20)-(32), (45), (46)."""

    k: Tuple[float, float, float] = (10.0, 10.0, 10.0)   # 1/s (standard form) or s (paper)
    gamma: float = 1.0            # -, (27)-(32), (46)
    tau: float = 0.001            # -, leakage of the adaptation law (32), (46)
    eta: float = 20.0             # -, adaptation rate of (32), (46)
    c: Tuple[float, float, float] = (1.0, 1.0, 1.0)      # -, actuation gain of (20), not given
    surface: str = SurfaceForm.STANDARD.value             # form of (23), see SurfaceForm
    # Fuzzy input scaling: z = [e / e_scale, de / de_scale] enters the sets (45) that span
    # +-1.  Not given by the paper.  e_scale 0.1 rad (5.7 deg, the small-angle range of
    # the model's assumption 3), de_scale 1 rad/s.
    e_scale: float = 0.1          # rad
    de_scale: float = 1.0         # rad/s
    # Estimate of ds/dt in (32): backward difference, low-pass filtered with this time
    # constant; 0 = the plain backward difference.
    sdot_filter: float = 0.0      # s
    sigma: float = 0.14           # -, width of every Gaussian set of (45)
    centers: Tuple[float, ...] = (-1.0, -0.67, -0.33, 0.0, 0.33, 0.67, 1.0)  # -, (45)

    def __post_init__(self):
        """Validate against the paper's sign requirements."""
        for i, v in enumerate(self.k):
            require_positive(f'k[{i}]', v)
        for i, v in enumerate(self.c):
            require_positive(f'c[{i}]', v)
        _validate_fields(self, positive=('gamma', 'tau', 'eta', 'e_scale', 'de_scale',
                                         'sigma'),
                         nonnegative=('sdot_filter',))
        try:
            SurfaceForm(self.surface)
        except ValueError:
            raise ParameterError(
                f'surface must be one of {[f.value for f in SurfaceForm]}, '
                f'got {self.surface!r}') from None
        if len(self.centers) < 2:
            raise ParameterError('centers needs at least 2 values')
        for i, v in enumerate(self.centers):
            require_finite(f'centers[{i}]', v)


#: The LQR gain of (44), rows [U_phi, U_theta, U_psi], columns in the state order
#: [psi, theta, phi, dpsi, dtheta, dphi] that (44) is written in.
PAPER_LQR_GAIN = (
    (0.0, 0.0, 158.1139, 0.0, 0.0, 41.7939),
    (0.0, 158.1139, 0.0, 0.0, 41.7939, 0.0),
    (122.4745, 0.0, 0.0, 86.6881, 0.0, 0.0),
)


@dataclass(frozen=True)
class LqrParams:
    """LQR design, (44).

    ``gain = 'paper'`` uses (44) as printed.  ``gain = 'design'`` solves the continuous
    ARE for Q, R on the linear model of :func:`hover_afsmc.core.lqr.design_model`.
    """

    gain: str = 'paper'
    # Q on [psi, theta, phi, dpsi, dtheta, dphi]; (44) prints Q(1,1) = 125, but 150
    # reproduces the printed gain (see README "Interpretations").
    Q: Tuple[float, ...] = (150.0, 250.0, 250.0, 0.0, 10.0, 10.0)
    R: Tuple[float, float, float] = (0.01, 0.01, 0.01)   # on [U_phi, U_theta, U_psi]
    b_roll: float = 0.4240     # rad/s^2 per V, l K_f / J of the design model
    b_pitch: float = 0.4240    # rad/s^2 per V
    b_yaw: float = 0.0327      # rad/s^2 per V, K_t / J_psi

    def __post_init__(self):
        """Validate Q >= 0, R > 0 and the gain choice."""
        if self.gain not in ('paper', 'design'):
            raise ParameterError(f"gain must be 'paper' or 'design', got {self.gain!r}")
        for i, v in enumerate(self.Q):
            require_nonnegative(f'Q[{i}]', v)
        for i, v in enumerate(self.R):
            require_positive(f'R[{i}]', v)
        _validate_fields(self, positive=('b_roll', 'b_pitch', 'b_yaw'))


@dataclass(frozen=True)
class ReferenceParams:
    """Square-wave reference per axis [roll, pitch, yaw] (Section 4).

    The paper gives amplitudes 2, 2, 0 deg and no period; we use 8 s so that the fault
    at 10 s falls mid-plateau, 2 s after a step, and is not confounded with one.
    """

    amplitude: Tuple[float, float, float] = (2.0, 2.0, 0.0)   # deg
    period: Tuple[float, float, float] = (8.0, 8.0, 8.0)      # s
    phase: Tuple[float, float, float] = (0.0, 0.0, 0.0)       # s, shift of the wave
    offset: Tuple[float, float, float] = (0.0, 0.0, 0.0)      # deg

    def __post_init__(self):
        """Validate: periods > 0, everything finite."""
        for name in ('amplitude', 'phase', 'offset'):
            for i, v in enumerate(getattr(self, name)):
                require_finite(f'{name}[{i}]', v)
        for i, v in enumerate(self.period):
            require_positive(f'period[{i}]', v)


@dataclass(frozen=True)
class SimParams:
    """Timing of a run."""

    dt: float = 0.001          # s, step of RK4 and of the controller (Section 4)
    duration: float = 30.0     # s (Section 4)

    def __post_init__(self):
        """Validate: dt > 0, duration >= dt."""
        require_positive('dt', self.dt)
        require_positive('duration', self.duration)
        if self.duration < self.dt:
            raise ParameterError(f'duration ({self.duration}) must be >= dt ({self.dt})')

    @property
    def steps(self):
        """Number of steps, round(duration / dt)."""
        return int(round(self.duration / self.dt))
