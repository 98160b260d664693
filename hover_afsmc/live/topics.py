"""What the live view serves of each loop, and how it thins it out: pure, no DDS.

Every loop topic of the bags (:data:`hover_afsmc.interfaces.RECORDED_TOPICS`) becomes one
WebSocket channel of the same name, with the bag's schema (``ros2msg``, the text rosbag2
writes) and the bag's bytes (``cdr``).  A channel is thinned out by the stamp that leads
each of these messages (plant time in lockstep), so that what a viewer gets does not depend
on how fast the machine is.
"""

from dataclasses import dataclass
import math
from typing import Dict, FrozenSet, Iterable, List, Optional, Sequence

from hover_afsmc.interfaces import LOOP_TOPIC_TYPES, RECORDED_TOPICS

#: The loops of the paper's experiment (``plan_graph`` puts each in its own namespace).
DEFAULT_NAMESPACES = ('/afsmc', '/lqr')

#: Messages per second of plant time on each channel; 0 = every message.  The fast topics
#: at a plot's resolution, the diagnostics as they come (they are 1 Hz or on a change).
DEFAULT_RATES: Dict[str, float] = {
    'state': 50.0, 'true_state': 50.0, 'reference': 50.0, 'rotor_command': 50.0,
    'applied_thrust': 50.0, 'clock': 10.0, 'fault_status': 0.0, 'loop_stats': 0.0}

#: Topics the view takes only while the loop's plant has started: the plant counts the
#: readers of ``state`` (and, in lockstep, of ``clock``) before its first step, and a
#: viewer must never be one of them.  The others follow for one rule: before the start
#: there is nothing to see on them.
GATED = frozenset(t for t in RECORDED_TOPICS if t != 'fault_status')

#: The watchdog's message of a plant that has not started (ros/diagnostics.py).
_WAITING = 'waiting for a controller'
_WATCHDOG = 'plant_sim: command watchdog'


@dataclass(frozen=True)
class LiveTopic:
    """One channel of the live view: a loop topic under its full name.

    Attributes
    ----------
    topic : str
        The ROS topic and the channel's topic, e.g. ``/afsmc/state``.
    loop : str
        The loop's namespace, ``/afsmc``.
    name : str
        The name relative to the loop, ``state``.
    type_name : str
        ``sensor_msgs/msg/JointState``: the schema name, as in the bags.

    """

    topic: str
    loop: str
    name: str
    type_name: str

    @property
    def gated(self) -> bool:
        """Tell whether the view takes this topic only after the plant's start."""
        return self.name in GATED


def check_namespaces(namespaces: Sequence[str]) -> List[str]:
    """Return the namespaces, each ``/name``; ValueError naming a bad one."""
    out = []
    if not namespaces or not any(namespaces):
        raise ValueError('give at least one namespace, e.g. [/afsmc]')
    for ns in namespaces:
        body = ns.strip('/')
        parts = body.split('/') if body else []
        if not ns.startswith('/') or not parts or not all(
                p and (p[0].isalpha() or p[0] == '_') and p.replace('_', '').isalnum()
                for p in parts):
            raise ValueError(f'{ns!r} is not an absolute ROS namespace such as /afsmc')
        if '/' + body in out:
            raise ValueError(f'{ns!r} is given twice')
        out.append('/' + body)
    return out


def live_topics(namespaces: Iterable[str]) -> List[LiveTopic]:
    """Return the channels of the loops in ``namespaces``: every recorded topic of each."""
    return [LiveTopic(f'{ns}/{name}', ns, name, LOOP_TOPIC_TYPES[name])
            for ns in namespaces for name in RECORDED_TOPICS]


def queue_depth(rate: float, wake_period: float, dt: float = 0.001) -> int:
    """Return the reader queue that a channel of ``rate`` Hz needs, woken every ``wake_period``.

    The view takes its messages in batches: at a rate of one message per two wake-ups or
    less, the newest few suffice (every cell of ``1 / rate`` sees a wake-up, and older
    messages are overwritten in the reader, never taken); every message (rate 0) or a
    faster rate needs two wake-ups' worth at a loop period of ``dt``.
    """
    if rate > 0 and 2.0 * rate * wake_period <= 1.0:
        return 5
    return 2 * int(math.ceil(wake_period / dt)) + 5


class Decimator:
    """Pass at most one message per ``1 / rate`` of stamp time; every message at rate 0.

    The stamp axis is cut into cells of ``1 / rate`` from 0, and the first message seen
    in a cell passes: the same stamps pass whatever the machine's speed (in lockstep, the
    state of every 20th step at 50 Hz and dt 1 ms).  A message that repeats the stamp of
    the last one passed is dropped (a lockstep plant publishing its step again); a stamp
    that goes back (a new run) starts over.
    """

    def __init__(self, rate: float):
        self.period_ns = 0
        self.set_rate(rate)
        self.last: Optional[int] = None

    def set_rate(self, rate: float) -> None:
        """Change the rate (Hz of stamp time; 0 = every message)."""
        if not rate >= 0 or not math.isfinite(rate):
            raise ValueError(f'rate must be >= 0 Hz, got {rate!r}')
        self.period_ns = int(round(1e9 / rate)) if rate > 0 else 0

    def accept(self, stamp_ns: int) -> bool:
        """Tell whether the message stamped ``stamp_ns`` passes; note it if so."""
        last = self.last
        if last is not None and stamp_ns == last:
            return False
        if last is not None and stamp_ns > last and self.period_ns \
                and stamp_ns // self.period_ns == last // self.period_ns:
            return False
        self.last = stamp_ns
        return True


def plant_started(fault_status) -> Optional[bool]:
    """Tell from a ``fault_status`` DiagnosticArray whether its plant has started stepping.

    None if the message has no watchdog status (not a plant's fault_status).
    """
    for status in fault_status.status:
        if status.name == _WATCHDOG:
            return status.message != _WAITING
    return None


class LoopGate:
    """When the view may take a loop's gated topics: after its plant's start, until it goes.

    Opens on a ``fault_status`` that says the plant steps, closes when the set of
    ``state`` publishers changes (the plant exited, a new plant appeared): a new plant
    counts its readers before its first step, so the view waits for that plant's word.
    A change counts once two looks in a row see it: on a busy machine one look at the
    graph can miss a publisher that is there.
    """

    def __init__(self):
        self.publishers: Optional[FrozenSet[bytes]] = None
        self.started = False
        self._seen: Optional[FrozenSet[bytes]] = None

    @property
    def open(self) -> bool:
        """Tell whether the gated topics may be taken now."""
        return self.started and bool(self.publishers)

    def on_status(self, started: Optional[bool]) -> None:
        """Take the word of a fault_status (see :func:`plant_started`)."""
        if started is not None:
            self.started = started

    def on_publishers(self, gids: FrozenSet[bytes]) -> bool:
        """Take the current ``state`` publishers; return True if the gate just closed."""
        was = self.open
        if gids == self.publishers:
            self._seen = None
        elif self.publishers is None:
            # At the first look the plant that sent a status seen already is this one.
            self.publishers = gids
        elif gids == self._seen:
            self.publishers, self.started, self._seen = gids, False, None
        else:
            self._seen = gids
        return was and not self.open
