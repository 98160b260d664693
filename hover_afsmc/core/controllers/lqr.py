"""The LQR baseline of Section 4, gain (44)."""

import numpy as np

from hover_afsmc.core.controllers.base import Controller
from hover_afsmc.core.params import LqrParams, PAPER_LQR_GAIN

#: Index of our state [phi, dphi, theta, dtheta, psi, dpsi] for each column of (44),
#: whose state order is [psi, theta, phi, dpsi, dtheta, dphi].
GAIN_ORDER = (4, 2, 0, 5, 3, 1)


def design_model(params):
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


def design_gain(params):
    """Solve the continuous ARE for Q, R of ``params`` on :func:`design_model`.

    Returns
    -------
    ndarray, shape (3, 6)
        K with rows [U_phi, U_theta, U_psi], columns in the order of (44).

    """
    from scipy.linalg import solve_continuous_are

    a, b = design_model(params)
    q = np.diag(params.Q)
    r = np.diag(params.R)
    p = solve_continuous_are(a, b, q, r)
    return np.linalg.solve(r, b.T @ p)


class LqrController(Controller):
    """State feedback nu = -K (x - x_d), (44) with the sign that stabilizes.

    The paper prints ``u = K (x - x_d)``; with K > 0 that is positive feedback.  The
    stabilizing law is ``nu = -K (x - x_d) = K (x_d - x)``, then u = L^- nu (19).
    """

    name = 'lqr'

    @classmethod
    def default_params(cls):
        """(44) as printed."""
        return LqrParams()

    def __init__(self, plant_params, dt, params=None):
        super().__init__(plant_params, dt, params)
        k = (np.array(PAPER_LQR_GAIN) if self.params.gain == 'paper'
             else design_gain(self.params))
        self.gain_paper_order = k
        # The same gain with columns in our state order.
        self.gain = np.zeros((3, 6))
        self.gain[:, list(GAIN_ORDER)] = k

    def virtual_input(self, x, y_d, dy_d):
        """Compute nu = K (x_d - x), x_d = [phi_d, dphi_d, theta_d, dtheta_d, psi_d, dpsi_d]."""
        x_d = np.empty(np.broadcast_shapes(x.shape[:-1], y_d.shape[:-1]) + (6,))
        x_d[..., 0::2] = y_d
        x_d[..., 1::2] = dy_d
        return (x_d - x) @ self.gain.T
