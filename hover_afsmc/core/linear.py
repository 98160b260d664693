"""Linear analysis at rest: plant under faults, small-signal controllers, closed-loop poles.

At rest (x = 0, u = 0) every product of rates in (11) vanishes, so the plant is a double
integrator per axis with input matrix g of (16).  A fault of Table 1 scales the column of
its rotor by lambda (loss of effectiveness) or by 0 (lock-in-place; the stuck force is a
constant input and moves no pole).  The controllers are linearized by their own
:meth:`~hover_afsmc.core.controllers.base.Controller.small_signal`, one control period per
step, and closed with the zero-order-hold discretization of the plant: the loop that runs.

On the bench (:mod:`hover_afsmc.core.rig`) the loop has more parts, each linear at rest:
the computation delay (z^-1), the motor lag (its exact discretization), and on the sensor
side the rate filter acting on the encoder angles (the quantization is left out: it is
not linear, and below one count it is noise).  :func:`rig_loop` composes them with the
plant and the controller's small-signal model; :func:`loop_margins` breaks the loop at
one axis of the virtual input (the others closed) and returns its phase and gain margins.
"""

from dataclasses import dataclass
import math
from typing import Any, Callable, List, Optional, Sequence, Tuple, TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from hover_afsmc.core.allocation import Allocator
from hover_afsmc.core.params import PlantParams
from hover_afsmc.core.plant import HoverPlant
from hover_afsmc.core.rig import rate_filter_coefficients, RigParams

if TYPE_CHECKING:     # the controllers import this module
    from hover_afsmc.core.controllers.base import Controller

#: Two matrices, e.g. (A, B) of dx/dt = A x + B u.
_Pair = Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]

#: Rows of x = [phi, dphi, theta, dtheta, psi, dpsi] holding the angular accelerations.
ACCEL_ROWS: Tuple[int, ...] = (1, 3, 5)

#: State indices of [phi, theta, psi, dphi, dtheta, dpsi]: the order of err = [e, de].
ERR_ORDER: Tuple[int, ...] = (0, 2, 4, 1, 3, 5)


#: What the margins say of a controller whose ``small_signal()`` returns None.
NO_LINEAR_MODEL = 'no linear model given'


class NoLinearModel(ValueError):
    """The controller gives no small-signal model: it has no poles or margins here."""


def small_signal_of(controller: 'Controller[Any]') -> 'StateSpace':
    """Return ``controller.small_signal()``; :class:`NoLinearModel` if it gives none."""
    model = controller.small_signal()
    if model is None:
        raise NoLinearModel(f'{controller.name}: {NO_LINEAR_MODEL}')
    return model


def effectiveness(fault: Optional[Tuple[int, float]] = None) -> npt.NDArray[np.float64]:
    """Return the effectiveness of each rotor, shape (4,), under a fault (actuator, lambda).

    ``None`` is healthy (all ones); lambda = 0 is lock-in-place.
    """
    eff = np.ones(4)
    if fault is not None:
        eff[fault[0] - 1] = fault[1]
    return eff


def plant_model(plant_params: PlantParams, eff: Optional[npt.ArrayLike] = None) -> _Pair:
    """Linearize the plant (15) at rest under a fault.

    Parameters
    ----------
    plant_params : PlantParams
    eff : array_like, shape (4,), optional
        Effectiveness of each rotor (:func:`effectiveness`); healthy if omitted.

    Returns
    -------
    A : ndarray, shape (6, 6)
    B : ndarray, shape (6, 4)
        On the rotor forces (N).

    """
    a, g = HoverPlant(plant_params).linearize_at_rest()
    return a, g * (np.ones(4) if eff is None else np.asarray(eff, dtype=float))


def plant_input_model(plant_params: PlantParams, eff: Optional[npt.ArrayLike] = None
                      ) -> _Pair:
    """Return (A (6, 6), B L^- (6, 3)): the plant at rest seen from the virtual input (12)."""
    a, b = plant_model(plant_params, eff)
    return a, b @ Allocator(plant_params).L_inv


def input_gains(plant_params: PlantParams, eff: Optional[npt.ArrayLike] = None,
                output: Optional[npt.ArrayLike] = None) -> npt.NDArray[np.float64]:
    """Return G, shape (3, 3): angular accelerations (rad/s^2) per unit controller output.

    ``G = g_rows B L^- M`` with M the controller's output map (identity for forces).
    Healthy, L L^- = I makes it diag(l / J_phi, l / J_theta, 1 / J_psi) on any preset.
    """
    _, b = plant_input_model(plant_params, eff)
    m = np.eye(3) if output is None else np.asarray(output, dtype=float)
    return b[list(ACCEL_ROWS)] @ m


def zoh(a: npt.ArrayLike, b: npt.ArrayLike, dt: float) -> _Pair:
    """Discretize dx/dt = A x + B u with the input held over dt: (A_d, B_d)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    n, m = b.shape
    blk = np.zeros((n + m, n + m))
    blk[:n, :n], blk[:n, n:] = a * dt, b * dt
    from scipy.linalg import expm  # cost: scipy.linalg, for an analysis only
    e = expm(blk)
    return e[:n, :n], e[:n, n:]


def closed_loop(controller: 'Controller[Any]', eff: Optional[npt.ArrayLike] = None,
                plant_params: Optional[PlantParams] = None) -> npt.NDArray[np.float64]:
    """Return the state matrix of the sampled closed loop at rest, regulating to 0.

    State ``[x_k (6), c_k (n)]``: ``u_k = diag(eff) L^- nu_k`` held over one period,
    ``nu_k = C c_k + D err_k``, ``c_(k+1) = A c_k + B err_k``, ``err_k = -x_k`` in the
    order [e, de] of (24).

    Parameters
    ----------
    controller : Controller
        Supplies ``small_signal()``, ``dt`` and its allocator.
    eff : array_like, shape (4,), optional
        Rotor effectiveness of the plant (the controller does not know it).
    plant_params : PlantParams, optional
        The plant; the controller's own if omitted.

    Returns
    -------
    ndarray, shape (6 + n, 6 + n)

    """
    pp = controller.plant_params if plant_params is None else plant_params
    a, b = plant_model(pp, eff)
    ad, bd = zoh(a, b, controller.dt)
    bnu = bd @ controller.allocator.L_inv
    ac, bc, cc, dc = small_signal_of(controller)
    n = ac.shape[0]
    sel = np.zeros((6, 6))
    sel[np.arange(6), list(ERR_ORDER)] = 1.0          # err = -sel x
    out = np.zeros((6 + n, 6 + n))
    out[:6, :6] = ad - bnu @ dc @ sel
    out[:6, 6:] = bnu @ cc
    out[6:, :6] = -bc @ sel
    out[6:, 6:] = ac
    return out


def s_poles(z: npt.ArrayLike, dt: float, deadbeat: float = 1e-9
            ) -> npt.NDArray[np.complex128]:
    """Map discrete poles to s = ln(z) / dt (1/s), sorted by real part; z ~ 0 dropped.

    A pole at z = 0 (a pure delay of the sampled loop) has no s equivalent.  A negative
    real z maps to an imaginary part of pi / dt.
    """
    z = np.asarray(z, dtype=complex)
    z = z[np.abs(z) > deadbeat]
    s = np.log(z) / dt
    # numpy's stubs lose the dtype of z above and take the quotient for float64.
    return s[np.lexsort((s.imag, s.real))]  # type: ignore[return-value]


def loop_poles(controller: 'Controller[Any]', eff: Optional[npt.ArrayLike] = None,
               plant_params: Optional[PlantParams] = None
               ) -> Tuple[npt.NDArray[np.inexact[Any]], float, npt.NDArray[np.complex128]]:
    """Return (z poles, max |z|, s equivalents) of :func:`closed_loop`."""
    z = np.linalg.eigvals(closed_loop(controller, eff, plant_params))
    return z, float(np.abs(z).max()), s_poles(z, controller.dt)


def continuous_poles(a: npt.ArrayLike, b: npt.ArrayLike, k: npt.ArrayLike
                     ) -> npt.NDArray[np.inexact[Any]]:
    """Poles of dx/dt = (A - B K) x, sorted by real part (1/s)."""
    s = np.linalg.eigvals(np.asarray(a) - np.asarray(b) @ np.asarray(k))
    return s[np.lexsort((s.imag, s.real))]


def pid_equivalent(k_e: npt.ArrayLike, k_de: npt.ArrayLike, kg: npt.ArrayLike,
                   gain: npt.ArrayLike
                   ) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64],
                              npt.NDArray[np.float64]]:
    """Return the PID gains (K_p, K_i, K_d), each (3,), of the AFSMC at rest.

    With ``w = xi(0) . theta_hat``, (32) gives dw/dt = eta |xi(0)|^2 (ds/dt + kg s) - eta tau w,
    so without leakage nu = c w = gain (s + kg int(s)) with ``gain = c eta |xi(0)|^2`` and
    s = k_e e + k_de de:  K_d = gain k_de, K_p = gain (k_e + kg k_de), K_i = gain kg k_e
    (N per rad, per rad s, per rad/s).  The leakage turns the integral into a lag at
    -eta tau.
    """
    k_e, k_de, kg, g = (np.asarray(v, dtype=float) for v in (k_e, k_de, kg, gain))
    return g * (k_e + kg * k_de), g * kg * k_e, g * k_de


def lqi_weights_for_poles(poles: Sequence[complex], b: float, r: float
                          ) -> Tuple[float, float, float]:
    """Return diagonal LQI weights (q_int, q_angle, q_rate) whose optimum has ``poles``.

    For one axis y'' = b u with the state [int(y), y, y'] and cost q_int z^2 + q_angle y^2
    + q_rate y'^2 + r u^2, the return-difference equality gives
    Delta(s) Delta(-s) = -s^6 + (b^2 / r) (q_rate s^4 - q_angle s^2 + q_int) for the
    closed-loop polynomial Delta(s) = s^3 + a2 s^2 + a1 s + a0, so
    q_rate = r (a2^2 - 2 a1) / b^2, q_angle = r (a1^2 - 2 a0 a2) / b^2, q_int = r a0^2 / b^2.

    Raises
    ------
    ValueError
        If a weight comes out negative: no diagonal LQI has those poles.

    """
    a = np.real(np.poly(np.asarray(poles, dtype=complex)))
    if len(a) != 4:
        raise ValueError(f'need 3 poles, got {len(a) - 1}')
    a2, a1, a0 = a[1], a[2], a[3]
    w = r / b ** 2
    q = (w * a0 ** 2, w * (a1 ** 2 - 2.0 * a0 * a2), w * (a2 ** 2 - 2.0 * a1))
    if min(q) < 0.0 or not all(math.isfinite(v) for v in q):
        raise ValueError(f'no diagonal LQI places these poles (weights {q})')
    return q


#: A discrete state-space system (A, B, C, D): x_(k+1) = A x_k + B u_k, y_k = C x_k + D u_k.
StateSpace = Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64],
                   npt.NDArray[np.float64]]


def static_gain(d: npt.ArrayLike) -> StateSpace:
    """Return a memoryless system ``y = D u`` as (A, B, C, D) with no state."""
    d = np.atleast_2d(np.asarray(d, dtype=float))
    return np.zeros((0, 0)), np.zeros((0, d.shape[1])), np.zeros((d.shape[0], 0)), d


def series(first: StateSpace, second: StateSpace) -> StateSpace:
    """Return ``second(first(u))``: the output of ``first`` drives ``second``."""
    a1, b1, c1, d1 = first
    a2, b2, c2, d2 = second
    n1, n2 = a1.shape[0], a2.shape[0]
    a = np.zeros((n1 + n2, n1 + n2))
    a[:n1, :n1] = a1
    a[n1:, :n1] = b2 @ c1
    a[n1:, n1:] = a2
    b = np.vstack([b1, b2 @ d1])
    c = np.hstack([d2 @ c1, c2])
    return a, b, c, d2 @ d1


def block_diagonal(*systems: StateSpace) -> StateSpace:
    """Return the systems side by side: inputs and outputs stacked in order."""
    from scipy.linalg import block_diag  # cost: scipy.linalg, for an analysis only
    return (block_diag(*[s[0] for s in systems]), block_diag(*[s[1] for s in systems]),
            block_diag(*[s[2] for s in systems]), block_diag(*[s[3] for s in systems]))


def transfer_ss(num: npt.ArrayLike, den: npt.ArrayLike) -> StateSpace:
    """Realize ``H(z) = sum num_i z^-i / sum den_i z^-i`` (den[0] = 1) as one SISO system."""
    nu: npt.NDArray[np.float64] = np.asarray(num, dtype=float)
    de: npt.NDArray[np.float64] = np.asarray(den, dtype=float)
    n = max(len(nu), len(de))
    nu = np.concatenate([nu, np.zeros(n - len(nu))])
    de = np.concatenate([de, np.zeros(n - len(de))])
    if n == 1 or not np.any(de[1:]) and not np.any(nu[1:]):
        return static_gain([[nu[0] / de[0]]])
    # Controllable canonical form of N(z)/D(z), the same polynomials read in z.
    nu, de = nu / de[0], de / de[0]
    a = np.zeros((n - 1, n - 1))
    a[0] = -de[1:]
    a[1:, :-1] = np.eye(n - 2)
    b = np.zeros((n - 1, 1))
    b[0, 0] = 1.0
    c = (nu[1:] - nu[0] * de[1:])[None, :]
    return a, b, c, np.array([[nu[0]]])


def frequency_response(system: StateSpace, z: npt.ArrayLike) -> npt.NDArray[np.complex128]:
    """Return ``C (z I - A)^-1 B + D`` at each z, shape (len(z), outputs, inputs)."""
    a, b, c, d = system
    z = np.atleast_1d(np.asarray(z, dtype=complex))
    n = a.shape[0]
    if n == 0:
        return np.broadcast_to(d.astype(complex), (len(z),) + d.shape).copy()
    eye = np.eye(n)
    mats = z[:, None, None] * eye - a
    sol = np.linalg.solve(mats, np.broadcast_to(b.astype(complex), (len(z),) + b.shape))
    return np.asarray(c @ sol + d, dtype=complex)


def feedback_matrix(system: StateSpace) -> npt.NDArray[np.float64]:
    """Return the state matrix of ``system`` with its output fed back to its input, u = y."""
    a, b, c, d = system
    return a + b @ np.linalg.solve(np.eye(d.shape[0]) - d, c)


@dataclass(frozen=True)
class LoopParts:
    """What lies between a controller and the plant at rest, beside the plant itself.

    Attributes
    ----------
    motor_tau : float
        First-order lag from command to thrust (s); 0 = none.
    compute_delay : bool
        The command computed from sample k applies over step k + 1.
    rate_filter : tuple of two tuples, or None
        ``(b, a)`` of the digital rate estimate from the encoder angles
        (:func:`~hover_afsmc.core.rig.rate_filter_coefficients`); None = the exact rates.

    """

    motor_tau: float = 0.0
    compute_delay: bool = False
    rate_filter: Optional[Tuple[Tuple[float, ...], Tuple[float, ...]]] = None

    @classmethod
    def of_rig(cls, rig: RigParams, dt: float, rate_filter: bool = True) -> 'LoopParts':
        """Return the parts of ``rig`` at ``dt``: lag, filter (hardware), delay (both rigs).

        ``rate_filter=False`` leaves the filter out (exact rates) to see the lag alone.
        """
        filt = None
        if rig.hardware and rate_filter:
            b, a = rate_filter_coefficients(rig, dt)
            filt = (tuple(map(float, b)), tuple(map(float, a)))
        return cls(rig.motor_tau if rig.hardware else 0.0, rig.compute_delay, filt)


def _lag_ss(tau: float, dt: float, n: int) -> StateSpace:
    """Return the motor lag on n channels: y_k = a y_(k-1) + (1 - a) v_k, a = exp(-dt/tau)."""
    if tau <= 0.0:
        return static_gain(np.eye(n))
    a = math.exp(-dt / tau)
    return a * np.eye(n), (1.0 - a) * np.eye(n), a * np.eye(n), (1.0 - a) * np.eye(n)


def _delay_ss(n: int) -> StateSpace:
    """One sample of delay on n channels: y_k = v_(k-1)."""
    return np.zeros((n, n)), np.eye(n), np.eye(n), np.zeros((n, n))


def _sensor_ss(parts: LoopParts) -> StateSpace:
    """From the state x (6) to what the controller's errors are made of, [angles, rates]."""
    angles = np.zeros((3, 6))
    angles[np.arange(3), [0, 2, 4]] = 1.0
    if parts.rate_filter is None:
        rates = np.zeros((3, 6))
        rates[np.arange(3), [1, 3, 5]] = 1.0
        return static_gain(np.vstack([angles, rates]))
    b, a = parts.rate_filter
    filt = transfer_ss(b, a)
    three = block_diagonal(filt, filt, filt)            # the rate of each angle
    both = block_diagonal(static_gain(np.eye(3)), three)
    return series(static_gain(np.vstack([angles, angles])), both)


def rig_loop(controller: 'Controller[Any]', parts: LoopParts = LoopParts(),
             eff: Optional[npt.ArrayLike] = None, plant_params: Optional[PlantParams] = None
             ) -> StateSpace:
    """Return the sampled loop at rest opened at the virtual input nu of (12).

    The chain, one control period per step: nu (3) -> u = L^- nu (19) -> computation delay
    -> motor lag (per rotor) -> effectiveness -> the plant's ZOH double integrators ->
    sensors (angles; the rates exact or filtered from the angles) -> err = -[angles, rates]
    -> the controller's :meth:`small_signal` -> nu.  The output stage's u / K_f and the
    thrust K_f V cancel at rest, and the voltage clip is inactive.

    Returns
    -------
    (A, B, C, D) : StateSpace
        From the nu entering the plant side (3) to the nu the controller returns (3):
        the loop closes with u = y (:func:`feedback_matrix`).

    """
    pp = controller.plant_params if plant_params is None else plant_params
    a, b = plant_model(pp, eff)
    ad, bd = zoh(a, b, controller.dt)
    chain = static_gain(controller.allocator.L_inv)
    if parts.compute_delay:
        chain = series(chain, _delay_ss(4))
    chain = series(chain, _lag_ss(parts.motor_tau, controller.dt, 4))
    chain = series(chain, (ad, bd, np.eye(6), np.zeros((6, 4))))
    chain = series(chain, _sensor_ss(parts))
    ac, bc, cc, dc = small_signal_of(controller)
    return series(chain, (ac, -bc, cc, -dc))              # err = -[angles, rates]


def rig_loop_poles(controller: 'Controller[Any]', parts: LoopParts = LoopParts(),
                   eff: Optional[npt.ArrayLike] = None,
                   plant_params: Optional[PlantParams] = None
                   ) -> Tuple[npt.NDArray[np.complex128], float]:
    """Return (z poles, max |z|) of :func:`rig_loop` closed (|z| >= 1: unstable)."""
    z = np.linalg.eigvals(feedback_matrix(rig_loop(controller, parts, eff, plant_params)))
    return z.astype(complex), float(np.abs(z).max())


def axis_loop_response(loop: StateSpace, axis: int, z: npt.ArrayLike
                       ) -> npt.NDArray[np.complex128]:
    """Return L(z) of one axis, the loop broken at its virtual input, the others closed.

    With M(z) = -T(z), T the return from :func:`rig_loop` (negative feedback: the loop is
    stable when 1 + L has no zeros outside the unit circle), the axis sees
    ``L = M_ii - M_io (I + M_oo)^-1 M_oi``: M_ii itself when the axes are decoupled.
    """
    return _loop_at_a_time(-frequency_response(loop, z), axis)


def _loop_at_a_time(m: npt.NDArray[np.complex128], axis: int) -> npt.NDArray[np.complex128]:
    """Return L of one axis from M(z), shape (n, 3, 3), the other axes closed."""
    o = [j for j in range(m.shape[1]) if j != axis]
    if not o:
        return m[:, axis, axis]
    m_oo = m[:, o][:, :, o]
    m_oi = m[:, o, axis][:, :, None]
    m_io = m[:, axis, o][:, None, :]
    inner = np.linalg.solve(np.eye(len(o)) + m_oo, m_oi)
    return m[:, axis, axis] - (m_io @ inner)[:, 0, 0]


@dataclass(frozen=True)
class Margins:
    """Stability margins of a loop transfer L (negative feedback).

    Attributes
    ----------
    phase_margin : float
        deg, the smallest 180 + arg L over the gain crossovers (|L| = 1), arg wrapped to
        (-180, 180]; NaN without a crossover.
    crossover : float
        rad/s, the gain crossover of that phase margin.
    gain_margin : float
        dB, the factor by which the loop gain may grow: the smallest -20 log10 |L| over
        the phase crossovers (arg L = -180 deg) with |L| < 1; inf without one.
    phase_crossover : float
        rad/s, the phase crossover of that gain margin (NaN without one).
    crossovers : tuple of float
        Every gain crossover found (rad/s).

    """

    phase_margin: float
    crossover: float
    gain_margin: float
    phase_crossover: float
    crossovers: Tuple[float, ...] = ()


def _wrap(deg: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Wrap angles to (-180, 180] (deg)."""
    d = np.asarray(deg, dtype=float)
    return 180.0 - np.mod(180.0 - d, 360.0)


def margins(response: Callable[[npt.NDArray[np.float64]], npt.NDArray[np.complex128]],
            w_low: float, w_high: float, points: int = 600,
            on_grid: Optional[npt.NDArray[np.complex128]] = None) -> Margins:
    """Find the gain and phase crossovers of L(jw) on [w_low, w_high] and their margins.

    Parameters
    ----------
    response : callable
        ``response(w)`` -> L at the angular frequencies w (rad/s), complex, shape (n,).
    w_low, w_high : float
        rad/s, the band searched (a sampled loop: up to the Nyquist frequency pi / dt).
    points : int
        Points of the logarithmic grid; each crossing is refined on finer grids, to about
        1e-9 of its frequency.
    on_grid : ndarray of complex, optional
        L on that grid, if already computed (:func:`margin_grid`).

    """
    w = margin_grid(w_low, w_high, points)
    lw = response(w) if on_grid is None else on_grid

    def refine(f: Callable[[npt.NDArray[np.complex128]], npt.NDArray[np.float64]],
               lo: float, hi: float) -> float:
        """Narrow a sign change of f(L(w)) on [lo, hi]: 5 rounds of 48 points each."""
        for _ in range(5):
            x = np.logspace(math.log10(lo), math.log10(hi), 48)
            v = f(response(x))
            i = int(np.nonzero(np.sign(v[:-1]) != np.sign(v[1:]))[0][0]) \
                if np.any(np.sign(v[:-1]) != np.sign(v[1:])) else 0
            lo, hi = float(x[i]), float(x[i + 1])
        return math.sqrt(lo * hi)

    def at(x: float) -> complex:
        return complex(response(np.array([x]))[0])

    def log_mag(v: npt.NDArray[np.complex128]) -> npt.NDArray[np.float64]:
        return np.log(np.abs(v))

    def imag(v: npt.NDArray[np.complex128]) -> npt.NDArray[np.float64]:
        return v.imag

    mag = log_mag(lw)
    gains: List[float] = []
    for i in np.nonzero(np.sign(mag[:-1]) != np.sign(mag[1:]))[0]:
        gains.append(refine(log_mag, w[i], w[i + 1]))
    pm, wc = math.nan, math.nan
    for x in gains:
        v = float(_wrap(180.0 + math.degrees(np.angle(at(x)))))
        if math.isnan(pm) or v < pm:
            pm, wc = v, x
    phases: List[float] = []
    im = lw.imag
    for i in np.nonzero((np.sign(im[:-1]) != np.sign(im[1:])) & (lw.real[:-1] < 0))[0]:
        phases.append(refine(imag, w[i], w[i + 1]))
    end = lw[-1]
    if end.real < 0 and abs(end.imag) <= 1e-9 * abs(end):     # real at Nyquist: z = -1
        phases.append(float(w[-1]))
    gm, wp = math.inf, math.nan
    for x in phases:
        lx = at(x)
        if lx.real < 0 and 0.0 < abs(lx) < 1.0 and -20.0 * math.log10(abs(lx)) < gm:
            gm, wp = -20.0 * math.log10(abs(lx)), x
    return Margins(pm, wc, gm, wp, tuple(gains))


def margin_grid(w_low: float, w_high: float, points: int = 600) -> npt.NDArray[np.float64]:
    """Return the logarithmic grid of angular frequencies :func:`margins` searches (rad/s)."""
    return np.logspace(math.log10(w_low), math.log10(w_high), points)


def axis_margins(controller: 'Controller[Any]', parts: LoopParts = LoopParts(),
                 eff: Optional[npt.ArrayLike] = None,
                 plant_params: Optional[PlantParams] = None) -> List[Margins]:
    """Return the :class:`Margins` of roll, pitch and yaw, each broken at its virtual input.

    The band searched is 1e-2 rad/s to the Nyquist frequency pi / dt.
    """
    loop = rig_loop(controller, parts, eff, plant_params)
    dt = controller.dt
    w_high = math.pi / dt
    grid = margin_grid(1e-2, w_high)
    m = -frequency_response(loop, np.exp(1j * grid * dt))       # every axis at once
    out = []
    for axis in range(3):
        def resp(w: npt.NDArray[np.float64], axis: int = axis) -> npt.NDArray[np.complex128]:
            return axis_loop_response(loop, axis, np.exp(1j * w * dt))
        out.append(margins(resp, 1e-2, w_high, on_grid=_loop_at_a_time(m, axis)))
    return out
