"""The graph of one experiment, planned once for both the project's runner and launch.

:func:`plan_graph` returns one :class:`NodeSpec` per process.  ``run_experiment`` and the
tests start them with :mod:`hover_afsmc.graph.processes`; ``launch/hover.launch.py``
turns the same specs into ``launch_ros`` Node actions, so both start the same processes
with the same command-line arguments.
"""

from dataclasses import dataclass, field
import pathlib
import sys
from typing import Dict, List, Optional, Tuple

from hover_afsmc.core.config import config_dir
from hover_afsmc.core.controllers import CONTROLLERS, PAPER_PAIR
from hover_afsmc.executables import NODES
from hover_afsmc.interfaces import RECORDED_TOPICS, TIMING_MODES

#: The closed loops a run can have: one controller, or the paper's two side by side.
CONTROLLER_CHOICES = tuple(sorted(CONTROLLERS)) + ('both',)

#: The composed executable: several nodes in one process, so no ``__node`` remap.
COMPOSED = 'hover_loop'


def ros_literal(value) -> str:
    """Format a parameter value as a ``-p name:=value`` literal (YAML)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return "'" + value.replace("'", "''") + "'"   # a YAML string, whatever it holds
    if isinstance(value, (list, tuple)):
        return '[' + ','.join(ros_literal(v) for v in value) + ']'
    return repr(value)


@dataclass
class NodeSpec:
    """One node process: executable, name, namespace, parameters and remappings.

    In a composed process every ``-p`` override reaches every node; each node takes only
    the parameters it declares.
    """

    executable: str
    name: str
    namespace: str
    parameters: Dict[str, object] = field(default_factory=dict)
    param_files: List[str] = field(default_factory=list)
    remaps: List[Tuple[str, str]] = field(default_factory=list)
    arguments: List[str] = field(default_factory=list)   # before --ros-args

    @property
    def key(self) -> str:
        """Return a unique label, ``namespace/name``."""
        return f'{self.namespace.strip("/")}/{self.name}'

    def parameter_args(self) -> List[str]:
        """Return the parameter part of ``--ros-args``: files, then ``-p`` overrides."""
        args = []
        for f in self.param_files:
            args += ['--params-file', f]
        for k, v in self.parameters.items():
            args += ['-p', f'{k}:={ros_literal(v)}']
        return args

    def ros_args(self) -> List[str]:
        """Return the ``--ros-args`` part of the command line."""
        args = ['--ros-args']
        if self.executable != COMPOSED:
            args += ['-r', f'__node:={self.name}']
        args += ['-r', f'__ns:={self.namespace}']
        for src, dst in self.remaps:
            args += ['-r', f'{src}:={dst}']
        return args + self.parameter_args()

    def command(self, python: Optional[str] = None) -> List[str]:
        """Return the command that starts this node with ``python`` (default: this one)."""
        module, _, func = NODES[self.executable].partition(':')
        code = f'import sys; from {module} import {func} as m; sys.exit(m())'
        return [python or sys.executable, '-c', code] + list(self.arguments) + self.ros_args()


def bag_name(scenario: str, controller: str) -> str:
    """Return the bag directory name of one closed loop of a run."""
    stem = pathlib.Path(scenario).stem if scenario.endswith(('.yaml', '.yml')) else scenario
    return f'{stem}_{controller}'


def write_context(path, scenario, duration) -> pathlib.Path:
    """Write the run context the recorders put into each bag's metadata; return the path.

    Parameters
    ----------
    path : path
        The JSON file to write (its directory is created).
    scenario : Scenario
        The resolved scenario: every parameter of the run.
    duration : float
        s of plant time, or None (until stopped).

    """
    import json
    import time
    from hover_afsmc import __version__
    from hover_afsmc.recording.bag import source_revision
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({
        'scenario_parameters': scenario.as_dict(), 'package_version': __version__,
        'source_revision': source_revision(), 'duration': duration,
        'started_at': time.strftime('%Y-%m-%dT%H:%M:%S%z')}, indent=1, sort_keys=True))
    return path


def loops_of(controller: str) -> Tuple[str, ...]:
    """Return the controllers of the loops of ``controller`` (``both``: AFSMC and LQR)."""
    if controller not in CONTROLLER_CHOICES:
        raise ValueError(f'controller must be one of {CONTROLLER_CHOICES}, got {controller!r}')
    return PAPER_PAIR if controller == 'both' else (controller,)


def plan_graph(controller='afsmc', scenario='normal', mode='lockstep', params_file=None,
               extra=None, bag_dir=None, context_file=None, composed=False):
    """Plan the processes of one experiment.

    Parameters
    ----------
    controller : {'afsmc', 'lqr', 'lqi', 'both'}
        One closed loop per controller, each in its own namespace ``/afsmc``, ``/lqr``.
    scenario : str
        Scenario name or YAML path, given to every node.
    mode : {'lockstep', 'realtime'}
    params_file : path, optional
        The ROS parameter file (default ``config/hover.yaml``).
    extra : dict, optional
        ``executable -> {parameter: value}`` overrides.
    bag_dir : path, optional
        Record each loop with an ``mcap_recorder`` into ``bag_dir/<scenario>_<loop>``.
    context_file : path, optional
        JSON file of run context for the bags' metadata (scenario, controller and mode
        are added per loop).
    composed : bool
        Run each loop's nodes, its recorder included, as separate nodes in one process
        (``hover_loop``) instead of one process each.

    Returns
    -------
    list of NodeSpec
        Per loop: the recorder (if any), reference_generator, the controller, plant_sim
        (started last; it waits for the controller and the recorder to listen).  Each
        loop's clock is remapped to ``<namespace>/clock`` so that two loops never share one.

    """
    loops = loops_of(controller)
    if mode not in TIMING_MODES:
        raise ValueError(f'mode must be one of {TIMING_MODES}, got {mode!r}')
    params_file = str(params_file or pathlib.Path(config_dir()) / 'hover.yaml')
    extra = extra or {}
    specs = []
    for c in loops:
        ns = f'/{c}'
        remaps = [('/clock', f'{ns}/clock')]
        common = {'scenario': scenario, 'timing_mode': mode}
        rec = None
        if bag_dir is not None:
            rec = {'output': str(pathlib.Path(bag_dir) / bag_name(scenario, c)),
                   'topics': list(RECORDED_TOPICS), 'context_file': str(context_file or ''),
                   'run_scenario': scenario, 'run_controller': c, 'run_mode': mode,
                   'timing_mode': mode, 'sim_time_topic': 'clock' if mode == 'lockstep' else ''}
            rec.update(extra.get('mcap_recorder', {}))
        # The plant's state readers: the controller, the recorder, and in realtime the
        # reference generator (clocked by state there).
        readers = 1 + (rec is not None) + (mode == 'realtime')
        plant = {**common, 'wait_for_subscribers': readers, **extra.get('plant_sim', {})}
        if composed:
            # One process: the overrides apply to each node that declares them (only the
            # recorder declares its own).
            params = {**common, 'wait_for_subscribers': readers, **(rec or {})}
            for exe in ('reference_generator', f'{c}_controller', 'plant_sim'):
                params.update(extra.get(exe, {}))
            specs.append(NodeSpec(COMPOSED, 'plant_sim', ns, params, [params_file],
                                  list(remaps), ['--controller', c]
                                  + (['--record'] if rec is not None else [])))
            continue
        if rec is not None:
            specs.append(NodeSpec('mcap_recorder', 'mcap_recorder', ns, rec, [params_file],
                                  list(remaps)))
        # Only the recorder logs sim time (from the recorded clock topic).  The controller
        # and the reference generator work from message stamps alone.
        for exe, params in (('reference_generator', dict(common)),
                            (f'{c}_controller', dict(common)),
                            ('plant_sim', plant)):
            if exe != 'plant_sim':
                params.update(extra.get(exe, {}))
            specs.append(NodeSpec(exe, exe, ns, params, [params_file], list(remaps)))
    return specs
