"""The plant's realtime mode: a wall-clock timer steps every dt with the latest command held.

Each tick is counted: ``fresh`` (the command answered the state published at the last
tick), ``late`` (an older one), ``missing`` (no command yet) or ``watchdog`` (no command for
``watchdog_timeout``: the safe input, 0 N on every rotor, is applied and ``fault_status``
says so; the next command releases it).  The 1 Hz messages (``fault_status``,
``loop_stats``) go out right after a tick's state, while the controller computes: built
at a random moment, they delayed ticks and commands.
"""

import json
import time

import numpy as np

from hover_afsmc.nodes.plant_port import PlantPort
from hover_afsmc.ros.loop_stats import LoopSamples

#: The documented safe input of the command watchdog (N per rotor).
SAFE_INPUT = np.zeros(4)


class RealtimeDriver:
    """Steps the plant on a wall-clock timer; see the module docstring."""

    def __init__(self, plant: PlantPort):
        self.p = plant
        self.run = LoopSamples(100000)          # the whole run (its last 100 s)
        self.window = LoopSamples()             # the current loop_stats window
        self._deferred = {}
        self.last_cmd = SAFE_INPUT
        self.last_cmd_k = -1
        self._last_cmd_wall = None
        self._started_wall = None
        self._sent = np.zeros(1024)             # perf_counter when state k went out, k % 1024
        self._last_tick = None
        self._stats_timer = None

    def start(self) -> None:
        """Publish step 0, then tick every dt."""
        p = self.p
        self._started_wall = time.monotonic()
        p.publish_state()
        self._last_tick = time.perf_counter()
        p.timer(p.loop.dt, self._tick)
        self._stats_timer = p.timer(p.setting('stats_period'), self._stats_due)

    def state_published(self, k: int) -> None:
        """Note when state k went out (for the round trip)."""
        self._sent[k % 1024] = time.perf_counter()

    def on_command(self, j: int, command: np.ndarray) -> None:
        """Hold the newest command; time its round trip."""
        p = self.p
        self._last_cmd_wall = time.monotonic()
        if 0 <= p.loop.k - j < 1024:
            self._sample('rtts', time.perf_counter() - self._sent[j % 1024])
        if j >= self.last_cmd_k:
            self.last_cmd, self.last_cmd_k = command, j

    def _tick(self) -> None:
        """One step on the wall clock with the latest command held."""
        p = self.p
        if not p.running:
            return
        now = time.perf_counter()
        self._sample('periods', now - self._last_tick)
        self._last_tick = now
        # No command yet counts from the start: the controller cannot answer before it.
        since = self._last_cmd_wall if self._last_cmd_wall is not None else self._started_wall
        stale = time.monotonic() - since > p.setting('watchdog_timeout')
        p.set_watchdog(stale)
        if stale:
            command = SAFE_INPUT
            self._tally('watchdog')
        elif self.last_cmd_k < 0:
            command = SAFE_INPUT
            self._tally('missing')
        else:
            command = self.last_cmd
            age = p.loop.k - self.last_cmd_k
            self._tally('fresh' if age == 0 else 'late')
            self._sample('ages', age)
        if p.step(command):
            p.publish_state()
            if self._deferred:
                jobs, self._deferred = self._deferred, {}
                for job in jobs.values():
                    job()

    def _sample(self, kind: str, value: float) -> None:
        getattr(self.run, kind).append(value)
        getattr(self.window, kind).append(value)

    def _tally(self, kind: str) -> None:
        self.run.counts[kind] += 1
        self.window.counts[kind] += 1

    def defer(self, job) -> None:
        """Run ``job`` right after the next tick's state (at once if not stepping)."""
        if self.p.running:
            self._deferred[job.__name__] = job
        else:
            job()

    def _stats_due(self) -> None:
        self.defer(self.publish_stats)

    def publish_stats(self) -> None:
        """Publish loop_stats over the window since the last one."""
        stats = self.window.summary(self.p.loop.dt)
        stats['fresh_share_run'] = self.run.counts['fresh'] / max(self.run.ticks, 1)
        stats['window_s'] = float(sum(self.window.periods))
        stats['step'] = self.p.loop.k
        self.window = LoopSamples()
        self.p.publish_stats(stats)

    def progress(self) -> None:
        """Realtime does not wait for a recorder."""

    def parameters_changed(self, names) -> None:
        """Restart the stats timer on a new stats_period."""
        if 'stats_period' in names and self._stats_timer is not None:
            self.p.cancel_timer(self._stats_timer)
            self._stats_timer = self.p.timer(self.p.setting('stats_period'), self._stats_due)

    def summary(self) -> str:
        """Return the run's loop statistics as JSON."""
        return json.dumps(self.run.summary(self.p.loop.dt))
