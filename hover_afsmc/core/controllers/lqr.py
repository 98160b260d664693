"""The LQR baseline of Section 4, gain (44), and its re-design on the plant it drives."""

from typing import Any, List, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

from hover_afsmc.core.controllers.base import Controller, segment_matmul, SmallSignal
from hover_afsmc.core.linear import plant_input_model
from hover_afsmc.core.params import LqrParams, PAPER_LQR_GAIN, PlantParams

#: Index of our state [phi, dphi, theta, dtheta, psi, dpsi] for each column of (44),
#: whose state order is [psi, theta, phi, dpsi, dtheta, dphi].
GAIN_ORDER: Tuple[int, ...] = (4, 2, 0, 5, 3, 1)

#: State indices of [phi, theta, psi, dphi, dtheta, dpsi]: the order of err = [e, de].
ERR_ORDER: Tuple[int, ...] = (0, 2, 4, 1, 3, 5)


def design_model(params: LqrParams
                 ) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Return the linear model on which (44) is designed: a double integrator per axis.

    Quanser's linear voltage model of the Hover, in the state order of (44).

    Parameters
    ----------
    params : LqrParams

    Returns
    -------
    A : ndarray, shape (6, 6)
        On [psi, theta, phi, dpsi, dtheta, dphi].
    B : ndarray, shape (6, 3)
        On [U_phi, U_theta, U_psi] (V): b_roll = b_pitch = l K_f / J, b_yaw = K_t / J_psi.

    """
    a = np.zeros((6, 6))
    a[0, 3] = a[1, 4] = a[2, 5] = 1.0
    b = np.zeros((6, 3))
    b[5, 0] = params.b_roll
    b[4, 1] = params.b_pitch
    b[3, 2] = params.b_yaw
    return a, b


def output_map(params: LqrParams) -> npt.NDArray[np.float64]:
    """Return M, shape (3, 3): nu = M v for the LQR output v (``params.output``).

    ``force``: the identity.  ``volts``: diag(K_f, K_f, K_t), Quanser's thrust and torque
    per volt, so that the plant sees the gains of :func:`design_model`.
    """
    if params.output == 'volts':
        return np.diag([params.K_f, params.K_f, params.K_t])
    return np.eye(3)


def paper_order_q(params: LqrParams) -> npt.NDArray[np.float64]:
    """Return diag(Q) of ``params`` with its entries moved to our state order, shape (6, 6)."""
    q = np.zeros(6)
    q[list(GAIN_ORDER)] = params.Q
    return np.diag(q)


def design_gain(params: LqrParams) -> npt.NDArray[np.float64]:
    """Solve the continuous ARE for Q, R of ``params`` on :func:`design_model`.

    Returns
    -------
    ndarray, shape (3, 6)
        K with rows [U_phi, U_theta, U_psi], columns in the order of (44).

    """
    a, b = design_model(params)
    q = np.diag(params.Q)
    r = np.diag(params.R)
    from scipy.linalg import solve_continuous_are  # cost: scipy.linalg, for a design only
    p = solve_continuous_are(a, b, q, r)
    return np.linalg.solve(r, b.T @ p)


def plant_gain(params: LqrParams, plant_params: PlantParams) -> npt.NDArray[np.float64]:
    """Solve the continuous ARE for Q, R of ``params`` on the plant linearized at rest.

    The input is the LQR output v; the plant sees nu = M v (:func:`output_map`) through
    u = L^- nu (19).

    Returns
    -------
    ndarray, shape (3, 6)
        K in our state order [phi, dphi, theta, dtheta, psi, dpsi].

    """
    a, b_nu = plant_input_model(plant_params)
    b = b_nu @ output_map(params)
    r = np.diag(params.R)
    from scipy.linalg import solve_continuous_are  # cost: scipy.linalg, for a design only
    p = solve_continuous_are(a, b, paper_order_q(params), r)
    return np.linalg.solve(r, b.T @ p)


class LqrController(Controller[LqrParams]):
    """State feedback nu = M K (x_d - x), (44) with the sign that stabilizes.

    The paper prints ``u = K (x - x_d)``; with K > 0 that is positive feedback.  The
    stabilizing law is ``v = -K (x - x_d) = K (x_d - x)``, then nu = M v
    (:func:`output_map`) and u = L^- nu (19).
    """

    name = 'lqr'
    params_class = LqrParams

    def __init__(self, plant_params: PlantParams, dt: float,
                 params: Optional[LqrParams] = None) -> None:
        super().__init__(plant_params, dt, params)
        p = self.params
        if p.gain == 'plant':
            k = plant_gain(p, plant_params)
            self.gain_paper_order: npt.NDArray[np.float64] = k[:, list(GAIN_ORDER)]
        else:
            k = np.zeros((3, 6))
            self.gain_paper_order = (np.array(PAPER_LQR_GAIN) if p.gain == 'paper'
                                     else design_gain(p))
            k[:, list(GAIN_ORDER)] = self.gain_paper_order
        #: nu = gain (x_d - x): M K with columns in our state order, shape (3, 6).
        self.gain: npt.NDArray[np.float64] = output_map(p) @ k
        self._gains: List[npt.NDArray[np.float64]] = [self.gain]

    def virtual_input(self, x: npt.NDArray[np.float64], y_d: npt.NDArray[np.float64],
                      dy_d: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Compute nu = M K (x_d - x), x_d = [phi_d, dphi_d, theta_d, dtheta_d, psi_d, dpsi_d]."""
        x_d = np.empty(np.broadcast_shapes(x.shape[:-1], y_d.shape[:-1]) + (6,))
        x_d[..., 0::2] = y_d
        x_d[..., 1::2] = dy_d
        if self.segments is not None:
            return segment_matmul(x_d - x, self.segments, self._gains)
        return (x_d - x) @ self.gain.T

    @classmethod
    def stack(cls, members: Sequence[Controller[Any]], sizes: Sequence[int]
              ) -> Optional['LqrController']:
        """Stack LQRs of any designs and models: each row slice by its member's gain."""
        merged = members[0]._stack_base(members, sizes)
        if merged is not None:
            merged._gains = [m.gain for m in members]   # type: ignore[attr-defined]
        return merged

    def small_signal(self) -> SmallSignal:
        """Return the static gain as (A, B, C, D) with no state: D = gain on err = [e, de]."""
        return (np.zeros((0, 0)), np.zeros((0, 6)), np.zeros((3, 0)),
                self.gain[:, list(ERR_ORDER)].copy())
