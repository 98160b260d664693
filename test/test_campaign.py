"""Campaigns: the file is strict, a sample is rebuilt from (seed, index), a batch is right.

The campaign package (hover_afsmc.campaign) without its Dask runner, and the results on
disk; test_campaign_dask.py runs the same on a real cluster.
"""

import math
import os
import textwrap

import numpy as np
import pytest

from hover_afsmc.campaign.report import verdict, wilson, write_report
from hover_afsmc.campaign.store import batch_path, done_batches, prepare, read_results
from hover_afsmc.campaign.store import StoreError, write_batch
from hover_afsmc.analysis.tables import worst
from hover_afsmc.campaign.sampling import batches, draw
from hover_afsmc.campaign.spec import CampaignError
from hover_afsmc.campaign.reader import read_campaign
from hover_afsmc.campaign.runner import run_batch
from hover_afsmc.campaign.sampling import sample
from hover_afsmc.core.metrics import run_metrics
from hover_afsmc.core.reference import SquareWave
from hover_afsmc.core.simulator import simulate

SMALL = '''
name: small
scenario: normal
controllers: [afsmc, lqr]
samples: 3
seed: 11
duration: 3.0
traces: 2
trace_dt: 0.01
fault: {actuator: 2, mode: loe, effectiveness: 0.5, at: 1.0}
vary:
  mismatch.level: {dist: grid, values: [0.0, 0.3]}
  mismatch.J_phi: {dist: uniform, low: -1.0, high: 1.0}
  mismatch.K_p: {dist: normal, mean: 0.0, std: 0.5, low: -1.0, high: 1.0}
  fault.mode: {dist: choice, values: [none, loe, lip]}
  fault.actuator: {dist: choice, values: [1, 2, 3, 4]}
  fault.stuck_at: {dist: uniform, low: -0.5, high: 0.5}
  fault.at: {dist: uniform, low: 0.3, high: 2.7}
'''


def _write(tmp_path, text, name='c.yaml'):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def test_the_shipped_campaign_reads_and_tests_the_claim_level_by_level():
    camp = read_campaign('parameter_mismatch')
    assert camp.controllers == ('afsmc', 'lqr')
    assert camp.cells == 6 and camp.size == 6 * camp.samples
    levels = camp.quantity('mismatch.level').dist.values
    assert levels[0] == 0.0 and max(levels) == 0.5
    # Every parameter exactly `level` off, in a random direction; the models stay nominal.
    s = sample(camp, 5)
    lvl = dict(s.values)['mismatch.level']
    for f in ('J_phi', 'J_theta', 'J_psi', 'l', 'K_p', 'C_D'):
        nominal = getattr(camp.base.plant, f)
        assert abs(abs(getattr(s.scenario.plant, f) / nominal - 1.0) - lvl) < 1e-12
        assert getattr(s.scenario.model('afsmc'), f) == nominal
        assert getattr(s.scenario.model('lqr'), f) == nominal
    onsets = [sample(camp, i).fault.at for i in range(60)]
    assert min(onsets) >= 2.0 and max(onsets) <= 20.0      # 10 s at least to recover


def test_a_sample_is_rebuilt_from_the_seed_and_the_index(tmp_path):
    a = read_campaign(_write(tmp_path, SMALL))
    b = read_campaign(_write(tmp_path, SMALL, 'copy.yaml'))
    for i in range(a.size):
        assert draw(a, i) == draw(b, i)
        assert sample(a, i).scenario == sample(b, i).scenario
    assert draw(a, 0) != draw(a, 2)
    # Grid cells: index % cells, the last grid quantity fastest.
    assert [draw(a, i)['mismatch.level'] for i in range(a.size)] == [0.0, 0.3] * 3
    # A quantity's draws do not depend on the other quantities.
    fewer = SMALL.replace('  mismatch.K_p: {dist: normal, mean: 0.0, std: 0.5, low: -1.0, '
                          'high: 1.0}\n', '')
    c = read_campaign(_write(tmp_path, fewer, 'fewer.yaml'))
    for i in range(a.size):
        assert draw(c, i)['mismatch.J_phi'] == draw(a, i)['mismatch.J_phi']
        assert draw(c, i)['fault.at'] == draw(a, i)['fault.at']
    # Another seed, other samples.
    d = read_campaign(_write(tmp_path, SMALL.replace('seed: 11', 'seed: 12'), 'd.yaml'))
    assert draw(d, 0)['fault.at'] != draw(a, 0)['fault.at']


def test_the_distributions_stay_in_their_bounds(tmp_path):
    text = '''
    samples: 400
    seed: 3
    duration: 2.0
    controllers: [lqr]
    vary:
      mismatch.J_phi: {dist: normal, mean: 0.25, std: 0.2, low: -0.1, high: 0.3}
      mismatch.l: {dist: uniform, low: -0.2, high: 0.2}
      plant.K_fax: {dist: grid, low: 0.004, high: 0.012, n: 3}
    '''
    camp = read_campaign(_write(tmp_path, text))
    assert camp.size == 1200
    vals = np.array([[draw(camp, i)[k] for k in ('mismatch.J_phi', 'mismatch.l')]
                     for i in range(0, camp.size, 3)])
    assert vals[:, 0].min() >= -0.1 and vals[:, 0].max() <= 0.3
    assert vals[:, 1].min() >= -0.2 and vals[:, 1].max() <= 0.2
    # Truncated, not clipped: no pile-up at the upper bound (a clip would put ~40 % there).
    assert np.mean(vals[:, 0] > 0.295) < 0.1
    assert 0.1 < vals[:, 0].mean() < 0.2          # the truncated normal's mean, ~0.15
    assert sorted({draw(camp, i)['plant.K_fax'] for i in range(3)}) == \
        pytest.approx([0.004, 0.008, 0.012])


@pytest.mark.parametrize('edit, needle', [
    (('seed: 11', 'seed: 11\ncolour: red'), "unknown key 'colour'"),
    (('mismatch.J_phi:', 'mismatch.J_phy:'), "mismatch.J_phy: unknown parameter 'J_phy'"),
    (('mismatch.J_phi:', 'plant.Jphi:'), "plant.Jphi: unknown parameter 'Jphi'"),
    (('mismatch.J_phi:', 'wind.J_phi:'), "unknown namespace 'wind'"),
    (('fault.at:', 'fault.when:'), "unknown fault field 'when'"),
    (('{dist: uniform, low: -1.0, high: 1.0}', '{dist: gauss, low: -1.0}'),
     'dist must be one of uniform'),
    (('{dist: uniform, low: -1.0, high: 1.0}', '{dist: uniform, low: 1.0, high: -1.0}'),
     'low (1) must be < high (-1)'),
    (('{dist: uniform, low: -1.0, high: 1.0}', '{dist: uniform, low: -1.0}'),
     'missing high'),
    (('{dist: uniform, low: -1.0, high: 1.0}', '{dist: uniform, low: -1, high: 1, std: 2}'),
     "unknown key 'std' for dist uniform"),
    (('std: 0.5', 'std: -0.5'), 'std must be > 0'),
    (('{dist: uniform, low: -1.0, high: 1.0}', '{dist: uniform, low: -5.0, high: 1.0}'),
     'mismatch.J_phi: -5.0 is outside the range: J_phi must be > 0'),
    (('mismatch.J_phi: {dist: uniform, low: -1.0, high: 1.0}',
      'plant.J_phi: {dist: uniform, low: 0.05, high: 200.0}'),
     'plant.J_phi: 200.0 is outside the range: J_phi must be <= 100'),
    (('fault.stuck_at: {dist: uniform, low: -0.5, high: 0.5}',
      'fault.effectiveness: {dist: uniform, low: 0.5, high: 1.2}'),
     'fault.effectiveness: 1.2 with mode loe: effectiveness: must satisfy 0 < lambda < 1'),
    (('high: 2.7', 'high: 4.0'), 'lies beyond the end of the run (3 s)'),
    (('values: [1, 2, 3, 4]', 'values: [1, 2, 5]'), 'actuator: must be 1-4'),
    (('fault.actuator: {dist: choice, values: [1, 2, 3, 4]}',
      'fault.actuator: {dist: uniform, low: 1, high: 4}'), 'actuator is an integer'),
    (('values: [none, loe, lip]', 'values: [none, melt]'), "unknown mode 'melt'"),
    (('samples: 3', 'samples: 0'), 'samples: must lie in [1,'),
    (('samples: 3', 'samples: many'), 'samples: must be an integer'),
    (('controllers: [afsmc, lqr]', 'controllers: [afsmc, pid]'), "unknown controller 'pid'"),
    (('controllers: [afsmc, lqr]', 'controllers: [lqr, lqr]'), 'a controller is named twice'),
    (('controllers: [afsmc, lqr]', 'controllers: [both]'), "unknown controller 'both'"),
    (('scenario: normal', 'scenario: nope'), "unknown scenario 'nope'"),
    (('trace_dt: 0.01', 'trace_dt: 0.0015'), 'trace_dt: must be a multiple of dt'),
    (('mismatch.J_phi: {dist: uniform, low: -1.0, high: 1.0}',
      'rig.noise_seed: {dist: seed}'), 'the base scenario has no sensor noise'),
    (('mismatch.J_phi: {dist: uniform, low: -1.0, high: 1.0}',
      'mismatch.thrust_per_volt: {dist: uniform, low: -0.2, high: 0.2}'),
     'thrust_per_volt is a stage of the hardware rig'),
])
def test_a_bad_campaign_is_refused_in_one_line_naming_the_key(tmp_path, edit, needle):
    old, new = edit
    assert old in SMALL
    p = _write(tmp_path, SMALL.replace(old, new, 1))
    with pytest.raises(CampaignError) as e:
        read_campaign(p)
    msg = str(e.value)
    assert needle in msg, msg
    assert msg.startswith(str(p)) and '\n' not in msg


def test_noise_seeds_on_a_noisy_hardware_rig(tmp_path):
    (tmp_path / 'noisy.yaml').write_text(textwrap.dedent('''
        name: noisy
        duration: 0.3
        rig: hardware
        rig_overrides: {sensor_noise: 0.001}
        faults: []
    '''))
    text = '''
    scenario: noisy.yaml
    controllers: [lqr]
    samples: 3
    seed: 5
    vary:
      rig.noise_seed: {dist: seed}
      mismatch.thrust_per_volt: {dist: uniform, low: -0.2, high: 0.2}
    '''
    camp = read_campaign(_write(tmp_path, text))
    seeds = [sample(camp, i).scenario.rig.noise_seed for i in range(3)]
    assert len(set(seeds)) == 3
    s = sample(camp, 0).scenario
    assert s.rig.thrust_per_volt != s.rig_model('lqr').thrust_per_volt     # the mismatch
    rows = run_batch(camp, [0, 1, 2])
    for i, row in enumerate(rows):
        single = simulate(sample(camp, i).scenario, 'lqr')
        assert row['effort_rms'] == pytest.approx(np.sqrt(np.mean(single.u ** 2)), rel=1e-9)


def _expected(camp, row):
    s = sample(camp, row['index'])
    sc = s.scenario
    edges = SquareWave(sc.reference).edges(sc.sim.duration)
    tr = simulate(sc, row['controller'])
    if s.fault is None:
        m = run_metrics(tr, None, None, edges)
        return {'settled_rms': worst(m, 'settled_rms_all')[0],
                'settled_peak': worst(m, 'settled_peak_all')[0],
                'peak_error': worst(m, 'peak_all')[0], 'effort_rms': m['effort_rms_all'],
                'force_peak': m['force_peak_all']}
    healthy = simulate(sc.healthy(), row['controller'])
    m = run_metrics(tr, healthy, s.fault.at, edges)
    mh = run_metrics(healthy, None, s.fault.at, edges)
    return {'settled_rms': worst(m, 'settled_rms_post')[0],
            'settled_peak': worst(m, 'settled_peak_post')[0],
            'peak_error': worst(m, 'peak_post')[0], 'effort_rms': m['effort_rms_all'],
            'force_peak': m['force_peak_all'], 'dev_rms': worst(m, 'dev_rms')[0],
            'dev_peak': worst(m, 'dev_peak')[0], 'recovery': m['recovery_time'],
            'healthy_settled_rms': worst(mh, 'settled_rms_post')[0]}


def test_a_batch_computes_what_simulate_and_run_metrics_compute(tmp_path):
    camp = read_campaign(_write(tmp_path, SMALL))
    rows = run_batch(camp, range(camp.size))
    assert [(r['index'], r['controller']) for r in rows] == \
        [(i, c) for i in range(camp.size) for c in ('afsmc', 'lqr')]
    modes = set()
    for row in rows:
        modes.add(row['fault_mode'])
        for key, value in _expected(camp, row).items():
            got = row[key]
            if math.isinf(value):
                assert got == value, (row['index'], key)
            else:
                # The batched path agrees with the single one to rounding, which the
                # loop's sqrt(|F|) near zero force amplifies (docs/campaigns.md).
                assert got == pytest.approx(value, rel=1e-6, abs=1e-9), (row['index'], key)
        s = sample(camp, row['index'])
        assert row['tracks'] == (row['settled_rms'] < math.radians(0.1))
        if s.fault is None:
            assert row['recovered'] is None and math.isnan(row['dev_rms'])
        else:
            assert row['fault_at'] == s.fault.at
            assert row['recovered'] == math.isfinite(row['recovery'])
        traced = row['index'] < camp.traces
        assert (row['trace_theta'] is not None) == traced
        if traced:
            tr = simulate(s.scenario, row['controller'])
            assert len(row['trace_theta']) == 300
            assert np.allclose(row['trace_theta'], tr.x[::10, 2], atol=1e-7)
    assert modes >= {'none', 'loe'}


# slow: the campaign's provenance records the source's revision (git, a process).
@pytest.mark.slow
def test_batches_write_atomically_resume_and_report(tmp_path):
    camp = read_campaign(_write(tmp_path, SMALL))
    out = tmp_path / 'out'
    m = prepare(out, camp, 2)
    assert m.batches == 3 and [list(b) for b in batches(camp, 2)] == [[0, 1], [2, 3], [4, 5]]
    rows = {b: run_batch(camp, list(r)) for b, r in enumerate(batches(camp, 2))}
    write_batch(out, camp, 0, rows[0])
    write_batch(out, camp, 2, rows[2])
    # A file cut short (a kill while writing) and a stray temporary are not "done".
    batch_path(out, 1).write_bytes(batch_path(out, 0).read_bytes()[:200])
    (out / 'batches' / '.batch-000001.parquet.123.tmp').write_bytes(b'PAR1')
    assert done_batches(out, camp) == {0, 2}
    # A resume keeps the batch size, and refuses another campaign.
    assert prepare(out, camp, None).batch_size == 2
    with pytest.raises(StoreError, match='was run with --batch-size 2'):
        prepare(out, camp, 3)
    other = read_campaign(_write(tmp_path, SMALL.replace('seed: 11', 'seed: 1'), 'o.yaml'))
    with pytest.raises(StoreError, match='holds the results of another campaign'):
        prepare(out, other, None)
    write_batch(out, camp, 1, rows[1])
    back = read_results(out)
    assert len(back) == camp.runs
    flat = [r for b in range(3) for r in rows[b]]
    for a, b in zip(back, sorted(flat, key=lambda r: (r['index'], r['controller']))):
        for k in ('settled_rms', 'dev_peak', 'recovery', 'tracks', 'recovered', 'fault.at',
                  'fault.mode'):
            assert a[k] == b[k] or (isinstance(b[k], float) and math.isnan(b[k])
                                    and math.isnan(a[k])), k
    report = write_report(str(out))
    text = report.read_text()
    for needle in ('## Verdict: "does not need accurate system parameters"', '## Per controller',
                   'simulate --campaign', '## Provenance', 'seed **11**', '## Worst samples'):
        assert needle in text, needle
    assert (report.parent / 'settled_cdf.png').stat().st_size > 0
    assert (report.parent / 'envelope_none.png').exists() or \
        (report.parent / 'envelope_loe.png').exists()


def test_wilson_intervals():
    p, lo, hi = wilson(0, 10)
    assert p == 0 and lo == 0 and hi == pytest.approx(0.2775, abs=1e-4)
    p, lo, hi = wilson(50, 100)
    assert (lo, hi) == pytest.approx((0.4038, 0.5962), abs=1e-4)
    assert all(math.isnan(v) for v in wilson(0, 0))


def test_the_verdict_says_where_the_claim_breaks(tmp_path):
    camp = read_campaign(_write(tmp_path, SMALL))

    def rows(level, n, ok):
        return [{'controller': c, 'mismatch.level': level, 'mismatch': level,
                 'fault_mode': 'loe', 'tracks': False, 'healthy_tracks': True,
                 'diverged': False,
                 'recovered': ok if c == 'afsmc' else False} for c in camp.controllers
                for _ in range(n)]
    v = verdict(camp, rows(0.0, 60, True) + rows(0.3, 60, False))
    assert v['verdict'] == 'supported up to 0 %' and 'it breaks at 30 %' in v['text']
    v = verdict(camp, rows(0.0, 60, True) + rows(0.3, 60, True))
    assert v['verdict'] == 'supported' and 'the LQR passes at no level' in v['text']
    assert verdict(camp, rows(0.0, 60, False))['verdict'] == 'not supported'
    assert verdict(camp, rows(0.0, 3, True))['verdict'] == 'not testable here'


def test_simulate_replays_a_sample(tmp_path, capsys):
    from hover_afsmc.cli.simulate import main
    from hover_afsmc.core.simulator import Trajectory
    p = _write(tmp_path, SMALL)
    camp = read_campaign(p)
    out = tmp_path / 'x.csv'
    assert main(['--campaign', str(p), '--sample', '2', '--controller', 'lqr', '--out',
                 str(out)]) == 0
    tr = Trajectory.from_csv(out)
    assert np.array_equal(tr.x, simulate(sample(camp, 2).scenario, 'lqr').x)
    assert main(['--campaign', str(p), '--sample', '99', '--controller', 'lqr', '--out',
                 str(out)]) == 2
    assert 'the campaign has samples 0 .. 5' in capsys.readouterr().err
    assert main(['--campaign', str(p), '--controller', 'lqr', '--out', str(out)]) == 2
    assert 'missing --sample' in capsys.readouterr().err


def test_the_progress_line_shows_done_running_failed_and_the_time_left():
    import io
    from hover_afsmc.campaign.cluster import Progress
    buf = io.StringIO()
    p = Progress(total=10, skipped=2, runs_per_batch=200, stream=buf, every=0.0)
    assert 'ETA ?' in p.line(0, 2, 0)
    p.t0 -= 30.0                                # 3 batches in 30 s: 5 left, 50 s
    p.update(3, 2, 0)
    line = buf.getvalue().strip()
    assert line.startswith('campaign: 5/10 batches done (50 %), 2 running, 0 failed;')
    assert '20.0 runs/s' in line and line.endswith('ETA 0:00:50')


def test_campaign_check_describes_the_file(capsys):
    from hover_afsmc.cli.campaign import main
    assert main(['check', 'parameter_mismatch']) == 0
    out = capsys.readouterr().out
    assert 'samples: 600 (100 per cell x 6 cells), seed 20; 1200 runs' in out
    assert 'mismatch.level: grid {0, 0.1, 0.2, 0.3, 0.4, 0.5}' in out
    assert main(['check', 'nope']) == 2
    assert capsys.readouterr().err.startswith("campaign: error: unknown campaign 'nope'")


def test_without_dask_run_and_report_say_what_is_missing(tmp_path, capsys, monkeypatch):
    import importlib.util
    from hover_afsmc.cli import campaign
    found = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, 'find_spec',      # as after make demo alone
                        lambda name, *a: None if name in ('distributed', 'pyarrow')
                        else found(name, *a))
    assert campaign.main(['run', 'parameter_mismatch', '--out', str(tmp_path / 'c')]) == 2
    err = capsys.readouterr().err
    assert err.splitlines() == ['campaign: error: run needs distributed, pyarrow, not '
                                'installed here (make setup installs them, as '
                                'requirements/lock.txt pins them)'], err
    assert not (tmp_path / 'c').exists()
    assert campaign.main(['report', str(tmp_path)]) == 2
    assert 'report needs pyarrow' in capsys.readouterr().err
    assert campaign.main(['check', 'parameter_mismatch']) == 0


def test_a_campaign_names_parameter_files_and_says_when_a_rig_runs_the_others_settings(
        tmp_path):
    from hover_afsmc.campaign.reader import describe, settings_note
    bench = SMALL.replace('scenario: normal\n', 'scenario: normal\n'
                          'params_files: [rigs/hardware.yaml]\n')
    camp = read_campaign(_write(tmp_path, bench))
    assert camp.base.rig.hardware and camp.params_files
    assert camp.base.afsmc.c[2] == pytest.approx(0.393)       # the bench's own settings
    assert settings_note(camp) is None
    paper_gains = SMALL.replace('scenario: normal\n', 'scenario: normal\n'
                                "overrides: ['rig:=hardware']\n")
    other = read_campaign(_write(tmp_path, paper_gains, 'other.yaml'))
    assert other.base.rig.hardware
    assert 'other than the bench' in settings_note(other)
    assert any('other than the bench' in line for line in describe(other))
    assert settings_note(read_campaign(_write(tmp_path, SMALL, 'ideal.yaml'))) is None
    # A parameter file is part of what the campaign is: another text, another campaign.
    mine = tmp_path / 'mine.yaml'
    mine.write_text('/**/afsmc_controller:\n  ros__parameters:\n    tau: 0.05\n')
    with_mine = bench.replace('[rigs/hardware.yaml]', '[rigs/hardware.yaml, mine.yaml]')
    a = read_campaign(_write(tmp_path, with_mine, 'a.yaml'))
    mine.write_text('/**/afsmc_controller:\n  ros__parameters:\n    tau: 0.06\n')
    b = read_campaign(_write(tmp_path, with_mine, 'a.yaml'))
    assert a.sha256 != b.sha256 and b.base.afsmc.tau == 0.06
    with pytest.raises(CampaignError, match="params_files: no file 'nope.yaml'"):
        read_campaign(_write(tmp_path, bench.replace('rigs/hardware.yaml', 'nope.yaml'),
                             'bad.yaml'))


def test_a_parameter_file_is_read_once_and_the_plain_resolution_only_when_needed(
        tmp_path, monkeypatch):
    import pathlib
    from hover_afsmc.campaign import reader
    mine = tmp_path / 'mine.yaml'
    mine.write_text('/**/afsmc_controller:\n  ros__parameters:\n    tau: 0.05\n')
    reads, resolves = [], []
    read_text, resolve = pathlib.Path.read_text, reader.resolve
    monkeypatch.setattr(pathlib.Path, 'read_text',
                        lambda self, *a, **k: reads.append(self.name) or read_text(self, *a, **k))
    monkeypatch.setattr(reader, 'resolve', lambda *a, **k: resolves.append(a) or resolve(*a, **k))
    camp = read_campaign(_write(tmp_path, SMALL.replace(
        'scenario: normal\n', 'scenario: normal\nparams_files: [mine.yaml]\n')))
    assert reads.count('mine.yaml') == 1 and camp.params_text == (mine.read_text(),)
    assert camp.base.afsmc.tau == 0.05 and not camp.base.rig.hardware
    # The bench's file is not among the campaign's: only the bench's resolution is needed.
    resolves.clear()
    assert reader.settings_note(camp) is None and len(resolves) == 1
    # The ideal rig with the bench's file: the plain resolution tells the settings apart.
    bench = read_campaign(_write(tmp_path, SMALL.replace(
        'scenario: normal\n', 'scenario: normal\nparams_files: [rigs/hardware.yaml]\n'
        "overrides: ['rig:=ideal']\n"), 'ideal_bench.yaml'))
    resolves.clear()
    note = reader.settings_note(bench)
    assert len(resolves) == 2 and "runs the ideal rig with the bench's controller" in note


def test_the_shipped_bench_campaign_runs_the_bench_as_tuned():
    from hover_afsmc.campaign.reader import settings_note
    camp = read_campaign('parameter_mismatch_bench')
    plain = read_campaign('parameter_mismatch')
    assert camp.base.rig.hardware and not plain.base.rig.hardware
    assert settings_note(camp) is None
    assert camp.quantities == plain.quantities and camp.controllers == plain.controllers
    # The same campaign on the bench's own constants: the plant and the controllers' models.
    own = read_campaign('parameter_mismatch_bench_quanser')
    assert own.base.rig.hardware and settings_note(own) is None
    assert (own.base.plant_set, camp.base.plant_set) == ('quanser', 'paper')
    assert own.quantities == camp.quantities and own.size == camp.size


def test_a_resume_removes_the_leftovers_of_a_killed_writer_only(tmp_path):
    from hover_afsmc.campaign.store import remove_stale
    folder = batch_path(tmp_path, 0).parent
    folder.mkdir(parents=True)
    gone = folder / f'.{batch_path(tmp_path, 2).name}.{2 ** 31 - 1}.tmp'   # no such process
    alive = folder / f'.{batch_path(tmp_path, 3).name}.{os.getpid()}.tmp'  # this one runs
    done = batch_path(tmp_path, 1)
    for p in (gone, alive, done):
        p.write_bytes(b'x')
    assert remove_stale(tmp_path) == 1
    assert not gone.exists() and alive.exists() and done.exists()
    assert remove_stale(tmp_path / 'nothing here') == 0
