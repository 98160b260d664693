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

#: s a command may be overdue before its step goes out again even if the graph looks
#: the same.
RESEND_AGAIN = 1.0


class LockstepDriver:
    """Steps the plant on commands; see the module docstring."""

    def __init__(self, plant):
        self.p = plant
        self.counts = collections.Counter()
        self.holding = False
        self._sent = 0.0                   # perf_counter when the current step went out
        self._sent_mono = 0.0
        self._endpoints = None             # matched endpoints when it went out
        self._rtts = collections.deque(maxlen=100000)
        self._warned = 0.0
        self._timer = None

    def ready_to_start(self) -> bool:
        """Tell whether the reference generator (on /clock) listens as well."""
        return self.p.pub_clock.get_subscription_count() >= 1

    def start(self) -> None:
        """Publish step 0 and watch for overdue commands."""
        self.p.publish_step()
        self._timer = self.p.create_timer(0.05, self._check_overdue)

    def _matched(self):
        """Return the loop's endpoints (GIDs): a restarted controller is a new one."""
        p = self.p
        pubs = p.get_publishers_info_by_topic(p.sub_cmd.topic_name)
        subs = p.get_subscriptions_info_by_topic(p.pub_state.topic_name)
        return frozenset(bytes(e.endpoint_gid) for e in list(pubs) + list(subs))

    def state_published(self, k: int) -> None:
        """Note when step k went out, and to whom."""
        self._sent = time.perf_counter()
        self._sent_mono = time.monotonic()

    def on_command(self, j: int, command: np.ndarray) -> None:
        """Step on the command for the current step; count any other."""
        p = self.p
        if not p.started or p.finished:
            return
        if j != p.k:
            self.counts['stale_commands'] += 1
            return
        self._rtts.append(time.perf_counter() - self._sent)
        if p.apply_and_step(command) and not p.finish_if_done():
            if self._recorder_behind():
                self.holding = True
                self.counts['record_waits'] += 1
                return
            self._publish()

    def _publish(self) -> None:
        self._endpoints = None
        self.p.publish_step()

    def _recorder_behind(self) -> bool:
        lag = self.p.params['max_record_lag']
        return lag > 0 and self.p.recorder_lag() > lag

    def progress(self) -> None:
        """Resume a held loop when a recorder moved on."""
        if self.holding and not self._recorder_behind():
            self.holding = False
            self._publish()

    def _check_overdue(self) -> None:
        """Publish the step again if its command is overdue and the graph changed, or long."""
        p = self.p
        if p.finished or self.holding or not p.started:
            return
        now = time.monotonic()
        late = now - self._sent_mono
        if late <= p.params['resend_timeout']:
            if self._endpoints is None:
                self._endpoints = self._matched()
            return
        changed = self._endpoints is not None and self._matched() != self._endpoints
        # A new reader can match after the step went out again, so a step overdue for long
        # goes out again anyway (a slow controller gets the same step twice and answers
        # it with its cached command; the recorder writes it once).
        if changed or late > max(RESEND_AGAIN, 5 * p.params['resend_timeout']):
            self.counts['resent_steps'] += 1
            p.get_logger().info(f'step {p.k}: no command came for {late:.2f} s'
                                + (' and the graph changed' if changed else '')
                                + '; publishing the step again')
            self._publish()
        elif now - self._warned > 5.0:
            self._warned = now
            p.get_logger().warning(f'waiting {late:.1f} s for the command of step {p.k}')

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
        out = {'steps': self.p.k, 'round_trip_p50_ms': float(p50),
               'round_trip_p99_ms': float(p99), 'round_trip_max_ms': float(rtts.max())}
        for key in ('stale_commands', 'resent_steps', 'record_waits'):
            out[key] = self.counts[key]
        return json.dumps(out)
