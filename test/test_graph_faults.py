"""Fault injection through the plant's services, on a running lockstep loop."""

import math
import re

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.srv import SetParameters
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from hover_afsmc.testing.graph import running_graph
from hover_afsmc.testing.probe import parameters, plant_step

pytestmark = pytest.mark.graph

NS = '/afsmc'
TOPICS = {f'{NS}/rotor_command': JointState, f'{NS}/applied_thrust': JointState,
          f'{NS}/state': JointState, f'{NS}/fault_status': DiagnosticArray}


def _k(msg):
    return plant_step(msg.header.stamp)           # lockstep: stamps are plant time


def _pairs(probe):
    """Arrays (k, command, applied) over the steps seen on both topics."""
    cmd = {_k(m): np.array(m.effort) for _, m in probe.take(f'{NS}/rotor_command')}
    app = {_k(m): np.array(m.effort) for _, m in probe.take(f'{NS}/applied_thrust')}
    ks = sorted(set(cmd) & set(app))
    return np.array(ks), np.array([cmd[k] for k in ks]), np.array([app[k] for k in ks])


def _inject(probe, **fields):
    req = SetParameters.Request(parameters=parameters(**fields))
    resp = probe.call(SetParameters, f'{NS}/plant_sim/inject_fault', req)
    assert resp is not None, 'inject_fault did not answer'
    return resp


def _newest(probe):
    """The newest step this probe has on both topics it pairs (each may lag the other)."""
    return min(max((_k(m) for _, m in probe.take(f'{NS}/{t}')), default=-1)
               for t in ('applied_thrust', 'rotor_command'))


def _advance(probe, steps, from_step=None):
    """Wait until the probe has command and thrust of ``steps`` steps past ``from_step``."""
    if from_step is None:
        from_step = _newest(probe)
    assert probe.wait_for(lambda: _newest(probe) >= from_step + steps, 30)


def _onset(resp):
    """The onset step the plant reports in its answer ('... at 1.234 s ...')."""
    return int(round(float(re.search(r' at ([0-9.]+) s', resp.results[0].reason).group(1))
                     * 1000))


BAD_REQUESTS = [
    (dict(actuator=0, mode='none'), 'actuator'),
    (dict(actuator=5, mode='none'), 'actuator'),
    (dict(actuator=-1, mode='none'), 'actuator'),
    (dict(actuator=2.5, mode='none'), 'actuator'),
    (dict(actuator='two', mode='none'), 'actuator'),
    (dict(actuator=2, mode='loss_of_effectiveness', effectiveness=0.0), 'effectiveness'),
    (dict(actuator=2, mode='loss_of_effectiveness', effectiveness=1.0), 'effectiveness'),
    (dict(actuator=2, mode='loss_of_effectiveness', effectiveness=1.5), 'effectiveness'),
    (dict(actuator=2, mode='loss_of_effectiveness', effectiveness=-0.1), 'effectiveness'),
    (dict(actuator=2, mode='loss_of_effectiveness', effectiveness=math.nan), 'effectiveness'),
    (dict(actuator=2, mode='loss_of_effectiveness', effectiveness=math.inf), 'effectiveness'),
    (dict(actuator=2, mode='jammed'), 'mode'),
    (dict(actuator=2), 'mode'),
    (dict(mode='none'), 'actuator'),
    (dict(actuator=2, mode='loss_of_effectiveness'), 'effectiveness'),
    (dict(actuator=2, mode='none', colour='red'), 'colour'),
    (dict(actuator=2, mode='loss_of_effectiveness', effectiveness='half'), 'effectiveness'),
    (dict(actuator=2, mode='lock_in_place', stuck_at=math.nan), 'stuck_at'),
    (dict(actuator=2, mode='lock_in_place', at=math.nan), 'at'),
    (dict(actuator=2, mode='lock_in_place', at=0.0), 'at'),          # in the past
    (dict(actuator=2, mode='lock_in_place', stuck_at=25.0), 'stuck_at'),  # beyond +-20 N
    (dict(actuator=2, mode='lock_in_place', stuck_at=-20.5), 'stuck_at'),
]


@pytest.fixture(scope='module')
def loop(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('faults')
    scenario = tmp / 'limited.yaml'        # the healthy run, a 20 N input limit (never reached)
    scenario.write_text('name: limited\nduration: 30.0\nplant: paper\n'
                        'plant_overrides: {input_limit: 20.0}\nfaults: []\n')
    with running_graph(tmp, TOPICS, 'afsmc', str(scenario), 'lockstep',
                       extra={'plant_sim': {'duration': -1.0}}, pace=NS) as (graph, probe):
        # Both topics the checks pair up: each subscription of this probe matches on its own.
        assert probe.wait_for(lambda: min(probe.count(f'{NS}/applied_thrust'),
                                          probe.count(f'{NS}/rotor_command')) > 200, 60), \
            (probe.count(f'{NS}/rotor_command'), graph.log_text('afsmc/plant_sim'))
        yield graph, probe


def test_bad_requests_are_refused_and_change_nothing(loop):
    graph, probe = loop
    for fields, field in BAD_REQUESTS:
        resp = _inject(probe, **fields)
        assert resp.results, fields
        assert not any(r.successful for r in resp.results), fields
        reasons = ' '.join(r.reason for r in resp.results)
        assert field in reasons, (fields, reasons)
        assert 'nothing changed' in reasons
    _advance(probe, 50)
    ks, cmd, app = _pairs(probe)
    np.testing.assert_array_equal(cmd, app)
    assert np.all(np.diff(ks) == 1)                   # no step lost
    last = probe.take(f'{NS}/fault_status')[-1][1]
    assert [s.message for s in last.status[:4]] == ['none'] * 4


def test_loss_of_effectiveness_then_clear(loop):
    graph, probe = loop
    resp = _inject(probe, actuator=2, mode='loss_of_effectiveness', effectiveness=0.5)
    assert all(r.successful for r in resp.results), resp
    assert 'u2 loss_of_effectiveness lambda=0.5' in resp.results[0].reason
    _advance(probe, 100, _onset(resp))
    ks, cmd, app = _pairs(probe)
    changed = np.nonzero(cmd[:, 1] != app[:, 1])[0]
    k0 = changed[0]
    np.testing.assert_array_equal(app[:k0], cmd[:k0])
    np.testing.assert_array_equal(app[k0:, 1], 0.5 * cmd[k0:, 1])
    np.testing.assert_array_equal(app[:, [0, 2, 3]], cmd[:, [0, 2, 3]])
    status = probe.take(f'{NS}/fault_status')[-1][1].status
    assert status[1].message.startswith('loss_of_effectiveness lambda=0.5 since')
    resp = probe.call(Trigger, f'{NS}/plant_sim/clear_faults', Trigger.Request())
    assert resp.success
    # From the plant's step at the clear ('all actuators normal from t = 1.234 s'), not
    # from what this probe has seen: the probe may lag the loop by hundreds of steps.
    cleared = int(round(float(re.search(r't = ([0-9.]+) s', resp.message).group(1)) * 1000))
    _advance(probe, 300, cleared)
    ks, cmd, app = _pairs(probe)
    last_faulty = np.nonzero(np.any(app != cmd, axis=1))[0][-1]
    assert len(ks) - last_faulty > 150         # healthy again well before the end
    assert np.all(np.diff(ks) == 1)


def test_lock_in_place_at_a_value_and_at_the_held_force(loop):
    graph, probe = loop
    assert all(r.successful for r in _inject(probe, actuator=3, mode='lock_in_place',
                                             stuck_at=0.3).results)
    resp = _inject(probe, actuator=1, mode='lock_in_place')
    assert all(r.successful for r in resp.results)
    _advance(probe, 100, _onset(resp))
    ks, cmd, app = _pairs(probe)
    k3 = np.nonzero(app[:, 2] == 0.3)[0][0]
    assert np.all(app[k3:, 2] == 0.3)
    k1 = np.nonzero(app[:, 0] != cmd[:, 0])[0][0]
    # Held at the force applied on the step before the fault, whatever is commanded later.
    assert np.all(app[k1:, 0] == app[k1 - 1, 0])
    assert np.any(cmd[k1:, 0] != app[k1 - 1, 0])
    probe.call(Trigger, f'{NS}/plant_sim/clear_faults', Trigger.Request())


def test_fault_scheduled_in_the_future(loop):
    graph, probe = loop
    ks, _, _ = _pairs(probe)
    at = (ks[-1] + 1500) * 1e-3          # well ahead of the plant, even if this probe lags
    resp = _inject(probe, actuator=4, mode='loss_of_effectiveness', effectiveness=0.25, at=at)
    assert all(r.successful for r in resp.results)
    _advance(probe, 100, int(round(at * 1000)))
    ks, cmd, app = _pairs(probe)
    k_at = int(round(at * 1000))
    before, after = ks < k_at, ks >= k_at
    np.testing.assert_array_equal(app[before, 3], cmd[before, 3])
    np.testing.assert_array_equal(app[after, 3], 0.25 * cmd[after, 3])
    probe.call(Trigger, f'{NS}/plant_sim/clear_faults', Trigger.Request())
