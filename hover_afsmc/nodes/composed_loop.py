"""``hover_loop``: one closed loop (reference, controller, plant) composed in one process.

``hover_loop --controller afsmc|lqr --ros-args ...`` builds reference_generator, the
controller and plant_sim as separate rclpy nodes in one process and one executor.  They
talk over the same topics as the separate processes do; the DDS participant is shared,
so samples between them are delivered inside the process.  An option for speed beside the
default of one process per node (see bench/bench_realtime.py).
"""

import argparse
import functools
import sys

from hover_afsmc.nodes.common import run_nodes
from hover_afsmc.nodes.controller_node import ControllerNode
from hover_afsmc.nodes.plant_sim import PlantSim
from hover_afsmc.nodes.reference_generator import ReferenceGenerator


def main(argv=None):
    """Entry point: arguments before ``--ros-args`` are this tool's."""
    argv = list(sys.argv[1:] if argv is None else argv)
    split = argv.index('--ros-args') if '--ros-args' in argv else len(argv)
    p = argparse.ArgumentParser(prog='hover_loop', description=__doc__.split('\n')[0])
    p.add_argument('--controller', choices=('afsmc', 'lqr'), default='afsmc')
    args = p.parse_args(argv[:split])
    ros_args = ['hover_loop'] + argv[split:]
    return run_nodes([ReferenceGenerator, functools.partial(ControllerNode, args.controller),
                      PlantSim], ros_args)


if __name__ == '__main__':
    sys.exit(main())
