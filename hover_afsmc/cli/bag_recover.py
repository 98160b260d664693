"""``bag_recover``: rebuild a complete bag from a recorder that was killed (SIGKILL).

``bag_recover BAG [--out DIR]`` keeps every message of every complete chunk and writes a
new bag (default ``<BAG>_recovered``) with summary, footer and metadata.yaml.  Its
metadata's custom_data and the line printed say what it holds: the states written (the
readable ones), the states the recorder had dropped and found missing as of the counts
it last kept in the file, and what cannot be known after a kill (``not_known``).
"""

import sys

from hover_afsmc.cli import OneLineParser
from hover_afsmc.recording.bag import bag_info, BagError, recover


def main(argv=None):
    """Entry point."""
    p = OneLineParser(prog='bag_recover', description=__doc__.split('\n')[0])
    p.add_argument('bag', help='bag directory or .mcap file')
    p.add_argument('--out', help='directory of the recovered bag')
    args = p.parse_args(argv)
    try:
        out, n = recover(args.bag, args.out)
        data = bag_info(out)['custom_data']
    except (BagError, OSError) as exc:
        sys.stderr.write(f'bag_recover: {exc}\n')
        return 2
    until = int(data.get('counted_until_ns', '0'))
    counted = f'as counted up to the state stamped {until / 1e9:.3f} s' if until else \
        'none counted'
    print(f'bag_recover: {n} messages recovered into {out}; states: {data["written_states"]} '
          f'written, {data["dropped_states"]} dropped, {data["missing_states"]} missing '
          f'({counted}); not known: {data["not_known"]}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
