"""``bag_replay``: republish a bag's topics with their original timing, like ros2 bag play.

``bag_replay BAG [--rate R] [--loop] [--start-offset S] [--topics T ...] [--clock HZ]
[--remap-ns NS] [--wait-for-subscribers N [--wait-timeout S]]``.  Messages are published
serialized, exactly as recorded; each topic's
type comes from the bag's schema.  A missing, empty, truncated or foreign file gives one
line naming the file and what is wrong, and exit code 2.
"""

import sys
import time

import numpy as np
import rclpy
from rclpy.duration import Duration
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from hover_afsmc.cli import OneLineParser
from hover_afsmc.recording.bag import bag_topics, BagError, read_raw
from hover_afsmc.recording.msgdefs import message_class


def build_parser():
    """Command-line parser of ``bag_replay``."""
    p = OneLineParser(prog='bag_replay', description=__doc__.split('\n')[0])
    p.add_argument('bag', help='bag directory or .mcap file')
    p.add_argument('--rate', type=float, default=1.0, help='speed factor (default 1)')
    p.add_argument('--loop', action='store_true', help='start again at the end')
    p.add_argument('--start-offset', type=float, default=0.0, help='s into the bag to start')
    p.add_argument('--topics', nargs='+', help='only these topics')
    p.add_argument('--clock', type=float, default=0.0,
                   help='publish /clock at this rate (Hz) from the bag time; 0 = off')
    p.add_argument('--remap-ns', default='', help='replace the first namespace, e.g. /replay')
    p.add_argument('--wait-for-subscribers', type=int, default=0, metavar='N',
                   help='before the first message, wait (up to --wait-timeout s) until every '
                        'topic has N matched subscribers; 0: wait 0.5 s')
    p.add_argument('--wait-timeout', type=float, default=10.0)
    p.add_argument('--quiet', action='store_true')
    return p


def main(argv=None):
    """Entry point."""
    args = build_parser().parse_args(argv)
    if not args.rate > 0:
        sys.stderr.write('bag_replay: error: --rate must be > 0\n')
        return 2
    if args.wait_for_subscribers < 0 or not args.wait_timeout > 0:
        sys.stderr.write('bag_replay: error: --wait-for-subscribers must be >= 0 and '
                         '--wait-timeout > 0\n')
        return 2
    try:
        topics = bag_topics(args.bag)
    except BagError as exc:
        sys.stderr.write(f'bag_replay: {exc}\n')
        return 2
    if args.topics:
        unknown = sorted(set(args.topics) - set(topics))
        if unknown:
            sys.stderr.write(f'bag_replay: {args.bag}: no topic {unknown[0]} in the bag '
                             f'(it has {", ".join(sorted(topics))})\n')
            return 2
    rclpy.init()
    node = rclpy.create_node('bag_replay')
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)

    def out_name(topic):
        if args.remap_ns:
            parts = topic.split('/', 2)
            return '/' + args.remap_ns.strip('/') + '/' + (parts[2] if len(parts) > 2 else '')
        return topic

    pubs = {t: node.create_publisher(message_class(ty), out_name(t), qos) for t, (ty, _) in
            topics.items() if not args.topics or t in args.topics}
    clock_pub = node.create_publisher(Clock, '/clock', 10) if args.clock > 0 else None
    sent = 0
    lateness = []          # s each publish came after its scheduled time (first pass)
    span = [None, None]    # wall times of the first and last publish
    try:
        if not _wait_for_subscribers(pubs, args.wait_for_subscribers, args.wait_timeout):
            sys.stderr.write(f'bag_replay: error: fewer than {args.wait_for_subscribers} '
                             f'subscriber(s) on some topic after {args.wait_timeout:g} s\n')
            return 2
        while True:
            first = None
            wall0 = None
            next_clock = 0.0
            for topic, _, log_ns, data in read_raw(args.bag, list(pubs)):
                if first is None:
                    first = log_ns + int(args.start_offset * 1e9)
                if log_ns < first:
                    continue
                if wall0 is None:          # the schedule starts at the first message sent
                    wall0 = time.monotonic()
                due = wall0 + (log_ns - first) * 1e-9 / args.rate
                while True:
                    now = time.monotonic()
                    if clock_pub is not None and now >= next_clock:
                        msg = Clock()
                        bag_ns = first + int((now - wall0) * args.rate * 1e9)
                        msg.clock.sec, msg.clock.nanosec = divmod(bag_ns, 1_000_000_000)
                        clock_pub.publish(msg)
                        next_clock = now + 1.0 / args.clock
                    if now >= due:
                        break
                    time.sleep(min(due - now, 0.001))
                pubs[topic].publish(data)
                now = time.monotonic()
                if len(lateness) < 1_000_000:
                    lateness.append(now - due)
                span[0] = span[0] or now
                span[1] = now
                sent += 1
            if not args.loop or not rclpy.ok():
                break
        # A reliable writer destroyed right after its last write can take the last samples
        # with it: wait until every matched subscriber has acknowledged them.
        for pub in pubs.values():
            pub.wait_for_all_acked(Duration(seconds=args.wait_timeout))
    except KeyboardInterrupt:
        pass
    except BagError as exc:
        sys.stderr.write(f'bag_replay: {exc}\n')
        return 2
    finally:
        if not args.quiet:
            sys.stderr.write(f'bag_replay: published {sent} messages from {args.bag}'
                             f'{_timing(lateness, span)}\n')
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _wait_for_subscribers(pubs, n, timeout):
    """Wait until every publisher has ``n`` matched subscriptions (n 0: just 0.5 s)."""
    if n <= 0:
        time.sleep(0.5)       # let subscribers match before the first message
        return True
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if all(pub.get_subscription_count() >= n for pub in pubs.values()):
            time.sleep(0.1)   # the subscriber's side of the match, too
            return True
        time.sleep(0.01)
    return False


def _timing(lateness, span):
    """Summarize the replay's own timing for the last line: lateness percentiles, span."""
    if not lateness:
        return ''
    p50, p90 = np.percentile(lateness, [50, 90]) * 1e3
    return (f'; lateness against the schedule p50 {p50:.3f} ms, p90 {p90:.3f} ms, '
            f'max {max(lateness) * 1e3:.3f} ms; span {span[1] - span[0]:.3f} s')


if __name__ == '__main__':
    sys.exit(main())
