"""LQI: an LQR with integral action, designed on the linearized plant it drives."""

from typing import Any, List, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

from hover_afsmc.core.controllers.base import Controller, SmallSignal
from hover_afsmc.core.controllers.lqr import ERR_ORDER
from hover_afsmc.core.linear import plant_input_model
from hover_afsmc.core.params import LqiParams, PlantParams


def lqi_gain(params: LqiParams, plant_params: PlantParams
             ) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Solve the continuous ARE of the plant at rest augmented with error integrals.

    Design state ``[z (3), x (6)]`` with ``dz/dt = y - y_d`` per axis [roll, pitch, yaw]
    and x in our order [phi, dphi, theta, dtheta, psi, dpsi]; input nu of (12).

    Parameters
    ----------
    params : LqiParams
    plant_params : PlantParams

    Returns
    -------
    K_z : ndarray, shape (3, 3)
        Gain on the integral of the error e = y_d - y (N per rad s).
    K_x : ndarray, shape (3, 6)
        Gain on x_d - x, our state order.

    """
    a, b = plant_input_model(plant_params)
    aa = np.zeros((9, 9))
    aa[0:3, 3:] = np.eye(6)[0::2]          # dz/dt = the angles (at y_d = 0)
    aa[3:, 3:] = a
    ba = np.vstack([np.zeros((3, 3)), b])
    q = np.zeros(9)
    q[0:3] = params.Q_int
    q[3::2] = params.Q_angle
    q[4::2] = params.Q_rate
    r = np.diag(params.R)
    from scipy.linalg import solve_continuous_are  # cost: scipy.linalg, for a design only
    p = solve_continuous_are(aa, ba, np.diag(q), r)
    k = np.linalg.solve(r, ba.T @ p)
    # nu = -K [z; x] with z = -int(e) and x = -(x_d - x) at the reference.
    return k[:, 0:3], k[:, 3:]


class LqiController(Controller[LqiParams]):
    """State feedback with integral action: nu = K_z int(e) + K_x (x_d - x).

    The integral is updated before the output, by the explicit Euler sum
    ``I_k = I_(k-1) + dt e_k``.  With ``anti_windup`` and an input limit, the update of an
    axis is skipped while that axis's output was beyond its bound of (13) in the last
    period and the update would push it further out (conditional integration).
    """

    name = 'lqi'
    params_class = LqiParams

    def __init__(self, plant_params: PlantParams, dt: float,
                 params: Optional[LqiParams] = None) -> None:
        super().__init__(plant_params, dt, params)
        self.gain_int, self.gain = lqi_gain(self.params, plant_params)
        self._anti_windup = self.params.anti_windup and self.limit.active
        #: Per stacked member (:meth:`stack`): its K_z, K_x and anti-windup.
        self._members: List[Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], bool]] = []

    def reset(self, batch_shape: Sequence[int] = ()) -> None:
        """Zero the integrals of the errors."""
        super().reset(batch_shape)
        #: Integral of e = y_d - y per axis (rad s), shape (..., 3).
        self.integral: npt.NDArray[np.float64] = np.zeros(self.batch_shape + (3,))

    def virtual_input(self, x: npt.NDArray[np.float64], y_d: npt.NDArray[np.float64],
                      dy_d: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Compute nu = K_z I + K_x (x_d - x) after the integral step; shape (..., 3)."""
        x_d = np.empty(np.broadcast_shapes(x.shape[:-1], y_d.shape[:-1]) + (6,))
        x_d[..., 0::2] = y_d
        x_d[..., 1::2] = dy_d
        dx = x_d - x
        if self.segments is not None:
            return self._stacked_law(dx)
        step = self.dt * dx[..., 0::2]
        if self._anti_windup:
            step = np.where((step @ self.gain_int.T) * self.excess > 0.0, 0.0, step)
        self.integral = self.integral + step
        return self.integral @ self.gain_int.T + dx @ self.gain.T

    def _stacked_law(self, dx: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """:meth:`virtual_input`'s law, each row slice with its member's gains (B, 3)."""
        nu = np.empty(dx.shape[:-1] + (3,))
        for sl, (g_int, g, anti_windup) in zip(self.segments or (), self._members):
            step = self.dt * dx[sl, 0::2]
            if anti_windup:
                step = np.where((step @ g_int.T) * self.excess[sl] > 0.0, 0.0, step)
            self.integral[sl] = self.integral[sl] + step
            nu[sl] = self.integral[sl] @ g_int.T + dx[sl] @ g.T
        return nu

    @classmethod
    def stack(cls, members: Sequence[Controller[Any]], sizes: Sequence[int]
              ) -> Optional['LqiController']:
        """Stack LQIs of any designs and models: each row slice by its member's gains."""
        merged = members[0]._stack_base(members, sizes)
        if merged is not None:
            merged._members = [(m.gain_int, m.gain, m._anti_windup)  # type: ignore
                               for m in members]
        return merged

    def small_signal(self) -> SmallSignal:
        """Return (A, B, C, D) with state I_(k-1): exact, the law is linear."""
        b = np.hstack([self.dt * np.eye(3), np.zeros((3, 3))])
        d = self.gain_int @ b + self.gain[:, list(ERR_ORDER)]
        return np.eye(3), b, self.gain_int.copy(), d
