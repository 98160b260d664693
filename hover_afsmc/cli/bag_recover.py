"""``bag_recover``: rebuild a complete bag from a recorder that was killed (SIGKILL).

``bag_recover BAG [--out DIR]`` keeps every message of every complete chunk and writes a
new bag (default ``<BAG>_recovered``) with summary, footer and metadata.yaml.
"""

import sys

from hover_afsmc.cli import OneLineParser
from hover_afsmc.recording.bag import BagError, recover


def main(argv=None):
    """Entry point."""
    p = OneLineParser(prog='bag_recover', description=__doc__.split('\n')[0])
    p.add_argument('bag', help='bag directory or .mcap file')
    p.add_argument('--out', help='directory of the recovered bag')
    args = p.parse_args(argv)
    try:
        out, n = recover(args.bag, args.out)
    except (BagError, OSError) as exc:
        sys.stderr.write(f'bag_recover: {exc}\n')
        return 2
    print(f'bag_recover: {n} messages recovered into {out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
