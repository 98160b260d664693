"""Every ROS parameter of the loop's nodes, as plain data: one table, no rclpy.

A :class:`NodeParam` carries what a user sees in ``ros2 param describe``: the type (from
the default), a description with the unit, the read-only flag and the allowed range
(:func:`hover_afsmc.ros.parameters.descriptor` turns it into a ParameterDescriptor).  The
nodes declare their parameters from these tables; the run configuration
(:mod:`hover_afsmc.core.runconfig`) checks a parameter file, a scenario and ``-p``
overrides against the same tables before any node starts, so that a bad value is refused
once, in one line, with the same words everywhere.  ``live_view``, a viewer outside the
loop, keeps its own table (:mod:`hover_afsmc.nodes.live_view`).
"""

from dataclasses import dataclass, fields
from typing import Any, Dict, Iterable, Iterator, List, Mapping, Optional, Tuple

from hover_afsmc.core.controllers.registry import available_controllers, design_class
from hover_afsmc.core.controllers.registry import RegistryError
from hover_afsmc.core.params import ParameterError, PLANT_PRESETS, PlantParams
from hover_afsmc.core.params import Range, ReferenceParams
from hover_afsmc.core.rig import CONTROLLER_RIG_FIELDS, RigParams
from hover_afsmc.interfaces import TIMING_MODES


@dataclass(frozen=True)
class NodeParam:
    """One ROS parameter of a node.

    Attributes
    ----------
    name : str
    default : bool, int, float, str or a list of them
        Its type is the parameter's type.
    description : str
        One line; the unit is appended in brackets.
    unit : str
    read_only : bool
        True for what is fixed at start (dt, the timing mode, the plant set...).
    range : Range, optional
        Allowed values of a number (of each element of a list).
    choices : tuple of str, optional
        Allowed values of a string.

    """

    name: str
    default: Any
    description: str
    unit: str = ''
    read_only: bool = False
    range: Optional[Range] = None
    choices: Optional[Tuple[str, ...]] = None

    def check(self, value: Any) -> Any:
        """Validate ``value``'s type and range; raise :class:`ParameterError` naming it."""
        default = self.default
        if isinstance(default, list):
            if not isinstance(value, (list, tuple)):
                raise ParameterError(f'{self.name} must be a list, got {value!r}')
            sample = default[0] if default else None
            for i, v in enumerate(value):
                _check_type(f'{self.name}[{i}]', sample, v)
        else:
            _check_type(self.name, default, value)
        if self.range is not None:
            if isinstance(value, (list, tuple)):
                for i, v in enumerate(value):
                    self.range.check(f'{self.name}[{i}]', v)
            else:
                self.range.check(self.name, value)
        if self.choices and value not in self.choices:
            raise ParameterError(f'{self.name} must be one of {list(self.choices)}, '
                                 f'got {value!r}')
        return value


def _check_type(name: str, default: Any, value: Any) -> None:
    """Refuse a value of another type than the default's (an int may stand for a float)."""
    if default is None:
        return
    if isinstance(default, bool):
        ok = isinstance(value, bool)
        kind = 'true or false'
    elif isinstance(default, int):
        ok = isinstance(value, int) and not isinstance(value, bool)
        kind = 'an integer'
    elif isinstance(default, float):
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        kind = 'a number'
    else:
        ok = isinstance(value, str)
        kind = 'a string'
    if not ok:
        raise ParameterError(f'{name} must be {kind}, got {value!r}')


def ros_value(value: Any) -> Any:
    """Return a value as a ROS parameter holds it (a list for a tuple)."""
    return list(value) if isinstance(value, tuple) else value


def dataclass_params(cls: Any, read_only: Iterable[str] = ()) -> List[NodeParam]:
    """One :class:`NodeParam` per field of the design dataclass ``cls``."""
    out = []
    ro = set(read_only)
    for f in fields(cls):
        meta = f.metadata
        out.append(NodeParam(f.name, ros_value(f.default), meta.get('description', f.name),
                             meta.get('unit', ''), f.name in ro, meta.get('range'),
                             meta.get('choices')))
    return out


#: The ROS parameter every loop node declares for its scheduling in realtime mode.
PRIORITY_PARAMETER = 'realtime_priority'


def priority_param(default: int) -> NodeParam:
    """Return the ``realtime_priority`` parameter of a node (read-only, 0-99)."""
    return NodeParam(PRIORITY_PARAMETER, default,
                     'SCHED_FIFO priority of this process in realtime mode (every thread, '
                     'DDS ones included); 0 = normal scheduling', read_only=True,
                     range=Range(0, 99))


SCENARIO_LABEL = NodeParam(
    'scenario', '', 'the scenario this configuration was resolved from, a label for logs, '
                    'fault_status and bags; it loads nothing (hover_params writes the '
                    "scenario's parameter file)", read_only=True)

DT = NodeParam('dt', 0.001, 'the loop period: RK4 step, control period, one reference sample '
                            'per step', 's', True, Range(0.0, 0.1, True))


def timing_mode_param(what: str) -> NodeParam:
    """Return the ``timing_mode`` parameter of a loop node, saying what it does in each."""
    return NodeParam('timing_mode', 'lockstep', what, read_only=True, choices=TIMING_MODES)


#: The plant set and its constants, as the plant and each controller's model declare them.
#: A constant not given takes the value of the set named by ``plant``.
PLANT_SET = NodeParam('plant', 'paper', 'plant parameter set of (43): every constant not '
                                        'given takes its value from this set',
                      read_only=True, choices=tuple(sorted(PLANT_PRESETS)))
PLANT_CONSTANTS: Tuple[NodeParam, ...] = tuple(dataclass_params(
    PlantParams, read_only=[f.name for f in fields(PlantParams)]))
PLANT_FIELDS: Tuple[str, ...] = tuple(p.name for p in PLANT_CONSTANTS)
#: The rig's stages (core/rig.py): the plant declares them all, a controller the ones of its
#: output stage (its model of the rig: by default the plant's).
RIG_STAGES: Tuple[NodeParam, ...] = tuple(dataclass_params(
    RigParams, read_only=[f.name for f in fields(RigParams)]))
RIG_FIELDS: Tuple[str, ...] = tuple(p.name for p in RIG_STAGES)
CONTROLLER_RIG: Tuple[NodeParam, ...] = tuple(p for p in RIG_STAGES
                                              if p.name in CONTROLLER_RIG_FIELDS)

#: The plant's ROS parameters.
PLANT_PARAMS: Tuple[NodeParam, ...] = (
    SCENARIO_LABEL, PLANT_SET) + PLANT_CONSTANTS + RIG_STAGES + (
    DT,
    timing_mode_param('lockstep (deterministic, steps on each command) or realtime '
                      '(wall-clock timer)'),
    NodeParam('duration', 0.0, 'plant time to run, then exit 0; 0 or -1 = until stopped', 's',
              True, Range(-1.0, 1e6)),
    NodeParam('faults', [''], 'faults scheduled at start, one per entry, each a mapping of '
                              'inject_fault\'s fields, e.g. "{actuator: 2, mode: '
                              'loss_of_effectiveness, effectiveness: 0.5, at: 10.0}"; '
                              "[''] = none", read_only=True),
    NodeParam('max_rotor_force', 20.0, 'the largest force a rotor of the ideal rig produces '
                                       'without an input limit (its equations have none): a '
                                       'fault stuck beyond it is refused; with a limit, or '
                                       "on the hardware rig, the rotor's own maximum applies",
              'N', True, Range(0.0, 1e4, True)),
    NodeParam('watchdog_timeout', 0.05, 'realtime: without a command for this long, the '
                                        'safe input (0 N) is applied', 's', False,
              Range(0.0, 10.0, True)),
    NodeParam('status_period', 1.0, 'time between steady fault_status messages', 's', False,
              Range(0.0, 3600.0, True)),
    NodeParam('stats_period', 1.0, 'realtime: time between loop_stats messages (and the '
                                   'window they cover)', 's', False, Range(0.0, 3600.0, True)),
    NodeParam('start_delay', 0.5, 'time to wait after the subscribers are matched (both '
                                  'sides of DDS discovery) before the first step', 's', True,
              Range(0.0, 60.0)),
    NodeParam('wait_for_subscribers', 1, 'matched state subscribers (controller, recorder, '
                                         '...) to wait for before the first step', '', True,
              Range(0, 100)),
    NodeParam('resend_timeout', 0.2, 'lockstep: a command overdue this long after a '
                                     'controller restarted makes the plant publish its step '
                                     'again', 's', False, Range(0.0, 60.0, True)),
    NodeParam('max_record_lag', 500, 'lockstep: steps a recorder may lag (its '
                                     'record_progress) before the plant waits; 0 = never '
                                     'wait', 'steps', False, Range(0, 100000)),
    NodeParam('realtime_clock', False, 'realtime: publish clock as well (lockstep always '
                                       'does)', read_only=True),
    priority_param(80),
)

#: What every controller node declares besides its design: the label, the timing and the
#: model of the plant it designs and allocates with (by default the plant's own values).
CONTROLLER_COMMON: Tuple[NodeParam, ...] = (
    SCENARIO_LABEL,
    NodeParam('plant', 'paper', "plant parameter set of this controller's model of the plant "
                                '(the allocation L of (12), the limit (13), an LQR designed on '
                                "the plant); every constant not given takes this set's value",
              read_only=True, choices=tuple(sorted(PLANT_PRESETS))),
) + PLANT_CONSTANTS + CONTROLLER_RIG + (
    DT,
    timing_mode_param('lockstep (answer state k with reference k) or realtime (answer at '
                      'once, newest reference)'),
    priority_param(80),
)

#: The stages of the rig the reference generator applies (the rate limit), the plant's.
REFERENCE_RIG: Tuple[NodeParam, ...] = tuple(p for p in RIG_STAGES
                                             if p.name in ('rig', 'command_rate_limit'))

REFERENCE_COMMON: Tuple[NodeParam, ...] = (
    SCENARIO_LABEL, DT) + REFERENCE_RIG + (
    timing_mode_param('lockstep (clocked by clock) or realtime (clocked by state)'),
    NodeParam('lead_steps', -1, 'samples published ahead of the plant; -1: 50 in lockstep '
                                '(off the critical path), 0 in realtime', 'steps', True,
              Range(-1, 1000)),
    NodeParam('batch_steps', -1, 'samples published at once when the lead runs short; -1: '
                                 '50 in lockstep (the controller wakes once for them), 1 in '
                                 'realtime', 'steps', True, Range(-1, 1000)),
    NodeParam('batch_period', -1.0, 'time between wake-ups at least, to take the ticks in '
                                    'batches; -1: 2 ms in lockstep, 0 in realtime', 's', True,
              Range(-1.0, 0.1)),
    priority_param(70),
)

RECORDER_PARAMS: Tuple[NodeParam, ...] = (
    NodeParam('output', '', 'bag directory to write (created; must not hold a bag)',
              read_only=True),
    NodeParam('topics', [''], "topics to record: a loop topic's name (state, ...) or "
                              "'name:pkg/msg/Type'; empty: every topic of the namespace",
              read_only=True),
    NodeParam('namespace', '', 'namespace whose topics are recorded when topics is empty '
                               "(default: this node's)", read_only=True),
    NodeParam('chunk_size', 262144, 'bytes of messages per chunk before compression',
              'bytes', True, Range(1024, 64 * 1024 * 1024)),
    NodeParam('chunk_period', 0.25, 'a chunk is closed at least this often: what a SIGKILL '
                                    'can lose (with what waits for the writer thread)', 's',
              True, Range(0.0, 10.0, True)),
    NodeParam('compression', 'zstd', 'chunk compression', read_only=True,
              choices=('zstd', 'lz4', 'none')),
    NodeParam('max_cache_size', 4 * 1024 * 1024,
              'bound on the messages received and not yet in the file (a writer thread '
              'compresses and writes them): a message that would exceed it is dropped, the '
              'newest first (the bag keeps what came first); the log says so at most once a '
              'second and the metadata counts it; at least twice chunk_size; 0: no writer '
              'thread, the receive path writes (and waits for the disk)', 'bytes', True,
              Range(0, 1024 * 1024 * 1024)),
    NodeParam('batch_period', 0.005, 'time between looks at the readers at least: messages '
                                     'are taken in batches, one wake-up each (0: every '
                                     'message wakes the recorder)', 's', True,
              Range(0.0, 0.1)),
    NodeParam('flush_period', 0.1, 'time between record_progress reports (and chunk age '
                                   'and backlog checks)', 's', True, Range(0.0, 10.0, True)),
    NodeParam('discovery_period', 0.1, 'time between looks for new topics (topics empty)',
              's', True, Range(0.0, 60.0, True)),
    NodeParam('dt', 0.001, "the loop's step: gaps in the state stamps are counted as "
                           'missing states', 's', True, Range(0.0, 0.1, True)),
    NodeParam('sim_time_topic', '', 'a recorded topic of rosgraph_msgs/Clock (e.g. clock): '
                                    "log times are then the plant's sim time, the newest "
                                    'stamp of it or of state, without a /clock subscription '
                                    "of rclpy's own; empty: the node clock (use_sim_time "
                                    'works as usual)',
              read_only=True),
    NodeParam('timing_mode', 'lockstep', "the loop's timing mode (realtime_priority applies "
                                         'in realtime)', read_only=True, choices=TIMING_MODES),
    NodeParam('context_file', '', 'JSON file of run context for the bag metadata',
              read_only=True),
    NodeParam('run_scenario', '', 'scenario of the run (bag metadata)', read_only=True),
    NodeParam('run_controller', '', 'controller of the run (bag metadata)', read_only=True),
    NodeParam('run_mode', '', 'timing mode of the run (bag metadata)', read_only=True),
    priority_param(60),
)


def controller_param(controller: str) -> NodeParam:
    """Return the ``controller`` parameter of the node of ``controller`` (fixed, read-only)."""
    return NodeParam('controller', controller, 'the controller this node runs, a name of the '
                                               'registry (built in, or an entry point of a '
                                               'package); fixed by the node name '
                                               'NAME_controller', read_only=True,
                     choices=(controller,))


def controller_params(controller: str) -> Tuple[NodeParam, ...]:
    """Return every parameter of the node of ``controller`` (a name of the registry).

    Raises
    ------
    RegistryError
        If the name is unknown, or a field of its design has the name of a parameter
        every controller node has.

    """
    common = CONTROLLER_COMMON + (controller_param(controller),)
    design = tuple(dataclass_params(design_class(controller)))
    clash = sorted({p.name for p in design} & {p.name for p in common})
    if clash:
        raise RegistryError(f'controller {controller!r}: its parameter(s) {", ".join(clash)} '
                            'clash with those every controller node has; rename them')
    return common + design


def reference_params() -> Tuple[NodeParam, ...]:
    """Return every parameter of ``reference_generator``."""
    return REFERENCE_COMMON + tuple(dataclass_params(ReferenceParams))


_CONTROLLER_NODE = '_controller'


def controller_node(controller: str) -> str:
    """Return the node name of ``controller``'s node (its section in a parameter file)."""
    return controller + _CONTROLLER_NODE


def controller_of_node(node: str) -> Optional[str]:
    """Return the controller whose node is called ``node`` (:func:`controller_node`), or None."""
    return node[:-len(_CONTROLLER_NODE)] if node.endswith(_CONTROLLER_NODE) else None


class _NodeTables(Mapping[str, Tuple[NodeParam, ...]]):
    """Every node of a loop, by its node name, with its table; built on first use.

    Lazily, so that importing this module does not load the packages that register
    controllers (their modules import the core).
    """

    def __init__(self) -> None:
        self._built: Optional[Dict[str, Tuple[NodeParam, ...]]] = None

    def _tables(self) -> Dict[str, Tuple[NodeParam, ...]]:
        if self._built is None:
            self._built = {'plant_sim': PLANT_PARAMS,
                           **{controller_node(c): controller_params(c)
                              for c in available_controllers()},
                           'reference_generator': reference_params(),
                           'mcap_recorder': RECORDER_PARAMS}
        return self._built

    def __getitem__(self, node: str) -> Tuple[NodeParam, ...]:
        return self._tables()[node]

    def __iter__(self) -> Iterator[str]:
        return iter(self._tables())

    def __len__(self) -> int:
        return len(self._tables())


#: Every node of a loop, by its node name, with its table.
NODE_TABLES: Mapping[str, Tuple[NodeParam, ...]] = _NodeTables()

#: The values a whole loop shares: the plant's, which every other node must agree with.
LOOP_WIDE: Tuple[str, ...] = ('dt', 'timing_mode', 'scenario', 'rig', 'command_rate_limit')


def table(node: str) -> Dict[str, NodeParam]:
    """Return the parameters of ``node`` by name; ValueError naming the known nodes."""
    try:
        return {p.name: p for p in NODE_TABLES[node]}
    except KeyError:
        raise ValueError(f'no node {node!r}; the nodes are '
                         f'{", ".join(NODE_TABLES)}') from None
