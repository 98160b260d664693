"""Malformed input of every kind gets one clear line, never a traceback (property-based).

Hypothesis generates the cases: values of every YAML type at every key of a scenario,
every field of an ``inject_fault`` request, numbers in every spelling a user writes.  The
examples are derandomized, so a run is repeatable and cannot fail by chance.
"""

import math
import subprocess
import sys

from hypothesis import given, HealthCheck, settings, strategies as st
import pytest
import yaml

from hover_afsmc.core.config import ConfigError, read_yaml
from hover_afsmc.core.faults import ActuatorFault, FAULT_FIELDS, FaultSpecError, parse_fault
from hover_afsmc.core.scenario import Scenario, scenario_keys
from hover_afsmc.core.runconfig import load_scenario

SETTINGS = settings(max_examples=150, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.too_slow])

SCALARS = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6),
                    st.floats(allow_nan=True, allow_infinity=True),
                    st.text(max_size=12))
VALUES = st.recursive(SCALARS, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=8), inner, max_size=4)),
    max_leaves=8)
#: Values of the right shape, to reach past the type checks into the range checks.
SECTION_KEYS = {'afsmc': ('k', 'eta', 'gamma', 'tau', 'c', 'surface', 'sigma', 'centers'),
                'lqr': ('gain', 'Q', 'R', 'b_yaw'), 'reference': ('amplitude', 'period'),
                'plant_overrides': ('J_phi', 'K_p', 'input_limit', 'signed_drag')}


def _one_line(text):
    return '\n' not in str(text).strip() and len(str(text)) < 2000


def _check_scenario(tmp_path, data):
    path = tmp_path / 'gen.yaml'
    path.write_text(yaml.safe_dump(data, allow_unicode=True))
    try:
        sc = load_scenario(path)
    except ConfigError as exc:
        assert str(exc).startswith(str(path)), exc
        assert _one_line(exc), exc
        return None
    assert isinstance(sc, Scenario)
    return sc


@SETTINGS
@given(data=st.dictionaries(st.sampled_from(scenario_keys()), VALUES, max_size=6))
def test_any_value_at_any_scenario_key_loads_or_says_what_is_wrong(tmp_path, data):
    _check_scenario(tmp_path, data)


@SETTINGS
@given(section=st.sampled_from(sorted(SECTION_KEYS)), data=st.data())
def test_any_value_inside_a_section_loads_or_says_what_is_wrong(tmp_path, section, data):
    keys = SECTION_KEYS[section]
    body = data.draw(st.dictionaries(st.sampled_from(keys), VALUES, max_size=3))
    _check_scenario(tmp_path, {section: body})


@SETTINGS
@given(faults=st.lists(st.dictionaries(st.sampled_from(FAULT_FIELDS + ('colour',)), VALUES,
                                       max_size=5), max_size=3))
def test_any_fault_list_in_a_scenario_loads_or_says_which_field(tmp_path, faults):
    _check_scenario(tmp_path, {'faults': faults})


FIELD_VALUES = {
    'actuator': st.one_of(st.integers(-3, 7), VALUES),
    'mode': st.one_of(st.sampled_from(['none', 'loss_of_effectiveness', 'lock_in_place',
                                       'loe', 'lip', 'jammed']), VALUES),
    'effectiveness': st.one_of(st.floats(-1, 2), VALUES),
    'stuck_at': st.one_of(st.floats(-30, 30), VALUES),
    'at': st.one_of(st.floats(-5, 40), VALUES),
    'after': st.one_of(st.floats(-5, 40), VALUES),
}


@SETTINGS
@given(spec=st.fixed_dictionaries({}, optional=FIELD_VALUES), now=st.floats(0, 30),
       limit=st.sampled_from([0.0, 20.0]), mode=st.sampled_from(['symmetric', 'one_sided']))
def test_any_inject_fault_request_schedules_or_names_the_field(spec, now, limit, mode):
    try:
        fault = parse_fault(spec, limit, now=now, duration=30.0, limit_mode=mode)
    except FaultSpecError as exc:
        assert exc.field in FAULT_FIELDS and _one_line(exc), exc
        assert str(exc).startswith(exc.field + ':')
        return
    assert isinstance(fault, ActuatorFault)
    assert 1 <= fault.actuator <= 4 and now - 1e-9 <= fault.at <= 30.0
    if fault.stuck_at is not None and limit:
        assert (0.0 if mode == 'one_sided' else -limit) <= fault.stuck_at <= limit


SPELLINGS = ('{:e}', '{:E}', '{:g}', '{!r}', '{:.3e}', '{:+.2e}', '{:.0e}')


@SETTINGS
@given(x=st.floats(1e-12, 1e6), spelling=st.sampled_from(SPELLINGS))
def test_a_number_reads_as_a_number_however_it_is_spelled(tmp_path, x, spelling):
    text = spelling.format(x)
    path = tmp_path / 'n.yaml'
    path.write_text(f'dt: {text}\n')
    value = read_yaml(path)['dt']
    assert isinstance(value, (int, float)) and not isinstance(value, bool), (text, value)
    assert math.isclose(value, float(text)), (text, value)


def test_a_duplicated_key_is_refused(tmp_path):
    path = tmp_path / 'dup.yaml'
    path.write_text('name: dup\ndt: 0.001\nduration: 5\ndt: 0.002\n')
    with pytest.raises(ConfigError, match=r"line 4.*duplicate key 'dt' \(first at line 2\)"):
        load_scenario(path)


def test_a_list_where_a_name_is_expected_is_one_line(tmp_path):
    path = tmp_path / 'list.yaml'
    path.write_text('plant: [paper]\n')
    with pytest.raises(ConfigError, match="plant must be one of .* got \\['paper'\\]"):
        load_scenario(path)


def test_dt_written_1e_minus_9_is_a_number_and_out_of_range(tmp_path):
    path = tmp_path / 'tiny.yaml'
    path.write_text('dt: 1e-9\n')
    with pytest.raises(ConfigError, match='dt must be >= 1e-06, got 1e-09'):
        load_scenario(path)


@pytest.mark.slow
@pytest.mark.parametrize('tool, args', [
    ('simulate', ['--scenario', 'normal', '--controller', 'afsmc', '--out']),
    ('simulate', ['--controller', 'pid']),
    ('run_experiment', ['--scenario']),
    ('run_experiment', ['--scenario', 'normal', '--out', 'x', '--duration', 'long']),
    ('compare_runs', []),
    ('bag_replay', ['--rate', 'fast', 'x']),
    ('bag_recover', []),
    ('fault_sweep', ['--effectiveness', 'a:b']),
    ('hover_fault', ['inject', '--actuator', 'two', '--mode', 'none']),
    ('paper_offline', ['--bogus']),
    ('paper_demo', ['--mode', 'fast']),
])
def test_bad_command_line_options_are_one_line(tool, args):
    r = subprocess.run([sys.executable, '-m', f'hover_afsmc.cli.{tool}', *args],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, (tool, r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(tool) and ': error: ' in lines[0], r.stderr
    assert 'Traceback' not in r.stderr
