"""The Quanser loop as it is on the bench: volts, amplifier, motors, encoders, filtered rates.

``rig: ideal`` is the paper's equations as printed: the controllers command rotor forces
(N), the plant applies them at once, and the controllers read the exact state.
``rig: hardware`` puts the parts of the real Hover between them (:class:`RigParams`, each
stage a parameter with its unit, range and source):

- **Output stage** (a controller's): the rotor forces u_i (N) of the control law become
  motor voltages ``V_i = u_i / K_f`` (:func:`command_volts`), and the controller's model
  of the plant knows the voltage limit as a force limit (:func:`model_with_limit`), so
  that its anti-windup works on it.
- **DAC and amplifier**: the DAC gives +-``dac_limit`` (10 V), the amplifier multiplies by
  ``amp_gain`` (3) and clips at +-``amp_limit`` (24 V).
- **Motors**: (14) with the published Pittman constants and no load reduces to a
  first-order lag from voltage to speed with time constant ``R_m J / K_m^2`` (4.8 ms for
  the motor alone, a lower bound: the propeller's inertia is not published);
  ``motor_tau`` is that lag, from the voltage to the thrust.
- **Thrust**: ``F_i = K_f V_i`` (``thrust_per_volt``); the attitude model (11) turns the
  forces into torques (its yaw torque is ``(C_D/K_p) sum(+-F)``: Quanser's
  ``K_t sum(+-V)`` with ``plant: quanser``).  Faults (18) act on these forces.
- **Encoders**: each angle is quantized to ``2 pi / encoder_counts`` (8192 counts per
  revolution in quadrature: 0.044 deg), after optional seeded Gaussian noise.
- **Rates**: estimated from the encoder angles by ``rate_filter``: Quanser's second-order
  filter ``w^2 s / (s^2 + 2 zeta w s + w^2)`` (``setup_lab_hover.m``: 20 Hz, zeta 0.6), a
  first-order filtered derivative, or the raw backward difference.

Both rigs share the QUARC timing: the sample rate is ``dt``, and ``compute_delay`` applies
the command computed from sample k over step k + 1.

Every stage works on one run (arrays of shape (n,)) or a batch (B, n), and the same
operations in the same order, so the lockstep graph equals the offline simulator under
either rig, noise included.
"""

from dataclasses import dataclass
import math
from typing import Any, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

from hover_afsmc.core.params import check_fields, param, PlantParams

_Floats = npt.NDArray[np.float64]

RIGS: Tuple[str, ...] = ('ideal', 'hardware')
RATE_FILTERS: Tuple[str, ...] = ('quanser', 'first_order', 'difference')
#: Normal draws per block of a noise stream (:class:`NoiseStream`).
NOISE_BLOCK = 1024


@dataclass(frozen=True)
class RigParams:
    """The stages between the controllers and the attitude model (module docstring)."""

    rig: str = param('ideal', "ideal = the paper's equations as printed (forces in N, exact "
                              'state); hardware = the loop on the bench: volts, DAC and '
                              'amplifier, motor lag, encoders, filtered rates', choices=RIGS)
    thrust_per_volt: float = param(0.1188, 'thrust constant K_f: rotor force per motor volt '
                                           '(Quanser 3-DOF Hover user manual)', 'N/V', 0.0,
                                   10.0, True)
    dac_limit: float = param(10.0, 'output range of the DAC, +- (the Quanser board)', 'V',
                             0.0, 100.0, True)
    amp_gain: float = param(3.0, 'voltage gain of the amplifier (VoltPAQ)', '', 0.0, 100.0,
                            True)
    amp_limit: float = param(24.0, "output limit of the amplifier, +-, the motors' rating "
                                   '(VoltPAQ, Pittman)', 'V', 0.0, 1000.0, True)
    motor_tau: float = param(0.0048, 'time constant of the first-order lag from motor '
                                     'voltage to thrust; (14) without load gives R_m J / K_m^2 '
                                     '= 4.8 ms with R_m = 0.83 ohm, K_m = 0.0182 N m/A, J = '
                                     '1.91e-6 kg m^2 (Pittman motor, no propeller: a lower '
                                     'bound); 0 = no lag', 's', 0.0, 1.0)
    encoder_counts: int = param(8192, 'encoder counts per revolution, in quadrature (the '
                                      "Hover's encoders: 0.044 deg); 0 = exact angles", '',
                                0, 100_000_000)
    rate_filter: str = param('quanser', 'how the rates are estimated from the encoder '
                                        'angles: quanser = second-order filter w^2 s / (s^2 '
                                        '+ 2 zeta w s + w^2) (setup_lab_hover.m); first_order '
                                        '= w s / (s + w); difference = raw backward difference',
                             choices=RATE_FILTERS)
    rate_cutoff: float = param(20.0, 'cutoff w / 2 pi of the rate filter (Quanser: 20 Hz)',
                               'Hz', 0.0, 10000.0, True)
    rate_zeta: float = param(0.6, 'damping of the second-order rate filter (Quanser: 0.6)',
                             '', 0.0, 10.0, True)
    sensor_noise: float = param(0.0, 'standard deviation of Gaussian noise on each angle, '
                                     'before the encoder quantizes it; 0 = none', 'rad', 0.0,
                                1.0)
    noise_seed: int = param(0, 'seed of the sensor noise (NumPy PCG64): the same seed gives '
                               'the same noise in the graph and offline', '', 0, 2 ** 31 - 1)
    compute_delay: bool = param(False, "QUARC's one-sample computation delay: the command "
                                       'computed from sample k applies over step k + 1 (both '
                                       'rigs)')

    def __post_init__(self) -> None:
        """Validate every stage against its range."""
        check_fields(self)

    @property
    def hardware(self) -> bool:
        """Tell whether the bench's parts are in the loop."""
        return self.rig == 'hardware'

    @property
    def volt_limit(self) -> float:
        """Return the largest motor voltage the DAC and the amplifier give (V)."""
        return min(self.dac_limit * self.amp_gain, self.amp_limit)

    @property
    def angle_step(self) -> float:
        """Return one encoder count (rad); 0 for exact angles."""
        return 2.0 * math.pi / self.encoder_counts if self.encoder_counts else 0.0


#: The fields of :class:`RigParams` a controller's model holds (its output stage, its limit).
CONTROLLER_RIG_FIELDS: Tuple[str, ...] = ('rig', 'thrust_per_volt', 'dac_limit', 'amp_gain',
                                          'amp_limit')


def rotor_force_limit(plant: PlantParams, rig: RigParams, ideal_max: float) -> float:
    """Return the largest force a rotor can produce (N), the bound of a fault's stuck force.

    The input limit (13) if there is one; on the hardware rig the amplifier's, V_max K_f,
    if lower; on the ideal rig without a limit ``ideal_max`` (its equations have none).
    """
    limits = [plant.input_limit] if plant.input_limit > 0.0 else []
    if rig.hardware:
        limits.append(rig.volt_limit * rig.thrust_per_volt)
    return min(limits) if limits else ideal_max


def command_unit(rig: RigParams) -> str:
    """Return the unit of ``rotor_command``'s effort: N on the ideal rig, V on the hardware."""
    return 'V' if rig.hardware else 'N'


def command_volts(u: npt.ArrayLike, rig: RigParams) -> _Floats:
    """Return a controller's motor voltages for rotor forces u (the hardware output stage).

    Parameters
    ----------
    u : ndarray, shape (..., 4)
        Rotor forces of the control law (N).
    rig : RigParams
        The controller's model of the rig (its K_f).

    Returns
    -------
    ndarray, shape (..., 4)
        ``u / K_f`` (V).

    """
    return np.asarray(u, dtype=float) / rig.thrust_per_volt


def model_with_limit(plant: PlantParams, rig: RigParams) -> PlantParams:
    """Return a controller's model of the plant with the voltage limit as a force limit.

    Under ``hardware`` the rotor forces a controller can get are bounded by the DAC and the
    amplifier, ``V_max K_f`` (N): its anti-windup and its allocation then know the limit,
    as (13) tells them an ``input_limit``.  Under ``ideal``: ``plant`` itself.
    """
    if not rig.hardware:
        return plant
    from dataclasses import replace
    limit = rig.volt_limit * rig.thrust_per_volt
    if plant.input_limit > 0.0:
        limit = min(limit, plant.input_limit)
    return replace(plant, input_limit=limit)


class Actuators:
    """DAC, amplifier, motor lag and thrust: motor voltages in, rotor forces out.

    Parameters
    ----------
    rig : RigParams
    dt : float
        The step (s).
    batch_shape : tuple
        ``()`` or ``(B,)``.

    """

    def __init__(self, rig: RigParams, dt: float, batch_shape: Sequence[int] = ()) -> None:
        self.rig = rig
        self.limit = rig.volt_limit
        #: Per step: y_(k+1) = a y_k + (1 - a) V_k, the exact discretization of the lag.
        self.a = math.exp(-dt / rig.motor_tau) if rig.motor_tau > 0.0 else 0.0
        self.volts: _Floats = np.zeros(tuple(batch_shape) + (4,))

    def forces(self, v_cmd: npt.ArrayLike) -> _Floats:
        """Return the rotor forces over this step for the commanded voltages (N), (..., 4)."""
        v = np.clip(v_cmd, -self.limit, self.limit)
        self.volts = self.a * self.volts + (1.0 - self.a) * v if self.a else v
        return self.rig.thrust_per_volt * self.volts


class NoiseStream:
    """Seeded Gaussian noise, one draw of 3 per step, the same for one run and a batch row.

    Blocks of :data:`NOISE_BLOCK` steps are drawn in order from ``PCG64(seed)``, so step k's
    noise depends on the seed and k only.
    """

    def __init__(self, seeds: Sequence[int], sigma: float) -> None:
        self.gens = [np.random.Generator(np.random.PCG64(int(s))) for s in seeds]
        self.sigma = float(sigma)
        self._block = -1
        self._values: _Floats = np.zeros((len(self.gens), NOISE_BLOCK, 3))

    def at(self, k: int) -> _Floats:
        """Return the noise of step k, shape (rows, 3) (rad); steps are taken in order."""
        block = k // NOISE_BLOCK
        if block != self._block:
            self._values = np.stack([g.normal(0.0, self.sigma, (NOISE_BLOCK, 3))
                                     for g in self.gens])
            self._block = block
        return self._values[:, k % NOISE_BLOCK]


class Sensors:
    """Encoders and the rate estimate: the true state in, what the Hover's sensors give out.

    Parameters
    ----------
    rig : RigParams
    dt : float
        The sample period (s).
    batch_shape : tuple
        ``()`` or ``(B,)``.
    seeds : sequence of int, optional
        One noise seed per batch row (default: ``rig.noise_seed`` for every row).

    """

    def __init__(self, rig: RigParams, dt: float, batch_shape: Sequence[int] = (),
                 seeds: Optional[Sequence[int]] = None) -> None:
        self.rig = rig
        self.dt = dt
        self.shape = tuple(batch_shape)
        rows = int(np.prod(self.shape)) if self.shape else 1
        self.noise = (NoiseStream(seeds if seeds is not None else [rig.noise_seed] * rows,
                                  rig.sensor_noise) if rig.sensor_noise > 0.0 else None)
        self.q = rig.angle_step
        self.b, self.a = rate_filter_coefficients(rig, dt)
        self._theta: Optional[_Floats] = None     # past encoder angles, (..., 3, len(b) - 1)
        self._rate: Optional[_Floats] = None      # past estimates, (..., 3, len(a) - 1)

    def encoder(self, angles: npt.ArrayLike, k: int) -> _Floats:
        """Return the encoder angles of step k (rad): noise, then quantization."""
        a = np.array(angles, dtype=float)
        if self.noise is not None:
            a = a + self.noise.at(k).reshape(a.shape)
        if self.q > 0.0:
            a = np.round(a / self.q) * self.q
        return a

    def measure(self, x: npt.ArrayLike, k: int) -> _Floats:
        """Return the measured state of step k, shape (..., 6): encoder angles, rate estimates.

        Call once per step, in order (the filters and the noise move on).
        """
        x = np.asarray(x, dtype=float)
        theta = self.encoder(x[..., 0::2], k)
        if self._theta is None:          # at rest on the first sample
            self._theta = np.repeat(theta[..., None], len(self.b) - 1, axis=-1)
            self._rate = np.zeros(theta.shape + (len(self.a) - 1,))
        past, rates = self._theta, self._rate
        assert rates is not None
        rate = self.b[0] * theta + past @ self.b[1:] - rates @ self.a[1:]
        self._theta = np.concatenate([theta[..., None], past[..., :-1]], axis=-1)
        self._rate = np.concatenate([rate[..., None], rates[..., :-1]], axis=-1)
        out = np.empty(x.shape)
        out[..., 0::2] = theta
        out[..., 1::2] = rate
        return out


def rate_filter_coefficients(rig: RigParams, dt: float) -> Tuple[_Floats, _Floats]:
    """Return the digital rate filter ``r_k = sum b_i theta_(k-i) - sum_(i>0) a_i r_(k-i)``.

    ``quanser``: ``w^2 s / (s^2 + 2 zeta w s + w^2)``, ``first_order``: ``w s / (s + w)``,
    each by the bilinear (Tustin) transform at ``dt``, whose estimate of a ramp is its
    slope exactly; ``difference``: ``(theta_k - theta_(k-1)) / dt``.

    Returns
    -------
    b : ndarray, shape (n + 1,)
    a : ndarray, shape (n + 1,), with a[0] = 1

    """
    if rig.rate_filter == 'difference':
        return np.array([1.0, -1.0]) / dt, np.array([1.0, 0.0])
    from scipy.signal import bilinear
    w = 2.0 * math.pi * rig.rate_cutoff
    if rig.rate_filter == 'quanser':
        num, den = [w * w, 0.0], [1.0, 2.0 * rig.rate_zeta * w, w * w]
    else:
        num, den = [w, 0.0], [1.0, w]
    b, a = bilinear(num, den, fs=1.0 / dt)
    b = np.concatenate([b, np.zeros(len(a) - len(b))])
    return b / a[0], a / a[0]


def rate_response(rig: RigParams, dt: float, freq_hz: npt.ArrayLike) -> Any:
    """Return the rate filter's gain on theta's derivative at ``freq_hz`` (complex).

    A sinusoid theta = sin(w t) has rate w cos(w t); the ratio of the estimate to that
    true rate is returned: 1 at DC, the filter's low-pass shape above.
    """
    f = np.asarray(freq_hz, dtype=float)
    b, a = rate_filter_coefficients(rig, dt)
    zinv = np.exp(-2j * math.pi * f * dt)
    h = np.polyval(b[::-1], zinv) / np.polyval(a[::-1], zinv)
    with np.errstate(invalid='ignore', divide='ignore'):
        return np.where(f > 0, h / (2j * math.pi * np.where(f > 0, f, 1.0)), 1.0)
