"""The nodes' pure parts, without DDS: parameter tables, message builders, loop statistics."""

import collections

import numpy as np
import pytest

from hover_afsmc.core.faults import FaultModel, parse_fault
from hover_afsmc.core.params import AfsmcParams, Range, ReferenceParams
from hover_afsmc.ros import diagnostics
from hover_afsmc.ros.loop_stats import LoopSamples, sorted_percentiles
from hover_afsmc.ros.parameters import dataclass_params, descriptor, NodeParam
from hover_afsmc.nodes.plant_realtime import RealtimeDriver


def test_every_node_parameter_has_a_description_and_numbers_a_range():
    from hover_afsmc.core.node_params import NODE_TABLES
    tables = list(NODE_TABLES.values()) + [dataclass_params(AfsmcParams),
                                           dataclass_params(ReferenceParams)]
    for table in tables:
        names = [p.name for p in table]
        assert len(names) == len(set(names))
        for p in table:
            d = descriptor(p)
            assert d.description and not d.description.startswith(('AfsmcParams', 'Lqr'))
            number = isinstance(p.default, (int, float)) and not isinstance(p.default, bool)
            if number or (isinstance(p.default, list) and isinstance(p.default[0], float)):
                assert p.range is not None, p.name
                assert d.floating_point_range or d.integer_range, p.name
                assert p.range.low <= (p.default[0] if isinstance(p.default, list)
                                       else p.default) <= p.range.high, p.name


def test_each_parameter_gets_its_own_descriptor():
    a = NodeParam('a', 1.0, 'first', 's', True, Range(0.0, 2.0, True))
    b = NodeParam('b', 'x', 'second', read_only=False, choices=('x', 'y'))
    da, db = descriptor(a), descriptor(b)
    assert da is not descriptor(a)
    assert da.description == 'first [s]' and da.read_only and not db.read_only
    assert da.floating_point_range[0].from_value == 0.0
    assert da.floating_point_range[0].to_value == 2.0
    assert 'must be > 0' in da.additional_constraints
    assert db.additional_constraints == 'one of: x, y' and not db.floating_point_range
    n = descriptor(NodeParam('n', 5, 'count', range=Range(0, 9)))
    assert n.integer_range[0].from_value == 0 and n.integer_range[0].to_value == 9


def test_parameter_checks_name_the_parameter():
    p = NodeParam('gain', [1.0, 2.0], 'x', range=Range(0.0, 5.0, True))
    p.check([1.0, 5.0])
    with pytest.raises(ValueError, match=r'gain\[1\] must be > 0'):
        p.check([1.0, 0.0])
    with pytest.raises(ValueError, match='mode must be one of'):
        NodeParam('mode', 'a', 'x', choices=('a', 'b')).check('c')


def test_fault_status_carries_the_actuators_watchdog_and_time_origin():
    faults = FaultModel()
    faults.schedule(parse_fault({'actuator': 2, 'mode': 'loss_of_effectiveness',
                                 'effectiveness': 0.5, 'at': 1.0}))
    faults.apply(np.ones(4), 1.0, np.zeros(4))
    msg = diagnostics.fault_status(1_000_000_000 + 1_000_000_000, faults.status(),
                                   started=True, watchdog_active=False,
                                   watchdog_timeout=0.05, step=1000, dt=0.001,
                                   mode='realtime', time_origin_ns=1_000_000_000)
    assert msg.header.stamp.sec == 2
    names = [s.name for s in msg.status]
    assert names[:4] == [f'plant_sim: actuator u{i} ({r})' for i, r in
                         zip(range(1, 5), ('rotor_r', 'rotor_f', 'rotor_l', 'rotor_b'))]
    assert msg.status[1].message.startswith('loss_of_effectiveness lambda=0.5 since')
    assert diagnostics.time_origin(msg) == 1_000_000_000
    clock = next(s for s in msg.status if s.name == 'plant_sim: plant time')
    assert {kv.key: kv.value for kv in clock.values}['plant_time'] == '1'
    before = diagnostics.fault_status(0, faults.status(), started=False,
                                      watchdog_active=False, watchdog_timeout=0.05, step=0,
                                      dt=0.001, mode='realtime', time_origin_ns=None)
    assert diagnostics.time_origin(before) is None


def test_loop_stats_percentiles_are_numpys():
    rng = np.random.default_rng(20261213)
    for n in (0, 1, 2, 7, 1000, 30001):
        x = rng.exponential(size=n)
        a, p = sorted_percentiles(collections.deque(x))
        expect = np.percentile(x if n else np.zeros(1), [50, 99])
        np.testing.assert_allclose(p, expect, rtol=0, atol=1e-15)
        assert np.all(np.diff(a) >= 0)


def test_loop_stats_summary_counts_ticks_by_kind():
    s = LoopSamples()
    s.counts.update(fresh=7, late=2, missing=1)
    for _ in range(10):
        s.period(0.001)
    out = s.summary(0.001)
    assert out['ticks'] == 10 and out['fresh_share'] == 0.7
    assert out['late_ticks'] == 2 and out['missing_ticks'] == 1
    assert out['achieved_rate_hz'] == pytest.approx(1000.0) == out['tick_rate_hz']
    s.period(0.003)                      # a tick 2 steps late: 3 steps, 1 overrun
    s.counts.update(fresh=1)
    s.overrun(11, 2)
    out = s.summary(0.001)
    assert out['achieved_rate_hz'] == pytest.approx(1000.0)     # the plant kept time
    assert out['tick_rate_hz'] == pytest.approx(11 / 0.013)
    assert (out['overruns'], out['overrun_steps'], out['overrun_at']) == (1, 2, '11+2')


class _FakePort:
    """A plant port (nodes/plant_port.py) without DDS: the stepper of the core, a log."""

    def __init__(self):
        from hover_afsmc.core.plant import HoverPlant
        from hover_afsmc.core.stepper import LoopStepper
        self.loop = LoopStepper(HoverPlant(), FaultModel(), 0.001)
        self.settings = {'watchdog_timeout': 0.05, 'stats_period': 1.0}
        self.running, self.watchdog_active = True, False
        self.applied, self.warnings, self.published = [], [], []
        self.now = 0                   # ROS time (ns), moved on by the test
        self.driver = None
        outer = self

        class Log:
            def warning(self, text):
                outer.warnings.append(text)

            def info(self, text):
                pass
        self.log = Log()

    def now_ns(self):
        return self.now

    def setting(self, name):
        return self.settings[name]

    def timer(self, period, callback):
        return None

    def cancel_timer(self, timer):
        pass

    def step(self, command):
        self.applied.append(np.array(command))
        self.loop.step(command)
        return True

    def publish_state(self):
        self.published.append(self.loop.k)
        if self.driver is not None:
            self.driver.state_published(self.loop.k)

    def slowest_recorder(self):
        return None

    def command_sources(self):
        return ['/afsmc/afsmc_controller']

    def endpoints(self):
        return frozenset()

    def set_watchdog(self, active):
        if active and not self.watchdog_active:
            self.warnings.append('no command for 50 ms')
        self.watchdog_active = active

    def publish_stats(self, stats):
        pass


def test_recorders_count_once_they_report_and_are_forgotten_when_they_leave():
    from hover_afsmc.nodes.plant_logic import RecorderProgress
    r = RecorderProgress()
    assert r.slowest(5000) is None                # a recorder that never reported: no wait
    assert r.report('/afsmc/mcap_recorder', 4990) and not r.report('/afsmc/mcap_recorder', 10)
    assert r.report('/afsmc/late', 4000)          # a second one joined late, and is behind
    assert r.slowest(5000) == ('/afsmc/late', 999)
    r.keep(['/afsmc/mcap_recorder'])              # it left
    assert r.slowest(5000) == ('/afsmc/mcap_recorder', 9)
    r.keep([])
    assert r.slowest(5000) is None


def test_the_fake_port_is_the_whole_protocol():
    from hover_afsmc.nodes.plant_port import PlantPort
    members = {n for n in vars(PlantPort) if not n.startswith('_')} | \
        set(PlantPort.__annotations__)
    assert members <= set(dir(_FakePort())), members - set(dir(_FakePort()))


def _realtime(monkeypatch, origin_ns=5_000_000):
    """A realtime driver on a fake port whose wall clocks (ROS, monotonic) the test moves."""
    import hover_afsmc.nodes.plant_realtime as rt
    plant = _FakePort()
    plant.now = origin_ns
    monkeypatch.setattr(rt.time, 'monotonic', lambda: plant.now * 1e-9)
    monkeypatch.setattr(rt.time, 'perf_counter', lambda: plant.now * 1e-9)
    driver = plant.driver = RealtimeDriver(plant)
    driver.align()
    driver.start()

    def tick_at(ms):
        plant.now = origin_ns + int(ms * 1e6)
        driver._tick()
    return plant, driver, tick_at


def test_no_watchdog_before_a_command_could_have_come(monkeypatch):
    plant, driver, tick_at = _realtime(monkeypatch)
    tick_at(1.02)                        # the first tick, before any command
    assert not plant.watchdog_active and not plant.warnings
    assert driver.run.counts['missing'] == 1
    driver.on_command(1, np.ones(4))     # answers the state of the first tick
    tick_at(2.02)
    assert driver.run.counts['fresh'] == 1 and list(plant.applied[-1]) == [1.0] * 4
    tick_at(3.02)                        # state 3 published: it waits for its command
    for ms in range(4, 55):
        tick_at(ms + 0.02)               # 51 ticks without any command
    assert plant.watchdog_active and 'no command for 50 ms' in plant.warnings[0]
    assert list(plant.applied[-1]) == [0.0] * 4
    assert driver.run.watchdog_trips == 1 and plant.loop.k == 54


def test_a_plant_stalled_30_ms_integrates_30_steps_and_counts_one_overrun(monkeypatch):
    plant, driver, tick_at = _realtime(monkeypatch)
    # A fault at plant time 20 ms lands at wall time origin + 20 ms, inside the stall.
    plant.loop.faults.schedule(parse_fault({'actuator': 1, 'mode': 'loss_of_effectiveness',
                                            'effectiveness': 0.5, 'at': 0.020}))
    for ms in range(1, 11):
        tick_at(ms + 0.05)
        driver.on_command(plant.loop.k, np.full(4, 0.5))
    assert plant.loop.k == 10 and plant.published == list(range(11))
    tick_at(40.3)                        # the process did not run for 30 ms
    assert plant.loop.k == 40 and len(plant.applied) == 40   # 30 steps, the held command
    assert all(list(u) == [0.5] * 4 for u in plant.applied[10:])
    assert plant.published == list(range(41))   # every state, the last one that of now
    assert plant.loop.f_prev[0] == 0.25 and plant.loop.faults.status()[0]['since'] == 0.020
    assert not plant.watchdog_active     # the plant stalled, not the controller
    stats = driver.run.summary(plant.loop.dt)
    assert stats['overruns'] == 1 and stats['overrun_steps'] == 29
    assert stats['overrun_at'] == '11+29' and abs(stats['overrun_max_ms'] - 29.0) < 1e-9
    assert stats['ticks'] == 11          # 11 ticks stepped 40 steps in 40.3 ms of wall time
    assert abs(stats['achieved_rate_hz'] - 40 / 0.0403) < 1e-6
    tick_at(41.02)                       # on time again: one step, no overrun
    assert plant.loop.k == 41 and driver.run.overrun_count == 1
    # The whole machine stalls 60 ms right after state 41 went out, before its command:
    tick_at(101.2)
    assert plant.loop.k == 101 and not plant.watchdog_active   # it may queue behind
    assert driver.run.summary(plant.loop.dt)['overrun_at'] == '11+29 42+59'
    for ms in range(102, 151):           # on time, and no command: the controller is silent
        tick_at(ms + 0.02)
        assert plant.watchdog_active == (ms >= 150)   # 50 ms of waiting, stalls not counted
    assert driver.run.watchdog_trips == 1


def test_step_k_is_due_at_origin_plus_k_dt_a_tick_slightly_early_included():
    from hover_afsmc.core.stepper import StepClock
    from hover_afsmc.nodes.plant_realtime import WallSchedule
    clock = StepClock(0.001)
    sched = WallSchedule(clock, early_ns=100_000)
    assert sched.align(1_234_567_890) == 1_235_000_000 == clock.origin_ns
    assert sched.align(1_235_000_000) == 1_235_000_000      # already on the grid
    o = clock.origin_ns
    assert sched.owed(0, o) == 0 and sched.owed(0, o + 899_999) == 0
    assert sched.owed(0, o + 900_000) == 1                  # 100 us early: its step
    assert sched.owed(0, o + 1_899_999) == 1 and sched.owed(0, o + 2_000_000) == 2
    assert sched.owed(5, o + 2_000_000) == 0                # never backwards
    assert sched.owed(7, o + 1_000_000_000) == 993


def test_the_package_dds_profile_is_used_only_where_the_user_names_none():
    from hover_afsmc.ros.runtime import use_package_dds_profile
    env = {}
    path = use_package_dds_profile(env)
    assert path and path.endswith('fastdds.xml') and env['FASTRTPS_DEFAULT_PROFILES_FILE'] == path
    assert 'heartbeatPeriod' in open(path).read()
    for own in ({'FASTRTPS_DEFAULT_PROFILES_FILE': '/mine.xml'},
                {'FASTDDS_DEFAULT_PROFILES_FILE': '/mine.xml'},
                {'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'}):
        env = dict(own)
        assert use_package_dds_profile(env) is None and env == own
    env = {'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp'}
    assert use_package_dds_profile(env) == path


def test_the_loop_log_writes_its_lines_from_a_thread_of_its_own():
    import os
    from hover_afsmc.ros.loop_log import LoopLog
    read, write = os.pipe()
    log = LoopLog('afsmc.plant_sim', fd=write)
    log.info('controller found; stepping')
    log.warning('no command for 50 ms')
    log.close()                          # every queued line written, the thread ended
    os.close(write)
    text = os.read(read, 4096).decode()
    os.close(read)
    lines = text.splitlines()
    assert lines[0].startswith('[INFO] [') and \
        lines[0].endswith('] [afsmc.plant_sim]: controller found; stepping')
    assert lines[1].startswith('[WARN] [') and lines[1].endswith(': no command for 50 ms')
    assert not log._thread.is_alive()
