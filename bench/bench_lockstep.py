"""Lockstep speed, side by side in one run: offline, one process per node, composed, floors.

``python bench/bench_lockstep.py [--duration 30] [--controllers afsmc,lqr] [--repeat 1]``

1. The wall time of a paper scenario (loe_u2) through the graph, one loop with its
   recorder, as a multiple of real time (stepping: from the first step to the last; whole:
   from the start of the processes to their exit; tail: from the last step to the plant's
   exit), one process per node and composed,
   against the offline simulator in the same run.  Every run's bag is checked complete.
2. The CPU per step of each process (us), so that the next lever is visible.
3. The floor: a raw ping-pong of ~150 B messages between two processes and inside one
   (``bench/pingpong.py``), with the same executors, and each graph run's step time as a
   multiple of it.
4. The controller's cost: the core (timeit) and the core inside the node.
"""

import argparse
import os
import platform
import re
import subprocess
import sys
import time
import timeit

import numpy as np

from graph_bench import run_graph
from hover_afsmc.core.controllers import make_controller
from hover_afsmc.core.params import PLANT_PRESETS
from hover_afsmc.core.runconfig import load_scenario
from hover_afsmc.core.simulator import simulate

HERE = os.path.dirname(os.path.abspath(__file__))


def core_cost(name):
    """Microseconds per compute() of the core controller (best of 5 x 2000 calls)."""
    ctrl = make_controller(name, PLANT_PRESETS['paper'], 1e-3)
    x, r, z = np.full(6, 0.01), np.array([0.03, 0.03, 0.0]), np.zeros(3)
    return min(timeit.repeat(lambda: ctrl.compute(x, r, z), number=2000, repeat=5)) / 2000 * 1e6


def floor(executor, processes, domain, seconds=3.0):
    """Round trips per second of the raw ping-pong (bench/pingpong.py)."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    r = subprocess.run([sys.executable, os.path.join(HERE, 'pingpong.py'), '--executor',
                        executor, '--processes', str(processes), '--seconds', str(seconds)],
                       capture_output=True, text=True, env=env, timeout=120)
    m = re.search(r'(\d+) round trips/s', r.stdout)
    return float(m.group(1)) if m else float('nan')


def main():
    """Run and print."""
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--duration', type=float, default=30.0)
    p.add_argument('--domain-id', type=int, default=78)
    p.add_argument('--controllers', default='afsmc,lqr')
    p.add_argument('--repeat', type=int, default=1)
    args = p.parse_args()
    steps = int(round(args.duration * 1000))
    print(f'# lockstep graph, loe_u2, {args.duration:g} s of plant time, {platform.machine()}, '
          f'{os.cpu_count()} cores, {time.strftime("%Y-%m-%d")}')
    floors = {(ex, n): floor(ex, n, args.domain_id) for ex in ('events', 'loop')
              for n in (2, 1)}
    print('\nFloor: raw ping-pong, round trips per second (one lockstep step is one)')
    for (ex, n), rate in floors.items():
        print(f'  {ex:6s} executor, {"two processes" if n == 2 else "one process":14s} '
              f'{rate:8.0f}/s  = {rate / 1000:5.2f}x real time at 1 ms per step')
    sc = load_scenario('loe_u2')
    print(f'\n{"run":34s} {"stepping":>9s} {"x real":>7s} {"whole":>7s} {"x real":>7s} '
          f'{"x floor":>8s} {"tail":>6s} {"CPU":>6s}  bag')
    results = {}
    for ctrl in args.controllers.split(','):
        t0 = time.perf_counter()
        simulate(sc, ctrl)
        off = time.perf_counter() - t0
        print(f'{"offline simulator, " + ctrl:34s} {off:9.2f} {sc.sim.duration / off:7.1f}')
        for rep in range(args.repeat):
            for composed in (False, True):
                res = run_graph(ctrl, 'loe_u2', 'lockstep', args.duration, args.domain_id,
                                composed=composed)
                results[(ctrl, composed, rep)] = res
                bag = next(iter(res['bags'].values()), {})
                complete = bag.get('state') == steps and bag.get('rotor_command') == steps
                fl = floors[('events', 2)] if not composed else floors[('loop', 1)]
                label = f'graph, {ctrl}, {"composed" if composed else "process per node"}'
                print(f'{label:34s} {res["stepping"]:9.2f} {args.duration / res["stepping"]:7.2f}'
                      f' {res["whole"]:7.2f} {args.duration / res["whole"]:7.2f} '
                      f'{steps / res["stepping"] / fl:8.2f} {res["tail"]:6.2f} '
                      f'{sum(res["cpu"].values()):6.2f}'
                      f'  {"complete" if complete else "INCOMPLETE " + str(bag)}')
    print('\nCPU per step of each process (us), first repeat:')
    for (ctrl, composed, rep), res in results.items():
        if rep:
            continue
        parts = ', '.join(f'{k.split("/")[-1]} {v * res["stepping"] / steps * 1e6:.0f}'
                          for k, v in sorted(res['cpu'].items()))
        total = sum(res['cpu'].values()) * res['stepping'] / steps * 1e6
        print(f'  {ctrl}, {"composed" if composed else "per node"}: {parts}; total {total:.0f}')
    print('\nController cost (us per step):')
    print(f'{"controller":10s} {"core":>8s} {"core in node":>13s}')
    for ctrl in args.controllers.split(','):
        res = results[(ctrl, False, 0)]
        in_node = res['compute'].get(f'{ctrl}/{ctrl}_controller', (float('nan'),))[0]
        print(f'{ctrl:10s} {core_cost(ctrl):8.1f} {in_node:13.1f}')


if __name__ == '__main__':
    main()
