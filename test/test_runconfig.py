"""A run's configuration is resolved once, with one precedence, and checked before any node."""

import dataclasses

import numpy as np
import pytest
import yaml

from hover_afsmc.core.config import ConfigError, config_dir
from hover_afsmc.core.faults import parse_fault
from hover_afsmc.core.node_params import NODE_TABLES, PLANT_FIELDS
from hover_afsmc.core.params import PLANT_PRESETS
from hover_afsmc.core.runconfig import fault_text, parse_fault_entries, parse_override
from hover_afsmc.core.runconfig import plant_from_values, read_params_file, resolve


def _file(tmp_path, sections, name='mine.yaml'):
    path = tmp_path / name
    path.write_text(yaml.safe_dump({k: {'ros__parameters': v} for k, v in sections.items()}))
    return path


def test_precedence_package_then_file_then_scenario_then_override(tmp_path):
    mine = _file(tmp_path, {'/**/plant_sim': {'input_limit': 2.0}})
    assert resolve('loe_u2').scenario.plant.input_limit == 0.0            # the package's
    assert resolve('loe_u2', [mine]).scenario.plant.input_limit == 2.0    # the file's
    # lip_u2_limited sets 1.0 itself: the scenario states what differs from the file.
    assert resolve('lip_u2_limited', [mine]).scenario.plant.input_limit == 1.0
    over = [parse_override('plant_sim:input_limit:=1.5')]
    c = resolve('lip_u2_limited', [mine], over)
    assert c.scenario.plant.input_limit == 1.5 and c.parameters['plant_sim']['input_limit'] == 1.5
    assert c.origin['plant_sim']['input_limit'] == '-p plant_sim:input_limit:=1.5'
    assert c.scenario.plant.input_limit_mode == 'one_sided'            # the scenario's still


def test_a_later_file_wins_and_a_wildcard_section_reaches_every_node(tmp_path):
    a = _file(tmp_path, {'/**': {'amplitude': [1.0, 1.0, 0.0], 'eta': 30.0}}, 'a.yaml')
    b = _file(tmp_path, {'reference_generator': {'amplitude': [3.0, 2.0, 0.0]}}, 'b.yaml')
    c = resolve('normal', [a, b])
    assert c.scenario.reference.amplitude == (3.0, 2.0, 0.0)
    assert c.scenario.afsmc.eta == 30.0 and c.parameters['afsmc_controller']['eta'] == 30.0


def test_every_node_gets_every_parameter_and_the_file_reads_back(tmp_path):
    c = resolve('lip_u2', overrides=[parse_override('afsmc_controller:eta:=40.0')])
    path = c.write(tmp_path / 'p.yaml')
    for node, table in NODE_TABLES.items():
        back = read_params_file(path)[node]
        assert list(back) == [p.name for p in table]
        assert back == c.parameters[node]
    assert c.parameters['afsmc_controller']['eta'] == 40.0
    assert resolve(None, [path]).scenario.faults == c.scenario.faults


def test_the_package_file_holds_the_node_defaults():
    """config/hover.yaml is the lowest layer: what it says is each node's declared default."""
    for node, table in NODE_TABLES.items():
        section = read_params_file(config_dir() / 'hover.yaml').get(node, {})
        defaults = {p.name: p.default for p in table}
        for name, value in section.items():
            assert defaults[name] == value, (node, name)


def test_the_loop_shares_dt_and_mode_and_refuses_a_node_that_differs(tmp_path):
    c = resolve('normal', overrides=[parse_override('dt:=0.002')])
    assert {c.parameters[n]['dt'] for n in NODE_TABLES} == {0.002}
    c = resolve('normal', overrides=[parse_override('plant_sim:timing_mode:=realtime')])
    assert {c.parameters[n]['timing_mode'] for n in NODE_TABLES} == {'realtime'}
    with pytest.raises(ConfigError, match=r'afsmc_controller has dt = 0.002 but plant_sim '
                                          r'has 0.001.*a loop has one dt'):
        resolve('normal', overrides=[parse_override('afsmc_controller:dt:=0.002')])
    mine = _file(tmp_path, {'/**/reference_generator': {'timing_mode': 'realtime'}})
    with pytest.raises(ConfigError, match=f'{mine}: reference_generator has timing_mode'):
        resolve('normal', [mine])


def test_a_controller_models_the_plant_it_drives_unless_told_otherwise(tmp_path):
    c = resolve('normal', overrides=[parse_override('plant_sim:plant:=quanser'),
                                     parse_override('plant_sim:input_limit:=3.0')])
    q = dataclasses.replace(PLANT_PRESETS['quanser'], input_limit=3.0)
    assert c.scenario.plant == q and c.scenario.model('afsmc') == q and not c.scenario.models
    assert c.parameters['lqr_controller']['plant'] == 'quanser'
    c = resolve('normal', overrides=[parse_override('afsmc_controller:J_phi:=0.06')])
    assert c.scenario.model('afsmc').J_phi == 0.06 and c.scenario.plant.J_phi == 0.0552
    assert c.scenario.model('lqr') == c.scenario.plant
    sc = tmp_path / 'mis.yaml'
    sc.write_text('name: mis\nmodel_overrides: {K_p: 0.004}\n')
    c = resolve(sc)
    assert all(c.scenario.model(n).K_p == 0.004 for n in ('afsmc', 'lqr', 'lqi'))
    assert c.scenario.plant.K_p == 0.0036


def test_a_plant_constant_not_given_comes_from_the_set():
    q = plant_from_values({'plant': 'quanser', 'J_phi': 0.06, 'J_r': 5.0}, {'plant', 'J_phi'})
    assert q == dataclasses.replace(PLANT_PRESETS['quanser'], J_phi=0.06)
    assert set(PLANT_FIELDS) == {f.name for f in dataclasses.fields(q)}


@pytest.mark.parametrize('sections, needle', [
    ({'/**/plant_sim': {'input_limt': 2.0}}, "plant_sim has no parameter 'input_limt'"),
    ({'/**/plant_simm': {'dt': 0.001}}, "no node 'plant_simm'"),
    ({'/afsmc/plant_sim': {'dt': 0.001}}, 'a namespaced section would reach one loop'),
    ({'/**/plant_sim': {'input_limit': -1.0}}, 'input_limit must be >= 0'),
    ({'/**/plant_sim': {'input_limit': 'big'}}, 'input_limit must be a number'),
    ({'/**': {'colour': 1}}, "no node has a parameter 'colour'"),
    ({'/**/plant_sim': {'faults': ['{actuator: 7, mode: lip}']}}, 'faults[0].actuator'),
])
def test_a_bad_parameter_file_is_one_line_naming_file_and_parameter(tmp_path, sections, needle):
    mine = _file(tmp_path, sections)
    with pytest.raises(ConfigError) as err:
        resolve(None, [mine])
    assert str(err.value).startswith(str(mine)) and needle in str(err.value), err.value
    assert '\n' not in str(err.value)


@pytest.mark.parametrize('text, needle', [
    ('input_limit=2', 'expected name:=value'),
    ('plant_sim:input_limit:=[1', 'not YAML'),
    ('controller:eta:=1.0', "no node 'controller'"),
    ('eta:=-1.0', 'eta must be > 0'),
])
def test_a_bad_override_is_one_line(text, needle):
    with pytest.raises(ConfigError, match=needle):
        resolve('normal', overrides=[parse_override(text)])


def test_a_fault_entry_round_trips_exactly():
    plant = PLANT_PRESETS['paper']
    for spec in ({'actuator': 2, 'mode': 'loss_of_effectiveness', 'effectiveness': 0.1 + 0.2,
                  'at': 10.000000001},
                 {'actuator': 4, 'mode': 'lock_in_place', 'stuck_at': -0.3, 'at': 1.0},
                 {'actuator': 1, 'mode': 'lock_in_place', 'at': 2.5}):
        fault = parse_fault(spec, 0.0)
        assert parse_fault_entries([fault_text(fault)], plant, None) == (fault,)
    assert parse_fault_entries([''], plant, None) == ()


def test_the_record_says_where_each_value_came_from(tmp_path):
    mine = _file(tmp_path, {'/**/plant_sim': {'input_limit': 2.0}})
    c = resolve('loe_u2', [mine], [parse_override('afsmc_controller:eta:=40.0')])
    d = c.as_dict()
    assert d['sources']['params_files'] == [str(mine)]
    assert d['sources']['overrides'] == ['-p afsmc_controller:eta:=40.0']
    assert d['scenario_parameters']['plant']['input_limit'] == 2.0
    assert d['parameters']['afsmc_controller']['eta'] == 40.0
    assert c.is_given('plant_sim', 'input_limit') and c.is_given('plant_sim', 'dt')
    assert not c.is_given('plant_sim', 'watchdog_timeout')      # the package's default


def test_the_simulators_allocate_with_the_controllers_model(tmp_path):
    from hover_afsmc.core.simulator import simulate, simulate_many
    sc = tmp_path / 'mis.yaml'
    sc.write_text('name: mis\nduration: 2.0\nmodel_overrides: {C_D: 0.0045}\n'   # L of (12)
                  'reference: {amplitude: [2.0, 2.0, 2.0]}\n')
    mis = resolve(sc).scenario
    exact = dataclasses.replace(mis, models=())
    for c in ('afsmc', 'lqr'):
        a, b = simulate(mis, c), simulate(exact, c)
        assert not np.array_equal(a.u, b.u)       # the model reached the controller
        (m,) = simulate_many([(mis, c)])
        np.testing.assert_allclose(m.x, a.x, rtol=0, atol=1e-12)


def test_resolve_takes_mappings_as_it_takes_files(tmp_path):
    sections = {'/**/plant_sim': {'input_limit': 2.0}}
    as_file = resolve('loe_u2', [_file(tmp_path, sections)])
    as_mapping = resolve('loe_u2', [{k: {'ros__parameters': v} for k, v in sections.items()}])
    assert as_mapping.parameters == as_file.parameters
    assert as_mapping.sources['params_files'] == ['parameters[0]']
    scenario = yaml.safe_load((config_dir() / 'scenarios' / 'loe_u2.yaml').read_text())
    from_mapping, from_file = resolve(scenario).scenario, resolve('loe_u2').scenario
    assert from_mapping.faults and from_mapping.source != from_file.source
    assert dataclasses.replace(from_mapping, source='') == dataclasses.replace(from_file,
                                                                               source='')
    with pytest.raises(ConfigError, match=r'parameters\[0\]: section .*no node'):
        resolve('normal', [{'/**/no_such_node': {'ros__parameters': {'x': 1}}}])


def test_a_parameter_file_reads_by_node_with_the_checks_of_resolve(tmp_path):
    path = _file(tmp_path, {'/**': {'dt': 0.001}, '/**/plant_sim': {'rig': 'hardware'}})
    assert read_params_file(path) == {'/**': {'dt': 0.001}, 'plant_sim': {'rig': 'hardware'}}
    assert read_params_file({'lqr_controller': {'ros__parameters': {'output': 'volts'}}}) == {
        'lqr_controller': {'output': 'volts'}}
    with pytest.raises(ConfigError, match="no node 'plant'"):
        read_params_file(_file(tmp_path, {'/**/plant': {'rig': 'hardware'}}, 'bad.yaml'))


def test_the_parameter_file_quotes_a_string_that_reads_as_a_number():
    """rcl's parser takes ``nan`` or ``1e3`` for a double: such strings are written quoted."""
    config = resolve('normal', overrides=[parse_override("mcap_recorder:run_scenario:='1e3'")])
    text = config.file_text()
    assert "run_scenario: '1e3'" in text, text
    assert yaml.safe_load(text)['/**/mcap_recorder']['ros__parameters']['run_scenario'] == '1e3'
