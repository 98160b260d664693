"""Statistics of the realtime loop: tick periods, command ages and round trips (no ROS).

The plant keeps two :class:`LoopSamples`: one over the whole run (its last 100 s) and one
over the current ``loop_stats`` window.  Percentiles are computed over a window once per
stats period and over the run once at the end: over the whole history every second they
would cost milliseconds that a 1 ms loop does not have.
"""

import collections
from typing import Dict, Iterable, Optional, Sequence, Tuple

import numpy as np


def sorted_percentiles(samples: Iterable[float], q: Sequence[float] = (50.0, 99.0)
                       ) -> Tuple[np.ndarray, np.ndarray]:
    """Sort ``samples`` (zeros if none); return (sorted array, percentiles ``q``).

    The interpolation is NumPy's default (linear), from one sort instead of
    ``np.percentile``'s general machinery.
    """
    samples = list(samples)
    a = np.array(samples, dtype=float) if samples else np.zeros(1)
    a.sort()
    pos = np.asarray(q) / 100.0 * (a.size - 1)
    lo = np.floor(pos).astype(int)
    hi = np.minimum(lo + 1, a.size - 1)
    return a, a[lo] + (a[hi] - a[lo]) * (pos - lo)


class LoopSamples:
    """Samples of a realtime loop.

    Attributes
    ----------
    periods : deque of float
        Wall time between ticks (s).
    ages : deque of int
        Age of the command applied at a tick (steps; 0 = it answered the last state).
    rtts : deque of float
        Time from publishing state k to receiving the command for k (s).
    counts : Counter
        Ticks by kind: ``fresh``, ``late``, ``missing``, ``watchdog``.

    """

    def __init__(self, maxlen: Optional[int] = None):
        self.periods = collections.deque(maxlen=maxlen)
        self.ages = collections.deque(maxlen=maxlen)
        self.rtts = collections.deque(maxlen=maxlen)
        self.counts: collections.Counter = collections.Counter()

    @property
    def ticks(self) -> int:
        """Return the number of ticks counted."""
        return sum(self.counts.values())

    def summary(self, dt: float) -> Dict[str, float]:
        """Rate, percentiles (ms) and shares of commands over these samples.

        ``fresh_share`` is the share of ticks that applied a command answering the state
        published one tick before; ``late`` applied an older one; ``missing`` ticks had
        none yet; ``watchdog`` ticks applied the safe input.
        """
        periods, p_period = sorted_percentiles(self.periods)
        _, p_age = sorted_percentiles(self.ages)
        rtts, p_rtt = sorted_percentiles(self.rtts)
        ticks = max(self.ticks, 1)
        mean = float(periods.mean())
        c = self.counts
        return {
            'ticks': self.ticks,
            'achieved_rate_hz': 1.0 / mean if mean > 0 else 0.0,
            'period_p50_ms': float(p_period[0] * 1e3),
            'period_p99_ms': float(p_period[1] * 1e3),
            'period_max_ms': float(periods[-1] * 1e3),
            'period_jitter_ms': float(periods.std() * 1e3),
            'fresh_share': c['fresh'] / ticks,
            'late_ticks': c['late'],
            'missing_ticks': c['missing'],
            'watchdog_ticks': c['watchdog'],
            'command_age_p50_ms': float(p_age[0] * dt * 1e3),
            'command_age_p99_ms': float(p_age[1] * dt * 1e3),
            'round_trip_p50_ms': float(p_rtt[0] * 1e3),
            'round_trip_p99_ms': float(p_rtt[1] * 1e3),
            'round_trip_max_ms': float(rtts[-1] * 1e3),
        }
