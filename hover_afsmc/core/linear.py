"""Linear analysis at rest: plant under faults, small-signal controllers, closed-loop poles.

At rest (x = 0, u = 0) every product of rates in (11) vanishes, so the plant is a double
integrator per axis with input matrix g of (16).  A fault of Table 1 scales the column of
its rotor by lambda (loss of effectiveness) or by 0 (lock-in-place; the stuck force is a
constant input and moves no pole).  The controllers are linearized by their own
:meth:`~hover_afsmc.core.controllers.base.Controller.small_signal`, one control period per
step, and closed with the zero-order-hold discretization of the plant: the loop that runs.
"""

import math
from typing import Any, Optional, Sequence, Tuple, TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from hover_afsmc.core.allocation import Allocator
from hover_afsmc.core.params import PlantParams
from hover_afsmc.core.plant import HoverPlant

if TYPE_CHECKING:     # the controllers import this module
    from hover_afsmc.core.controllers.base import Controller

#: Two matrices, e.g. (A, B) of dx/dt = A x + B u.
_Pair = Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]

#: Rows of x = [phi, dphi, theta, dtheta, psi, dpsi] holding the angular accelerations.
ACCEL_ROWS: Tuple[int, ...] = (1, 3, 5)

#: State indices of [phi, theta, psi, dphi, dtheta, dpsi]: the order of err = [e, de].
ERR_ORDER: Tuple[int, ...] = (0, 2, 4, 1, 3, 5)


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
    from scipy.linalg import expm

    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    n, m = b.shape
    blk = np.zeros((n + m, n + m))
    blk[:n, :n], blk[:n, n:] = a * dt, b * dt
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
    ac, bc, cc, dc = controller.small_signal()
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
