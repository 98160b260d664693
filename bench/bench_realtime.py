"""The real-time loop at 1 kHz: rate, jitter, round trip, fresh commands, loss and CPU.

Reference, plant, one controller and the recorder run for --duration s (default 30) in
realtime mode, once with AFSMC and once with LQR, then both loops side by side; every
figure is printed against its target.  ``--executor`` picks the rclpy
executor of every node (events, single), to compare the lever side by side.

``--loads none,cpu,heavy-disk`` runs each configuration under each load of
bench/load.py in turn and ends with how the plant kept time under each, side by side:
the drift of the states' stamps from their publish times, the overruns the plant caught
up, the gaps between states and the watchdog trips.
"""

import argparse
import os
import platform
import time

import numpy as np

from graph_bench import run_graph
from load import PROFILE_TEXT, PROFILES, profile_load, with_load

TARGETS = {'fresh': 99.5, 'period_p99': 1.2, 'rtt_p99': 1.0, 'cpu': 1.5}
#: What the plant's timekeeping must meet: |drift| (ms) quiet and under a disk writer,
#: the stamps' rate (relative), gaps of 20 ms or more between states, watchdog trips.
CLOCK_TARGETS = {'drift': 5.0, 'drift_disk': 20.0, 'rate': 1e-4, 'gaps': 0, 'trips': 0}


def recorder_loss(counts, steps):
    """Messages the recorder lost, by topic, from one bag's message counts.

    The plant publishes state and applied_thrust (and clock, if on) once per step, and the
    reference generator one reference per state: any shortfall in the bag is the
    recorder's loss.  A missing rotor_command is a state the controller never answered
    (it kept the latest state only), not a recording loss.
    """
    topics = ('state', 'applied_thrust', 'reference') + (('clock',) if counts.get('clock')
                                                         else ())
    return {t: steps - counts.get(t, 0) for t in topics}


def clock_row(res):
    """Timekeeping figures of one run (its first loop): a column of the side-by-side table."""
    timing = next(iter(res['timing'].values()), {}) or {}
    stats = next(iter(res['stats'].values()), {}) or {}
    drift = timing.get('drift_ms', np.full(1, np.nan))
    nan = float('nan')
    return {'drift p50 (ms)': np.percentile(drift, 50),
            'drift p99 (ms)': np.percentile(drift, 99),
            'drift max |.| (ms)': np.abs(drift).max(),
            'caught-up drift (ms)': timing.get('caught_up_drift_max_ms', nan),
            'stamp rate (Hz)': timing.get('stamp_rate_hz', nan),
            'overruns': stats.get('overruns', nan),
            'longest overrun (ms)': stats.get('overrun_max_ms', nan),
            'steps caught up': stats.get('overrun_steps', nan),
            'gaps >= 20 ms': timing.get('gaps', nan),
            'longest gap (ms)': timing.get('gap_max_ms', nan),
            'watchdog trips': stats.get('watchdog_trips', nan)}


def clock_table(label, columns):
    """Print the timekeeping of the runs side by side: {load name: clock_row}."""
    print(f'\n## timekeeping, {label}: publish time minus stamp of each state in the bag '
          '(drift: the timed ones; caught-up drift: the most of those an overrun caught up)')
    names = list(columns)
    print('  ' + ' ' * 22 + ''.join(f'{n:>12}' for n in names))
    for key in next(iter(columns.values())):
        fmt = '12.3f' if key.endswith(('(ms)', '(Hz)')) else '12.0f'
        print(f'  {key:22}' + ''.join(format(columns[n][key], fmt) for n in names))
    for n in names:
        print(f'  {n}: {PROFILE_TEXT.get(n, n)}')
    t = CLOCK_TARGETS
    print(f'  targets: |drift| <= {t["drift"]:g} ms ({t["drift_disk"]:g} ms under a disk '
          f'writer, or its missed ticks caught up and counted), stamp rate 1000 Hz '
          f'+- {t["rate"] * 100:g} %, {t["gaps"]} gaps, {t["trips"]} watchdog trips')


def report(label, res, duration):
    """Print one block of figures."""
    print(f'\n## {label}: {res["whole"]:.1f} s wall')
    for plant, st in res['stats'].items():
        if not st:
            print(f'  {plant}: no loop statistics (did the plant finish?)')
            continue
        print(f'  {plant}: rate {st["achieved_rate_hz"]:.1f} Hz; period p50 '
              f'{st["period_p50_ms"]:.3f} / p99 {st["period_p99_ms"]:.3f} (target <= '
              f'{TARGETS["period_p99"]}) / max {st["period_max_ms"]:.3f} ms')
        print(f'    round trip p50 {st["round_trip_p50_ms"]:.3f} / p99 '
              f'{st["round_trip_p99_ms"]:.3f} (target <= {TARGETS["rtt_p99"]}) / max '
              f'{st["round_trip_max_ms"]:.3f} ms; fresh commands '
              f'{st["fresh_share"] * 100:.2f} % (target >= {TARGETS["fresh"]}); late '
              f'{st["late_ticks"]}, missing {st["missing_ticks"]}, watchdog '
              f'{st["watchdog_ticks"]} ticks')
    steps = int(round(duration * 1000))
    for bag, timing in res['timing'].items():
        if timing:
            drift = timing['drift_ms']
            print(f'  {bag} timekeeping: publish time - stamp of the timed states p50 '
                  f'{np.percentile(drift, 50):.3f} / p99 {np.percentile(drift, 99):.3f} / '
                  f'max {drift.max():.3f} ms (caught-up states: max '
                  f'{timing["caught_up_drift_max_ms"]:.1f} ms); stamps at '
                  f'{timing["stamp_rate_hz"]:.3f} Hz; {timing["gaps"]} gaps >= 20 ms '
                  f'(longest {timing["gap_max_ms"]:.1f} ms); {timing["missing"]} steps '
                  'without a state')
    for plant, st in res['stats'].items():
        if st:
            print(f'  {plant}: {st["overruns"]} overruns caught up {st["overrun_steps"]} '
                  f'steps (longest {st["overrun_max_ms"]:.0f} ms); watchdog trips '
                  f'{st["watchdog_trips"]}')
    for bag, counts in res['bags'].items():
        lost = recorder_loss(counts, steps)
        total = sum(v for k, v in counts.items() if not k.startswith('_'))
        print(f'  recorder {bag}: {total} messages, {total / duration:.0f} msg/s, '
              f'{counts["_bytes"] / duration / 1e6:.3f} MB/s on disk; lost of {steps} per '
              f'topic: {lost} (target 0); states the controller did not answer: '
              f'{steps - counts.get("rotor_command", 0)}')
    total_cpu = sum(res['cpu'].values())
    cpus = ', '.join(f'{k} {v * 100:.0f} %' for k, v in sorted(res['cpu'].items()))
    print(f'  CPU: {cpus}; total {total_cpu:.2f} cores (target <= {TARGETS["cpu"]} for one '
          'loop)')


def summarize(config, runs, duration):
    """Print the median and range over repeated runs of the figures with targets."""
    steps = int(round(duration * 1000))
    print(f'\n## {config}: {len(runs)} runs, median [min, max]')
    for plant in runs[0]['stats']:
        stats = [r['stats'].get(plant) or {} for r in runs]
        rows = (('fresh commands (%)', [s.get('fresh_share', 0) * 100 for s in stats]),
                ('period p99 (ms)', [s.get('period_p99_ms', float('nan')) for s in stats]),
                ('round trip p99 (ms)', [s.get('round_trip_p99_ms', float('nan'))
                                         for s in stats]))
        for name, vals in rows:
            print(f'  {plant} {name}: {np.median(vals):.3f} [{min(vals):.3f}, {max(vals):.3f}]')
    lost = [max((n for counts in r['bags'].values()
                 for n in recorder_loss(counts, steps).values()), default=0) for r in runs]
    cpu = [sum(r['cpu'].values()) for r in runs]
    print(f'  recorder loss, worst topic: {np.median(lost):.0f} [{min(lost)}, {max(lost)}]; '
          f'CPU (cores): {np.median(cpu):.2f} [{min(cpu):.2f}, {max(cpu):.2f}]')


def main():
    """Run the three configurations and print the figures."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument('--duration', type=float, default=30.0)
    p.add_argument('--executor', default='', choices=('', 'loop', 'events', 'single'),
                   help="the loop nodes' executor (default: their own choice)")
    p.add_argument('--domain-id', type=int, default=int(os.environ.get('ROS_DOMAIN_ID') or 77))
    p.add_argument('--only', choices=('afsmc', 'lqr', 'both'))
    p.add_argument('--repeat', type=int, default=1,
                   help='runs of each configuration, then their median and range')
    p.add_argument('--composed', action='store_true',
                   help='reference, controller and plant of a loop in one process')
    p.add_argument('--recorder-priorities', default='',
                   help='e.g. 60,0: run each configuration with the recorder at each '
                        'SCHED_FIFO priority in turn (0 = normal), side by side')
    p.add_argument('--load', action='store_true', help="bench/load.py's load beside")
    p.add_argument('--loads', default='',
                   help='e.g. none,cpu,heavy-disk: each configuration under each profile '
                        'of bench/load.py in turn, then their timekeeping side by side')
    args = p.parse_args()
    loads = [v for v in args.loads.split(',') if v]
    unknown = [v for v in loads if v not in PROFILES]
    if unknown:
        p.error(f'--loads: no load profile {unknown[0]!r} (one of {", ".join(PROFILES)})')
    print(f'# realtime graph, {args.duration:g} s, executor {args.executor or "default"}, '
          f'{"composed loop (1 process + recorder)" if args.composed else "1 process per node"}, '
          f'{platform.machine()}, {os.cpu_count()} cores, {time.strftime("%Y-%m-%d")}')
    env = {'HOVER_EXECUTOR': args.executor} if args.executor else {}
    priorities = [int(v) for v in args.recorder_priorities.split(',') if v] or [None]
    if loads:
        for c in ([args.only] if args.only else ['afsmc', 'lqr', 'both']):
            columns = {}
            for name in loads:
                with profile_load(name):
                    res = run_graph(c, 'normal', 'realtime', args.duration, args.domain_id,
                                    env, composed=args.composed)
                report(f'{c} loop(s) + recorder(s), load {name}', res, args.duration)
                columns[name] = clock_row(res)
            clock_table(f'{c} loop(s) + recorder(s), {args.duration:g} s each', columns)
        return
    if args.load:
        print('# with the synthetic load of bench/load.py beside')
    with (with_load() if args.load else with_load(busy=0, spawn_rate=0, disk_mb=0)):
        for c in ([args.only] if args.only else ['afsmc', 'lqr', 'both']):
            runs = {pr: [] for pr in priorities}
            for i in range(args.repeat):
                for pr in priorities:
                    extra = {} if pr is None else {'mcap_recorder': {'realtime_priority': pr}}
                    res = run_graph(c, 'normal', 'realtime', args.duration, args.domain_id,
                                    env, composed=args.composed, extra=extra)
                    label = (f'{c} loop(s) + recorder(s)'
                             + ('' if pr is None else f', recorder priority {pr}')
                             + (f', run {i + 1}' if args.repeat > 1 else ''))
                    report(label, res, args.duration)
                    runs[pr].append(res)
            if args.repeat > 1:
                for pr, rs in runs.items():
                    summarize(c + ('' if pr is None else f', recorder priority {pr}'), rs,
                              args.duration)


if __name__ == '__main__':
    main()
