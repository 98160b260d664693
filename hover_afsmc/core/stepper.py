"""The plant side of the closed loop, one control period at a time: written once.

Step k (t_k = k dt): the sensors read x_k (:meth:`LoopStepper.measure`: the exact state on
the ideal rig; encoder angles and filtered rates on the hardware one).  The command u_k (N,
or motor volts on the hardware rig; the one of step k - 1 with a computation delay) goes
through the actuators (DAC, amplifier, motor lag, K_f on the hardware rig), the input
limit (13) and the fault model (18) to give the applied forces f_k, and the state moves on
by one RK4 step, x_(k+1) = RK4(x_k, f_k, dt); a state beyond the divergence bounds ends the
run.  The offline
simulator (one run or a batch) and the ``plant_sim`` node run this class, so the lockstep
graph computes what the simulator computes, to the last bit.

:class:`StepClock` is the one conversion between steps and stamps (ns) that every node, the
bag reader and the tests use: step k is stamped ``origin + k dt``.
"""

from typing import Any, Optional, overload, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

from hover_afsmc.core.faults import FaultModel
from hover_afsmc.core.kernels import compiled, ENABLED as KERNELS, inline
from hover_afsmc.core.plant import _step_one, HoverPlant, PlantParams
from hover_afsmc.core.rig import Actuators, RigParams, Sensors

#: Arrays of floats (shapes in the docstrings).
_Floats = npt.NDArray[np.float64]

#: A state is declared diverged when an angle leaves +-ANGLE_BOUND (rad) or a rate leaves
#: +-RATE_BOUND (rad/s): far outside the model's small-angle validity (assumption 3).
ANGLE_BOUND: float = 1.0
RATE_BOUND: float = 20.0


@inline
def beyond_bounds(phi: float, p: float, theta: float, q: float, psi: float,
                  r: float) -> bool:
    """Tell whether one state (rad, rad/s) is non-finite or beyond the divergence bounds.

    Each comparison is False for NaN.  The one test of one run's state: its tuple in
    :func:`out_of_bounds`, a row of the compiled loop.
    """
    return not (abs(phi) <= ANGLE_BOUND and abs(theta) <= ANGLE_BOUND
                and abs(psi) <= ANGLE_BOUND and abs(p) <= RATE_BOUND
                and abs(q) <= RATE_BOUND and abs(r) <= RATE_BOUND)


@compiled
def _plant_step_one(x: Tuple[float, ...], u: _Floats, low: float, high: float, clip: bool,
                    active: bool, gain: _Floats, locked: npt.NDArray[np.bool_], held: _Floats,
                    kp: float, coef: _Floats, signed: bool, dt: float, f: _Floats
                    ) -> Tuple[Tuple[float, ...], bool]:
    """One run's plant side on floats: the limit (13), the faults (18), RK4, the bounds.

    What :meth:`LoopStepper.step` does with NumPy on the ideal rig without a delay, in one
    compiled call: ``u`` (4,) N, the fault model's :meth:`~FaultModel.effect`, the
    plant's K_p and coefficients (11,).  Writes the applied forces into ``f`` (4,) and
    returns the new state (6 floats) and whether it is beyond the bounds.
    """
    for r in range(4):
        v = u[r]
        if clip:
            v = min(max(v, low), high)
        if active:
            v = held[r] if locked[r] else gain[r] * v
        f[r] = v
    nxt = _step_one(x, (f[0], f[1], f[2], f[3]), kp, coef, signed, dt)
    return nxt, beyond_bounds(nxt[0], nxt[1], nxt[2], nxt[3], nxt[4], nxt[5])


@overload
def out_of_bounds(x: Tuple[float, ...]) -> bool: ...   # noqa: E704


@overload
def out_of_bounds(x: npt.ArrayLike) -> Any: ...   # noqa: E704


def out_of_bounds(x: Union[Tuple[float, ...], npt.ArrayLike]) -> Any:
    """Flag a state that is non-finite or beyond the divergence bounds.

    Parameters
    ----------
    x : tuple of 6 floats, or ndarray (..., 6)
        ``[phi, dphi, theta, dtheta, psi, dpsi]`` (rad, rad/s).  A tuple is one run's state
        on the node's per-step path, checked without NumPy.

    Returns
    -------
    bool for a tuple; ndarray of bool, shape (...), for an array.

    """
    if isinstance(x, tuple):
        return beyond_bounds(*x)
    x = np.asarray(x)
    if np.abs(x).max(initial=0.0) <= min(ANGLE_BOUND, RATE_BOUND):   # False for NaN
        return np.zeros(x.shape[:-1], dtype=bool)
    bad = ~np.isfinite(x).all(axis=-1)
    with np.errstate(invalid='ignore'):
        bad |= (np.abs(x[..., 0::2]) > ANGLE_BOUND).any(axis=-1)
        bad |= (np.abs(x[..., 1::2]) > RATE_BOUND).any(axis=-1)
    return bad


class StepClock:
    """Steps and stamps of a loop: step k is stamped ``origin_ns + k dt_ns``.

    Parameters
    ----------
    dt : float
        The step (s).
    origin_ns : int
        The stamp of step 0 (ns): 0 in lockstep (stamps are plant time), the ROS time of
        the first step in realtime.

    """

    def __init__(self, dt: float, origin_ns: int = 0) -> None:
        self.dt: float = float(dt)
        self.dt_ns: int = int(round(self.dt * 1e9))
        self.origin_ns: int = int(origin_ns)

    def stamp_ns(self, k: int) -> int:
        """Return the stamp of step k (ns)."""
        return self.origin_ns + k * self.dt_ns

    def step_of(self, stamp_ns: int) -> int:
        """Return the step of a stamp (ns), rounded to the nearest step."""
        return (stamp_ns - self.origin_ns + self.dt_ns // 2) // self.dt_ns

    def steps_of(self, stamps_ns: npt.ArrayLike) -> npt.NDArray[np.int64]:
        """Return :meth:`step_of` of many stamps (ns), shape (m,)."""
        return (np.asarray(stamps_ns, dtype=np.int64) - self.origin_ns
                + self.dt_ns // 2) // self.dt_ns

    def steps_between(self, earlier_ns: int, later_ns: int) -> int:
        """Return the whole steps from one stamp to another (ns), rounded."""
        return (later_ns - earlier_ns + self.dt_ns // 2) // self.dt_ns

    def time(self, k: int) -> float:
        """Return the plant time of step k (s), as the fault model and the wave take it."""
        return k * self.dt


class LoopStepper:
    """The plant of one run, or of a batch of runs, stepped one control period at a time.

    Parameters
    ----------
    plant : HoverPlant
    faults : FaultModel
        Of the same batch shape.
    dt : float
        The step (s).
    x0 : array_like, shape (6,) or (B, 6), optional
        Initial state (rad, rad/s); zero by default.
    batch_shape : tuple
        ``()`` for one run (its state kept as a tuple of floats, the fast path of a node),
        ``(B,)`` for a batch: a member that diverges is frozen at rest and reported in
        :attr:`diverged_at`; the others go on.
    origin_ns : int
        The stamp of step 0 (:class:`StepClock`).
    rig : RigParams, optional
        The stages between the controller and the model (default: the ideal rig).
    seeds : sequence of int, optional
        The sensor noise seed of each batch row (default: the rig's for every row).

    Attributes
    ----------
    k : int
        The current step: the state is x_k.
    x : tuple of 6 floats, or ndarray (B, 6)
        The state at step k.
    f_prev : ndarray, shape (4,) or (B, 4)
        The forces applied over the step that led to k (N).
    diverged : bool
        One run: the last step left the bounds; :attr:`x` is then still x_k and
        :attr:`x_bad` the state that left them.
    diverged_at : ndarray of int, shape (B,)
        A batch: the first step whose new state was out of bounds, -1 if none.

    """

    def __init__(self, plant: HoverPlant, faults: FaultModel, dt: float,
                 x0: Optional[npt.ArrayLike] = None, batch_shape: Sequence[int] = (),
                 origin_ns: int = 0, rig: Optional[RigParams] = None,
                 seeds: Optional[Sequence[int]] = None) -> None:
        self.plant = plant
        self.faults = faults
        self.dt = float(dt)
        self.clock = StepClock(dt, origin_ns)
        self.batch_shape: Tuple[int, ...] = tuple(batch_shape)
        self.k = 0
        self.diverged = False
        self.x_bad: Optional[Tuple[float, ...]] = None
        start = np.zeros(self.batch_shape + (6,)) if x0 is None else np.array(x0, dtype=float)
        if self.batch_shape:
            self.x: Any = start
        else:
            self.x = tuple(start.tolist())
        self.f_prev: _Floats = np.zeros(self.batch_shape + (4,))
        self.diverged_at = np.full(self.batch_shape, -1, dtype=np.int64)
        self.rig = rig if rig is not None else RigParams()
        hw = self.rig.hardware
        self.actuators = Actuators(self.rig, dt, self.batch_shape) if hw else None
        self.sensors = Sensors(self.rig, dt, self.batch_shape, seeds) if hw else None
        #: The command of the step before, applied now (a computation delay): at rest first
        #: (the bias on the hardware rig).
        self._held: Optional[_Floats] = (
            np.full(self.batch_shape + (4,), self.rig.bias_voltage if hw else 0.0)
            if self.rig.compute_delay else None)
        #: The yaw bearing's friction (hardware rig): per step, viscous decay, then Coulomb.
        self._yaw: Optional[Tuple[Any, float]] = None
        if hw and (self.rig.yaw_viscous > 0.0 or self.rig.yaw_coulomb > 0.0):
            sets = getattr(plant.params, 'sets', None) or [plant.params]
            j_psi: Any = np.array([p.J_psi for p in sets])
            j_psi = j_psi if self.batch_shape else float(j_psi[0])
            self._yaw = (np.exp(-self.rig.yaw_viscous * self.dt / j_psi),
                         self.rig.yaw_coulomb * self.dt / j_psi)
        self._measured: Tuple[int, Any] = (-1, None)
        #: One run on the ideal rig without a delay: its plant side in one compiled call.
        self._one: Optional[Tuple[Any, ...]] = None
        params = plant.params
        if (KERNELS and not self.batch_shape and not hw and self._held is None
                and isinstance(params, PlantParams)):
            lim = plant.limit
            kp, coef, signed = plant.one_run_constants()
            # The coefficients as an array: a tuple costs the kernel's call more to type.
            self._one = (float(lim.low), float(lim.high), bool(lim.active), kp,
                         np.array(coef, dtype=float), signed)
            # Load (or compile) the kernel now, on the fault model's types at rest: a node
            # builds this before its loop's clock starts, so its first step does not stall.
            limits, constants = self._one[:3], self._one[3:]
            _plant_step_one(self.x, np.zeros(4), *limits, False, np.ones(4),
                            np.zeros(4, dtype=bool), np.zeros(4), *constants, self.dt,
                            np.empty(4))

    def measure(self) -> Any:
        """Return what the sensors give of x_k: the state itself on the ideal rig.

        The hardware rig's encoder angles and rate estimates (ndarray (6,) or (B, 6)) move
        on once per step: a step read twice (a node publishing it again) reads the same.
        """
        if self.sensors is None:
            return self.x
        if self._measured[0] != self.k:
            self._measured = (self.k, self.sensors.measure(self.x, self.k))
        return self._measured[1]

    def _applied(self, u: npt.ArrayLike) -> _Floats:
        """Return the forces applied over step k for the command u_k (N): (13), then (18)."""
        if self._held is not None:
            u, self._held = self._held, np.array(u, dtype=float)
        if self.actuators is not None:
            u = self.actuators.forces(u)
        return self.faults.apply(self.plant.saturate(u), self.clock.time(self.k), self.f_prev,
                                 self.dt)

    def step(self, u: npt.ArrayLike) -> _Floats:
        """Apply the command of step k and move on to k + 1; return the applied forces.

        Parameters
        ----------
        u : ndarray, shape (4,) or (B, 4)
            The command: rotor forces (N) on the ideal rig, motor voltages (V) on the
            hardware one; before the limits and the faults.

        Returns
        -------
        ndarray, shape (4,) or (B, 4)
            The forces applied over the step (N).  One run that left the bounds stays at
            step k with :attr:`diverged` set.

        """
        if self.batch_shape:
            f = self._applied(u)
            with np.errstate(all='ignore'):
                x = self.plant.step(self.x, f, self.dt, check=False)
            if self._yaw is not None:
                x[..., 5] = self._bearing(x[..., 5])
            bad = out_of_bounds(x)
            if bad.any():
                self.diverged_at[bad & (self.diverged_at < 0)] = self.k
                x[bad] = 0.0
            self.x, self.f_prev = x, f
            self.k += 1
            return f
        if self._one is not None:       # ideal rig, no delay: one compiled call
            low, high, clip, kp, coef, signed = self._one
            active, gain, locked, held = self.faults.effect(self.clock.time(self.k),
                                                            self.f_prev, self.dt)
            f = np.empty(4)
            nxt, beyond = _plant_step_one(self.x, np.asarray(u, dtype=float), low, high,
                                          clip, active, gain, locked, held, kp, coef,
                                          signed, self.dt, f)
        else:
            f = self._applied(u)
            nxt = self.plant.step_list(self.x, f.tolist(), self.dt)
            if self._yaw is not None:
                nxt = nxt[:5] + (float(self._bearing(nxt[5])),)
            beyond = out_of_bounds(nxt)
        self.f_prev = f
        if beyond:
            self.diverged, self.x_bad = True, nxt
            return f
        self.x = nxt
        self.k += 1
        return f

    def _bearing(self, r: Any) -> Any:
        """Return the yaw rate r (rad/s) after the bearing's friction over one step.

        The viscous part decays r exactly, ``exp(-b dt / J_psi)``; the Coulomb part takes
        ``tau_c dt / J_psi`` off its size and stops the yaw, never turns it back (a
        split step after RK4: friction is discontinuous at rest).
        """
        decay, stop = self._yaw if self._yaw is not None else (1.0, 0.0)
        r = np.asarray(r, dtype=float) * decay
        return np.sign(r) * np.maximum(np.abs(r) - stop, 0.0)

    def state_array(self) -> _Floats:
        """Return the state at step k as an array, shape (6,) or (B, 6)."""
        return np.array(self.x, dtype=float)

    def why_diverged(self) -> str:
        """Return one line on a run that left the bounds (after :attr:`diverged`)."""
        x = self.x_bad if self.x_bad is not None else self.x
        return (f'state diverged at t = {self.clock.time(self.k):.3f} s: '
                f'{np.array2string(np.asarray(x), precision=3)} beyond the bounds '
                f'(|angle| <= {ANGLE_BOUND:g} rad, |rate| <= {RATE_BOUND:g} rad/s) or not '
                'finite')
