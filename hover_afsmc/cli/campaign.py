"""``campaign``: Monte-Carlo robustness campaigns on Dask (run, report, check).

``campaign run FILE --out DIR`` runs every sample of a campaign file on an embedded Dask
LocalCluster (``--scheduler tcp://HOST:8786`` on a running cluster), writing one Parquet
file per batch into DIR as batches complete; run it again to resume.  ``campaign report
DIR`` writes DIR/report/report.md and its figures.  ``campaign check FILE`` checks a file
and says what it would run.
"""

import importlib.util
import os
import sys

from hover_afsmc.campaign.cluster import run_campaign, SchedulerError
from hover_afsmc.campaign.reader import describe, read_campaign
from hover_afsmc.campaign.report import write_report
from hover_afsmc.campaign.store import StoreError
from hover_afsmc.cli import OneLineParser
from hover_afsmc.core.config import ConfigError


def build_parser():
    """Command-line parser of ``campaign``."""
    p = OneLineParser(prog='campaign', description=__doc__.split('\n')[0])
    sub = p.add_subparsers(dest='command', metavar='{run,report,check}')
    sub.required = True
    r = sub.add_parser('run', help='run (or resume) a campaign')
    r.add_argument('file', help='campaign file, or a shipped campaign name')
    r.add_argument('--out', required=True, help='output directory (resumed if it exists)')
    r.add_argument('--scheduler', help='address of a running Dask scheduler, '
                                       'tcp://HOST:8786 (default: an embedded LocalCluster)')
    r.add_argument('--workers', type=int, help='worker processes of the LocalCluster '
                                               '(default: one per core)')
    r.add_argument('--batch-size', type=int, help='samples per task (default 100; a resume '
                                                  "keeps the first run's)")
    r.add_argument('--timeout', type=float, default=10.0, help='s to wait for the scheduler')
    r.add_argument('--no-report', action='store_true', help='do not write the report')
    r.add_argument('--threshold', type=float, default=0.9, help='of the verdict (report)')
    rep = sub.add_parser('report', help='write DIR/report/report.md from the results')
    rep.add_argument('dir')
    rep.add_argument('--threshold', type=float, default=0.9,
                     help='the Wilson 95 %% lower bound of P(within band) a mismatch level '
                          'must reach for the claim to hold there (default 0.9)')
    c = sub.add_parser('check', help='check a campaign file and describe it')
    c.add_argument('file')
    for q in (r, rep, c):
        q.error = p.error
    return p


#: What a command needs beyond the package's own tree: make setup installs it, make demo not.
NEEDS = {'run': ('dask', 'distributed', 'pyarrow'), 'report': ('pyarrow',)}


def missing_modules(command):
    """Return the modules ``command`` needs that are not installed here."""
    return [m for m in NEEDS.get(command, ()) if importlib.util.find_spec(m) is None]


def _fail(msg, code=2):
    sys.stderr.write(f'campaign: error: {msg}\n')
    return code


def main(argv=None):
    """Entry point: 0 done, 1 some batches failed, 2 bad input, 130 interrupted.

    1 also if a controller misbehaved (raised, returned non-finite forces or a wrong
    shape): one line says which and what it did; the batches written are kept.
    """
    args = build_parser().parse_args(argv)
    missing = missing_modules(args.command)
    if missing:
        return _fail(f'{args.command} needs {", ".join(missing)}, not installed here '
                     '(make setup installs them, as requirements/lock.txt pins them)')
    try:
        if args.command == 'check':
            camp = read_campaign(args.file)
            print(f'{camp.path}: campaign {camp.name}, sha256 {camp.sha256[:16]}')
            for line in describe(camp):
                print(f'  {line}')
            return 0
        if args.command == 'report':
            return _report(args.dir, args.threshold)
        if args.workers is not None and args.workers < 1:
            return _fail(f'--workers must be >= 1, got {args.workers}')
        if args.batch_size is not None and args.batch_size < 1:
            return _fail(f'--batch-size must be >= 1, got {args.batch_size}')
        if not 0.0 < args.threshold < 1.0:
            return _fail(f'--threshold must lie in (0, 1), got {args.threshold:g}')
        camp = read_campaign(args.file)
    except ConfigError as exc:
        return _fail(exc)
    return _run(args, camp)


def _run(args, camp):
    n = args.workers or os.cpu_count() or 1
    where = args.scheduler or f'an embedded LocalCluster ({n} worker{"s" * (n != 1)})'
    print(f'campaign {camp.name}: {camp.size} samples x {len(camp.controllers)} controllers '
          f'= {camp.runs} runs of {camp.base.sim.duration:g} s, on {where}; results in '
          f'{args.out}', flush=True)
    try:
        s = run_campaign(camp, args.out, scheduler=args.scheduler, workers=args.workers,
                         batch_size=args.batch_size, timeout=args.timeout)
    except (SchedulerError, StoreError) as exc:
        return _fail(exc)
    except KeyboardInterrupt:
        sys.stderr.write(f'\ncampaign: stopped; the batches written are kept: run the same '
                         f'command again to resume ({args.out})\n')
        return 130
    rate = f', {s.runs / s.wall:.1f} runs/s on {s.threads} threads' if s.wall > 0 else ''
    print(f'campaign {camp.name}: {s.done} batches computed, {s.skipped} already on disk, '
          f'{len(s.failed)} failed, {s.skipped + s.done}/{s.batches} done{rate}')
    if s.fault:
        return _fail(f'{camp.name}: {s.fault}; stopped, the {s.skipped + s.done} batches '
                     'on disk are kept', 1)
    for b, why in s.failed[:5]:
        sys.stderr.write(f'campaign: batch {b} failed: {why}\n')
    if s.failed:
        sys.stderr.write(f'campaign: {len(s.failed)} batches failed; run the same command '
                         'again to retry them\n')
        return 1
    if not args.no_report:
        return _report(args.out, args.threshold)
    return 0


def _report(out, threshold):
    if not 0.0 < threshold < 1.0:
        return _fail(f'--threshold must lie in (0, 1), got {threshold:g}')
    try:
        path = write_report(out, threshold)
    except (StoreError, ConfigError) as exc:
        return _fail(exc)
    print(f'campaign: wrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
