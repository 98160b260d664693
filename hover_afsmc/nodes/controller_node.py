"""``controller`` and ``<name>_controller``: one node class around any registered controller.

``ros2 run hover_afsmc controller --ros-args -p controller:=NAME`` runs the controller
called NAME of the registry (built in, or registered by a package of yours), as node
``NAME_controller``; ``afsmc_controller``, ``lqr_controller`` and ``lqi_controller`` are
the same node with the name fixed.

Subscribes to ``state`` and ``reference``; publishes ``rotor_command`` stamped with the
stamp of the state it answers: effort = commanded forces u1..u4 (N) before any fault,
velocity = the matching signed rotor speeds sign(F) sqrt(|F| / K_p) (rad/s).
In ``lockstep`` it answers state k only with the reference of step k (so the loop is
deterministic); in ``realtime`` it answers every state at once with the latest reference.
A repeated state k gets the cached answer, so AFSMC adapts exactly once per step.  A
plant that starts again (its stamps go back, or jump ahead by more than a second) gets a
controller reset to its initial state.

A controller that raises, returns forces that are not finite or of the wrong shape
(:class:`~hover_afsmc.core.controllers.ControllerFault`) is named in one line with what it
did: in lockstep the node then stops with exit code 1 (the run stops with that reason;
what the recorder has is kept); in realtime it sends no more commands, so the plant's
watchdog applies the safe input.  A compute slower than dt in realtime is said once.
"""

import functools
import sys
import time

import numpy as np
from rclpy.duration import Duration
from rclpy.node import Node
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState

from hover_afsmc.core.config import ConfigError
from hover_afsmc.core.controllers import available_controllers, ControllerFault
from hover_afsmc.core.controllers import design_class, make_loop_controller, VoltOutput
from hover_afsmc.core.node_params import controller_node, controller_of_node, controller_params
from hover_afsmc.core.node_params import PLANT_FIELDS
from hover_afsmc.core.params import from_mapping, ParameterError
from hover_afsmc.core.rig import CONTROLLER_RIG_FIELDS, RigParams
from hover_afsmc.core.plant import rotor_speeds
from hover_afsmc.core.runconfig import plant_from_values
from hover_afsmc.core.stepper import StepClock
from hover_afsmc.interfaces import ROTOR_NAMES
from hover_afsmc.recording.cdr import JointStateWriter, try_read_joint_state
from hover_afsmc.ros.parameters import build_dataclass, current, declare_params, given_names
from hover_afsmc.ros.parameters import StartupError, validating_callback
from hover_afsmc.ros.loop_check import LoopCheck, own_config
from hover_afsmc.ros.qos import BATCH_QOS, LOOP_QOS, PUB_QOS, STATUS_QOS
from hover_afsmc.ros.runtime import executor_for_mode, NodeExit, run_node, RUNTIME
from hover_afsmc.ros.scheduling import priority_for


class ControllerNode(Node):
    """Turns ``state`` + ``reference`` into ``rotor_command`` through a core controller."""

    NODE_NAME = '{}_controller'

    def __init__(self, controller_name):
        super().__init__(controller_node(controller_name))
        self.controller_name = controller_name
        try:
            self.params_cls = design_class(controller_name)
            table = controller_params(controller_name)
        except ConfigError as exc:
            raise StartupError(str(exc)) from None
        self.field_names = [f for f in self.params_cls.__dataclass_fields__]
        p = declare_params(self, table)
        try:
            # Its model of the plant: the set named by ``plant``, with the constants given;
            # and of the rig: its output stage and the voltage limit.
            self.plant_params = plant_from_values(p, given_names(self) & set(PLANT_FIELDS))
            self.rig = from_mapping(RigParams, {k: p[k] for k in CONTROLLER_RIG_FIELDS},
                                    'the rig')
        except ParameterError as exc:
            raise StartupError(f'parameter {exc}') from None
        self.plant_set = p['plant']
        self.mode = p['timing_mode']
        self.realtime_priority = priority_for(p['realtime_priority'], self.mode)
        self.executor_kind = executor_for_mode(self.mode)
        self.dt = p['dt']
        self.clock = StepClock(self.dt)          # stamps of lockstep are plant time
        self._restart_gap = max(int(round(1.0 / self.dt)), 2)
        self.design = build_dataclass(self.params_cls, current(self, self.field_names),
                                      'parameters')
        self.controller = make_loop_controller(controller_name, self.plant_params, self.rig,
                                               self.dt, self.design)
        design_table = [q for q in table if q.name in self.field_names]
        self.add_on_set_parameters_callback(
            validating_callback(self, design_table, self._check))
        self.add_post_set_parameters_callback(self._rebuild)

        self.pub = self.create_publisher(JointState, 'rotor_command', PUB_QOS)
        # Hot path: raw subscriptions and a preallocated CDR buffer (see recording/cdr.py).
        self.create_subscription(JointState, 'state', self._on_state, LOOP_QOS, raw=True)
        self.create_subscription(JointState, 'reference', self._on_reference, BATCH_QOS,
                                 raw=True)
        self.create_subscription(DiagnosticArray, 'fault_status',
                                 LoopCheck(self, own_config(p, self.rig.rig)), STATUS_QOS)
        self._cdr = JointStateWriter(ROTOR_NAMES, with_position=False)
        self._last_answer = None
        self.malformed = 0
        self._refs = {}               # step -> (position, velocity), those not yet answered
        self._ref_pos = np.zeros(3)
        self._ref_vel = np.zeros(3)
        self._newest_ref = -1 << 62          # realtime: the step of the reference in use
        self._pending = None
        self._last_k = None
        self.answered = 0
        self.errors = 0
        self.failed = None           # what the controller did, once it misbehaved
        self._slow_said = False
        self._compute_s = []         # time in the core controller, per step (s)
        what = f'scenario {p["scenario"]}, ' if p['scenario'] else ''
        self.get_logger().info(f'{controller_name} on plant set {self.plant_set}, {what}'
                               f'{self.rig.rig} rig, dt '
                               f'{self.dt * 1e3:g} ms, {self.mode} mode')

    def _check(self, changes):
        """Validate a design change by building the design dataclass with it."""
        merged = current(self, self.field_names)
        merged.update({k: v for k, v in changes.items() if k in self.field_names})
        build_dataclass(self.params_cls, merged, 'parameters')

    def _rebuild(self, params):
        """Rebuild the core controller with the new design (its state is reset)."""
        if not any(p.name in self.field_names for p in params):
            return
        self.design = build_dataclass(self.params_cls, current(self, self.field_names),
                                      'parameters')
        self.controller = make_loop_controller(self.controller_name, self.plant_params,
                                               self.rig, self.dt, self.design)
        changed = ', '.join(f'{p.name} = {getattr(self.controller.params, p.name)!r}'
                            for p in params if p.name in self.field_names)
        self.get_logger().warning(f'design changed, controller rebuilt and reset: {changed}')

    def _on_reference(self, data):
        """Keep the reference by step; answer a state that waited for it."""
        msg = try_read_joint_state(data)
        if msg is None or msg[1].size != 3:
            self.malformed += 1
            return
        stamp, pos, vel, _ = msg
        k = self.clock.step_of(stamp)
        if vel.size != 3:
            vel = np.zeros(3)
        if self.mode == 'realtime':            # the newest reference is the one in use
            if k >= self._newest_ref:
                self._newest_ref = k
                self._ref_pos, self._ref_vel = pos, vel
            return
        self._refs[k] = (pos, vel)
        if len(self._refs) > 512:             # forget the steps already answered
            done = (self._last_k if self._last_k is not None else k) - 16
            for old in [j for j in self._refs if j < done]:
                del self._refs[old]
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
        k = self.clock.step_of(stamp)
        last = self._last_k
        if k == last:                    # the plant published step k again: same answer
            self.pub.publish(self._last_answer)
            return
        if last is not None and (k < last or k - last > self._restart_gap):
            self._restart(k, last)
        x = np.empty(6)
        x[0::2] = pos
        x[1::2] = vel
        if self.mode == 'lockstep' and k not in self._refs:
            self._pending = (k, x, stamp)
            return
        self._answer(k, x, stamp)

    def _restart(self, k, last):
        """Start from the controller's initial state: the plant began a new run."""
        self.controller.reset()
        self._refs = {j: r for j, r in self._refs.items() if abs(j - k) < 64}
        self._newest_ref = -1 << 62
        self._pending = None
        self.get_logger().info(f'the plant started again (step {last} -> {k}): '
                               'controller reset')

    def _answer(self, k, x, stamp):
        """Compute and publish the command for step k."""
        if self.failed is not None:
            return
        if self.mode == 'lockstep':
            self._ref_pos, self._ref_vel = self._refs[k]
        t0 = time.perf_counter()
        try:
            u = self.controller.compute(x, self._ref_pos, self._ref_vel)
        except ControllerFault as exc:
            self._contain(k, str(exc))
            return
        except ValueError as exc:
            self.errors += 1
            self.get_logger().error(f'step {k}: {exc}; no command sent',
                                    throttle_duration_sec=1.0)
            return
        took = time.perf_counter() - t0
        if len(self._compute_s) < 200000:
            self._compute_s.append(took)
        if took > self.dt and self.mode == 'realtime' and not self._slow_said:
            self._slow_said = True
            self.get_logger().warning(
                f'controller {self.controller_name!r} took {took * 1e3:.2f} ms at step {k}, '
                f'longer than dt ({self.dt * 1e3:g} ms): its commands come late')
        forces = self.controller.forces if isinstance(self.controller, VoltOutput) else u
        self._last_answer = self._cdr.serialize(stamp, None,
                                                rotor_speeds(forces, self.plant_params), u)
        self.pub.publish(self._last_answer)
        self._last_k = k
        self.answered += 1

    def _contain(self, k, what):
        """Say what the controller did, once; stop (lockstep) or fall silent (realtime)."""
        self.failed = what
        self.errors += 1
        if self.mode == 'lockstep':
            self.get_logger().error(f'step {k}: {what}; stopping the loop')
            RUNTIME.stop(NodeExit.ERROR)
        else:
            self.get_logger().error(f'step {k}: {what}; no more commands: the plant '
                                    'watchdog applies the safe input')

    def on_shutdown(self):
        """Let every reader have the last commands; log how long the core took per step."""
        # A writer destroyed at once takes its unacknowledged samples with it: a recorder
        # stopped at the same moment lacked the last commands of a run.
        self.pub.wait_for_all_acked(Duration(seconds=1.0))
        if self.malformed:
            sys.stderr.write(f'[{self.get_name()}] dropped {self.malformed} malformed '
                             'state/reference message(s)\n')
        if self._compute_s:
            us = np.array(self._compute_s) * 1e6
            sys.stderr.write(f'[{self.get_name()}] answered {self.answered} states; core '
                             f'compute p50 {np.percentile(us, 50):.1f} us, p99 '
                             f'{np.percentile(us, 99):.1f} us\n')


def controller_from_args(argv):
    """Return the controller a command line names, or None.

    ``-p controller:=NAME`` (or ``--param``) after ``--ros-args``, or the node name of a
    ``-r __node:=NAME_controller`` remap; ValueError if the two disagree.
    """
    argv = list(argv or ())
    ros = argv[argv.index('--ros-args') + 1:] if '--ros-args' in argv else []
    named, node = None, None
    for flag, value in zip(ros, ros[1:]):
        key, sep, val = value.partition(':=')
        if not sep:
            continue
        if flag in ('-p', '--param') and key.rpartition(':')[2] == 'controller':
            named = val.strip().strip('\'"')
        elif flag in ('-r', '--remap') and key.rpartition(':')[2] in ('__node', '__name'):
            node = val
    from_node = controller_of_node(node) if node else None
    if named is not None and from_node is not None and named != from_node:
        raise ValueError(f'-p controller:={named} but the node is {node}: the node of '
                         f'controller {named} is {controller_node(named)}')
    return named if named is not None else from_node


def main(args=None, controller=None):
    """Run the controller node of ``controller`` (a name of the registry).

    None: the one the command line names (:func:`controller_from_args`); the entry point
    of the generic ``controller`` executable.
    """
    if controller is None:
        try:
            controller = controller_from_args(sys.argv if args is None else args)
        except ValueError as exc:
            sys.stderr.write(f'[controller] cannot start: {exc}\n')
            return int(NodeExit.BAD_PARAMETER)
    if controller is None:
        try:
            names = ', '.join(available_controllers())
        except ConfigError as exc:
            names = str(exc)
        sys.stderr.write('[controller] cannot start: name the controller: --ros-args -p '
                         f'controller:=NAME (installed: {names})\n')
        return int(NodeExit.BAD_PARAMETER)
    return run_node(functools.partial(ControllerNode, controller), args)


def afsmc_main(args=None):
    """Entry point of ``afsmc_controller``."""
    return main(args, 'afsmc')


def lqr_main(args=None):
    """Entry point of ``lqr_controller``."""
    return main(args, 'lqr')


def lqi_main(args=None):
    """Entry point of ``lqi_controller``."""
    return main(args, 'lqi')


if __name__ == '__main__':
    sys.exit(main())
