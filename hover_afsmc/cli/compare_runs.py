"""``compare_runs``: the paper's claims, the interpretation matrix and figures from bags.

``compare_runs BAG... --out DIR`` (BAG: a bag directory, a .mcap file, or a directory of
bags).  Needs no ROS runtime.  Writes DIR/report.md (verdicts first), metrics.md,
metrics.csv, attitude_*.png, forces_*.png and peak_forces.png.

The offline parts (the matrix, the claims on both rigs, the sensitivity and perturbation
checks, the linear analysis, the baselines) come from the offline simulator.  They are
kept in a cache keyed by the package's code and configuration (``--cache-dir``, by default
``~/.cache/hover_afsmc/offline``): the first report computes them (minutes), a report made
again with the same code takes them from the cache (seconds).  ``--no-sensitivity`` leaves
out the sweeps and the perturbation checks; ``--no-offline`` every offline part;
``--preview S`` runs them S s long, without the matrix (a look at the tables).

A file that is not a readable loop bag is left out with one line naming it and why; the
report is written for the others.  Exit 0 when a report was written, 2 when no file was
a readable bag (or on a bad option).
"""

import pathlib
import sys
import time

from hover_afsmc.analysis.bags import load_run
from hover_afsmc.analysis.cache import available_cpus, Cache, default_dir
from hover_afsmc.cli import controllers_arg, OneLineParser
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


def load_all(paths, jobs=1):
    """Return (runs, left out): each left-out file as one line ``path: why``.

    The bags are read on ``jobs`` processes (the report's offline pool).
    """
    found = expand(paths)
    cache = Cache(None, jobs)
    read = cache.get_all([(f'bag {p}', str(p), load_or_why, (p,), f'reading {p}')
                          for p in found])
    runs = [run for run, _ in read if run is not None]
    return runs, [why for _, why in read if why is not None]


def load_or_why(path):
    """Return (the run of a bag, None), or (None, one line on why it is left out)."""
    try:
        return load_run(path), None
    except BagError as exc:
        return None, str(exc)


def print_verdicts(verdicts, out=None):
    """Print each claim's verdict on the ideal rig, and beside it on the hardware rig."""
    out = out or sys.stdout
    print("The paper's claims, ideal rig | hardware rig (config/rigs/hardware.yaml):",
          file=out)
    for v in verdicts:
        bench = ''.join(f' | {where.replace("`", "")}: [{hv.verdict}]'
                        for where, hv in v.on_bench)
        src = f' ({v.source})' if v.source else ''
        print(f'  {v.figure} {v.claim.text}\n    ideal{src}: [{v.verdict}]{bench}', file=out)
        print(f'      ideal: {v.evidence}', file=out)
        if v.conditions:
            print(f'      flips to: {v.conditions}', file=out)
        for where, hv in v.on_bench:
            print(f'      {where.replace("`", "")}: {hv.evidence}', file=out)


def add_report_options(p, controllers='afsmc,lqr'):
    """Add the options of the report (compare_runs, paper_offline); ``--controllers``' default."""
    p.add_argument('--no-offline', action='store_true',
                   help='leave out the offline parts (matrix, rigs, linear analysis, '
                        'baselines)')
    p.add_argument('--no-sensitivity', action='store_true',
                   help='leave out the sensitivity sweeps and the perturbation checks')
    p.add_argument('--cache-dir', default=str(default_dir()),
                   help='where the offline parts are kept between reports (default '
                        '%(default)s)')
    p.add_argument('--no-cache', action='store_true', help='compute every offline part')
    p.add_argument('--jobs', type=int, default=available_cpus(),
                   help='processes the offline batches run on (default %(default)s, the '
                        'CPUs available)')
    p.add_argument('--controllers', type=controllers_arg, default=controllers,
                   help='the controllers to judge (comma-separated): any beyond afsmc and lqr '
                        "is judged in the AFSMC's place and as its baseline, on both rigs, "
                        'with its matrix and margins (default %(default)s)')


def main(argv=None):
    """Entry point."""
    p = OneLineParser(prog='compare_runs', description=__doc__.split('\n')[0])
    p.add_argument('bags', nargs='+', help='bag directories, .mcap files or folders of bags')
    p.add_argument('--out', required=True, help='output directory')
    p.add_argument('--title', default='hover_afsmc: comparison of runs')
    add_report_options(p)
    p.add_argument('--preview', type=float, metavar='SECONDS',
                   help="offline runs of SECONDS instead of the scenarios' 30 s, without "
                        "the matrix: a quick look at the tables, not the claims' tests")
    args = p.parse_args(argv)
    if args.preview is not None and not args.preview > 0:
        p.error(f'--preview must be > 0 s, got {args.preview}')
    t0 = time.monotonic()
    runs, bad = load_all(args.bags, args.jobs)
    for line in bad:
        sys.stderr.write(f'compare_runs: {line}\n')
    if not runs:
        return 2
    if bad:
        sys.stderr.write(f'compare_runs: left out {len(bad)} file(s); the report covers the '
                         f'{len(runs)} readable bag(s)\n')
    from hover_afsmc.analysis.report import compare  # heavy: matplotlib, once bags are read
    cache = Cache(None if args.no_cache else pathlib.Path(args.cache_dir), args.jobs)
    source = f'{len(runs)} runs: ' + ', '.join(r.label for r in runs)
    if bad:
        source += '.  Left out (not readable loop bags): ' + '; '.join(bad)
    rows, verdicts = compare(runs, args.out, args.title, source, offline=not args.no_offline,
                             progress=lambda m: print(m, file=sys.stderr, flush=True),
                             cache=cache, sweeps=not args.no_sensitivity,
                             perturbations=not args.no_sensitivity, duration=args.preview,
                             controllers=args.controllers)
    print(open(pathlib.Path(args.out) / 'metrics.md').read())
    print_verdicts(verdicts)
    print(f'report: {pathlib.Path(args.out) / "report.md"} ({time.monotonic() - t0:.0f} s; '
          f'offline parts: {cache.misses} computed, {cache.hits} from the cache)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
