"""The node graph in lockstep: separate processes over DDS equal the offline simulator.

The run is read back from its bag: the recorder takes part in the lockstep flow control
(a test-side subscriber that fell behind the loop would lose samples, not the loop).
"""

from dataclasses import replace

import numpy as np
import pytest

from hover_afsmc.analysis.bags import load_run
from hover_afsmc.core.scenario import load_scenario
from hover_afsmc.core.simulator import simulate
from hover_afsmc.graph.plan import plan_graph
from hover_afsmc.graph.processes import Graph, ros_env
from hover_afsmc.recording.bag import read_raw
from hover_afsmc.testing.probe import fresh_domain


pytestmark = pytest.mark.graph

STAMPED = ('state', 'reference', 'rotor_command', 'applied_thrust', 'clock')


def _run(tmp_path, controller, scenario, duration, composed=False):
    specs = plan_graph(controller, scenario, 'lockstep',
                       extra={'plant_sim': {'duration': duration}}, bag_dir=tmp_path / 'bags',
                       composed=composed)
    with Graph(specs, tmp_path / 'logs', ros_env(domain_id=fresh_domain())) as graph:
        plant = f'{controller}/plant_sim'
        assert graph.wait([plant], 180), graph.log_text(plant)
        assert graph.poll()[plant] == 0, graph.log_text(plant)
    bag = tmp_path / 'bags' / f'{scenario}_{controller}'
    run = load_run(bag)
    assert run.missing_steps == 0
    tr = run.trajectory
    return tr.x, tr.u, tr.f, bag


def _stamped(bag):
    """The loop's stamped topics of a bag: {topic name: [message bytes]}."""
    out = {}
    for topic, _, _, data in read_raw(bag):
        name = topic.rsplit('/', 1)[-1]
        if name in STAMPED:
            out.setdefault(name, []).append(data)
    return out


@pytest.mark.parametrize('controller, composed', [('afsmc', False), ('lqr', True),
                                                  ('lqi', True)])
def test_lockstep_equals_the_offline_simulator(tmp_path, controller, composed):
    duration = 10.5                      # across the fault at 10 s
    x, u, f, _ = _run(tmp_path, controller, 'loe_u2', duration, composed)
    sc = load_scenario('loe_u2')
    off = simulate(replace(sc, sim=replace(sc.sim, duration=duration)), controller)
    assert len(off.t) == len(x)
    # Every step answered exactly once; the graph's numbers are the simulator's.
    assert np.abs(x - off.x).max() <= 1e-9
    np.testing.assert_array_equal(x, off.x)
    np.testing.assert_array_equal(u, off.u)
    np.testing.assert_array_equal(f, off.f)
    assert np.all(f[10000:, 1] == 0.5 * u[10000:, 1])


def test_per_node_and_composed_runs_record_the_same_messages(tmp_path):
    a = _run(tmp_path / 'a', 'afsmc', 'lip_u2', 1.0)
    b = _run(tmp_path / 'b', 'afsmc', 'lip_u2', 1.0, composed=True)
    for i in range(3):
        np.testing.assert_array_equal(a[i], b[i])
    ma, mb = _stamped(a[3]), _stamped(b[3])
    assert sorted(ma) == sorted(STAMPED)
    assert ma == mb                      # byte for byte, topic by topic
