"""``plant_sim``: the Hover attitude model stepped at 1 kHz, with the actuator fault injector.

Publishes ``state``, ``applied_thrust``, ``fault_status``, ``loop_stats`` (realtime) and
``clock`` (lockstep; in realtime only with ``realtime_clock``); subscribes to
``rotor_command`` and ``record_progress``; serves ``~/inject_fault`` and
``~/clear_faults``.

``state`` (sensor_msgs/JointState, [roll, pitch, yaw]): position (rad), velocity (rad/s),
effort = the body torques (N m) of the forces applied over the step that led to it.
``applied_thrust`` ([rotor_r, rotor_f, rotor_l, rotor_b]): effort = forces applied over
the step (N) after the fault model, velocity = the matching signed rotor speeds (rad/s).
Both are published as bytes from :mod:`hover_afsmc.recording.cdr`.

Stamps: step k is stamped ``origin + k dt``.  In lockstep the origin is 0, so stamps are
plant time (and ``clock``, in the namespace, carries it).  In realtime the origin is the
ROS time of the first step, so that stamps and a recorder's log times are on the same
clock; the origin is in ``fault_status`` (key ``time_origin_ns``).

The timing modes live in :mod:`~hover_afsmc.nodes.plant_lockstep` and
:mod:`~hover_afsmc.nodes.plant_realtime`.
"""

import math
import sys
import time
from typing import Any, Callable, Optional, Tuple

import numpy as np
from rclpy.duration import Duration
from rclpy.node import Node
from rcl_interfaces.msg import SetParametersResult as Result
from rcl_interfaces.srv import SetParameters
from diagnostic_msgs.msg import DiagnosticArray
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Header
from std_srvs.srv import Trigger

from hover_afsmc.core.faults import FAULT_FIELDS, FaultModel, FaultSpecError, parse_fault
from hover_afsmc.core.node_params import PLANT_PARAMS
from hover_afsmc.core.params import from_mapping, ParameterError
from hover_afsmc.core.rig import command_unit, RigParams, rotor_force_limit
from hover_afsmc.core.plant import HoverPlant, rotor_speeds
from hover_afsmc.core.runconfig import parse_fault_entries, plant_from_values
from hover_afsmc.core.stepper import LoopStepper
from hover_afsmc.interfaces import AXIS_NAMES, ROTOR_NAMES
from hover_afsmc.nodes.plant_lockstep import RecorderProgress
from hover_afsmc.recording.cdr import ClockWriter, JointStateWriter, try_read_joint_state
from hover_afsmc.ros import diagnostics
from hover_afsmc.ros.loop_log import LoopLog
from hover_afsmc.ros.parameters import declare_params, given_names, parameter_to_python
from hover_afsmc.ros.parameters import StartupError, validating_callback
from hover_afsmc.ros.qos import LOOP_QOS, PUB_QOS, SLOW_QOS, STATUS_QOS
from hover_afsmc.ros.runtime import executor_for_mode, NodeExit, run_node, RUNTIME
from hover_afsmc.ros.scheduling import priority_for


def _node_names(endpoints) -> list:
    """Return the fully qualified names of the nodes of some graph endpoints."""
    return sorted({f'{e.node_namespace.rstrip("/")}/{e.node_name}' for e in endpoints})


def loop_config(params: dict, rig: RigParams) -> dict:
    """Return the loop's configuration as the plant publishes it in fault_status."""
    return {'scenario': params['scenario'] or '-', 'timing_mode': params['timing_mode'],
            'dt': f'{params["dt"]:.9g}', 'plant': params['plant'], 'rig': rig.rig,
            'rotor_command_unit': command_unit(rig), 'applied_thrust_unit': 'N'}


class PlantSim(Node):
    """The plant node: the core's :class:`LoopStepper` behind topics and services.

    The timing drivers (:mod:`~hover_afsmc.nodes.plant_lockstep`,
    :mod:`~hover_afsmc.nodes.plant_realtime`) use it through the few members of
    :class:`~hover_afsmc.nodes.plant_port.PlantPort` only.
    """

    NODE_NAME = 'plant_sim'

    def __init__(self):
        super().__init__('plant_sim')
        p = declare_params(self, PLANT_PARAMS)
        given = given_names(self)
        if p['scenario'] and 'faults' not in given:
            raise StartupError(
                f"parameter 'scenario' ({p['scenario']!r}) is a label and loads nothing: "
                f"write the scenario's parameter file with `hover_params --scenario "
                f"{p['scenario']} --out FILE` and pass --params-file FILE to every node")
        self.duration = p['duration'] if p['duration'] > 0 else None
        try:
            plant_params = plant_from_values(p, given)
            self.rig = from_mapping(RigParams, {k: p[k] for k in RigParams.__dataclass_fields__},
                                    'the rig')
            self.force_limit = rotor_force_limit(plant_params, self.rig, p['max_rotor_force'])
            faults = parse_fault_entries(p['faults'], plant_params, None, self.force_limit)
        except (ParameterError, FaultSpecError) as exc:
            raise StartupError(f'parameter {exc}') from None
        for fault in faults:
            if self.duration and fault.at > self.duration:
                self.get_logger().warning(f'{fault.describe()} lies beyond the end of the run '
                                          f'({self.duration:g} s): it will not happen')
        self.params = p
        self.mode = p['timing_mode']
        self._log = LoopLog(self.get_logger().name) if self.mode == 'realtime' else \
            self.get_logger()
        self.realtime_priority = priority_for(p['realtime_priority'], self.mode)
        self.executor_kind = executor_for_mode(self.mode)
        self.dt = p['dt']
        self.steps = int(round(self.duration / self.dt)) if self.duration else 0
        self.publish_clock = self.mode == 'lockstep' or p['realtime_clock']
        self.plant = HoverPlant(plant_params)
        #: The plant side of the loop (state, step, clock): the core's, as offline.
        self.loop = LoopStepper(self.plant, FaultModel(), self.dt, rig=self.rig)
        self.faults = self.loop.faults
        for fault in faults:
            self.faults.schedule(fault)

        #: What a joining node checks its own configuration against (fault_status).
        self.config = loop_config(p, self.rig)
        self._applied: Optional[Tuple[int, np.ndarray]] = None   # published after state
        self.started = False
        self.finished = False
        self.watchdog_active = False
        self.malformed = 0
        self._status_version = None
        self._stopping = False

        self.pub_state = self.create_publisher(JointState, 'state', PUB_QOS)
        # On the hardware rig ``state`` is what the sensors give; the truth has its topic.
        self.pub_true = (self.create_publisher(JointState, 'true_state', PUB_QOS)
                         if self.rig.hardware else None)
        self.pub_applied = self.create_publisher(JointState, 'applied_thrust', PUB_QOS)
        self.pub_status = self.create_publisher(DiagnosticArray, 'fault_status', STATUS_QOS)
        # The loop's clock in its namespace, as every process of the loop names it.
        self.pub_clock = self.create_publisher(Clock, 'clock', PUB_QOS)
        self.pub_stats = (self.create_publisher(DiagnosticArray, 'loop_stats', SLOW_QOS)
                          if self.mode == 'realtime' else None)
        self.sub_cmd = self.create_subscription(JointState, 'rotor_command', self._on_command,
                                                LOOP_QOS, raw=True)
        self.create_service(SetParameters, '~/inject_fault', self._on_inject)
        self.create_service(Trigger, '~/clear_faults', self._on_clear)
        self.add_on_set_parameters_callback(validating_callback(self, PLANT_PARAMS))
        self.add_post_set_parameters_callback(self._apply_runtime)
        # Hot path: preallocated CDR buffers, published as bytes (see recording/cdr.py).
        self._state_cdr = JointStateWriter(AXIS_NAMES)
        self._no_torque = np.zeros(3)
        self._applied_cdr = JointStateWriter(ROTOR_NAMES, with_position=False)
        self._clock_cdr = ClockWriter()
        self._status_timer = self.create_timer(p['status_period'], self.status_due)
        self._wait_timer = self.create_timer(0.01, self._try_start)
        self._first_seen = None
        self._waiting_since = None
        self._wait_logged = 0.0

        if self.mode == 'lockstep':
            from hover_afsmc.nodes.plant_lockstep import LockstepDriver
            self.driver = LockstepDriver(self)
        else:
            from hover_afsmc.nodes.plant_realtime import RealtimeDriver
            self.driver = RealtimeDriver(self)
        # Each recorder's progress, by name; who publishes it is looked up every 50 ms.
        self.recorders = RecorderProgress()
        self.sub_progress = self.create_subscription(Header, 'record_progress',
                                                     self._on_progress, SLOW_QOS)
        self.create_timer(0.05, self._look_for_recorders)
        self._drain_deadline = None
        what = f'scenario {p["scenario"]}' if p['scenario'] else f'plant set {p["plant"]}'
        self.get_logger().info(
            f'{what}, {self.rig.rig} rig, {self.mode} mode, dt {self.dt * 1e3:g} ms, '
            f'{"duration %g s" % self.duration if self.duration else "no end"}, '
            f'{len(faults)} scheduled fault(s); waiting for a controller')
        self.publish_status()

    # -- what the timing drivers use (PlantPort) ----------------------------------------
    @property
    def log(self):
        """The node's logger; in realtime, one whose lines a thread writes (ros/loop_log.py)."""
        return self._log

    @property
    def running(self) -> bool:
        """Tell whether the loop is stepping (started, not finished)."""
        return self.started and not self.finished

    def now_ns(self) -> int:
        """Return the ROS time now (ns): the clock of the realtime stamps."""
        return self.get_clock().now().nanoseconds

    def setting(self, name: str) -> Any:
        """Return the current value of a parameter (runtime ones change while running)."""
        return self.params[name]

    def timer(self, period: float, callback: Callable[[], None]):
        """Create a ROS timer of ``period`` s."""
        return self.create_timer(period, callback)

    def cancel_timer(self, timer) -> None:
        """Cancel and destroy a timer made by :meth:`timer`."""
        timer.cancel()
        self.destroy_timer(timer)

    def endpoints(self) -> frozenset:
        """Return the GIDs of the loop's matched readers and writers (a restart is new)."""
        pubs = self.get_publishers_info_by_topic(self.sub_cmd.topic_name)
        subs = self.get_subscriptions_info_by_topic(self.pub_state.topic_name)
        return frozenset(bytes(e.endpoint_gid) for e in list(pubs) + list(subs))

    def set_watchdog(self, active: bool) -> None:
        """Note the watchdog's state, say so in the log and in fault_status."""
        if active == self.watchdog_active:
            return
        self.watchdog_active = active
        if active:
            self.log.warning(
                f'no command for {self.params["watchdog_timeout"] * 1e3:g} ms: applying the '
                'safe input (0 N on every rotor)')
        else:
            self.log.info('commands are back; watchdog released')
        self.publish_status()

    def publish_stats(self, stats: dict) -> None:
        """Publish loop_stats."""
        self.pub_stats.publish(diagnostics.loop_stats(self.get_clock().now().nanoseconds,
                                                      stats))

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
            self.log.info(f'{name} = {self.params[name]!r} from now on')

    # -- start ------------------------------------------------------------------------
    def _try_start(self):
        """Start stepping once a controller subscribes to state and publishes commands."""
        if self.started:
            return
        # Matched DDS endpoints, not graph entries: a matched reader gets step 0.  In
        # lockstep the reference generator, clocked by clock, must listen as well.
        now = time.monotonic()
        missing = []
        readers, wanted = self.pub_state.get_subscription_count(), \
            self.params['wait_for_subscribers']
        if readers < wanted:
            missing.append(f'state readers ({readers} of {wanted})')
        if self.sub_cmd.get_publisher_count() < 1:
            missing.append('a controller (rotor_command)')
        if self.mode == 'lockstep' and self.pub_clock.get_subscription_count() < 1:
            missing.append('the reference generator (clock)')
        if missing:
            self._first_seen = None
            if self._waiting_since is None:
                self._waiting_since = now
            elif now - self._waiting_since > 1.0 and now - self._wait_logged > 1.0:
                self._wait_logged = now
                self.log.info(f'waiting {now - self._waiting_since:.0f} s for '
                              + ', '.join(missing))
            return
        if self._first_seen is None:
            self._first_seen = now
        if now - self._first_seen < self.params['start_delay']:
            return
        self.started = True
        self._wait_timer.cancel()
        if self.mode == 'realtime':
            # Step 0 at the next multiple of dt of ROS time: stamps stay on the dt grid.
            self.driver.align()
        self.log.info('controller found; stepping')
        self.publish_status()
        self.driver.start()

    # -- one step ---------------------------------------------------------------------
    def publish_state(self):
        """Publish the state of the current step k, then clock (if on), applied_thrust.

        State first: it is what the controller waits for; the others are off the loop's
        critical path (a recorder on sim time takes the time of either).
        """
        loop = self.loop
        stamp = loop.clock.stamp_ns(loop.k)
        x = loop.x
        torques = self.plant.torques(loop.f_prev)
        if self.pub_true is None:
            self.pub_state.publish(self._state_cdr.serialize(stamp, x[0::2], x[1::2], torques))
        else:     # the Hover measures no torque: the sensors' state carries none
            y = loop.measure()
            self.pub_state.publish(self._state_cdr.serialize(stamp, y[0::2], y[1::2],
                                                             self._no_torque))
        self.driver.state_published(loop.k)
        if self.pub_true is not None:
            self.pub_true.publish(self._state_cdr.serialize(stamp, x[0::2], x[1::2], torques))
        if self.publish_clock:
            self.pub_clock.publish(self._clock_cdr.serialize(stamp))
        self.flush_applied()

    def flush_applied(self):
        """Publish the applied_thrust of the last step, if not yet published."""
        if self._applied is not None:
            k, f = self._applied
            self._applied = None
            self.pub_applied.publish(self._applied_cdr.serialize(
                self.loop.clock.stamp_ns(k), None, rotor_speeds(f, self.plant.params), f))

    def step(self, command) -> bool:
        """Step the loop on the command of step k; True if it goes on (publish the next).

        False when it diverged (the node stops) or reached its duration.
        """
        loop = self.loop
        k = loop.k
        self._applied = (k, loop.step(command))
        if self.faults.version != self._status_version:
            self.status_due()
        if loop.diverged:
            self.flush_applied()
            self._diverged()
            return False
        return not self.finish_if_done()

    def read_command(self, data: bytes) -> Optional[tuple]:
        """Decode a rotor_command; None (counted) if malformed or not finite."""
        msg = try_read_joint_state(data)
        if msg is None or msg[3].size != 4 or not math.isfinite(sum(msg[3].tolist())):
            self.malformed += 1
            return None
        return self.loop.clock.step_of(msg[0]), msg[3]

    def _on_command(self, data):
        """Take a rotor command (raw CDR) and hand it to the timing mode."""
        cmd = self.read_command(data)
        if cmd is not None:
            self.driver.on_command(*cmd)

    # -- the end ----------------------------------------------------------------------
    def _diverged(self):
        """Stop stepping, publish why, and exit with the distinct code."""
        self.finished = True
        why = self.loop.why_diverged()
        self.log.error(why)
        self.publish_status(error=why)
        self.stop(NodeExit.DIVERGED)

    def finish_if_done(self) -> bool:
        """At the end of the configured duration: log, and stop once recorded."""
        if not (self.steps and self.loop.k >= self.steps) or self.finished:
            return False
        self.finished = True
        self.flush_applied()
        self.log.info(f'run complete: {self.loop.k} steps, '
                      f't = {self.loop.clock.time(self.loop.k):g} s')
        self.log.info('loop statistics: ' + self.driver.summary())
        self.publish_status()
        self._drain_deadline = time.monotonic() + 30.0
        self.create_timer(0.01, self._stop_when_recorded)
        return True

    def _on_progress(self, msg):
        """Note how far a recorder has written (record_progress: its name, its last state)."""
        k = self.loop.clock.step_of(msg.stamp.sec * 1_000_000_000 + msg.stamp.nanosec)
        if self.recorders.report(msg.frame_id, k):
            self.driver.progress()

    def _look_for_recorders(self):
        """Forget the recorders that left (their record_progress publisher is gone)."""
        if self.recorders.steps:
            self.recorders.keep(_node_names(
                self.get_publishers_info_by_topic(self.sub_progress.topic_name)))
            self.driver.progress()

    def slowest_recorder(self):
        """Return (node name, steps behind) of the slowest recorder that reported, or None."""
        return self.recorders.slowest(self.loop.k)

    def command_sources(self):
        """Return the names of the nodes that publish rotor_command."""
        return _node_names(self.get_publishers_info_by_topic(self.sub_cmd.topic_name))

    def recorder_lag(self) -> int:
        """Return the steps the slowest recorder lags the loop (0 without a recorder)."""
        slowest = self.slowest_recorder()
        return slowest[1] if slowest is not None else 0

    def _stop_when_recorded(self):
        """Exit once a recorder has the last state published (step k - 1), or after 30 s.

        The plant's exit ends the run, and its writers take unacknowledged samples with
        them: it waits for the recorder, then for every reader's acknowledgment.
        """
        if self._stopping:
            return
        if self.recorder_lag() <= 0 or time.monotonic() > self._drain_deadline:
            if self.recorder_lag() > 0:
                self.log.warning(f'the recorder lags {self.recorder_lag()} steps '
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
        for pub in (self.pub_state, self.pub_true, self.pub_applied, self.pub_clock,
                    self.pub_status):
            if pub is not None:
                pub.wait_for_all_acked(Duration(seconds=timeout))

    def on_shutdown(self):
        """Let every reader have the last samples (after a signal); count bad commands."""
        if not self._stopping:
            self._wait_for_readers(1.0)
        if self.malformed:
            sys.stderr.write(f'[{self.get_name()}] dropped {self.malformed} malformed or '
                             'non-finite rotor_command message(s)\n')
        if isinstance(self._log, LoopLog):
            self._log.close()

    # -- faults -----------------------------------------------------------------------
    def _on_inject(self, request, response):
        """Service ~/inject_fault: validate all fields, then schedule, or change nothing."""
        names = [prm.name for prm in request.parameters]
        spec = {}
        now = self.loop.clock.time(self.loop.k)
        try:
            dup = sorted({n for n in names if names.count(n) > 1})
            if dup:
                raise FaultSpecError(dup[0], 'given more than once')
            for prm in request.parameters:
                value = parameter_to_python(prm.value)
                if value is not None or prm.name not in FAULT_FIELDS:
                    spec[prm.name] = value
            fault = parse_fault(spec, self.force_limit, now=now,
                                limit_mode=self.plant.params.input_limit_mode,
                                duration=self.duration)
        except FaultSpecError as exc:
            # Every result carries the reason: the field at fault may be one not given.
            reason = f'refused, nothing changed: {exc}'
            self.log.warning(f'inject_fault {spec}: {reason}')
            response.results = [Result(successful=False, reason=reason)
                                for _ in names or [None]]
            return response
        self.faults.schedule(fault)
        text = f'scheduled {fault.describe()} (plant time now {now:.3f} s)'
        self.log.info(text)
        response.results = [Result(successful=True, reason=text) for _ in names]
        self.publish_status()
        return response

    def _on_clear(self, request, response):
        """Service ~/clear_faults: every actuator back to normal, pending faults dropped."""
        self.faults.clear()
        response.success = True
        now = self.loop.clock.time(self.loop.k)
        response.message = f'all actuators normal from t = {now:.3f} s'
        self.log.info(response.message)
        self.publish_status()
        return response

    def status_due(self):
        """Timer or fault change: publish fault_status (realtime: after the next state)."""
        self.driver.defer(self.publish_status)

    def publish_status(self, error=None):
        """Publish fault_status: the actuators, the watchdog, the plant's clock."""
        self._status_version = self.faults.version
        self.pub_status.publish(diagnostics.fault_status(
            self.loop.clock.stamp_ns(self.loop.k), self.faults.status(), started=self.started,
            watchdog_active=self.watchdog_active,
            watchdog_timeout=self.params['watchdog_timeout'], step=self.loop.k, dt=self.dt,
            mode=self.mode, error=error,
            time_origin_ns=self.loop.clock.origin_ns
            if self.started or self.mode == 'lockstep' else None, config=self.config))


def main(args=None):
    """Run the plant_sim node."""
    return run_node(PlantSim, args)


if __name__ == '__main__':
    sys.exit(main())
