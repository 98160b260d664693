"""``compare_runs``: the paper's claims, the interpretation matrix and figures from bags.

``compare_runs BAG... --out DIR`` (BAG: a bag directory, a .mcap file, or a directory of
bags).  Needs no ROS runtime.  Writes DIR/report.md (verdicts first), metrics.md,
metrics.csv, attitude_*.png, forces_*.png and peak_forces.png.  The matrix, the linear
analysis and the baselines are computed on the offline simulator (about half a minute;
``--no-offline`` leaves them out).  Exit 2 with one line per bad file.
"""

import pathlib
import sys

from hover_afsmc.analysis.bags import load_run
from hover_afsmc.cli import OneLineParser
from hover_afsmc.recording.bag import BagError


def expand(paths):
    """Bag paths from the arguments: a directory of bags stands for each bag in it."""
    out = []
    for p in map(pathlib.Path, paths):
        if p.is_dir() and not list(p.glob('*.mcap')) and any(
                (d / 'metadata.yaml').exists() or list(d.glob('*.mcap'))
                for d in p.iterdir() if d.is_dir()):
            out += sorted(d for d in p.iterdir() if d.is_dir() and list(d.glob('*.mcap')))
        else:
            out.append(p)
    return out


def main(argv=None):
    """Entry point."""
    p = OneLineParser(prog='compare_runs', description=__doc__.split('\n')[0])
    p.add_argument('bags', nargs='+', help='bag directories, .mcap files or folders of bags')
    p.add_argument('--out', required=True, help='output directory')
    p.add_argument('--title', default='hover_afsmc: comparison of runs')
    p.add_argument('--no-offline', action='store_true',
                   help='leave out the offline parts (matrix, linear analysis, baselines)')
    args = p.parse_args(argv)
    runs, bad = [], 0
    for path in expand(args.bags):
        try:
            runs.append(load_run(path))
        except BagError as exc:
            sys.stderr.write(f'compare_runs: {exc}\n')
            bad += 1
    if bad:
        return 2
    from hover_afsmc.analysis.report import compare
    rows, verdicts = compare(runs, args.out, args.title,
                             f'{len(runs)} runs: ' + ', '.join(r.label for r in runs),
                             offline=not args.no_offline,
                             progress=lambda m: print(m, file=sys.stderr, flush=True))
    print(open(pathlib.Path(args.out) / 'metrics.md').read())
    print("The paper's claims:")
    for v in verdicts:
        print(f'  [{v.verdict}] {v.figure} {v.claim.text} ({v.source})\n      {v.evidence}')
        if v.conditions:
            print(f'      flips to: {v.conditions}')
    print(f'report: {pathlib.Path(args.out) / "report.md"}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
