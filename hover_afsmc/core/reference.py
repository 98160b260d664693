"""The square-wave attitude reference of Section 4, and the bench's rate limit on it.

On the hardware rig the desired angles pass through Quanser's command rate limit
(``CMD_RATE_LIMIT``, 60 deg/s, ``setup_lab_hover.m``) before the controller:
:func:`rate_limit` is that stage, :func:`reference_table` the table a run follows (the
offline simulator's), and :class:`LimitedWave` the same samples in order for the
``reference_generator`` node, so that the ``reference`` topic carries what the controller
follows and equals the offline table to the last bit.
"""

import math
from typing import List, Optional, Sequence, Set

import numpy as np
import numpy.typing as npt

from hover_afsmc.core.params import ReferenceParams


class SquareWave:
    """Square waves per axis [roll, pitch, yaw].

    Each axis is ``offset + amplitude * sign(sin(2 pi (t - phase) / period))``, with the
    value at an edge taken from the half-period that starts there, so the wave is +A on
    ``[phase, phase + T/2)``.  Its derivative is zero except at the edges (impulses, not
    represented): the reference velocity and acceleration are reported as 0.
    """

    def __init__(self, params: Optional[ReferenceParams] = None) -> None:
        self.params: ReferenceParams = params if params is not None else ReferenceParams()
        self._amp = [math.radians(a) for a in self.params.amplitude]
        self._off = [math.radians(o) for o in self.params.offset]

    def position(self, t: float) -> npt.NDArray[np.float64]:
        """Desired angles y_d at time t (s), shape (3,), rad."""
        out = np.empty(3)
        p = self.params
        for i in range(3):
            frac = ((t - p.phase[i]) / p.period[i]) % 1.0
            out[i] = self._off[i] + (self._amp[i] if frac < 0.5 else -self._amp[i])
        return out

    def table(self, n: int, dt: float) -> npt.NDArray[np.float64]:
        """Tabulate the positions at t = k dt for k < n, shape (n, 3), rad (exact same values).

        The operations of :meth:`position` on arrays: NumPy's ``%`` is Python's.
        """
        t = np.arange(n) * dt
        p = self.params
        out = np.empty((n, 3))
        for i in range(3):
            frac = ((t - p.phase[i]) / p.period[i]) % 1.0
            out[:, i] = np.where(frac < 0.5, self._off[i] + self._amp[i],
                                 self._off[i] + -self._amp[i])
        return out

    def edges(self, t_end: float) -> List[float]:
        """List the times in [0, t_end] at which any axis with nonzero amplitude steps (s)."""
        p = self.params
        times: Set[float] = set()
        for i in range(3):
            if p.amplitude[i] == 0.0:
                continue
            half = 0.5 * p.period[i]
            k = math.ceil((0.0 - p.phase[i]) / half)
            while p.phase[i] + k * half <= t_end:
                times.add(round(p.phase[i] + k * half, 12))
                k += 1
        return sorted(times)


def rate_limit(table: npt.ArrayLike, rate: float, dt: float,
               start: Optional[Sequence[float]] = None) -> npt.NDArray[np.float64]:
    """Return a reference table after a rate limiter (Simulink's Rate Limiter, discrete).

    ``y_k = y_(k-1) + clip(r_k - y_(k-1), -rate dt, rate dt)``: each sample moves at most
    ``rate dt`` from the one before; a step becomes a ramp of slope ``rate``.

    Parameters
    ----------
    table : array_like, shape (n, 3)
        The desired angles r_k (rad).
    rate : float
        The limit (rad/s); 0 = none (the table itself, a copy).
    dt : float
        The sample period (s).
    start : sequence of 3 floats, optional
        y_(-1), the output before the first sample (rad); default 0: the Hover at rest.

    Returns
    -------
    ndarray, shape (n, 3)
        The limited angles (rad).

    """
    r = np.array(table, dtype=float)
    if rate <= 0.0 or len(r) == 0:
        return r
    step = rate * dt
    out = np.empty_like(r)
    for i in range(r.shape[1]):
        y = float(start[i]) if start is not None else 0.0
        col = out[:, i]
        for k, v in enumerate(r[:, i].tolist()):
            y += min(max(v - y, -step), step)
            col[k] = y
    return out


def reference_table(params: ReferenceParams, n: int, dt: float,
                    rate: float = 0.0) -> npt.NDArray[np.float64]:
    """Return the reference a run follows at t = k dt, k < n, shape (n, 3) (rad).

    The square wave, through :func:`rate_limit` at ``rate`` (rad/s; the rig's
    :attr:`~hover_afsmc.core.rig.RigParams.reference_rate_limit`, 0 on the ideal rig).
    """
    return rate_limit(SquareWave(params).table(n, dt), rate, dt)


class LimitedWave:
    """The samples of :func:`reference_table` one range at a time, for a node.

    Parameters
    ----------
    params : ReferenceParams
    dt : float
        The sample period (s).
    rate : float
        The rate limit (rad/s); 0 = none.
    keep : int
        Samples kept before the newest, for a range asked again (a repeated tick); an
        older one is computed again from step 0.

    """

    def __init__(self, params: ReferenceParams, dt: float, rate: float = 0.0,
                 keep: int = 10_000) -> None:
        self.wave = SquareWave(params)
        self.params = self.wave.params
        self.dt, self.rate, self.keep = dt, rate, keep
        self._first = 0                                  # the step of self._buf[0]
        self._n = 0                                      # samples held
        self._buf: npt.NDArray[np.float64] = np.zeros((2 * keep + 64, 3))

    def samples(self, first: int, end: int) -> npt.NDArray[np.float64]:
        """Return the samples of steps first .. end - 1, shape (end - first, 3) (rad)."""
        if self.rate <= 0.0:
            return np.array([self.wave.position(k * self.dt) for k in range(first, end)])
        if first < self._first:                          # asked again from before the window
            self._first, self._n = 0, 0
        have = self._first + self._n
        if end > have:
            raw = np.array([self.wave.position(k * self.dt) for k in range(have, end)])
            start = self._buf[self._n - 1] if self._n else None
            new = rate_limit(raw, self.rate, self.dt, start)
            # Keep the newest ``keep`` samples before ``first`` and what is asked for.
            drop = max(0, min(first - self._first - self.keep, self._n))
            if self._n - drop + len(new) > len(self._buf):   # keep only what is asked for
                drop = max(0, min(first - self._first, self._n))
            if drop:
                self._buf[:self._n - drop] = self._buf[drop:self._n].copy()
                self._first += drop
                self._n -= drop
            if self._n + len(new) > len(self._buf):      # a range larger than the buffer
                self._buf = np.concatenate([self._buf[:self._n], new])
            else:
                self._buf[self._n:self._n + len(new)] = new
            self._n += len(new)
        return self._buf[first - self._first:end - self._first].copy()
