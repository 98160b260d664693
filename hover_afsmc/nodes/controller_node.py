"""``afsmc_controller`` and ``lqr_controller``: one node class around any core controller.

Subscribes to ``state`` and ``reference``; publishes ``rotor_command`` stamped with the
stamp of the state it answers: effort = commanded forces u1..u4 (N) before any fault,
velocity = the matching signed rotor speeds sign(F) sqrt(|F| / K_p) (rad/s).
In ``lockstep`` it answers state k only with the reference of step k (so the loop is
deterministic); in ``realtime`` it answers every state at once with the latest reference.
A repeated state k (the plant's resend) gets the cached answer, so the adaptation of
AFSMC runs exactly once per step.
"""

from dataclasses import asdict
import functools
import sys
import time

import numpy as np
from rclpy.node import Node
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from hover_afsmc.core.config import ConfigError
from hover_afsmc.core.controllers import CONTROLLERS, make_controller
from hover_afsmc.core.params import PLANT_PRESETS
from hover_afsmc.core.plant import rotor_speeds
from hover_afsmc.core.scenario import load_scenario
from hover_afsmc.nodes.cdr import JointStateWriter, step_of_ns, try_read_joint_state
from hover_afsmc.nodes.common import build_dataclass, check_timing_mode, declare
from hover_afsmc.nodes.common import declare_dataclass, LOOP_QOS
from hover_afsmc.nodes.common import declare_priority, node_dt
from hover_afsmc.nodes.common import PUB_QOS
from hover_afsmc.nodes.common import ROTOR_NAMES, run_node, StartupError
from hover_afsmc.nodes.common import validating_callback, values


class ControllerNode(Node):
    """Turns ``state`` + ``reference`` into ``rotor_command`` through a core controller."""

    def __init__(self, controller_name):
        super().__init__(f'{controller_name}_controller')
        self.controller_name = controller_name
        cls = CONTROLLERS[controller_name]
        self.params_cls = type(cls.default_params())
        ro = ParameterDescriptor(read_only=True)
        declare(self, 'plant', 'paper', ro)
        declare(self, 'dt', 0.001, ro)
        declare(self, 'scenario', '', ro)
        declare(self, 'timing_mode', 'lockstep', ro)
        self.field_names = declare_dataclass(self, self.params_cls)
        scenario = self.get_parameter('scenario').value
        plant_set = self.get_parameter('plant').value
        dt = self.get_parameter('dt').value
        self.mode = check_timing_mode(self.get_parameter('timing_mode').value)
        self.realtime_priority = declare_priority(self, self.mode)
        if scenario:
            try:
                sc = load_scenario(scenario)
            except ConfigError as exc:
                raise StartupError(str(exc)) from None
            self.plant_params, dt = sc.plant, sc.sim.dt
            design = sc.controller_params(controller_name)
            # Show the values in use as this node's parameters.
            self.set_parameters([Parameter(k, value=list(v) if isinstance(v, tuple) else v)
                                 for k, v in asdict(design).items()])
        else:
            if plant_set not in PLANT_PRESETS:
                raise StartupError(f"parameter 'plant': must be one of "
                                   f'{sorted(PLANT_PRESETS)}, got {plant_set!r}')
            self.plant_params = PLANT_PRESETS[plant_set]
            design = build_dataclass(self.params_cls, values(self, self.field_names),
                                     'parameters')
        self.dt, self.dt_ns = node_dt(dt)
        self.controller = make_controller(controller_name, self.plant_params, self.dt, design)
        self.add_on_set_parameters_callback(validating_callback(self, self._check))
        self.add_post_set_parameters_callback(self._rebuild)

        self.pub = self.create_publisher(JointState, 'rotor_command', PUB_QOS)
        # Hot path: raw subscriptions and a preallocated CDR buffer (see nodes/cdr.py).
        self.create_subscription(JointState, 'state', self._on_state, LOOP_QOS, raw=True)
        self.create_subscription(JointState, 'reference', self._on_reference, LOOP_QOS,
                                 raw=True)
        self._cdr = JointStateWriter(ROTOR_NAMES, with_position=False)
        self._last_answer = None
        self.malformed = 0
        self._refs = {}               # step -> (position, velocity), a few steps at most
        self._ref_pos = np.zeros(3)
        self._ref_vel = np.zeros(3)
        self._pending = None
        self._last_k = -1
        self.answered = 0
        self.errors = 0
        self._compute_s = []         # time in the core controller, per step (s)
        self.get_logger().info(
            f'{controller_name} on plant set {sc.plant_set if scenario else plant_set}, '
            f'dt {self.dt * 1e3:g} ms, {self.mode} mode')

    def _check(self, changes):
        """Validate a parameter change by building the design dataclass with it."""
        merged = values(self, self.field_names)
        merged.update({k: v for k, v in changes.items() if k in self.field_names})
        build_dataclass(self.params_cls, merged, 'parameters')

    def _rebuild(self, params):
        """Rebuild the core controller with the new design (its state is reset)."""
        if not any(p.name in self.field_names for p in params):
            return
        design = build_dataclass(self.params_cls, values(self, self.field_names), 'parameters')
        self.controller = make_controller(self.controller_name, self.plant_params, self.dt,
                                          design)
        self.get_logger().warning('design parameters changed: controller rebuilt and reset')

    def _on_reference(self, data):
        """Keep the reference by step; answer a state that waited for it."""
        msg = try_read_joint_state(data)
        if msg is None or msg[1].size != 3:
            self.malformed += 1
            return
        stamp, pos, vel, _ = msg
        k = step_of_ns(stamp, self.dt_ns)
        if vel.size != 3:
            vel = np.zeros(3)
        self._refs[k] = (pos, vel)
        if len(self._refs) > 64:
            for old in sorted(self._refs)[:-32]:
                del self._refs[old]
        if self.mode == 'realtime':
            self._ref_pos, self._ref_vel = self._refs[max(self._refs)]
        if self._pending is not None and self._pending[0] in self._refs:
            k, x, stamp = self._pending
            self._pending = None
            self._answer(k, x, stamp)

    def _on_state(self, data):
        """Answer state k (or queue it until the reference of step k, in lockstep)."""
        msg = try_read_joint_state(data)
        if msg is None or msg[1].size != 3 or msg[2].size != 3:
            self.malformed += 1
            return
        stamp, pos, vel, _ = msg
        k = step_of_ns(stamp, self.dt_ns)
        if k == self._last_k:            # the plant resent step k: same answer again
            self.pub.publish(self._last_answer)
            return
        x = np.empty(6)
        x[0::2] = pos
        x[1::2] = vel
        if self.mode == 'lockstep' and k not in self._refs:
            self._pending = (k, x, stamp)
            return
        self._answer(k, x, stamp)

    def _answer(self, k, x, stamp):
        """Compute and publish the command for step k."""
        if self.mode == 'lockstep':
            self._ref_pos, self._ref_vel = self._refs[k]
        t0 = time.perf_counter()
        try:
            u = self.controller.compute(x, self._ref_pos, self._ref_vel)
            if len(self._compute_s) < 200000:
                self._compute_s.append(time.perf_counter() - t0)
        except ValueError as exc:
            self.errors += 1
            self.get_logger().error(f'step {k}: {exc}; no command sent',
                                    throttle_duration_sec=1.0)
            return
        self._last_answer = self._cdr.serialize(stamp, None, rotor_speeds(u, self.plant_params),
                                                u)
        self.pub.publish(self._last_answer)
        self._last_k = k
        self.answered += 1

    def on_shutdown(self):
        """Log how long the core took per step (for bench/bench_lockstep.py)."""
        if self.malformed:
            sys.stderr.write(f'[{self.get_name()}] dropped {self.malformed} malformed '
                             'state/reference message(s)\n')
        if self._compute_s:
            us = np.array(self._compute_s) * 1e6
            sys.stderr.write(f'[{self.get_name()}] answered {self.answered} states; core '
                             f'compute p50 {np.percentile(us, 50):.1f} us, p99 '
                             f'{np.percentile(us, 99):.1f} us\n')


def main(args=None, controller='afsmc'):
    """Run a controller node."""
    return run_node(functools.partial(_factory, controller), args)


def _factory(controller):
    return ControllerNode(controller)


def afsmc_main(args=None):
    """Entry point of ``afsmc_controller``."""
    return main(args, 'afsmc')


def lqr_main(args=None):
    """Entry point of ``lqr_controller``."""
    return main(args, 'lqr')


if __name__ == '__main__':
    name = sys.argv[1] if len(sys.argv) > 1 and sys.argv[1] in CONTROLLERS else 'afsmc'
    sys.exit(main(None, name))
