"""A controller node of the Hover loop in plain rclpy and standard messages, nothing else.

It knows the loop only by its wire protocol (docs/protocol.md), and imports nothing of
hover_afsmc: a PD law per axis, allocated to the four rotors by the right inverse of L of
(12).  Run it in a loop's namespace::

    python plain_controller.py --ros-args -r __ns:=/afsmc -p timing_mode:=lockstep

``law`` is importable, so that a test runs the same law offline.
"""

import sys

import numpy as np
import rclpy
import rclpy.executors
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

KP = np.array([10.0, 10.0, 4.0])     # N/rad
KD = np.array([2.7, 2.7, 1.1])       # N s/rad


def allocation_inverse(yaw_ratio=1.0):
    """Return L^T (L L^T)^-1 (4, 3) for L of (12) with the yaw row scaled by C_D/K_p."""
    r = yaw_ratio
    L = np.array([[1.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, -1.0], [r, -r, r, -r]])
    return L.T @ np.linalg.inv(L @ L.T)


L_INV = allocation_inverse()


def law(angles, rates, y_d, dy_d):
    """Return the rotor forces (4,) in N for the measured angles and rates, the reference."""
    nu = KP * (y_d - angles) + KD * (dy_d - rates)
    return nu @ L_INV.T


def _key(msg):
    """Return a message's stamp as (sec, nanosec): how states and references are matched."""
    return (msg.header.stamp.sec, msg.header.stamp.nanosec)


def _reliable(depth, latched=False):
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                  else DurabilityPolicy.VOLATILE))


class PlainController(Node):
    """state + reference -> rotor_command, by the protocol alone."""

    def __init__(self):
        super().__init__('plain_controller')
        self.mode = self.declare_parameter('timing_mode', 'lockstep').value
        self.volts_per_newton = None          # 1/K_f on the hardware rig, from the plant
        self.refs = {}                        # stamp -> (y_d, dy_d), lockstep
        self.newest = None                    # (stamp, y_d, dy_d), realtime
        self.waiting = None                   # a state waiting for its reference
        self.last = None                      # (stamp, command) of the last answer
        self.pub = self.create_publisher(JointState, 'rotor_command', _reliable(1000))
        self.create_subscription(JointState, 'state', self.on_state, _reliable(10))
        self.create_subscription(JointState, 'reference', self.on_reference, _reliable(200))
        self.create_subscription(DiagnosticArray, 'fault_status', self.on_status,
                                 _reliable(1, latched=True))

    def on_status(self, msg):
        """Check the loop configuration the plant publishes; refuse another timing mode."""
        for status in msg.status:
            if status.name == 'plant_sim: configuration':
                config = {kv.key: kv.value for kv in status.values}
                if config.get('timing_mode') != self.mode:
                    self.get_logger().error(f'the plant runs {config.get("timing_mode")}, '
                                            f'this node {self.mode}')
                    raise SystemExit(2)
                if config.get('rotor_command_unit') not in (None, 'N'):
                    self.get_logger().error('this node commands forces (N) only')
                    raise SystemExit(2)

    def on_reference(self, msg):
        """Keep each reference by its stamp (lockstep), or the newest (realtime)."""
        key = _key(msg)
        y_d = np.array(msg.position)
        dy_d = np.array(msg.velocity) if len(msg.velocity) == 3 else np.zeros(3)
        if self.mode == 'realtime':
            if self.newest is None or key >= self.newest[0]:
                self.newest = (key, y_d, dy_d)
            return
        self.refs[key] = (y_d, dy_d)
        if self.waiting is not None and self.waiting[0] in self.refs:
            state, self.waiting = self.waiting[1], None
            self.answer(state, *self.refs.pop(_key(state)))

    def on_state(self, msg):
        """Answer state k with stamp k: with reference k (lockstep) or the newest."""
        key = _key(msg)
        if self.mode == 'realtime':
            if self.newest is not None:
                self.answer(msg, self.newest[1], self.newest[2])
            return
        if self.last is not None and self.last[0] == key:
            self.pub.publish(self.last[1])    # the plant published step k again
            return
        if key in self.refs:
            self.answer(msg, *self.refs.pop(key))
        else:
            self.waiting = (key, msg)

    def answer(self, state, y_d, dy_d):
        """Publish the rotor forces for ``state``, stamped with its stamp."""
        u = law(np.array(state.position), np.array(state.velocity), y_d, dy_d)
        cmd = JointState()
        cmd.header.stamp = state.header.stamp
        cmd.name = ['rotor_r', 'rotor_f', 'rotor_l', 'rotor_b']
        cmd.effort = [float(v) for v in u]
        self.pub.publish(cmd)
        self.last = (_key(state), cmd)


def main():
    """Spin the node until Ctrl-C or SIGTERM."""
    rclpy.init(args=sys.argv)
    node = PlainController()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
