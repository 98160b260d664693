"""Build the package with colcon, as a Jazzy user would, into a temporary workspace."""

import os
import subprocess
import sys

import pytest

from hover_afsmc.executables import EXECUTABLES
from hover_afsmc.testing.workspace import build_workspace, colcon_path, ROOT

pytestmark = pytest.mark.slow


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    if colcon_path() is None:
        pytest.skip('colcon is not installed')
    return build_workspace(tmp_path_factory.mktemp('ws'))


def test_every_console_script_is_where_ros2_run_looks(workspace):
    lib = workspace / 'install' / 'hover_afsmc' / 'lib' / 'hover_afsmc'
    names = sorted(EXECUTABLES)
    assert names
    for name in names:
        assert (lib / name).is_file(), f'{name} missing from {lib}'
        assert os.access(lib / name, os.X_OK)


def test_index_marker_package_xml_and_every_config_file_are_installed(workspace):
    share = workspace / 'install' / 'hover_afsmc' / 'share'
    assert (share / 'ament_index' / 'resource_index' / 'packages' / 'hover_afsmc').is_file()
    assert (share / 'hover_afsmc' / 'package.xml').is_file()
    config = ROOT / 'config'
    folders = [config] + sorted(p for p in config.rglob('*') if p.is_dir())
    assert {'campaigns', 'foxglove', 'rigs', 'scenarios'} <= {p.name for p in folders}
    for folder in folders:
        installed = share / 'hover_afsmc' / folder.relative_to(ROOT)
        assert installed.is_dir(), f'{folder.relative_to(ROOT)} is not installed'
        missing = [p.name for p in folder.iterdir() if p.is_file()
                   and not (installed / p.name).is_file()]
        assert not missing, f'{folder.relative_to(ROOT)}: not installed: {missing}'


def _install_env(workspace):
    """The environment of a shell that sourced the workspace, for this Python."""
    site = next((workspace / 'install' / 'hover_afsmc' / 'lib').glob('python3*/site-packages'))
    return dict(os.environ, PYTHONPATH=str(site),
                AMENT_PREFIX_PATH=os.pathsep.join(
                    [str(workspace / 'install' / 'hover_afsmc'),
                     os.environ.get('AMENT_PREFIX_PATH', '')]))


def test_installed_script_runs_from_the_install_space(workspace, tmp_path):
    lib = workspace / 'install' / 'hover_afsmc' / 'lib' / 'hover_afsmc'
    r = subprocess.run([sys.executable, str(lib / 'simulate'), '--list-scenarios'],
                       capture_output=True, text=True, env=_install_env(workspace),
                       cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert 'loe_u2' in r.stdout


def test_the_shipped_campaign_is_found_in_the_install_space(workspace, tmp_path):
    """The README's ``campaign run parameter_mismatch`` finds its file under share/."""
    lib = workspace / 'install' / 'hover_afsmc' / 'lib' / 'hover_afsmc'
    env = _install_env(workspace)
    env.pop('HOVER_AFSMC_CONFIG', None)
    r = subprocess.run([sys.executable, str(lib / 'campaign'), 'check', 'parameter_mismatch'],
                       capture_output=True, text=True, env=env, cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert 'share/hover_afsmc/config/campaigns/parameter_mismatch.yaml' in r.stdout, r.stdout
