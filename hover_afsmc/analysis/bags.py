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
import numpy.typing as npt
from rosbags.typesys import get_typestore, Stores

from hover_afsmc.core._types import StrPath
from hover_afsmc.core.simulator import ExitReason, Trajectory
from hover_afsmc.core.stepper import StepClock
from hover_afsmc.interfaces import TIME_ORIGIN_KEY
from hover_afsmc.recording.bag import BagError, bag_topics, read_by_topic, read_metadata
from hover_afsmc.recording.bag import read_raw
from hover_afsmc.recording.cdr import CdrError, read_joint_states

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
    raw = read_by_topic(path, wanted)
    rows: Dict[str, Tuple[npt.NDArray[np.int64], Tuple[npt.NDArray[np.float64], ...]]] = {}
    for topic, (logs, datas) in raw.items():
        kind = wanted[topic]
        if not datas:
            raise BagError(f'{path}: no message on {topic} could be read, though the file '
                           'counts some')
        try:
            stamps, position, velocity, effort = read_joint_states(datas)
        except CdrError as exc:
            raise BagError(f'{path}: {kind}: {exc}') from None
        k = clock.steps_of(stamps)
        # A step's first message by log time counts (a repeated one is a replay of it).
        order = np.lexsort((np.asarray(logs, dtype=np.int64), k))
        first = order[np.r_[True, k[order][1:] != k[order][:-1]]] if len(k) else order
        first = first[k[first] >= 0]
        if kind in ('state', 'reference', 'true_state'):
            if position.shape[1] != 3 or velocity.shape[1] != 3:
                raise BagError(f'{path}: {kind}: {position.shape[1]} positions and '
                               f'{velocity.shape[1]} velocities a message, not 3')
            rows[kind] = k[first], (position[first], velocity[first])
        else:
            rows[kind] = k[first], (effort[first],)
    steps = functools.reduce(np.intersect1d, (rows[t][0] for t in REQUIRED))
    if not len(steps):
        raise BagError(f'{path}: no step at or after the time origin has state, reference, '
                       'command and applied thrust')
    n = int(steps[-1]) + 1
    truth = 'true_state' in rows
    ks = np.intersect1d(steps, rows['true_state'][0]) if truth else steps

    def at(kind: str, j: int) -> npt.NDArray[np.float64]:
        """Return signal j of ``kind`` at the complete steps ``ks``."""
        kept, values = rows[kind]
        return values[j][np.searchsorted(kept, ks)]

    x = np.empty((len(ks), 6))
    source = 'true_state' if truth else 'state'
    x[:, 0::2], x[:, 1::2] = at(source, 0), at(source, 1)
    y = None
    if truth:
        y = np.empty((len(ks), 6))
        y[:, 0::2], y[:, 1::2] = at('state', 0), at('state', 1)
    ref = at('reference', 0)
    u = at('rotor_command', 0)
    f = at('applied_thrust', 0)
    scenario = context.get('scenario') or path.name.rsplit('_', 1)[0]
    controller = context.get('controller') or path.name.rsplit('_', 1)[-1]
    params = context.get('scenario_parameters') or {}
    if not isinstance(params, dict):
        raise BagError(f'{path}: the scenario parameters in its metadata are not readable')
    faults = params.get('faults') or []
    fault_time = min((fl['at'] for fl in faults), default=None)
    traj = Trajectory(ks * dt, x, ref, u, f, ExitReason.COMPLETED, controller,
                      params.get('name', scenario), y)
    return RecordedRun(path, scenario, controller, context.get('mode', ''), context, traj,
                       fault_time, n - len(ks))
