"""Launch one or two closed loops of the Hover, recorded, on a Jazzy install.

``ros2 launch hover_afsmc hover.launch.py controller:=both scenario:=loe_u2 mode:=lockstep``

A thin reading of :func:`hover_afsmc.graph.plan.plan_run`, the plan the project's own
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
from hover_afsmc.graph.plan import COMPOSED, CONTROLLER_CHOICES, plan_run, TIMING_MODES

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
    ('rig', '', "ideal (the paper's equations) or hardware (volts, amplifier, motor lag, "
                "encoders, filtered rates); default: the configuration's (ideal)"),
    ('params_file', '', 'a ROS parameter file of yours, over the package defaults and under '
                        'the scenario; the resolved file of every node is written beside '
                        'the bags'),
)

#: The executables whose realtime_priority the launch argument sets.
_PRIORITIZED = ('plant_sim', 'reference_generator', 'mcap_recorder')


def _flag(name, text):
    value = text.strip().lower()
    if value not in ('true', 'false'):
        raise ValueError(f"launch argument '{name}' must be true or false, got {text!r}")
    return value == 'true'


def nodes_for(controller, scenario, mode, record='true', bag_dir='', duration='',
              composed='false', realtime_priority='', rig='', params_file=''):
    """Return the launch_ros Node actions of the planned graph, and the plants among them."""
    extra = {}
    if realtime_priority:
        for exe in _PRIORITIZED + tuple(f'{c}_controller' for c in CONTROLLERS):
            extra[exe] = {'realtime_priority': int(realtime_priority)}
    stem = pathlib.Path(scenario).stem
    run = pathlib.Path(bag_dir or f'runs/{stem}-{time.strftime("%Y%m%d-%H%M%S")}')
    try:
        plan = plan_run(controller, scenario, mode, [params_file] if params_file else [],
                        extra=extra, bag_dir=run if _flag('record', record) else None,
                        run_dir=run / 'logs' / stem, composed=_flag('composed', composed),
                        duration=float(duration) if duration else None, rig=rig or None)
    except ConfigError as exc:
        raise ValueError(str(exc)) from None
    nodes, plants = [], []
    for spec in plan.specs:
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
