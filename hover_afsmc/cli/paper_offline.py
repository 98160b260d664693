"""``paper_offline``: the paper's experiment on the offline simulator, with the graph's report.

Runs the paper's scenarios and yaw_step with each controller on the offline simulator (what
the lockstep graph computes, bit for bit) and writes the same report as ``paper_demo`` and
``compare_runs``, through the same analysis code: ``report/report.md`` (verdicts, matrix,
linear analysis, baselines, figures), ``metrics.md``, ``metrics.csv``, and one CSV per run.
The report's offline parts run on their processes while this one simulates the runs.
"""

from concurrent.futures import ThreadPoolExecutor
import pathlib
import sys
import time

from hover_afsmc.analysis.cache import Cache, kill_workers
from hover_afsmc.analysis.offline import DEMO_SCENARIOS, paper_runs
from hover_afsmc.analysis.report import compare, offline_parts, OfflineRun
from hover_afsmc.analysis.tables import markdown_table
from hover_afsmc.cli import OneLineParser
from hover_afsmc.cli.compare_runs import add_report_options, print_verdicts
from hover_afsmc.core.runconfig import load_scenario


def main(argv=None):
    """Print the metrics and the verdicts; write the report, the CSVs and the figures."""
    p = OneLineParser(prog='paper_offline', description=__doc__.split('\n')[0])
    p.add_argument('--out', default=None, help='output directory (default '
                                               'runs/demo-offline-<time>)')
    add_report_options(p, 'afsmc,lqr,lqi')
    args = p.parse_args(argv)
    try:
        return _experiment(args)
    except KeyboardInterrupt:
        print('paper_offline: interrupted', file=sys.stderr, flush=True)
        return 130


def _experiment(args):
    """Simulate the runs beside the offline parts, then write the report."""
    names = args.controllers
    out = pathlib.Path(args.out or f'runs/demo-offline-{time.strftime("%Y%m%d-%H%M%S")}')
    t0 = time.monotonic()
    log = lambda m: print(m, file=sys.stderr, flush=True)   # noqa: E731 - a one-liner
    cache = Cache(None if args.no_cache else pathlib.Path(args.cache_dir), args.jobs)
    sensitivity = not args.no_sensitivity
    # A thread that mostly waits for the pool's processes: the simulations go on meanwhile.
    with ThreadPoolExecutor(1) as beside:
        parts = (None if args.no_offline else
                 beside.submit(offline_parts, cache, log, sensitivity, sensitivity, None,
                               names))
        try:
            rows, trajs = paper_runs(DEMO_SCENARIOS, names, progress=log)
            print(markdown_table(rows))
            runs = [OfflineRun(tr, sc, load_scenario(sc).fault_time)
                    for (sc, _), tr in trajs.items()]
            csv_dir = out / 'runs'
            csv_dir.mkdir(parents=True, exist_ok=True)
            for (sc, c), tr in trajs.items():
                tr.to_csv(csv_dir / f'{sc}_{c}.csv')
            done = parts.result() if parts is not None else None
        except BaseException:
            # Stopped or failed: its pool's workers go now, not after every queued job.
            kill_workers()
            raise
    _, verdicts = compare(runs, out / 'report', "The paper's experiment on the offline simulator",
                          f'{len(runs)} offline runs: ' + ', '.join(r.label for r in runs),
                          offline=not args.no_offline, progress=log, label='offline runs',
                          cache=cache, sweeps=sensitivity, perturbations=sensitivity,
                          controllers=names, parts=done)
    if 'afsmc' in names and 'lqr' in names:
        print()
        print_verdicts(verdicts)
    print(f'paper_offline: {time.monotonic() - t0:.0f} s; report in {out / "report"}'
          f'/report.md, one CSV per run in {csv_dir}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
