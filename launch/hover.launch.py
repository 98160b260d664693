"""Launch one or two closed loops of the Hover, recorded, on a Jazzy install.

``ros2 launch hover_afsmc hover.launch.py controller:=both scenario:=loe_u2 mode:=lockstep``

A thin reading of :func:`hover_afsmc.graph.plan.plan_run`, the plan the project's own
runner (``run_experiment``) starts, so both start the same processes with the same
arguments.  Each loop is recorded into ``bag_dir/<scenario>_<controller>`` unless
``record:=false``.  When every plant has run its duration, the launch shuts down: the
controllers, reference generators and recorders are stopped and the bags finished.  A
plant that diverges (exit code 3) stops its own loop; the other loop runs on, and the
launch then ends with an error that names the loop that diverged.
"""

import pathlib
import signal
import time

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, LogInfo, OpaqueFunction
from launch.actions import RegisterEventHandler, Shutdown
from launch.event_handlers import OnProcessExit
from launch.events import matches_action
from launch.events.process import SignalProcess
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from hover_afsmc.core.config import ConfigError
from hover_afsmc.core.node_params import controller_node
from hover_afsmc.graph.live import live_spec
from hover_afsmc.graph.plan import COMPOSED, CONTROLLER_HELP, loops_of, plan_run, TIMING_MODES

ARGUMENTS = (
    ('controller', 'afsmc', CONTROLLER_HELP),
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
              composed='false', realtime_priority='', rig='', params_file='', live='false',
              live_port='8765'):
    """Return the launch_ros Node actions of the planned graph, and its loops.

    ``loops``: namespace -> [its plant_sim action, its other actions, its controller's
    action (None when composed)].
    """
    controllers = tuple(controller_node(c) for c in loops_of(controller))
    extra = {}
    if realtime_priority:
        for node in _PRIORITIZED + controllers:
            extra[node] = {'realtime_priority': int(realtime_priority)}
    stem = pathlib.Path(scenario).stem
    run = pathlib.Path(bag_dir or f'runs/{stem}-{time.strftime("%Y%m%d-%H%M%S")}')
    try:
        plan = plan_run(controller, scenario, mode, [params_file] if params_file else [],
                        extra=extra, bag_dir=run if _flag('record', record) else None,
                        run_dir=run / 'logs' / stem, composed=_flag('composed', composed),
                        duration=float(duration) if duration else None, rig=rig or None)
    except ConfigError as exc:
        raise ValueError(str(exc)) from None
    specs = list(plan.specs)
    if _flag('live', live):
        specs.append(live_spec(loops_of(controller), int(live_port)))
    nodes, loops = [], {}
    for spec in specs:
        node = Node(package='hover_afsmc', executable=spec.executable,
                    name=None if spec.executable == COMPOSED else spec.name,
                    namespace=spec.namespace, remappings=spec.remaps,
                    arguments=spec.arguments, ros_arguments=spec.parameter_args(),
                    output='screen')
        nodes.append(node)
        if spec.executable == 'live_view':           # a viewer, not part of a loop
            continue
        loop = loops.setdefault(spec.namespace, [None, [], None])
        if spec.name == 'plant_sim':
            loop[0] = node
        else:
            loop[1].append(node)
            if spec.name in controllers:
                loop[2] = node
    return nodes, loops


def _end_with_the_plants(loops):
    """Event handlers: a plant's exit ends its loop; the last one ends the launch.

    A plant that diverged (exit code 3) stops its own loop's nodes (its recorder finishes
    the bag); the other loops run on.  A controller that stops with an error (one that
    misbehaved: it said why) stops its loop the same way.  When every plant has exited the
    launch shuts down, with an error naming the loops that diverged or failed, if any.
    """
    codes, failed = {}, {}

    def stop(nodes):
        return [EmitEvent(event=SignalProcess(signal_number=signal.SIGINT,
                                              process_matcher=matches_action(n)))
                for n in nodes]

    def on_exit(event, context, ns, others):
        codes[ns] = event.returncode
        actions = []
        if event.returncode not in (0, None):
            why = 'diverged' if event.returncode == 3 else f'exited with code {event.returncode}'
            actions.append(LogInfo(msg=f'the plant of loop {ns} {why}; stopping that loop'))
            actions += stop(others)
        if len(codes) < len(loops):
            return actions
        bad = {n: ('diverged' if c == 3 else f'exit code {c}') for n, c in codes.items()
               if c not in (0, None)}
        bad.update(failed)
        if bad:
            # An error is the launch's way to end non-zero; it stops what is left first.
            raise RuntimeError('loop(s) ' + ', '.join(f'{n} ({why})' for n, why in bad.items())
                               + ' did not complete; the others did')
        return actions + [LogInfo(msg='every plant has finished its run; stopping the other '
                                      'nodes'), Shutdown(reason='the plants finished')]

    def on_controller_exit(event, context, ns, plant, others):
        if event.returncode in (0, None) or ns in codes:
            return []
        failed[ns] = f'its controller exited with code {event.returncode}'
        return [LogInfo(msg=f'the controller of loop {ns} exited with code '
                            f'{event.returncode}; stopping that loop')] + stop([plant] + others)

    handlers = [RegisterEventHandler(OnProcessExit(
        target_action=plant,
        on_exit=lambda event, context, ns=ns, others=others: on_exit(event, context, ns, others)))
        for ns, (plant, others, _) in loops.items()]
    handlers += [RegisterEventHandler(OnProcessExit(
        target_action=ctrl,
        on_exit=lambda event, context, ns=ns, plant=plant, others=others: on_controller_exit(
            event, context, ns, plant, others)))
        for ns, (plant, others, ctrl) in loops.items() if ctrl is not None]
    return handlers


def _expand(context):
    values = [LaunchConfiguration(name).perform(context) for name, _, _ in ARGUMENTS]
    nodes, loops = nodes_for(*values)
    return nodes + _end_with_the_plants(loops)


def generate_launch_description():
    """Declare the arguments and plan the nodes once they are known."""
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=text)
         for name, default, text in ARGUMENTS] + [OpaqueFunction(function=_expand)])
