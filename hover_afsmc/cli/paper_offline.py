"""``paper_offline``: the paper's scenarios and yaw_step, offline; metrics and verdicts."""

import pathlib
import sys

from hover_afsmc.analysis.claims import evaluate
from hover_afsmc.analysis.offline import DEMO_SCENARIOS, paper_runs
from hover_afsmc.analysis.tables import markdown_table, write_csv
from hover_afsmc.cli import OneLineParser
from hover_afsmc.core.controllers import CONTROLLERS


def main(argv=None):
    """Print the Markdown metrics table and the verdicts; with --out also write CSVs."""
    p = OneLineParser(prog='paper_offline', description=__doc__)
    p.add_argument('--out', help='directory for metrics.csv, metrics.md and one CSV per run')
    p.add_argument('--controllers', default='afsmc,lqr,lqi',
                   help=f'comma-separated, from {", ".join(sorted(CONTROLLERS))}')
    args = p.parse_args(argv)
    names = tuple(args.controllers.split(','))
    unknown = [n for n in names if n not in CONTROLLERS]
    if unknown:
        p.error(f'--controllers: unknown {", ".join(unknown)}')
    rows, trajs = paper_runs(DEMO_SCENARIOS, names,
                             progress=lambda m: print(m, file=sys.stderr, flush=True))
    table = markdown_table(rows)
    print(table)
    if 'afsmc' in names and 'lqr' in names:
        print("\nThe paper's claims (AFSMC against the LQR of (44)):")
        for v in evaluate(rows):
            print(f'  [{v.verdict}] {v.figure} {v.claim.text}\n      {v.evidence}')
    if args.out:
        out = pathlib.Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        write_csv(rows, out / 'metrics.csv')
        (out / 'metrics.md').write_text(table + '\n')
        for (sc, c), tr in trajs.items():
            tr.to_csv(out / f'{sc}_{c}.csv')
        print(f'wrote {out}/metrics.md, metrics.csv and {len(trajs)} run CSVs')
    return 0


if __name__ == '__main__':
    sys.exit(main())
