"""Actuator faults, (18) and Table 1: normal, loss of effectiveness and lock-in-place.

(18) reads ``u = lambda u_c + sigma (u_bar - lambda u_c)`` per actuator, with u_c the
commanded force.  Table 1: normal (lambda = 1, sigma = 0), loss of effectiveness
(0 < lambda < 1, sigma = 0), lock-in-place (lambda = 0, sigma = 1, stuck at u_bar).

One validation function, :func:`parse_fault`, serves the scenario YAML, the ROS service
and the sweep, so that every entry point refuses the same things with the same words.
"""

from dataclasses import dataclass
import enum
import math
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt


class FaultMode(enum.Enum):
    """Table 1's modes of one actuator."""

    NONE = 'none'
    LOSS_OF_EFFECTIVENESS = 'loss_of_effectiveness'
    LOCK_IN_PLACE = 'lock_in_place'

    @property
    def code(self) -> int:
        """Small integer code used in the vectorized model."""
        return _CODES[self]


_CODES: Dict[FaultMode, int] = {FaultMode.NONE: 0, FaultMode.LOSS_OF_EFFECTIVENESS: 1,
                                FaultMode.LOCK_IN_PLACE: 2}
#: Short names of the fault modes (the sweep's options, a scenario may use them).
SHORT_MODES: Dict[str, FaultMode] = {'loe': FaultMode.LOSS_OF_EFFECTIVENESS,
                                     'lip': FaultMode.LOCK_IN_PLACE}
_ALIASES = {**SHORT_MODES, 'normal': FaultMode.NONE}


class FaultSpecError(ValueError):
    """A fault request is invalid.  ``field`` names the offending field."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f'{field}: {message}')
        self.field: str = field


@dataclass(frozen=True)
class ActuatorFault:
    """One scheduled fault of one actuator.

    Attributes
    ----------
    actuator : int
        1..4, the paper's u1..u4 = [F_r, F_f, F_l, F_b].
    mode : FaultMode
    effectiveness : float
        lambda of (18); 1 unless loss of effectiveness.
    stuck_at : float or None
        u_bar of (18) (N) for lock-in-place; None holds the force applied at the moment
        the fault starts.
    at : float
        Onset, plant time (s).

    """

    actuator: int
    mode: FaultMode
    effectiveness: float = 1.0
    stuck_at: Optional[float] = None
    at: float = 0.0

    def describe(self) -> str:
        """One human line, e.g. ``u2 loss_of_effectiveness lambda=0.5 at 10 s``."""
        extra = ''
        if self.mode is FaultMode.LOSS_OF_EFFECTIVENESS:
            extra = f' lambda={self.effectiveness:g}'
        elif self.mode is FaultMode.LOCK_IN_PLACE:
            extra = (' stuck at the held force' if self.stuck_at is None
                     else f' stuck_at={self.stuck_at:g} N')
        return f'u{self.actuator} {self.mode.value}{extra} at {self.at:g} s'


FAULT_FIELDS: Tuple[str, ...] = ('actuator', 'mode', 'effectiveness', 'stuck_at', 'at', 'after')


def _number(field: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise FaultSpecError(field, f'must be a number (double), got {value!r}')
    v = float(value)
    if not math.isfinite(v):
        raise FaultSpecError(field, f'must be finite, got {value!r}')
    return v


def parse_mode(value: Any) -> FaultMode:
    """Return the :class:`FaultMode` named by ``value`` (also 'loe', 'lip', 'normal')."""
    if isinstance(value, FaultMode):
        return value
    if not isinstance(value, str):
        raise FaultSpecError('mode', f'must be a string, got {value!r}')
    key = value.strip().lower()
    if key in _ALIASES:
        return _ALIASES[key]
    try:
        return FaultMode(key)
    except ValueError:
        allowed = ', '.join(m.value for m in FaultMode)
        raise FaultSpecError('mode', f'unknown mode {value!r}; allowed: {allowed}') from None


def parse_fault(spec: Mapping[str, Any], input_limit: float = 0.0, now: Optional[float] = None,
                duration: Optional[float] = None, limit_mode: str = 'symmetric'
                ) -> ActuatorFault:
    """Validate a fault request and return an :class:`ActuatorFault`.

    Parameters
    ----------
    spec : mapping
        Keys from :data:`FAULT_FIELDS`; ``actuator`` and ``mode`` required,
        ``effectiveness`` required for loss of effectiveness.  The onset is ``at`` (plant
        time, s) or ``after`` (s from ``now``); neither means now.
    input_limit : float
        The largest force a rotor produces (N; the plant's
        :func:`~hover_afsmc.core.rig.rotor_force_limit`); 0 = none.  ``stuck_at`` must lie
        inside.
    limit_mode : {'symmetric', 'one_sided'}
        The plant's reading of (13): ``|F| <= input_limit`` or ``0 <= F <= input_limit``.
    now : float, optional
        Current plant time (s): ``at`` defaults to it and may not lie before it.
    duration : float, optional
        Length of the run (s): ``at`` may not lie beyond it.

    Raises
    ------
    FaultSpecError
        Naming the field and the allowed range.  Nothing is partially applied.

    """
    unknown = sorted(set(spec) - set(FAULT_FIELDS))
    if unknown:
        raise FaultSpecError(unknown[0], f'unknown field; allowed: {", ".join(FAULT_FIELDS)}')
    if 'actuator' not in spec:
        raise FaultSpecError('actuator', 'missing; an integer 1-4 (u1..u4)')
    act = spec['actuator']
    if isinstance(act, bool) or not isinstance(act, (int, np.integer)):
        raise FaultSpecError('actuator', f'must be an integer 1-4, got {act!r}')
    if not 1 <= int(act) <= 4:
        raise FaultSpecError('actuator', f'must be 1-4 (u1..u4), got {act!r}')
    if 'mode' not in spec:
        raise FaultSpecError('mode', 'missing; one of ' + ', '.join(m.value for m in FaultMode))
    mode = parse_mode(spec['mode'])

    lam = 1.0
    if mode is FaultMode.LOSS_OF_EFFECTIVENESS:
        if spec.get('effectiveness') is None:
            raise FaultSpecError('effectiveness',
                                 'required for loss_of_effectiveness; 0 < lambda < 1')
        lam = _number('effectiveness', spec['effectiveness'])
        if not 0.0 < lam < 1.0:
            raise FaultSpecError('effectiveness', f'must satisfy 0 < lambda < 1, got {lam!r}')
    elif spec.get('effectiveness') is not None:
        raise FaultSpecError('effectiveness', f'only applies to loss_of_effectiveness, '
                                              f'not {mode.value}')

    stuck = None
    if spec.get('stuck_at') is not None:
        if mode is not FaultMode.LOCK_IN_PLACE:
            raise FaultSpecError('stuck_at', f'only applies to lock_in_place, not {mode.value}')
        stuck = _number('stuck_at', spec['stuck_at'])
        high = input_limit if input_limit > 0.0 else math.inf
        low = 0.0 if limit_mode == 'one_sided' else -high
        if not low <= stuck <= high:
            raise FaultSpecError('stuck_at', f'must lie within what the rotor produces, '
                                             f'[{low:g}, {high:g}] N, got {stuck!r}')

    if spec.get('at') is not None and spec.get('after') is not None:
        raise FaultSpecError('after', 'give either at (plant time) or after (s from now), '
                                      'not both')
    if spec.get('after') is not None:
        after = _number('after', spec['after'])
        if after < 0.0:
            raise FaultSpecError('after', f'must be >= 0 s, got {after!r}')
        at = (0.0 if now is None else float(now)) + after
    elif spec.get('at') is not None:
        at = _number('at', spec['at'])
        if at < 0.0:
            raise FaultSpecError('at', f'must be >= 0 s, got {at!r}')
        if now is not None and at < now:
            raise FaultSpecError('at', f'lies in the past: plant time is {now:.6f} s, '
                                       f'got {at!r}; use after (s from now) for a time '
                                       'relative to now')
    else:
        at = 0.0 if now is None else float(now)
    if duration is not None and at > duration:
        field = 'after' if spec.get('after') is not None else 'at'
        raise FaultSpecError(field, f'lies beyond the end of the run ({duration:g} s): '
                                    f'onset {at:g} s')
    return ActuatorFault(int(act), mode, lam, stuck, at)


class FaultModel:
    """Per-actuator fault state over a run or a batch of runs; applies (18).

    Parameters
    ----------
    batch_shape : tuple
        ``()`` for one run, ``(B,)`` for a batch.

    Notes
    -----
    Each actuator holds at most one pending and one active fault.  A pending fault turns
    active at the first step whose time is >= its onset.  Lock-in-place without a value
    captures the force applied on the step before (the force held by the ZOH).

    """

    shape: Tuple[int, ...]
    #: Per actuator (``batch_shape + (4,)``): the pending fault's mode code, lambda, stuck
    #: force (NaN: hold) and onset (inf: none); the active mode, lambda, held force, onset.
    pending_mode: npt.NDArray[np.int8]
    pending_lam: npt.NDArray[np.float64]
    pending_stuck: npt.NDArray[np.float64]
    pending_at: npt.NDArray[np.float64]
    mode: npt.NDArray[np.int8]
    lam: npt.NDArray[np.float64]
    held: npt.NDArray[np.float64]
    since: npt.NDArray[np.float64]
    version: int

    def __init__(self, batch_shape: Sequence[int] = ()) -> None:
        shape = tuple(batch_shape) + (4,)
        self.shape = shape
        self.pending_mode = np.zeros(shape, dtype=np.int8)
        self.pending_lam = np.ones(shape)
        self.pending_stuck = np.full(shape, np.nan)
        self.pending_at = np.full(shape, np.inf)
        self.mode = np.zeros(shape, dtype=np.int8)
        self.lam = np.ones(shape)
        self.held = np.zeros(shape)
        self.since = np.full(shape, np.nan)
        self._any_active = False
        self._next_at = math.inf       # the earliest pending onset (s); inf: none pending
        #: What apply multiplies the force by (lambda under loss of effectiveness, else 1)
        #: and where it holds it (lock-in-place): made when a fault turns active.
        self._gain = np.ones(shape)
        self._locked = np.zeros(shape, dtype=bool)
        #: Incremented on every change of the fault state (for change notifications).
        self.version = getattr(self, 'version', -1) + 1

    def schedule(self, fault: ActuatorFault, index: Sequence[int] = ()) -> None:
        """Schedule an :class:`ActuatorFault` (replacing a pending one on that actuator)."""
        j = tuple(index) + (fault.actuator - 1,)
        self.pending_mode[j] = fault.mode.code
        self.pending_lam[j] = fault.effectiveness
        self.pending_stuck[j] = np.nan if fault.stuck_at is None else fault.stuck_at
        self.pending_at[j] = fault.at
        self._next_at = float(self.pending_at.min())
        self.version += 1

    def schedule_arrays(self, actuator: npt.ArrayLike, mode: npt.ArrayLike, lam: npt.ArrayLike,
                        stuck: npt.ArrayLike, at: npt.ArrayLike) -> None:
        """Schedule one fault per batch member: arrays of shape (B,); actuator 1..4."""
        rows = np.arange(self.shape[0])
        cols = np.asarray(actuator) - 1
        self.pending_mode[rows, cols] = mode
        self.pending_lam[rows, cols] = lam
        self.pending_stuck[rows, cols] = stuck
        self.pending_at[rows, cols] = at
        self._next_at = float(self.pending_at.min())
        self.version += 1

    def clear(self) -> None:
        """Return every actuator to normal now and drop pending faults."""
        self.__init__(self.shape[:-1])  # type: ignore[misc]  # re-initialized in place

    def apply(self, u: npt.NDArray[np.float64], t: float, previous: npt.ArrayLike,
              dt: float = 1e-3) -> npt.NDArray[np.float64]:
        """Compute the forces the actuators actually produce, (18).

        Parameters
        ----------
        u : ndarray, shape (..., 4)
            Commanded forces (N), after the input limit.
        t : float
            Start time of the step (s).
        previous : ndarray, shape (..., 4)
            Forces applied over the previous step (N), for hold-last lock-in-place.
        dt : float
            Step (s); onsets within dt*1e-6 below t count as due (float tolerance).

        Returns
        -------
        ndarray, shape (..., 4)

        """
        active, gain, locked, held = self.effect(t, previous, dt)
        if not active:
            return u
        # 1 u is u to the bit: one product and one choice per step.
        return np.where(locked, held, gain * u)

    def effect(self, t: float, previous: npt.ArrayLike, dt: float = 1e-3
               ) -> Tuple[bool, npt.NDArray[np.float64], npt.NDArray[np.bool_],
                          npt.NDArray[np.float64]]:
        """Return what (18) does over the step at t: (any active, gain, locked, held).

        The faults due at t turn active first.  :meth:`apply` is
        ``where(locked, held, gain * u)`` where any is active, else ``u``; one run's
        compiled plant step applies it on floats.  The parameters are :meth:`apply`'s.
        """
        if self._next_at <= t + dt * 1e-6:
            self._turn_due(t, previous, dt)
        return self._any_active, self._gain, self._locked, self.held

    def _turn_due(self, t: float, previous: npt.ArrayLike, dt: float) -> None:
        """Make active the faults whose onset is due at t."""
        due = self.pending_at <= t + dt * 1e-6
        if due.any():
            hold = np.where(np.isnan(self.pending_stuck), previous, self.pending_stuck)
            self.mode = np.where(due, self.pending_mode, self.mode)
            self.lam = np.where(due, self.pending_lam, self.lam)
            self.held = np.where(due, hold, self.held)
            self.since = np.where(due, self.pending_at, self.since)
            self.pending_at = np.where(due, np.inf, self.pending_at)
            self._next_at = float(self.pending_at.min())
            self._any_active = bool((self.mode != 0).any())
            self._gain = np.where(self.mode == 1, self.lam, 1.0)
            self._locked = self.mode == 2
            self.version += 1

    def status(self, index: Sequence[int] = ()) -> List[Dict[str, Any]]:
        """Per actuator (1..4): dict of mode, effectiveness, stuck force and onset."""
        out: List[Dict[str, Any]] = []
        modes = list(FaultMode)
        for a in range(4):
            j = tuple(index) + (a,)
            mode = modes[int(self.mode[j])]
            out.append({
                'actuator': a + 1,
                'mode': mode,
                'effectiveness': float(self.lam[j]) if mode is not FaultMode.LOCK_IN_PLACE
                else 0.0,
                'stuck_at': float(self.held[j]) if mode is FaultMode.LOCK_IN_PLACE else None,
                'since': float(self.since[j]) if mode is not FaultMode.NONE else None,
                'pending_at': float(self.pending_at[j])
                if np.isfinite(self.pending_at[j]) else None,
            })
        return out
