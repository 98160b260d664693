"""The plant node's decisions and its run without DDS: nodes/plant_logic.py, plant_run.py.

No rclpy context: the run is driven through a fake of the node's PlantIO, its timers fired
by hand, its commands handed in as CDR bytes.
"""

import math

import numpy as np
import pytest

from hover_afsmc.core.faults import FaultSpecError
from hover_afsmc.core.node_params import PLANT_PARAMS
from hover_afsmc.core.params import ParameterError
from hover_afsmc.core.stepper import LoopStepper
from hover_afsmc.interfaces import ROTOR_NAMES
from hover_afsmc.nodes.plant_logic import (answer_inject, Drain, Matched, PlantSetup,
                                           read_command, RecorderProgress, StartGate,
                                           StepWriter)
from hover_afsmc.nodes.plant_port import PlantIO, PlantPort
from hover_afsmc.nodes.plant_run import PlantRun
from hover_afsmc.recording.cdr import JointStateWriter, read_joint_state

MS = 1_000_000


def _params(**over):
    """The plant's parameters at their defaults, some replaced (as declare_params gives)."""
    p = {n.name: n.default for n in PLANT_PARAMS}
    p.update(over)
    return p


def test_the_setup_takes_the_parameters_once_and_names_what_is_wrong():
    p = _params(duration=0.5, faults=['{actuator: 2, mode: lock_in_place, at: 0.7}'])
    s = PlantSetup.from_params(p, ['duration', 'faults'])
    assert (s.duration, s.steps, len(s.faults), s.config['rig']) == (0.5, 500, 1, 'ideal')
    assert s.config['dt'] == '0.001' and s.config['rotor_command_unit'] == 'N'
    assert s.warnings() == ['u2 lock_in_place stuck at the held force at 0.7 s lies beyond '
                            'the end of the run (0.5 s): it will not happen']
    assert s.banner(p) == ('plant set paper, ideal rig, lockstep mode, dt 1 ms, duration '
                           '0.5 s, 1 scheduled fault(s); waiting for a controller')
    forever = PlantSetup.from_params(_params(duration=-1.0), [])
    assert (forever.duration, forever.steps, forever.warnings()) == (None, 0, [])
    assert 'no end' in forever.banner(_params())
    with pytest.raises(ParameterError, match=r"^'scenario' \('loe_u2'\) is a label and "
                       r'loads nothing: .*hover_params --scenario loe_u2 --out FILE'):
        PlantSetup.from_params(_params(scenario='loe_u2'), [])
    with pytest.raises(FaultSpecError, match=r'faults\[0\]\.actuator'):
        PlantSetup.from_params(_params(faults=['{actuator: 7, mode: lock_in_place}']),
                               ['faults'])


def test_the_gate_opens_after_the_start_delay_of_everything_matched():
    gate = StartGate(lockstep=True)
    alone = Matched(state_readers=1, command_writers=0, clock_readers=0)
    assert gate.missing(alone, 2) == ['state readers (1 of 2)', 'a controller (rotor_command)',
                                      'the reference generator (clock)']
    assert StartGate(lockstep=False).missing(Matched(2, 1, 0), 2) == []
    assert gate.poll(100.0, alone, 2, 0.5) == (False, None)
    assert gate.poll(100.9, alone, 2, 0.5) == (False, None)          # not a second yet
    waiting = gate.poll(101.2, alone, 2, 0.5)
    assert waiting == (False, 'waiting 1 s for state readers (1 of 2), a controller '
                              '(rotor_command), the reference generator (clock)')
    assert gate.poll(101.8, alone, 2, 0.5).say is None               # once a second
    assert gate.poll(102.3, alone, 2, 0.5).say.startswith('waiting 2 s for')
    every = Matched(2, 1, 1)
    assert gate.poll(103.0, every, 2, 0.5) == (False, None)          # matched since 103.0
    assert gate.poll(103.4, alone, 2, 0.5).go is False               # a reader left
    assert gate.poll(103.5, every, 2, 0.5).go is False               # again since 103.5
    assert gate.poll(103.9, every, 2, 0.5).go is False
    assert gate.poll(104.0, every, 2, 0.5) == (True, None) and gate.started
    assert gate.poll(105.0, every, 2, 0.5).go is False               # it opens once


def test_the_recorder_lag_is_the_slowest_one_behind_the_last_state():
    r = RecorderProgress()
    assert r.lag(500) == 0                    # no recorder: nothing to wait for
    r.report('/a/rec', 499)
    r.report('/a/late', 480)
    assert r.lag(500) == 19 and r.slowest(500) == ('/a/late', 19)
    r.keep(['/a/rec'])
    assert r.lag(500) == 0


def test_the_drain_waits_for_the_recorder_then_the_acks_at_most_30_s():
    d = Drain(clock=lambda: 10.0)
    assert not d.finished and d.signal_wait() == Drain.SIGNAL_ACK_TIMEOUT
    assert not d.complete(499, 500) and not d.complete(600, 0)   # 0: no end
    assert d.poll(0, 10.0) == (False, None)   # running: nothing to drain
    assert d.complete(500, 500) and d.finished and d.state == 'recording'
    assert not d.complete(501, 500)     # it ends once
    assert d.poll(12, 20.0) == (False, None)
    assert d.poll(0, 20.1) == (True, None)    # the recorder has the last state
    assert d.poll(12, 40.0 + 1e-6) == (True, 'the recorder lags 12 steps after 30 s; '
                                             'stopping anyway')
    assert d.signal_wait() == Drain.SIGNAL_ACK_TIMEOUT     # a signal now waits 1 s
    d.stop()
    assert d.state == 'acking' and d.signal_wait() is None and d.poll(0, 41.0).go is False
    d.acked()
    d.stop()
    assert d.state == 'done' and d.signal_wait() is None


def test_an_inject_request_is_checked_whole_and_refused_with_one_reason():
    ok = answer_inject([('actuator', 2), ('mode', 'loss_of_effectiveness'),
                        ('effectiveness', 0.5), ('stuck_at', None)], 20.0, 1.25,
                       'symmetric', 30.0)
    assert ok.fault is not None and ok.fault.at == 1.25 and ok.fault.effectiveness == 0.5
    assert ok.reason == ok.log == ('scheduled u2 loss_of_effectiveness lambda=0.5 at 1.25 s '
                                   '(plant time now 1.250 s)')
    dup = answer_inject([('actuator', 2), ('actuator', 3)], 20.0, 0.0, 'symmetric', None)
    assert dup.fault is None
    assert dup.reason == 'refused, nothing changed: actuator: given more than once'
    assert dup.log == 'inject_fault {}: ' + dup.reason
    far = answer_inject([('actuator', 1), ('mode', 'lock_in_place'), ('stuck_at', 25.0)],
                        20.0, 0.0, 'symmetric', None)
    assert far.fault is None and 'stuck_at' in far.reason
    assert far.log.startswith("inject_fault {'actuator': 1, 'mode': 'lock_in_place', "
                              "'stuck_at': 25.0}: refused")
    unknown = answer_inject([('actuator', 1), ('colour', None)], 20.0, 0.0, 'symmetric', None)
    assert unknown.fault is None and 'colour: unknown field' in unknown.reason
    assert answer_inject([], 20.0, 0.0, 'symmetric', None).fault is None


def _command(stamp_ns, u):
    return JointStateWriter(ROTOR_NAMES, with_position=False).serialize(
        stamp_ns, None, np.zeros(4), u)


def test_a_command_is_four_finite_numbers_or_nothing():
    stamp, u = read_command(_command(7 * MS, [1.0, 2.0, 3.0, 4.0]))
    assert stamp == 7 * MS and list(u) == [1.0, 2.0, 3.0, 4.0]
    assert read_command(_command(0, [1.0, math.nan, 0.0, 0.0])) is None
    assert read_command(b'\x00\x01garbage') is None
    three = JointStateWriter(['a', 'b', 'c'], with_position=False).serialize(
        0, None, np.zeros(3), np.ones(3))
    assert read_command(three) is None


@pytest.mark.parametrize('rig', ['ideal', 'hardware'])
def test_the_step_writer_sends_state_first_and_applied_thrust_once(rig):
    from hover_afsmc.core.faults import FaultModel
    from hover_afsmc.core.plant import HoverPlant
    from hover_afsmc.core.rig import RigParams
    loop = LoopStepper(HoverPlant(), FaultModel(), 0.001, rig=RigParams(rig=rig))
    sent = []
    truth = ['true_state'] if rig == 'hardware' else []
    topics = ['state', 'applied_thrust', 'clock'] + truth
    out = StepWriter(loop, {t: (lambda data, t=t: sent.append((t, data))) for t in topics},
                     lambda k: sent.append(('noted', k)))
    out.state()
    assert [t for t, _ in sent] == ['state', 'noted'] + truth + ['clock']
    forces = loop.step(np.full(4, 2.0))
    out.stepped(0, forces)
    sent.clear()
    out.state()
    assert [t for t, _ in sent][-1] == 'applied_thrust'
    state = read_joint_state(sent[0][1])
    applied = read_joint_state(sent[-1][1])
    assert state[0] == 1 * MS and applied[0] == 0 and list(applied[3]) == list(forces)
    torques = loop.plant.torques(loop.f_prev)
    if rig == 'hardware':         # the sensors' state carries no torque; the truth does
        assert list(state[3]) == [0.0] * 3
        assert np.allclose(read_joint_state(dict(sent)['true_state'])[3], torques)
    else:
        assert np.allclose(state[3], torques) and np.allclose(state[1], loop.x[0::2])
    sent.clear()
    out.applied()
    assert sent == []             # already published


class _FakeIO:
    """The node's side of the run (nodes/plant_port.PlantIO) without DDS."""

    def __init__(self):
        self.timers, self.status, self.exits, self.stats = [], [], [], []
        self.now = 0

    def now_ns(self):
        return self.now

    def timer(self, period, callback):
        self.timers.append((period, callback))
        return len(self.timers) - 1

    def cancel_timer(self, timer):
        self.timers[timer] = None

    def endpoints(self):
        return frozenset()

    def command_sources(self):
        return ['/afsmc/afsmc_controller']

    def publish_stats(self, stats):
        self.stats.append(stats)

    def publish_status(self, **fields):
        self.status.append(fields)

    def exit(self, diverged, ack_timeout):
        self.exits.append((diverged, ack_timeout))


class _Log:
    def __init__(self):
        self.lines = []

    def info(self, text):
        self.lines.append(('info', text))

    def warning(self, text):
        self.lines.append(('warning', text))

    def error(self, text):
        self.lines.append(('error', text))


def _lockstep_run(**over):
    params = _params(duration=0.005, start_delay=0.0, **over)
    setup = PlantSetup.from_params(params, ['duration', 'start_delay', *over])
    io, log, sent = _FakeIO(), _Log(), []
    send = {t: (lambda data, t=t: sent.append((t, data)))
            for t in ('state', 'applied_thrust', 'clock')}
    run = PlantRun(params, setup, io, log, send)
    assert run.try_start(0.0, Matched(1, 1, 1)) and run.running
    return run, io, log, sent


def test_the_run_is_the_whole_port_and_the_fake_io_the_whole_io():
    run = _lockstep_run()[0]
    for proto, obj in ((PlantPort, run), (PlantIO, _FakeIO())):
        members = {n for n in vars(proto) if not n.startswith('_')} | \
            set(getattr(proto, '__annotations__', {}))
        assert members <= set(dir(obj)), members - set(dir(obj))


def test_a_lockstep_run_steps_on_commands_ends_and_waits_for_its_recorder():
    run, io, log, sent = _lockstep_run()
    assert ('info', 'controller found; stepping') in log.lines and io.status[-1]['started']
    assert io.status[-1]['time_origin_ns'] == 0 and io.status[-1]['step'] == 0
    run.on_progress('/afsmc/mcap_recorder', 0)
    run.on_command(b'not cdr')
    run.on_command(_command(3 * MS, np.ones(4)))       # not the step it waits for: stale
    assert run.malformed == 1 and run.loop.k == 0
    for k in range(5):
        run.on_command(_command(k * MS, np.full(4, 1.5)))
    assert run.loop.k == 5 and not run.running
    assert [read_joint_state(d)[0] for t, d in sent if t == 'state'] == [k * MS for k in
                                                                         range(5)]
    applied = [read_joint_state(d)[0] for t, d in sent if t == 'applied_thrust']
    assert applied == [k * MS for k in range(5)]        # the last one flushed at the end
    assert any(t == 'info' and x == 'run complete: 5 steps, t = 0.005 s'
               for t, x in log.lines)
    assert '"stale_commands": 1' in next(x for t, x in log.lines
                                         if x.startswith('loop statistics: '))
    period, drain = io.timers[-1]
    assert period == 0.01
    drain()                                            # the recorder has step 0 of 4
    assert io.exits == [] and run.drain.state == 'recording'
    run.on_progress('/afsmc/mcap_recorder', 4 * MS)
    drain()
    assert io.exits == [(False, Drain.ACK_TIMEOUT)] and run.drain.state == 'done'
    drain()
    assert len(io.exits) == 1 and run.shutdown_wait() is None


def test_lockstep_holds_the_loop_for_a_recorder_too_far_behind_until_it_moves_on():
    run, io, log, sent = _lockstep_run(max_record_lag=2)
    run.on_progress('/afsmc/mcap_recorder', 0)          # it has state 0

    def states():
        return [read_joint_state(d)[0] // MS for t, d in sent if t == 'state']
    for k in range(4):
        run.on_command(_command(k * MS, np.zeros(4)))
    # At step 4 the recorder lags 3 states (1, 2, 3) > 2: state 4 waits for it.
    assert run.loop.k == 4 and states() == [0, 1, 2, 3] and run.driver.holding
    assert run.driver.counts['record_waits'] == 1
    run.on_progress('/afsmc/mcap_recorder', 0)          # the same report: still held
    assert states() == [0, 1, 2, 3] and run.driver.holding
    run.on_progress('/afsmc/mcap_recorder', 1 * MS)     # lags 2 states: within the limit
    assert states() == [0, 1, 2, 3, 4] and not run.driver.holding
    run.recorders_present(lambda: [])                   # it left: never waited for again
    assert run.slowest_recorder() is None


def test_a_diverged_run_says_why_in_the_log_and_fault_status_and_exits_so():
    run, io, log, _ = _lockstep_run()
    run.loop.x = (10.0,) + run.loop.x[1:]   # beyond the angle bound: the step diverges
    run.on_command(_command(0, np.zeros(4)))
    assert not run.running and io.exits == [(True, Drain.ACK_TIMEOUT)]
    why = next(x for t, x in log.lines if t == 'error')
    assert why.startswith('state diverged at t = ') and io.status[-1]['error'] == why


def test_faults_and_runtime_parameters_reach_the_loop_and_fault_status():
    run, io, log, _ = _lockstep_run()
    refused = run.inject([('actuator', 9), ('mode', 'lock_in_place')])
    assert refused.fault is None and log.lines[-1][0] == 'warning'
    n = len(io.status)
    ok = run.inject([('actuator', 1), ('mode', 'loss_of_effectiveness'),
                     ('effectiveness', 0.25)])
    assert ok.fault is not None and len(io.status) == n + 1
    assert io.status[-1]['actuators'][0]['pending_at'] == 0.0     # applied at the next step
    assert run.clear() == 'all actuators normal from t = 0.000 s'
    assert io.status[-1]['actuators'][0]['pending_at'] is None
    assert run.set_parameters({'max_record_lag': 7, 'not_mine': 1}) == ['max_record_lag']
    assert run.setting('max_record_lag') == 7
    assert log.lines[-1] == ('info', 'max_record_lag = 7 from now on')
    run.set_watchdog(True)
    assert io.status[-1]['watchdog_active'] and 'no command for 50 ms' in log.lines[-1][1]
