"""A controller of the user's, found by name everywhere: the registry and the example package.

The example (examples/hover_mine, installed by ``make setup``) registers ``mine`` through
the entry-point group; these tests run it through the offline simulator, a campaign, the
configuration, the generic controller executable, the lockstep graph (bit-exact to
offline) and the report.
"""

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from hover_afsmc.core.controllers import available_controllers, Contained, Controller
from hover_afsmc.core.controllers import controller_class, ControllerFault, make_controller
from hover_afsmc.core.controllers import make_loop_controller, RegistryError
from hover_afsmc.core.controllers.registry import collect, GROUP
from hover_afsmc.core.config import ConfigError
from hover_afsmc.core.node_params import NODE_TABLES
from hover_afsmc.core.params import LqrParams, PLANT_PRESETS
from hover_afsmc.core.rig import RigParams
from hover_afsmc.core.runconfig import Override, resolve
from hover_afsmc.core.simulator import simulate
from hover_afsmc.nodes.controller_node import controller_from_args

P = PLANT_PRESETS['paper']
MINE = pytest.importorskip('hover_mine.controller', reason='examples/hover_mine is not '
                                                           'installed (make setup does it)')


class _Dist:
    def __init__(self, name):
        self.name = name


class _EntryPoint:
    """What collect() reads of an importlib.metadata.EntryPoint."""

    def __init__(self, name, obj, package, value='pkg.mod:Cls'):
        self.name, self.value, self.dist, self._obj = name, value, _Dist(package), obj
        self.group = GROUP

    def load(self):
        if isinstance(self._obj, Exception):
            raise self._obj
        return self._obj


class _Ok(Controller[LqrParams]):
    name = 'ok'
    params_class = LqrParams

    def virtual_input(self, x, y_d, dy_d):
        return np.zeros(x.shape[:-1] + (3,))


def test_the_registry_merges_the_builtins_with_the_entry_points():
    reg = collect([_EntryPoint('ok', _Ok, 'pkg-ok')])
    assert list(reg) == ['afsmc', 'lqi', 'lqr', 'ok'] and reg['ok'] is _Ok
    assert 'mine' in available_controllers() and controller_class('mine') is MINE.MineController


@pytest.mark.parametrize('eps, needle', [
    ([_EntryPoint('ok', _Ok, 'pkg-a'), _EntryPoint('ok', _Ok, 'pkg-b')],
     "controller 'ok' is registered more than once: pkg-a (pkg.mod:Cls) and pkg-b "
     '(pkg.mod:Cls)'),
    ([_EntryPoint('lqr', _Ok, 'pkg-a')],
     "controller 'lqr' is registered more than once: hover_afsmc (built in) and pkg-a"),
    ([_EntryPoint('ok', ImportError('no module named numpyy'), 'pkg-a')],
     "controller 'ok' of pkg-a (pkg.mod:Cls) does not load: ImportError: no module"),
    ([_EntryPoint('ok', dict, 'pkg-a')], 'is not a subclass of'),
    ([_EntryPoint('other', _Ok, 'pkg-a')], "its class says name = 'ok'"),
])
def test_a_bad_registration_is_one_line_naming_it(eps, needle):
    with pytest.raises(RegistryError) as err:
        collect(eps)
    assert needle in str(err.value) and '\n' not in str(err.value)


def test_an_unknown_name_is_one_line_naming_the_installed_ones():
    with pytest.raises(RegistryError, match="unknown controller 'pid'; installed: afsmc, lqi, "
                                            'lqr, mine'):
        controller_class('pid')
    with pytest.raises(ConfigError, match="unknown controller 'pid'"):
        resolve('normal').scenario.controller_params('pid')


def test_its_parameters_are_the_node_table_with_units_and_ranges():
    table = {p.name: p for p in NODE_TABLES['mine_controller']}
    kp = table['kp']
    assert kp.default == [10.0, 10.0, 4.0] and kp.unit == 'N/rad' and kp.range.high == 1000
    assert table['controller'].default == 'mine' and table['controller'].read_only
    assert {'dt', 'timing_mode', 'plant', 'J_phi'} <= set(table)


def test_a_scenario_section_a_parameter_file_and_p_set_its_design(tmp_path):
    sc = tmp_path / 'mine_slow.yaml'
    sc.write_text('name: mine_slow\nmine: {kp: [5.0, 5.0, 2.0]}\n')
    cfg = resolve(sc, overrides=[Override('ki', [0.0, 0.0, 0.0], 'mine_controller')])
    design = cfg.scenario.controller_params('mine')
    assert design.kp == (5.0, 5.0, 2.0) and design.ki == (0.0, 0.0, 0.0)
    assert cfg.parameters['mine_controller']['kp'] == [5.0, 5.0, 2.0]
    with pytest.raises(ConfigError) as err:
        resolve('normal', overrides=[Override('kd', [1.0, -1.0, 1.0], 'mine_controller')])
    assert 'kd[1] must be >= 0' in str(err.value) and '\n' not in str(err.value)


def test_the_offline_simulator_runs_it_and_it_holds_the_attitude():
    tr = simulate(resolve('loe_u2').scenario, 'mine')
    assert tr.controller == 'mine' and tr.exit_reason.value == 'completed'
    # The last second before the reference steps at 28 s, with u2 at half effectiveness.
    settled = np.abs(tr.x[27000:28000, 0:4:2] - tr.ref[27000:28000, :2])
    assert settled.max() < np.radians(0.5)


CAMPAIGN = '''
name: mine_small
scenario: normal
controllers: [afsmc, mine]
samples: 2
seed: 5
duration: 2.0
traces: 1
trace_dt: 0.01
fault: {actuator: 2, mode: loe, effectiveness: 0.5, at: 1.0}
vary:
  mismatch.level: {dist: grid, values: [0.0, 0.2]}
  mismatch.J_phi: {dist: uniform, low: -1.0, high: 1.0}
'''


def test_a_campaign_runs_it_beside_the_afsmc(tmp_path):
    from hover_afsmc.campaign.reader import read_campaign
    from hover_afsmc.campaign.runner import run_batch
    from hover_afsmc.campaign.sampling import sample
    path = tmp_path / 'c.yaml'
    path.write_text(textwrap.dedent(CAMPAIGN))
    camp = read_campaign(path)
    assert camp.controllers == ('afsmc', 'mine')
    rows = run_batch(camp, range(camp.size))
    mine = [r for r in rows if r['controller'] == 'mine']
    assert len(mine) == camp.size and all(np.isfinite(r['settled_rms']) for r in mine)
    tr = simulate(sample(camp, 0).scenario, 'mine')
    assert np.allclose(mine[0]['trace_theta'], tr.x[::10, 2], atol=1e-7)
    path.write_text(textwrap.dedent(CAMPAIGN).replace('mine]', 'pid]'))
    with pytest.raises(ConfigError, match="controllers: unknown controller 'pid'"):
        read_campaign(path)


class _Bad(Controller[LqrParams]):
    name = 'bad'
    params_class = LqrParams
    what = 'nan'

    def compute(self, x, y_d, dy_d):
        if self.what == 'raise':
            return 1 / 0
        if self.what == 'shape':
            return np.zeros(3)
        return np.full(4, np.nan)


@pytest.mark.parametrize('what, needle', [
    ('nan', "controller 'bad' returned forces that are not finite"),
    ('raise', "controller 'bad' raised ZeroDivisionError: division by zero"),
    ('shape', "controller 'bad' returned forces of shape (3,), expected (4,)"),
])
def test_a_misbehaving_controller_is_named_with_what_it_did(what, needle):
    bad = _Bad(P, 1e-3)
    bad.what = what
    with pytest.raises(ControllerFault) as err:
        Contained(bad).compute(np.zeros(6), np.zeros(3), np.zeros(3))
    assert str(err.value).startswith(needle) and '\n' not in str(err.value)


def test_a_registered_controller_runs_contained_and_unchanged():
    loop = make_loop_controller('mine', P, RigParams(), 1e-3)
    plain = make_controller('mine', P, 1e-3)
    assert isinstance(loop, Contained) and not isinstance(
        make_loop_controller('afsmc', P, RigParams(), 1e-3), Contained)
    x, ref = np.array([0.01, 0, -0.02, 0.1, 0, 0]), np.array([0.03, 0.0, 0.0])
    for _ in range(3):
        np.testing.assert_array_equal(loop.compute(x, ref, np.zeros(3)),
                                      plain.compute(x, ref, np.zeros(3)))
    assert loop.params == plain.params


@pytest.mark.parametrize('argv, name', [
    (['controller', '--ros-args', '-p', 'controller:=mine'], 'mine'),
    (['x', '--ros-args', '-r', '__node:=lqr_controller', '--params-file', 'f.yaml'], 'lqr'),
    (['x', '--ros-args', '-r', '__node:=mine_controller', '-p', "controller:='mine'"], 'mine'),
    (['x', '--ros-args', '-r', '__node:=controller'], None),
    (['x', '-p', 'controller:=mine'], None),
])
def test_the_generic_executable_takes_its_controller_from_the_command_line(argv, name):
    assert controller_from_args(argv) == name


def _tool(*args):
    return subprocess.run([sys.executable, '-m', *args], capture_output=True, text=True,
                          timeout=120)


@pytest.mark.slow
def test_simulate_and_fault_sweep_take_it_by_name(tmp_path):
    r = _tool('hover_afsmc.cli.simulate', '--scenario', 'loe_u2', '--controller', 'mine',
              '--out', str(tmp_path / 'mine.csv'))
    assert r.returncode == 0, r.stderr
    assert 'loe_u2 / mine: 30000 steps, completed' in r.stdout
    r = _tool('hover_afsmc.cli.fault_sweep', '--controller', 'afsmc,mine', '--quick',
              '--out', str(tmp_path / 'sweep'), '--jobs', '1')
    assert r.returncode == 0, r.stderr
    assert 'mine' in (tmp_path / 'sweep' / 'sweep.csv').read_text()
    r = _tool('hover_afsmc.cli.simulate', '--scenario', 'normal', '--controller', 'mine,lqr',
              '--out', str(tmp_path / 'x.csv'))
    assert r.returncode == 2 and "one controller, got 'mine,lqr'" in r.stderr


@pytest.mark.graph
def test_run_experiment_records_it_and_compare_runs_reports_it(tmp_path):
    from hover_afsmc.testing.probe import fresh_domain
    r = _tool('hover_afsmc.cli.run_experiment', '--scenario', 'loe_u2', '--controller', 'mine',
              '--duration', '1.5', '--out', str(tmp_path / 'run'), '--quiet',
              '--domain-id', str(fresh_domain()))
    assert r.returncode == 0, r.stdout + r.stderr
    bag = tmp_path / 'run' / 'loe_u2_mine'
    r = _tool('hover_afsmc.cli.compare_runs', str(bag), '--out', str(tmp_path / 'report'),
              '--no-offline', '--controllers', 'afsmc,lqr,mine')
    assert r.returncode == 0, r.stderr
    rows = (tmp_path / 'report' / 'metrics.csv').read_text().splitlines()
    assert len(rows) == 2 and 'mine' in rows[1]
    assert 'Left out: it needs the offline runs' in (tmp_path / 'report' / 'report.md').read_text()


@pytest.mark.graph
@pytest.mark.parametrize('params, needle', [
    ({'kp': [-1.0, 1.0, 1.0]}, 'kp[0] must be >= 0'),
    ({'controller': 'lqr'}, '-p controller:=lqr but the node is mine_controller'),
])
def test_the_generic_executable_refuses_a_bad_value_in_one_line(params, needle):
    from hover_afsmc.graph.plan import NodeSpec
    from hover_afsmc.graph.processes import ros_env
    from hover_afsmc.testing.probe import fresh_domain
    spec = NodeSpec('controller', 'mine_controller', '/bad', params)
    r = subprocess.run(spec.command(), capture_output=True, text=True, timeout=60,
                       env=ros_env(domain_id=fresh_domain()))
    assert r.returncode == 2, r.stdout + r.stderr
    assert needle in r.stderr and 'Traceback' not in r.stderr, r.stderr
    unnamed = NodeSpec('controller', 'controller', '/bad')
    r = subprocess.run(unnamed.command(), capture_output=True, text=True, timeout=60,
                       env=ros_env(domain_id=fresh_domain()))
    needle = 'name the controller: --ros-args -p controller:=NAME (installed: afsmc, lqi, lqr'
    assert r.returncode == 2 and needle in r.stderr, r.stderr


def test_the_report_pairs_a_controller_in_the_afsmcs_place_and_as_the_baseline():
    from hover_afsmc.analysis.any_controller import pairs_of
    got = [(p.subject, p.baseline, p.how) for p in pairs_of(('afsmc', 'lqr', 'mine'))]
    assert got == [('afsmc', 'lqr', "the paper's"), ('mine', 'lqr', "in the AFSMC's place"),
                   ('afsmc', 'mine', 'as the baseline')]
    assert len(pairs_of(('afsmc', 'lqr'))) == 1


class _NoModel(_Ok):
    name = 'nomodel'


def test_margins_from_a_small_signal_model_or_no_linear_model_given():
    from hover_afsmc.analysis.any_controller import margin_cell, margins_markdown
    from hover_afsmc.core import linear
    assert margin_cell(_NoModel(P, 1e-3), linear.LoopParts()) == 'no linear model given'
    with pytest.raises(linear.NoLinearModel, match='nomodel: no linear model given'):
        linear.loop_poles(_NoModel(P, 1e-3))
    rows = {line.split(' | ')[0].strip('| '): line.split(' | ')[1:]
            for line in margins_markdown(('afsmc', 'mine')).splitlines()[2:]}
    for cell in rows['mine']:
        z, pm = cell.strip(' |').split(', ')
        assert float(z) < 1.0 and 30.0 < float(pm.split(' / ')[0]) < 90.0


@pytest.mark.slow
def test_the_report_judges_the_claims_with_it_on_both_rigs(tmp_path):
    from dataclasses import replace
    from hover_afsmc.analysis.cache import Cache
    from hover_afsmc.analysis.report import compare, OfflineRun
    sc = resolve('normal').scenario
    sc = replace(sc, sim=replace(sc.sim, duration=3.0))
    runs = [OfflineRun(simulate(sc, c), 'normal') for c in ('afsmc', 'lqr', 'mine')]
    compare(runs, tmp_path, offline=True, duration=3.0, sweeps=False, perturbations=False,
            controllers=('afsmc', 'lqr', 'mine'), cache=Cache(None))
    text = (tmp_path / 'report.md').read_text()
    part = text.split('### The claims with the controllers you named')[1].split('## 2.')[0]
    head = [line for line in part.splitlines() if line.startswith('| figure')][0]
    for col in ("mine against LQR (44) (in the AFSMC's place), ideal",
                "mine against LQR (44) (in the AFSMC's place), hardware",
                'AFSMC against mine (as the baseline), hardware'):
        assert col in head
    track = [line for line in part.splitlines() if 'both controllers track' in line][0]
    assert track.count('**') == 12 and '| mine |' in part


@pytest.mark.slow
def test_two_packages_registering_one_name_is_one_line_in_every_tool(tmp_path):
    """test/duplicate holds a dist-info that registers 'mine' too (on PYTHONPATH)."""
    import os
    import pathlib
    env = dict(os.environ, PYTHONPATH=str(pathlib.Path(__file__).with_name('duplicate')))
    needle = ("controller 'mine' is registered more than once: hover-dup (hover_dup:Mine) and "
              'hover-mine (hover_mine.controller:MineController); uninstall one of them')
    for args in (['hover_afsmc.cli.simulate', '--scenario', 'normal', '--controller', 'lqr',
                  '--out', str(tmp_path / 'x.csv')],
                 ['hover_afsmc.cli.hover_params', '--out', str(tmp_path / 'p.yaml')]):
        r = subprocess.run([sys.executable, '-m', *args], capture_output=True, text=True,
                           timeout=120, env=env)
        assert r.returncode == 2 and needle in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_a_parameter_file_sets_its_design(tmp_path):
    f = tmp_path / 'mine.yaml'
    f.write_text('/**/mine_controller:\n  ros__parameters:\n    kd: [1.5, 1.5, 0.5]\n')
    assert resolve('normal', [f]).scenario.controller_params('mine').kd == (1.5, 1.5, 0.5)
    f.write_text('/**/mine_controller:\n  ros__parameters:\n    kd: [1.5, 1.5]\n    kq: 1\n')
    with pytest.raises(ConfigError, match="mine_controller has no parameter 'kq'"):
        resolve('normal', [f])
