"""The Quanser loop as it is on the bench: volts, amplifier, motors, encoders, filtered rates.

``rig: ideal`` is the paper's equations as printed: the controllers command rotor forces
(N), the plant applies them at once, and the controllers read the exact state.
``rig: hardware`` puts the parts of the real Hover between them (:class:`RigParams`, each
stage a parameter with its unit, range and source):

- **Reference**: the desired angles are rate-limited (``command_rate_limit``, 60 deg/s:
  Quanser's ``CMD_RATE_LIMIT``) before the controller
  (:func:`hover_afsmc.core.reference.rate_limit`).
- **Output stage** (a controller's): the rotor forces u_i (N) of the control law become
  motor voltages about the bias, ``V_i = V_bias + u_i / K_f`` (:func:`command_volts`;
  ``bias_voltage``, 2 V, Quanser's ``setup_lab_hover.m``), and the controller's model of
  the plant knows the voltage limit as a force limit (:func:`model_with_limit`), so that
  its anti-windup works on it.
- **DAC and amplifier**: the DAC gives +-``dac_limit`` (10 V), the amplifier multiplies by
  ``amp_gain`` (3) and clips at +-``amp_limit`` (24 V).
- **Motors**: (14) with the published Pittman constants and no load reduces to a
  first-order lag from voltage to speed with time constant ``R_m J / K_m^2`` (4.8 ms for
  the motor alone, a lower bound: the propeller's inertia is not published);
  ``motor_tau`` is that lag (``motor_model: lag``).  ``motor_model: electrical`` runs (14)
  itself: current, back-EMF, the amplifier's current limit (5 A), motor and propeller
  inertia, propeller drag and static friction (:class:`Actuators`).
- **Thrust**: a stated map of the voltage (:class:`ThrustMap`): ``linear``, ``F_i = K_f
  V_i`` (``thrust_per_volt``), or ``physical``, the rotor's steady speed with a deadband
  and ``F = k_T w|w|``, whose slope at the bias is K_f; ``thrust_scale`` gives each rotor
  its own K_f.  The attitude model (11) turns the forces into torques (its yaw torque is
  ``(C_D/K_p) sum(+-F)``: Quanser's ``K_t sum(+-V)`` with ``plant: quanser``).  Faults
  (18) act on these total forces: lambda scales bias and command together, and a stuck
  rotor holds its total force.
- **Yaw bearing**: viscous and Coulomb friction (``yaw_viscous``, ``yaw_coulomb``), applied
  after each RK4 step (:class:`~hover_afsmc.core.stepper.LoopStepper`).
- **Encoders**: each angle is quantized to ``2 pi / encoder_counts`` (8192 counts per
  revolution in quadrature: 0.044 deg) about its power-up zero (``encoder_offset``),
  after optional seeded Gaussian noise.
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
from dataclasses import replace
import math
from typing import Any, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

from hover_afsmc.core.params import check_fields, param, ParameterError, PlantParams

_Floats = npt.NDArray[np.float64]

RIGS: Tuple[str, ...] = ('ideal', 'hardware')
RATE_FILTERS: Tuple[str, ...] = ('quanser', 'first_order', 'difference')
THRUST_MAPS: Tuple[str, ...] = ('linear', 'physical')
MOTOR_MODELS: Tuple[str, ...] = ('lag', 'electrical')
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
    bias_voltage: float = param(2.0, 'bias voltage on every motor, about which the '
                                     "controllers' output stage commands (Quanser's "
                                     'setup_lab_hover.m: V_bias = 2.0 V); 0 = rotors at rest '
                                     'at 0 V and 0 N', 'V', 0.0, 100.0)
    thrust_map: str = param('linear', 'thrust as a function of the motor voltage: linear = '
                                      'F = K_f V; physical = the steady speed of the rotor from '
                                      '(14) with back-EMF, drag and a deadband, F = k_T w|w|, '
                                      'k_T set so that dF/dV = K_f at the bias',
                            choices=THRUST_MAPS)
    thrust_scale: Tuple[float, float, float, float] = param(
        (1.0, 1.0, 1.0, 1.0), "each rotor's thrust constant as a multiple of K_f, [u1..u4] "
        '(Quanser gives one K_f; rotors differ by a few per cent)', '', 0.5, 2.0)
    deadband_voltage: float = param(0.2, 'voltage the motor needs to start turning, its '
                                         'static friction R_m C_s / K_m of (14); physical map '
                                         'and electrical motor (not published)', 'V', 0.0,
                                    10.0)
    prop_drag: float = param(4e-8, 'drag torque of a propeller per w|w|, K_r of (14); '
                                   'physical map and electrical motor (not published: '
                                   'by default a motor draws its continuous 3 A at 24 V)',
                             'N m s^2', 0.0, 1e-3)
    motor_model: str = param('lag', 'the motor from voltage to thrust: lag = first-order '
                                    'lag motor_tau; electrical = (14): current from voltage '
                                    'and back-EMF, clipped at current_limit, accelerating '
                                    'motor and propeller against drag and friction',
                             choices=MOTOR_MODELS)
    motor_resistance: float = param(0.83, 'armature resistance R of (14) (Pittman motor)',
                                    'ohm', 0.0, 100.0, True)
    motor_constant: float = param(0.0182, 'torque constant K_m = back-EMF constant K_e of '
                                          '(14) (Pittman motor)', 'N m/A', 0.0, 10.0, True)
    motor_inertia: float = param(1.91e-6, 'rotor inertia of the motor, J of (14) (Pittman '
                                          'motor)', 'kg m^2', 0.0, 1.0, True)
    prop_inertia: float = param(0.0, "propeller's inertia, added to the motor's (not "
                                     'published; 0 = the motor alone, a lower bound)',
                                'kg m^2', 0.0, 1e-3)
    current_limit: float = param(5.0, "the amplifier's current limit, the motors' peak rating "
                                      '(Pittman: 5 A peak, 3 A continuous); electrical motor; '
                                      '0 = none', 'A', 0.0, 1000.0)
    command_rate_limit: float = param(60.0, 'rate limit on the desired angles before the '
                                            "controller (Quanser's CMD_RATE_LIMIT, "
                                            'setup_lab_hover.m); the reference topic carries '
                                            'the limited reference; 0 = none', 'deg/s', 0.0,
                                      1e6)
    yaw_viscous: float = param(0.0, 'viscous friction of the yaw bearing and slip ring (not '
                                    'published)', 'N m s/rad', 0.0, 10.0)
    yaw_coulomb: float = param(0.0, 'Coulomb friction of the yaw bearing and slip ring (not '
                                    'published)', 'N m', 0.0, 10.0)
    encoder_offset: Tuple[float, float, float] = param(
        (0.0, 0.0, 0.0), "where each encoder's counts fall about the true zero, [roll, pitch, "
        'yaw], in counts: it reads round(angle / count + offset) (its zero is wherever it '
        'powered up)', 'counts', -0.5, 0.5)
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
        """Validate every stage against its range; the bias inside the limit; the map's slope."""
        check_fields(self)
        if self.bias_voltage >= self.volt_limit:
            raise ParameterError(f'bias_voltage must be below the limit of the DAC and the '
                                 f'amplifier ({self.volt_limit:g} V), got {self.bias_voltage!r}')
        if self.thrust_map == 'physical' and self.bias_voltage <= self.deadband_voltage:
            raise ParameterError(
                f'thrust_map: physical has slope 0 N/V at bias_voltage = '
                f'{self.bias_voltage:g} V (not positive): the bias must exceed '
                f'deadband_voltage ({self.deadband_voltage:g} V)')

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

    @property
    def reference_rate_limit(self) -> float:
        """Return the rate limit on the desired angles (rad/s); 0 on the ideal rig or none."""
        return math.radians(self.command_rate_limit) if self.hardware else 0.0


#: The fields of :class:`RigParams` a controller's model holds (its output stage, its limit).
CONTROLLER_RIG_FIELDS: Tuple[str, ...] = ('rig', 'thrust_per_volt', 'bias_voltage',
                                          'dac_limit', 'amp_gain', 'amp_limit')


def rotor_force_limit(plant: PlantParams, rig: RigParams, ideal_max: float) -> float:
    """Return the largest force a rotor can produce (N), the bound of a fault's stuck force.

    The input limit (13) if there is one; on the hardware rig the thrust at the amplifier's
    limit, if lower (V_max K_f with the linear map); on the ideal rig without a limit
    ``ideal_max`` (its equations have none).
    """
    limits = [plant.input_limit] if plant.input_limit > 0.0 else []
    if rig.hardware:
        limits.append(float(ThrustMap(rig).force(rig.volt_limit)) * max(rig.thrust_scale))
    return min(limits) if limits else ideal_max


def command_unit(rig: RigParams) -> str:
    """Return the unit of ``rotor_command``'s effort: N on the ideal rig, V on the hardware."""
    return 'V' if rig.hardware else 'N'


def command_volts(u: npt.ArrayLike, rig: RigParams) -> _Floats:
    """Return a controller's motor voltages for rotor forces u (the hardware output stage).

    Parameters
    ----------
    u : ndarray, shape (..., 4)
        Rotor forces of the control law about the operating point (N).
    rig : RigParams
        The controller's model of the rig (its K_f and bias).

    Returns
    -------
    ndarray, shape (..., 4)
        ``V_bias + u / K_f`` (V): the law commands about the bias, where the thrust map's
        slope is K_f.

    """
    v = np.asarray(u, dtype=float) / rig.thrust_per_volt
    return v + rig.bias_voltage if rig.bias_voltage else v


def model_with_limit(plant: PlantParams, rig: RigParams) -> PlantParams:
    """Return a controller's model of the plant with the voltage limit as a force limit.

    Under ``hardware`` the rotor forces a controller can get about the bias are bounded by
    the DAC and the amplifier, ``(V_max - V_bias) K_f`` (N, the nearer side): its
    anti-windup and its allocation then know the limit, as (13) tells them an
    ``input_limit``.  Under ``ideal``: ``plant`` itself.
    """
    if not rig.hardware:
        return plant
    limit = (rig.volt_limit - rig.bias_voltage) * rig.thrust_per_volt
    if plant.input_limit > 0.0:
        limit = min(limit, plant.input_limit)
    return replace(plant, input_limit=limit)


class ThrustMap:
    """A rotor's thrust as a stated function of its motor voltage (:attr:`RigParams.thrust_map`).

    ``linear``: ``F = K_f V``.  ``physical``: the steady speed of (14) without inductance,
    ``K_m (V - K_e w) / R = K_r w|w| + C_s`` (back-EMF, propeller drag ``K_r``, static
    friction ``C_s = K_m V_dead / R``: no turning below the deadband ``V_dead``), and
    ``F = k_T w|w|``, with ``k_T`` chosen so that ``dF/dV = K_f`` at the bias: the
    controllers' design models, linear in K_f, hold about the operating point.  A negative
    voltage reverses the rotor (odd in V).

    Parameters
    ----------
    rig : RigParams

    """

    def __init__(self, rig: RigParams) -> None:
        self.rig = rig
        self.linear = rig.thrust_map == 'linear'
        self.k_f = rig.thrust_per_volt
        self.k_m = rig.motor_constant
        #: K_m / R (N m/V) and the back-EMF damping K_m K_e / R (N m s/rad), K_e = K_m in SI.
        self.gain = rig.motor_constant / rig.motor_resistance
        self.damping = self.gain * rig.motor_constant
        self.drag = rig.prop_drag
        self.dead = rig.deadband_voltage
        self.k_t = 0.0
        if not self.linear:
            w = float(self.speed(rig.bias_voltage))
            dw_dv = self.gain / (2.0 * self.drag * w + self.damping)
            self.k_t = self.k_f / (2.0 * w * dw_dv)

    def speed(self, v: npt.ArrayLike) -> _Floats:
        """Return the steady rotor speed at voltage v (rad/s), shape of v: (14) at rest."""
        v = np.asarray(v, dtype=float)
        c = self.gain * np.maximum(np.abs(v) - self.dead, 0.0)
        # The root of K_r w^2 + b w - c = 0 in the form that holds for K_r = 0 too.
        root = np.sqrt(self.damping ** 2 + 4.0 * self.drag * c)
        return np.sign(v) * 2.0 * c / (self.damping + root)

    def volts_of_speed(self, w: npt.ArrayLike) -> _Floats:
        """Return the voltage whose steady speed is w (V): the inverse of :meth:`speed`."""
        w = np.asarray(w, dtype=float)
        a = np.abs(w)
        return np.sign(w) * (self.k_m * a + (self.drag * a * a) / self.gain
                             + np.where(a > 0.0, self.dead, 0.0))

    def force(self, v: npt.ArrayLike) -> _Floats:
        """Return the steady thrust at motor voltage v (N), shape of v."""
        if self.linear:
            return self.k_f * np.asarray(v, dtype=float)
        w = self.speed(v)
        return self.k_t * w * np.abs(w)

    def force_of_speed(self, w: npt.ArrayLike) -> _Floats:
        """Return the thrust of a rotor turning at w (rad/s) (N): the map at its voltage."""
        if self.linear:
            return self.k_f * self.volts_of_speed(w)
        w = np.asarray(w, dtype=float)
        return self.k_t * w * np.abs(w)


class Actuators:
    """DAC, amplifier, motor and thrust map: motor voltages in, rotor forces out.

    The motor is the first-order lag ``motor_tau`` on the voltage, then the thrust map; or
    (14) itself (``motor_model: electrical``): the current ``(V - K_e w) / R`` clipped at
    ``current_limit``, the rotor's inertia accelerated by ``K_m i`` against the drag
    ``K_r w|w|`` and the static friction (which stops a rotor, never turns it back), by
    explicit Euler substeps, then the thrust of its speed.  The rotors start at the
    operating point (the bias, or its steady speed): a run starts in equilibrium.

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
        self.dt = dt
        self.limit = rig.volt_limit
        self.map = ThrustMap(rig)
        shape = tuple(batch_shape) + (4,)
        #: Per step: y_(k+1) = a y_k + (1 - a) V_k, the exact discretization of the lag.
        self.a = math.exp(-dt / rig.motor_tau) if rig.motor_tau > 0.0 else 0.0
        self.volts: _Floats = np.full(shape, rig.bias_voltage)
        self.scale = (np.array(rig.thrust_scale) if any(s != 1.0 for s in rig.thrust_scale)
                      else None)
        self.electrical = rig.motor_model == 'electrical'
        self.inertia = rig.motor_inertia + rig.prop_inertia
        self.speed: _Floats = np.full(shape, float(self.map.speed(rig.bias_voltage)))
        self.current: _Floats = np.zeros(shape)
        # Substeps of at most a tenth of the drag's time constant at full voltage (the
        # back-EMF's lag is integrated exactly), at least four.
        drag_tau = self.inertia / max(2.0 * rig.prop_drag * float(self.map.speed(self.limit)),
                                      1e-300)
        self.substeps = min(1000, max(4, math.ceil(dt / (0.1 * drag_tau))))
        h = dt / self.substeps
        #: Per substep of (14): the back-EMF's exact decay, the ramp's dt / J, and the
        #: static friction C_s (N m).
        self.decay = math.exp(-h * self.map.damping / self.inertia)
        self.ramp = h / self.inertia
        self.static = self.map.gain * self.map.dead

    def forces(self, v_cmd: npt.ArrayLike) -> _Floats:
        """Return the rotor forces over this step for the commanded voltages (N), (..., 4)."""
        v = np.clip(v_cmd, -self.limit, self.limit)
        if self.electrical:
            self._spin(v)
            f = self.map.force_of_speed(self.speed)
        else:
            self.volts = self.a * self.volts + (1.0 - self.a) * v if self.a else v
            f = self.map.force(self.volts)
        return f * self.scale if self.scale is not None else f

    def _spin(self, v: _Floats) -> None:
        """Move the rotor speeds on by one step of (14) at the voltages v (V).

        Per substep, with the drag and the static friction held at their start: below the
        current limit the speed relaxes exponentially to the speed where they balance the
        motor (exact for the back-EMF's lag); at the limit it ramps at ``(K_m i_max - drag
        - C_s) / J``.  The static friction stops a rotor, never turns it back, and holds a
        resting one whose torque does not overcome it.
        """
        rig, m = self.rig, self.map
        decay, k, c_s = self.decay, self.ramp, self.static
        k_e, res, lim = rig.motor_constant, rig.motor_resistance, rig.current_limit
        w = self.speed
        i = self.current
        for _ in range(self.substeps):
            # The friction's direction: the motion's, or at rest the torque's if it wins.
            s = np.sign(w)
            s = np.where(s == 0.0, np.sign(v) * (m.gain * np.abs(v) > c_s), s)
            load = rig.prop_drag * w * np.abs(w) + c_s * s
            # The speed at which the motor's torque K_m (V - K_e w) / R balances the load.
            target = (v - load / m.gain) / k_e
            i = (v - k_e * w) / res
            nxt = target + (w - target) * decay
            if lim > 0.0:
                at_limit = np.abs(i) > lim
                i = np.clip(i, -lim, lim)
                nxt = np.where(at_limit, w + k * (k_e * i - load), nxt)
            w = np.where(nxt * s > 0.0, nxt, 0.0)
        self.speed, self.current = w, i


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

    def steps(self, k0: int, count: int) -> _Floats:
        """Return the noise of steps k0 .. k0 + count - 1, shape (rows, count, 3) (rad).

        The steps lie in one block of :data:`NOISE_BLOCK`, taken in order as :meth:`at`
        takes them.
        """
        first = k0 % NOISE_BLOCK
        if first + count > NOISE_BLOCK:
            raise ValueError(f'noise steps {k0} + {count}: not within one block')
        self.at(k0)
        return self._values[:, first:first + count]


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
        self.offset = (np.array(rig.encoder_offset) if any(rig.encoder_offset) else None)
        self.b, self.a = rate_filter_coefficients(rig, dt)
        self._theta: Optional[_Floats] = None     # past encoder angles, (..., 3, len(b) - 1)
        self._rate: Optional[_Floats] = None      # past estimates, (..., 3, len(a) - 1)

    def encoder(self, angles: npt.ArrayLike, k: int) -> _Floats:
        """Return the encoder angles of step k (rad): noise, then quantization (its zero)."""
        a = np.array(angles, dtype=float)
        if self.noise is not None:
            a = a + self.noise.at(k).reshape(a.shape)
        if self.q > 0.0:
            a = (np.round(a / self.q + self.offset) if self.offset is not None
                 else np.round(a / self.q)) * self.q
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


def tustin(num: Sequence[float], den: Sequence[float], dt: float) -> Tuple[_Floats, _Floats]:
    """Return ``H(s) = N(s) / D(s)`` in ``z^-1`` by the bilinear (Tustin) transform at ``dt``.

    ``s = (2 / dt) (z - 1) / (z + 1)``; both polynomials are multiplied out by
    ``(z + 1)^n``, n the order of ``D``: the coefficients of scipy.signal's ``bilinear``,
    without importing scipy.signal into every process that starts.

    Parameters
    ----------
    num, den : sequence of float
        Coefficients in descending powers of s, ``len(num) <= len(den)``.

    Returns
    -------
    b, a : ndarray, shape (n + 1,)
        Coefficients in ascending powers of ``z^-1``, not normalized.

    """
    n = len(den) - 1
    k = 2.0 / dt

    def poly(coeffs: Sequence[float]) -> _Floats:
        out = np.zeros(n + 1)
        for i, c in enumerate(coeffs[::-1]):         # c s^i -> c k^i (z - 1)^i (z + 1)^(n - i)
            out += c * k ** i * np.polymul(np.poly(np.ones(i)), np.poly(-np.ones(n - i)))
        return out

    return poly(num), poly(den)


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
    w = 2.0 * math.pi * rig.rate_cutoff
    if rig.rate_filter == 'quanser':
        num, den = [w * w, 0.0], [1.0, 2.0 * rig.rate_zeta * w, w * w]
    else:
        num, den = [w, 0.0], [1.0, w]
    b, a = tustin(num, den, dt)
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
