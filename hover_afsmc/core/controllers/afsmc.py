"""The adaptive fuzzy sliding-mode controller (AFSMC), (20)-(32) with (45), (46)."""

import numpy as np

from hover_afsmc.core.controllers.base import Controller
from hover_afsmc.core.params import AfsmcParams, SurfaceForm

#: State indices of [phi, theta, psi, dphi, dtheta, dpsi]: angles, then rates.
_ERR_ORDER = np.array([0, 2, 4, 1, 3, 5])


def fuzzy_basis(z, centers, sigma):
    """Evaluate the normalized fuzzy basis xi(z) of (29) with the Gaussian sets (45).

    Parameters
    ----------
    z : ndarray, shape (..., 2)
        Scaled inputs [e / e_scale, de / de_scale] of one axis (-).
    centers : ndarray, shape (M,)
        Centres of the M Gaussian sets per input (-); (45) uses 7 on [-1, 1].
    sigma : float
        Width of every set (-); 0.14 in (45).

    Returns
    -------
    ndarray, shape (..., M, M)
        xi[..., j, k] = mu_j(z_1) mu_k(z_2) / sum over all M*M rules (product inference,
        centre-average defuzzification).  Sums to 1 over the last two axes.

    """
    z = np.asarray(z, dtype=float)
    d = (z[..., None] - centers) / sigma
    d2 = d * d
    mu = np.exp(-0.5 * (d2 - d2.min(axis=-1, keepdims=True)))   # no 0/0 far out
    mu /= mu.sum(axis=-1, keepdims=True)
    return mu[..., 0, :, None] * mu[..., 1, None, :]


def membership(z, centers, sigma):
    """Evaluate the raw memberships mu_F(z) of (45), shape (..., M)."""
    d = (np.asarray(z, dtype=float)[..., None] - centers) / sigma
    return np.exp(-0.5 * d * d)


class AfsmcController(Controller):
    """AFSMC: per axis a 7x7-rule fuzzy system v0 = xi(z) theta_hat, (29)-(32).

    One step, per axis i (all vectorized):

    1. e, de from (24); s from (23) in the form ``params.surface``;
    2. ds/dt by backward difference (optionally low-pass filtered), 0 on the first step;
    3. xi from z = [e / e_scale, de / de_scale] and (45);
    4. theta_hat <- theta_hat (1 - dt eta tau) + dt eta (ds/dt + k s / gamma^2) xi, the
       explicit Euler step of (32), applied before the output so a step in s acts at once;
    5. v0 = xi . theta_hat (31); nu = c v0 (20); u = L^- nu (19).

    theta_hat starts at zero.
    """

    name = 'afsmc'

    @classmethod
    def default_params(cls):
        """(46) with the project's documented choices for what the paper omits."""
        return AfsmcParams()

    def __init__(self, plant_params, dt, params=None):
        p = params if params is not None else AfsmcParams()
        self._k = np.array(p.k)
        self._c = np.array(p.c)
        self._centers = np.array(p.centers)
        self._inv_scale = np.repeat([1.0 / p.e_scale, 1.0 / p.de_scale], 3)
        self._gauss = -0.5 / p.sigma ** 2
        self._inv_dt = 1.0 / dt
        self._decay = 1.0 - dt * p.eta * p.tau
        self._rate = dt * p.eta
        self._standard = SurfaceForm(p.surface) is SurfaceForm.STANDARD
        self._kg = self._k / p.gamma ** 2
        self._filter = dt / (p.sdot_filter + dt)
        super().__init__(plant_params, dt, p)

    def reset(self, batch_shape=()):
        """Zero theta_hat, forget s and ds/dt."""
        super().reset(batch_shape)
        m = len(self.params.centers)
        self.theta_hat = np.zeros(self.batch_shape + (3, m, m))
        self._s_prev = None
        self._sdot = np.zeros(self.batch_shape + (3,))

    def sliding_surface(self, e, de):
        """Compute s of (23): ``de + k e`` (standard) or ``e + k de`` (paper), shape (..., 3)."""
        return de + self._k * e if self._standard else e + self._k * de

    def virtual_input(self, x, y_d, dy_d):
        """Compute nu = c xi theta_hat after the adaptation step (32); shape (..., 3)."""
        # err = [e, de] of (24) for the three axes in one array, shape (..., 6).
        err = np.concatenate((y_d, dy_d), axis=-1) - x[..., _ERR_ORDER]
        e, de = err[..., :3], err[..., 3:]
        s = self.sliding_surface(e, de)
        if self._s_prev is not None:
            raw = (s - self._s_prev) * self._inv_dt
            self._sdot = raw if self._filter == 1.0 else (
                self._sdot + self._filter * (raw - self._sdot))
        self._s_prev = s
        # Memberships (45) of the scaled e and de of all axes in one exp: (..., 6, M).
        d = (err * self._inv_scale)[..., None] - self._centers
        d2 = d * d
        # Shift by the nearest set before exp: the normalized memberships are unchanged,
        # and far outside +-1 they no longer all underflow to 0 (0/0).
        mu = np.exp((d2 - d2.min(axis=-1, keepdims=True)) * self._gauss)
        mu /= mu.sum(axis=-1, keepdims=True)
        xi = mu[..., :3, :, None] * mu[..., 3:, None, :]
        th = self.theta_hat
        th *= self._decay
        th += (self._rate * (self._sdot + self._kg * s))[..., None, None] * xi
        return self._c * (xi * th).sum(axis=(-2, -1))
