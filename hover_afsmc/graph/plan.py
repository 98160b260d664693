"""The graph of one experiment, planned once for both the project's runner and launch.

:func:`plan_graph` returns one :class:`NodeSpec` per process.  ``run_experiment`` and the
tests start them with :mod:`hover_afsmc.graph.processes`; ``launch/hover.launch.py``
turns the same specs into ``launch_ros`` Node actions on a Jazzy install.
"""

from dataclasses import dataclass, field
import pathlib
import sys
from typing import Dict, List, Tuple

from hover_afsmc.core.config import config_dir
from hover_afsmc.recording.topics import RECORDED_TOPICS

CONTROLLER_CHOICES = ('afsmc', 'lqr', 'both')
TIMING_MODES = ('lockstep', 'realtime')

#: Executable name -> Python module with a ``main()``; the console scripts of setup.py.
EXECUTABLE_MODULES = {
    'plant_sim': 'hover_afsmc.nodes.plant_sim',
    'afsmc_controller': 'hover_afsmc.nodes.controller_node:afsmc_main',
    'lqr_controller': 'hover_afsmc.nodes.controller_node:lqr_main',
    'reference_generator': 'hover_afsmc.nodes.reference_generator',
    'mcap_recorder': 'hover_afsmc.nodes.mcap_recorder',
    'hover_loop': 'hover_afsmc.nodes.composed_loop',
}


def _ros_literal(value):
    """Format a parameter value as a --ros-args ``-p name:=value`` literal (YAML)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return "'" + value.replace("'", "''") + "'"   # a YAML string, whatever it holds
    if isinstance(value, (list, tuple)):
        return '[' + ','.join(_ros_literal(v) for v in value) + ']'
    return repr(value)


@dataclass
class NodeSpec:
    """One node process: executable, name, namespace, parameters and remappings."""

    executable: str
    name: str
    namespace: str
    parameters: Dict[str, object] = field(default_factory=dict)
    param_files: List[str] = field(default_factory=list)
    remaps: List[Tuple[str, str]] = field(default_factory=list)
    arguments: List[str] = field(default_factory=list)   # before --ros-args

    @property
    def key(self):
        """Return a unique label, ``namespace/name``."""
        return f'{self.namespace.strip("/")}/{self.name}'

    def ros_args(self):
        """Return the ``--ros-args`` part of the command line."""
        args = list(self.arguments) + ['--ros-args']
        if self.executable != 'hover_loop':          # one process, several node names
            args += ['-r', f'__node:={self.name}']
        args += ['-r', f'__ns:={self.namespace}']
        for src, dst in self.remaps:
            args += ['-r', f'{src}:={dst}']
        for f in self.param_files:
            args += ['--params-file', f]
        for k, v in self.parameters.items():
            args += ['-p', f'{k}:={_ros_literal(v)}']
        return args

    def command(self, python=None):
        """Return the full command that starts this node with ``python`` (default: this one)."""
        target = EXECUTABLE_MODULES[self.executable]
        module, _, func = target.partition(':')
        code = f'import sys; from {module} import {func or "main"} as m; sys.exit(m())'
        return [python or sys.executable, '-c', code] + self.ros_args()


def bag_name(scenario, controller):
    """Return the bag directory name of one closed loop of a run."""
    stem = pathlib.Path(scenario).stem if scenario.endswith(('.yaml', '.yml')) else scenario
    return f'{stem}_{controller}'


def plan_graph(controller='afsmc', scenario='normal', mode='lockstep', params_file=None,
               extra=None, bag_dir=None, context_file=None, composed=False):
    """Plan the processes of one experiment.

    Parameters
    ----------
    controller : {'afsmc', 'lqr', 'both'}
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
        Run reference, controller and plant of each loop in one process (``hover_loop``)
        instead of one process each (the default).

    Returns
    -------
    list of NodeSpec
        Per loop: the recorder (if any), reference_generator, the controller, plant_sim
        (started last; it waits for the controller and the recorder to listen).  Each
        loop's clock is remapped to ``<namespace>/clock`` so that two loops never share one.

    """
    if controller not in CONTROLLER_CHOICES:
        raise ValueError(f'controller must be one of {CONTROLLER_CHOICES}, got {controller!r}')
    if mode not in TIMING_MODES:
        raise ValueError(f'mode must be one of {TIMING_MODES}, got {mode!r}')
    params_file = str(params_file or pathlib.Path(config_dir()) / 'hover.yaml')
    extra = extra or {}
    loops = ('afsmc', 'lqr') if controller == 'both' else (controller,)
    specs = []
    for c in loops:
        ns = f'/{c}'
        remaps = [('/clock', f'{ns}/clock')]
        common = {'scenario': scenario, 'timing_mode': mode}
        sim_time = {'use_sim_time': mode == 'lockstep'}
        if bag_dir is not None:
            rec = {'output': str(pathlib.Path(bag_dir) / bag_name(scenario, c)),
                   'topics': list(RECORDED_TOPICS),
                   'context_file': str(context_file or ''), 'run_scenario': scenario,
                   'run_controller': c, 'run_mode': mode, **sim_time}
            rec.update(extra.get('mcap_recorder', {}))
            specs.append(NodeSpec('mcap_recorder', 'mcap_recorder', ns, rec, [],
                                  list(remaps)))
        # The plant's state readers: the controller, the recorder, and in realtime the
        # reference generator (clocked by state there).
        readers = 1 + (bag_dir is not None) + (mode == 'realtime')
        plant = {**common, 'wait_for_subscribers': readers}
        if composed:
            # One parameter set for the three nodes; each declares only its own names.
            params = dict(plant)
            for exe in ('reference_generator', f'{c}_controller', 'plant_sim'):
                params.update(extra.get(exe, {}))
            specs.append(NodeSpec('hover_loop', 'plant_sim', ns, params, [params_file],
                                  list(remaps), ['--controller', c]))
            continue
        # Only the recorder runs on sim time (its log times).  The controller and the
        # reference generator work from message stamps alone and never read their node
        # clock; on sim time each would also take /clock (rclpy's TimeSource), one more
        # Python wake-up per step in both.
        for exe, params in (('reference_generator', dict(common)),
                            (f'{c}_controller', dict(common)),
                            ('plant_sim', plant)):
            params.update(extra.get(exe, {}))
            specs.append(NodeSpec(exe, exe, ns, params, [params_file], list(remaps)))
    return specs
