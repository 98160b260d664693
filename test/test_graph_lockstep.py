"""The node graph in lockstep: separate processes over DDS equal the offline simulator.

The run is read back from its bag: the recorder takes part in the lockstep flow control
(a test-side subscriber that fell behind the loop would lose samples, not the loop).
"""

import math

import numpy as np
import pytest

from hover_afsmc.analysis.bags import load_run
from hover_afsmc.analysis.identify import read_step_test
from hover_afsmc.core.simulator import simulate
from hover_afsmc.core.runconfig import Override, resolve
from hover_afsmc.graph.plan import plan_graph
from hover_afsmc.graph.processes import Graph, ros_env
from hover_afsmc.recording.bag import read_raw
from hover_afsmc.testing.probe import fresh_domain


pytestmark = pytest.mark.graph

STAMPED = ('state', 'reference', 'rotor_command', 'applied_thrust', 'clock')


def _run(tmp_path, controller, scenario, duration, composed=False, plant=None):
    specs = plan_graph(controller, scenario, 'lockstep',
                       extra={'plant_sim': {'duration': duration, **(plant or {})}},
                       bag_dir=tmp_path / 'bags', composed=composed)
    with Graph(specs, tmp_path / 'logs', ros_env(domain_id=fresh_domain())) as graph:
        plant = f'{controller}/plant_sim'
        assert graph.wait([plant], 180), graph.log_text(plant)
        assert graph.poll()[plant] == 0, graph.log_text(plant)
    bag = tmp_path / 'bags' / f'{scenario}_{controller}'
    run = load_run(bag)
    assert run.missing_steps == 0
    tr = run.trajectory
    return tr.x, tr.u, tr.f, bag, tr.y


def _stamped(bag):
    """The loop's stamped topics of a bag: {topic name: [message bytes]}."""
    out = {}
    for topic, _, _, data in read_raw(bag):
        name = topic.rsplit('/', 1)[-1]
        if name in STAMPED:
            out.setdefault(name, []).append(data)
    return out


#: loe_u2's fault, brought forward from 10 s to 1 s, so that a short run crosses it.
EARLY_FAULT = {'faults': ['{actuator: 2, mode: loss_of_effectiveness, effectiveness: 0.5, '
                          'at: 1.0}']}
DURATION = 1.5


def _offline(controller, plant):
    """The offline simulator on the configuration the graph ran: loe_u2 with ``plant``."""
    over = [Override(k, v, 'plant_sim') for k, v in {'duration': DURATION, **plant}.items()]
    return simulate(resolve('loe_u2', overrides=over).scenario, controller)


def _installed(module):
    import importlib.util
    return importlib.util.find_spec(module) is not None


#: A controller of the user's (examples/hover_mine, installed by make setup), through the
#: generic controller executable (one process per node) and composed.
MINE = pytest.mark.skipif(not _installed('hover_mine'), reason='examples/hover_mine is not '
                                                               'installed (make setup)')


@pytest.mark.parametrize('controller, composed', [
    ('afsmc', False), ('lqr', True), ('lqi', True),
    pytest.param('mine', False, marks=MINE), pytest.param('mine', True, marks=MINE)])
def test_lockstep_equals_the_offline_simulator(tmp_path, controller, composed):
    x, u, f, _, _ = _run(tmp_path, controller, 'loe_u2', DURATION, composed, EARLY_FAULT)
    off = _offline(controller, EARLY_FAULT)
    assert len(off.t) == len(x)
    # Every step answered exactly once; the graph's numbers are the simulator's.
    assert np.abs(x - off.x).max() <= 1e-9
    np.testing.assert_array_equal(x, off.x)
    np.testing.assert_array_equal(u, off.u)
    np.testing.assert_array_equal(f, off.f)
    assert np.all(f[1000:, 1] == 0.5 * u[1000:, 1]) and np.all(f[:1000] == u[:1000])


HARDWARE = {'rig': 'hardware', 'motor_tau': 0.02, 'sensor_noise': 0.0003, 'noise_seed': 11,
            'compute_delay': True}
#: The bench's other stages: (14) with its current limit, the physical thrust map, K_f per
#: rotor, the yaw bearing's friction and the encoders' zeros (the bias and the rate limit
#: are on by default).
BENCH = {'rig': 'hardware', 'motor_model': 'electrical', 'prop_inertia': 4e-6, 'prop_drag': 1e-5,
         'thrust_map': 'physical', 'thrust_scale': [1.03, 0.97, 1.0, 1.01],
         'yaw_viscous': 0.002, 'yaw_coulomb': 0.001, 'encoder_offset': [0.3, -0.2, 0.45]}


@pytest.mark.parametrize('controller, composed, stages', [('afsmc', True, HARDWARE),
                                                          ('lqr', False, HARDWARE),
                                                          ('lqi', True, BENCH)])
def test_lockstep_equals_the_offline_simulator_on_the_hardware_rig(tmp_path, controller,
                                                                   composed, stages):
    """Volts, amplifier, motor, encoders, filtered rates, noise and delay: bit for bit."""
    x, u, f, bag, y = _run(tmp_path, controller, 'loe_u2', DURATION, composed,
                           {**stages, **EARLY_FAULT})
    off = _offline(controller, {**stages, **EARLY_FAULT})
    assert y is not None and off.y is not None and len(off.t) == len(x)
    np.testing.assert_array_equal(x, off.x)          # the truth, from true_state
    np.testing.assert_array_equal(y, off.y)          # what the sensors gave, from state
    np.testing.assert_array_equal(u, off.u)          # motor volts
    np.testing.assert_array_equal(f, off.f)
    # The reference topic carries the rate-limited reference the controller followed.
    np.testing.assert_array_equal(load_run(bag).trajectory.ref, off.ref)
    # hover_identify reads the bag as a step test: the volts and the encoder angles.
    test = read_step_test(bag)
    np.testing.assert_array_equal(test.volts, off.u)
    np.testing.assert_array_equal(test.angles, off.y[:, 0::2])
    assert np.abs(np.diff(off.ref, axis=0)).max() <= math.radians(60.0) * 1e-3 * (1 + 1e-12)
    if stages is HARDWARE:
        assert np.abs(f).max() <= 24.0 * 0.1188 + 1e-12 and np.abs(u).max() > 24.0


def test_per_node_and_composed_runs_record_the_same_messages(tmp_path):
    a = _run(tmp_path / 'a', 'afsmc', 'lip_u2', 1.0)
    b = _run(tmp_path / 'b', 'afsmc', 'lip_u2', 1.0, composed=True)
    for i in range(3):
        np.testing.assert_array_equal(a[i], b[i])
    ma, mb = _stamped(a[3]), _stamped(b[3])
    assert sorted(ma) == sorted(STAMPED)
    assert ma == mb                      # byte for byte, topic by topic
