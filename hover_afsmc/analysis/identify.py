"""Identification of the bench's unpublished stages from a lab's own step test.

A step test is what a QUARC lab records of a Hover: time, the four motor voltages and the
three encoder angles (:class:`StepTest`; :func:`read_step_test` reads a MAT-file as
Simulink's To File block writes it, a CSV with the same signals, or a bag of this
package).  :func:`identify` fits the stages of :class:`~hover_afsmc.core.rig.RigParams`
that Quanser does not publish: the motor lag ``motor_tau``, the physical thrust map's
``deadband_voltage`` and ``prop_drag`` (its curvature about the bias), and the yaw
bearing's ``yaw_viscous`` and ``yaw_coulomb``.

The fit is an equation-error least squares on the angular accelerations: the angles are
smoothed and differentiated twice (Savitzky-Golay), and the attitude model (11) with the
rig's motor and thrust map (:class:`~hover_afsmc.core.rig.ThrustMap`, the same code the
rig runs) predicts them from the recorded voltages; the prediction passes through the
same smoothing, so that both sides carry the same lag.  The confidence intervals are the
linearized 95 % ones, with the residuals' correlation over the smoothing window counted.
"""

import csv
from dataclasses import dataclass, replace
import math
import pathlib
from typing import Any, Dict, List, Tuple

import numpy as np
import numpy.typing as npt
from scipy.io import loadmat
from scipy.optimize import least_squares
from scipy.signal import lfilter, savgol_filter

from hover_afsmc.analysis.bags import load_run
from hover_afsmc.core.params import ParameterError, PlantParams
from hover_afsmc.core.plant import HoverPlant
from hover_afsmc.core.rig import RigParams, ThrustMap

_Floats = npt.NDArray[np.float64]

#: The signals of a step test, in the order of a To File matrix's rows after time.
SIGNALS: Tuple[str, ...] = ('V1', 'V2', 'V3', 'V4', 'roll', 'pitch', 'yaw')
#: The fitted stages, in the order of the fit's vector.
FITTED: Tuple[str, ...] = ('motor_tau', 'deadband_voltage', 'prop_drag', 'yaw_viscous',
                           'yaw_coulomb')
#: Smoothing window of the derivatives (samples, odd) and its polynomial order.
WINDOW = 41
ORDER = 3


#: The doublets of the step test: the voltage above and below the bias (V).
DOUBLETS: Tuple[float, ...] = (0.5, 1.0, 1.5, 1.9, 2.5, 4.0)


def step_test_voltages(dt: float, bias: float = 2.0, spin: float = 1.0,
                       coast: float = 6.0) -> _Floats:
    """Return the motor voltages of the step test (docs/hardware.md), shape (N, 4) (V).

    From rest at the bias: a doublet on roll (u1 up and u3 down by A for 0.1 s, the other
    way for 0.2 s, back for 0.1 s, then 0.4 s at the bias) for each A of :data:`DOUBLETS`,
    then the same on pitch (u2, u4); then the yaw spun up (u1, u3 up and u2, u4 down by
    ``spin`` V for 0.5 s) and left to coast for ``coast`` s at the bias, and the same the
    other way (1 s of spin).
    """
    def hold(volts: List[float], seconds: float) -> _Floats:
        return np.tile(volts, (int(round(seconds / dt)), 1))

    parts = [hold([bias] * 4, 0.2)]
    for pair in ((0, 2), (1, 3)):
        for amp in DOUBLETS:
            for sign, seconds in ((1, 0.1), (-1, 0.2), (1, 0.1), (0, 0.4)):
                v = [bias] * 4
                v[pair[0]] += sign * amp
                v[pair[1]] -= sign * amp
                parts.append(hold(v, seconds))
    for sign, seconds in ((1, 0.5), (-1, 1.0)):
        parts.append(hold([bias + sign * spin, bias - sign * spin] * 2, seconds))
        parts.append(hold([bias] * 4, coast))
    out: _Floats = np.concatenate(parts)
    return out


class IdentifyError(ValueError):
    """A step test cannot be read or fitted; the message names what is wrong."""


@dataclass(frozen=True)
class StepTest:
    """A recorded step test.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time (s), uniformly sampled.
    volts : ndarray, shape (N, 4)
        The motor voltages [V1..V4] = [u1..u4] (V), bias included.
    angles : ndarray, shape (N, 3)
        The encoder angles [roll, pitch, yaw] (rad).

    """

    t: _Floats
    volts: _Floats
    angles: _Floats

    @property
    def dt(self) -> float:
        """Return the sample period (s)."""
        return float(np.median(np.diff(self.t)))


def _numeric(name: str, value: Any, source: str) -> _Floats:
    """Return ``value`` as a 1-D float array, or raise naming the signal."""
    try:
        arr = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError):
        raise IdentifyError(f'{source}: signal {name} is not numeric') from None
    if arr.size == 0 or not np.all(np.isfinite(arr)):
        raise IdentifyError(f'{source}: signal {name} is empty or not finite')
    return arr


def from_signals(signals: Dict[str, Any], source: str) -> StepTest:
    """Build a :class:`StepTest` from named signals (``time`` and :data:`SIGNALS`)."""
    for name in ('time',) + SIGNALS:
        if name not in signals:
            raise IdentifyError(f'{source}: missing signal {name} (a step test has time, '
                                f'{", ".join(SIGNALS)})')
    cols = {n: _numeric(n, signals[n], source) for n in ('time',) + SIGNALS}
    n = len(cols['time'])
    for name, arr in cols.items():
        if len(arr) != n:
            raise IdentifyError(f'{source}: signal {name} has {len(arr)} samples, time {n}')
    t = cols['time']
    steps = np.diff(t)
    if n < 4 * WINDOW or np.any(steps <= 0) or np.ptp(steps) > 1e-3 * np.median(steps):
        raise IdentifyError(f'{source}: signal time must rise uniformly over at least '
                            f'{4 * WINDOW} samples')
    return StepTest(t, np.column_stack([cols[f'V{i}'] for i in range(1, 5)]),
                    np.column_stack([cols[a] for a in ('roll', 'pitch', 'yaw')]))


def read_step_test(path: Any) -> StepTest:
    """Read a step test: ``.mat`` (To File), ``.csv``, or a bag directory of this package.

    A MAT-file holds one matrix of 8 rows (time, then :data:`SIGNALS`), as Simulink's To
    File block writes it in its Array format, or each signal as a variable of its name.  A
    CSV has a header line naming the columns ``time`` and :data:`SIGNALS`, in any order.
    A bag must be of the hardware rig (motor volts on ``rotor_command``).

    Raises
    ------
    IdentifyError
        One line: the file, and the signal missing or not numeric.

    """
    p = pathlib.Path(path)
    if not p.exists():
        raise IdentifyError(f'{p}: no such file')
    if p.suffix.lower() == '.mat':
        return _read_mat(p)
    if p.suffix.lower() == '.csv':
        return _read_csv(p)
    if p.is_dir() or p.suffix == '.mcap':
        return _read_bag(p)
    raise IdentifyError(f'{p}: not a step test (a .mat, a .csv or a bag)')


def _read_mat(p: pathlib.Path) -> StepTest:
    try:
        data = {k: v for k, v in loadmat(str(p)).items() if not k.startswith('__')}
    except (ValueError, NotImplementedError, OSError) as exc:
        raise IdentifyError(f'{p}: not a MAT-file loadmat reads ({exc})') from None
    if 'time' in data:
        return from_signals(data, str(p))
    mats = [(k, v) for k, v in data.items() if getattr(v, 'ndim', 0) == 2 and 8 in v.shape]
    if len(mats) != 1:
        raise IdentifyError(f'{p}: missing signal: want one matrix of 8 rows (time, '
                            f'{", ".join(SIGNALS)}) or variables named so')
    name, m = mats[0]
    if not np.issubdtype(m.dtype, np.number):
        raise IdentifyError(f'{p}: signal matrix {name} is not numeric')
    m = m if m.shape[0] == 8 else m.T
    return from_signals(dict(zip(('time',) + SIGNALS, m)), str(p))


def _read_csv(p: pathlib.Path) -> StepTest:
    with open(p, newline='') as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise IdentifyError(f'{p}: empty')
    head = [h.strip() for h in rows[0]]
    cols: Dict[str, List[str]] = {h: [] for h in head}
    for r in rows[1:]:
        for h, v in zip(head, r):
            cols[h].append(v)
    return from_signals(cols, str(p))


def _read_bag(p: pathlib.Path) -> StepTest:
    try:
        tr = load_run(p).trajectory
    except Exception as exc:      # a reader error of any kind: one line
        raise IdentifyError(f'{p}: not a readable bag ({exc})') from None
    if tr.y is None:
        raise IdentifyError(f'{p}: missing signal: the encoder angles (a bag of the '
                            'hardware rig has them on state)')
    return from_signals({'time': tr.t, **{f'V{i + 1}': tr.u[:, i] for i in range(4)},
                         'roll': tr.y[:, 0], 'pitch': tr.y[:, 2], 'yaw': tr.y[:, 4]}, str(p))


@dataclass(frozen=True)
class Fit:
    """The fitted stages, their 95 % confidence intervals, and the map's curvature.

    ``values`` and ``intervals`` by :data:`FITTED` name; ``curvature`` d^2F/dV^2 of the
    thrust map at the bias (N/V^2); ``prop_inertia`` the propeller's inertia the lag
    implies, ``tau K_m^2 / R - J_m`` (kg m^2, 0 if below the motor's own).
    """

    values: Dict[str, float]
    intervals: Dict[str, Tuple[float, float]]
    curvature: float
    prop_inertia: float
    rms: float

    def parameter_file(self, source: str) -> str:
        """Return the ROS parameter file of the fit (``/**/plant_sim``), runs accept it."""
        lines = [f'# Stages of the bench identified by hover_identify from {source}',
                 "# (95 % confidence intervals; the thrust map's curvature at the bias "
                 f'{self.curvature:.4g} N/V^2;',
                 f'#  the propeller inertia the lag implies {self.prop_inertia:.3g} kg m^2)',
                 '/**/plant_sim:', '  ros__parameters:', '    rig: hardware',
                 '    thrust_map: physical']
        for name in FITTED:
            lo, hi = self.intervals[name]
            lines.append(f'    {name}: {self.values[name]!r}   # [{lo:.4g}, {hi:.4g}]')
        return '\n'.join(lines) + '\n'


def _model(theta: _Floats, test: StepTest, plant: HoverPlant, rig: RigParams,
           rates: _Floats) -> _Floats:
    """Return the smoothed angular accelerations the stages ``theta`` predict, (N, 3)."""
    tau, dead, log_drag, visc, coul = theta
    trial = replace(rig, thrust_map='physical', motor_tau=max(tau, 0.0),
                    deadband_voltage=dead, prop_drag=10.0 ** log_drag)
    dt = test.dt
    a = math.exp(-dt / trial.motor_tau) if trial.motor_tau > 0 else 0.0
    # The rig's lag from the bias (the exact discretization), then the map, as the rig.
    v = np.clip(test.volts, -rig.volt_limit, rig.volt_limit)
    lagged = lfilter([1.0 - a], [1.0, -a], v - rig.bias_voltage, axis=0) + rig.bias_voltage
    f = ThrustMap(trial).force(lagged) * np.array(rig.thrust_scale)
    x = np.zeros((len(v), 6))
    x[:, 0::2] = test.angles
    x[:, 1::2] = rates
    acc = plant.derivative(x, f)[:, 1::2]
    j_psi = plant.params.J_psi if isinstance(plant.params, PlantParams) else 1.0
    r = rates[:, 2]
    acc[:, 2] -= (visc * r + coul * np.tanh(r / 1e-3)) / j_psi
    # The force of step k acts over [t_k, t_k+1]: the acceleration at t_k is the mean of two.
    acc[1:] = 0.5 * (acc[1:] + acc[:-1])
    out: _Floats = savgol_filter(acc, WINDOW, ORDER, axis=0)
    return out


def _half_widths(sol: Any, window: int) -> _Floats:
    """Return the 95 % half-widths of a least-squares fit (its residuals correlated)."""
    if not sol.success:
        raise IdentifyError(f'the fit did not converge: {sol.message}')
    n, k = sol.fun.size, len(sol.x)
    s2 = float(sol.fun @ sol.fun) / max(n - k, 1)
    try:
        cov = np.linalg.inv(sol.jac.T @ sol.jac) * s2 * window
    except np.linalg.LinAlgError:
        raise IdentifyError('the step test does not excite every stage (a singular fit): '
                            'step each motor pair, and let the yaw coast') from None
    out: _Floats = 1.96 * np.sqrt(np.maximum(np.diag(cov), 0.0))
    return out


def _fit_yaw(test: StepTest, plant_params: PlantParams, rate: _Floats, tau: float
             ) -> Tuple[float, float, _Floats]:
    """Fit the yaw bearing's friction to the coast-downs: every motor at one voltage.

    Yaw is integrated as the rig does (the drag of (11), then the bearing: the viscous
    decay and the Coulomb step) from the coast's start, its angle and rate there parameters
    of their own, and compared with the encoder's yaw angle over the coast (output error:
    the angle, not its noisier derivatives).  A coast starts ten motor
    lags ``tau`` (s) after the voltages became equal, when the thrusts are.
    """
    v = test.volts
    coast = np.all(np.abs(v - v[:, :1]) < 1e-9, axis=1) & (np.abs(rate) > 0.02)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], coast.astype(int), [0]])))
    skip = max(WINDOW, int(math.ceil(10.0 * tau / test.dt)))
    runs = [(a + skip, b - WINDOW) for a, b in zip(edges[::2], edges[1::2])
            if b - a - skip > int(round(1.0 / test.dt))]
    if not runs:
        raise IdentifyError('the step test has no yaw coast-down (every motor at one '
                            'voltage while the yaw turns): the yaw friction needs one')
    dt, j_psi = test.dt, plant_params.J_psi
    a8 = plant_params.coefficients()['a8']
    signed = plant_params.signed_drag
    yaw = test.angles[:, 2]

    def residual(theta: _Floats) -> _Floats:
        visc, coul = theta[:2]
        decay, stop = math.exp(-visc * dt / j_psi), coul * dt / j_psi
        out = []
        for j, (a, b) in enumerate(runs):
            psi = np.empty(b - a)
            psi[0], x = theta[2 + 2 * j], theta[3 + 2 * j]
            for i in range(1, b - a):
                # RK4's angle step at a slowly changing rate, then the bearing on the rate.
                psi[i] = psi[i - 1] + dt * x
                x = (x + dt * a8 * x * (abs(x) if signed else x)) * decay
                x = math.copysign(max(abs(x) - stop, 0.0), x)
            out.append(psi - yaw[a:b])
        return np.concatenate(out)

    x0 = np.concatenate([[1e-3, 1e-3], [y for a, _ in runs for y in (yaw[a], rate[a])]])
    lo = np.concatenate([[0.0, 0.0], [-math.inf, -20.0] * len(runs)])
    hi = np.concatenate([[1.0, 1.0], [math.inf, 20.0] * len(runs)])
    sol = least_squares(residual, x0, bounds=(lo, hi),
                        x_scale=np.concatenate([[1e-3, 1e-3], [1e-3, 0.01] * len(runs)]))
    # The encoder's error is white over samples: no window to count.
    return float(sol.x[0]), float(sol.x[1]), _half_widths(sol, 1)[:2]


def identify(test: StepTest, plant_params: PlantParams, rig: RigParams) -> Fit:
    """Fit :data:`FITTED` to a step test (module docstring: the method).

    Parameters
    ----------
    test : StepTest
    plant_params : PlantParams
        The attitude model's constants (the bench's: ``quanser``).
    rig : RigParams
        The published stages (K_f, the bias, the motor's constants); the fitted ones are
        the starting point.

    Raises
    ------
    IdentifyError
        If the fit fails (a test without excitation).

    """
    dt = test.dt
    rates = savgol_filter(test.angles, WINDOW, ORDER, deriv=1, delta=dt, axis=0)
    meas = savgol_filter(test.angles, WINDOW, ORDER, deriv=2, delta=dt, axis=0)
    keep = slice(WINDOW, len(test.t) - WINDOW)
    scale = np.maximum(meas[keep, :2].std(axis=0), 1e-9)
    plant = HoverPlant(plant_params)

    # The motor and the map, from the roll and pitch axes (the yaw's torque is 30 times
    # smaller, its accelerations lost in the encoders' steps).
    def residual(theta: _Floats) -> _Floats:
        try:
            pred = _model(np.concatenate([theta, [0.0, 0.0]]), test, plant, rig, rates)
        except ParameterError:
            return np.full(2 * (len(test.t) - 2 * WINDOW), 1e3)
        return ((pred[keep, :2] - meas[keep, :2]) / scale).ravel()

    bias = rig.bias_voltage
    x0 = np.array([max(rig.motor_tau, 1e-3), min(rig.deadband_voltage, 0.5 * bias),
                   math.log10(rig.prop_drag)])
    lo = np.array([0.0, 0.0, -10.0])
    hi = np.array([0.2, 0.95 * bias, -3.0])
    sol = least_squares(residual, np.clip(x0, lo, hi), bounds=(lo, hi),
                        x_scale=[0.01, 0.1, 1.0], diff_step=1e-4)
    half_m = _half_widths(sol, WINDOW)
    visc, coul, half_y = _fit_yaw(test, plant_params, rates[:, 2], float(sol.x[0]))
    half = np.concatenate([half_m, half_y])
    tau, dead, log_drag = sol.x
    values = {'motor_tau': float(tau), 'deadband_voltage': float(dead),
              'prop_drag': float(10.0 ** log_drag), 'yaw_viscous': float(visc),
              'yaw_coulomb': float(coul)}
    intervals = {'motor_tau': (tau - half[0], tau + half[0]),
                 'deadband_voltage': (dead - half[1], dead + half[1]),
                 'prop_drag': (10.0 ** (log_drag - half[2]), 10.0 ** (log_drag + half[2])),
                 'yaw_viscous': (visc - half[3], visc + half[3]),
                 'yaw_coulomb': (coul - half[4], coul + half[4])}
    # Every fitted stage is >= 0: the interval too.
    intervals = {k: (max(float(a), 0.0), float(b)) for k, (a, b) in intervals.items()}
    fitted = replace(rig, thrust_map='physical', deadband_voltage=values['deadband_voltage'],
                     prop_drag=values['prop_drag'])
    m, h = ThrustMap(fitted), 1e-3
    curv = float((m.force(bias + h) - 2 * m.force(bias) + m.force(bias - h)) / h ** 2)
    j_p = max(0.0, tau * rig.motor_constant ** 2 / rig.motor_resistance - rig.motor_inertia)
    rms = float(math.sqrt(sol.fun @ sol.fun / max(sol.fun.size, 1)))
    return Fit(values, intervals, curv, j_p, rms)
