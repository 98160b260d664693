"""The node graph in lockstep: separate processes over DDS equal the offline simulator."""

from dataclasses import replace

import numpy as np
import pytest
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from graph_helpers import running_graph
from hover_afsmc.core.scenario import load_scenario
from hover_afsmc.core.simulator import simulate

TOPICS = {'/{c}/state': JointState, '/{c}/rotor_command': JointState,
          '/{c}/applied_thrust': JointState, '/{c}/reference': JointState,
          '/{c}/clock': Clock}


def _stamp_k(msg):
    return (msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec + 500_000) \
        // 1_000_000


def _by_step(pairs, field):
    """{k: array} from recorded messages (a resent step keeps its first copy)."""
    out = {}
    for _, m in pairs:
        out.setdefault(_stamp_k(m), np.array(getattr(m, field)))
    return out


def _run(tmp_path, controller, scenario, duration):
    topics = {t.format(c=controller): ty for t, ty in TOPICS.items()}
    extra = {'plant_sim': {'duration': duration}}
    with running_graph(tmp_path, topics, controller, scenario, 'lockstep', extra) as (g, p):
        assert g.wait([f'{controller}/plant_sim'], 120), g.log_text(f'{controller}/plant_sim')
        assert g.poll()[f'{controller}/plant_sim'] == 0
        p.wait_for(lambda: p.count(f'/{controller}/applied_thrust') >= duration * 1000, 5)
        rec = {name: p.take(f'/{controller}/{name}') for name in
               ('state', 'rotor_command', 'applied_thrust', 'reference')}
    n = int(round(duration * 1000))
    pos, vel = _by_step(rec['state'], 'position'), _by_step(rec['state'], 'velocity')
    x = np.empty((n, 6))
    for k in range(n):
        x[k, 0::2], x[k, 1::2] = pos[k], vel[k]
    cmd = _by_step(rec['rotor_command'], 'effort')
    applied = _by_step(rec['applied_thrust'], 'effort')
    u = np.array([cmd[k] for k in range(n)])
    f = np.array([applied[k] for k in range(n)])
    return x, u, f, rec


@pytest.mark.parametrize('controller', ['afsmc', 'lqr'])
def test_lockstep_equals_the_offline_simulator(tmp_path, controller):
    duration = 10.5                      # across the fault at 10 s
    x, u, f, rec = _run(tmp_path, controller, 'loe_u2', duration)
    sc = load_scenario('loe_u2')
    sc = replace(sc, sim=replace(sc.sim, duration=duration))
    off = simulate(sc, controller)
    assert len(off.t) == len(x)
    # Every step answered exactly once; the graph's numbers are the simulator's.
    assert np.abs(x - off.x).max() <= 1e-9
    np.testing.assert_array_equal(x, off.x)
    np.testing.assert_array_equal(u, off.u)
    np.testing.assert_array_equal(f, off.f)
    assert np.all(f[10000:, 1] == 0.5 * u[10000:, 1])


def test_two_lockstep_runs_are_identical(tmp_path):
    a = _run(tmp_path / 'a', 'afsmc', 'lip_u2', 1.0)
    b = _run(tmp_path / 'b', 'afsmc', 'lip_u2', 1.0)
    for i in range(3):
        np.testing.assert_array_equal(a[i], b[i])
