"""The pure tier stays pure: an unmarked test that starts a process or an rclpy context fails.

The guard is conftest.py's; here it runs on sample tests in a pytest of their own.
"""

import shutil
import subprocess
import sys
import textwrap

import pytest

from hover_afsmc.testing.workspace import ROOT

pytestmark = pytest.mark.slow

SAMPLES = '''
import subprocess

import pytest
import rclpy
from rclpy.context import Context


def test_unmarked_rclpy_init():
    rclpy.init(domain_id=77)
    rclpy.shutdown()


def test_unmarked_context():
    context = Context()
    context.init(domain_id=77)
    context.shutdown()


def test_unmarked_process():
    subprocess.run(['true'], check=True)


def test_unmarked_process_whose_refusal_is_caught():
    try:
        subprocess.run(['true'])
    except Exception:
        pass


@pytest.fixture
def started():
    return subprocess.run(['true'])


def test_unmarked_with_a_fixture_that_starts_one(started):
    pass


@pytest.mark.graph
def test_graph_context():
    context = Context()
    context.init(domain_id=77)
    context.shutdown()


@pytest.mark.slow
def test_slow_process():
    subprocess.run(['true'], check=True)


def test_unmarked_pure():
    assert sum(range(4)) == 6


@pytest.mark.slow
def test_realtime_loop_without_its_marker():
    subprocess.run(['true', '--ros-args', '-p', 'timing_mode:=realtime'], check=True)


@pytest.mark.slow
def test_realtime_loop_from_a_parameter_file(tmp_path):
    params = tmp_path / 'loop.yaml'
    params.write_text('/**:\\n  ros__parameters:\\n    timing_mode: realtime\\n')
    subprocess.run(['true', '--params-file', str(params)], check=True)


@pytest.mark.slow
@pytest.mark.realtime
def test_realtime_loop_marked():
    subprocess.run(['true', '--mode', 'realtime'], check=True)


@pytest.mark.slow
def test_lockstep_loop_with_a_priority():
    subprocess.run(['true', 'mode:=lockstep', 'realtime_priority:=0'], check=True)
'''


def test_unmarked_tests_that_start_a_process_or_a_context_fail(tmp_path):
    shutil.copy(ROOT / 'test' / 'conftest.py', tmp_path / 'conftest.py')
    (tmp_path / 'test_samples.py').write_text(textwrap.dedent(SAMPLES))
    r = subprocess.run([sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider',
                        '-rA', '-o', 'markers=graph\nslow\nclients\nrealtime', str(tmp_path)],
                       capture_output=True, text=True, cwd=tmp_path, timeout=120)
    outcome = {}
    for line in r.stdout.splitlines():
        for word in ('PASSED', 'FAILED', 'ERROR'):
            if line.startswith(word + ' '):
                outcome[line.split('::')[1].split()[0]] = word
    assert outcome == {
        'test_unmarked_rclpy_init': 'FAILED', 'test_unmarked_context': 'FAILED',
        'test_unmarked_process': 'FAILED',
        'test_unmarked_process_whose_refusal_is_caught': 'FAILED',
        'test_unmarked_with_a_fixture_that_starts_one': 'ERROR',
        'test_graph_context': 'PASSED', 'test_slow_process': 'PASSED',
        'test_unmarked_pure': 'PASSED', 'test_realtime_loop_without_its_marker': 'FAILED',
        'test_realtime_loop_from_a_parameter_file': 'FAILED',
        'test_realtime_loop_marked': 'PASSED',
        'test_lockstep_loop_with_a_priority': 'PASSED'}, r.stdout[-4000:]
    assert 'runs a realtime loop (true --ros-args -p timing_mode:=realtime)' in r.stdout
    assert 'creates an rclpy context' in r.stdout and 'starts a process (true)' in r.stdout
