"""Fault-sweep speed: runs per second against the batch size, and a 1000-point sweep.

Prints, side by side in one process: runs/s of the batched simulator for batches of 1, 10,
100 and 1000 runs, against ``simulate`` called once per run; then the wall time of a
1,000-point sweep of 30 s runs (500 per controller, both controllers) on every core.
Target: the 1,000-point sweep in under 2 minutes on a 2-core machine.
"""

import argparse
import os
import platform
import time

import numpy as np

from hover_afsmc.analysis.sweep import make_grid, run_batch, run_sweep, scenario_for
from hover_afsmc.core.runconfig import load_scenario
from hover_afsmc.core.simulator import simulate


def main():
    """Print the tables."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument('--duration', type=float, default=2.0, help='s per run in the table')
    p.add_argument('--skip-full', action='store_true', help='skip the 1000-point sweep')
    args = p.parse_args()
    base = load_scenario('normal')
    print(f'# fault sweep, {platform.machine()}, {os.cpu_count()} cores, '
          f'{time.strftime("%Y-%m-%d")}; table runs are {args.duration:g} s long')
    print(f'{"controller":10s} {"batch":>6s} {"runs/s batched":>15s} {"runs/s one by one":>18s}'
          f' {"ratio":>6s}')
    onset = args.duration / 2
    for ctrl in ('afsmc', 'lqr'):
        pts1 = make_grid([ctrl], [2], ['loe'], [0.5], [], False, [onset], [2.0], args.duration)
        # Untimed: the first call of each path loads (or compiles) its kernels.
        simulate(scenario_for(base, pts1[0], args.duration), ctrl)
        run_batch(base, pts1, args.duration)
        t0 = time.perf_counter()
        for _ in range(3):
            simulate(scenario_for(base, pts1[0], args.duration), ctrl)
        single = 3 / (time.perf_counter() - t0)
        for b in (1, 10, 100, 1000):
            pts = make_grid([ctrl], [1, 2, 3, 4], ['loe'],
                            list(np.linspace(0.02, 0.98, -(-b // 4))), [], False,
                            [onset], [2.0], args.duration)[:b]
            t0 = time.perf_counter()
            run_batch(base, pts, args.duration)
            rate = len(pts) / (time.perf_counter() - t0)
            print(f'{ctrl:10s} {len(pts):6d} {rate:15.1f} {single:18.1f} {rate / single:6.1f}')
    if args.skip_full:
        return
    pts = make_grid(['afsmc', 'lqr'], [1, 2, 3, 4], ['loe', 'lip'],
                    list(np.linspace(0.02, 0.98, 60)), list(np.linspace(-2, 2, 64)), True,
                    [10.0], [2.0], 30.0)
    pts = pts[:1000] if len(pts) >= 1000 else pts
    t0 = time.perf_counter()
    run_sweep(base, pts, 30.0, jobs=os.cpu_count() or 1)
    wall = time.perf_counter() - t0
    print(f'\n1000-point sweep ({len(pts)} runs of 30 s, both controllers, '
          f'{os.cpu_count()} processes): {wall:.1f} s wall, {len(pts) / wall:.1f} runs/s '
          f'(target < 120 s)')


if __name__ == '__main__':
    main()
