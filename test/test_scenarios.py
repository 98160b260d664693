"""Scenario YAML: the paper's four runs, and every bad file refused with file and key."""

import pytest

from hover_afsmc.core.config import ConfigError
from hover_afsmc.core.faults import FaultMode
from hover_afsmc.core.runconfig import load_scenario


def test_the_four_paper_scenarios(scenarios):
    expect = {'normal': None, 'loe_u2': (2, FaultMode.LOSS_OF_EFFECTIVENESS),
              'lip_u2': (2, FaultMode.LOCK_IN_PLACE),
              'loe_u1': (1, FaultMode.LOSS_OF_EFFECTIVENESS)}
    for name, sc in scenarios.items():
        assert sc.sim.duration == 30.0 and sc.sim.dt == 0.001 and sc.sim.steps == 30000
        assert sc.plant_set == 'paper'
        if expect[name] is None:
            assert sc.faults == ()
        else:
            (f,) = sc.faults
            assert (f.actuator, f.mode) == expect[name] and f.at == 10.0
    assert scenarios['normal'].reference.amplitude == (2.0, 2.0, 0.0)


def _write(tmp_path, text):
    p = tmp_path / 'bad.yaml'
    p.write_text(text)
    return p


@pytest.mark.parametrize('text, needle', [
    ('name: x\ncolour: red\n', "unknown key 'colour'"),
    ('name: [x\n', 'invalid YAML at line'),
    ('name: x\nduration: thirty\n', 'duration'),
    ('name: x\nfaults:\n  - {actuator: 2, mode: lip, at: 40.0}\n', 'faults[0].at'),
    ('name: x\nfaults:\n  - {actuator: 9, mode: lip}\n', 'faults[0].actuator'),
    ('name: x\nreference: {period: [0.0, 8.0, 8.0]}\n', 'period[0]'),
    ('name: x\nafsmc: {eta: -1.0}\n', 'eta'),
    ('name: x\nplant: moon\n', 'plant must be one of'),
    ('- 1\n- 2\n', 'expected a mapping'),
])
def test_bad_scenarios_name_file_and_key(tmp_path, text, needle):
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        load_scenario(str(path))
    assert str(path) in str(err.value)
    assert needle in str(err.value)


def test_missing_file_is_named(tmp_path):
    with pytest.raises(ConfigError, match='no such file'):
        load_scenario(str(tmp_path / 'absent.yaml'))


def test_the_added_scenarios_load_and_run():
    from dataclasses import replace
    from hover_afsmc.core.simulator import ExitReason, simulate
    yaw = load_scenario('yaw_step')
    assert yaw.reference.amplitude == (2.0, 2.0, 2.0) and yaw.faults == ()
    hold = load_scenario('lip_u2_hold')
    (f,) = hold.faults
    assert f.mode is FaultMode.LOCK_IN_PLACE and f.stuck_at is None and f.at == 10.0
    lim = load_scenario('lip_u2_limited')
    assert lim.plant.input_limit == 1.0 and lim.plant.input_limit_mode == 'one_sided'
    for sc in (yaw, hold, lim):
        short = replace(sc, sim=replace(sc.sim, duration=10.5))
        for c in ('afsmc', 'lqr', 'lqi'):
            tr = simulate(short, c)
            assert tr.exit_reason is ExitReason.COMPLETED, (sc.name, c)
            if sc is lim:
                assert tr.f.min() >= 0.0 and tr.f.max() <= 1.0
    assert abs(simulate(replace(yaw, sim=replace(yaw.sim, duration=3.0)), 'afsmc').x[:, 4]
               ).max() > 0.01      # yaw moves


def test_a_scenario_sets_the_new_designs(tmp_path):
    p = tmp_path / 'x.yaml'
    p.write_text('name: x\nlqi: {R: [0.02, 0.02, 0.02]}\nlqr: {gain: plant, output: volts}\n'
                 'afsmc: {update: after_output, anti_windup: false}\n')
    sc = load_scenario(str(p))
    assert sc.controller_params('lqi').R == (0.02, 0.02, 0.02)
    assert (sc.lqr.gain, sc.lqr.output) == ('plant', 'volts')
    assert (sc.afsmc.update, sc.afsmc.anti_windup) == ('after_output', False)
    p.write_text('name: x\nlqr: {output: amps}\n')
    with pytest.raises(ConfigError, match='output'):
        load_scenario(str(p))
