"""What a recorder received, wrote, dropped and found missing, and when it says so.

A recorder takes messages off its readers and hands them to a
:class:`~hover_afsmc.recording.bag.BagWriter`.  :class:`RecorderCounts` keeps the tally
that a finished bag's metadata and the recorder's last log line give: messages and states
received, written and dropped (received = written + dropped once the bag is finished), and
states missing (never received: gaps in the stamps).  It decides when the recorder logs
its drops (at most once per ``report_period``) and when it keeps its counts in the file
(a :data:`~hover_afsmc.recording.bag.COUNTS_RECORD` metadata record, at most as often,
when they changed), so that a bag recovered after a SIGKILL still tells them; and it sums
up the writer's backlog over the run.  No ROS here.
"""

import collections
import math
from typing import Deque, Dict, Optional, Sequence, Tuple

from hover_afsmc.core.stepper import StepClock
from hover_afsmc.recording.bag import BagWriter

#: How the writer's bounded buffer drops (the bag's custom_data ``drop_rule``).
DROP_RULE = 'newest'
#: Backlog samples kept for the percentiles (an hour at 10 per second).
BACKLOG_SAMPLES = 36000


def _percentile(values: Sequence[float], q: float) -> float:
    """Return the ``q`` percentile (0-100) of sorted ``values``, linear; 0 if empty."""
    if not values:
        return 0.0
    pos = q / 100.0 * (len(values) - 1)
    lo = int(math.floor(pos))
    hi = min(lo + 1, len(values) - 1)
    return values[lo] + (values[hi] - values[lo]) * (pos - lo)


class RecorderCounts:
    """The tally of one recorder's bag.

    Parameters
    ----------
    writer : BagWriter
        The bag; it counts what it wrote and dropped.
    state_topic : str
        The loop's state topic (its states are counted on their own).
    dt_ns : int
        The loop's step: a gap in the state stamps counts as missing states.
    report_period : float
        s between two drop reports, and between two counts kept in the file, at least.

    """

    def __init__(self, writer: BagWriter, state_topic: str, dt_ns: int,
                 report_period: float = 1.0) -> None:
        self.writer = writer
        self.state_topic = state_topic
        self.dt_ns = int(dt_ns)
        self._steps = StepClock(dt_ns * 1e-9)
        self.report_period = float(report_period)
        self.received = 0
        self.received_states = 0
        self.missing_states = 0
        self.repeats = 0
        self.newest_state_ns: Optional[int] = None
        self.first_state_ns: Optional[int] = None
        self._drops_reported = 0
        self._drops_reported_at = -math.inf
        self._kept: Tuple[int, int, int] = (0, 0, 0)
        self._kept_at = -math.inf
        self.backlog_s: Deque[float] = collections.deque(maxlen=BACKLOG_SAMPLES)
        self.backlog_s_max = 0.0
        self.backlog_bytes_max = 0

    def message(self, topic: str) -> None:
        """Count a message taken off a reader (a repeat of a recorded step is not one)."""
        self.received += 1
        if topic == self.state_topic:
            self.received_states += 1

    def state_stamp(self, stamp_ns: int) -> int:
        """Note a state's stamp; return the states missing right before it (0: none)."""
        last, self.newest_state_ns = self.newest_state_ns, stamp_ns
        if last is None:
            self.first_state_ns = stamp_ns
        if last is None or stamp_ns <= last + self.dt_ns * 3 // 2:
            return 0
        gap = self._steps.steps_between(last, stamp_ns) - 1
        self.missing_states += gap
        return gap

    def may_report_progress(self) -> bool:
        """Whether the recorder may say a state is in the bag (``record_progress``).

        Not while more than half of ``max_cache_size`` waits for the disk: a lockstep
        plant, which waits for that report, then waits for the disk instead of the
        recorder dropping what it sends.
        """
        bound = self.writer.max_cache_size
        return not bound or self.writer.pending_bytes <= bound // 2

    def sample_backlog(self) -> Tuple[int, float]:
        """Sample the writer's backlog (bytes, age of the oldest in s) and return it."""
        pending, age = self.writer.backlog()
        self.backlog_s.append(age)
        self.backlog_s_max = max(self.backlog_s_max, age)
        self.backlog_bytes_max = max(self.backlog_bytes_max, pending)
        return pending, age

    def drop_report(self, now: float) -> Optional[str]:
        """Return a line on the drops since the last one, or None.

        At most one per ``report_period`` (``now`` is a monotonic time in s), and only
        when messages were dropped since the last line.
        """
        dropped = self.writer.dropped()
        if dropped == self._drops_reported or now - self._drops_reported_at < \
                self.report_period:
            return None
        new = dropped - self._drops_reported
        self._drops_reported, self._drops_reported_at = dropped, now
        pending, age = self.writer.backlog()
        return (f'the disk is behind: {pending} bytes ({age:.2f} s) wait for it, the bound '
                f'max_cache_size is {self.writer.max_cache_size}: dropped the {new} newest '
                f'message(s) since the last report, {dropped} in all, '
                f'{self.writer.dropped(self.state_topic)} of them states')

    def counts_record(self, now: float) -> Optional[Dict[str, str]]:
        """Return the counts to keep in the file if they changed, or None.

        At most once per ``report_period``; nothing while nothing was dropped, missing
        or repeated (a recovered bag without a record had none of them by its end).
        """
        key = (self.writer.dropped(), self.missing_states, self.repeats)
        if key == self._kept or now - self._kept_at < self.report_period:
            return None
        self._kept, self._kept_at = key, now
        return {'received_messages': str(self.received),
                'dropped_messages': str(self.writer.dropped()),
                'received_states': str(self.received_states),
                'dropped_states': str(self.writer.dropped(self.state_topic)),
                'missing_states': str(self.missing_states),
                'repeated_messages_dropped': str(self.repeats),
                'state_topic': self.state_topic,
                'counted_until_ns': str(self.newest_state_ns or 0)}

    def written_states(self) -> int:
        """Return the states in the file (all taken, once the bag is finished)."""
        return self.writer.written(self.state_topic)

    def backlog_percentiles(self) -> Tuple[float, float, float]:
        """Return the backlog's p50, p99 and max over the run (s)."""
        values = sorted(self.backlog_s)
        return _percentile(values, 50.0), _percentile(values, 99.0), self.backlog_s_max

    def custom_data(self) -> Dict[str, str]:
        """Return the counts for a finished bag's metadata.

        Call it just before finishing, after :meth:`BagWriter.flush_all`: then every
        message taken is in the file and written = received - dropped.
        """
        p50, p99, peak = self.backlog_percentiles()
        compress, write = self.writer.slowest()
        return {'received_messages': str(self.received),
                'written_messages': str(self.writer.written()),
                'dropped_messages': str(self.writer.dropped()),
                'received_states': str(self.received_states),
                'written_states': str(self.written_states()),
                'dropped_states': str(self.writer.dropped(self.state_topic)),
                'missing_states': str(self.missing_states),
                'repeated_messages_dropped': str(self.repeats),
                'state_topic': self.state_topic,
                'drop_rule': DROP_RULE,
                'max_cache_size': str(self.writer.max_cache_size),
                'backlog_p50_s': f'{p50:.4f}', 'backlog_p99_s': f'{p99:.4f}',
                'backlog_max_s': f'{peak:.4f}',
                'backlog_max_bytes': str(self.backlog_bytes_max),
                'slowest_chunk_compress_s': f'{compress:.4f}',
                'slowest_chunk_write_s': f'{write:.4f}'}

    def summary(self) -> str:
        """Return the counts in words: states, messages, the backlog (one line's end)."""
        p50, p99, peak = self.backlog_percentiles()
        _, write = self.writer.slowest()
        # Taken but not in the file: only when the writer failed (the bag is then cut).
        unwritten = self.received - self.writer.written() - self.writer.dropped()
        return (f'states: {self.received_states} received, {self.written_states()} written, '
                f'{self.writer.dropped(self.state_topic)} dropped, {self.missing_states} '
                f'missing; messages: {self.received} received, {self.writer.written()} written, '
                f'{self.writer.dropped()} dropped'
                + (f', {unwritten} not written' if unwritten else '')
                + f'; backlog p50 {p50:.3f} s, p99 {p99:.3f} s, max {peak:.3f} s '
                f'({self.backlog_bytes_max} bytes; max_cache_size {self.writer.max_cache_size}); '
                f'slowest chunk write {write * 1e3:.1f} ms')
