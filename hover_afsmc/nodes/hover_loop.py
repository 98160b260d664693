"""``hover_loop``: one closed loop's nodes in one process, as ROS 2 composition runs them.

``hover_loop --controller NAME [--record] --ros-args ...`` builds
reference_generator, the controller, plant_sim and (with ``--record``) mcap_recorder as
separate rclpy nodes in one process and one executor.  They keep their names, topics and
QoS, so every other node and tool sees the same graph as with one process per node; the
DDS participant is shared, so their samples are delivered inside the process.  Every
``-p`` override reaches each node; each takes the parameters it declares.
"""

import functools
import sys

from hover_afsmc.cli import controller_arg, OneLineParser
from hover_afsmc.nodes.controller_node import ControllerNode
from hover_afsmc.nodes.mcap_recorder import McapRecorder
from hover_afsmc.nodes.plant_sim import PlantSim
from hover_afsmc.nodes.reference_generator import ReferenceGenerator
from hover_afsmc.ros.runtime import run_nodes


def main(argv=None):
    """Entry point: arguments before ``--ros-args`` are this tool's."""
    argv = list(sys.argv[1:] if argv is None else argv)
    split = argv.index('--ros-args') if '--ros-args' in argv else len(argv)
    p = OneLineParser(prog='hover_loop', description=__doc__.split('\n')[0])
    p.add_argument('--controller', type=controller_arg, default='afsmc',
                   help='a name of the controller registry')
    p.add_argument('--record', action='store_true',
                   help='record the loop with an mcap_recorder node in this process')
    args = p.parse_args(argv[:split])
    factories = [ReferenceGenerator, functools.partial(ControllerNode, args.controller),
                 PlantSim]
    if args.record:
        factories.insert(0, McapRecorder)
    return run_nodes(factories, ['hover_loop'] + argv[split:])


if __name__ == '__main__':
    sys.exit(main())
