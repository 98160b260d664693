"""Scenario YAML: the paper's four runs, and every bad file refused with file and key."""

import pytest

from hover_afsmc.core.config import ConfigError
from hover_afsmc.core.faults import FaultMode
from hover_afsmc.core.scenario import load_scenario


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
