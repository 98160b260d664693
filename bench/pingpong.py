"""The floor of a lockstep step: raw ping-pong of ~150 B messages, back to back.

``pingpong.py --executor events|loop --processes 1|2 --seconds S`` prints round trips per
second and the CPU per round trip.  One side publishes ``ping`` and waits for ``pong``;
the other answers each ping at once.  Nothing else runs: this is what DDS and the
executor cost per hop, the least a lockstep step between nodes can take.
"""

import argparse
import os
import resource
import subprocess
import sys
import time

PAYLOAD = b'\x00\x01\x00\x00' + bytes(148)


def _cpu():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _executor(kind, context=None):
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    from hover_afsmc.ros.executor import LoopExecutor
    return LoopExecutor(context)


class _Spinner:
    """Drive either executor until a condition holds."""

    def __init__(self, ex, kind, context):
        self.ex, self.kind, self.context = ex, kind, context

    def until(self, done, deadline):
        from rclpy.executors import ExternalShutdownException
        # A SIGTERM (the pinger stopping the ponger) shuts the context down: stop there.
        while not done() and time.monotonic() < deadline and self.context.ok():
            try:
                self.ex.spin_once(timeout_sec=0.1)
            except ExternalShutdownException:
                return


def _nodes(role, qos):
    from rclpy.node import Node
    from std_msgs.msg import UInt8MultiArray

    class Pinger(Node):
        def __init__(self):
            super().__init__('pinger')
            self.count = 0
            self.pub = self.create_publisher(UInt8MultiArray, 'ping', qos)
            self.create_subscription(UInt8MultiArray, 'pong', self.on_pong, qos, raw=True)

        def on_pong(self, data):
            self.count += 1
            self.pub.publish(PAYLOAD)

    class Ponger(Node):
        def __init__(self):
            super().__init__('ponger')
            self.pub = self.create_publisher(UInt8MultiArray, 'pong', qos)
            self.create_subscription(UInt8MultiArray, 'ping', self.pub.publish, qos, raw=True)

    return {'ping': Pinger, 'pong': Ponger}[role]


def run(role, kind, seconds, both=False):
    """Run one side (or both in one process); the pinger prints its figures."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.utilities import get_default_context
    rclpy.init()
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    ex = _executor(kind)
    nodes = [_nodes('ping', qos)()] + ([_nodes('pong', qos)()] if both else [])
    if role == 'pong':
        nodes = [_nodes('pong', qos)()]
    for n in nodes:
        ex.add_node(n)
    spin = _Spinner(ex, kind, get_default_context())
    try:
        if role == 'pong':
            spin.until(lambda: False, time.monotonic() + seconds + 30)
            return 0
        pinger = nodes[0]
        spin.until(lambda: pinger.pub.get_subscription_count() > 0
                   and pinger.count == 0 and _matched(pinger), time.monotonic() + 30)
        time.sleep(0.5)
        pinger.pub.publish(PAYLOAD)
        spin.until(lambda: pinger.count >= 100, time.monotonic() + 10)
        n0, c0, t0 = pinger.count, _cpu(), time.monotonic()
        spin.until(lambda: False, t0 + seconds)
        n1, c1, t1 = pinger.count, _cpu(), time.monotonic()
        rate = (n1 - n0) / (t1 - t0)
        print(f'{kind:7s} {"1 process" if both else "2 processes":12s} {rate:9.0f} round '
              f'trips/s  {1e6 / max(rate, 1):7.1f} us each  CPU of this process '
              f'{(c1 - c0) / max(n1 - n0, 1) * 1e6:6.1f} us per round trip', flush=True)
        return 0
    finally:
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown()


def _matched(pinger):
    return any(True for _ in pinger.subscriptions) and pinger.pub.get_subscription_count() > 0


def main(argv=None):
    """Run the ping-pong once with the given executor and process layout."""
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--executor', choices=('events', 'loop'), default='events')
    p.add_argument('--processes', type=int, choices=(1, 2), default=2)
    p.add_argument('--seconds', type=float, default=3.0)
    p.add_argument('--role', choices=('ping', 'pong'), default='ping', help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.processes == 1:
        return run('ping', args.executor, args.seconds, both=True)
    if args.role == 'pong':
        return run('pong', args.executor, args.seconds)
    other = subprocess.Popen([sys.executable, __file__, '--role', 'pong', '--executor',
                              args.executor, '--seconds', str(args.seconds)],
                             env=dict(os.environ))
    try:
        return run('ping', args.executor, args.seconds)
    finally:
        other.terminate()
        other.wait(10)


if __name__ == '__main__':
    sys.exit(main())
