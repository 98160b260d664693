"""Lockstep speed, controller cost and recorder throughput, measured side by side.

1. Lockstep speed: the wall time of a 30 s paper scenario (loe_u2) through the graph, one
   loop with its recorder, as a multiple of real time; one process per node and composed;
   against the offline simulator in the same run.  Target (issue 5): >= 5x real time.
2. Controller cost: microseconds per step of AFSMC and LQR in the core (timeit), inside
   the node (the node's own timing of the core call), and the controller process's whole
   CPU per step (the node around the core: messages, executor, conversions).
3. The recorder: messages/s and MB/s it wrote without loss in the lockstep runs.
"""

import argparse
import os
import platform
import time
import timeit

import numpy as np

from graph_bench import run_graph
from hover_afsmc.core.controllers import make_controller
from hover_afsmc.core.params import PLANT_PRESETS
from hover_afsmc.core.scenario import load_scenario
from hover_afsmc.core.simulator import simulate


def core_cost(name):
    """Microseconds per compute() of the core controller (best of 5 x 2000 calls)."""
    ctrl = make_controller(name, PLANT_PRESETS['paper'], 1e-3)
    x, r, z = np.full(6, 0.01), np.array([0.03, 0.03, 0.0]), np.zeros(3)
    return min(timeit.repeat(lambda: ctrl.compute(x, r, z), number=2000, repeat=5)) / 2000 * 1e6


def main():
    """Run and print."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument('--duration', type=float, default=30.0)
    p.add_argument('--domain-id', type=int, default=78)
    args = p.parse_args()
    print(f'# lockstep graph, loe_u2, {args.duration:g} s of plant time, {platform.machine()}, '
          f'{os.cpu_count()} cores, {time.strftime("%Y-%m-%d %H:%M")}')
    sc = load_scenario('loe_u2')
    print(f'\n{"run":38s} {"wall (s)":>9s} {"x real time":>12s} {"CPU (cores)":>12s}')
    results = {}
    for ctrl in ('afsmc', 'lqr'):
        t0 = time.perf_counter()
        simulate(sc, ctrl)
        off = time.perf_counter() - t0
        print(f'{"offline simulator, " + ctrl:38s} {off:9.2f} {sc.sim.duration / off:12.1f} '
              f'{1.0:12.2f}')
        for composed in (False, True):
            res = run_graph(ctrl, 'loe_u2', 'lockstep', args.duration, args.domain_id,
                            composed=composed)
            results[(ctrl, composed)] = res
            label = f'graph, {ctrl}, {"composed" if composed else "process per node"}'
            print(f'{label:38s} {res["wall"]:9.2f} {args.duration / res["wall"]:12.2f} '
                  f'{sum(res["cpu"].values()):12.2f}')
    print('\nController cost (us per step):')
    print(f'{"controller":10s} {"core":>8s} {"core in node":>13s} {"node process CPU":>17s}')
    steps = int(round(args.duration * 1000))
    for ctrl in ('afsmc', 'lqr'):
        res = results[(ctrl, False)]
        key = f'{ctrl}/{ctrl}_controller'
        in_node = res['compute'].get(key, (float('nan'),))[0]
        proc = res['cpu'].get(key, float('nan')) * res['wall'] / steps * 1e6
        print(f'{ctrl:10s} {core_cost(ctrl):8.1f} {in_node:13.1f} {proc:17.1f}')
    print('\nRecorder (lockstep, as fast as the loop goes):')
    for (ctrl, composed), res in results.items():
        for bag, counts in res['bags'].items():
            total = sum(v for k, v in counts.items() if not k.startswith('_'))
            lost = steps - counts.get('state', 0)
            print(f'  {bag} ({"composed" if composed else "per node"}): {total} messages, '
                  f'{total / res["wall"]:.0f} msg/s, {counts["_bytes"] / res["wall"] / 1e6:.3f}'
                  f' MB/s, states lost {lost}')


if __name__ == '__main__':
    main()
