"""Process faults in figures: what a killed or stopped recorder loses, the watchdog's delay.

``python bench/bench_faults.py [--repeat 5] [--load] [--seconds 2:6]`` runs the realtime
loop (AFSMC, one process per node, recorded) and, each repeat:

- kills the recorder with SIGKILL at a random moment, recovers the bag and counts the
  states lost: those the plant had published (its own step, from a service answer right
  after the kill) but the recovered bag lacks, in states and in seconds;
- stops the recorder with SIGINT and counts the states its finished bag lacks;
- kills the controller and measures, in plant time, how long the plant held the last
  command before it applied the safe input (the watchdog is 50 ms).

``--load`` runs ``bench/load.py``'s synthetic load beside it.  The figures depend on the
machine; the tests assert only what holds whatever its speed.
"""

import argparse
import pathlib
import platform
import re
import sys
import tempfile
import time

import numpy as np

from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from hover_afsmc.analysis.bags import messages
from hover_afsmc.graph.plan import plan_graph
from hover_afsmc.graph.processes import Graph, ros_env
from hover_afsmc.recording.bag import recover
from load import with_load
from hover_afsmc.testing.probe import fresh_domain, plant_step, Probe

NS = '/afsmc'


def _steps(bag, origin):
    return sorted({plant_step(m.header.stamp, origin)
                   for _, _, m in messages(bag, [f'{NS}/state'])})


def _run_loop(tmp, topics):
    domain = fresh_domain()
    probe = Probe(domain, topics)
    specs = plan_graph('afsmc', 'normal', 'realtime', bag_dir=tmp / 'bags',
                       extra={'plant_sim': {'duration': -1.0, 'start_delay': 2.0}})
    for s in specs:
        if s.name == 'plant_sim':
            s.parameters['wait_for_subscribers'] += 1
    graph = Graph(specs, tmp / 'logs', ros_env(domain_id=domain)).start()
    ok = probe.wait_for(lambda: probe.count(f'{NS}/state') > 300, 60)
    if not ok:
        graph.stop()
        probe.close()
        raise RuntimeError('the loop did not start: ' + graph.log_text('afsmc/plant_sim'))
    return graph, probe, probe.time_origin(f'{NS}/fault_status')


def sigkill_loss(tmp, rng, window):
    """One SIGKILL of the recorder: (states lost, plant steps published)."""
    topics = {f'{NS}/state': JointState, f'{NS}/fault_status': DiagnosticArray}
    graph, probe, origin = _run_loop(tmp, topics)
    try:
        clear = (Trigger, f'{NS}/plant_sim/clear_faults', Trigger.Request())
        assert probe.call(*clear, keep=True).success
        time.sleep(float(rng.uniform(*window)))
        graph.procs['afsmc/mcap_recorder'].kill()
        resp = probe.call(*clear, keep=True)
        graph.procs['afsmc/mcap_recorder'].wait()
    finally:
        graph.stop()
        probe.close()
    published = int(round(float(re.search(r't = ([0-9.]+) s', resp.message).group(1))
                          * 1000)) + 1
    out, _ = recover(tmp / 'bags' / 'normal_afsmc')
    steps = _steps(out, origin)
    assert steps == list(range(len(steps))), 'the recovered states are not contiguous'
    return published - len(steps), published


def sigint_loss(tmp, seconds):
    """One SIGINT of the recorder: states published before it that the bag lacks."""
    topics = {f'{NS}/state': JointState, f'{NS}/fault_status': DiagnosticArray}
    graph, probe, origin = _run_loop(tmp, topics)
    try:
        clear = (Trigger, f'{NS}/plant_sim/clear_faults', Trigger.Request())
        assert probe.call(*clear, keep=True).success
        time.sleep(seconds)
        resp = probe.call(*clear, keep=True)           # the plant's step at the signal
        graph.signal('afsmc/mcap_recorder', 2)
        assert graph.wait(['afsmc/mcap_recorder'], 30)
    finally:
        graph.stop()
        probe.close()
    before = int(round(float(re.search(r't = ([0-9.]+) s', resp.message).group(1)) * 1000))
    steps = set(_steps(tmp / 'bags' / 'normal_afsmc', origin))
    return sum(1 for k in range(before) if k not in steps)


def watchdog_delay(tmp):
    """Plant time (s) from the last commanded step to the safe input, after a kill."""
    topics = {f'{NS}/applied_thrust': JointState, f'{NS}/state': JointState,
              f'{NS}/fault_status': DiagnosticArray}
    graph, probe, origin = _run_loop(tmp, topics)
    try:
        graph.procs['afsmc/afsmc_controller'].kill()
        t_kill = time.monotonic()

        def safe():
            return [plant_step(m.header.stamp, origin)
                    for t, m in probe.take(f'{NS}/applied_thrust')
                    if t > t_kill and list(m.effort) == [0.0] * 4]
        probe.wait_for(lambda: len(safe()) > 50, 20)
        applied = sorted((plant_step(m.header.stamp, origin), list(m.effort))
                         for _, m in probe.take(f'{NS}/applied_thrust'))
    finally:
        graph.stop()
        probe.close()
    k_safe = min(safe())
    # The last command came where the applied forces stopped changing: from there the
    # plant held it (zero-order hold) until the watchdog gave up on it.
    before = [(k, eff) for k, eff in applied if k < k_safe]
    k_held = before[-1][0]
    for (k, eff), (_, nxt) in zip(reversed(before[:-1]), reversed(before[1:])):
        if eff != nxt:
            break
        k_held = k
    return (k_safe - k_held) * 1e-3


def main(argv=None):
    """Print the fault figures."""
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--repeat', type=int, default=3)
    p.add_argument('--load', action='store_true', help="run bench/load.py's load beside")
    p.add_argument('--seconds', default='2:6', help='range of the random kill time (s)')
    args = p.parse_args(argv)
    lo, hi = map(float, args.seconds.split(':'))
    rng = np.random.default_rng()
    print(f'# process faults, realtime AFSMC loop, {args.repeat} repeats, '
          f'{"with" if args.load else "without"} synthetic load, {platform.machine()}, '
          f'{time.strftime("%Y-%m-%d")}', flush=True)
    kills, ints, delays = [], [], []
    with (with_load() if args.load else with_load(busy=0, spawn_rate=0, disk_mb=0)):
        for i in range(args.repeat):
            with tempfile.TemporaryDirectory() as d:
                lost, published = sigkill_loss(pathlib.Path(d), rng, (lo, hi))
            kills.append(lost)
            print(f'SIGKILL {i + 1}: {lost} of {published} states lost ({lost * 1e-3:.3f} s)',
                  flush=True)
            with tempfile.TemporaryDirectory() as d:
                ints.append(sigint_loss(pathlib.Path(d), float(rng.uniform(lo, hi))))
            print(f'SIGINT {i + 1}: {ints[-1]} states lost', flush=True)
            with tempfile.TemporaryDirectory() as d:
                delays.append(watchdog_delay(pathlib.Path(d)))
            print(f'watchdog {i + 1}: the last command held {delays[-1] * 1e3:.0f} ms of plant '
                  'time, then the safe input', flush=True)
    print(f'SIGKILL: worst {max(kills)} states ({max(kills) * 1e-3:.3f} s), median '
          f'{int(np.median(kills))}; SIGINT: worst {max(ints)}; watchdog: worst '
          f'{max(delays) * 1e3:.0f} ms (timeout 50 ms)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
