"""``plant_sim``: the Hover attitude model stepped at 1 kHz, with the actuator fault injector.

Publishes ``state``, ``applied_thrust``, ``fault_status``, ``loop_stats`` and ``/clock``
(lockstep; in realtime only with ``realtime_clock``); subscribes to ``rotor_command``;
serves ``~/inject_fault`` and ``~/clear_faults``.

``state`` (sensor_msgs/JointState, [roll, pitch, yaw]): position (rad), velocity (rad/s),
effort = the body torques (N m) of the forces applied over the step that led to it.
``applied_thrust`` ([rotor_r, rotor_f, rotor_l, rotor_b]): effort = forces applied over
the step (N) after the fault model, velocity = the matching signed rotor speeds (rad/s),
position empty.  Both are published as bytes from :mod:`hover_afsmc.nodes.cdr` (zero
padding, which every bag reader accepts) and ``rotor_command`` is read raw.

Timing modes (parameter ``timing_mode``):

* ``lockstep``: deterministic.  Step k is published (``/clock`` then ``state``); the plant
  steps only when the ``rotor_command`` stamped with step k has arrived.  If it has not
  come within ``resend_timeout`` (wall s), step k is published again (late joiners and
  lost samples); controllers answer a repeated step with their cached command.
* ``realtime``: the Quanser loop.  A wall-clock timer steps every ``dt`` with the latest
  command held (ZOH).  Commands are counted as fresh (answering the previous state), late
  (older) or missing.  With no command for ``watchdog_timeout`` s, the plant applies the
  safe input (0 N on every rotor: no differential thrust) and says so in ``fault_status``.
  The loop's nodes run at ``realtime_priority`` (SCHED_FIFO) when the system allows it.
  ``/clock`` is off by default: every node is on the wall clock, the reference generator
  is clocked by ``state`` itself, and one message fewer per step is what let the loop
  keep its period on two cores (``bench/bench_realtime.py``).
"""

import collections
import json
import sys
import time

import numpy as np
import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult as Result
from rcl_interfaces.srv import SetParameters
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from hover_afsmc.core.config import ConfigError
from hover_afsmc.core.faults import FAULT_FIELDS, FaultMode, FaultModel, FaultSpecError
from hover_afsmc.core.faults import parse_fault
from hover_afsmc.core.params import ParameterError, PLANT_PRESETS, PlantParams
from hover_afsmc.core.params import require_finite, require_nonnegative, require_positive
from hover_afsmc.core.plant import HoverPlant, rotor_speeds
from hover_afsmc.core.scenario import load_scenario
from hover_afsmc.core.simulator import state_out_of_bounds
from hover_afsmc.nodes.cdr import ClockWriter, JointStateWriter, step_of_ns
from hover_afsmc.nodes.cdr import try_read_joint_state
from hover_afsmc.nodes.common import AXIS_NAMES, check_timing_mode, declare
from hover_afsmc.nodes.common import declare_priority, LOOP_QOS
from hover_afsmc.nodes.common import NodeExit, PUB_QOS
from hover_afsmc.nodes.common import parameter_to_python, ROTOR_NAMES, run_node
from hover_afsmc.nodes.common import stamp_of_step, StartupError, step_index
from hover_afsmc.nodes.common import validating_callback

#: The documented safe input of the command watchdog (N per rotor).
SAFE_INPUT = np.zeros(4)

_PARAMS = {
    # name: (default, read_only, description)
    'plant': ('paper', True, 'plant parameter set: ' + ', '.join(sorted(PLANT_PRESETS))),
    'input_limit': (0.0, True, 'N, per-rotor force limit (13); 0 = none'),
    'signed_drag': (False, True, 'friction -K w|w| instead of the printed -K w^2'),
    'dt': (0.001, True, 's, RK4 step'),
    'timing_mode': ('lockstep', True, 'lockstep or realtime'),
    'scenario': ('', True, 'scenario name or YAML file; sets plant, dt, duration, faults'),
    'watchdog_timeout': (0.05, False, 's without a command before the safe input'),
    'status_period': (1.0, False, 's between steady fault_status messages'),
    'duration': (0.0, True, 's of plant time to run, then exit 0; 0: the scenario '
                            'duration (none: until stopped); < 0: until stopped'),
    'start_delay': (0.5, True, 's to wait after the subscribers are matched (both '
                               'sides of DDS discovery), then step'),
    'wait_for_subscribers': (1, True, 'matched state subscribers (controller, '
                             'recorder, ...) to wait for before the first step'),
    'resend_timeout': (0.2, False, 'lockstep: wall s before step k is published again'),
    'max_record_lag': (500, False, 'lockstep: steps the recorder may lag (its '
                                   'record_progress) before the plant waits; 0 = never wait'),
    'stats_period': (1.0, False, 'realtime: s between loop_stats messages'),
    'realtime_clock': (False, True, 'realtime: publish /clock as well (one more message '
                                    'per step; lockstep always does)'),
}


def _sorted_percentiles(samples, q=(50.0, 99.0)):
    """Sort ``samples`` (zeros if none); return (sorted array, percentiles ``q``).

    The interpolation is NumPy's default (linear); one sort instead of ``np.percentile``'s
    general machinery, which cost most of a millisecond for three small windows.
    """
    a = np.fromiter(samples, dtype=float, count=len(samples)) if samples else np.zeros(1)
    a.sort()
    pos = np.asarray(q) / 100.0 * (a.size - 1)
    lo = np.floor(pos).astype(int)
    hi = np.minimum(lo + 1, a.size - 1)
    return a, a[lo] + (a[hi] - a[lo]) * (pos - lo)


class LoopSamples:
    """Realtime loop samples: tick periods (s), command ages (steps), round trips (s)."""

    def __init__(self, maxlen):
        self.periods = collections.deque(maxlen=maxlen)
        self.ages = collections.deque(maxlen=maxlen)
        self.rtts = collections.deque(maxlen=maxlen)
        self.counts = collections.Counter()

    def summary(self, dt, counts, stepped, steps):
        """Rate, percentiles and fresh share over these samples (``stepped`` ticks)."""
        periods, p_period = _sorted_percentiles(self.periods)
        _, p_age = _sorted_percentiles(self.ages)
        rtts, p_rtt = _sorted_percentiles(self.rtts)
        p_period, p_age, p_rtt = p_period * 1e3, p_age * dt * 1e3, p_rtt * 1e3
        return {
            'steps': steps,
            'achieved_rate_hz': 1.0 / periods.mean() if periods.mean() > 0 else 0.0,
            'period_p50_ms': float(p_period[0]),
            'period_p99_ms': float(p_period[1]),
            'period_max_ms': float(periods[-1] * 1e3),
            'period_jitter_ms': float(periods.std() * 1e3),
            'fresh_share': counts['fresh'] / stepped,
            'late_commands': counts['late'],
            'missing_commands': stepped - counts['fresh'] - counts['late'],
            'watchdog_steps': counts['watchdog_steps'],
            'command_age_p50_ms': float(p_age[0]),
            'command_age_p99_ms': float(p_age[1]),
            'round_trip_p50_ms': float(p_rtt[0]),
            'round_trip_p99_ms': float(p_rtt[1]),
            'round_trip_max_ms': float(rtts[-1] * 1e3),
        }


class PlantSim(Node):
    """The plant node: thin wrapper of :class:`HoverPlant` and :class:`FaultModel`."""

    def __init__(self):
        super().__init__('plant_sim')
        for name, (default, ro, text) in _PARAMS.items():
            declare(self, name, default, ParameterDescriptor(read_only=ro, description=text))
        p = {name: self.get_parameter(name).value for name in _PARAMS}
        self._check_runtime(p)
        self.scenario = None
        faults = ()
        if p['scenario']:
            try:
                self.scenario = load_scenario(p['scenario'])
            except ConfigError as exc:
                raise StartupError(str(exc)) from None
            plant_params = self.scenario.plant
            p['dt'] = self.scenario.sim.dt
            if p['duration'] == 0.0:
                p['duration'] = self.scenario.sim.duration
            faults = self.scenario.faults
        else:
            if p['plant'] not in PLANT_PRESETS:
                raise StartupError(f"parameter 'plant': must be one of "
                                   f'{sorted(PLANT_PRESETS)}, got {p["plant"]!r}')
            base = PLANT_PRESETS[p['plant']].__dict__.copy()
            base.update(input_limit=p['input_limit'], signed_drag=p['signed_drag'])
            try:
                plant_params = PlantParams(**base)
            except ParameterError as exc:
                raise StartupError(f'parameter {exc}') from None
        try:
            self.dt = require_positive('dt', p['dt'])
            require_finite('duration', p['duration'])
            require_nonnegative('start_delay', p['start_delay'])
        except ParameterError as exc:
            raise StartupError(f'parameter {exc}') from None
        self.mode = check_timing_mode(p['timing_mode'])
        self.realtime_priority = declare_priority(self, self.mode)
        self.publish_clock = self.mode == 'lockstep' or p['realtime_clock']
        self.dt_ns = int(round(self.dt * 1e9))
        self.steps = int(round(p['duration'] / self.dt)) if p['duration'] > 0 else 0
        self.duration = p['duration'] if p['duration'] > 0 else None
        self.watchdog_timeout = p['watchdog_timeout']
        self.resend_timeout = p['resend_timeout']
        self.start_delay = p['start_delay']
        self.wait_for_subscribers = p['wait_for_subscribers']
        self.max_record_lag = max(0, int(p['max_record_lag']))
        self.recorded_k = -1
        self._stopping = False
        self._holding = False
        self.plant = HoverPlant(plant_params)
        self.faults = FaultModel()
        for fault in faults:
            self.faults.schedule(fault)
        self.exit_code = NodeExit.OK

        self.k = 0
        self.x = (0.0,) * 6             # floats: the per-step path avoids small-array NumPy
        self.f_prev = np.zeros(4)
        self._applied = None            # (k, forces) of the last step, published after state
        self.started = False
        self.finished = False
        self.last_cmd = np.zeros(4)
        self.last_cmd_k = -1
        self.last_cmd_wall = None
        self.watchdog_active = False
        self.counts = collections.Counter()

        self.pub_state = self.create_publisher(JointState, 'state', PUB_QOS)
        self.pub_applied = self.create_publisher(JointState, 'applied_thrust', PUB_QOS)
        self.pub_status = self.create_publisher(DiagnosticArray, 'fault_status', 10)
        self.pub_stats = self.create_publisher(DiagnosticArray, 'loop_stats', 10)
        self.pub_clock = self.create_publisher(Clock, '/clock', PUB_QOS)
        self.sub_cmd = self.create_subscription(JointState, 'rotor_command', self._on_command,
                                                LOOP_QOS, raw=True)
        self.sub_progress = self.create_subscription(Clock, 'record_progress',
                                                     self._on_progress, LOOP_QOS)
        self.create_service(SetParameters, '~/inject_fault', self._on_inject)
        self.create_service(Trigger, '~/clear_faults', self._on_clear)
        self.add_on_set_parameters_callback(validating_callback(self, self._check_runtime))
        self.add_post_set_parameters_callback(self._apply_runtime)

        # Hot path: preallocated CDR buffers, published as bytes (see nodes/cdr.py).
        self._state_cdr = JointStateWriter(AXIS_NAMES)
        self._applied_cdr = JointStateWriter(ROTOR_NAMES, with_position=False)
        self._clock_cdr = ClockWriter()
        self._status_version = None
        self.create_timer(p['status_period'], self._status_due)
        # Loop timing samples (s or steps), whole run (the last 100 s) and the current
        # loop_stats window.  Percentiles are computed over a window each stats period and
        # over the run once at the end: over the whole history every second, they cost
        # milliseconds that the 1 ms loop does not have.
        self._run = LoopSamples(100000)
        self._window = LoopSamples(None)
        self._sent_wall = np.zeros(1024)     # wall time state k was published, k % 1024
        self._last_tick = None
        if self.mode == 'realtime':
            self.create_timer(p['stats_period'], self._stats_due)
        # Realtime: the 1 Hz messages wait for the next tick and go out right after its
        # state, while the controller computes (see _run_deferred).
        self._deferred = set()
        self._wait_timer = self.create_timer(0.01, self._try_start)
        self._first_seen = None
        self._resend_timer = None
        what = self.scenario.name if self.scenario else f'plant set {p["plant"]}'
        self.get_logger().info(
            f'{what}, {self.mode} mode, dt {self.dt * 1e3:g} ms, '
            f'{"duration %g s" % self.duration if self.duration else "no end"}, '
            f'{len(faults)} scheduled fault(s); waiting for a controller')

    # -- parameters -------------------------------------------------------------------
    def _check_runtime(self, changes):
        """Validate the parameters that may change while running."""
        for name in ('watchdog_timeout', 'status_period', 'resend_timeout', 'stats_period'):
            if name in changes:
                require_positive(name, changes[name])

    def _apply_runtime(self, params):
        """Take validated runtime parameters into use."""
        for prm in params:
            if prm.name == 'watchdog_timeout':
                self.watchdog_timeout = prm.value
            elif prm.name == 'resend_timeout':
                self.resend_timeout = prm.value

    # -- start ------------------------------------------------------------------------
    def _try_start(self):
        """Start stepping once a controller subscribes to state and publishes commands."""
        if self.started:
            return
        # Matched DDS endpoints, not graph entries: a matched reader gets step 0.
        ready = (self.pub_state.get_subscription_count() >= self.wait_for_subscribers
                 and (self.mode == 'realtime' or self.pub_clock.get_subscription_count() >= 1)
                 and self.sub_cmd.get_publisher_count() >= 1)
        if not ready:
            return
        now = time.monotonic()
        if self._first_seen is None:
            self._first_seen = now
        if now - self._first_seen < self.start_delay:
            return
        self.started = True
        self._wait_timer.cancel()
        self.get_logger().info('controller found; stepping')
        self._publish_status()
        if self.mode == 'lockstep':
            self._publish_step()
            self._resend_timer = self.create_timer(self.resend_timeout / 4, self._resend)
            self._last_publish_wall = time.monotonic()
        else:
            self._publish_step()
            self._last_tick = time.perf_counter()
            self.create_timer(self.dt, self._tick)

    # -- publishing -------------------------------------------------------------------
    def _publish_step(self):
        """Publish /clock (if on), then the state of the current step k.

        Clock first, so that a recorder on sim time logs state k at k dt (with the state
        first, its clock still read the previous step).
        """
        stamp = self.k * self.dt_ns
        if self.publish_clock:
            self.pub_clock.publish(self._clock_cdr.serialize(stamp))
        data = self._state_cdr.serialize(stamp, self.x[0::2], self.x[1::2],
                                         self.plant.torques(self.f_prev))
        self._sent_wall[self.k % 1024] = time.perf_counter()
        self.pub_state.publish(data)
        self._last_publish_wall = time.monotonic()
        # applied_thrust of the step that led here, after state: off the loop's critical path.
        self._flush_applied()

    def _flush_applied(self):
        """Publish the applied_thrust of the last step, if not yet published."""
        if self._applied is not None:
            k, f = self._applied
            self._applied = None
            self.pub_applied.publish(self._applied_cdr.serialize(
                k * self.dt_ns, None, rotor_speeds(f, self.plant.params), f))

    def _apply_and_step(self, command):
        """Fault model, RK4 step, applied_thrust; returns False if the plant diverged."""
        f = self.faults.apply(self.plant.saturate(command), self.k * self.dt, self.f_prev,
                              self.dt)
        self._applied = (self.k, f)
        x = self.plant.step_list(self.x, f.tolist(), self.dt)
        self.f_prev = f
        if self.faults.version != self._status_version:
            self._status_due()
        if state_out_of_bounds(x):
            self._flush_applied()
            self._diverged(x)
            return False
        self.x = x
        self.k += 1
        return True

    def _diverged(self, x):
        """Stop stepping, publish why, and exit with the distinct code."""
        self.finished = True
        why = (f'state diverged at t = {self.k * self.dt:.3f} s: '
               f'{np.array2string(np.asarray(x), precision=3)} beyond the bounds '
               '(|angle| <= 1 rad, |rate| <= 20 rad/s) or not finite')
        self.get_logger().error(why)
        self._publish_status(error=why)
        self.exit_code = NodeExit.DIVERGED
        self._stop_soon()

    def _stop_soon(self):
        """Let the last messages leave, then shut down the context."""
        self.create_timer(0.3, lambda: rclpy.try_shutdown(context=self.context))

    def _finish_if_done(self):
        """At the end of the configured duration: log and stop."""
        if self.steps and self.k >= self.steps and not self.finished:
            self.finished = True
            self._flush_applied()
            self.get_logger().info(f'run complete: {self.k} steps, t = {self.k * self.dt:g} s; '
                                   f'{dict(self.counts) or "no late or missing commands"}')
            self.get_logger().info('loop statistics: ' + json.dumps(self.loop_statistics()))
            self._publish_status()
            self._drain_deadline = time.monotonic() + 30.0
            self.create_timer(0.05, self._stop_when_recorded)
            return True
        return False

    def _stop_when_recorded(self):
        """Exit once a recorder has reported the last state, or after 30 s.

        The recorder may lag the loop, and the plant's exit ends the run (its writers go,
        and with them any sample still on its way): it waits until the recorder has
        written the last state published (step k - 1).
        """
        if self._stopping:
            return
        behind = (self.sub_progress.get_publisher_count() > 0
                  and self.recorded_k < self.k - 1)
        if not behind or time.monotonic() > self._drain_deadline:
            self._stopping = True
            # Every reader of the other topics has the last samples too (a writer that goes
            # takes unacknowledged samples with it): applied_thrust and clock had lagged
            # behind state in a recorder by 175 steps.
            for pub in (self.pub_state, self.pub_applied, self.pub_clock):
                pub.wait_for_all_acked(Duration(seconds=5.0))
            self._stop_soon()

    # -- lockstep ---------------------------------------------------------------------
    def _on_command(self, data):
        """Take a rotor command (raw CDR): lockstep steps on it; realtime holds it."""
        msg = try_read_joint_state(data)
        if msg is None or msg[3].size != 4:
            self.counts['malformed_commands'] += 1
            return
        stamp, _, _, cmd = msg
        j = step_of_ns(stamp, self.dt_ns)
        if not np.all(np.isfinite(cmd)):
            self.counts['non_finite_commands'] += 1
            return
        self.last_cmd_wall = time.monotonic()
        if 0 <= self.k - j < 1024:
            self._sample('rtts', time.perf_counter() - self._sent_wall[j % 1024])
        if self.mode == 'realtime':
            if j >= self.last_cmd_k:
                self.last_cmd, self.last_cmd_k = cmd, j
            return
        if not self.started or self.finished:
            return
        if j != self.k:
            self.counts['stale_commands'] += 1
            return
        if self._apply_and_step(cmd) and not self._finish_if_done():
            if self._recorder_behind():
                self._holding = True
                self.counts['record_waits'] += 1
                return
            self._publish_step()

    def _recorder_behind(self):
        """Tell whether a recorder lags more than max_record_lag steps (lockstep flow control).

        A reliable writer drops a sample that leaves its history (1000 deep) before a slow
        reader has it, so a recorder falling behind a fast lockstep loop would lose data.
        The recorder reports the last state it wrote on ``record_progress``.
        """
        return (self.max_record_lag > 0 and self.sub_progress.get_publisher_count() > 0
                and self.k - self.recorded_k > self.max_record_lag)

    def _on_progress(self, msg):
        """Note how far the recorder has written; resume a held lockstep loop."""
        self.recorded_k = max(self.recorded_k, step_index(msg.clock, self.dt_ns))
        if self._holding and not self._recorder_behind():
            self._holding = False
            self._publish_step()

    def _resend(self):
        """Lockstep: publish step k again if its command is overdue."""
        if self.finished:
            return
        if self._holding:
            return
        if time.monotonic() - self._last_publish_wall > self.resend_timeout:
            self.counts['resent_steps'] += 1
            self._publish_step()

    # -- realtime ---------------------------------------------------------------------
    def _tick(self):
        """Realtime: one step on the wall clock with the latest command held."""
        if self.finished:
            return
        now = time.perf_counter()
        self._sample('periods', now - self._last_tick)
        self._last_tick = now
        stale = (self.last_cmd_wall is None
                 or time.monotonic() - self.last_cmd_wall > self.watchdog_timeout)
        if stale != self.watchdog_active:
            self.watchdog_active = stale
            if stale:
                self.get_logger().warning(
                    f'no command for {self.watchdog_timeout * 1e3:g} ms: applying the safe '
                    'input (0 N on every rotor)')
            else:
                self.get_logger().info('commands are back; watchdog released')
            self._publish_status()
        if stale:
            command = SAFE_INPUT
            self._tally('watchdog_steps')
        else:
            command = self.last_cmd
            age = self.k - self.last_cmd_k
            if age == 0:
                self._tally('fresh')
            elif age > 0:
                self._tally('late')
            self._sample('ages', age)
        if self._apply_and_step(command) and not self._finish_if_done():
            self._publish_step()
            if self._deferred:
                self._run_deferred()

    def _sample(self, kind, value):
        """Add a loop sample (periods, ages or rtts) to the run and to the stats window."""
        getattr(self._run, kind).append(value)
        getattr(self._window, kind).append(value)

    def _tally(self, name):
        """Count a tick (fresh, late, watchdog_steps) for the run and the stats window."""
        self.counts[name] += 1
        self._window.counts[name] += 1

    def _status_due(self):
        """Timer or fault change: publish fault_status now (lockstep) or after the next state."""
        if self.mode == 'realtime' and self.started and not self.finished:
            self._deferred.add(self._publish_status)
        else:
            self._publish_status()

    def _stats_due(self):
        """Timer: publish loop_stats after the next state."""
        self._deferred.add(self._publish_stats)

    def _run_deferred(self):
        """Publish the due 1 Hz messages in the idle time after a tick's state.

        Built at a random moment, they (0.2-0.9 ms of Python) delayed ticks and commands:
        about 4 late commands a second, in two fixed phases of the second.
        """
        jobs, self._deferred = self._deferred, set()
        for job in jobs:
            job()

    def loop_statistics(self):
        """Loop statistics of the whole run: rate, period and round-trip percentiles, fresh."""
        return self._run.summary(self.dt, self.counts, max(self.k, 1), self.k)

    def _publish_stats(self):
        """Publish loop_stats (diagnostic_msgs/DiagnosticArray)."""
        if not self.started:
            return
        win = self._window
        stats = win.summary(self.dt, win.counts, max(len(win.periods), 1), self.k)
        stats['fresh_share_run'] = self.counts['fresh'] / max(self.k, 1)
        stats['window_s'] = float(sum(win.periods))
        self._window = LoopSamples(None)
        status = DiagnosticStatus(name='plant_sim: realtime loop', hardware_id='hover')
        status.level = DiagnosticStatus.OK if stats['fresh_share'] > 0.99 else \
            DiagnosticStatus.WARN
        status.message = (f'last {stats["window_s"]:.1f} s: '
                          f'{stats["achieved_rate_hz"]:.1f} Hz, p99 period '
                          f'{stats["period_p99_ms"]:.3f} ms, fresh '
                          f'{stats["fresh_share"] * 100:.2f} %')
        status.values = [KeyValue(key=k, value=f'{v:.6g}' if isinstance(v, float) else str(v))
                         for k, v in stats.items()]
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.pub_stats.publish(arr)

    # -- faults -----------------------------------------------------------------------
    def _on_inject(self, request, response):
        """Service ~/inject_fault: validate all fields, then schedule, or change nothing."""
        names = [prm.name for prm in request.parameters]
        spec = {}
        try:
            dup = sorted({n for n in names if names.count(n) > 1})
            if dup:
                raise FaultSpecError(dup[0], 'given more than once')
            for prm in request.parameters:
                spec[prm.name] = parameter_to_python(prm.value)
                if spec[prm.name] is None and prm.name in FAULT_FIELDS:
                    del spec[prm.name]
            fault = parse_fault(spec, self.plant.params.input_limit, now=self.k * self.dt,
                                duration=self.duration)
        except FaultSpecError as exc:
            reason = f'refused, nothing changed: {exc}'
            self.get_logger().warning(f'inject_fault {spec}: {reason}')
            response.results = [Result(successful=False,
                                       reason=reason if n == exc.field or exc.field not in names
                                       else f'not applied: {exc.field} is invalid')
                                for n in names] or [Result(successful=False, reason=reason)]
            return response
        self.faults.schedule(fault)
        text = f'scheduled {fault.describe()} (plant time now {self.k * self.dt:.3f} s)'
        self.get_logger().info(text)
        response.results = [Result(successful=True, reason=text) for _ in names]
        self._publish_status()
        return response

    def _on_clear(self, request, response):
        """Service ~/clear_faults: every actuator back to normal, pending faults dropped."""
        self.faults.clear()
        response.success = True
        response.message = f'all actuators normal from t = {self.k * self.dt:.3f} s'
        self.get_logger().info(response.message)
        self._publish_status()
        return response

    def _publish_status(self, error=None):
        """Publish fault_status: one status per actuator, the watchdog, any error."""
        st = self.faults.status()
        self._status_version = self.faults.version
        arr = DiagnosticArray()
        stamp_of_step(self.k, self.dt_ns, arr.header.stamp)
        levels = {FaultMode.NONE: DiagnosticStatus.OK,
                  FaultMode.LOSS_OF_EFFECTIVENESS: DiagnosticStatus.WARN,
                  FaultMode.LOCK_IN_PLACE: DiagnosticStatus.ERROR}
        for s, rotor in zip(st, ROTOR_NAMES):
            d = DiagnosticStatus(name=f'plant_sim: actuator u{s["actuator"]} ({rotor})',
                                 hardware_id='hover', level=levels[s['mode']])
            d.message = s['mode'].value
            if s['mode'] is FaultMode.LOSS_OF_EFFECTIVENESS:
                d.message += f' lambda={s["effectiveness"]:g}'
            if s['mode'] is FaultMode.LOCK_IN_PLACE:
                d.message += f' stuck at {s["stuck_at"]:.6g} N'
            if s['since'] is not None:
                d.message += f' since {s["since"]:.3f} s'
            if s['pending_at'] is not None:
                d.message += f'; a fault is scheduled at {s["pending_at"]:.3f} s'
            d.values = [KeyValue(key='mode', value=s['mode'].value),
                        KeyValue(key='effectiveness', value=f'{s["effectiveness"]:.17g}'),
                        KeyValue(key='stuck_at',
                                 value='' if s['stuck_at'] is None else f'{s["stuck_at"]:.17g}'),
                        KeyValue(key='since', value='' if s['since'] is None
                                 else f'{s["since"]:.9g}'),
                        KeyValue(key='pending_at', value='' if s['pending_at'] is None
                                 else f'{s["pending_at"]:.9g}')]
            arr.status.append(d)
        wd = DiagnosticStatus(name='plant_sim: command watchdog', hardware_id='hover')
        if self.watchdog_active and self.started:
            wd.level = DiagnosticStatus.ERROR
            wd.message = (f'no command for more than {self.watchdog_timeout * 1e3:g} ms: '
                          'safe input 0 N on every rotor')
        else:
            wd.level = DiagnosticStatus.OK
            wd.message = 'commands arriving' if self.started else 'waiting for a controller'
        wd.values = [KeyValue(key='active', value=str(bool(self.watchdog_active
                                                           and self.started)).lower())]
        arr.status.append(wd)
        if error:
            arr.status.append(DiagnosticStatus(name='plant_sim: state', hardware_id='hover',
                                               level=DiagnosticStatus.ERROR, message=error))
        self.pub_status.publish(arr)


def main(args=None):
    """Run the plant_sim node."""
    return run_node(PlantSim, args)


if __name__ == '__main__':
    sys.exit(main())
