"""The nonlinear attitude model of the 3-DOF Hover, (11) and (15)-(17), and its RK4 step.

State ``x = [phi, dphi, theta, dtheta, psi, dpsi]`` (rad, rad/s); input
``u = [F_r, F_f, F_l, F_b] = [u1, u2, u3, u4]`` (N).

The arithmetic is written once on scalar components so that the same lines serve a
single run (Python floats, fast) and a batch of runs (NumPy arrays of shape ``(B,)``).
Both paths perform the same IEEE operations in the same order.
"""

import math
from typing import Any, cast, Dict, Iterable, Mapping, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

from hover_afsmc.core.kernels import compiled, ENABLED as KERNELS, inline
from hover_afsmc.core.params import PlantParams

#: A component of the arithmetic below: a float (one run) or an array (B,) (a batch).  Any:
#: the two paths share every line, and mypy cannot type arithmetic on such a union.
_Num = Any
#: The 11 coefficients of (17): a tuple (one run) or an array (a kernel's row).
_Coef = Union[Tuple[_Num, ...], npt.NDArray[np.float64]]

#: The coefficients of (17) in the order the arithmetic below takes them (a tuple).
COEFFICIENTS: Tuple[str, ...] = ('a1', 'a2', 'a3', 'a4', 'a5', 'a6', 'a7', 'a8',
                                 'b1', 'b2', 'b3')


class DivergenceError(FloatingPointError):
    """The state became NaN or infinite."""


def rotor_speeds(u: npt.ArrayLike, params: Union[PlantParams, 'StackedPlantParams']
                 ) -> npt.NDArray[np.float64]:
    """Compute rotor speeds from forces, inverting F = K_p w^2 of (5).

    Parameters
    ----------
    u : ndarray, shape (..., 4)
        Rotor forces [F_r, F_f, F_l, F_b] (N).
    params : PlantParams

    Returns
    -------
    ndarray, shape (..., 4)
        Signed speeds w = sign(F) sqrt(|F| / K_p) (rad/s).  A negative force is read as a
        reversed rotor: the Hover's motors take signed voltages about the operating point.

    """
    u = np.asarray(u, dtype=float)
    if u.ndim == 1:     # one run (a node's per-step path): floats, as step_list computes them
        return np.array([_rotor_speed(f, float(params.K_p)) for f in u.tolist()])
    return np.sign(u) * np.sqrt(np.abs(u) / params.K_p)


def omega_bar(u: npt.ArrayLike, params: Union[PlantParams, 'StackedPlantParams']
              ) -> npt.NDArray[np.float64]:
    """Compute the gyroscopic speed sum of (10), w_l + w_r - w_b - w_f (rad/s), shape (...)."""
    w = rotor_speeds(u, params)
    return w[..., 2] + w[..., 0] - w[..., 3] - w[..., 1]


@inline
def _accel(p: _Num, q: _Num, r: _Num, ob: _Num, u1: _Num, u2: _Num, u3: _Num, u4: _Num,
           c: _Coef, signed: bool) -> Tuple[_Num, _Num, _Num]:
    """Angular accelerations of (11)/(16) from rates p, q, r (rad/s) and inputs (N).

    ``c`` holds the coefficients of (17) in the order of :data:`COEFFICIENTS`.
    """
    if signed:
        dp_sq, dq_sq, dr_sq = p * abs(p), q * abs(q), r * abs(r)
    else:
        dp_sq, dq_sq, dr_sq = p * p, q * q, r * r
    ddphi = (c[0] * q * r + c[1] * dp_sq + c[2] * ob * q
             + c[8] * (u1 - u3))
    ddtheta = (c[3] * p * r + c[4] * dq_sq + c[5] * ob * p
               + c[9] * (u2 - u4))
    ddpsi = (c[6] * p * q + c[7] * dr_sq
             + c[10] * (u1 - u2 + u3 - u4))
    return ddphi, ddtheta, ddpsi


@inline
def _rk4_components(phi: _Num, p: _Num, th: _Num, q: _Num, psi: _Num, r: _Num, ob: _Num,
                    u1: _Num, u2: _Num, u3: _Num, u4: _Num, c: _Coef,
                    signed: bool, dt: float) -> Tuple[_Num, ...]:
    """One classical RK4 step of the 6-state model with the input held (ZOH)."""
    h2 = 0.5 * dt
    a1p, a1q, a1r = _accel(p, q, r, ob, u1, u2, u3, u4, c, signed)
    p2, q2, r2 = p + h2 * a1p, q + h2 * a1q, r + h2 * a1r
    a2p, a2q, a2r = _accel(p2, q2, r2, ob, u1, u2, u3, u4, c, signed)
    p3, q3, r3 = p + h2 * a2p, q + h2 * a2q, r + h2 * a2r
    a3p, a3q, a3r = _accel(p3, q3, r3, ob, u1, u2, u3, u4, c, signed)
    p4, q4, r4 = p + dt * a3p, q + dt * a3q, r + dt * a3r
    a4p, a4q, a4r = _accel(p4, q4, r4, ob, u1, u2, u3, u4, c, signed)
    s = dt / 6.0
    return (
        phi + s * (p + 2.0 * p2 + 2.0 * p3 + p4),
        p + s * (a1p + 2.0 * a2p + 2.0 * a3p + a4p),
        th + s * (q + 2.0 * q2 + 2.0 * q3 + q4),
        q + s * (a1q + 2.0 * a2q + 2.0 * a3q + a4q),
        psi + s * (r + 2.0 * r2 + 2.0 * r3 + r4),
        r + s * (a1r + 2.0 * a2r + 2.0 * a3r + a4r),
    )


@inline
def _rotor_speed(f: float, kp: float) -> float:
    """Return the signed speed of one rotor force, sign(F) sqrt(|F| / K_p) (rad/s)."""
    return math.copysign(math.sqrt(abs(f) / kp), f)


@inline
def _step_one(x: Sequence[float], u: Sequence[float], kp: float, c: _Coef, signed: bool,
              dt: float) -> Tuple[float, ...]:
    """One run's RK4 step on floats: x (6), u (4) -> the 6 components of the new state."""
    ob = (_rotor_speed(u[2], kp) + _rotor_speed(u[0], kp) - _rotor_speed(u[3], kp)
          - _rotor_speed(u[1], kp))
    return _rk4_components(x[0], x[1], x[2], x[3], x[4], x[5], ob, u[0], u[1], u[2], u[3],
                           c, signed, dt)


@compiled
def _step_one_kernel(x: Sequence[float], u: Sequence[float], kp: float,
                     c: Tuple[float, ...], signed: bool, dt: float) -> Tuple[float, ...]:
    """:func:`_step_one` compiled (where the kernels are on): a node's and a run's step."""
    return _step_one(x, u, kp, c, signed, dt)


@compiled
def _step_rows(x: npt.NDArray[np.float64], u: npt.NDArray[np.float64],
               kp: npt.NDArray[np.float64], c: npt.NDArray[np.float64], signed: bool,
               dt: float) -> npt.NDArray[np.float64]:
    """Step a batch row by row, each row as :func:`_step_one` steps one run.

    x (B, 6), u (B, 4), kp (B,), c (B, 11) in the order of :data:`COEFFICIENTS`;
    returns the new states (B, 6).
    """
    out = np.empty_like(x)
    for i in range(x.shape[0]):
        ci = (c[i, 0], c[i, 1], c[i, 2], c[i, 3], c[i, 4], c[i, 5], c[i, 6], c[i, 7],
              c[i, 8], c[i, 9], c[i, 10])
        nxt = _step_one(x[i], u[i], kp[i], ci, signed, dt)
        for j in range(6):
            out[i, j] = nxt[j]
    return out


class StackedPlantParams:
    """Plant parameter sets of a batch, one per row, for :class:`HoverPlant`'s batch path.

    Each field of :class:`PlantParams` becomes an array over the rows, shaped to
    broadcast: shape (B,) against the rates, (B, 1) against the forces (``K_p``,
    ``input_limit``).  Every row performs the operations of a plant with its own set.

    Parameters
    ----------
    sets : sequence of PlantParams
        One per batch row; ``signed_drag`` must agree.

    """

    sets: Tuple[PlantParams, ...]
    signed_drag: bool
    K_p: npt.NDArray[np.float64]
    input_limit: npt.NDArray[np.float64]
    input_limit_mode: npt.NDArray[np.str_]

    def __init__(self, sets: Iterable[PlantParams]) -> None:
        self.sets = tuple(sets)
        drag = {p.signed_drag for p in self.sets}
        if len(drag) != 1:
            raise ValueError('StackedPlantParams: signed_drag must be the same in every row')
        self.signed_drag = drag.pop()
        self.K_p = np.array([p.K_p for p in self.sets])[:, None]
        self.input_limit = np.array([p.input_limit for p in self.sets])[:, None]
        self.input_limit_mode = np.array([p.input_limit_mode for p in self.sets])[:, None]

    def coefficients(self) -> Dict[str, npt.NDArray[np.float64]]:
        """Return the a_1..a_8, b_1..b_3 of (17), each an array (B,)."""
        per = [p.coefficients() for p in self.sets]
        return {k: np.array([c[k] for c in per]) for k in per[0]}


class InputLimit:
    """The per-rotor force bounds of (13).

    (13) bounds U_phi, U_theta by +-K_p w_max^2 and U_psi by +-2 C_D w_max^2: the ranges
    of differences of thrusts 0 <= F_i <= K_p w_max^2.  ``one_sided`` is that reading;
    ``symmetric`` (|F_i| <= limit) reads a rotor as reversible, as the Hover's motors are.

    Parameters
    ----------
    params : PlantParams
        ``input_limit`` (N; 0 = no upper bound) and ``input_limit_mode``.

    """

    #: The bounds (N): floats, or arrays (B, 1) for a :class:`StackedPlantParams`.
    high: Union[float, npt.NDArray[np.float64]]
    low: Union[float, npt.NDArray[np.float64]]
    one_sided: Union[bool, npt.NDArray[np.bool_]]
    active: bool

    def __init__(self, params: Union[PlantParams, StackedPlantParams]) -> None:
        if isinstance(params, StackedPlantParams):     # bounds per row, shape (B, 1)
            self.high = np.where(params.input_limit > 0.0, params.input_limit, math.inf)
            self.one_sided = params.input_limit_mode == 'one_sided'
            self.low = np.where(self.one_sided, 0.0, -self.high)
            self.active = bool(np.any(self.one_sided) or np.isfinite(self.high).any())
            return
        self.high = params.input_limit if params.input_limit > 0.0 else math.inf
        self.one_sided = params.input_limit_mode == 'one_sided'
        self.low = 0.0 if self.one_sided else -self.high
        #: False when nothing is ever clipped (no limit, symmetric).
        self.active = self.one_sided or math.isfinite(self.high)

    def virtual_bounds(self, yaw_ratio: float) -> npt.NDArray[np.float64]:
        """Return the bounds (13) on [U_phi, U_theta, U_psi], shape (3,): |nu_i| <= bound_i.

        One-sided thrust gives (13) itself: K_p w_max^2 on U_phi and U_theta and
        2 C_D w_max^2 = 2 (C_D / K_p) K_p w_max^2 on U_psi; a symmetric limit doubles
        them.  Infinite without an upper limit.
        """
        scale = 1.0 if np.all(self.one_sided) else 2.0
        return np.array([1.0, 1.0, 2.0 * yaw_ratio]) * scale * self.high

    def clip(self, u: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Clip rotor forces (..., 4) to [low, high] (N)."""
        if not self.active:
            return np.asarray(u, dtype=float)
        return np.clip(u, self.low, self.high)


class HoverPlant:
    """The attitude dynamics (15) of the Hover with parameters (43).

    Parameters
    ----------
    params : PlantParams or StackedPlantParams
        Physical constants; see :data:`hover_afsmc.core.params.PLANT_PRESETS`.  A
        :class:`StackedPlantParams` serves the batch path only (:meth:`step` on (B, 6)).

    """

    def __init__(self, params: Union[PlantParams, StackedPlantParams, None] = None) -> None:
        self.params: Union[PlantParams, StackedPlantParams] = (
            params if params is not None else PlantParams())
        self._c: Mapping[str, _Num] = self.params.coefficients()
        #: The coefficients as the arithmetic takes them: floats, or arrays (B,).
        self._coef: Tuple[_Num, ...] = tuple(self._c[k] for k in COEFFICIENTS)
        self._rows: Any = None      # (kp (B,), c (B, 11)) of a batch, made at its first step
        if KERNELS and isinstance(self.params, PlantParams):
            self.step_list((0.0,) * 6, (0.0,) * 4, 1e-3)    # load the kernel before a loop
        self.limit: InputLimit = InputLimit(self.params)
        self.input_limit: Union[float, npt.NDArray[np.float64]] = self.limit.high

    def torques(self, u: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Body torques of the rotor forces, Gamma_f of (8): shape (..., 4) -> (..., 3), N m.

        ``[l (F_r - F_l), l (F_f - F_b), C_D/K_p (F_r - F_f + F_l - F_b)]``.
        """
        u = np.asarray(u, dtype=float)
        p = cast(PlantParams, self.params)      # a StackedPlantParams serves step() only
        if u.ndim == 1:     # one run, on floats (the plant node's per-step path)
            u1, u2, u3, u4 = u.tolist()
            return np.array([p.l * (u1 - u3), p.l * (u2 - u4),
                             p.yaw_ratio * (u1 - u2 + u3 - u4)])
        return np.stack([p.l * (u[..., 0] - u[..., 2]), p.l * (u[..., 1] - u[..., 3]),
                         p.yaw_ratio * (u[..., 0] - u[..., 1] + u[..., 2] - u[..., 3])],
                        axis=-1)

    def saturate(self, u: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Clip rotor forces to the input limit (13), shape (..., 4), N (:class:`InputLimit`)."""
        return self.limit.clip(u)

    def derivative(self, x: npt.ArrayLike, u: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Evaluate the right-hand side f(x) + g(x) u of (15).

        Parameters
        ----------
        x : ndarray, shape (..., 6)
            State (rad, rad/s).
        u : ndarray, shape (..., 4)
            Rotor forces (N).

        Returns
        -------
        ndarray, shape (..., 6)
            dx/dt (rad/s, rad/s^2).

        """
        x = np.asarray(x, dtype=float)
        u = np.asarray(u, dtype=float)
        ob = omega_bar(u, self.params)
        acc = _accel(x[..., 1], x[..., 3], x[..., 5], ob, u[..., 0], u[..., 1], u[..., 2],
                     u[..., 3], self._coef, self.params.signed_drag)
        return np.stack([x[..., 1], acc[0], x[..., 3], acc[1], x[..., 5], acc[2]], axis=-1)

    def input_matrix(self) -> npt.NDArray[np.float64]:
        """Return the constant g(x) of (16), shape (6, 4)."""
        c = self._c
        g = np.zeros((6, 4))
        g[1] = [c['b1'], 0.0, -c['b1'], 0.0]
        g[3] = [0.0, c['b2'], 0.0, -c['b2']]
        g[5] = [c['b3'], -c['b3'], c['b3'], -c['b3']]
        return g

    def linearize_at_rest(self) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Return the analytic Jacobians of (15) at x = 0, u = 0.

        Returns
        -------
        A : ndarray, shape (6, 6)
        B : ndarray, shape (6, 4)

        At rest every product of rates vanishes, so A is the kinematic chain and B = g.

        """
        a = np.zeros((6, 6))
        a[0, 1] = a[2, 3] = a[4, 5] = 1.0
        return a, self.input_matrix()

    def step_list(self, x: Sequence[float], u: Sequence[float], dt: float) -> Tuple[float, ...]:
        """:meth:`step` for one run on plain sequences: x (6 floats), u (4 floats) -> tuple.

        The same operations as the array path, on floats: compiled where the kernels are
        on (:mod:`hover_afsmc.core.kernels`), Python floats elsewhere.  No finiteness check.
        """
        kp, coef, signed = self.one_run_constants()
        return _step_one_kernel(tuple(x), tuple(u), kp, coef, signed, dt)

    def one_run_constants(self) -> Tuple[float, Tuple[float, ...], bool]:
        """Return one run's K_p, coefficients of (17) (11) and signed drag, for the kernels."""
        params = cast(PlantParams, self.params)
        return params.K_p, cast(Tuple[float, ...], self._coef), params.signed_drag

    def _step_batch(self, x: npt.NDArray[np.float64], u: npt.NDArray[np.float64], dt: float
                    ) -> npt.NDArray[np.float64]:
        """:meth:`step` of a batch: the kernel row by row, or the arithmetic on arrays (B,)."""
        if not KERNELS:
            # mypy cannot count the components of x.T and u.T (6 + 4).
            return np.stack(_rk4_components(  # type: ignore[call-arg]
                *x.T, omega_bar(u, self.params), *u.T, self._coef, self.params.signed_drag,
                dt), axis=-1)
        b = x.shape[0]
        if self._rows is None or len(self._rows[0]) != b:
            self._rows = self.row_constants(b)
        return _step_rows(np.ascontiguousarray(x), np.ascontiguousarray(u), self._rows[0],
                          self._rows[1], self.params.signed_drag, dt)

    def row_constants(self, b: int) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Return b rows' K_p (B,) and coefficients of (17) (B, 11), as kernels take them."""
        kp = np.broadcast_to(np.ravel(self.params.K_p), (b,)).astype(float)
        coef = np.column_stack([np.broadcast_to(c, (b,)) for c in self._coef])
        return np.ascontiguousarray(kp), np.ascontiguousarray(coef, dtype=float)

    def step(self, x: npt.ArrayLike, u: npt.ArrayLike, dt: float, check: bool = True
             ) -> npt.NDArray[np.float64]:
        """One RK4 step of length ``dt`` (s) with ``u`` held constant (ZOH).

        Parameters
        ----------
        x : ndarray, shape (6,) or (B, 6)
        u : ndarray, shape (4,) or (B, 4)
            Forces actually applied over the step (N), after faults and limits.
        dt : float
        check : bool
            Raise on a non-finite result (a batch passes False and masks instead).

        Returns
        -------
        ndarray of the shape of ``x``.

        Raises
        ------
        DivergenceError
            If the new state is not finite.

        """
        x = np.asarray(x, dtype=float)
        if x.ndim == 1:
            out = np.array(self.step_list(x.tolist(), np.asarray(u, dtype=float).tolist(), dt))
        else:
            out = self._step_batch(x, np.asarray(u, dtype=float), dt)
        if check and not np.all(np.isfinite(out)):
            raise DivergenceError('plant state is not finite')
        return out
