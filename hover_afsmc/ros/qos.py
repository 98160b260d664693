"""QoS profiles of the loop's topics, and their rosbag2 spelling."""

from typing import Any, Dict

from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile
from rclpy.qos import ReliabilityPolicy

#: Publishers of the loop's topics: RELIABLE, and a writer history of 1 s at 1 kHz.  A
#: reliable writer drops a sample that falls out of its history even when a reader has
#: not acknowledged it, so the depth is what lets a slower reader (the recorder) lag by up
#: to a second without losing anything.
PUB_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
#: Subscriptions inside the loop: RELIABLE (lockstep waits on every sample), short queue.
LOOP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
#: The controller's reference subscription: a batch of samples arrives at once (the
#: reference generator publishes ahead), and a short queue would drop its first ones.
BATCH_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
#: fault_status: latched, so that a late joiner (a dashboard, a restarted node) gets the
#: plant's current fault state and its time origin at once.
STATUS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Low-rate topics (loop_stats, record_progress).
SLOW_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
#: The recorder's readers: every sample, and KEEP_ALL so that a full reader queue holds
#: samples back (unacknowledged) instead of overwriting the oldest.
RECORD_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)

_INFINITE_NS = 9223372036854775807


def _duration(d) -> Dict[str, int]:
    """Return rosbag2's {sec, nsec} of a Duration; 'infinite' as rmw spells it."""
    ns = d.nanoseconds if hasattr(d, 'nanoseconds') else int(d)
    if ns <= 0 or ns >= 0x7FFFFFFF * 1_000_000_000:
        ns = _INFINITE_NS
    sec, nsec = divmod(ns, 1_000_000_000)
    return {'sec': sec, 'nsec': nsec}


def _policy(value) -> str:
    """Return rmw's name of a QoS policy (``keep_last``, ``transient_local``...)."""
    name = getattr(value, 'name', str(value)).lower()
    return 'unknown' if name == 'unknown' else name


def rosbag2_profile(qos: QoSProfile) -> Dict[str, Any]:
    """Return one entry of rosbag2's ``offered_qos_profiles`` (metadata version 9)."""
    liveliness = qos.liveliness
    if liveliness is None:
        liveliness = LivelinessPolicy.AUTOMATIC
    return {'history': _policy(qos.history), 'depth': int(qos.depth),
            'reliability': _policy(qos.reliability), 'durability': _policy(qos.durability),
            'deadline': _duration(qos.deadline), 'lifespan': _duration(qos.lifespan),
            'liveliness': _policy(liveliness),
            'liveliness_lease_duration': _duration(qos.liveliness_lease_duration),
            'avoid_ros_namespace_conventions': bool(qos.avoid_ros_namespace_conventions)}
