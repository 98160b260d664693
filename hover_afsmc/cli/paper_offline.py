"""``paper_offline``: the paper's four scenarios, both controllers, offline; a metrics table."""

import argparse
import pathlib
import sys

from hover_afsmc.analysis.offline import paper_runs
from hover_afsmc.analysis.tables import markdown_table, write_csv


def main(argv=None):
    """Print the Markdown metrics table; with --out also write CSVs there."""
    p = argparse.ArgumentParser(prog='paper_offline', description=__doc__)
    p.add_argument('--out', help='directory for metrics.csv, metrics.md and one CSV per run')
    args = p.parse_args(argv)
    rows, trajs = paper_runs(progress=lambda m: print(m, file=sys.stderr, flush=True))
    table = markdown_table(rows)
    print(table)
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
