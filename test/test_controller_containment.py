"""A registered controller that misbehaves is contained: one line, the loop safe, bags kept.

``bad`` (test/misbehaving, registered by putting that directory on PYTHONPATH) is the LQR
of (44) until ``at_step``, then raises, returns NaN or the wrong shape, or is slow.
"""

import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from hover_afsmc.analysis.bags import load_run
from hover_afsmc.recording.bag import bag_topics, read_raw
from hover_afsmc.testing.probe import fresh_domain

MISBEHAVING = pathlib.Path(__file__).with_name('misbehaving')
AT = 300


def _env():
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(filter(None, [str(MISBEHAVING),
                                                      env.get('PYTHONPATH')]))
    return env


def _tool(*args, timeout=240):
    return subprocess.run([sys.executable, '-m', *args], capture_output=True, text=True,
                          timeout=timeout, env=_env())


@pytest.mark.slow
@pytest.mark.parametrize('what, needle', [
    ('not_finite', "controller 'bad' returned forces that are not finite"),
    ('raise', "controller 'bad' raised RuntimeError: the gain table is empty"),
    ('shape', "controller 'bad' returned forces of shape (3,), expected (4,)"),
])
def test_offline_the_run_stops_with_one_line(tmp_path, what, needle):
    r = _tool('hover_afsmc.cli.simulate', '--scenario', 'normal', '--controller', 'bad',
              '--out', str(tmp_path / 'x.csv'))
    if what == 'not_finite':
        assert r.returncode == 1 and needle in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1
    scen = tmp_path / 'bad.yaml'
    scen.write_text(f'name: bad\nduration: 1.0\nbad: {{what: {what}, at_step: {AT}}}\n')
    r = _tool('hover_afsmc.cli.simulate', '--scenario', str(scen), '--controller', 'bad',
              '--out', str(tmp_path / 'y.csv'))
    assert r.returncode == 1 and needle in r.stderr and 'Traceback' not in r.stderr, r.stderr


@pytest.mark.slow
def test_a_fault_sweep_and_a_campaign_stop_with_one_line(tmp_path):
    needle = "controller 'bad' raised RuntimeError: the gain table is empty"
    scen = tmp_path / 'bad.yaml'
    scen.write_text(f'name: bad\nduration: 1.0\nbad: {{what: raise, at_step: {AT}}}\n')
    out = tmp_path / 'sweep'
    r = _tool('hover_afsmc.cli.fault_sweep', '--controller', 'afsmc,bad', '--scenario',
              str(scen), '--actuators', '2', '--modes', 'loe', '--effectiveness', '0.3:0.7:2',
              '--onset', '0.5', '--duration', '1', '--out', str(out), '--jobs', '2')
    assert r.returncode == 1 and 'Traceback' not in r.stderr, r.stderr
    assert r.stderr.count(needle) == 1 and f'fault_sweep: error: bad: {needle}' in r.stderr
    assert not any(out.iterdir())                      # nothing written
    pytest.importorskip('distributed', reason='dask distributed is not installed')
    camp = tmp_path / 'camp.yaml'
    camp.write_text('name: bad_campaign\nscenario: bad.yaml\ncontrollers: [afsmc, bad]\n'
                    'samples: 3\nseed: 1\ntraces: 0\n'
                    'vary:\n  mismatch.J_phi: {dist: uniform, low: -0.2, high: 0.2}\n')
    r = _tool('hover_afsmc.cli.campaign', 'run', str(camp), '--out', str(tmp_path / 'out'),
              '--workers', '1', '--batch-size', '1')
    assert r.returncode == 1 and 'Traceback' not in r.stderr, r.stderr
    assert r.stderr.count(needle) == 1, r.stderr
    assert f'campaign: error: bad_campaign: {needle}; stopped' in r.stderr
    assert 'run the same command again' not in r.stderr


def _experiment(tmp_path, mode, what, *extra, duration=1.0):
    out = tmp_path / 'run'
    r = _tool('hover_afsmc.cli.run_experiment', '--scenario', 'normal', '--controller', 'bad',
              '--mode', mode, '--duration', str(duration), '--out', str(out), '--quiet',
              '--domain-id', str(fresh_domain()), '-p', f'bad_controller:what:={what}',
              '-p', f'bad_controller:at_step:={AT}', '-p', 'realtime_priority:=0', *extra)
    logs = out / 'logs' / 'normal'
    text = '\n'.join(p.read_text(errors='replace') for p in sorted(logs.glob('*.log')))
    return r, out / 'normal_bad', text


@pytest.mark.graph
@pytest.mark.parametrize('layout', ['--composed', '--per-node'])
def test_lockstep_stops_with_the_reason_and_keeps_the_bag(tmp_path, layout):
    r, bag, logs = _experiment(tmp_path, 'lockstep', 'raise', layout)
    assert r.returncode == 1, r.stdout + r.stderr
    line = f"step {AT}: controller 'bad' raised RuntimeError: the gain table is empty; " \
           'stopping the loop'
    assert logs.count(line) == 1, logs
    assert 'Traceback' not in logs
    # What was recorded before is in the finished bag: every state the controller answered.
    assert (bag / 'metadata.yaml').exists(), r.stdout + r.stderr
    counts = {t.rsplit('/', 1)[-1]: n for t, (_, n) in bag_topics(bag).items()}
    assert counts['rotor_command'] == AT and counts['state'] >= AT + 1, counts


def _applied(bag):
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    out = []
    for name, _, _, data in read_raw(bag):
        if name.rsplit('/', 1)[-1] == 'applied_thrust':
            out.append(np.array(deserialize_message(data, JointState).effort))
    return np.array(out)


@pytest.mark.graph
@pytest.mark.realtime
@pytest.mark.parametrize('what, needle', [
    ('not_finite', "controller 'bad' returned forces that are not finite"),
    ('slow', "controller 'bad' took"),
])
def test_realtime_the_watchdog_goes_safe_and_the_run_is_recorded(tmp_path, what, needle):
    r, bag, logs = _experiment(tmp_path, 'realtime', what, duration=1.5)
    assert logs.count(needle) == 1, logs
    assert 'no command for 50 ms: applying the safe input' in logs, logs
    assert 'Traceback' not in logs and 'deprecated' not in r.stderr, r.stderr
    applied = _applied(bag)
    # The bag holds the run up to the failure.  Its ticks, not their number: a realtime
    # plant on a loaded machine misses ticks (counted, not published).
    assert load_run(bag).trajectory.t[-1] >= (AT - 50) * 1e-3
    if what == 'not_finite':
        # It fell silent: the plant holds the safe input to the end of the run.
        assert r.returncode == 0, r.stdout + r.stderr + logs
        assert np.all(applied[-100:] == 0.0)
    else:
        # Commands 100 ms late alternate with the safe input; such a loop may diverge,
        # which ends the run with the plant's own code (3), the bag finished.
        assert r.returncode in (0, 3), r.stdout + r.stderr + logs
        assert np.any(applied == 0.0) and (bag / 'metadata.yaml').exists()
