"""``mine``: a PID law per axis on the tracking errors, the worked example of the contract.

nu = K_i I + K_p e + K_d de per axis [roll, pitch, yaw], with I the integral of the angle
error, updated before the output: I_k = I_(k-1) + dt e_k.  The base class turns nu (the
virtual input of (12)) into rotor forces and applies the controller's input limit.
"""

from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

from hover_afsmc.core.controllers import Controller
from hover_afsmc.core.controllers.base import SmallSignal
from hover_afsmc.core.params import check_fields, param, PlantParams

Triple = Tuple[float, float, float]


@dataclass(frozen=True)
class MineParams:
    """The design values of ``mine``: each becomes a ROS parameter of its node."""

    kp: Triple = param((10.0, 10.0, 4.0), 'proportional gain on [roll, pitch, yaw]',
                       'N/rad', 0.0, 1000.0)
    kd: Triple = param((2.7, 2.7, 1.1), 'derivative gain on [roll, pitch, yaw]',
                       'N s/rad', 0.0, 1000.0)
    ki: Triple = param((5.0, 5.0, 2.0), 'integral gain on [roll, pitch, yaw]',
                       'N/(rad s)', 0.0, 1000.0)

    def __post_init__(self) -> None:
        """Validate every value against its range."""
        check_fields(self)


class MineController(Controller[MineParams]):
    """PID per axis: its state is the integral of the angle errors, shape (..., 3)."""

    name = 'mine'
    params_class = MineParams

    def __init__(self, plant_params: PlantParams, dt: float,
                 params: Optional[MineParams] = None) -> None:
        p = params if params is not None else MineParams()
        self._kp, self._kd, self._ki = np.array(p.kp), np.array(p.kd), np.array(p.ki)
        super().__init__(plant_params, dt, p)     # calls reset()

    def reset(self, batch_shape: Sequence[int] = ()) -> None:
        """Zero the integrals; set the batch shape."""
        super().reset(batch_shape)
        self.integral = np.zeros(self.batch_shape + (3,))

    def virtual_input(self, x: npt.NDArray[np.float64], y_d: npt.NDArray[np.float64],
                      dy_d: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Return nu (..., 3) for the state (..., 6) and the reference (rad, rad/s)."""
        e, de = self.errors(x, y_d, dy_d)
        self.integral = self.integral + self.dt * e
        return self._ki * self.integral + self._kp * e + self._kd * de

    def small_signal(self) -> SmallSignal:
        """Return (A, B, C, D): c = I_(k-1), so nu_k = K_i c_k + (K_p + dt K_i) e_k + K_d de_k."""
        a = np.eye(3)
        b = np.hstack([self.dt * np.eye(3), np.zeros((3, 3))])
        c = np.diag(self._ki)
        d = np.hstack([np.diag(self._kp + self.dt * self._ki), np.diag(self._kd)])
        return a, b, c, d
