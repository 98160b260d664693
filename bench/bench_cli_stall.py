"""The ros2 command line beside a realtime loop: does a new participant stall the loop.

``python bench/bench_cli_stall.py [--seconds 20] [--calls 10] [--load]`` runs one realtime
loop (AFSMC, one process per node, no recorder) and watches its own ``loop_stats`` (one
window a second: the longest period, the watchdog's ticks, fresh commands).  It does so
for ``--seconds`` with nothing else, then for as long with ``--calls`` ros2 commands spread
over the time (``ros2 topic list``, ``ros2 param get``, ``ros2 topic echo --once``, each a
new participant: ``--no-daemon``), side by side.  ``--load`` runs bench/load.py's load
beside both.  The watchdog is 50 ms: a trip is a tick that applied the safe input.
"""

import argparse
import os
import pathlib
import platform
import subprocess
import sys
import tempfile
import time

from diagnostic_msgs.msg import DiagnosticArray

from hover_afsmc.graph.plan import plan_graph
from hover_afsmc.graph.processes import Graph, ros_env
from hover_afsmc.testing.probe import fresh_domain, Probe
from hover_afsmc.testing.workspace import ros2_path

NS = '/afsmc'
CALLS = ('ros2 topic list --no-daemon', 'ros2 param get --no-daemon /afsmc/plant_sim dt',
         'ros2 topic echo --no-daemon --once /afsmc/loop_stats')


def _windows(probe, since):
    """Return the loop_stats windows received after ``since`` (monotonic s), as dicts."""
    out = []
    for t, m in probe.take(f'{NS}/loop_stats'):
        if t > since:
            out.append({kv.key: float(kv.value) for kv in m.status[0].values})
    return out


def _phase(probe, seconds, calls, env, ros2, only=None):
    """Run one phase; return (windows, wall times of the CLI calls)."""
    t0 = time.monotonic()
    took = []
    if calls:
        gap = seconds / (calls + 1)
        for i in range(calls):
            time.sleep(max(0.0, t0 + gap * (i + 1) - time.monotonic()))
            cmd = CALLS[i % len(CALLS) if only is None else only].replace('ros2', ros2, 1).split()
            c0 = time.monotonic()
            subprocess.run(cmd, env=env, capture_output=True, timeout=120)
            took.append(time.monotonic() - c0)
    time.sleep(max(0.0, t0 + seconds + 1.5 - time.monotonic()))
    return _windows(probe, t0 + 1.0), took


def _summary(label, windows, took):
    worst = max((w['period_max_ms'] for w in windows), default=float('nan'))
    trips = sum(int(w.get('watchdog_ticks', 0)) for w in windows)
    fresh = sum(w['fresh_share'] for w in windows) / max(len(windows), 1)
    p99 = max((w['period_p99_ms'] for w in windows), default=float('nan'))
    calls = f'{len(took)} calls, median {sorted(took)[len(took) // 2]:.1f} s' if took else '-'
    return (f'{label:34s} {len(windows):7d} {worst:12.1f} {p99:10.2f} {trips:9d} '
            f'{fresh * 100:8.1f}   {calls}')


def main(argv=None):
    """Run the two phases and print them side by side."""
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--seconds', type=float, default=20.0)
    p.add_argument('--calls', type=int, default=10)
    p.add_argument('--load', action='store_true')
    p.add_argument('--realtime-priority', type=int, default=None,
                   help='SCHED_FIFO priority of the loop nodes (default: theirs, 80/70)')
    p.add_argument('--executor', choices=('events', 'loop', 'single'), default=None,
                   help="the loop nodes' executor (default: theirs)")
    p.add_argument('--only', type=int, default=None,
                   help='index of the one command to repeat (default: each in turn)')
    p.add_argument('--env', action='append', default=[], metavar='NAME=VALUE',
                   help='an environment variable for the loop nodes (e.g. a Fast DDS setting)')
    args = p.parse_args(argv)
    ros2 = ros2_path()
    if ros2 is None:
        print('bench_cli_stall: the ros2 command line is not installed; nothing to measure')
        return 0
    print(f'# realtime loop beside the ros2 command line, {platform.machine()}, '
          f'{os.cpu_count()} cores, {time.strftime("%Y-%m-%d")}'
          + (', with the synthetic load of bench/load.py' if args.load else '')
          + (f', realtime_priority {args.realtime_priority}'
             if args.realtime_priority is not None else '')
          + (f', executor {args.executor}' if args.executor else '')
          + ''.join(f', {e}' for e in args.env))
    domain = fresh_domain()
    env = ros_env(domain_id=domain)
    if args.executor:
        env['HOVER_EXECUTOR'] = args.executor
    loop_env = dict(env, **dict(e.split('=', 1) for e in args.env))
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        prio = ({} if args.realtime_priority is None
                else {'realtime_priority': args.realtime_priority})
        specs = plan_graph('afsmc', 'normal', 'realtime', run_dir=tmp / 'run', observers=0,
                           extra={'plant_sim': {'duration': -1.0, **prio},
                                  'afsmc_controller': prio, 'reference_generator': prio})
        probe = Probe(domain, {f'{NS}/loop_stats': DiagnosticArray}, reliable=False)
        load = None
        if args.load:
            sys.path.insert(0, str(pathlib.Path(__file__).parent))
            from load import with_load
            load = with_load()
            load.__enter__()
        try:
            with Graph(specs, tmp / 'logs', loop_env):
                assert probe.wait_for(lambda: probe.count(f'{NS}/loop_stats') >= 3, 90), \
                    'the loop did not start'
                quiet = _phase(probe, args.seconds, 0, env, ros2)
                busy = _phase(probe, args.seconds, args.calls, env, ros2, args.only)
        finally:
            if load is not None:
                load.__exit__(None, None, None)
            probe.close()
    print(f'{"phase":34s} {"windows":>7s} {"period max":>12s} {"p99 (ms)":>10s} '
          f'{"watchdog":>9s} {"fresh %":>8s}')
    print(_summary('loop alone', *quiet))
    print(_summary(f'loop, {args.calls} ros2 calls (new participants)', *busy))
    return 0


if __name__ == '__main__':
    sys.exit(main())
