"""Build the package with colcon, as a Jazzy user would, into a temporary workspace."""

import os
import pathlib
import shutil
import subprocess
import sys

import pytest

pytestmark = pytest.mark.slow

ROOT = pathlib.Path(__file__).resolve().parents[1]
SKIP = {'.venv', 'build', 'install', 'log', 'runs', '.git', '__pycache__'}


def _console_scripts():
    from hover_afsmc.executables import EXECUTABLES
    return sorted(EXECUTABLES)


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    colcon = shutil.which('colcon') or str(pathlib.Path(sys.executable).parent / 'colcon')
    if not os.path.exists(colcon):
        pytest.skip('colcon is not installed')
    ws = tmp_path_factory.mktemp('ws')
    shutil.copytree(ROOT, ws / 'src' / 'hover_afsmc',
                    ignore=lambda d, names: [n for n in names if n in SKIP
                                             or n.endswith('.egg-info')])
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE='1')
    r = subprocess.run([colcon, 'build', '--event-handlers', 'console_direct-'],
                       cwd=ws, capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    return ws


def test_every_console_script_is_where_ros2_run_looks(workspace):
    lib = workspace / 'install' / 'hover_afsmc' / 'lib' / 'hover_afsmc'
    names = _console_scripts()
    assert names
    for name in names:
        assert (lib / name).is_file(), f'{name} missing from {lib}'
        assert os.access(lib / name, os.X_OK)


def test_index_marker_package_xml_and_config_are_installed(workspace):
    share = workspace / 'install' / 'hover_afsmc' / 'share'
    assert (share / 'ament_index' / 'resource_index' / 'packages' / 'hover_afsmc').is_file()
    assert (share / 'hover_afsmc' / 'package.xml').is_file()
    assert (share / 'hover_afsmc' / 'config' / 'hover.yaml').is_file()
    scen = {p.stem for p in (share / 'hover_afsmc' / 'config' / 'scenarios').glob('*.yaml')}
    assert {'normal', 'loe_u2', 'lip_u2', 'loe_u1'} <= scen


def test_installed_script_runs_from_the_install_space(workspace, tmp_path):
    lib = workspace / 'install' / 'hover_afsmc' / 'lib' / 'hover_afsmc'
    site = next((workspace / 'install' / 'hover_afsmc' / 'lib').glob('python3*/site-packages'))
    env = dict(os.environ, PYTHONPATH=str(site),
               AMENT_PREFIX_PATH=os.pathsep.join(
                   [str(workspace / 'install' / 'hover_afsmc'),
                    os.environ.get('AMENT_PREFIX_PATH', '')]))
    r = subprocess.run([sys.executable, str(lib / 'simulate'), '--list-scenarios'],
                       capture_output=True, text=True, env=env, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert 'loe_u2' in r.stdout
