"""Any ROS 2 node closes the loop: a controller in plain rclpy, by the wire protocol alone.

test/plain_controller.py imports nothing of hover_afsmc (checked here).  It replaces the
planned controller of a loop, in both timing modes, recorded; in lockstep its loop equals
the same law run on the offline simulator, bit for bit (docs/protocol.md).
"""

import ast
import pathlib
import runpy
import sys

import numpy as np
import pytest

from hover_afsmc.analysis.bags import load_run
from hover_afsmc.core.runconfig import Override, resolve
from hover_afsmc.core.engine import reference_table, run_loop
from hover_afsmc.core.faults import FaultModel
from hover_afsmc.core.plant import HoverPlant
from hover_afsmc.graph.plan import NodeSpec, plan_graph
from hover_afsmc.graph.processes import Graph, ros_env
from hover_afsmc.recording.bag import read_raw
from hover_afsmc.testing.probe import fresh_domain

pytestmark = pytest.mark.graph

SCRIPT = pathlib.Path(__file__).with_name('plain_controller.py')
DURATION = 1.5
EARLY_FAULT = ['{actuator: 2, mode: loss_of_effectiveness, effectiveness: 0.5, at: 1.0}']


class _Plain(NodeSpec):
    """The plain script as a node process of the plan, in place of the controller."""

    def command(self, python=None):
        return [python or sys.executable, str(SCRIPT)] + self.ros_args()


def test_the_plain_controller_imports_only_rclpy_numpy_and_standard_messages():
    tree = ast.parse(SCRIPT.read_text())
    roots = {(n.module if isinstance(n, ast.ImportFrom) else a.name).split('.')[0]
             for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))
             for a in (n.names if isinstance(n, ast.Import) else [n])}
    assert roots == {'sys', 'numpy', 'rclpy', 'diagnostic_msgs', 'sensor_msgs'}


def _run(tmp_path, mode):
    plant = {'duration': DURATION, 'faults': EARLY_FAULT}
    specs = plan_graph('lqr', 'normal', mode, extra={'plant_sim': plant},
                       bag_dir=tmp_path / 'bags')
    specs = [_Plain(s.executable, 'plain_controller', s.namespace, {'timing_mode': mode},
                    [], s.remaps) if s.name == 'lqr_controller' else s for s in specs]
    with Graph(specs, tmp_path / 'logs', ros_env(domain_id=fresh_domain())) as graph:
        assert graph.wait(['lqr/plant_sim'], 180), graph.log_text('lqr/plant_sim')
        assert graph.poll()['lqr/plant_sim'] == 0, graph.log_text('lqr/plant_sim')
        log = graph.log_text('lqr/plain_controller')
    return load_run(tmp_path / 'bags' / 'normal_lqr'), log


def _offline():
    """The same law on the offline simulator, on the configuration the graph ran."""
    law = runpy.run_path(str(SCRIPT))['law']

    class Same:
        def reset(self, batch_shape=()):
            pass

        def compute(self, y, y_d, dy_d):
            return law(y[0::2], y[1::2], y_d, dy_d)

    over = [Override('duration', DURATION, 'plant_sim'),
            Override('faults', EARLY_FAULT, 'plant_sim')]
    sc = resolve('normal', overrides=over).scenario
    faults = FaultModel(())
    for fault in sc.faults:
        faults.schedule(fault)
    ref = reference_table(sc)
    n = len(ref)
    xs, us, fs = np.empty((n, 6)), np.empty((n, 4)), np.empty((n, 4))

    def record(k, x, u, f, y):
        xs[k], us[k], fs[k] = x, u, f

    run_loop(HoverPlant(sc.plant), Same(), faults, ref, np.zeros(6), sc.sim.dt, record,
             rig=sc.rig)
    return xs, us, fs


def test_lockstep_with_a_plain_rclpy_controller_is_bit_exact_to_offline(tmp_path):
    run, log = _run(tmp_path, 'lockstep')
    assert run.missing_steps == 0, log
    tr = run.trajectory
    x, u, f = _offline()
    assert len(tr.x) == len(x) == 1500
    np.testing.assert_array_equal(tr.x, x)
    np.testing.assert_array_equal(tr.u, u)
    np.testing.assert_array_equal(tr.f, f)
    assert np.all(tr.f[1000:, 1] == 0.5 * tr.u[1000:, 1])


def _stamps(bag, topic):
    """The stamps (ns) of one loop topic of a bag."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    out = []
    for name, _, _, data in read_raw(bag):
        if name.rsplit('/', 1)[-1] == topic:
            st = deserialize_message(data, JointState).header.stamp
            out.append(st.sec * 1_000_000_000 + st.nanosec)
    return out


@pytest.mark.realtime
def test_realtime_with_a_plain_rclpy_controller_closes_the_loop_recorded(tmp_path):
    run, log = _run(tmp_path, 'realtime')
    bag = tmp_path / 'bags' / 'normal_lqr'
    commands, states = _stamps(bag, 'rotor_command'), set(_stamps(bag, 'state'))
    # Each command answers a state with its stamp; how many of the 1 kHz states a plain
    # rclpy node answers in time depends on the machine (the plant takes the newest).
    assert commands and set(commands) <= states, log
    assert len(states) == int(DURATION / 1e-3)
    tr = run.trajectory
    assert np.abs(tr.x[:, 0::2]).max() < np.radians(5.0) and np.abs(tr.u).max() > 0.0
