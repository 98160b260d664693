"""``make demo`` on a fresh clone: set-up included, every cache empty, against older code.

Each variant is a clone of this repository at a revision, in a temporary directory with
the repository's ``../shared`` beside it (as a CI clone has it), run with a fresh empty
home directory, so pip's, uv's, npm's, matplotlib's and the report's caches all start
empty.  The rounds interleave the variants, so both see the same minutes of the machine.
Prints each run's wall time, split into the set-up (everything before ``paper_demo``)
and ``paper_demo`` itself (the lockstep graph, then the report).

    python bench/bench_demo.py --baseline d60778a --rounds 1
"""

import argparse
import os
import pathlib
import platform
import re
import shutil
import subprocess
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]


def run_demo(rev, domain):
    """Clone ``rev``, run ``make demo`` there with empty caches; return its figures."""
    base = pathlib.Path(tempfile.mkdtemp(prefix='bench_demo-'))
    try:
        tree, home = base / 'hover_afsmc', base / 'home'
        home.mkdir()
        shared = ROOT.parent / 'shared'
        if shared.is_dir():
            (base / 'shared').symlink_to(shared)
        subprocess.run(['git', 'clone', '-q', '--no-hardlinks', str(ROOT), str(tree)],
                       check=True)
        subprocess.run(['git', 'checkout', '-q', rev], cwd=tree, check=True)
        env = {k: v for k, v in os.environ.items()
               if not k.startswith(('XDG_', 'UV_', 'PIP_CACHE', 'MPLCONFIG', 'npm_'))}
        env.update(HOME=str(home), ROS_DOMAIN_ID=str(domain))
        t0 = time.monotonic()
        r = subprocess.run(['make', 'demo'], cwd=tree, env=env, capture_output=True,
                           text=True)
        total = time.monotonic() - t0
        out = r.stdout + r.stderr
        demo = re.search(r'paper_demo: (\d+) s;', out)
        report = re.search(r'report: .* \((\d+) s;', out)
        return {'exit': r.returncode, 'total': total,
                'demo': float(demo.group(1)) if demo else float('nan'),
                'report': float(report.group(1)) if report else float('nan'),
                'tail': out.strip().splitlines()[-3:] if r.returncode else []}
    finally:
        shutil.rmtree(base, ignore_errors=True)


def main():
    """Run the rounds and print one row per run, then each variant's best."""
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--baseline', default=None,
                   help='an older revision to run beside HEAD (e.g. d60778a)')
    p.add_argument('--rounds', type=int, default=1)
    args = p.parse_args()
    head = subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], cwd=ROOT, check=True,
                          capture_output=True, text=True).stdout.strip()
    variants = [(f'HEAD {head}', 'HEAD')]
    if args.baseline:
        variants.append((f'baseline {args.baseline}', args.baseline))
    print(f'# make demo on a fresh clone, empty caches, {platform.machine()}, '
          f'{os.cpu_count()} cores, {time.strftime("%Y-%m-%d")}')
    print(f'{"variant":22s} {"round":>5s} {"exit":>4s} {"total (s)":>9s} {"set-up (s)":>10s} '
          f'{"paper_demo (s)":>14s} {"report (s)":>10s}')
    best = {}
    for i in range(args.rounds):
        for j, (name, rev) in enumerate(variants):
            f = run_demo(rev, 61 + j)
            print(f'{name:22s} {i + 1:5d} {f["exit"]:4d} {f["total"]:9.0f} '
                  f'{f["total"] - f["demo"]:10.0f} {f["demo"]:14.0f} {f["report"]:10.0f}',
                  flush=True)
            for line in f['tail']:
                print(f'    {line}')
            if f['exit'] == 0:
                best[name] = min(best.get(name, f['total']), f['total'])
    if len(best) == 2:
        (a, ta), (b, tb) = best.items()
        print(f'best total: {a} {ta:.0f} s, {b} {tb:.0f} s: {tb / ta:.2f}x')


if __name__ == '__main__':
    main()
