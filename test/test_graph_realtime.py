"""The node graph in realtime mode: 1 kHz on the wall clock, answered, with loop stats."""

import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState

from graph_helpers import running_graph

NS = '/afsmc'
# Only what the checks need: every topic this probe takes costs the 2-core machine CPU
# that the loop under test then lacks.
TOPICS = {f'{NS}/state': JointState, f'{NS}/rotor_command': JointState,
          f'{NS}/loop_stats': DiagnosticArray}


def _k(msg):
    s = msg.header.stamp
    return (s.sec * 1_000_000_000 + s.nanosec + 500_000) // 1_000_000


# Timing on a shared 2-core host: a failure here was, every time it was traced, the
# test-side probe lagging a loaded machine; rerun, the assertions unchanged.
@pytest.mark.flaky(reruns=2, reruns_delay=2)
def test_realtime_loop_runs_at_1khz_answered_with_stats(tmp_path):
    with running_graph(tmp_path, TOPICS, 'afsmc', 'normal', 'realtime',
                       extra={'plant_sim': {'duration': -1.0}}) as (graph, probe):
        assert probe.wait_for(lambda: probe.count(f'{NS}/state') > 100, 60), \
            graph.log_text('afsmc/plant_sim')
        n0, t0 = probe.count(f'{NS}/state'), time.monotonic()
        time.sleep(3.0)
        n1, t1 = probe.count(f'{NS}/state'), time.monotonic()
        assert probe.wait_for(lambda: probe.count(f'{NS}/loop_stats') >= 2, 5)
        stats = probe.take(f'{NS}/loop_stats')[-1][1]
        assert all(code is None for code in graph.poll().values()), graph.poll()
        # Stop the plant, then let this probe take what is on its way: its executor serves
        # one ready subscription at a time, and while states keep coming it can fall far
        # behind on the commands.
        graph.stop_one('afsmc/plant_sim')
        n = -1
        while probe.count(f'{NS}/rotor_command') != n:
            n = probe.count(f'{NS}/rotor_command')
            time.sleep(0.5)
        states = probe.take(f'{NS}/state')
        last = max(_k(m) for _, m in states)
        cmds = probe.take(f'{NS}/rotor_command')
    rate = (n1 - n0) / (t1 - t0)
    assert 800.0 < rate < 1200.0, rate
    ks = np.array([_k(m) for _, m in states])
    assert np.all(np.diff(ks) == 1)                     # one state per 1 ms plant step
    answered = {_k(m) for _, m in cmds}
    window = ks[(ks > ks[0] + 100) & (ks <= last - 20)]
    share = np.mean([k in answered for k in window])
    # Every command answers a state the plant published.  In realtime the controller keeps
    # only its latest states, so on a loaded machine it skips some (88-100 % answered was
    # seen here; bench/bench_realtime.py measures it); that it answers each one is
    # asserted in lockstep (test_graph_lockstep.py: every step, bit for bit).
    assert answered <= set(ks.tolist()) | set(range(ks[-1], ks[-1] + 50))
    assert share > 0.5, share
    # The loop nodes took SCHED_FIFO where this machine allows it, and said which.
    plant_log = graph.log_text('afsmc/plant_sim')
    if _fifo_allowed():
        assert 'SCHED_FIFO priority 80 on' in plant_log, plant_log
        assert 'SCHED_FIFO priority 70 on' in graph.log_text('afsmc/reference_generator')
    else:
        assert 'could not set SCHED_FIFO priority 80' in plant_log, plant_log
    values = {kv.key: kv.value for kv in stats.status[0].values}
    for key in ('achieved_rate_hz', 'period_p50_ms', 'period_p99_ms', 'period_max_ms',
                'period_jitter_ms', 'fresh_share', 'late_commands', 'missing_commands',
                'command_age_p50_ms', 'command_age_p99_ms'):
        assert key in values, key
    assert 800.0 < float(values['achieved_rate_hz']) < 1200.0
    assert 0.0 <= float(values['fresh_share']) <= 1.0


def _fifo_allowed():
    """Whether a child process may take SCHED_FIFO here (root, CAP_SYS_NICE or rtprio)."""
    import subprocess
    import sys
    code = 'import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))'
    return subprocess.run([sys.executable, '-c', code], capture_output=True).returncode == 0


def test_loop_stats_percentiles_are_numpys():
    import collections
    from hover_afsmc.nodes.plant_sim import _sorted_percentiles
    rng = np.random.default_rng(20261213)
    for n in (0, 1, 2, 7, 1000, 30001):
        x = rng.exponential(size=n)
        a, p = _sorted_percentiles(collections.deque(x))
        expect = np.percentile(x if n else np.zeros(1), [50, 99])
        np.testing.assert_allclose(p, expect, rtol=0, atol=1e-15)
        assert np.all(np.diff(a) >= 0)
