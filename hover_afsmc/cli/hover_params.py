"""``hover_params``: a run's configuration resolved once, as the parameter file of every node.

``hover_params --scenario loe_u2 [--params-file mine.yaml] [-p NODE:NAME:=VALUE] --out
loe_u2.yaml`` resolves the package's defaults, your parameter files, the scenario and the
overrides (in that order of precedence, lowest first) and writes one ROS parameter file
with every parameter of every node.  Start each node of a loop with ``--ros-args
--params-file loe_u2.yaml``: the nodes read no scenario themselves, and ``ros2 param get``
shows what they use.  Without ``--out`` the file goes to stdout.  Exit 2 with one line on
bad input.
"""

import sys

from hover_afsmc.cli import OneLineParser
from hover_afsmc.core.config import ConfigError
from hover_afsmc.core.runconfig import parse_override, resolve
from hover_afsmc.interfaces import TIMING_MODES


def build_parser():
    """Command-line parser of ``hover_params``."""
    p = OneLineParser(prog='hover_params', description=__doc__.split('\n')[0])
    p.add_argument('--scenario', help='scenario name (config/scenarios) or YAML file')
    p.add_argument('--params-file', action='append', default=[], metavar='FILE',
                   help='a ROS parameter file of yours (repeatable; later files win)')
    p.add_argument('-p', '--param', action='append', default=[], metavar='[NODE:]NAME:=VALUE',
                   help='set a parameter over the scenario (repeatable)')
    p.add_argument('--mode', choices=TIMING_MODES, help='the timing mode of every node')
    p.add_argument('--out', help='file to write (default: stdout)')
    return p


def main(argv=None):
    """Resolve and write the parameter file; return the exit code."""
    args = build_parser().parse_args(argv)
    try:
        overrides = [parse_override(t) for t in args.param]
        if args.mode:
            overrides.insert(0, parse_override(f'timing_mode:={args.mode}'))
        config = resolve(args.scenario, args.params_file, overrides)
        if args.out:
            path = config.write(args.out)
            sys.stderr.write(f'hover_params: wrote {path}\n')
        else:
            sys.stdout.write(config.file_text())
    except (ConfigError, OSError) as exc:
        sys.stderr.write(f'hover_params: error: {exc}\n')
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
