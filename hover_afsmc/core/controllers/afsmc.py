"""The adaptive fuzzy sliding-mode controller (AFSMC), (20)-(32) with (45), (46)."""

from typing import Any, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

from hover_afsmc.core.allocation import Allocator
from hover_afsmc.core.controllers.base import allocate_row, Controller, SmallSignal
from hover_afsmc.core.kernels import compiled, ENABLED as KERNELS, inline
from hover_afsmc.core.params import AfsmcParams, PlantParams, SurfaceForm, UpdateOrder

#: State indices of [phi, theta, psi, dphi, dtheta, dpsi]: angles, then rates.
_ERR_ORDER = np.array([0, 2, 4, 1, 3, 5])


def fuzzy_basis(z: npt.ArrayLike, centers: npt.ArrayLike, sigma: float
                ) -> npt.NDArray[np.float64]:
    """Evaluate the normalized fuzzy basis xi(z) of (29) with the Gaussian sets (45).

    Parameters
    ----------
    z : array_like, shape (..., 2)
        Scaled inputs [e / e_scale, de / de_scale] of one axis (-).
    centers : array_like, shape (M,)
        Centres of the M Gaussian sets per input (-); (45) uses 7 on [-1, 1].
    sigma : float
        Width of every set (-); 0.14 in (45).

    Returns
    -------
    ndarray, shape (..., M, M)
        xi[..., j, k] = mu_j(z_1) mu_k(z_2) / sum over all M*M rules (product inference,
        centre-average defuzzification).  Sums to 1 over the last two axes.

    """
    d = (np.asarray(z, dtype=float)[..., None] - centers) / sigma
    d2 = d * d
    # Shift by the nearest set before exp: the normalized memberships are unchanged,
    # and far outside +-1 they no longer all underflow to 0 (0/0).
    mu = np.exp(-0.5 * (d2 - d2.min(axis=-1, keepdims=True)))
    mu /= mu.sum(axis=-1, keepdims=True)
    return mu[..., 0, :, None] * mu[..., 1, None, :]


def membership(z: npt.ArrayLike, centers: npt.ArrayLike, sigma: float
               ) -> npt.NDArray[np.float64]:
    """Evaluate the raw memberships mu_F(z) of (45), shape (..., M)."""
    d = (np.asarray(z, dtype=float)[..., None] - centers) / sigma
    return np.exp(-0.5 * d * d)


@inline
def _memberships(z: float, centers: npt.NDArray[np.float64], inv_sigma: float,
                 mu: npt.NDArray[np.float64]) -> float:
    """Fill mu (M,) with the normalized memberships of z, (45); return their sum of squares.

    Shifted by the nearest set before exp, as :func:`fuzzy_basis`.
    """
    m = centers.shape[0]
    low = np.inf
    for q in range(m):
        d = (z - centers[q]) * inv_sigma
        d = d * d
        mu[q] = d
        if d < low:
            low = d
    total = 0.0
    for q in range(m):
        v = np.exp(-0.5 * (mu[q] - low))
        mu[q] = v
        total += v
    inv_total = 1.0 / total
    square = 0.0
    for q in range(m):
        v = mu[q] * inv_total
        mu[q] = v
        square += v * v
    return square


@inline
def afsmc_row(err: npt.NDArray[np.float64], s_prev: npt.NDArray[np.float64],
              sdot: npt.NDArray[np.float64], theta: npt.NDArray[np.float64],
              excess: npt.NDArray[np.float64], row: npt.NDArray[np.float64],
              centers: npt.NDArray[np.float64], has_prev: bool, mu: npt.NDArray[np.float64],
              nu: npt.NDArray[np.float64]) -> None:
    """One run's AFSMC law on floats, (23)-(32): the body of every compiled AFSMC kernel.

    err (6,) = [e, de] of (24); s_prev, sdot (3,) and theta (3, M, M) are the controller's
    state, updated in place; excess (3,); row (26,) the constants in the order of
    :meth:`AfsmcController._kernel_constants`; centers (M,); mu (2, M) scratch; nu (3,)
    receives the virtual input.
    """
    m = centers.shape[0]
    inv_dt, filt, inv_sigma, rate, decay = row[18], row[19], 1.0 / row[20], row[21], row[22]
    standard, anti_windup, before = row[23] > 0.0, row[24] > 0.0, row[25] > 0.0
    mu_e, mu_de = mu[0], mu[1]
    for a in range(3):
        e, de = err[a], err[3 + a]
        s = de + row[a] * e if standard else e + row[3 + a] * de
        if has_prev:
            raw = (s - s_prev[a]) * inv_dt
            sdot[a] = raw if filt == 1.0 else sdot[a] + filt * (raw - sdot[a])
        s_prev[a] = s
        # |xi|^2 over the rules: the product of the two inputs' sums of squares.
        energy = (_memberships(e * row[6 + a], centers, inv_sigma, mu_e)
                  * _memberships(de * row[9 + a], centers, inv_sigma, mu_de))
        grad = rate * (sdot[a] + row[12 + a] * s)
        if anti_windup and grad * excess[a] > 0.0:
            grad = 0.0
        # xi . theta by rows of theta (short sums); the update (32) adds grad xi to theta,
        # and so grad |xi|^2 to xi . theta.
        th = theta[a]
        out_before = 0.0
        for q in range(m):
            part = 0.0
            scaled = grad * mu_e[q]
            for r in range(m):
                part += mu_de[r] * th[q, r]
                th[q, r] = th[q, r] * decay + scaled * mu_de[r]
            out_before += mu_e[q] * part
        out_after = out_before * decay + grad * energy
        nu[a] = row[15 + a] * (out_after if before else out_before)


@compiled
def _afsmc_rows(err: npt.NDArray[np.float64], s_prev: npt.NDArray[np.float64],
                sdot: npt.NDArray[np.float64], theta: npt.NDArray[np.float64],
                excess: npt.NDArray[np.float64], cfg: npt.NDArray[np.float64],
                centers: npt.NDArray[np.float64], has_prev: bool) -> npt.NDArray[np.float64]:
    """:meth:`AfsmcController.virtual_input` row by row, compiled: :func:`afsmc_row` per row.

    err (B, 6) = [e, de] of (24); s_prev, sdot (B, 3) and theta (B, 3, M, M) are the
    controller's state, updated in place; excess (B, 3); cfg (1, 26) or (B, 26) the
    constants (of all rows, or per row); centers (M,).  Returns nu (B, 3).
    """
    b, m = err.shape[0], centers.shape[0]
    nu = np.empty((b, 3))
    mu = np.empty((2, m))
    for i in range(b):
        row = cfg[i] if cfg.shape[0] == b else cfg[0]
        afsmc_row(err[i], s_prev[i], sdot[i], theta[i], excess[i], row, centers, has_prev,
                  mu, nu[i])
    return nu


@compiled
def _afsmc_one(x: npt.NDArray[np.float64], y_d: npt.NDArray[np.float64],
               dy_d: npt.NDArray[np.float64], s_prev: npt.NDArray[np.float64],
               sdot: npt.NDArray[np.float64], theta: npt.NDArray[np.float64],
               excess: npt.NDArray[np.float64], row: npt.NDArray[np.float64],
               centers: npt.NDArray[np.float64], has_prev: bool,
               l_inv: npt.NDArray[np.float64], active: bool, one_sided: bool,
               nu_max: npt.NDArray[np.float64], u: npt.NDArray[np.float64]) -> bool:
    """Compute one run's :meth:`AfsmcController.compute` in one compiled call.

    The errors (24), the law of :func:`afsmc_row`, then
    :func:`~hover_afsmc.core.controllers.base.allocate_row`.  x (6,), y_d and dy_d (3,);
    the state and constants as :func:`afsmc_row` and :func:`allocate_row` take them.
    Writes the rotor forces (N) into ``u`` (4,) and returns True; returns False, with the
    state untouched, where the inputs' sum is not finite (``Controller._checked``'s test).
    (A returned array would cost its boxing, a third of a microsecond a step.)
    """
    total = 0.0
    for a in range(6):
        total += x[a]
    for a in range(3):
        total += y_d[a]
    for a in range(3):
        total += dy_d[a]
    if not np.isfinite(total):
        return False
    err = np.empty(6)
    for a in range(3):
        err[a] = y_d[a] - x[2 * a]
        err[3 + a] = dy_d[a] - x[2 * a + 1]
    nu = np.empty(3)
    afsmc_row(err, s_prev, sdot, theta, excess, row, centers, has_prev,
              np.empty((2, centers.shape[0])), nu)
    allocate_row(nu, l_inv, active, one_sided, nu_max, excess, u)
    return True


def surface_gains(params: AfsmcParams
                  ) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Return (k_e, k_de), shape (3,) each, with s = k_e e + k_de de in the form of (23).

    ``de_plus_k_e``: s = de + k e, so (k, 1); ``e_plus_k_de`` (literal (23)): (1, k).
    """
    k = np.array(params.k, dtype=float)
    if SurfaceForm(params.surface) is SurfaceForm.STANDARD:
        return k, np.ones(3)
    return np.ones(3), k


class AfsmcController(Controller[AfsmcParams]):
    """AFSMC: per axis a 7x7-rule fuzzy system v0 = xi(z) theta_hat, (29)-(32).

    One step, per axis i (all vectorized):

    1. e, de from (24); s = k_e e + k_de de, (23) in the form ``params.surface``;
    2. ds/dt by backward difference (optionally low-pass filtered), 0 on the first step;
    3. xi from z = [e / e_scale, de / de_scale] and (45), by :func:`fuzzy_basis`;
    4. the explicit Euler step of (32),
       theta_hat <- theta_hat (1 - dt eta tau) + dt eta (ds/dt + k s / gamma^2) xi,
       taken before the output (``update = before_output``, the default, so a step in s
       acts at once) or after it (``after_output``);
    5. v0 = xi . theta_hat (31); nu = c v0 (20); u = L^- nu (19).

    With ``anti_windup`` and an input limit, the gradient term of step 4 is skipped on
    an axis whose output was beyond its bound of (13) in the last period, when it would
    push the output further out (conditional integration).  theta_hat starts at zero.
    """

    name = 'afsmc'
    params_class = AfsmcParams

    def __init__(self, plant_params: PlantParams, dt: float,
                 params: Optional[AfsmcParams] = None) -> None:
        p = params if params is not None else AfsmcParams()
        self._k_e, self._k_de = surface_gains(p)
        self._c = np.array(p.c)
        self._centers = np.array(p.centers)
        self._sigma = p.sigma
        self._inv_scale = np.repeat([1.0 / p.e_scale, 1.0 / p.de_scale], 3)
        self._inv_dt = 1.0 / dt
        self._decay = 1.0 - dt * p.eta * p.tau
        self._rate = dt * p.eta
        self._kg = np.array(p.k) / p.gamma ** 2
        self._filter = dt / (p.sdot_filter + dt)
        self._before = UpdateOrder(p.update) is UpdateOrder.BEFORE
        self._standard = SurfaceForm(p.surface) is SurfaceForm.STANDARD
        super().__init__(plant_params, dt, p)
        self._anti_windup = p.anti_windup and self.limit.active
        self._one_sided = bool(np.all(self.limit.one_sided))
        #: The kernel's constants, one row (1, 26), or one per batch row once stacked.
        self._cfg = self._kernel_constants()[None]
        if KERNELS:     # load (or compile) a node's kernel now: it builds this before its loop
            m = len(self._centers)
            _afsmc_one(np.zeros(6), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3),
                       np.zeros((3, m, m)), np.zeros(3), self._cfg[0], self._centers, False,
                       self.allocator.L_inv, self.limit.active, self._one_sided,
                       self._nu_max, np.empty(4))

    def reset(self, batch_shape: Sequence[int] = ()) -> None:
        """Zero theta_hat, forget s and ds/dt."""
        super().reset(batch_shape)
        m = len(self.params.centers)
        self.theta_hat: npt.NDArray[np.float64] = np.zeros(self.batch_shape + (3, m, m))
        self._s_prev: Optional[npt.NDArray[np.float64]] = None
        #: ds/dt of (32) used in the last period, after the optional low-pass, (..., 3).
        self.sdot: npt.NDArray[np.float64] = np.zeros(self.batch_shape + (3,))

    def compute(self, x: npt.ArrayLike, y_d: npt.ArrayLike, dy_d: npt.ArrayLike
                ) -> npt.NDArray[np.float64]:
        """:meth:`Controller.compute`; one run in one compiled call where the kernels are on.

        The errors, the law, the allocation and the limit of one run as the batches'
        compiled loop computes them (:func:`_afsmc_one`).
        """
        if not KERNELS or self.batch_shape or type(self.allocator) is not Allocator:
            return super().compute(x, y_d, dy_d)
        x = np.asarray(x, dtype=float)
        y_d = np.asarray(y_d, dtype=float)
        dy_d = np.asarray(dy_d, dtype=float)
        if x.shape != (6,) or y_d.shape != (3,) or dy_d.shape != (3,):
            return super().compute(x, y_d, dy_d)
        s_prev = self._s_prev
        has_prev = s_prev is not None
        if s_prev is None:
            s_prev = np.zeros(3)
        u = np.empty(4)
        if not _afsmc_one(x, y_d, dy_d, s_prev, self.sdot, self.theta_hat, self.excess,
                          self._cfg[0], self._centers, has_prev, self.allocator.L_inv,
                          self.limit.active, self._one_sided, self._nu_max, u):
            # The kernel checked what _checked checks, and kept the state.
            raise ValueError(f'{self.name}: state or reference is not finite')
        self._s_prev = s_prev
        return u

    def sliding_surface(self, e: npt.NDArray[np.float64], de: npt.NDArray[np.float64]
                        ) -> npt.NDArray[np.float64]:
        """Compute s of (23): ``de + k e`` (standard) or ``e + k de`` (paper), shape (..., 3)."""
        return de + self._k_e * e if self._standard else e + self._k_de * de

    def virtual_input(self, x: npt.NDArray[np.float64], y_d: npt.NDArray[np.float64],
                      dy_d: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Compute nu = c xi theta_hat around the adaptation step (32); shape (..., 3).

        The compiled kernel where the kernels are on (:mod:`hover_afsmc.core.kernels`),
        else :meth:`virtual_input_numpy`.
        """
        if dy_d.shape != y_d.shape:
            dy_d = np.broadcast_to(dy_d, y_d.shape)
        err = np.concatenate((y_d, dy_d), axis=-1) - x[..., _ERR_ORDER]
        if not KERNELS:
            return self.virtual_input_numpy(err)
        shape = err.shape[:-1]
        if shape != self.batch_shape:
            raise ValueError(f'afsmc: a state of shape {x.shape} for a batch of '
                             f'{self.batch_shape}')
        has_prev = self._s_prev is not None
        if self._s_prev is None:
            self._s_prev = np.zeros(shape + (3,))
        m = len(self._centers)
        nu = _afsmc_rows(err.reshape(-1, 6), self._s_prev.reshape(-1, 3),
                         self.sdot.reshape(-1, 3), self.theta_hat.reshape(-1, 3, m, m),
                         self.excess.reshape(-1, 3), self._cfg, self._centers, has_prev)
        return nu.reshape(shape + (3,))

    @classmethod
    def stack(cls, members: Sequence[Controller[Any]], sizes: Sequence[int]
              ) -> Optional['AfsmcController']:
        """Stack AFSMCs of any designs and models sharing the fuzzy sets' centres.

        The compiled kernel takes each row's constants; on the NumPy path (or with other
        centres) None: the members run one by one.
        """
        first = members[0]
        if not KERNELS or any(not np.array_equal(m._centers, first._centers)  # type: ignore
                              for m in members):
            return None
        merged = first._stack_base(members, sizes)
        if merged is not None:
            merged._cfg = np.repeat(np.concatenate([m._cfg for m in members]),  # type: ignore
                                    sizes, axis=0)
        return merged

    def _kernel_constants(self) -> npt.NDArray[np.float64]:
        """Return the constants of :func:`afsmc_row` as one array (the kernel's layout)."""
        flags = [float(self._standard), float(self._anti_windup), float(self._before)]
        return np.concatenate([self._k_e, self._k_de, self._inv_scale, self._kg, self._c,
                               [self._inv_dt, self._filter, self._sigma, self._rate,
                                self._decay], flags])

    def virtual_input_numpy(self, err: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """:meth:`virtual_input` vectorized in NumPy, from err (..., 6) = [e, de] of (24)."""
        s = self.sliding_surface(err[..., :3], err[..., 3:])
        if self._s_prev is not None:
            raw = (s - self._s_prev) * self._inv_dt
            self.sdot = raw if self._filter == 1.0 else (
                self.sdot + self._filter * (raw - self.sdot))
        self._s_prev = s
        # z of axis i is [e_i, de_i] scaled: (..., 6) -> (..., 3, 2).
        z = (err * self._inv_scale).reshape(err.shape[:-1] + (2, 3)).swapaxes(-1, -2)
        xi = fuzzy_basis(z, self._centers, self._sigma)
        grad = self._rate * (self.sdot + self._kg * s)
        if self._anti_windup:
            grad = np.where(grad * self.excess > 0.0, 0.0, grad)
        th = self.theta_hat
        if not self._before:
            nu = self._c * (xi * th).sum(axis=(-2, -1))
        th *= self._decay
        th += grad[..., None, None] * xi
        if self._before:
            nu = self._c * (xi * th).sum(axis=(-2, -1))
        return nu

    def basis_energy(self) -> float:
        """Return |xi(0)|^2, the squared norm of the fuzzy basis at z = 0 (-)."""
        xi0 = fuzzy_basis(np.zeros(2), self._centers, self._sigma)
        return float((xi0 * xi0).sum())

    def small_signal(self) -> SmallSignal:
        """Linearize the AFSMC at rest, theta_hat = 0, for :mod:`hover_afsmc.core.linear`.

        At theta_hat = 0 the output nu = c xi(z) . theta_hat has the differential
        c xi(0) . d theta_hat: only w = xi(0) . theta_hat reaches the output, and by (32)

            w_k = (1 - dt eta tau) w_(k-1) + dt eta |xi(0)|^2 (sdot_k + k s_k / gamma^2).

        The state per axis is [w, s_(k-1), sdot_(k-1)], in blocks of 3 axes.  The
        components of theta_hat orthogonal to xi(0) decay at 1 - dt eta tau and never
        reach the output.  It is the equilibrium of healthy and loss-of-effectiveness
        runs; a lock-in-place at a nonzero force moves the equilibrium away from it.

        Returns
        -------
        A (9, 9), B (9, 6), C (3, 9), D (3, 6) : ndarray
            See :meth:`Controller.small_signal`.

        """
        n0 = self.basis_energy()
        a, r, idt = self._filter, self._rate, self._inv_dt
        eye = np.eye(3)
        k_e, k_de = np.diag(self._k_e), np.diag(self._k_de)
        sd_s = a * idt                       # d sdot_k / d s_k
        g_w = n0 * r
        A = np.zeros((9, 9))
        B = np.zeros((9, 6))
        A[0:3, 0:3] = self._decay * eye
        A[0:3, 3:6] = -g_w * sd_s * eye
        A[0:3, 6:9] = g_w * (1.0 - a) * eye
        A[6:9, 3:6] = -sd_s * eye
        A[6:9, 6:9] = (1.0 - a) * eye
        gain_s = g_w * (sd_s * eye + np.diag(self._kg))
        B[0:3] = np.hstack([gain_s @ k_e, gain_s @ k_de])
        B[3:6] = np.hstack([k_e, k_de])
        B[6:9] = sd_s * B[3:6]
        c = np.diag(self._c)
        if self._before:
            C, D = c @ A[0:3], c @ B[0:3]
        else:
            C = np.hstack([c, np.zeros((3, 6))])
            D = np.zeros((3, 6))
        return A, B, C, D
