"""``reference_generator``: the square-wave attitude reference, one sample per plant step.

Clocked by the plant: by ``/clock`` in lockstep, by the stamps of ``state`` in realtime
(where the plant publishes no ``/clock`` unless asked, see plant_sim).  On every tick it
publishes ``reference`` (sensor_msgs/JointState, [roll, pitch, yaw], position y_d in rad,
velocity dy_d in rad/s, effort = feed-forward torque, 0 N m) stamped with its step's
time.  The sample of step k is computed from t = k dt exactly as the offline simulator
does.
"""

import sys

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from hover_afsmc.core.config import ConfigError
from hover_afsmc.core.params import ReferenceParams
from hover_afsmc.core.reference import SquareWave
from hover_afsmc.core.scenario import load_scenario
from hover_afsmc.nodes.cdr import CdrError, JointStateWriter, read_clock, step_of_ns
from hover_afsmc.nodes.common import AXIS_NAMES, build_dataclass, declare, declare_dataclass
from hover_afsmc.nodes.common import check_timing_mode, declare_priority
from hover_afsmc.nodes.common import node_dt
from hover_afsmc.nodes.common import LOOP_QOS, PUB_QOS, run_node
from hover_afsmc.nodes.common import StartupError
from hover_afsmc.nodes.common import validating_callback, values


class ReferenceGenerator(Node):
    """Publishes the reference of every plant step."""

    def __init__(self):
        super().__init__('reference_generator')
        ro = ParameterDescriptor(read_only=True)
        declare(self, 'dt', 0.001, ro)
        declare(self, 'scenario', '', ro)
        declare(self, 'timing_mode', 'lockstep', ro)
        declare(self, 'lead_steps', -1, ParameterDescriptor(
            read_only=True, description='samples published ahead; -1: 1 in lockstep, 0 in '
                                        'realtime'))
        self.field_names = declare_dataclass(self, ReferenceParams)
        scenario = self.get_parameter('scenario').value
        dt = self.get_parameter('dt').value
        if scenario:
            try:
                sc = load_scenario(scenario)
            except ConfigError as exc:
                raise StartupError(str(exc)) from None
            params, dt = sc.reference, sc.sim.dt
        else:
            params = build_dataclass(ReferenceParams, values(self, self.field_names),
                                     'parameters')
        self.dt, self.dt_ns = node_dt(dt)
        self.wave = SquareWave(params)
        lead = self.get_parameter('lead_steps').value
        mode = check_timing_mode(self.get_parameter('timing_mode').value)
        self.lead = lead if lead >= 0 else (1 if mode == 'lockstep' else 0)
        self.realtime_priority = declare_priority(self, mode)
        self._next_k = 0
        self.add_on_set_parameters_callback(validating_callback(self, self._check))
        self.add_post_set_parameters_callback(self._rebuild)
        self.pub = self.create_publisher(JointState, 'reference', PUB_QOS)
        # Hot path: raw ticks (only their leading stamp is read, see nodes/cdr.py) and a
        # preallocated CDR buffer.
        if mode == 'realtime':
            self.create_subscription(JointState, 'state', self._on_clock, LOOP_QOS, raw=True)
        else:
            self.create_subscription(Clock, '/clock', self._on_clock, LOOP_QOS, raw=True)
        self._cdr = JointStateWriter(AXIS_NAMES)
        self._zeros = np.zeros(3)
        self.get_logger().info(f'square waves: amplitude {params.amplitude} deg, period '
                               f'{params.period} s, dt {self.dt * 1e3:g} ms')

    def _check(self, changes):
        """Validate a change by building ReferenceParams with it."""
        merged = values(self, self.field_names)
        merged.update({k: v for k, v in changes.items() if k in self.field_names})
        build_dataclass(ReferenceParams, merged, 'parameters')

    def _rebuild(self, params):
        """Use the new wave parameters from the next sample on."""
        if any(p.name in self.field_names for p in params):
            self.wave = SquareWave(build_dataclass(
                ReferenceParams, values(self, self.field_names), 'parameters'))

    def _on_clock(self, data):
        """Publish the reference of this tick's step (and lead_steps ahead)."""
        try:
            k = step_of_ns(read_clock(data), self.dt_ns)
        except CdrError:
            return
        if k + self.lead < self._next_k:     # a repeated tick: send its step again
            first = k
        else:
            first = max(k, self._next_k)
        for j in range(first, k + self.lead + 1):
            self.pub.publish(self._cdr.serialize(j * self.dt_ns, self.wave.position(j * self.dt),
                                                 self._zeros, self._zeros))
        self._next_k = max(self._next_k, k + self.lead + 1)


def main(args=None):
    """Run the reference_generator node."""
    return run_node(ReferenceGenerator, args)


if __name__ == '__main__':
    sys.exit(main())
