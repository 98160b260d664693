"""``paper_demo``: the paper's experiment through the ROS graph, recorded and compared.

Runs the four scenarios (normal, loe_u2, lip_u2, loe_u1) with both controllers side by
side, in lockstep, one ``run_experiment`` each; then ``compare_runs`` on the eight bags.
Prints the metrics table and the claims' verdicts, and says where the report is.
"""

import pathlib
import sys
import time

from hover_afsmc.analysis.offline import DEMO_SCENARIOS
from hover_afsmc.cli import controllers_arg, OneLineParser
from hover_afsmc.cli import compare_runs, run_experiment


def main(argv=None):
    """Entry point."""
    p = OneLineParser(prog='paper_demo', description=__doc__.split('\n')[0])
    p.add_argument('--out', default=None, help='output directory (default runs/demo-<time>)')
    p.add_argument('--mode', default='lockstep', choices=('lockstep', 'realtime'))
    p.add_argument('--duration', type=float, help='s of plant time per run (default 30)')
    p.add_argument('--domain-id', type=int, default=None)
    p.add_argument('--scenarios', default=','.join(DEMO_SCENARIOS))
    p.add_argument('--controllers', type=controllers_arg, default='afsmc,lqr',
                   help='the loops of each run, side by side (comma-separated); any beyond '
                        "afsmc and lqr is judged in the AFSMC's place and as its baseline")
    args = p.parse_args(argv)
    out = pathlib.Path(args.out or f'runs/demo-{time.strftime("%Y%m%d-%H%M%S")}')
    bags = out / 'bags'
    t0 = time.monotonic()
    for i, scen in enumerate(args.scenarios.split(',')):
        print(f'[{i + 1}/{len(args.scenarios.split(","))}] {scen}', flush=True)
        argv = ['--scenario', scen, '--controller', ','.join(args.controllers),
                '--mode', args.mode,
                '--out', str(bags)]
        if args.duration:
            argv += ['--duration', str(args.duration)]
        if args.domain_id is not None:
            argv += ['--domain-id', str(args.domain_id)]
        code = run_experiment.main(argv)
        if code != 0:
            print(f'paper_demo: {scen} failed (exit {code}); logs in {bags / "logs"}')
            return code
    code = compare_runs.main([str(bags), '--out', str(out / 'report'),
                              '--title', "The paper's experiment through the ROS graph",
                              '--controllers', ','.join(args.controllers)])
    print(f'paper_demo: {time.monotonic() - t0:.0f} s; bags in {bags}, report in '
          f'{out / "report" / "report.md"}')
    return code


if __name__ == '__main__':
    sys.exit(main())
