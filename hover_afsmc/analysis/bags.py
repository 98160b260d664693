"""Turn a recorded bag back into a :class:`~hover_afsmc.core.simulator.Trajectory`.

Needs no ROS runtime: the MCAP is read with ``mcap`` and the CDR messages decoded with
the ``rosbags`` type store for Jazzy.  Samples are aligned by step, from their header
stamps (step k = (stamp - origin) / dt, the origin from the plant's fault_status), exactly
as the offline CSV lays them out.
"""

from dataclasses import dataclass
import functools
import json
import pathlib
from typing import Any, Dict, Iterable, Iterator, Optional, Tuple

import numpy as np
from rosbags.typesys import get_typestore, Stores

from hover_afsmc.core._types import StrPath
from hover_afsmc.core.simulator import ExitReason, Trajectory
from hover_afsmc.core.stepper import StepClock
from hover_afsmc.interfaces import TIME_ORIGIN_KEY
from hover_afsmc.recording.bag import BagError, bag_topics, read_metadata, read_raw

REQUIRED = ('state', 'reference', 'rotor_command', 'applied_thrust')


@dataclass
class RecordedRun:
    """One closed loop read from a bag."""

    path: pathlib.Path
    scenario: str
    controller: str
    mode: str
    context: Dict[str, Any]
    trajectory: Trajectory
    fault_time: Optional[float]
    missing_steps: int

    @property
    def label(self) -> str:
        """Return ``scenario/controller``."""
        return f'{self.scenario}/{self.controller}'


@functools.lru_cache(maxsize=1)
def _typestore() -> Any:
    # Built once: decode() is called per message, and the store is only read.
    return get_typestore(Stores.ROS2_JAZZY)


def messages(path: StrPath, topics: Optional[Iterable[str]], ordered: bool = True
             ) -> Iterator[Tuple[str, int, Any]]:
    """Decode the messages of ``topics`` in a bag, in log-time order (or the file's).

    Yields
    ------
    (topic, log time in ns, message) : (str, int, rosbags message)

    """
    store = _typestore()
    for topic, type_name, log_ns, raw in read_raw(path, topics, ordered):
        yield topic, log_ns, store.deserialize_cdr(raw, type_name)


def time_origin(path: StrPath, status_topic: Optional[str]) -> int:
    """Return the plant's time origin (ns) from the bag's fault_status; 0 if none says.

    In lockstep stamps are plant time (origin 0); in realtime they are ROS time and the
    plant's status carries the stamp of its step 0.
    """
    if status_topic is None:
        return 0
    return origin_of(msg for _, _, msg in messages(path, [status_topic]))


def origin_of(statuses: Iterable[Any]) -> int:
    """Return the time origin (ns) of the first decoded fault_status carrying one; 0 if none."""
    for msg in statuses:
        for status in msg.status:
            for kv in status.values:
                if kv.key == TIME_ORIGIN_KEY and kv.value:
                    return int(kv.value)
    return 0


def decode(raw: bytes, type_name: str) -> Any:
    """Decode one CDR message of ``type_name`` (``diagnostic_msgs/msg/DiagnosticArray``)."""
    return _typestore().deserialize_cdr(raw, type_name)


def load_run(path: StrPath, dt: Optional[float] = None) -> RecordedRun:
    """Read a bag of one closed loop.

    On the hardware rig the trajectory's state is ``true_state`` (the report's errors are
    the truth's) and ``y`` what the sensors gave (``state``).  ``dt`` defaults to the
    plant's, from the bag's run context (1 ms without one).

    Raises
    ------
    BagError
        If the file is not a complete ros2 MCAP bag, or lacks the loop's topics.

    """
    path = pathlib.Path(path)
    topics = bag_topics(path)
    by_name: Dict[str, str] = {}
    for topic in topics:
        by_name.setdefault(topic.rsplit('/', 1)[-1], topic)
    missing = [t for t in REQUIRED if t not in by_name or topics[by_name[t]][1] == 0]
    if missing:
        raise BagError(f'{path}: not a hover_afsmc loop bag: no messages on '
                       f'{", ".join(missing)} (topics: {", ".join(sorted(topics)) or "none"})')
    meta = read_metadata(path).get('hover_afsmc', {})
    context: Dict[str, Any] = {}
    for key, v in meta.items():
        try:
            context[key] = json.loads(v)
        except ValueError:
            context[key] = v
    if dt is None:
        dt = float(((context.get('parameters') or {}).get('plant_sim') or {}).get('dt', 1e-3))
    clock = StepClock(dt, time_origin(path, by_name.get('fault_status')))
    kinds = REQUIRED + (('true_state',) if topics.get(by_name.get('true_state', ''),
                                                      (None, 0))[1] else ())
    wanted = {by_name[t]: t for t in kinds}
    # A step's first message by log time counts (a repeated one is a replay of it).
    first: Dict[str, Dict[int, Tuple[int, Any]]] = {t: {} for t in kinds}
    for topic, log_ns, msg in messages(path, wanted, ordered=False):
        st = msg.header.stamp
        k = clock.step_of(st.sec * 1_000_000_000 + st.nanosec)
        kind = wanted[topic]
        seen = first[kind].get(k)
        if seen is not None and seen[0] <= log_ns:
            continue
        if kind in ('state', 'reference', 'true_state'):
            first[kind][k] = (log_ns, (np.asarray(msg.position, float),
                                       np.asarray(msg.velocity, float)))
        else:
            first[kind][k] = (log_ns, np.asarray(msg.effort, float))
    data = {kind: {k: v for k, (_, v) in by_step.items()} for kind, by_step in first.items()}
    steps = sorted(set(data['state']) & set(data['rotor_command'])
                   & set(data['applied_thrust']) & set(data['reference']))
    if not steps:
        raise BagError(f'{path}: no step has state, reference, command and applied thrust')
    n = steps[-1] + 1
    complete = [k for k in range(n) if k in data['state'] and k in data['rotor_command']
                and k in data['applied_thrust'] and k in data['reference']]
    truth = 'true_state' in data
    if truth:
        complete = [k for k in complete if k in data['true_state']]
    ks = np.array(complete)
    x = np.empty((len(ks), 6))
    y = np.empty((len(ks), 6)) if truth else None
    for i, k in enumerate(complete):
        x[i, 0::2], x[i, 1::2] = data['true_state' if truth else 'state'][k]
        if y is not None:
            y[i, 0::2], y[i, 1::2] = data['state'][k]
    ref = np.array([data['reference'][k][0] for k in complete])
    u = np.array([data['rotor_command'][k] for k in complete])
    f = np.array([data['applied_thrust'][k] for k in complete])
    scenario = context.get('scenario') or path.name.rsplit('_', 1)[0]
    controller = context.get('controller') or path.name.rsplit('_', 1)[-1]
    params = context.get('scenario_parameters') or {}
    faults = params.get('faults') or []
    fault_time = min((fl['at'] for fl in faults), default=None)
    traj = Trajectory(ks * dt, x, ref, u, f, ExitReason.COMPLETED, controller,
                      params.get('name', scenario), y)
    return RecordedRun(path, scenario, controller, context.get('mode', ''), context, traj,
                       fault_time, n - len(ks))
