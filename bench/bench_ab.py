"""A/B: ``bench_realtime.py`` on two source trees, run alternately, with the medians.

The machine's speed drifts from minute to minute, so a lever is judged by runs of the two
trees interleaved in the same minutes.  A tree is a checkout of the package (for two
commits: ``git worktree add /tmp/a <rev>``); each run imports the package from its tree.

    python bench/bench_ab.py /tmp/a /tmp/b --only afsmc --duration 15 --repeat 3
"""

import argparse
import os
import pathlib
import re
import statistics
import subprocess
import sys

FIGURES = {'fresh (%)': r'fresh commands ([0-9.]+)',
           'period p99 (ms)': r'period p50 [0-9.]+ / p99 ([0-9.]+)',
           'round trip p99 (ms)': r'round trip p50 [0-9.]+ / p99 ([0-9.]+)',
           'CPU (cores)': r'total ([0-9.]+) cores'}


def run_tree(tree, args):
    """Run bench_realtime.py of ``tree`` once; return its figures and the loss line."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    cmd = [sys.executable, str(tree / 'bench' / 'bench_realtime.py'), '--only', args.only,
           '--duration', str(args.duration)]
    out = subprocess.run(cmd, capture_output=True, text=True, env=env).stdout
    figures = {}
    for name, pattern in FIGURES.items():
        m = re.search(pattern, out)
        if not m:
            raise SystemExit(f'bench_ab: {tree}: no {name} in the output:\n{out}')
        figures[name] = float(m.group(1))
    lost = re.search(r'lost of \d+ per topic: (\{[^}]*\})', out)
    return figures, lost.group(1) if lost else '?'


def main():
    """Alternate the two trees, print every run, then the medians."""
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('trees', nargs=2, type=pathlib.Path, help='tree A, tree B')
    p.add_argument('--only', choices=('afsmc', 'lqr', 'both'), default='afsmc')
    p.add_argument('--duration', type=float, default=15.0)
    p.add_argument('--repeat', type=int, default=3)
    args = p.parse_args()
    runs = {t: [] for t in args.trees}
    for i in range(args.repeat):
        for tree in args.trees:
            figures, lost = run_tree(tree, args)
            runs[tree].append(figures)
            shown = ', '.join(f'{k} {v:.3f}' for k, v in figures.items())
            print(f'{i + 1} {tree}: {shown}; lost {lost}', flush=True)
    for tree in args.trees:
        shown = ', '.join(f'{k} {statistics.median(r[k] for r in runs[tree]):.3f}'
                          for k in FIGURES)
        print(f'median {tree}: {shown}')


if __name__ == '__main__':
    main()
