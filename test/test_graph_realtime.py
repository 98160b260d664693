"""The node graph in realtime mode: stepping on the wall clock, answered, with loop stats.

What realtime guarantees is asserted here; how fast and how fresh (rate, fresh share,
round trip) depends on the machine and is measured by ``bench/bench_realtime.py``.
"""

import collections
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState

from hover_afsmc.testing.graph import running_graph
from hover_afsmc.testing.probe import plant_step

pytestmark = [pytest.mark.graph, pytest.mark.realtime]

NS = '/afsmc'
TOPICS = {f'{NS}/state': JointState, f'{NS}/rotor_command': JointState,
          f'{NS}/loop_stats': DiagnosticArray, f'{NS}/fault_status': DiagnosticArray}


def test_realtime_loop_steps_answers_and_reports(tmp_path):
    with running_graph(tmp_path, TOPICS, 'afsmc', 'normal', 'realtime',
                       extra={'plant_sim': {'duration': -1.0}}) as (graph, probe):
        assert probe.wait_for(lambda: probe.count(f'{NS}/state') > 100, 60), \
            graph.log_text('afsmc/plant_sim')
        origin = probe.time_origin(f'{NS}/fault_status')
        assert probe.wait_for(lambda: probe.count(f'{NS}/loop_stats') >= 2, 10)
        windows = [m for _, m in probe.take(f'{NS}/loop_stats')]
        stats = windows[-1]
        assert all(code is None for code in graph.poll().values()), graph.poll()
        # Stop the plant, then let this probe take what is on its way.
        graph.stop_one('afsmc/plant_sim')
        n = -1
        while probe.count(f'{NS}/rotor_command') != n:
            n = probe.count(f'{NS}/rotor_command')
            time.sleep(0.5)
        states = probe.take(f'{NS}/state')
        cmds = probe.take(f'{NS}/rotor_command')
    ks = np.array([plant_step(m.header.stamp, origin) for _, m in states])
    # One state per plant step, the ones an overrun caught up included.
    assert ks[0] >= 0 and np.all(np.diff(ks) == 1)
    # Overruns counted in the windows are named in them (the last LISTED of each).
    for msg in windows:
        values = {kv.key: kv.value for kv in msg.status[0].values}
        named = [tuple(int(v) for v in item.split('+')) for item in values['overrun_at'].split()]
        assert len(named) == min(int(values['overruns']), 20)
        assert sum(n for _, n in named) <= int(values['overrun_steps'])
        assert all(0 < first <= int(values['step']) for first, _ in named)
    answered = [plant_step(m.header.stamp, origin) for _, m in cmds]
    # Every command answers a state the plant published, once (this probe may miss the
    # last states: the plant stopped while they were on their way).
    assert set(answered) <= set(ks.tolist()) | set(range(ks[-1], ks[-1] + 1000))
    assert max(collections.Counter(answered).values()) == 1
    assert len(answered) > 0
    # Stamps are ROS time: the origin is a recent wall-clock time on the dt grid.
    assert abs(origin * 1e-9 - time.time()) < 600 and origin % 1_000_000 == 0
    # The loop nodes took SCHED_FIFO where this machine allows it, and said which.
    plant_log = graph.log_text('afsmc/plant_sim')
    if _fifo_allowed():
        assert 'SCHED_FIFO priority 80 on' in plant_log, plant_log
        assert 'SCHED_FIFO priority 70 on' in graph.log_text('afsmc/reference_generator')
    else:
        assert 'could not set SCHED_FIFO priority 80' in plant_log, plant_log
    values = {kv.key: kv.value for kv in stats.status[0].values}
    for key in ('achieved_rate_hz', 'period_p50_ms', 'period_p99_ms', 'period_max_ms',
                'period_jitter_ms', 'fresh_share', 'late_ticks', 'missing_ticks',
                'watchdog_ticks', 'command_age_p50_ms', 'command_age_p99_ms',
                'round_trip_p50_ms', 'round_trip_p99_ms', 'fresh_share_run', 'step',
                'tick_rate_hz', 'overruns', 'overrun_steps', 'overrun_max_ms', 'overrun_at',
                'watchdog_trips'):
        assert key in values, key
    assert float(values['achieved_rate_hz']) > 0
    assert 0.0 <= float(values['fresh_share']) <= 1.0


def _fifo_allowed():
    """Whether a child process may take SCHED_FIFO here (root, CAP_SYS_NICE or rtprio)."""
    import subprocess
    import sys
    code = 'import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))'
    return subprocess.run([sys.executable, '-c', code], capture_output=True).returncode == 0


def test_the_realtime_loop_runs_the_hardware_chain(tmp_path):
    """The same stages as offline: encoder angles on state, the truth apart, volts clipped."""
    import math
    from hover_afsmc.ros.diagnostics import loop_config
    topics = {**TOPICS, f'{NS}/true_state': JointState, f'{NS}/applied_thrust': JointState}
    with running_graph(tmp_path, topics, 'afsmc', 'normal', 'realtime',
                       extra={'plant_sim': {'duration': -1.0, 'rig': 'hardware'}},
                       reliable=False) as (graph, probe):
        assert probe.wait_for(lambda: probe.count(f'{NS}/true_state') > 1500, 60), \
            graph.log_text('afsmc/plant_sim')
        states = probe.take(f'{NS}/state')
        truth = probe.take(f'{NS}/true_state')
        applied = probe.take(f'{NS}/applied_thrust')
        cmds = probe.take(f'{NS}/rotor_command')
        config = loop_config(probe.take(f'{NS}/fault_status')[-1][1])
    q = 2 * math.pi / 8192
    pos = np.array([m.position for _, m in states[200:]])
    assert np.allclose(pos / q, np.round(pos / q), atol=1e-6)      # encoder counts
    true_pos = np.array([m.position for _, m in truth[200:]])
    assert not np.allclose(true_pos / q, np.round(true_pos / q), atol=1e-6)
    assert all(list(m.effort) == [0.0] * 3 for _, m in states)    # no torque sensor
    assert np.abs([m.effort for _, m in applied]).max() <= 24.0 * 0.1188 + 1e-12
    assert cmds and config['rig'] == 'hardware' and config['rotor_command_unit'] == 'V'
    assert config['timing_mode'] == 'realtime' and config['scenario'] == 'normal'
