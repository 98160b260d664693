"""``plant_sim``: the Hover attitude model stepped at 1 kHz, with the actuator fault injector.

Publishes ``state``, ``applied_thrust``, ``fault_status``, ``true_state`` (hardware rig),
``loop_stats`` (realtime) and ``clock`` (lockstep; in realtime only with
``realtime_clock``); subscribes to ``rotor_command`` and ``record_progress``; serves
``~/inject_fault`` and ``~/clear_faults``.  docs/protocol.md gives each message's fields:
``state`` and ``applied_thrust`` go out as bytes from :mod:`hover_afsmc.recording.cdr`.

Stamps: step k is stamped ``origin + k dt``.  In lockstep the origin is 0, so stamps are
plant time (and ``clock``, in the namespace, carries it).  In realtime the origin is the
ROS time of the first step, so that stamps and a recorder's log times are on the same
clock; the origin is in ``fault_status`` (key ``time_origin_ns``).

This module is the ROS wiring only.  The run behind it, without ROS, is
:class:`~hover_afsmc.nodes.plant_run.PlantRun` (what it decides:
:mod:`~hover_afsmc.nodes.plant_logic`); the timing modes are
:mod:`~hover_afsmc.nodes.plant_lockstep` and :mod:`~hover_afsmc.nodes.plant_realtime`.
"""

import sys
import time
from typing import Any, Callable, List

from rclpy.duration import Duration
from rclpy.node import Node
from rcl_interfaces.msg import SetParametersResult as Result
from rcl_interfaces.srv import SetParameters
from diagnostic_msgs.msg import DiagnosticArray
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Header
from std_srvs.srv import Trigger

from hover_afsmc.core.faults import FaultSpecError
from hover_afsmc.core.node_params import PLANT_PARAMS
from hover_afsmc.core.params import ParameterError
from hover_afsmc.nodes.plant_logic import Matched, PlantSetup
from hover_afsmc.nodes.plant_run import PlantRun
from hover_afsmc.ros import diagnostics
from hover_afsmc.ros.loop_log import LoopLog
from hover_afsmc.ros.parameters import declare_params, given_names, parameter_to_python
from hover_afsmc.ros.parameters import StartupError, validating_callback
from hover_afsmc.ros.qos import LOOP_QOS, PUB_QOS, SLOW_QOS, STATUS_QOS
from hover_afsmc.ros.runtime import executor_for_mode, NodeExit, run_node, RUNTIME
from hover_afsmc.ros.scheduling import priority_for


def _node_names(endpoints) -> List[str]:
    """Return the fully qualified names of the nodes of some graph endpoints."""
    return sorted({f'{e.node_namespace.rstrip("/")}/{e.node_name}' for e in endpoints})


class PlantSim(Node):
    """The plant node: a :class:`PlantRun` behind topics, services, timers and the graph.

    It is the run's :class:`~hover_afsmc.nodes.plant_port.PlantIO`; the timing drivers
    step the run.
    """

    NODE_NAME = 'plant_sim'

    def __init__(self):
        super().__init__('plant_sim')
        p = declare_params(self, PLANT_PARAMS)
        try:
            setup = PlantSetup.from_params(p, given_names(self))
        except (ParameterError, FaultSpecError) as exc:
            raise StartupError(f'parameter {exc}') from None
        for line in setup.warnings():
            self.get_logger().warning(line)
        mode = p['timing_mode']
        self._log = LoopLog(self.get_logger().name) if mode == 'realtime' else \
            self.get_logger()
        self.realtime_priority = priority_for(p['realtime_priority'], mode)
        self.executor_kind = executor_for_mode(mode)

        self.pub_state = self.create_publisher(JointState, 'state', PUB_QOS)
        # On the hardware rig ``state`` is what the sensors give; the truth has its topic.
        self.pub_true = (self.create_publisher(JointState, 'true_state', PUB_QOS)
                         if setup.rig.hardware else None)
        self.pub_applied = self.create_publisher(JointState, 'applied_thrust', PUB_QOS)
        self.pub_status = self.create_publisher(DiagnosticArray, 'fault_status', STATUS_QOS)
        # The loop's clock in its namespace, as every process of the loop names it.
        self.pub_clock = self.create_publisher(Clock, 'clock', PUB_QOS)
        self.pub_stats = (self.create_publisher(DiagnosticArray, 'loop_stats', SLOW_QOS)
                          if mode == 'realtime' else None)
        # The hot path publishes bytes (see recording/cdr.py).
        send = {'state': self.pub_state.publish, 'applied_thrust': self.pub_applied.publish}
        if self.pub_true is not None:
            send['true_state'] = self.pub_true.publish
        if mode == 'lockstep' or p['realtime_clock']:
            send['clock'] = self.pub_clock.publish
        #: The plant's run: the loop and every decision on it, without ROS.
        self.run = PlantRun(p, setup, self, self._log, send)

        self.sub_cmd = self.create_subscription(JointState, 'rotor_command',
                                                self.run.on_command, LOOP_QOS, raw=True)
        self.create_service(SetParameters, '~/inject_fault', self._on_inject)
        self.create_service(Trigger, '~/clear_faults', self._on_clear)
        self.add_on_set_parameters_callback(validating_callback(self, PLANT_PARAMS))
        self.add_post_set_parameters_callback(self._apply_runtime)
        self._status_timer = self.create_timer(p['status_period'], self.run.status_due)
        self._wait_timer = self.create_timer(0.01, self._try_start)
        # Each recorder's progress, by name; who publishes it is looked up every 50 ms.
        self.sub_progress = self.create_subscription(Header, 'record_progress',
                                                     self._on_progress, SLOW_QOS)
        self.create_timer(0.05, self._look_for_recorders)
        self.get_logger().info(setup.banner(p))
        self.run.publish_status()

    # -- the PlantIO: what the run needs of ROS -----------------------------------------
    def now_ns(self) -> int:
        """Return the ROS time now (ns): the clock of the realtime stamps."""
        return self.get_clock().now().nanoseconds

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

    def command_sources(self) -> List[str]:
        """Return the names of the nodes that publish rotor_command."""
        return _node_names(self.get_publishers_info_by_topic(self.sub_cmd.topic_name))

    def publish_stats(self, stats: dict) -> None:
        """Publish loop_stats."""
        self.pub_stats.publish(diagnostics.loop_stats(self.now_ns(), stats))

    def publish_status(self, **fields: Any) -> None:
        """Publish fault_status (the run gives its fields)."""
        self.pub_status.publish(diagnostics.fault_status(**fields))

    def exit(self, diverged: bool, ack_timeout: float) -> None:
        """Stop the process once every reader has the last samples (``ack_timeout`` s each)."""
        self._wait_for_readers(ack_timeout)
        RUNTIME.stop(NodeExit.DIVERGED if diverged else NodeExit.OK)

    # -- callbacks --------------------------------------------------------------------
    def _try_start(self):
        """Start stepping once a controller subscribes to state and publishes commands."""
        matched = Matched(self.pub_state.get_subscription_count(),
                          self.sub_cmd.get_publisher_count(),
                          self.pub_clock.get_subscription_count())
        if self.run.try_start(time.monotonic(), matched):
            self._wait_timer.cancel()

    def _apply_runtime(self, params):
        """Take validated runtime parameters into use, and say so."""
        names = self.run.set_parameters({prm.name: prm.value for prm in params})
        if 'status_period' in names:
            self.cancel_timer(self._status_timer)
            self._status_timer = self.create_timer(self.run.setting('status_period'),
                                                   self.run.status_due)

    def _on_progress(self, msg):
        """Note how far a recorder has written (record_progress: its name, its last state)."""
        self.run.on_progress(msg.frame_id, msg.stamp.sec * 1_000_000_000 + msg.stamp.nanosec)

    def _look_for_recorders(self):
        """Forget the recorders that left (their record_progress publisher is gone)."""
        self.run.recorders_present(lambda: _node_names(
            self.get_publishers_info_by_topic(self.sub_progress.topic_name)))

    def _on_inject(self, request, response):
        """Service ~/inject_fault: validate all fields, then schedule, or change nothing."""
        answer = self.run.inject([(prm.name, parameter_to_python(prm.value))
                                  for prm in request.parameters])
        response.results = [Result(successful=answer.fault is not None, reason=answer.reason)
                            for _ in request.parameters or [None]]
        return response

    def _on_clear(self, request, response):
        """Service ~/clear_faults: every actuator back to normal, pending faults dropped."""
        response.message = self.run.clear()
        response.success = True
        return response

    # -- the end ----------------------------------------------------------------------
    def _wait_for_readers(self, timeout):
        """Wait until every reader acknowledged this plant's samples (``timeout`` s each)."""
        for pub in (self.pub_state, self.pub_true, self.pub_applied, self.pub_clock,
                    self.pub_status):
            if pub is not None:
                pub.wait_for_all_acked(Duration(seconds=timeout))

    def on_shutdown(self):
        """Let every reader have the last samples (after a signal); count bad commands."""
        wait = self.run.shutdown_wait()
        if wait is not None:
            self._wait_for_readers(wait)
        if self.run.malformed:
            sys.stderr.write(f'[{self.get_name()}] dropped {self.run.malformed} malformed or '
                             'non-finite rotor_command message(s)\n')
        if isinstance(self._log, LoopLog):
            self._log.close()


def main(args=None):
    """Run the plant_sim node."""
    return run_node(PlantSim, args)


if __name__ == '__main__':
    sys.exit(main())
