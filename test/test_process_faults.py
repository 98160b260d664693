"""Faults of the software itself: killed controllers, stopped recorders, diverging plants."""

import os
import pathlib
import re
import signal
import subprocess
import sys
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from sensor_msgs.msg import JointState

from hover_afsmc.testing.graph import running_graph
from hover_afsmc.analysis.bags import messages
from hover_afsmc.graph.processes import Graph, ros_env
from hover_afsmc.recording.bag import bag_info, BagError, check_mcap, read_raw, recover
from hover_afsmc.testing.probe import fresh_domain, plant_step, Probe

NS = '/afsmc'


pytestmark = pytest.mark.graph


def _watchdog(msg):
    return next(s for s in msg.status if s.name.endswith('command watchdog'))


@pytest.mark.realtime
def test_killed_controller_triggers_the_watchdog_and_a_restart_takes_over(tmp_path):
    """The watchdog engages and releases (how soon is a figure of bench_faults.py)."""
    topics = {f'{NS}/applied_thrust': JointState, f'{NS}/fault_status': DiagnosticArray,
              f'{NS}/state': JointState}
    # A best-effort probe: the checks are by plant step and need no sample but the newest.
    with running_graph(tmp_path, topics, 'afsmc', 'normal', 'realtime', reliable=False,
                       extra={'plant_sim': {'duration': -1.0}}) as (graph, probe):
        assert probe.wait_for(lambda: probe.count(f'{NS}/state') > 500, 60)
        origin = probe.time_origin(f'{NS}/fault_status')

        def _k(stamp):
            return plant_step(stamp, origin)
        key = 'afsmc/afsmc_controller'
        graph.procs[key].kill()
        graph.procs[key].wait()
        t_kill = time.monotonic()

        def safe(t, m):
            return t > t_kill and list(m.effort) == [0.0] * 4

        def safe_steps():
            return [_k(m.header.stamp) for t, m in probe.take(f'{NS}/applied_thrust')
                    if safe(t, m)]
        assert probe.wait_for_count(f'{NS}/applied_thrust', safe, 201, 20), \
            'the safe input was never applied'
        applied = sorted((_k(m.header.stamp), list(m.effort))
                         for _, m in probe.take(f'{NS}/applied_thrust'))
        # Once engaged, the safe input stays until a controller is back: every step after
        # the dead controller's last command is 0 N.  (Judged by plant steps: the probe
        # may lag, and a starved controller may have tripped the watchdog briefly before.)
        k_live = max(k for k, eff in applied if eff != [0.0] * 4)
        after = [eff for k, eff in applied if k > k_live]
        assert len(after) > 200 and all(eff == [0.0] * 4 for eff in after)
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

        def since_restart():
            late = [(_k(m.header.stamp), m.effort[0]) for t, m in
                    probe.take(f'{NS}/applied_thrust') if t > t_restart]
            return f'{len(late)} applied_thrust, from {late[:1]} to {late[-1:]}'
        # The new controller's commands reach the rotors again (judged by plant steps, as
        # this probe may lag the loop).
        assert probe.wait_for_count(f'{NS}/applied_thrust', lambda t, m: _k(
            m.header.stamp) > k_restart and list(m.effort) != [0.0] * 4, 1, 30), \
            (f'no live command after step {k_restart}; since the restart the probe got '
             f'{since_restart()}', graph.log_text('afsmc/plant_sim'))
        assert graph.poll()['afsmc/plant_sim'] is None


def _state_steps(bag, origin=0):
    return sorted({plant_step(m.header.stamp, origin)
                   for _, _, m in messages(bag, [f'{NS}/state'])})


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
    # The metadata and the last line tell what happened: all received was written.
    data = bag_info(bag)['custom_data']
    counts = {k: int(data[f'{k}_states']) for k in ('received', 'written', 'dropped', 'missing')}
    assert counts == {'received': len(steps), 'written': len(steps), 'dropped': 0, 'missing': 0}
    assert int(data['received_messages']) == int(data['written_messages']) + int(
        data['dropped_messages']) and int(data['written_messages']) == written
    assert data['drop_rule'] == 'newest' and float(data['backlog_max_s']) >= 0.0
    last = log.strip().splitlines()[-1]
    assert f'states: {len(steps)} received, {len(steps)} written, 0 dropped, 0 missing' in last


@pytest.mark.realtime
def test_a_killed_recorder_leaves_a_bag_that_recovers_contiguous(tmp_path):
    """How much a SIGKILL loses is a figure of bench/bench_faults.py; here: what is kept."""
    bag_dir = tmp_path / 'bags'
    topics = {f'{NS}/state': JointState, f'{NS}/fault_status': DiagnosticArray}
    with running_graph(tmp_path, topics, 'afsmc', 'normal', 'realtime',
                       extra={'plant_sim': {'duration': -1.0}}, bag_dir=bag_dir) as (g, p):
        assert p.wait_for(lambda: p.count(f'{NS}/state') > 500, 60)
        origin = p.time_origin(f'{NS}/fault_status')
        time.sleep(1.0)
        g.procs['afsmc/mcap_recorder'].kill()
        g.procs['afsmc/mcap_recorder'].wait()
    bag = bag_dir / 'normal_afsmc'
    with pytest.raises(BagError, match='truncated'):
        check_mcap(bag)
    out, n = recover(bag)
    check_mcap(out)
    steps = _state_steps(out, origin)
    assert len(steps) > 100 and steps == list(range(len(steps)))
    # What the recovered bag can tell: the states it holds, the recorder's drops and gaps
    # (none here: it kept no counts record), and what cannot be known.
    data = bag_info(out)['custom_data']
    assert data['written_states'] == data['received_states'] == str(len(steps))
    assert data['dropped_states'] == data['missing_states'] == '0'
    assert data['state_topic'] == f'{NS}/state' and data['not_known']
    r = subprocess.run([sys.executable, '-m', 'hover_afsmc.cli.bag_recover', str(bag), '--out',
                        str(tmp_path / 'again')], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert f'states: {len(steps)} written, 0 dropped, 0 missing' in r.stdout, r.stdout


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
    states = [plant_step(m.header.stamp) for _, _, m in messages(bag, ['/lqr/state'])]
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
    from hover_afsmc.recording.cdr import JointStateWriter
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
    assert 'state(s) missing before step 107' in log
    assert f'states: {len(steps)} received, {len(steps)} written, 0 dropped, 8 missing' in log


def test_a_failing_disk_stops_the_recorder_with_one_error_line(tmp_path):
    """Every write of the bag fails (its file is /dev/full): said once, exit code 1."""
    from hover_afsmc.graph.plan import NodeSpec
    from hover_afsmc.recording.cdr import JointStateWriter
    domain = fresh_domain()
    bag = tmp_path / 'bag'
    bag.mkdir()
    (bag / 'bag_0.mcap').symlink_to('/dev/full')
    spec = NodeSpec('mcap_recorder', 'mcap_recorder', '/afsmc',
                    {'output': str(bag), 'topics': ['state'], 'chunk_size': 1024,
                     'max_cache_size': 1 << 20})
    probe = Probe(domain, {})
    graph = Graph([spec], tmp_path / 'logs', ros_env(domain_id=domain))
    try:
        pub = probe.node.create_publisher(JointState, '/afsmc/state', 1000)
        graph.start()
        assert probe.wait_for(lambda: pub.get_subscription_count() > 0, 30)
        writer = JointStateWriter(['roll', 'pitch', 'yaw'])
        for k in range(300):
            pub.publish(writer.serialize(k * 1_000_000, [0.0] * 3, [0.0] * 3, [0.0] * 3))
        assert graph.wait(['afsmc/mcap_recorder'], 30)
        code = graph.poll()['afsmc/mcap_recorder']
    finally:
        graph.stop()
        probe.close()
    log = graph.log_text('afsmc/mcap_recorder')
    assert code == 1, log
    assert log.count('failed: [Errno 28] No space left on device') == 1, log
    assert 'every message from now on is dropped; stopping' in log
    assert 'bag NOT complete' in log and 'Traceback' not in log
    assert not (bag / 'metadata.yaml').exists()


def test_a_restarted_controller_gets_its_step_again_without_a_duplicate(tmp_path):
    """Lockstep: the plant publishes its step again for a new controller, once.

    The controller is killed mid-run and started again; the plant sees the graph change
    and publishes the step it waits on again; the recorder writes no state twice, and the
    run ends by itself.
    """
    bag_dir = tmp_path / 'bags'
    with running_graph(tmp_path, {f'{NS}/state': JointState}, 'afsmc', 'normal', 'lockstep',
                       extra={'plant_sim': {'duration': 4.0}}, bag_dir=bag_dir) as (g, p):
        assert p.wait_for(lambda: p.count(f'{NS}/state') > 500, 60)
        key = 'afsmc/afsmc_controller'
        g.procs[key].kill()
        g.procs[key].wait()
        time.sleep(0.5)
        g.start(next(s for s in g.specs if s.key == key))
        assert g.wait(['afsmc/plant_sim'], 120), g.log_text('afsmc/plant_sim')
        assert g.poll()['afsmc/plant_sim'] == 0, g.log_text('afsmc/plant_sim')
        plant_log = g.log_text('afsmc/plant_sim')
    assert 'publishing the step again' in plant_log, plant_log
    assert re.search(r'"resent_steps": [1-9]', plant_log), plant_log
    bag = bag_dir / 'normal_afsmc'
    check_mcap(bag)
    stamps = [plant_step(m.header.stamp) for _, _, m in messages(bag, [f'{NS}/state'])]
    assert stamps == list(range(4000)), 'a state missing or written twice'
    assert int(bag_info(bag)['custom_data']['repeated_messages_dropped']) > 0
