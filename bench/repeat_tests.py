"""Run the test suite N times in a row beside the synthetic load; print passes and times.

``python bench/repeat_tests.py --runs 10 [--no-load] [-- PYTEST ARGS]`` runs
``pytest -q test`` (what ``make test`` runs) in this checkout, one run after the other,
with ``bench/load.py``'s load beside it, and prints one line per run (outcome, duration,
the failed tests) and a summary; each run's whole output goes to ``--log-dir``.  Exit
code 0 only if every run passed.
"""

import argparse
import pathlib
import re
import signal
import subprocess
import sys
import time

from load import with_load

ROOT = pathlib.Path(__file__).resolve().parents[1]


def main(argv=None):
    """Run the suite repeatedly and report."""
    argv = list(sys.argv[1:] if argv is None else argv)
    extra = argv[argv.index('--') + 1:] if '--' in argv else []
    argv = argv[:argv.index('--')] if '--' in argv else argv
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--runs', type=int, default=10)
    p.add_argument('--no-load', action='store_true')
    p.add_argument('--busy', type=int, default=3)
    p.add_argument('--log-dir', type=pathlib.Path, default=ROOT / 'runs' / 'repeat_tests',
                   help="each run's whole output goes to run-N.log here")
    args = p.parse_args(argv)
    args.log_dir.mkdir(parents=True, exist_ok=True)
    # A SIGTERM unwinds as an exception: the running suite and the load are stopped.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    cmd = [sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider', 'test'] + extra
    results = []
    load = with_load(busy=0, spawn_rate=0, disk_mb=0) if args.no_load else \
        with_load(busy=args.busy)
    print(f'# {args.runs} runs of {" ".join(cmd[2:])}, '
          f'{"no load" if args.no_load else f"load: {args.busy} busy, disk, spawns"}; '
          f'{time.strftime("%Y-%m-%d")}', flush=True)
    with load:
        for i in range(args.runs):
            t0 = time.monotonic()
            r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
            wall = time.monotonic() - t0
            (args.log_dir / f'run-{i + 1}.log').write_text(r.stdout + r.stderr)
            failed = re.findall(r'^(?:FAILED|ERROR) (\S+)', r.stdout, flags=re.M)
            summary = (r.stdout.strip().splitlines() or [''])[-1]
            results.append((r.returncode == 0, wall))
            print(f'run {i + 1}: {"pass" if r.returncode == 0 else "FAIL"} in {wall:.0f} s: '
                  f'{summary}' + (f'; failed: {", ".join(failed)}' if failed else ''),
                  flush=True)
    passed = sum(ok for ok, _ in results)
    walls = sorted(w for _, w in results)
    print(f'{passed} of {len(results)} runs passed; duration median {walls[len(walls) // 2]:.0f}'
          f' s, range {walls[0]:.0f}-{walls[-1]:.0f} s')
    return 0 if passed == len(results) else 1


if __name__ == '__main__':
    sys.exit(main())
