"""The plant's lockstep mode: step k + 1 only when the command for step k has arrived.

Deterministic: the graph computes exactly what the offline simulator computes.  Flow
control keeps a recorder within ``max_record_lag`` steps (a reliable writer drops samples
that leave its 1000-deep history, so a fast loop would otherwise outrun the recorder).
A command overdue by ``resend_timeout`` makes the plant publish its step again if the
graph changed since (a controller restarted and never saw the step), and a command
overdue by a second (or five resend timeouts) makes it anyway; the recorder writes a
step's messages once.
"""

import collections
import json
import time

import numpy as np

from hover_afsmc.nodes.plant_port import PlantPort


#: s a command may be overdue before its step goes out again even if the graph looks
#: the same.
RESEND_AGAIN = 1.0


class LockstepDriver:
    """Steps the plant on commands; see the module docstring."""

    def __init__(self, plant: PlantPort):
        self.p = plant
        self.counts = collections.Counter()
        self.holding = False
        self._sent = 0.0                   # perf_counter when the current step went out
        self._sent_mono = 0.0
        self._endpoints = None             # matched endpoints when it went out
        self._rtts = collections.deque(maxlen=100000)
        self._warned = 0.0
        self._held_since = 0.0
        self._timer = None

    def align(self) -> None:
        """Step 0 is the time origin as it stands: lockstep time follows the steps."""

    def start(self) -> None:
        """Publish step 0 and watch for overdue commands."""
        self.p.publish_state()
        self._timer = self.p.timer(0.05, self._check_overdue)

    def state_published(self, k: int) -> None:
        """Note when step k went out, and to whom."""
        self._sent = time.perf_counter()
        self._sent_mono = time.monotonic()

    def on_command(self, j: int, command: np.ndarray) -> None:
        """Step on the command for the current step; count any other."""
        p = self.p
        if not p.running:
            return
        if j != p.loop.k:
            self.counts['stale_commands'] += 1
            return
        self._rtts.append(time.perf_counter() - self._sent)
        if p.step(command):
            if self._recorder_behind():
                self.holding = True
                self._held_since = time.monotonic()
                self.counts['record_waits'] += 1
                return
            self._publish()

    def _publish(self) -> None:
        self._endpoints = None
        self.p.publish_state()

    def _recorder_behind(self) -> bool:
        most = self.p.setting('max_record_lag')
        slowest = self.p.slowest_recorder()
        return most > 0 and slowest is not None and slowest[1] > most

    def progress(self) -> None:
        """Resume a held loop when a recorder moved on."""
        if self.holding and not self._recorder_behind():
            self.holding = False
            self._publish()

    def _check_overdue(self) -> None:
        """Publish the step again if its command is overdue and the graph changed, or long.

        Whatever the plant waits for (a command, a recorder), it says for whom and for how
        long, once a second at most.
        """
        p = self.p
        if not p.running:
            return
        now = time.monotonic()
        if self.holding:
            slowest = p.slowest_recorder()
            if slowest is None:          # the recorder left: nothing to wait for
                self.progress()
            elif now - self._held_since > 1.0 and now - self._warned > 1.0:
                self._warned = now
                p.log.warning(f'holding step {p.loop.k} for {now - self._held_since:.1f} s: '
                              f'waiting for {slowest[0]}, {slowest[1]} steps behind '
                              f'(max_record_lag {p.setting("max_record_lag")})')
            return
        late = now - self._sent_mono
        resend = p.setting('resend_timeout')
        if late <= resend:
            if self._endpoints is None:
                self._endpoints = p.endpoints()
            return
        changed = self._endpoints is not None and p.endpoints() != self._endpoints
        # A new reader can match after the step went out again, so a step overdue for long
        # goes out again anyway (a slow controller gets the same step twice and answers
        # it with its cached command; the recorder writes it once).
        if changed or late > max(RESEND_AGAIN, 5 * resend):
            self.counts['resent_steps'] += 1
            p.log.info(f'step {p.loop.k}: no command came for {late:.2f} s'
                       + (' and the graph changed' if changed else '')
                       + '; publishing the step again')
            self._publish()
        elif now - self._warned > 1.0:
            self._warned = now
            who = p.command_sources()
            p.log.warning(f'waiting {late:.1f} s for the command of step {p.loop.k} '
                          + (f'from {", ".join(who)}' if who
                             else ': no node publishes rotor_command'))

    def defer(self, job) -> None:
        """Lockstep has no deadline: publish at once."""
        job()

    def parameters_changed(self, names) -> None:
        """Everything is read live from the plant's parameters."""
        if 'max_record_lag' in names:
            self.progress()

    def summary(self) -> str:
        """Return the run's figures as JSON: steps, round trip, resent steps, waits."""
        rtts = np.array(self._rtts) * 1e3 if self._rtts else np.zeros(1)
        p50, p99 = np.percentile(rtts, [50, 99])
        out = {'steps': self.p.loop.k, 'round_trip_p50_ms': float(p50),
               'round_trip_p99_ms': float(p99), 'round_trip_max_ms': float(rtts.max())}
        for key in ('stale_commands', 'resent_steps', 'record_waits'):
            out[key] = self.counts[key]
        return json.dumps(out)
