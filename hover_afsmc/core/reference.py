"""The square-wave attitude reference of Section 4."""

import math
from typing import List, Optional, Set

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
        """Tabulate the positions at t = k dt for k < n, shape (n, 3), rad (exact same values)."""
        return np.array([self.position(k * dt) for k in range(n)])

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
