"""The ``simulate`` console script."""

import subprocess
import sys

import numpy as np

from hover_afsmc.core.simulator import CSV_COLUMNS, Trajectory
import pytest

pytestmark = pytest.mark.slow


def _run(*args, cwd=None):
    return subprocess.run([sys.executable, '-m', 'hover_afsmc.cli.simulate', *args],
                          capture_output=True, text=True, cwd=cwd)


def test_writes_the_csv_with_exact_columns(tmp_path, healthy_runs):
    out = tmp_path / 'normal_afsmc.csv'
    r = _run('--scenario', 'normal', '--controller', 'afsmc', '--out', str(out))
    assert r.returncode == 0, r.stderr
    header = out.read_text().splitlines()[0].split(',')
    assert tuple(header) == CSV_COLUMNS
    tr = Trajectory.from_csv(out)
    assert len(tr.t) == 30000
    np.testing.assert_array_equal(tr.x, healthy_runs['afsmc'].x)


def test_list_scenarios():
    r = _run('--list-scenarios')
    assert r.returncode == 0
    names = [line.split()[0] for line in r.stdout.splitlines()]
    assert {'normal', 'loe_u2', 'lip_u2', 'loe_u1'} <= set(names)


def test_unknown_scenario_is_one_line_and_exit_2(tmp_path):
    r = _run('--scenario', 'nope', '--controller', 'lqr', '--out', str(tmp_path / 'x.csv'))
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1
    assert "unknown scenario 'nope'" in r.stderr


def test_unwritable_path_is_one_line_and_exit_2(tmp_path):
    r = _run('--scenario', 'normal', '--controller', 'lqr', '--out',
             str(tmp_path / 'no' / 'such' / 'dir' / 'x.csv'))
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and 'cannot write' in r.stderr


def test_unknown_controller_exit_2():
    r = _run('--scenario', 'normal', '--controller', 'pid', '--out', 'x.csv')
    assert r.returncode == 2 and "unknown controller 'pid'; installed: afsmc" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
