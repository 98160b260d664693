"""The plant's realtime mode: the plant keeps wall time, stepping with the latest command held.

Step k is the plant at wall (ROS) time ``origin + k dt``, always.  A wall-clock timer wakes
the plant twice a step; at a wake-up, :class:`WallSchedule` says how many steps the time
that passed owes the plant: none (the step is not due yet), one (a tick on time), or more
when ticks were missed (the process did not run: a stall, a busy machine).  The plant
integrates all of them with the command it holds, as a physical plant does while its
controller is late, publishing each state as it goes (late), up to the state of now; such
a tick is an *overrun*, counted with its length (``overruns``, ``overrun_steps``,
``overrun_max_ms`` and ``overrun_at`` in ``loop_stats``, which names the caught-up steps).

Each tick is counted: ``fresh`` (the command answered the state published at the last
tick), ``late`` (an older one), ``missing`` (no command yet) or ``watchdog`` (a state has
waited ``watchdog_timeout`` for any command: the safe input, 0 N on every rotor, is
applied and ``fault_status`` says so; the next command releases it).  The watchdog times
the controller, not the plant: while the plant itself does not run, no state waits.  The
1 Hz messages (``fault_status``, ``loop_stats``) go out right after a tick's state, while
the controller computes: built at a random moment, they delayed ticks and commands.
"""

import json
import time
from typing import Any, Callable

import numpy as np

from hover_afsmc.core.stepper import StepClock
from hover_afsmc.nodes.plant_port import PlantPort
from hover_afsmc.ros.loop_stats import LoopSamples

#: The documented safe input of the command watchdog (N per rotor).
SAFE_INPUT = np.zeros(4)


class WallSchedule:
    """Which step the plant must be at, at a wall time: the one whose time has come.

    Parameters
    ----------
    clock : StepClock
        The loop's stamps: step k is due at ``clock.stamp_ns(k)`` (ns of ROS time).
    early_ns : int
        A wake-up this much before a step's time still counts for that step (ns).

    """

    def __init__(self, clock: StepClock, early_ns: int = 100_000) -> None:
        self.clock = clock
        self.early_ns = int(early_ns)

    def align(self, now_ns: int) -> int:
        """Put step 0 at the next multiple of dt of ``now_ns``; return that origin (ns)."""
        dt_ns = self.clock.dt_ns
        self.clock.origin_ns = -(-now_ns // dt_ns) * dt_ns
        return self.clock.origin_ns

    def owed(self, k: int, now_ns: int) -> int:
        """Return the steps from step k to the step due at ``now_ns`` (0: nothing yet)."""
        due = (now_ns - self.clock.origin_ns + self.early_ns) // self.clock.dt_ns
        return max(0, due - k)


#: Wake-ups per step: with one, the executor's late timer calls put a fifth of the ticks
#: past a step boundary on a loaded machine; with two, a step is late by at most half a
#: period plus the wake-up, and only a process that did not run for a whole step misses
#: one.
WAKES_PER_STEP = 2
#: A catch-up looks again at the clock at most this often before it returns (the time it
#: took may have made the next step due): the executor must get its turn.
CATCH_UP_ROUNDS = 4


class RealtimeDriver:
    """Steps the plant on the wall clock; see the module docstring."""

    def __init__(self, plant: PlantPort):
        self.p = plant
        self.schedule = WallSchedule(plant.loop.clock)
        self.run = LoopSamples(100000)          # the whole run (its last 100 s)
        self.window = LoopSamples()             # the current loop_stats window
        self._deferred: dict = {}
        self.last_cmd = SAFE_INPUT
        self.last_cmd_k = -1
        self._waiting_since = None              # monotonic: the first state not yet answered
        self._stale = False
        self._sent = np.zeros(1024)             # perf_counter when state k went out, k % 1024
        self._last_tick = 0.0
        self._stats_timer = None

    def align(self) -> None:
        """Put step 0 on the dt grid of ROS time: at the next multiple of dt."""
        self.schedule.align(self.p.now_ns())

    def start(self) -> None:
        """Wait for the time of step 0 (under 1 dt), publish it, then wake twice a step."""
        p = self.p
        wait = p.loop.clock.origin_ns - p.now_ns()
        if wait > 0:
            # The first wake-ups then fall on the steps' times.
            time.sleep(wait * 1e-9)
        p.publish_state()
        self._last_tick = time.perf_counter()
        p.timer(p.loop.dt / WAKES_PER_STEP, self._tick)
        self._stats_timer = p.timer(p.setting('stats_period'), self._stats_due)

    def state_published(self, k: int) -> None:
        """Note when state k went out (for the round trip and the watchdog)."""
        self._sent[k % 1024] = time.perf_counter()
        if self._waiting_since is None:
            self._waiting_since = time.monotonic()

    def on_command(self, j: int, command: np.ndarray) -> None:
        """Hold the newest command; time its round trip."""
        p = self.p
        self._waiting_since = None
        if 0 <= p.loop.k - j < 1024:
            self._sample('rtts', time.perf_counter() - self._sent[j % 1024])
        if j >= self.last_cmd_k:
            self.last_cmd, self.last_cmd_k = command, j

    def _tick(self) -> None:
        """Bring the plant to the step of now with the latest command held; publish it."""
        p = self.p
        if not p.running:
            return
        k = p.loop.k
        now_ns = p.now_ns()
        owed = self.schedule.owed(k, now_ns)
        if owed == 0:
            return                  # early: the tick before took this step
        now = time.perf_counter()
        for samples in (self.run, self.window):
            samples.period(now - self._last_tick)
        self._last_tick = now
        since = self._waiting_since
        if since is not None and owed > 1:
            # The ticks missed are time the plant (or the machine) did not run: a command
            # may be queued behind them, so a state was not waiting then.
            since = self._waiting_since = since + (owed - 1) * p.loop.dt
        stale = since is not None and time.monotonic() - since > p.setting('watchdog_timeout')
        if stale and not self._stale:
            self.run.watchdog_trips += 1
            self.window.watchdog_trips += 1
        self._stale = stale
        p.set_watchdog(stale)
        if stale:
            command = SAFE_INPUT
            self._tally('watchdog')
        elif self.last_cmd_k < 0:
            command = SAFE_INPUT
            self._tally('missing')
        else:
            command = self.last_cmd
            age = k - self.last_cmd_k
            self._tally('fresh' if age == 0 else 'late')
            self._sample('ages', age)
        stepped = 0
        for _ in range(CATCH_UP_ROUNDS):
            # After missed ticks the plant went on meanwhile: every step, then its state
            # (late: the overrun); until the step of now, which a catch-up itself delays.
            for _ in range(owed):
                if not p.step(command):
                    return
                p.publish_state()
            stepped += owed
            owed = self.schedule.owed(p.loop.k, p.now_ns())
            if not owed:
                break
        if stepped > 1:
            for samples in (self.run, self.window):
                samples.overrun(k + 1, stepped - 1)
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

    def defer(self, job: Callable[[], Any]) -> None:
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
        stats['window_s'] = self.window.wall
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
