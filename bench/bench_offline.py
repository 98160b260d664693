"""Offline simulator speed: how many times faster than real time a 30 s scenario runs.

Prints one row per controller, each the best of ``--repeat`` runs, measured side by side
in this one process. Target: at least 20x real time on a 2-core machine.
"""

import argparse
import platform
import time

from hover_afsmc.core.runconfig import load_scenario
from hover_afsmc.core.simulator import simulate


def main():
    """Time each controller on the scenario and print a table."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument('--scenario', default='loe_u2')
    p.add_argument('--repeat', type=int, default=3)
    args = p.parse_args()
    sc = load_scenario(args.scenario)
    print(f'# offline simulator, scenario {sc.name}, {sc.sim.duration:g} s at '
          f'{sc.sim.dt * 1e3:g} ms, {platform.processor() or platform.machine()}, '
          f'{time.strftime("%Y-%m-%d")}')
    print(f'{"controller":10s} {"best wall (s)":>14s} {"x real time":>12s} {"us/step":>9s}')
    for name in ('afsmc', 'lqr'):
        best = min(_timed(sc, name) for _ in range(args.repeat))
        print(f'{name:10s} {best:14.3f} {sc.sim.duration / best:12.1f} '
              f'{best / sc.sim.steps * 1e6:9.1f}')


def _timed(sc, name):
    t0 = time.perf_counter()
    simulate(sc, name)
    return time.perf_counter() - t0


if __name__ == '__main__':
    main()
