"""The fault sweep: a small grid runs, agrees with single runs, and refuses bad grids."""

import csv
import subprocess
import sys

import numpy as np
import pytest

from hover_afsmc.analysis.sweep import GridError, make_grid, parse_range, run_batch
from hover_afsmc.analysis.sweep import scenario_for
from hover_afsmc.core.runconfig import load_scenario
from hover_afsmc.core.simulator import simulate


def _sweep(*args):
    return subprocess.run([sys.executable, '-m', 'hover_afsmc.cli.fault_sweep', *map(str, args)],
                          capture_output=True, text=True, timeout=600)


@pytest.mark.parametrize('controller', ['afsmc', 'lqr'])
def test_batched_runs_equal_single_runs(controller):
    base = load_scenario('normal')
    points = make_grid([controller], [1, 2, 4], ['loe', 'lip'], [0.2, 0.8], [0.4], True,
                       [0.3], [2.0], 0.8)
    out = run_batch(base, points, 0.8, record=True)
    for j in (0, 3, 5, len(points) - 1):
        single = simulate(scenario_for(base, points[j], 0.8), controller)
        assert np.abs(out['x'][:, j] - single.x).max() <= 1e-12
        assert np.abs(out['f'][:, j] - single.f).max() <= 1e-12


@pytest.mark.slow
def test_quick_sweep_writes_csv_images_and_summary(tmp_path):
    r = _sweep('--quick', '--controller', 'both', '--out', tmp_path, '--duration', 11,
               '--jobs', 2)
    assert r.returncode == 0, r.stderr
    with open(tmp_path / 'sweep.csv') as fh:
        rows = list(csv.DictReader(fh))
    # u1, u2 x (lambda 0.3, 0.7 + stuck 0.5 N + hold) x 2 controllers
    assert len(rows) == 16
    for name in ('summary.md', 'heatmap_afsmc_loe_t10_a2.png', 'heatmap_lqr_lip_t10_a2.png',
                 'difference_loe_t10_a2.png', 'difference_lip_t10_a2.png'):
        assert (tmp_path / name).stat().st_size > 0, name
    assert 'AFSMC against LQR' in (tmp_path / 'summary.md').read_text()
    # A CSV row agrees with a single run of simulate for the same fault.
    row = next(r for r in rows if r['controller'] == 'lqr' and r['mode'] == 'loe'
               and r['actuator'] == '2' and abs(float(r['value']) - 0.3) < 1e-12)
    base = load_scenario('normal')
    from hover_afsmc.analysis.sweep import GridPoint
    p = GridPoint('lqr', 2, 'loe', 0.3, 10.0, 2.0)
    single = simulate(scenario_for(base, p, 11.0), 'lqr')
    healthy = simulate(scenario_for(base, p, 11.0).healthy(), 'lqr')
    dev = single.x[10000:, 0::2] - healthy.x[10000:, 0::2]
    expect = np.sqrt((dev ** 2).mean(axis=0)).max()
    assert float(row['dev_rms']) == pytest.approx(expect, rel=1e-9, abs=1e-15)
    assert row['bounded'] == 'True'


@pytest.mark.slow
@pytest.mark.parametrize('args, needle', [
    (['--effectiveness', '0:0.5:3'], 'lambda must satisfy 0 < lambda < 1'),
    (['--effectiveness', '0.5:1.2:3'], 'lambda must satisfy'),
    (['--actuators', '5'], 'unknown actuator 5'),
    (['--actuators', 'x'], 'expected integers'),
    (['--modes', 'melt'], "unknown mode 'melt'"),
    (['--modes', ''], 'the grid is empty'),
    (['--effectiveness', '0.1:0.9'], 'expected START:STOP:N'),
    (['--onset', '40'], 'outside the run'),
    (['--duration', '-1'], 'duration must be > 0'),
])
def test_bad_grid_options_are_refused(tmp_path, args, needle):
    r = _sweep('--out', tmp_path, *args)
    assert r.returncode == 2
    assert needle in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_parse_range():
    assert parse_range('0.1:0.9:5', 'x') == pytest.approx([0.1, 0.3, 0.5, 0.7, 0.9])
    assert parse_range('0.5', 'x') == [0.5]
    with pytest.raises(GridError):
        parse_range('a:b:c', 'x')


def test_an_out_that_cannot_be_made_is_one_line(tmp_path, capsys):
    from hover_afsmc.cli.fault_sweep import main
    (tmp_path / 'file').write_text('not a directory')
    assert main(['--quick', '--out', str(tmp_path / 'file' / 'out')]) == 2
    err = capsys.readouterr().err
    assert err.startswith('fault_sweep: error: --out ') and len(err.strip().splitlines()) == 1
    assert 'Traceback' not in err
