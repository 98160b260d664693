"""The interface every attitude controller implements."""

import abc
import copy
import math
from typing import Any, ClassVar, Generic, List, Optional, Sequence, Tuple, Type, TypeVar

import numpy as np
import numpy.typing as npt

from hover_afsmc.core.allocation import Allocator
from hover_afsmc.core.kernels import inline
from hover_afsmc.core.params import PlantParams, require_positive
from hover_afsmc.core.plant import InputLimit


#: The design-parameter dataclass of a controller (AfsmcParams, LqrParams, LqiParams).
ParamsT = TypeVar('ParamsT')

#: The small-signal model (A, B, C, D) of :meth:`Controller.small_signal`.
SmallSignal = Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64],
                    npt.NDArray[np.float64], npt.NDArray[np.float64]]


def segment_matmul(v: npt.NDArray[np.float64], slices: Sequence[slice],
                   mats: Sequence[npt.NDArray[np.float64]]) -> npt.NDArray[np.float64]:
    """Return ``v[sl] @ m.T`` for each row slice and its matrix, shape (B, n) from (B, k).

    The product each member of a stacked controller would compute on its own rows, with
    the same call on the same rows, so the bits are the member's.
    """
    out = np.empty(v.shape[:-1] + (mats[0].shape[0],))
    for sl, m in zip(slices, mats):
        out[sl] = v[sl] @ m.T
    return out


class StackedAllocator:
    """The allocation (19) of stacked controllers: each row slice by its member's L^-."""

    def __init__(self, allocators: Sequence[Allocator], slices: Sequence[slice]) -> None:
        self.inverse = allocators[0].inverse
        self.slices = list(slices)
        self.L_inv = [a.L_inv for a in allocators]

    def forces(self, nu: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Map to rotor forces u = L^- nu row slice by row slice; (B, 3) -> (B, 4), N."""
        return segment_matmul(np.asarray(nu), self.slices, self.L_inv)


@inline
def allocate_row(nu: npt.NDArray[np.float64], l_inv: npt.NDArray[np.float64], active: bool,
                 one_sided: bool, nu_max: npt.NDArray[np.float64],
                 excess: npt.NDArray[np.float64], u: npt.NDArray[np.float64]) -> None:
    """:meth:`Controller.compute`'s allocation (19) and limit (13) for one run, on floats.

    u (4,) receives L^- nu (l_inv (4, 3)), shifted to be >= 0 under a one-sided limit;
    excess (3,) the part of nu beyond nu_max under an active limit.  The compiled loops'
    allocation: NumPy leaves ``nu @ L_inv.T`` to BLAS, this sums in index order.
    """
    for r in range(4):
        acc = 0.0
        for a in range(3):
            acc += nu[a] * l_inv[r, a]
        u[r] = acc
    if active:
        if one_sided:
            least = min(min(min(u[0], u[1]), min(u[2], u[3])), 0.0)
            for r in range(4):
                u[r] = u[r] - least
        for a in range(3):
            excess[a] = nu[a] - min(max(nu[a], -nu_max[a]), nu_max[a])


class Controller(abc.ABC, Generic[ParamsT]):
    """An attitude controller of the Hover: state and reference in, rotor forces out.

    Parameters
    ----------
    plant_params : PlantParams
        The constants the controller may know (the allocation L of (12) needs C_D/K_p).
    dt : float
        Control period (s); ``compute`` is called once per period.
    params : dataclass, optional
        The controller's own design values; defaults are the paper's.

    Notes
    -----
    Every method accepts an optional leading batch dimension: ``x`` of shape (6,) or
    (B, 6), after ``reset(batch_shape=(B,))``.

    Under a one-sided input limit (13) the allocation adds the least common force that
    makes every rotor force >= 0 (the direction [1, 1, 1, 1] is the null space of L, so
    nu is unchanged).  Under any limit, ``excess`` holds the part of nu beyond the bounds
    that the limit puts on U_phi, U_theta, U_psi, (13) (:meth:`InputLimit.virtual_bounds`;
    exactly 0 inside them), for the anti-windup of the controllers' integrators.  The
    bounds are per axis: a rotor the controller does not know is stuck cannot make them
    look reached.

    """

    #: Name used on the command line, in topics and in YAML.
    name: ClassVar[str] = 'controller'
    #: The frozen dataclass of its design values, each field declared with
    #: :func:`~hover_afsmc.core.params.param` (default, description, unit, range): they
    #: become the ROS parameters of its node, a scenario's section and a campaign's keys.
    params_class: ClassVar[Type[Any]]

    def __init__(self, plant_params: PlantParams, dt: float,
                 params: Optional[ParamsT] = None) -> None:
        self.plant_params: PlantParams = plant_params
        self.dt: float = require_positive('dt', dt)
        self.params: ParamsT = params if params is not None else self.default_params()
        self.allocator: Allocator = Allocator(plant_params)
        self.limit: InputLimit = InputLimit(plant_params)
        self._nu_max = self.limit.virtual_bounds(plant_params.yaw_ratio)
        self.batch_shape: Tuple[int, ...] = ()
        #: The row slice of each stacked member (:meth:`stack`); None for one controller.
        self.segments: Optional[List[slice]] = None
        self.reset()

    def use_inverse(self, method: str) -> None:
        """Allocate with the inverse of (19) computed by ``method`` (allocation.INVERSES).

        The design (an LQR's or LQI's gain) is kept; only u = L^- nu of each period changes.
        """
        self.allocator = Allocator(self.plant_params, method)

    @classmethod
    def default_params(cls) -> ParamsT:
        """Return the default design values (``params_class()``)."""
        return cls.params_class()

    @classmethod
    def stack(cls, members: Sequence['Controller[Any]'], sizes: Sequence[int]
              ) -> Optional['Controller[Any]']:
        """Return one controller driving the rows of ``members``, or None if it cannot.

        ``members`` are controllers of this class in row order, ``sizes[j]`` batch rows
        each, with their own designs and models (same ``dt``).  The controller returned
        (reset by the caller to ``sum(sizes)`` rows) computes each row's bits as its member
        would, in one call per period instead of one per member.  The base stacks the
        allocation (19) and the bounds of (13) (:meth:`_stack_base`); a class whose law it
        can stack overrides this.  The default, None: the members run one by one.
        """
        return None

    def _stack_base(self, members: Sequence['Controller[Any]'], sizes: Sequence[int]
                    ) -> Optional[Any]:
        """Return a copy of this member with the members' allocation and bounds per row.

        None where the members differ in the kind of input limit (13), which ``compute``
        applies to the whole batch.
        """
        kinds = {(type(m), m.limit.active, bool(np.all(m.limit.one_sided)), m.dt)
                 for m in members}
        if len(kinds) != 1:
            return None
        ends = np.cumsum([0] + list(sizes))
        merged = copy.copy(self)
        merged.segments = [slice(int(a), int(b)) for a, b in zip(ends[:-1], ends[1:])]
        merged.allocator = StackedAllocator([m.allocator for m in members],  # type: ignore
                                            merged.segments)
        merged._nu_max = np.repeat(np.array([m._nu_max for m in members]), sizes, axis=0)
        return merged

    def reset(self, batch_shape: Sequence[int] = ()) -> None:
        """Forget all internal state (adaptation, filters); set the batch shape."""
        self.batch_shape = tuple(batch_shape)
        #: The part of nu beyond the bounds of (13) in the last period, shape (..., 3).
        self.excess: npt.NDArray[np.float64] = np.zeros(self.batch_shape + (3,))

    def compute(self, x: npt.ArrayLike, y_d: npt.ArrayLike, dy_d: npt.ArrayLike
                ) -> npt.NDArray[np.float64]:
        """Compute the rotor forces for one control period.

        Parameters
        ----------
        x : ndarray, shape (..., 6)
            Measured state [phi, dphi, theta, dtheta, psi, dpsi] (rad, rad/s).
        y_d : ndarray, shape (..., 3) or (3,)
            Desired [phi, theta, psi] (rad).
        dy_d : ndarray, shape (..., 3) or (3,)
            Desired rates (rad/s).

        Returns
        -------
        ndarray, shape (..., 4)
            Commanded forces [u1, u2, u3, u4] (N), before any fault.

        Raises
        ------
        ValueError
            If an input is NaN or infinite.

        """
        x, y_d, dy_d = self._checked(x, y_d, dy_d)
        nu = self.virtual_input(x, y_d, dy_d)
        u = self.allocator.forces(nu)
        if self.limit.active:
            if self.limit.one_sided:
                u = u - np.minimum(u.min(axis=-1, keepdims=True), 0.0)
            self.excess = nu - np.clip(nu, -self._nu_max, self._nu_max)
        return u

    def _checked(self, x: npt.ArrayLike, y_d: npt.ArrayLike, dy_d: npt.ArrayLike
                 ) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64],
                            npt.NDArray[np.float64]]:
        """Return the inputs of :meth:`compute` as float arrays; raise on a bad one."""
        x = np.asarray(x, dtype=float)
        if x.shape[-1] != 6:
            raise ValueError(f'state must have 6 entries, got shape {x.shape}')
        y_d = np.asarray(y_d, dtype=float)
        dy_d = np.asarray(dy_d, dtype=float)
        # One reduction for all three (any NaN or inf makes the sum non-finite); one run's
        # arrays are summed as floats, which is cheaper than NumPy's reductions.
        total = (sum(x.tolist()) + sum(y_d.tolist()) + sum(dy_d.tolist()) if x.ndim == 1
                 else x.sum() + y_d.sum() + dy_d.sum())
        if not math.isfinite(total):
            raise ValueError(f'{self.name}: state or reference is not finite')
        return x, y_d, dy_d

    def virtual_input(self, x: npt.NDArray[np.float64], y_d: npt.NDArray[np.float64],
                      dy_d: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Compute the virtual input nu = [U_phi, U_theta, U_psi] of (12), shape (..., 3).

        A controller implements this (the base allocates nu and applies the limit) or
        overrides :meth:`compute` itself.
        """
        raise NotImplementedError(f'{self.name}: implement virtual_input or override compute')

    def small_signal(self) -> Optional[SmallSignal]:
        """Return the controller's linearization at rest, one control period per step.

        Returns
        -------
        (A, B, C, D) or None
            ``A`` (n, n), ``B`` (n, 6), ``C`` (3, n), ``D`` (3, 6):
            ``c_(k+1) = A c_k + B err_k``, ``nu_k = C c_k + D err_k`` with
            ``err = [e_phi, e_theta, e_psi, de_phi, de_theta, de_psi]`` of (24) and nu of
            (12).  Exact for the linear controllers; for AFSMC see its docstring.  None
            (the default): no linear model given, so no margins.

        """
        return None

    @staticmethod
    def errors(x: npt.NDArray[np.float64], y_d: npt.NDArray[np.float64],
               dy_d: npt.NDArray[np.float64]
               ) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Compute the tracking errors of (24): (y_d - y, dy_d - dy), each (..., 3)."""
        return y_d - x[..., 0::2], dy_d - x[..., 1::2]
