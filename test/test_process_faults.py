"""Faults of the software itself: killed controllers, stopped recorders, diverging plants."""

import os
import pathlib
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from graph_helpers import running_graph
from hover_afsmc.analysis.bags import messages
from hover_afsmc.graph.processes import Graph, ros_env
from hover_afsmc.recording.bag import bag_info, BagError, check_mcap, read_raw, recover
from ros_probe import fresh_domain, Probe

NS = '/afsmc'


def _k(stamp):
    return (stamp.sec * 1_000_000_000 + stamp.nanosec + 500_000) // 1_000_000


def _watchdog(msg):
    return next(s for s in msg.status if s.name.endswith('command watchdog'))


# Timing on a shared 2-core host: a failure here was, every time it was traced, the
# test-side probe lagging a loaded machine; rerun, the assertions unchanged.
@pytest.mark.flaky(reruns=2, reruns_delay=2)
def test_killed_controller_triggers_the_watchdog_and_a_restart_takes_over(tmp_path):
    topics = {f'{NS}/applied_thrust': JointState, f'{NS}/fault_status': DiagnosticArray,
              f'{NS}/state': JointState}
    with running_graph(tmp_path, topics, 'afsmc', 'normal', 'realtime',
                       extra={'plant_sim': {'duration': -1.0}}) as (graph, probe):
        assert probe.wait_for(lambda: probe.count(f'{NS}/state') > 500, 60)
        key = 'afsmc/afsmc_controller'
        graph.procs[key].kill()
        graph.procs[key].wait()
        t_kill = time.monotonic()

        def safe_steps():
            return [_k(m.header.stamp) for t, m in probe.take(f'{NS}/applied_thrust')
                    if t > t_kill and list(m.effort) == [0.0] * 4]
        assert probe.wait_for(lambda: len(safe_steps()) > 200, 20), \
            'the safe input was never applied'
        applied = sorted((_k(m.header.stamp), list(m.effort))
                         for _, m in probe.take(f'{NS}/applied_thrust'))
        k_safe = min(safe_steps())
        k_last = max(k for k, eff in applied if k < k_safe and eff != [0.0] * 4)
        # In plant time (the probe may lag the loop): the safe input follows the last
        # commanded step within the 50 ms watchdog plus the lateness of that last command.
        assert (k_safe - k_last) * 1e-3 <= 0.05 + 0.05
        assert all(eff == [0.0] * 4 for k, eff in applied if k >= k_safe)
        status = [m for t, m in probe.take(f'{NS}/fault_status') if t > t_kill]
        assert any(_watchdog(m).level == DiagnosticStatus.ERROR
                   and 'safe input' in _watchdog(m).message for m in status)
        assert len(safe_steps()) > 200                      # and the plant kept stepping
        spec = next(s for s in graph.specs if s.key == key)
        graph.start(spec)                                          # a new controller
        t_restart = time.monotonic()
        assert probe.wait_for(lambda: any(
            t > t_restart and _watchdog(m).level == DiagnosticStatus.OK
            for t, m in probe.take(f'{NS}/fault_status')), 30)
        k_restart = max(safe_steps())      # a step under the safe input, after the kill
        # The new controller's commands reach the rotors again (judged by plant steps, as
        # this probe may lag the loop).
        assert probe.wait_for(lambda: any(
            _k(m.header.stamp) > k_restart and list(m.effort) != [0.0] * 4
            for _, m in probe.take(f'{NS}/applied_thrust')), 30)
        assert graph.poll()['afsmc/plant_sim'] is None


def _state_steps(bag):
    return sorted({_k(m.header.stamp) for _, _, m in messages(bag, [f'{NS}/state'])})


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_recorder_stopped_by_a_signal_leaves_a_complete_bag(tmp_path, sig):
    bag_dir = tmp_path / 'bags'
    with running_graph(tmp_path, {f'{NS}/state': JointState}, 'afsmc', 'normal', 'lockstep',
                       extra={'plant_sim': {'duration': -1.0}}, bag_dir=bag_dir) as (g, p):
        assert p.wait_for(lambda: p.count(f'{NS}/state') > 1500, 60)
        g.signal('afsmc/mcap_recorder', sig)
        assert g.wait(['afsmc/mcap_recorder'], 20)
        assert g.poll()['afsmc/mcap_recorder'] == 0
        log = g.log_text('afsmc/mcap_recorder')
    bag = bag_dir / 'normal_afsmc'
    check_mcap(bag)
    assert (bag / 'metadata.yaml').exists()
    steps = _state_steps(bag)
    # The recorder may lag the loop (up to max_record_lag steps): what it had received when
    # the signal came is all in the bag, from step 0 on, none missing.
    assert len(steps) > 1000 and steps == list(range(len(steps)))
    written = int(re.search(r'bag complete: (\d+) messages', log).group(1))
    assert written == sum(1 for _ in read_raw(bag))


def test_recorder_killed_loses_at_most_one_chunk(tmp_path):
    bag_dir = tmp_path / 'bags'
    rng = np.random.default_rng(20261213)
    chunk = 262144
    # Realtime: the loop runs at 1 kHz and the recorder keeps up, so what it loses is what
    # it held (a lockstep loop running flat out without flow control can outrun it, and
    # then the states still on their way count as lost too).
    with running_graph(tmp_path, {f'{NS}/state': JointState}, 'afsmc', 'normal', 'realtime',
                       extra={'plant_sim': {'duration': -1.0}}, bag_dir=bag_dir) as (g, p):
        assert p.wait_for(lambda: p.count(f'{NS}/state') > 500, 60)
        clear = (Trigger, f'{NS}/plant_sim/clear_faults', Trigger.Request())
        assert p.call(*clear, keep=True).success          # the client is matched from now on
        time.sleep(float(rng.uniform(1.0, 3.0)))                   # a random moment
        g.procs['afsmc/mcap_recorder'].kill()
        # The plant's own step just after the kill (its clear_faults answer says 'from t =
        # 1.234 s'): every state published before the kill, and the few of the call's
        # round trip.  Not what this probe has seen: it may lag the loop by hundreds.
        resp = p.call(*clear, keep=True)
        assert resp is not None and resp.success
        g.procs['afsmc/mcap_recorder'].wait()
    bag = bag_dir / 'normal_afsmc'
    with pytest.raises(BagError, match='truncated'):
        check_mcap(bag)
    out, n = recover(bag)
    check_mcap(out)
    steps = _state_steps(out)
    assert steps == list(range(len(steps)))
    published = int(round(float(re.search(r't = ([0-9.]+) s', resp.message).group(1))
                          * 1000)) + 1
    lost = published - len(steps)
    total_bytes = sum(len(d) for _, _, _, d in read_raw(out))
    bytes_per_step = total_bytes / max(len(steps), 1)
    window = chunk / bytes_per_step                  # one chunk of this loop's messages
    (tmp_path / 'loss.txt').write_text(f'{lost} {window:.0f}\n')
    print(f'SIGKILL: {lost} of {published} states lost; chunk window {window:.0f} steps')
    assert 0 <= lost <= window + 200                 # + the 0.2 s flush period at ~1 kHz


def _diverging_scenario(tmp_path):
    path = tmp_path / 'diverge.yaml'
    path.write_text('name: diverge\nduration: 5.0\ndt: 0.001\nplant: paper\n'
                    'lqr: {gain: design, b_roll: 0.001, b_pitch: 0.001}\nfaults: []\n')
    return path


def test_diverging_plant_stops_says_why_and_keeps_the_bag(tmp_path):
    scen = _diverging_scenario(tmp_path)
    out = tmp_path / 'runs'
    r = subprocess.run([sys.executable, '-m', 'hover_afsmc.cli.run_experiment', '--scenario',
                        scen, '--controller', 'lqr', '--out', out, '--domain-id',
                        str(fresh_domain()), '--quiet'], capture_output=True, text=True,
                       timeout=180)
    assert r.returncode == 3, r.stdout + r.stderr
    log = (out / 'logs' / 'diverge' / 'lqr_plant_sim.log').read_text()
    assert 'state diverged at t = ' in log
    bag = out / 'diverge_lqr'
    check_mcap(bag)
    states = [_k(m.header.stamp) for _, _, m in messages(bag, ['/lqr/state'])]
    status = [m for _, _, m in messages(bag, ['/lqr/fault_status'])]
    assert sorted(set(states)) == list(range(max(states) + 1)) and 100 < max(states) < 5000
    assert any(s.name == 'plant_sim: state' and 'diverged' in s.message
               for m in status for s in m.status)


def test_run_experiment_interrupted_stops_every_child_and_finishes_bags(tmp_path):
    scen = tmp_path / 'interrupt_me.yaml'
    scen.write_text(pathlib.Path('config/scenarios/normal.yaml').read_text()
                    .replace('name: normal', 'name: interrupt_me'))
    out = tmp_path / 'runs'
    proc = subprocess.Popen([sys.executable, '-m', 'hover_afsmc.cli.run_experiment',
                             '--scenario', scen, '--controller', 'both', '--out', out,
                             '--domain-id', str(fresh_domain()), '--quiet'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=pathlib.Path(__file__).resolve().parents[1])
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not all(
                (out / f'interrupt_me_{c}' / f'interrupt_me_{c}_0.mcap').exists()
                for c in ('afsmc', 'lqr')):
            time.sleep(0.2)
        time.sleep(3.0)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, stdout + stderr
    for c in ('afsmc', 'lqr'):
        check_mcap(out / f'interrupt_me_{c}')
        assert (out / f'interrupt_me_{c}' / 'metadata.yaml').exists()
    left = []
    for pid in os.listdir('/proc'):
        if pid.isdigit():
            try:
                cmd = open(f'/proc/{pid}/cmdline', 'rb').read()
            except OSError:
                continue
            if str(scen).encode() in cmd:
                left.append(pid)
    assert left == [], 'child processes left running'


def test_recorder_counts_the_states_it_never_received(tmp_path):
    from hover_afsmc.graph.plan import NodeSpec
    from hover_afsmc.nodes.cdr import JointStateWriter
    from hover_afsmc.recording.bag import bag_topics
    domain = fresh_domain()
    bag = tmp_path / 'bag'
    spec = NodeSpec('mcap_recorder', 'mcap_recorder', '/afsmc',
                    {'output': str(bag), 'topics': ['state']})
    probe = Probe(domain, {})
    graph = Graph([spec], tmp_path / 'logs', ros_env(domain_id=domain))
    try:
        pub = probe.node.create_publisher(JointState, '/afsmc/state', 1000)
        graph.start()
        assert probe.wait_for(lambda: pub.get_subscription_count() > 0, 30)
        writer = JointStateWriter(['roll', 'pitch', 'yaw'])
        steps = [k for k in range(300) if not 100 <= k < 107 and k != 200]   # 8 left out
        for k in steps:
            pub.publish(writer.serialize(k * 1_000_000, [0.0] * 3, [0.0] * 3, [0.0] * 3))
        time.sleep(1.0)
        assert graph.stop_one('afsmc/mcap_recorder') == 0
    finally:
        graph.stop()
        probe.close()
    assert bag_topics(bag)['/afsmc/state'][1] == len(steps)
    assert bag_info(bag)['custom_data']['missing_states'] == '8'
    log = graph.log_text('afsmc/mcap_recorder')
    assert 'state(s) missing before t = 0.107 s' in log and '8 state(s) missing' in log
