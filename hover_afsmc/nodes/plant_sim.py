"""``plant_sim``: the Hover attitude model stepped at 1 kHz, with the actuator fault injector.

Publishes ``state``, ``applied_thrust``, ``fault_status``, ``loop_stats`` (realtime) and
``/clock`` (lockstep; in realtime only with ``realtime_clock``); subscribes to
``rotor_command`` and ``record_progress``; serves ``~/inject_fault`` and
``~/clear_faults``.

``state`` (sensor_msgs/JointState, [roll, pitch, yaw]): position (rad), velocity (rad/s),
effort = the body torques (N m) of the forces applied over the step that led to it.
``applied_thrust`` ([rotor_r, rotor_f, rotor_l, rotor_b]): effort = forces applied over
the step (N) after the fault model, velocity = the matching signed rotor speeds (rad/s).
Both are published as bytes from :mod:`hover_afsmc.recording.cdr`.

Stamps: step k is stamped ``origin + k dt``.  In lockstep the origin is 0, so stamps are
plant time (and ``/clock`` carries it).  In realtime the origin is the ROS time of the
first step, so that stamps and a recorder's log times are on the same clock; the origin
is in ``fault_status`` (key ``time_origin_ns``).

The timing modes live in :mod:`~hover_afsmc.nodes.plant_lockstep` and
:mod:`~hover_afsmc.nodes.plant_realtime`.
"""

import math
import sys
import time
from typing import Optional, Sequence

import numpy as np
from rclpy.duration import Duration
from rclpy.node import Node
from rcl_interfaces.msg import SetParametersResult as Result
from rcl_interfaces.srv import SetParameters
from diagnostic_msgs.msg import DiagnosticArray
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from hover_afsmc.core.config import ConfigError
from hover_afsmc.core.faults import FAULT_FIELDS, FaultModel, FaultSpecError, parse_fault
from hover_afsmc.core.params import ParameterError, PLANT_PRESETS, PlantParams, Range
from hover_afsmc.core.plant import HoverPlant, rotor_speeds
from hover_afsmc.core.scenario import load_scenario
from hover_afsmc.core.simulator import state_out_of_bounds
from hover_afsmc.interfaces import AXIS_NAMES, ROTOR_NAMES, TIMING_MODES
from hover_afsmc.ros import diagnostics
from hover_afsmc.recording.cdr import ClockWriter, JointStateWriter, try_read_joint_state
from hover_afsmc.ros.parameters import declare_params, NodeParam, parameter_to_python
from hover_afsmc.ros.parameters import StartupError, validating_callback
from hover_afsmc.ros.qos import LOOP_QOS, PUB_QOS, SLOW_QOS, STATUS_QOS
from hover_afsmc.ros.runtime import executor_for_mode, NodeExit, run_node, RUNTIME
from hover_afsmc.ros.scheduling import priority_for, priority_param

#: The plant's ROS parameters.  The scenario (if any) sets plant, dt, duration and faults.
PLANT_PARAMS = (
    NodeParam('scenario', '', 'scenario name (config/scenarios) or YAML file; sets the '
                              'plant set, dt, duration and the faults', read_only=True),
    NodeParam('plant', 'paper', 'plant parameter set of (43)', read_only=True,
              choices=tuple(sorted(PLANT_PRESETS))),
    NodeParam('input_limit', 0.0, 'per-rotor force limit, our reading of (13); 0 = none',
              'N', True, Range(0.0, 1000.0)),
    NodeParam('input_limit_mode', 'symmetric', 'how the limit (13) bounds each rotor: '
                                               'symmetric |F| <= input_limit, or one_sided '
                                               '0 <= F <= input_limit (thrust only)',
              read_only=True, choices=('symmetric', 'one_sided')),
    NodeParam('signed_drag', False, 'friction -K w|w| instead of the printed -K w^2 of (11)',
              read_only=True),
    NodeParam('dt', 0.001, 'RK4 step and loop period', 's', True, Range(0.0, 0.1, True)),
    NodeParam('timing_mode', 'lockstep', 'lockstep (deterministic, steps on each command) '
                                         'or realtime (wall-clock timer)', read_only=True,
              choices=TIMING_MODES),
    NodeParam('duration', 0.0, 'plant time to run, then exit 0; 0 = the scenario duration '
                               '(no scenario: until stopped); -1 = until stopped', 's', True,
              Range(-1.0, 1e6)),
    NodeParam('watchdog_timeout', 0.05, 'realtime: without a command for this long, the '
                                        'safe input (0 N) is applied', 's', False,
              Range(0.0, 10.0, True)),
    NodeParam('status_period', 1.0, 'time between steady fault_status messages', 's', False,
              Range(0.0, 3600.0, True)),
    NodeParam('stats_period', 1.0, 'realtime: time between loop_stats messages (and the '
                                   'window they cover)', 's', False, Range(0.0, 3600.0, True)),
    NodeParam('start_delay', 0.5, 'time to wait after the subscribers are matched (both '
                                  'sides of DDS discovery) before the first step', 's', True,
              Range(0.0, 60.0)),
    NodeParam('wait_for_subscribers', 1, 'matched state subscribers (controller, recorder, '
                                         '...) to wait for before the first step', '', True,
              Range(0, 100)),
    NodeParam('resend_timeout', 0.2, 'lockstep: a command overdue this long after a '
                                     'controller restarted makes the plant publish its step '
                                     'again', 's', False, Range(0.0, 60.0, True)),
    NodeParam('max_record_lag', 500, 'lockstep: steps a recorder may lag (its '
                                     'record_progress) before the plant waits; 0 = never '
                                     'wait', 'steps', False, Range(0, 100000)),
    NodeParam('realtime_clock', False, 'realtime: publish /clock as well (lockstep always '
                                       'does)', read_only=True),
    priority_param(80),
)


class PlantSim(Node):
    """The plant node: thin wrapper of :class:`HoverPlant` and :class:`FaultModel`."""

    NODE_NAME = 'plant_sim'

    def __init__(self):
        super().__init__('plant_sim')
        scenario = declare_params(self, PLANT_PARAMS[:1])['scenario']
        self.scenario = None
        fixed = {}
        if scenario:
            try:
                self.scenario = load_scenario(scenario)
            except ConfigError as exc:
                raise StartupError(str(exc)) from None
            sc = self.scenario
            fixed = {'plant': sc.plant_set, 'input_limit': sc.plant.input_limit,
                     'input_limit_mode': sc.plant.input_limit_mode,
                     'signed_drag': sc.plant.signed_drag, 'dt': sc.sim.dt}
        p = declare_params(self, PLANT_PARAMS[1:], fixed)
        p['scenario'] = scenario
        if self.scenario is not None:
            plant_params = self.scenario.plant
            if p['duration'] == 0.0:
                p['duration'] = self.scenario.sim.duration
            faults = self.scenario.faults
        else:
            faults = ()
            base = PLANT_PRESETS[p['plant']].__dict__.copy()
            base.update(input_limit=p['input_limit'], signed_drag=p['signed_drag'],
                        input_limit_mode=p['input_limit_mode'])
            try:
                plant_params = PlantParams(**base)
            except ParameterError as exc:
                raise StartupError(f'parameter {exc}') from None
        self.params = p
        self.mode = p['timing_mode']
        self.realtime_priority = priority_for(p['realtime_priority'], self.mode)
        self.executor_kind = executor_for_mode(self.mode)
        self.dt = p['dt']
        self.dt_ns = int(round(self.dt * 1e9))
        self.steps = int(round(p['duration'] / self.dt)) if p['duration'] > 0 else 0
        self.duration = p['duration'] if p['duration'] > 0 else None
        self.publish_clock = self.mode == 'lockstep' or p['realtime_clock']
        self.plant = HoverPlant(plant_params)
        self.faults = FaultModel()
        for fault in faults:
            self.faults.schedule(fault)

        self.k = 0
        self.x = (0.0,) * 6             # floats: the per-step path avoids small-array NumPy
        self.f_prev = np.zeros(4)
        self._applied = None            # (k, forces) of the last step, published after state
        self.origin_ns = 0              # stamp of step 0; set at the start in realtime
        self.started = False
        self.finished = False
        self.watchdog_active = False
        self.malformed = 0
        self._status_version = None
        self._stopping = False

        self.pub_state = self.create_publisher(JointState, 'state', PUB_QOS)
        self.pub_applied = self.create_publisher(JointState, 'applied_thrust', PUB_QOS)
        self.pub_status = self.create_publisher(DiagnosticArray, 'fault_status', STATUS_QOS)
        self.pub_clock = self.create_publisher(Clock, '/clock', PUB_QOS)
        self.sub_cmd = self.create_subscription(JointState, 'rotor_command', self._on_command,
                                                LOOP_QOS, raw=True)
        self.create_service(SetParameters, '~/inject_fault', self._on_inject)
        self.create_service(Trigger, '~/clear_faults', self._on_clear)
        self.add_on_set_parameters_callback(validating_callback(self, PLANT_PARAMS))
        self.add_post_set_parameters_callback(self._apply_runtime)
        # Hot path: preallocated CDR buffers, published as bytes (see recording/cdr.py).
        self._state_cdr = JointStateWriter(AXIS_NAMES)
        self._applied_cdr = JointStateWriter(ROTOR_NAMES, with_position=False)
        self._clock_cdr = ClockWriter()
        self._status_timer = self.create_timer(p['status_period'], self.status_due)
        self._wait_timer = self.create_timer(0.01, self._try_start)
        self._first_seen = None

        if self.mode == 'lockstep':
            from hover_afsmc.nodes.plant_lockstep import LockstepDriver
            self.driver = LockstepDriver(self)
        else:
            from hover_afsmc.nodes.plant_realtime import RealtimeDriver
            self.driver = RealtimeDriver(self)
        self.recorded_k = -1
        self.sub_progress = self.create_subscription(Clock, 'record_progress',
                                                     self._on_progress, SLOW_QOS)
        # Whether a recorder reports: looked up every 50 ms, not on every step.
        self.has_recorder = False
        self.create_timer(0.05, self._look_for_recorder)
        self._drain_deadline = None
        what = self.scenario.name if self.scenario else f'plant set {p["plant"]}'
        self.get_logger().info(
            f'{what}, {self.mode} mode, dt {self.dt * 1e3:g} ms, '
            f'{"duration %g s" % self.duration if self.duration else "no end"}, '
            f'{len(faults)} scheduled fault(s); waiting for a controller')
        self.publish_status()

    # -- parameters -------------------------------------------------------------------
    def _apply_runtime(self, params):
        """Take validated runtime parameters into use, and say so."""
        names = {prm.name for prm in params if prm.name in self.params}
        for prm in params:
            if prm.name not in names:
                continue
            self.params[prm.name] = prm.value
            if prm.name == 'status_period':
                self._status_timer.cancel()
                self.destroy_timer(self._status_timer)
                self._status_timer = self.create_timer(prm.value, self.status_due)
        self.driver.parameters_changed(names)
        for name in sorted(names):
            self.get_logger().info(f'{name} = {self.params[name]!r} from now on')

    # -- start ------------------------------------------------------------------------
    def _try_start(self):
        """Start stepping once a controller subscribes to state and publishes commands."""
        if self.started:
            return
        # Matched DDS endpoints, not graph entries: a matched reader gets step 0.
        ready = (self.pub_state.get_subscription_count() >= self.params['wait_for_subscribers']
                 and self.driver.ready_to_start()
                 and self.sub_cmd.get_publisher_count() >= 1)
        if not ready:
            return
        self._look_for_recorder()
        now = time.monotonic()
        if self._first_seen is None:
            self._first_seen = now
        if now - self._first_seen < self.params['start_delay']:
            return
        self.started = True
        self._wait_timer.cancel()
        if self.mode == 'realtime':
            # Step 0 at the next multiple of dt of ROS time: stamps stay on the dt grid.
            now_ns = self.get_clock().now().nanoseconds
            self.origin_ns = -(-now_ns // self.dt_ns) * self.dt_ns
        self.get_logger().info('controller found; stepping')
        self.publish_status()
        self.driver.start()

    # -- one step ---------------------------------------------------------------------
    def stamp_ns(self, k: int) -> int:
        """Return the stamp of step k (ns)."""
        return self.origin_ns + k * self.dt_ns

    def step_of(self, stamp_ns: int) -> int:
        """Return the step of a stamp (ns), rounded to the nearest step."""
        return (stamp_ns - self.origin_ns + self.dt_ns // 2) // self.dt_ns

    def publish_step(self):
        """Publish the state of the current step k, then /clock (if on), applied_thrust.

        State first: it is what the controller waits for; the others are off the loop's
        critical path (a recorder on sim time takes the time of either).
        """
        stamp = self.stamp_ns(self.k)
        self.pub_state.publish(self._state_cdr.serialize(stamp, self.x[0::2], self.x[1::2],
                                                         self.plant.torques(self.f_prev)))
        self.driver.state_published(self.k)
        if self.publish_clock:
            self.pub_clock.publish(self._clock_cdr.serialize(stamp))
        self.flush_applied()

    def flush_applied(self):
        """Publish the applied_thrust of the last step, if not yet published."""
        if self._applied is not None:
            k, f = self._applied
            self._applied = None
            self.pub_applied.publish(self._applied_cdr.serialize(
                self.stamp_ns(k), None, rotor_speeds(f, self.plant.params), f))

    def apply_and_step(self, command: Sequence[float]) -> bool:
        """Fault model, RK4 step; return False if the plant diverged (and stop)."""
        f = self.faults.apply(self.plant.saturate(command), self.k * self.dt, self.f_prev,
                              self.dt)
        self._applied = (self.k, f)
        x = self.plant.step_list(self.x, f.tolist(), self.dt)
        self.f_prev = f
        if self.faults.version != self._status_version:
            self.status_due()
        if state_out_of_bounds(x):
            self.flush_applied()
            self._diverged(x)
            return False
        self.x = x
        self.k += 1
        return True

    def read_command(self, data: bytes) -> Optional[tuple]:
        """Decode a rotor_command; None (counted) if malformed or not finite."""
        msg = try_read_joint_state(data)
        if msg is None or msg[3].size != 4 or not math.isfinite(sum(msg[3].tolist())):
            self.malformed += 1
            return None
        return self.step_of(msg[0]), msg[3]

    def _on_command(self, data):
        """Take a rotor command (raw CDR) and hand it to the timing mode."""
        cmd = self.read_command(data)
        if cmd is not None:
            self.driver.on_command(*cmd)

    # -- the end ----------------------------------------------------------------------
    def _diverged(self, x):
        """Stop stepping, publish why, and exit with the distinct code."""
        self.finished = True
        why = (f'state diverged at t = {self.k * self.dt:.3f} s: '
               f'{np.array2string(np.asarray(x), precision=3)} beyond the bounds '
               '(|angle| <= 1 rad, |rate| <= 20 rad/s) or not finite')
        self.get_logger().error(why)
        self.publish_status(error=why)
        self.stop(NodeExit.DIVERGED)

    def finish_if_done(self) -> bool:
        """At the end of the configured duration: log, and stop once recorded."""
        if not (self.steps and self.k >= self.steps) or self.finished:
            return False
        self.finished = True
        self.flush_applied()
        self.get_logger().info(f'run complete: {self.k} steps, t = {self.k * self.dt:g} s')
        self.get_logger().info('loop statistics: ' + self.driver.summary())
        self.publish_status()
        self._drain_deadline = time.monotonic() + 30.0
        self.create_timer(0.01, self._stop_when_recorded)
        return True

    def _on_progress(self, msg):
        """Note how far a recorder has written (record_progress: the last state's stamp)."""
        k = self.step_of(msg.clock.sec * 1_000_000_000 + msg.clock.nanosec)
        if k > self.recorded_k:
            self.recorded_k = k
            self.driver.progress()

    def _look_for_recorder(self):
        self.has_recorder = self.sub_progress.get_publisher_count() > 0

    def recorder_lag(self) -> int:
        """Return the steps a recorder lags the loop (0 without a recorder)."""
        return self.k - 1 - self.recorded_k if self.has_recorder else 0

    def _stop_when_recorded(self):
        """Exit once a recorder has the last state published (step k - 1), or after 30 s.

        The plant's exit ends the run, and its writers take unacknowledged samples with
        them: it waits for the recorder, then for every reader's acknowledgment.
        """
        if self._stopping:
            return
        if self.recorder_lag() <= 0 or time.monotonic() > self._drain_deadline:
            if self.recorder_lag() > 0:
                self.get_logger().warning(f'the recorder lags {self.recorder_lag()} steps '
                                          'after 30 s; stopping anyway')
            self.stop()

    def stop(self, code=NodeExit.OK):
        """Stop the process once every reader has the last samples (5 s at most)."""
        if self._stopping:
            return
        self._stopping = True
        self._wait_for_readers(5.0)
        RUNTIME.stop(code)

    def _wait_for_readers(self, timeout):
        """Wait until every reader acknowledged this plant's samples (``timeout`` s each)."""
        for pub in (self.pub_state, self.pub_applied, self.pub_clock, self.pub_status):
            pub.wait_for_all_acked(Duration(seconds=timeout))

    def on_shutdown(self):
        """Let every reader have the last samples (after a signal); count bad commands."""
        if not self._stopping:
            self._wait_for_readers(1.0)
        if self.malformed:
            sys.stderr.write(f'[{self.get_name()}] dropped {self.malformed} malformed or '
                             'non-finite rotor_command message(s)\n')

    # -- faults -----------------------------------------------------------------------
    def _on_inject(self, request, response):
        """Service ~/inject_fault: validate all fields, then schedule, or change nothing."""
        names = [prm.name for prm in request.parameters]
        spec = {}
        now = self.k * self.dt
        try:
            dup = sorted({n for n in names if names.count(n) > 1})
            if dup:
                raise FaultSpecError(dup[0], 'given more than once')
            for prm in request.parameters:
                value = parameter_to_python(prm.value)
                if value is not None or prm.name not in FAULT_FIELDS:
                    spec[prm.name] = value
            fault = parse_fault(spec, self.plant.params.input_limit, now=now,
                                limit_mode=self.plant.params.input_limit_mode,
                                duration=self.duration)
        except FaultSpecError as exc:
            reason = f'refused, nothing changed: {exc}'
            self.get_logger().warning(f'inject_fault {spec}: {reason}')
            response.results = [Result(successful=False, reason=reason if n == exc.field
                                       else f'refused, nothing changed: {exc.field} is '
                                            'invalid') for n in names] \
                or [Result(successful=False, reason=reason)]
            return response
        self.faults.schedule(fault)
        text = f'scheduled {fault.describe()} (plant time now {now:.3f} s)'
        self.get_logger().info(text)
        response.results = [Result(successful=True, reason=text) for _ in names]
        self.publish_status()
        return response

    def _on_clear(self, request, response):
        """Service ~/clear_faults: every actuator back to normal, pending faults dropped."""
        self.faults.clear()
        response.success = True
        response.message = f'all actuators normal from t = {self.k * self.dt:.3f} s'
        self.get_logger().info(response.message)
        self.publish_status()
        return response

    def status_due(self):
        """Timer or fault change: publish fault_status (realtime: after the next state)."""
        self.driver.defer(self.publish_status)

    def publish_status(self, error=None):
        """Publish fault_status: the actuators, the watchdog, the plant's clock."""
        self._status_version = self.faults.version
        self.pub_status.publish(diagnostics.fault_status(
            self.stamp_ns(self.k), self.faults.status(), started=self.started,
            watchdog_active=self.watchdog_active,
            watchdog_timeout=self.params['watchdog_timeout'], step=self.k, dt=self.dt,
            mode=self.mode, error=error,
            time_origin_ns=self.origin_ns if self.started or self.mode == 'lockstep' else None))


def main(args=None):
    """Run the plant_sim node."""
    return run_node(PlantSim, args)


if __name__ == '__main__':
    sys.exit(main())
