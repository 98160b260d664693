"""``reference_generator``: the square-wave attitude reference, one sample per plant step.

Clocked by the plant: by ``clock`` in lockstep, by the stamps of ``state`` in realtime
(where the plant publishes no ``clock`` unless asked).  On every tick it publishes
``reference`` (sensor_msgs/JointState, [roll, pitch, yaw], position y_d in rad, velocity
dy_d in rad/s, effort = feed-forward torque, 0 N m) stamped like the plant's step.  On the
hardware rig the angles are rate-limited (``command_rate_limit``), as the controller
follows them.  The sample of step k is computed exactly as the offline simulator does; in
realtime, k counts from the plant's time origin (its ``fault_status``).
"""

import math
import sys

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from hover_afsmc.core.node_params import reference_params
from hover_afsmc.core.params import ReferenceParams
from hover_afsmc.core.reference import LimitedWave
from hover_afsmc.core.stepper import StepClock
from hover_afsmc.interfaces import AXIS_NAMES
from hover_afsmc.recording.cdr import CdrError, JointStateWriter, read_clock
from hover_afsmc.ros.diagnostics import time_origin
from hover_afsmc.ros.parameters import build_dataclass, current, declare_params
from hover_afsmc.ros.loop_check import LoopCheck, own_config
from hover_afsmc.ros.parameters import validating_callback
from hover_afsmc.ros.qos import LOOP_QOS, PUB_QOS, STATUS_QOS
from hover_afsmc.ros.runtime import executor_for_mode, run_node
from hover_afsmc.ros.scheduling import priority_for


class ReferenceGenerator(Node):
    """Publishes the reference of every plant step."""

    NODE_NAME = 'reference_generator'

    def __init__(self):
        super().__init__('reference_generator')
        table = reference_params()
        self.field_names = list(ReferenceParams.__dataclass_fields__)
        p = declare_params(self, table)
        self.dt = p['dt']
        params = build_dataclass(ReferenceParams, current(self, self.field_names),
                                 'parameters')
        # The bench's rate limit on the desired angles (the plant's, a loop-wide value).
        self.rate = (math.radians(p['command_rate_limit']) if p['rig'] == 'hardware' else 0.0)
        self.wave = LimitedWave(params, self.dt, self.rate)
        self.mode = p['timing_mode']
        lockstep = self.mode == 'lockstep'
        self.lead = p['lead_steps'] if p['lead_steps'] >= 0 else (50 if lockstep else 0)
        self.batch = p['batch_steps'] if p['batch_steps'] >= 1 else (50 if lockstep else 1)
        self.wake_period = p['batch_period'] if p['batch_period'] >= 0 else (
            0.002 if lockstep else 0.0)
        self._last_tick = None
        self.realtime_priority = priority_for(p['realtime_priority'], self.mode)
        self.executor_kind = executor_for_mode(self.mode)
        self._next_k = 0
        # Lockstep stamps are plant time; in realtime the origin is the plant's (its status).
        self.clock = StepClock(self.dt) if lockstep else None
        design_table = [q for q in table if q.name in self.field_names]
        self.add_on_set_parameters_callback(
            validating_callback(self, design_table, self._check))
        self.add_post_set_parameters_callback(self._rebuild)
        self.pub = self.create_publisher(JointState, 'reference', PUB_QOS)
        # Hot path: raw ticks (only their leading stamp is read) and a preallocated buffer.
        self._check = LoopCheck(self, own_config(p))
        self.create_subscription(DiagnosticArray, 'fault_status', self._on_status, STATUS_QOS)
        if self.mode == 'realtime':
            self.create_subscription(JointState, 'state', self._on_tick, LOOP_QOS, raw=True)
        else:
            self.create_subscription(Clock, 'clock', self._on_tick, LOOP_QOS, raw=True)
        self._cdr = JointStateWriter(AXIS_NAMES)
        self._zeros = np.zeros(3)
        limit = (f', rate limit {p["command_rate_limit"]:g} deg/s' if self.rate > 0.0 else '')
        self.get_logger().info(f'square waves: amplitude {params.amplitude} deg, period '
                               f'{params.period} s, dt {self.dt * 1e3:g} ms{limit}')

    def _check(self, changes):
        """Validate a change by building ReferenceParams with it."""
        merged = current(self, self.field_names)
        merged.update({k: v for k, v in changes.items() if k in self.field_names})
        build_dataclass(ReferenceParams, merged, 'parameters')

    def _rebuild(self, params):
        """Use the new wave parameters from the next sample on."""
        if any(p.name in self.field_names for p in params):
            self.wave = LimitedWave(build_dataclass(
                ReferenceParams, current(self, self.field_names), 'parameters'), self.dt,
                self.rate)
            for p in params:
                if p.name in self.field_names:
                    self.get_logger().info(f'{p.name} = {getattr(self.wave.params, p.name)!r} '
                                           'from the next sample on')

    def _on_status(self, msg):
        """Check the loop's configuration; in realtime take the plant's time origin."""
        if not self._check(msg) or self.mode != 'realtime':
            return
        origin = time_origin(msg)
        if origin is not None and (self.clock is None or origin != self.clock.origin_ns):
            self.clock = StepClock(self.dt, origin)
            self._next_k = 0
            self._last_tick = None

    def _on_tick(self, data):
        """Publish the reference of this tick's step (and lead_steps ahead)."""
        try:
            stamp = read_clock(data)
        except CdrError:
            return
        if self.clock is None:        # realtime, before the plant's status: step 0
            self.clock = StepClock(self.dt, stamp)
        k = self.clock.step_of(stamp)
        if k < 0:
            return
        if self._last_tick is not None and k < self._last_tick:    # the plant started again
            self._next_k = k
        if k == self._last_tick:
            # A repeated tick (the plant published its step again, for a node that missed
            # it): the samples from this step on go out again.
            self._publish(k, self._next_k)
            return
        self._last_tick = k
        need = k + self.lead + 1                   # samples up to need - 1 must be out
        if need > self._next_k:
            start = max(k, self._next_k)
            self._next_k = max(need, start + self.batch)
            self._publish(start, self._next_k)

    def _publish(self, first, end):
        """Publish the samples of steps first .. end - 1."""
        for j, y in zip(range(first, end), self.wave.samples(first, end)):
            self.pub.publish(self._cdr.serialize(self.clock.stamp_ns(j), y, self._zeros,
                                                 self._zeros))

    def on_shutdown(self):
        """Let every reader have the last samples published."""
        self.pub.wait_for_all_acked(Duration(seconds=1.0))


def main(args=None):
    """Run the reference_generator node."""
    return run_node(ReferenceGenerator, args)


if __name__ == '__main__':
    sys.exit(main())
