"""Statistics of the realtime loop: tick periods, overruns, command ages, round trips (no ROS).

The plant keeps two :class:`LoopSamples`: one over the whole run (its last 100 s) and one
over the current ``loop_stats`` window.  Percentiles are computed over a window once per
stats period and over the run once at the end: over the whole history every second they
would cost milliseconds that a 1 ms loop does not have.
"""

import collections
from typing import Any, Dict, Iterable, Optional, Sequence, Tuple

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
        Wall time between ticks (s); :attr:`wall` is their sum over every tick.
    ages : deque of int
        Age of the command applied at a tick (steps; 0 = it answered the last state).
    rtts : deque of float
        Time from publishing state k to receiving the command for k (s).
    counts : Counter
        Ticks by kind: ``fresh``, ``late``, ``missing``, ``watchdog``.
    overruns : deque of (int, int)
        One per tick that came after the time of more than one step: (the first step it
        integrated without a tick of its own, how many).  The tick integrated those steps
        and its own with the held command, each state published late, the last on time.
    caught_up : int
        Steps integrated without a tick of their own (the sum over :attr:`overruns`).

    """

    #: How many overruns a loop_stats window names one by one (it counts them all).
    LISTED = 20

    def __init__(self, maxlen: Optional[int] = None):
        self.periods = collections.deque(maxlen=maxlen)
        self.ages = collections.deque(maxlen=maxlen)
        self.rtts = collections.deque(maxlen=maxlen)
        self.counts: collections.Counter = collections.Counter()
        self.overruns: collections.deque = collections.deque(maxlen=maxlen)
        self.overrun_count = 0
        self.caught_up = 0
        self.longest_overrun = 0
        self.wall = 0.0
        self.watchdog_trips = 0

    def period(self, seconds: float) -> None:
        """Add the wall time from the tick before to this one (s)."""
        self.periods.append(seconds)
        self.wall += seconds

    def overrun(self, first: int, steps: int) -> None:
        """Count a tick that integrated ``steps`` steps from ``first`` without their ticks."""
        self.overruns.append((first, steps))
        self.overrun_count += 1
        self.caught_up += steps
        self.longest_overrun = max(self.longest_overrun, steps)

    @property
    def ticks(self) -> int:
        """Return the number of ticks counted."""
        return sum(self.counts.values())

    def summary(self, dt: float) -> Dict[str, Any]:
        """Rate, percentiles (ms) and shares of commands over these samples.

        ``fresh_share`` is the share of ticks that applied a command answering the state
        published one tick before; ``late`` applied an older one; ``missing`` ticks had
        none yet; ``watchdog`` ticks applied the safe input (``watchdog_trips`` times it
        began).  ``achieved_rate_hz`` is the
        plant's steps per second of wall time (the caught-up ones included: 1000 at
        1 kHz whatever the load), ``tick_rate_hz`` the ticks'; ``overruns`` counts the
        ticks that caught up, ``overrun_steps`` the steps they integrated without a tick,
        ``overrun_max_ms`` the longest (its steps times dt) and ``overrun_at`` names the
        last ones as ``first+steps``.
        """
        periods, p_period = sorted_percentiles(self.periods)
        _, p_age = sorted_percentiles(self.ages)
        rtts, p_rtt = sorted_percentiles(self.rtts)
        ticks = max(self.ticks, 1)
        wall = self.wall
        c = self.counts
        listed = list(self.overruns)[-self.LISTED:]
        return {
            'ticks': self.ticks,
            'achieved_rate_hz': (self.ticks + self.caught_up) / wall if wall > 0 else 0.0,
            'tick_rate_hz': self.ticks / wall if wall > 0 else 0.0,
            'overruns': self.overrun_count,
            'overrun_steps': self.caught_up,
            'overrun_max_ms': self.longest_overrun * dt * 1e3,
            'overrun_at': ' '.join(f'{k}+{n}' for k, n in listed),
            'period_p50_ms': float(p_period[0] * 1e3),
            'period_p99_ms': float(p_period[1] * 1e3),
            'period_max_ms': float(periods[-1] * 1e3),
            'period_jitter_ms': float(periods.std() * 1e3),
            'fresh_share': c['fresh'] / ticks,
            'late_ticks': c['late'],
            'missing_ticks': c['missing'],
            'watchdog_ticks': c['watchdog'],
            'watchdog_trips': self.watchdog_trips,
            'command_age_p50_ms': float(p_age[0] * dt * 1e3),
            'command_age_p99_ms': float(p_age[1] * dt * 1e3),
            'round_trip_p50_ms': float(p_rtt[0] * 1e3),
            'round_trip_p99_ms': float(p_rtt[1] * 1e3),
            'round_trip_max_ms': float(rtts[-1] * 1e3),
        }
