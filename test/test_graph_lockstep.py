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
from ros_probe import fresh_domain


def _run(tmp_path, controller, scenario, duration):
    specs = plan_graph(controller, scenario, 'lockstep',
                       extra={'plant_sim': {'duration': duration}}, bag_dir=tmp_path / 'bags')
    with Graph(specs, tmp_path / 'logs', ros_env(domain_id=fresh_domain())) as graph:
        plant = f'{controller}/plant_sim'
        assert graph.wait([plant], 180), graph.log_text(plant)
        assert graph.poll()[plant] == 0, graph.log_text(plant)
    run = load_run(tmp_path / 'bags' / f'{scenario}_{controller}')
    assert run.missing_steps == 0
    tr = run.trajectory
    return tr.x, tr.u, tr.f


@pytest.mark.parametrize('controller', ['afsmc', 'lqr'])
def test_lockstep_equals_the_offline_simulator(tmp_path, controller):
    duration = 10.5                      # across the fault at 10 s
    x, u, f = _run(tmp_path, controller, 'loe_u2', duration)
    sc = load_scenario('loe_u2')
    off = simulate(replace(sc, sim=replace(sc.sim, duration=duration)), controller)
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
