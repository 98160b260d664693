"""Launch one or two closed loops of the Hover, recorded, on a Jazzy install.

``ros2 launch hover_afsmc hover.launch.py controller:=both scenario:=loe_u2 mode:=lockstep``

A thin reading of :func:`hover_afsmc.graph.plan.plan_graph`, the plan the project's own
runner (``run_experiment``) starts, so both start the same processes with the same
arguments.  Each loop is recorded into ``bag_dir/<scenario>_<controller>`` unless
``record:=false``.  When every plant has run its duration, the launch shuts down: the
controllers, reference generators and recorders are stopped and the bags finished.  A
plant that diverges (exit code 3) ends the launch with an error.
"""

import pathlib
import time

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, LogInfo, OpaqueFunction
from launch.actions import RegisterEventHandler, Shutdown
from launch.event_handlers import OnProcessExit
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from hover_afsmc.core.config import ConfigError
from hover_afsmc.core.controllers import CONTROLLERS
from hover_afsmc.core.scenario import load_scenario
from hover_afsmc.graph.plan import COMPOSED, CONTROLLER_CHOICES, plan_graph, TIMING_MODES
from hover_afsmc.graph.plan import write_context

ARGUMENTS = (
    ('controller', 'afsmc', f'closed loops to start: {", ".join(CONTROLLER_CHOICES)}'),
    ('scenario', 'normal', 'scenario name (config/scenarios) or YAML file'),
    ('mode', 'lockstep', f'timing mode: {", ".join(TIMING_MODES)}'),
    ('record', 'true', 'record each loop into an MCAP bag (true or false)'),
    ('bag_dir', '', 'directory of the bags; default runs/<scenario>-<date>-<time> in the '
                    'current directory'),
    ('duration', '', "s of plant time, then the launch ends; default the scenario's, "
                     '-1 = until Ctrl-C'),
    ('composed', 'false', "true: each loop's nodes and recorder in one process (faster in "
                          'lockstep); false: one process per node'),
    ('realtime_priority', '', 'SCHED_FIFO priority of every node in realtime mode; default '
                              'config/hover.yaml (loop 80, recorder 60); 0 = normal '
                              'scheduling'),
    ('live', 'false', 'true: serve the loops to Foxglove on ws://127.0.0.1:<live_port> '
                      '(the live_view node)'),
    ('live_port', '8765', 'TCP port of the live view'),
)

#: The executables whose realtime_priority the launch argument sets.
_PRIORITIZED = ('plant_sim', 'reference_generator', 'mcap_recorder')


def _flag(name, text):
    value = text.strip().lower()
    if value not in ('true', 'false'):
        raise ValueError(f"launch argument '{name}' must be true or false, got {text!r}")
    return value == 'true'


def nodes_for(controller, scenario, mode, record='true', bag_dir='', duration='',
              composed='false', realtime_priority='', live='false', live_port='8765'):
    """Return the launch_ros Node actions of the planned graph, and the plants among them."""
    try:
        sc = load_scenario(scenario)
    except ConfigError as exc:
        raise ValueError(str(exc)) from None
    extra = {}
    if realtime_priority:
        for exe in _PRIORITIZED + tuple(f'{c}_controller' for c in CONTROLLERS):
            extra[exe] = {'realtime_priority': int(realtime_priority)}
    if duration:
        extra.setdefault('plant_sim', {})['duration'] = float(duration)
    run_time = float(duration) if duration else sc.sim.duration
    bags = None
    context = None
    if _flag('record', record):
        stem = pathlib.Path(scenario).stem
        bags = pathlib.Path(bag_dir or f'runs/{stem}-{time.strftime("%Y%m%d-%H%M%S")}')
        context = write_context(bags / 'logs' / f'{stem}_context.json', sc,
                                run_time if run_time > 0 else None)
    specs = plan_graph(controller, scenario, mode, extra=extra, bag_dir=bags,
                       context_file=context, composed=_flag('composed', composed))
    if _flag('live', live):
        from hover_afsmc.graph.live import live_spec
        from hover_afsmc.graph.plan import loops_of
        specs.append(live_spec(loops_of(controller), int(live_port)))
    nodes, plants = [], []
    for spec in specs:
        node = Node(package='hover_afsmc', executable=spec.executable,
                    name=None if spec.executable == COMPOSED else spec.name,
                    namespace=spec.namespace, remappings=spec.remaps,
                    arguments=spec.arguments, ros_arguments=spec.parameter_args(),
                    output='screen')
        nodes.append(node)
        if spec.name == 'plant_sim':
            plants.append(node)
    return nodes, plants


def _shutdown_when_plants_end(plants):
    """Event handlers: when every plant has exited, shut the launch down."""
    codes = {}

    def on_exit(event, context):
        codes[id(event.action)] = event.returncode
        if event.returncode not in (0, None):
            raise RuntimeError(f'{event.action.name} exited with code {event.returncode}'
                               + (' (the plant diverged)' if event.returncode == 3 else ''))
        if len(codes) == len(plants):
            return [LogInfo(msg='every plant has finished its run; stopping the other nodes'),
                    Shutdown(reason='the plants finished')]
        return None
    return [RegisterEventHandler(OnProcessExit(target_action=p, on_exit=on_exit))
            for p in plants]


def _expand(context):
    values = [LaunchConfiguration(name).perform(context) for name, _, _ in ARGUMENTS]
    nodes, plants = nodes_for(*values)
    return nodes + _shutdown_when_plants_end(plants)


def generate_launch_description():
    """Declare the arguments and plan the nodes once they are known."""
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=text)
         for name, default, text in ARGUMENTS] + [OpaqueFunction(function=_expand)])
