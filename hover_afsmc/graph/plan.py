"""The graph of one experiment, planned once for both the project's runner and launch.

:func:`plan_run` resolves the run's configuration once
(:func:`hover_afsmc.core.runconfig.resolve`), writes it as the one parameter file every
node reads, and returns one :class:`NodeSpec` per process.  ``run_experiment`` and the
tests start them with :mod:`hover_afsmc.graph.processes`; ``launch/hover.launch.py``
turns the same specs into ``launch_ros`` Node actions, so both start the same processes
with the same command-line arguments.
"""

from dataclasses import dataclass, field
import json
import pathlib
import sys
import tempfile
import time
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import yaml

from hover_afsmc import __version__
from hover_afsmc.core.controllers.registry import parse_controllers
from hover_afsmc.core.node_params import controller_node
from hover_afsmc.core.rig import command_unit
from hover_afsmc.core.runconfig import Override, resolve, RunConfig
from hover_afsmc.executables import NODES
from hover_afsmc.interfaces import RECORDED_TOPICS, TIMING_MODES
from hover_afsmc.revision import source_revision

#: The closed loops a run can have, as a user writes them.
CONTROLLER_HELP = ('closed loops to start: a controller of the registry (afsmc, lqr, lqi or '
                   "a package's), several as a,b,..., or both (afsmc,lqr)")
#: The one controller executable: ``-p controller:=NAME`` picks the registry's class.
CONTROLLER_EXECUTABLE = 'controller'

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

    ``parameters`` are ``-p`` overrides after the parameter files; a key ``node:name``
    reaches that node only (a composed process runs several).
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


def loops_of(controller: str) -> Tuple[str, ...]:
    """Return the controllers of the loops of ``controller`` (``both``: AFSMC and LQR).

    Raises RegistryError (a ValueError) in one line for a name that is not installed.
    """
    return parse_controllers(controller)


def run_overrides(mode: Optional[str] = None, duration: Optional[float] = None,
                  extra: Optional[Mapping[str, Mapping[str, Any]]] = None,
                  overrides: Sequence[Override] = (), rig: Optional[str] = None
                  ) -> List[Override]:
    """Return the overrides of a run, lowest first: mode, rig, duration, ``extra``, the user's.

    ``extra`` is ``node -> {parameter: value}``.
    """
    out: List[Override] = []
    if rig is not None:
        out.append(Override('rig', rig))
    if mode is not None:
        if mode not in TIMING_MODES:
            raise ValueError(f'mode must be one of {TIMING_MODES}, got {mode!r}')
        out.append(Override('timing_mode', mode))
    if duration is not None:
        out.append(Override('duration', float(duration), 'plant_sim'))
    for node, values in (extra or {}).items():
        out += [Override(k, v, node) for k, v in values.items()]
    return out + list(overrides)


@dataclass
class Plan:
    """A planned experiment: its resolved configuration, the file the nodes read, the specs."""

    config: RunConfig
    params_path: pathlib.Path
    specs: List[NodeSpec]
    context_path: Optional[pathlib.Path] = None


def write_context(path, config: RunConfig, controller: str, duration) -> pathlib.Path:
    """Write the run context the recorders put into each bag's metadata; return the path.

    Parameters
    ----------
    path : path
        The JSON file to write (its directory is created).
    config : RunConfig
        The resolved configuration: every parameter of every node, and its sources.
    controller : str
        The loops of the run.
    duration : float
        s of plant time, or None (until stopped).

    """
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({
        **config.as_dict(), 'package_version': __version__, 'loops': controller,
        'rotor_command_unit': command_unit(config.scenario.rig),
        'source_revision': source_revision(), 'duration': duration,
        'started_at': time.strftime('%Y-%m-%dT%H:%M:%S%z')}, indent=1, sort_keys=True))
    return path


def _write_loop_file(path: pathlib.Path, values: Dict[str, Dict[str, Any]]) -> pathlib.Path:
    """Write one loop's own parameters (``/**/NODE`` sections); return the absolute path."""
    path.write_text("# This loop's own parameters, over the run's parameters.yaml.\n"
                    + yaml.safe_dump({f'/**/{n}': {'ros__parameters': v}
                                      for n, v in values.items()}, sort_keys=False))
    return path.resolve()


def plan_run(controller='afsmc', scenario='normal', mode=None, params_files=(),
             overrides=(), extra=None, bag_dir=None, run_dir=None, composed=None,
             duration=None, observers=0, rig=None) -> Plan:
    """Resolve an experiment's configuration once, write it, and plan its processes.

    Parameters
    ----------
    controller : str
        A controller of the registry, ``a,b,...`` or ``both`` (:func:`loops_of`): one
        closed loop per controller, each in its own namespace ``/afsmc``, ``/lqr``.
    scenario : str
        Scenario name or YAML path.
    mode : {'lockstep', 'realtime'}, optional
        The timing mode over the configuration's (default: the parameter files', else
        lockstep).
    params_files : sequence of path
        The user's ROS parameter files (the package's defaults lie under them).
    overrides : sequence of Override
        The user's ``-p`` overrides.
    extra : dict, optional
        ``node -> {parameter: value}``, resolved as overrides below the user's.
    bag_dir : path, optional
        Record each loop with an ``mcap_recorder`` into ``bag_dir/<scenario>_<loop>``.
    run_dir : path, optional
        Where ``parameters.yaml`` (and, with a bag_dir, ``context.json``) go; default
        ``bag_dir/logs/<scenario>``, or a new temporary directory.
    composed : bool or None
        Run each loop's nodes, its recorder included, as separate nodes in one process
        (``hover_loop``) instead of one process each; None: composed in lockstep only.
    duration : float, optional
        s of plant time (default: the scenario's).
    observers : int
        State readers the plant waits for beyond the planned ones (a test's probe).
    rig : {'ideal', 'hardware'}, optional
        The rig over the configuration's.

    Returns
    -------
    Plan
        The specs per loop: the recorder (if any), reference_generator, the controller,
        plant_sim (started last; it waits for the controller and the recorder to listen).
        Each loop's clock is ``<namespace>/clock``, as the nodes name it, so that two loops
        never share one.

    Raises
    ------
    ConfigError
        One line naming the file, scenario or override and the parameter.

    """
    loops = loops_of(controller)
    config = resolve(scenario, list(params_files),
                     run_overrides(mode, duration, extra, overrides, rig))
    mode = config.parameters['plant_sim']['timing_mode']
    if composed is None:          # lockstep composed: the same bags, faster
        composed = mode == 'lockstep'
    stem = pathlib.Path(scenario).stem
    if run_dir is None:
        run_dir = (pathlib.Path(bag_dir) / 'logs' / stem if bag_dir is not None
                   else pathlib.Path(tempfile.mkdtemp(prefix='hover_afsmc_run_')))
    run_dir = pathlib.Path(run_dir)
    params_path = config.write(run_dir / 'parameters.yaml').resolve()
    context = None
    if bag_dir is not None:
        d = config.parameters['plant_sim']['duration']
        context = write_context(run_dir / 'context.json', config, controller,
                                d if d > 0 else None)
    specs = []
    for c in loops:
        ns = f'/{c}'
        remaps: List[Tuple[str, str]] = []
        # What differs between the loops of a run: where each records, and how many state
        # readers its plant waits for.  A file of its own (a composed process runs several
        # nodes, and a bare -p would reach each of them).
        loop: Dict[str, Dict[str, Any]] = {}
        rec = bag_dir is not None
        if rec:
            loop['mcap_recorder'] = {
                'output': str(pathlib.Path(bag_dir).resolve() / bag_name(scenario, c)),
                'topics': list(RECORDED_TOPICS), 'context_file': str(context or ''),
                'run_scenario': scenario, 'run_controller': c, 'run_mode': mode,
                'sim_time_topic': 'clock' if mode == 'lockstep' else ''}
        if not config.is_given('plant_sim', 'wait_for_subscribers'):
            # The controller, the recorder, in realtime the reference generator (clocked
            # by state there), and any observer the caller adds.
            loop['plant_sim'] = {'wait_for_subscribers': 1 + rec + (mode == 'realtime')
                                 + observers}
        files = [str(params_path)]
        if loop:
            files.append(str(_write_loop_file(run_dir / f'{c}_loop.yaml', loop)))
        if composed:
            specs.append(NodeSpec(COMPOSED, 'plant_sim', ns, {}, files, list(remaps),
                                  ['--controller', c] + (['--record'] if rec else [])))
            continue
        if rec:
            specs.append(NodeSpec('mcap_recorder', 'mcap_recorder', ns, {}, files,
                                  list(remaps)))
        for name in ('reference_generator', controller_node(c), 'plant_sim'):
            # A controller without an executable of its own runs in the generic one; its
            # node name (remapped) says which.
            exe = name if name in NODES else CONTROLLER_EXECUTABLE
            specs.append(NodeSpec(exe, name, ns, {}, files, list(remaps)))
    return Plan(config, params_path, specs, context)


def plan_graph(controller='afsmc', scenario='normal', mode='lockstep', params_file=None,
               extra=None, bag_dir=None, composed=False, overrides=(), run_dir=None,
               duration=None, observers=0) -> List[NodeSpec]:
    """Return the specs of :func:`plan_run` (``params_file``: one file of the user's)."""
    return plan_run(controller, scenario, mode, [params_file] if params_file else [],
                    overrides, extra, bag_dir, run_dir, composed, duration, observers).specs
