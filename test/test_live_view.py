"""The live view with Foxglove's own client: what it serves, the faults it forwards, no waits.

``test/foxglove/live.mjs`` is ``@foxglove/ws-protocol``'s FoxgloveClient on a WebSocket that
asks for ``foxglove.sdk.v1``, decoding with ``@foxglove/rosmsg2-serialization``, as the
Foxglove app does.  A lockstep run (``run_experiment --live``) is watched and steered by it,
and what it decoded is compared with the bags the same run recorded.
"""

import json
import signal
import socket
import subprocess
import sys
import time

import pytest
from mcap.reader import make_reader
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.srv import SetParameters
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from hover_afsmc.graph.live import live_spec
from hover_afsmc.graph.plan import NodeSpec, plan_graph
from hover_afsmc.graph.processes import Graph, ros_env
from hover_afsmc.live.topics import live_topics
from hover_afsmc.recording.bag import bag_info, bag_topics, mcap_path, read_raw
from hover_afsmc.testing.clients import free_port, FOXGLOVE, require_live_client
from hover_afsmc.testing.probe import fresh_domain, parameters, Probe

pytestmark = pytest.mark.clients

LIVE = FOXGLOVE / 'live.mjs'


def _json(result):
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return json.loads(result.stdout.strip().splitlines()[-1])


@pytest.fixture(scope='module')
def steered(tmp_path_factory):
    """A lockstep run of both loops watched and steered by the real client: (check, bags)."""
    require_live_client()
    tmp = tmp_path_factory.mktemp('live')
    out, port, domain = tmp / 'run', free_port(), fresh_domain()
    run = subprocess.Popen(
        [sys.executable, '-m', 'hover_afsmc.cli.run_experiment', '--scenario', 'normal',
         '--controller', 'both', '--duration', '600', '--out', str(out), '--quiet',
         '--domain-id', str(domain), '--live', str(port)],
        stdout=open(tmp / 'run.log', 'wb'), stderr=subprocess.STDOUT, env=ros_env(domain))
    try:
        check = subprocess.run(['node', str(LIVE), 'check', str(port), '/afsmc', '25'],
                               capture_output=True, text=True, timeout=300)
    finally:
        run.send_signal(signal.SIGINT)
        code = run.wait(180)
    log = (tmp / 'run.log').read_text(errors='replace')
    assert code == 130, log[-3000:]          # interrupted by the test, every bag finished
    return _json(check), {c: out / f'normal_{c}' for c in ('afsmc', 'lqr')}, out


def test_the_view_speaks_foxglove_sdk_v1_with_services_and_time(steered):
    check, _, _ = steered
    assert check['protocol'] == 'foxglove.sdk.v1'
    assert '400' in check['old_protocol']          # foxglove.websocket.v1 is refused
    assert {'services', 'time'} <= set(check['capabilities'])


def _bag_schemas(bag):
    with open(mcap_path(bag), 'rb') as fh:
        summary = make_reader(fh).get_summary()
    return {ch.topic: (ch.message_encoding, summary.schemas[ch.schema_id])
            for ch in summary.channels.values()}


def test_every_loop_topic_of_both_loops_has_the_bags_name_schema_and_encoding(steered):
    check, bags, _ = steered
    channels = {c['topic']: c for c in check['channels']}
    assert set(channels) == {t.topic for t in live_topics(['/afsmc', '/lqr'])}
    for bag in bags.values():
        recorded = _bag_schemas(bag)
        assert recorded, bag
        for topic, (encoding, schema) in recorded.items():
            ch = channels[topic]
            assert (ch['encoding'], ch['schemaName'], ch['schemaEncoding']) == \
                (encoding, schema.name, schema.encoding) == ('cdr', schema.name, 'ros2msg')
            assert ch['schema'] == schema.data.decode(), topic


def test_decoded_states_equal_the_bags_at_the_same_stamps(steered):
    check, bags, _ = steered
    recorded = {}
    for _, _, _, data in read_raw(bags['afsmc'], ['/afsmc/state']):
        msg = deserialize_message(data, JointState)
        recorded[msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec] = msg
    assert len(check['states']) >= 25
    for got in check['states']:
        m = got['msg']
        stamp = m['header']['stamp']['sec'] * 1_000_000_000 + m['header']['stamp']['nanosec']
        assert got['log_time'] == stamp          # log time is the stamp: plant time
        bag = recorded[stamp]
        assert m['name'] == list(bag.name) == ['roll', 'pitch', 'yaw']
        for field in ('position', 'velocity', 'effort'):
            assert m[field] == list(getattr(bag, field)), (stamp, field)


def test_the_views_time_is_plant_time(steered):
    check, _, _ = steered
    times, stamps = check['times'], [s['log_time'] for s in check['states']]
    assert times and times == sorted(times)
    # Plant time of a lockstep run (from 0), not the wall clock.
    assert 0 <= times[0] and times[-1] < 600e9
    assert times[-1] >= min(stamps)
    assert max(stamps) <= times[-1] + 1e9


def _bag_fault_status(bag):
    return [deserialize_message(d, DiagnosticArray)
            for _, _, _, d in read_raw(bag, ['/afsmc/fault_status'])]


def test_a_fault_from_the_app_is_the_plants_answer_and_shows_in_fault_status(steered):
    check, bags, _ = steered
    results = check['injected']['results']
    assert len(results) == 3 and all(r['successful'] for r in results), results
    assert results[0]['reason'].startswith('scheduled u2 loss_of_effectiveness lambda=0.5')
    seen = check['fault_seen']
    assert seen is not None, 'the fault never showed in fault_status'
    u2 = next(s for s in seen['msg']['status'] if s['name'].startswith('plant_sim: actuator u2'))
    assert u2['values'][0] == {'key': 'mode', 'value': 'loss_of_effectiveness'}
    assert u2['level'] == 1                       # WARN
    # The bag holds the same fault, from the same plant.
    modes = [next(kv.value for kv in s.values if kv.key == 'mode')
             for msg in _bag_fault_status(bags['afsmc']) for s in msg.status
             if s.name.startswith('plant_sim: actuator u2')]
    assert 'loss_of_effectiveness' in modes
    # The plant's refusal comes back as the plant gave it, and clearing is its answer too.
    refused = check['refused']['results']
    assert [r['successful'] for r in refused] == [False, False]
    assert refused[0]['reason'] == 'refused, nothing changed: actuator: must be 1-4 (u1..u4), ' \
                                   'got 9'
    assert check['cleared']['success'] is True
    assert check['cleared']['message'].startswith('all actuators normal from t = ')


def test_a_malformed_call_is_refused_and_the_loop_runs_on(steered):
    check, bags, _ = steered
    assert 'malformed request' in check['malformed']['failure'], check['malformed']
    assert check['loop_went_on'] and check['states_after_malformed'] >= 5
    # Nothing the client did cost the recorders a state.
    for bag in bags.values():
        assert int(bag_info(bag)['custom_data'].get('missing_states', 0)) == 0
        counts = {t.rsplit('/', 1)[-1]: n for t, (_, n) in bag_topics(bag).items()}
        # Interrupted: the last state may not have had its command yet.
        assert counts['state'] - 1 <= counts['rotor_command'] <= counts['state']
        assert counts['state'] > 0     # how many is the machine's speed: not asserted


def _watch(port, seconds, stall=False):
    return subprocess.Popen(['node', str(LIVE), 'watch', str(port), str(seconds)]
                            + (['stall'] if stall else []),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _log_has(graph, key, needle):
    return needle in graph.log_text(key)


@pytest.mark.graph
def test_a_viewer_never_counts_as_a_reader_the_plant_waits_for(tmp_path):
    """Clients watching every topic before the start leave the plant waiting for its readers.

    The plant waits for two state readers (its controller and one more).  The view and two
    clients, one of them stalled, subscribe to everything first: the plant still waits.
    Only a real reader starts it; then the clients get the loop, the stalled one costs the
    other nothing.
    """
    require_live_client()
    domain, port = fresh_domain(), free_port()
    specs = plan_graph('afsmc', 'normal', 'lockstep',
                       extra={'plant_sim': {'duration': -1.0, 'wait_for_subscribers': 2,
                                            'start_delay': 0.5}})
    specs.insert(0, live_spec(['afsmc'], port))
    graph = Graph(specs, tmp_path / 'logs', ros_env(domain_id=domain))
    probe = None
    clients = []
    try:
        graph.start()
        end = time.monotonic() + 60
        while 'serving ws://' not in graph.log_text('/live_view') and time.monotonic() < end:
            time.sleep(0.2)
        clients = [_watch(port, 120), _watch(port, 120, stall=True)]
        time.sleep(3.0)                      # the clients subscribe; the plant must wait on
        end = time.monotonic() + 60          # (it says so once a second, once it has started)
        while not _log_has(graph, 'afsmc/plant_sim', 'waiting for a controller'):
            assert time.monotonic() < end, graph.log_text('afsmc/plant_sim')
            time.sleep(0.2)
        assert not _log_has(graph, 'afsmc/plant_sim', 'stepping'), \
            graph.log_text('afsmc/plant_sim')
        probe = Probe(domain, {'/afsmc/state': JointState,
                               '/afsmc/fault_status': DiagnosticArray}, reliable=True)
        assert probe.wait_for(lambda: probe.count('/afsmc/state') > 100, 60), \
            graph.log_text('afsmc/plant_sim')
        # A rate is set while the view runs; a bad one is refused with a reason.
        for value, ok in ((20.0, True), (-1.0, False)):
            resp = probe.call(SetParameters, '/live_view/set_parameters',
                              SetParameters.Request(parameters=parameters(state_rate=value)))
            assert resp is not None and resp.results[0].successful is ok, resp
        assert 'state_rate = 20.0 from now on' in graph.log_text('/live_view')
        node = probe.node
        assert probe.wait_for(lambda: node.count_subscribers('/afsmc/state') == 3, 30)
        # A steady fault_status (every status_period) has passed the view: then the
        # clients report what they got, and leave.
        assert probe.wait_for(lambda: probe.count('/afsmc/fault_status') >= 3, 30)
        time.sleep(1.0)
        for c in clients:
            c.terminate()
        outputs = [c.communicate(timeout=120) for c in clients]
        # The clients are gone: the view drops its state reader (the controller and the
        # probe remain).
        assert probe.wait_for(lambda: node.count_subscribers('/afsmc/state') == 2, 30), \
            node.get_subscriptions_info_by_topic('/afsmc/state')
    finally:
        for c in clients:
            if c.poll() is None:
                c.kill()
        graph.stop()
        if probe is not None:
            probe.close()
    watcher, stalled = (json.loads(o[0].strip().splitlines()[-1]) for o in outputs)
    assert watcher['decode_errors'] == 0
    assert watcher['topics'].get('/afsmc/state', 0) > 0, watcher
    assert watcher['topics'].get('/afsmc/fault_status', 0) >= 1, watcher
    assert stalled['stalled'] is True


def test_bad_parameters_of_the_view_exit_2_naming_them():
    for params, needle in (({'port': 70000}, 'port must be <= 65535'),
                           ({'namespaces': ['afsmc']}, 'parameter namespaces'),
                           ({'state_rate': -1.0}, 'state_rate must be >= 0'),
                           ({'host': 'no such host'}, 'parameter port: cannot serve')):
        spec = NodeSpec('live_view', 'live_view', '/', {'port': 0, **params})
        r = subprocess.run(spec.command(), capture_output=True, text=True, timeout=60,
                           env=ros_env(domain_id=fresh_domain()))
        assert r.returncode == 2, (params, r.stdout + r.stderr)
        assert needle in r.stderr and 'Traceback' not in r.stderr, (params, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_a_busy_port_is_named_in_one_line():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        s.listen()
        spec = NodeSpec('live_view', 'live_view', '/', {'port': s.getsockname()[1]})
        r = subprocess.run(spec.command(), capture_output=True, text=True, timeout=60,
                           env=ros_env(domain_id=fresh_domain()))
    assert r.returncode == 2, r.stdout + r.stderr
    assert 'Address already in use' in r.stderr and 'Traceback' not in r.stderr
