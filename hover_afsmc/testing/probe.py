"""A test-side rclpy node in its own context and domain: records topics, calls services."""

import collections
import itertools
import os
import threading
import time

import rclpy
from builtin_interfaces.msg import Time
from std_msgs.msg import Header
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import deserialize_message
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy

from hover_afsmc.recording.cdr import read_clock
from hover_afsmc.ros.diagnostics import time_origin as status_origin
from hover_afsmc.ros.qos import SLOW_QOS


def _lanes():
    """Return (lane, lanes, run): pytest-xdist's workers of one run take every n-th domain."""
    worker = os.environ.get('PYTEST_XDIST_WORKER', '')
    lanes = int(os.environ.get('PYTEST_XDIST_WORKER_COUNT', '1') or 1)
    if worker.startswith('gw') and lanes > 1:
        return int(worker[2:]), lanes, os.getppid()      # the workers' parent: the run
    return 0, 1, os.getpid()


_LANE, _LANES, _RUN = _lanes()
_DOMAINS = itertools.count()


def plant_step(stamp, origin_ns=0, dt_ns=1_000_000):
    """Plant step k of a message stamp (builtin_interfaces/Time) or of ns."""
    ns = stamp if isinstance(stamp, int) else stamp.sec * 1_000_000_000 + stamp.nanosec
    return (ns - origin_ns + dt_ns // 2) // dt_ns


def fresh_domain():
    """Return a ROS_DOMAIN_ID not used by another test of this run (10..99)."""
    return 10 + ((_RUN % 40) * 2 + _LANE + _LANES * next(_DOMAINS)) % 90


class Probe:
    """Subscribe to topics of a namespace and keep every message, on a spinning thread.

    The subscriptions are raw: a callback only keeps the bytes, and :meth:`take`
    deserializes them (with rclpy).  Decoding in the callback made this probe, which
    shares the 2-core machine with the loop under test, fall behind a 1 kHz loop running
    at real-time priority.
    """

    def __init__(self, domain_id, topics, name='probe', pace=None, reliable=True):
        """Listen to ``topics`` ({name: type}); ``pace``: (state topic, progress topic).

        ``reliable=False`` makes the probe a best-effort observer, as a dashboard is: one
        that falls behind a realtime loop skips samples instead of waiting for the
        reliable protocol to repair them (a lagging reliable reader slowed to a few tens
        of messages per second on a busy machine).

        With ``pace``, the probe reports the newest state it holds on the progress topic,
        as a recorder does, so that a lockstep plant never runs more than its
        ``max_record_lag`` ahead of it: on a busy machine an endless lockstep loop outran
        the probe until the plant's writers dropped what the probe had not yet taken.
        """
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = Node(name, context=self.context)
        self.messages = collections.defaultdict(list)
        self.types = dict(topics)
        self._clients = {}
        self._decoded = collections.defaultdict(list)    # by topic, for take(): its caller only
        qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE if reliable
                         else ReliabilityPolicy.BEST_EFFORT)
        for topic, msg_type in topics.items():
            self.node.create_subscription(msg_type, topic,
                                          lambda m, t=topic: self._keep(t, m), qos, raw=True)
        self._pace_topic, self._newest_state, self._reported = None, None, None
        if pace is not None:
            self._pace_topic = pace[0]
            self._progress = self.node.create_publisher(Header, pace[1], SLOW_QOS)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._stop = False
        self._thread.start()

    def _keep(self, topic, msg):
        with self._lock:
            self.messages[topic].append((time.monotonic(), msg))
        if topic == self._pace_topic:
            self._newest_state = read_clock(msg)    # header.stamp, ns

    def _spin(self):
        while not self._stop and self.context.ok():
            self.executor.spin_once(timeout_sec=0.02)
            if self._pace_topic is not None and self._newest_state != self._reported:
                self._reported = self._newest_state
                sec, nanosec = divmod(self._reported, 1_000_000_000)
                self._progress.publish(Header(stamp=Time(sec=sec, nanosec=nanosec),
                                              frame_id=self.node.get_fully_qualified_name()))

    def count(self, topic):
        """Count the messages received on ``topic`` so far."""
        with self._lock:
            return len(self.messages[topic])

    def take(self, topic):
        """Return the (wall time, message) pairs received on ``topic``, deserialized."""
        decoded = self._decoded[topic]
        with self._lock:
            new = self.messages[topic][len(decoded):]
        msg_type = self.types[topic]
        decoded.extend((t, deserialize_message(data, msg_type)) for t, data in new)
        return list(decoded)

    def time_origin(self, topic, timeout=10.0):
        """Return the plant's time origin (ns) from the latest fault_status message."""
        def origin():
            for _, msg in reversed(self.take(topic)):
                value = status_origin(msg)
                if value is not None:
                    return value
            return None
        value = self.wait_for(lambda: origin() is not None, timeout) and origin()
        assert value is not None, f'no time origin on {topic}'
        return value

    def wait_for(self, predicate, timeout):
        """Poll ``predicate()`` until true or timeout; returns its last value."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            v = predicate()
            if v:
                return v
            time.sleep(0.1)
        return predicate()

    def wait_for_count(self, topic, predicate, count, timeout):
        """Wait until ``count`` messages of ``topic`` satisfy ``predicate(t, msg)``.

        Only the messages new since the last poll are looked at: a predicate over every
        message so far, polled while thousands arrive, starved this probe's own thread.
        """
        seen, hits = 0, 0
        end = time.monotonic() + timeout
        while True:
            messages = self.take(topic)
            hits += sum(1 for t, m in messages[seen:] if predicate(t, m))
            seen = len(messages)
            if hits >= count or time.monotonic() > end:
                return hits >= count
            time.sleep(0.1)

    def call(self, srv_type, name, request, timeout=10.0, keep=False):
        """Call a service and wait for the response (None on timeout).

        ``keep``: keep the client for the next call of this service, so that the next call
        does not wait for discovery again (a call timed against the loop).
        """
        client = self._clients.get(name) or self.node.create_client(srv_type, name)
        if keep:
            self._clients[name] = client
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                return None
            future = client.call_async(request)
            end = time.monotonic() + timeout
            while not future.done() and time.monotonic() < end:
                time.sleep(0.01)
            return future.result() if future.done() else None
        finally:
            if name not in self._clients:
                self.node.destroy_client(client)

    def close(self):
        """Stop spinning, destroy the node and shut the context down."""
        self._stop = True
        self._thread.join(timeout=2.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def parameters(**fields):
    """rcl_interfaces/Parameter messages from keyword values (types as Python gives)."""
    return [Parameter(k, value=v).to_parameter_msg() for k, v in fields.items()]
