"""Node parameters: validated at start (clear message, exit 2) and on every set."""

import subprocess
import sys

import pytest
from rcl_interfaces.srv import SetParameters
from sensor_msgs.msg import JointState

from hover_afsmc.testing.graph import running_graph
from hover_afsmc.graph.plan import NodeSpec
from hover_afsmc.graph.processes import ros_env
from hover_afsmc.testing.probe import fresh_domain, parameters

pytestmark = pytest.mark.graph


@pytest.mark.parametrize('executable, params, needle', [
    ('plant_sim', {'dt': -0.001}, 'dt must be > 0'),
    ('plant_sim', {'dt': float('nan')}, 'dt must be a finite number'),
    ('plant_sim', {'timing_mode': 'fast'}, 'timing_mode must be one of'),
    ('plant_sim', {'plant': 'moon'}, 'plant must be one of'),
    ('plant_sim', {'scenario': 'nope'}, "'scenario' ('nope') is a label and loads nothing"),
    ('plant_sim', {'faults': ['{actuator: 9, mode: lip}']}, 'faults[0].actuator: must be 1-4'),
    ('plant_sim', {'faults': ['[2, lip]']}, 'faults[0]: must be a mapping'),
    ('plant_sim', {'J_phi': -1.0}, 'J_phi must be > 0'),
    ('afsmc_controller', {'input_limit': -1.0}, 'input_limit must be >= 0'),
    ('plant_sim', {'dt': 'fast'}, "dt must be a number, got 'fast'"),
    ('afsmc_controller', {'eta': -1.0}, 'eta must be > 0'),
    ('afsmc_controller', {'surface': 'round'}, 'surface must be one of'),
    ('lqr_controller', {'R': [0.01, 0.0, 0.01]}, 'R[1] must be > 0'),
    ('lqr_controller', {'gain': 'magic'}, 'gain must be one of'),
    ('reference_generator', {'period': [0.0, 8.0, 8.0]}, 'period[0] must be > 0'),
    ('reference_generator', {'amplitude': [float('nan'), 2.0, 0.0]}, 'amplitude[0]'),
    ('reference_generator', {'timing_mode': 'fast'}, 'timing_mode must be one of'),
    ('plant_sim', {'realtime_priority': 120}, 'realtime_priority must be <= 99, got 120'),
    ('afsmc_controller', {'realtime_priority': -1}, 'realtime_priority must be >= 0'),
    ('mcap_recorder', {'output': '/tmp/x', 'chunk_size': 10}, 'chunk_size must be >= 1024'),
    ('mcap_recorder', {'output': '/tmp/x', 'compression': 'gzip'}, 'compression must be one'),
    ('reference_generator', {'realtime_priority': 'high'},
     "realtime_priority must be an integer, got 'high'"),
    ('plant_sim', {'wait_for_subscribers': 1.5},
     'wait_for_subscribers must be an integer, got 1.5'),
    ('mcap_recorder', {'output': '/tmp/x', 'max_cache_size': 100000},
     'max_cache_size must be 0 or at least twice chunk_size (524288), got 100000'),
])
def test_bad_parameter_at_start_exits_2_naming_it(executable, params, needle):
    spec = NodeSpec(executable, executable, '/bad', params)
    r = subprocess.run(spec.command(), capture_output=True, text=True, timeout=60,
                       env=ros_env(domain_id=fresh_domain()))
    assert r.returncode == 2, r.stdout + r.stderr
    assert needle in r.stderr, r.stderr
    assert 'Traceback' not in r.stderr


def test_bad_parameter_on_set_is_refused_with_a_reason(tmp_path):
    topics = {'/afsmc/state': JointState}
    with running_graph(tmp_path, topics, 'afsmc', 'normal', 'lockstep',
                       extra={'plant_sim': {'duration': -1.0}}) as (graph, probe):
        assert probe.wait_for(lambda: probe.count('/afsmc/state') > 10, 60)
        for node, fields, needle in (
                ('afsmc_controller', {'eta': -1.0}, 'eta out of range Min: 0.0'),
                ('afsmc_controller', {'eta': 0.0}, 'eta must be > 0'),
                ('afsmc_controller', {'k': [10.0, 0.0, 10.0]}, 'k[1] must be > 0'),
                ('reference_generator', {'period': [8.0, -1.0, 8.0]}, 'period[1]'),
                ('plant_sim', {'watchdog_timeout': 0.0}, 'watchdog_timeout must be > 0'),
                ('plant_sim', {'dt': 0.002}, 'read-only')):
            resp = probe.call(SetParameters, f'/afsmc/{node}/set_parameters',
                              SetParameters.Request(parameters=parameters(**fields)))
            assert resp is not None and not resp.results[0].successful, (node, fields)
            assert needle in resp.results[0].reason, resp.results[0].reason
        ok = probe.call(SetParameters, '/afsmc/afsmc_controller/set_parameters',
                        SetParameters.Request(parameters=parameters(eta=15.0)))
        assert ok.results[0].successful
        n = probe.count('/afsmc/state')
        assert probe.wait_for(lambda: probe.count('/afsmc/state') > n + 50, 30)
        assert all(c is None for c in graph.poll().values())


@pytest.mark.parametrize('args, needle', [
    (['--controller', 'pid'], "--controller: unknown controller 'pid'; installed: afsmc"),
    (['--mode', 'fast'], "invalid choice: 'fast'"),
    (['--scenario', 'nope'], "unknown scenario 'nope'"),
    (['--duration', '-5'], '--duration must be > 0'),
])
def test_run_experiment_refuses_bad_arguments(tmp_path, args, needle):
    base = {'--scenario': 'normal', '--out': str(tmp_path / 'o')}
    for i in range(0, len(args), 2):
        base[args[i]] = args[i + 1]
    argv = [x for kv in base.items() for x in kv]
    r = subprocess.run([sys.executable, '-m', 'hover_afsmc.cli.run_experiment', *argv],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and needle in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


@pytest.mark.realtime
def test_without_the_privilege_a_realtime_node_warns_and_runs_on(tmp_path):
    # setpriv drops CAP_SYS_NICE; with RLIMIT_RTPRIO 0 (here by default, set explicitly)
    # SCHED_FIFO is then refused, as for a user without an rtprio limit on a Jazzy machine.
    import resource
    import shutil
    import signal
    import time
    if shutil.which('setpriv') is None:
        pytest.skip('setpriv (util-linux) is not installed')
    spec = NodeSpec('plant_sim', 'plant_sim', '/unprivileged',
                    {'timing_mode': 'realtime', 'realtime_priority': 80})
    log = tmp_path / 'plant.log'
    with open(log, 'wb') as out:
        proc = subprocess.Popen(
            ['setpriv', '--inh-caps', '-sys_nice', '--bounding-set', '-sys_nice']
            + spec.command(), stdout=out, stderr=subprocess.STDOUT,
            env=ros_env(domain_id=fresh_domain()),
            preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0)))
        try:
            end = time.monotonic() + 30
            while time.monotonic() < end and 'waiting for a controller' not in log.read_text():
                time.sleep(0.1)
            time.sleep(1.0)
            assert proc.poll() is None, log.read_text()        # still running
        finally:
            proc.send_signal(signal.SIGINT)
            code = proc.wait(timeout=20)
    text = log.read_text()
    assert 'could not set SCHED_FIFO priority 80' in text and 'normal scheduling' in text, text
    assert 'Traceback' not in text and code == 0, text
