"""Process faults in figures: what a killed or stopped recorder loses, the watchdog's delay.

``python bench/bench_faults.py [--repeat 5] [--loads none,load,heavy-disk]
[--loop-loads cpu,heavy-disk] [--seconds 2:6]`` runs the realtime loop (AFSMC, one
process per node, recorded) under each of ``--loads`` (the profiles of ``bench/load.py``)
and, each repeat:

- kills the recorder with SIGKILL at a random moment, recovers the bag and counts the
  states lost: those the plant had published (its own step, from a service answer right
  after the kill) after the newest state the recovered bag holds, in states and in
  seconds of their stamps; how long before the kill that state was received (wall time);
  and apart, any state missing before it (never received);
- stops the recorder with SIGINT and counts the states its finished bag lacks;
- kills the controller and measures, in plant time, how long the plant held the last
  command before it applied the safe input (the watchdog is 50 ms).

Then, under each of ``--loop-loads``, it runs the recorded loop for ``--loop-duration`` s to
its end: the loop's rate, fresh share and round trip, and the recorder's backlog over the
run (p50, p99, max of the age of the oldest message not yet in the file) and its slowest
chunk write, from the plant's loop statistics and the bag's metadata.  The tables at the
end put the loads side by side.  The figures depend on the machine; the tests assert only
what holds whatever its speed.
"""

import argparse
import os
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

from graph_bench import run_graph
from hover_afsmc.analysis.bags import messages
from hover_afsmc.graph.plan import plan_graph
from hover_afsmc.graph.processes import Graph, ros_env
from hover_afsmc.recording.bag import bag_info, read_raw, recover
from hover_afsmc.recording.cdr import read_clock
from load import profile_load, PROFILE_TEXT, PROFILES
from report import machine
from hover_afsmc.testing.probe import fresh_domain, plant_step, Probe

NS = '/afsmc'
#: What a SIGKILL may lose (s), the recorder's promise under load.
KILL_BOUND = 0.5


class Unmeasured(RuntimeError):
    """The loop did not start or answer in time (a machine too busy): the run tells nothing."""


def _plant_time(resp):
    """Plant time (s) of a clear_faults answer; Unmeasured if there was none."""
    if resp is None:
        raise Unmeasured('the plant did not answer clear_faults within 10 s')
    return float(re.search(r't = ([0-9.]+) s', resp.message).group(1))


def _measured(fn, *args):
    """Call ``fn(tmp, *args)`` in a fresh directory, again (5 times at most) if Unmeasured."""
    for attempt in range(5):
        try:
            with tempfile.TemporaryDirectory() as d:
                return fn(pathlib.Path(d), *args)
        except Unmeasured as exc:
            print(f'  (run discarded: {exc})', flush=True)
    print('  (five runs in a row could not be measured: the machine is too busy; this run '
          'is left out)', flush=True)
    return None


def quiet_domain(listen=1.0):
    """Return a fresh ROS_DOMAIN_ID on which no other node is seen within ``listen`` s.

    On a machine shared with other work, another graph on the same domain would mix its
    topics into this one's (a recorder then sees two plants' stamps).
    """
    for _ in range(20):
        domain = fresh_domain()
        probe = Probe(domain, {}, name='domain_check')
        try:
            time.sleep(listen)
            others = [n for n in probe.node.get_node_names() if n != 'domain_check']
        finally:
            probe.close()
        if not others:
            return domain
        print(f'  (domain {domain} is in use by {len(others)} other node(s); another one)',
              flush=True)
    raise SystemExit('no quiet ROS domain found in 20 tries')


def _steps(bag, origin):
    return sorted({plant_step(m.header.stamp, origin)
                   for _, _, m in messages(bag, [f'{NS}/state'])})


def _run_loop(tmp, topics, recorder=None):
    domain = quiet_domain()
    probe = Probe(domain, topics)
    # The probe is one more state reader the plant waits for (observers=1).
    specs = plan_graph('afsmc', 'normal', 'realtime', bag_dir=tmp / 'bags', run_dir=tmp / 'run',
                       extra={'plant_sim': {'duration': -1.0, 'start_delay': 2.0},
                              'mcap_recorder': dict(recorder or {})}, observers=1)
    graph = Graph(specs, tmp / 'logs', ros_env(domain_id=domain)).start()
    ok = probe.wait_for(lambda: probe.count(f'{NS}/state') > 300, 60)
    if not ok:
        graph.stop()
        probe.close()
        raise Unmeasured('the probe saw fewer than 300 states within 60 s')
    return graph, probe, probe.time_origin(f'{NS}/fault_status')


def sigkill_loss(tmp, rng, window, recorder=None):
    """One SIGKILL of the recorder; return a dict of what it lost.

    ``lost``: states the plant had published after the newest readable one (their stamps
    span ``lost`` dt); ``gaps``: states missing before it, never received; ``published``;
    ``received_age``: s of wall time from the receipt of the newest readable state to the
    kill; ``stamp_age``: s from that state's stamp to the kill, which adds ``drift``, how
    far the plant's stamps (origin + k dt) ran behind the wall clock by then (a tick it
    could not keep is not made up).
    """
    topics = {f'{NS}/state': JointState, f'{NS}/fault_status': DiagnosticArray}
    graph, probe, origin = _run_loop(tmp, topics, recorder)
    try:
        clear = (Trigger, f'{NS}/plant_sim/clear_faults', Trigger.Request())
        _plant_time(probe.call(*clear, keep=True))
        time.sleep(float(rng.uniform(*window)))
        t_kill = time.time_ns()
        graph.procs['afsmc/mcap_recorder'].kill()
        resp = probe.call(*clear, keep=True)
        graph.procs['afsmc/mcap_recorder'].wait()
    finally:
        graph.stop()
        probe.close()
    published = int(round(_plant_time(resp) * 1000)) + 1
    out, _ = recover(tmp / 'bags' / 'normal_afsmc')
    states = sorted((read_clock(data), log_ns) for _, _, log_ns, data in
                    read_raw(out, [f'{NS}/state']))
    steps = sorted({plant_step(stamp, origin) for stamp, _ in states})
    stamp, received = states[-1]
    stamp_age = (t_kill - stamp) / 1e9
    drift = (t_kill - (origin + (published - 1) * 1_000_000)) / 1e9
    # The tail a kill loses, and apart from it the states missing before the newest
    # readable one (the recorder never received them: a starved process).
    return {'lost': published - 1 - steps[-1], 'gaps': steps[-1] + 1 - len(steps),
            'published': published, 'received_age': (t_kill - received) / 1e9,
            'stamp_age': stamp_age, 'drift': drift}


def sigint_loss(tmp, seconds, recorder=None):
    """One SIGINT of the recorder: states published before it that the bag lacks.

    Return a dict: ``lost``, and the recorder's ``counts`` of states (received, written,
    dropped, missing: never received) from the bag's metadata.
    """
    topics = {f'{NS}/state': JointState, f'{NS}/fault_status': DiagnosticArray}
    graph, probe, origin = _run_loop(tmp, topics, recorder)
    try:
        clear = (Trigger, f'{NS}/plant_sim/clear_faults', Trigger.Request())
        _plant_time(probe.call(*clear, keep=True))
        time.sleep(seconds)
        resp = probe.call(*clear, keep=True)           # the plant's step at the signal
        graph.signal('afsmc/mcap_recorder', 2)
        assert graph.wait(['afsmc/mcap_recorder'], 30)
    finally:
        graph.stop()
        probe.close()
    before = int(round(_plant_time(resp) * 1000))
    bag = tmp / 'bags' / 'normal_afsmc'
    steps = set(_steps(bag, origin))
    data = bag_info(bag)['custom_data']
    return {'lost': sum(1 for k in range(before) if k not in steps),
            'counts': {k: int(data[f'{k}_states'])
                       for k in ('received', 'written', 'dropped', 'missing')}}


def watchdog_delay(tmp):
    """Plant time (s) from the last commanded step to the safe input, after a kill.

    Read from the loop's bag, which holds every step (its recorder is ahead of everything
    at normal priority): a probe at normal priority misses stretches under load, and a
    gap before the safe input would read as a long hold.
    """
    topics = {f'{NS}/applied_thrust': JointState, f'{NS}/state': JointState,
              f'{NS}/fault_status': DiagnosticArray}
    graph, probe, origin = _run_loop(tmp, topics)
    try:
        graph.procs['afsmc/afsmc_controller'].kill()
        t_kill = time.monotonic()
        probe.wait_for(lambda: sum(1 for t, m in probe.take(f'{NS}/applied_thrust')
                                   if t > t_kill and not any(m.effort)) > 50, 20)
        time.sleep(0.5)
    finally:
        graph.stop()
        probe.close()
    bag = tmp / 'bags' / 'normal_afsmc'
    applied = sorted((plant_step(m.header.stamp, origin), list(m.effort))
                     for _, _, m in messages(bag, [f'{NS}/applied_thrust']))
    steps = [k for k, _ in applied]
    if steps != list(range(steps[0], steps[0] + len(steps))):
        raise Unmeasured('the bag misses steps of applied_thrust')
    # The safe input runs from the watchdog's trip to the end (0 N also before step 0's
    # first command, which is not the one measured).
    held = [k for k, eff in applied if any(eff)]
    if not held or held[-1] == steps[-1]:
        raise Unmeasured('no safe input in the bag after the kill')
    k_safe = held[-1] + 1
    # The last command came where the applied forces stopped changing: from there the
    # plant held it (zero-order hold) until the watchdog gave up on it.
    before = [(k, eff) for k, eff in applied if k < k_safe]
    k_held = before[-1][0]
    for (k, eff), (_, nxt) in zip(reversed(before[:-1]), reversed(before[1:])):
        if eff != nxt:
            break
        k_held = k
    return (k_safe - k_held) * 1e-3


def loop_figures(duration, extra=None):
    """Run the recorded realtime loop to its end; return the loop's and recorder's figures."""
    res = run_graph('afsmc', 'normal', 'realtime', duration, quiet_domain(), extra=extra)
    st = res['stats'].get('afsmc/plant_sim') or {}
    data = bag_info(res['dir'] / 'bags' / 'normal_afsmc')['custom_data']
    return {'rate': st.get('achieved_rate_hz', float('nan')),
            'fresh': st.get('fresh_share', float('nan')) * 100,
            'rtt_p50': st.get('round_trip_p50_ms', float('nan')),
            'rtt_p99': st.get('round_trip_p99_ms', float('nan')),
            'backlog': tuple(float(data[f'backlog_{q}_s']) for q in ('p50', 'p99', 'max')),
            'write': float(data['slowest_chunk_write_s']) * 1e3,
            'dropped': int(data['dropped_messages']),
            'missing': int(data['missing_states']),
            'received': int(data['received_messages'])}


def _print_loop(label, f):
    print(f'{label}: rate {f["rate"]:.1f} Hz, fresh {f["fresh"]:.2f} %, round trip p50 '
          f'{f["rtt_p50"]:.3f} / p99 {f["rtt_p99"]:.3f} ms; recorder backlog p50 '
          '{:.3f} / p99 {:.3f} / max {:.3f} s'.format(*f['backlog'])
          + f', slowest chunk write {f["write"]:.1f} ms, {f["dropped"]} of {f["received"]} '
          f'messages dropped, {f["missing"]} states never received', flush=True)


def _faults_under(load, args, rng, writers):
    """Run the SIGKILL, SIGINT and watchdog runs under one load; return their results.

    ``writers`` is a list of (label, recorder parameters): each run is made with each,
    one after the other, so that they share the minutes of the machine.
    """
    lo, hi = map(float, args.seconds.split(':'))
    out = {f'{load}{label}': ([], [], []) for label, _ in writers}
    with profile_load(load):
        for i in range(args.repeat):
            for label, rec in writers:
                kills, ints, delays = out[f'{load}{label}']
                name = f'{load}{label}'
                k = _measured(sigkill_loss, rng, (lo, hi), rec)
                if k is None:
                    continue
                kills.append(k)
                print(f'{name} SIGKILL {i + 1}: {k["lost"]} of {k["published"]} states lost '
                      f'({k["lost"] * 1e-3:.3f} s of stamps); the newest readable state was '
                      f'received {k["received_age"]:.3f} s before the kill, stamped '
                      f'{k["stamp_age"]:.3f} s before it (the plant ran {k["drift"]:.3f} s '
                      'behind the wall clock)'
                      + (f'; {k["gaps"]} states missing before it, never received'
                         if k['gaps'] else ''), flush=True)
                r = _measured(sigint_loss, float(rng.uniform(lo, hi)), rec)
                if r is None:
                    continue
                ints.append(r)
                c = r['counts']
                print(f'{name} SIGINT {i + 1}: {r["lost"]} states lost'
                      + (f' (the bag says: {c["received"]} received, {c["written"]} written, '
                         f'{c["dropped"]} dropped, {c["missing"]} missing, never received)'
                         if r['lost'] else ''), flush=True)
                if args.watchdog and not label:
                    d = _measured(watchdog_delay)
                    if d is None:
                        continue
                    delays.append(d)
                    print(f'{name} watchdog {i + 1}: the last command held '
                          f'{delays[-1] * 1e3:.0f} ms of plant time, then the safe input',
                          flush=True)
    return out


def main(argv=None):
    """Print the fault figures."""
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--repeat', type=int, default=3, help='runs of each fault under each load')
    p.add_argument('--loads', default='none,load,heavy-disk',
                   help=f'load profiles of bench/load.py, side by side ({", ".join(PROFILES)})')
    p.add_argument('--loop-loads', default='cpu,heavy-disk',
                   help='load profiles under which the loop runs to its end (empty: none)')
    p.add_argument('--loop-duration', type=float, default=20.0, help='s of each loop run')
    p.add_argument('--loop-repeat', type=int, default=2, help='loop runs under each load')
    p.add_argument('--inline-too', action='store_true',
                   help='each run also with the writer in the receive path (max_cache_size '
                        '0), side by side')
    p.add_argument('--no-watchdog', dest='watchdog', action='store_false',
                   help='skip the controller kills')
    p.add_argument('--seconds', default='2:6', help='range of the random kill time (s)')
    args = p.parse_args(argv)
    loads = [v for v in args.loads.split(',') if v]
    loop_loads = [v for v in args.loop_loads.split(',') if v]
    for name in loads + loop_loads:
        if name not in PROFILES:
            p.error(f'unknown load {name!r}; known: {", ".join(PROFILES)}')
    rng = np.random.default_rng()
    print(f'# process faults, realtime AFSMC loop, {args.repeat} repeats under each load, '
          f'{platform.machine()}, {time.strftime("%Y-%m-%d")}', flush=True)
    print(f'# {machine()}')
    for name in dict.fromkeys(loads + loop_loads):
        print(f'# load {name}: {PROFILE_TEXT[name]}')
    print('# load average of the machine before: {:.1f} {:.1f} {:.1f}'.format(*os.getloadavg()))
    writers = [('', None)] + ([(' inline', {'max_cache_size': 0})] if args.inline_too
                              else [])
    results = {}
    for load in loads:
        results.update(_faults_under(load, args, rng, writers))
    loops = {}
    for load in loop_loads:
        with profile_load(load):
            for i in range(args.loop_repeat):
                for label, rec in writers:
                    f = loop_figures(args.loop_duration, rec and {'mcap_recorder': rec})
                    loops.setdefault(load + label, []).append(f)
                    _print_loop(f'{load}{label} loop {i + 1}', f)

    print('# load average of the machine after: {:.1f} {:.1f} {:.1f}'.format(*os.getloadavg()))
    print(f'\nRecorder faults, {args.repeat} runs under each load (median / worst; '
          f'{KILL_BOUND} s = {int(KILL_BOUND * 1000)} states)')
    print('SIGKILL: the tail lost (states after the newest readable one), how many runs kept '
          'it within 0.5 s of stamps and of wall time, how long before the kill the newest\n'
          'readable state was received and stamped; states never received (missing before '
          'it, all runs).  SIGINT: states lost, worst run, and of them received but not\n'
          'written (dropped or lost by the recorder).')
    print(f'{"load":<18} {"SIGKILL lost (states)":>22} {"within 0.5 s":>13} '
          f'{"received before kill (s)":>25} {"stamped before kill (s)":>24} '
          f'{"never received":>15} {"SIGINT lost":>12} {"not written":>12} '
          f'{"watchdog (ms)":>14}')
    for load, (kills, ints, delays) in results.items():
        if not kills or not ints:
            print(f'{load:<18} no run could be measured')
            continue
        lost = [k['lost'] for k in kills]
        age = [k['received_age'] for k in kills]
        stamp = [k['stamp_age'] for k in kills]
        within = sum(1 for k in kills if k['lost'] * 1e-3 <= KILL_BOUND
                     and k['received_age'] <= KILL_BOUND)
        wd = f'{max(delays) * 1e3:.0f}' if delays else '-'
        print(f'{load:<18} {np.median(lost):>14.0f} / {max(lost):>5} {within:>7} of '
              f'{len(kills):<3} {np.median(age):>17.3f} / {max(age):.3f} '
              f'{np.median(stamp):>16.3f} / {max(stamp):.3f} '
              f'{sum(k["gaps"] for k in kills):>15} {max(r["lost"] for r in ints):>12} '
              f'{max(r["counts"]["received"] - r["counts"]["written"] for r in ints):>12} '
              f'{wd:>14}')
    if loops:
        print(f'\nThe loop with its recorder, {args.loop_duration:g} s to its end, '
              f'{args.loop_repeat} runs under each load (median; worst for round trip p99, '
              'backlog max and chunk write)')
        print(f'{"load":<18} {"rate (Hz)":>9} {"fresh (%)":>9} {"round trip p50/p99 (ms)":>24} '
              f'{"backlog p50/p99/max (s)":>24} {"chunk write (ms)":>16} {"dropped":>8} '
              f'{"never received":>15}')
        for load, runs in loops.items():
            def med(key):
                return float(np.median([r[key] for r in runs]))
            backlog = (np.median([r['backlog'][0] for r in runs]),
                       np.median([r['backlog'][1] for r in runs]),
                       max(r['backlog'][2] for r in runs))
            print(f'{load:<18} {med("rate"):>9.1f} {med("fresh"):>9.2f} '
                  f'{med("rtt_p50"):>14.3f} / {max(r["rtt_p99"] for r in runs):.3f} '
                  '{:>13.3f} / {:.3f} / {:.3f}'.format(*backlog)
                  + f' {max(r["write"] for r in runs):>16.1f} '
                  f'{sum(r["dropped"] for r in runs):>8} {sum(r["missing"] for r in runs):>15}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
