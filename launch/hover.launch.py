"""Launch one or two closed loops of the Hover on a Jazzy install.

``ros2 launch hover_afsmc hover.launch.py controller:=both scenario:=loe_u2 mode:=lockstep``

A thin reading of :func:`hover_afsmc.graph.plan.plan_graph`, the plan the project's own
runner (``run_experiment``) starts, so both start the same nodes with the same parameters.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from hover_afsmc.graph.plan import CONTROLLER_CHOICES, plan_graph, TIMING_MODES

ARGUMENTS = (
    ('controller', 'afsmc', f'closed loops to start: {", ".join(CONTROLLER_CHOICES)}'),
    ('scenario', 'normal', 'scenario name (config/scenarios) or YAML file'),
    ('mode', 'lockstep', f'timing mode: {", ".join(TIMING_MODES)}'),
)


def nodes_for(controller, scenario, mode):
    """Return the launch_ros Node actions of the planned graph."""
    return [Node(package='hover_afsmc', executable=spec.executable, name=spec.name,
                 namespace=spec.namespace, parameters=spec.param_files + [spec.parameters],
                 remappings=spec.remaps, output='screen')
            for spec in plan_graph(controller, scenario, mode)]


def _expand(context):
    values = [LaunchConfiguration(name).perform(context) for name, _, _ in ARGUMENTS]
    return nodes_for(*values)


def generate_launch_description():
    """Declare the arguments and plan the nodes once they are known."""
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=text)
         for name, default, text in ARGUMENTS] + [OpaqueFunction(function=_expand)])
