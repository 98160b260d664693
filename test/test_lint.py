"""Ament-style lint: flake8 (99 columns, single quotes), pep257 docstrings, and mypy."""

import pathlib
import subprocess
import sys

import pytest

pytestmark = pytest.mark.slow

ROOT = pathlib.Path(__file__).resolve().parents[1]
TARGETS = [str(ROOT / p) for p in ('hover_afsmc', 'test', 'bench', 'launch', 'examples',
                                   'setup.py') if (ROOT / p).exists()]


def _tool(module):
    try:
        __import__(module)
    except ImportError:
        pytest.skip(f'{module} is not installed')


def test_flake8():
    _tool('flake8')
    _tool('flake8_quotes')
    r = subprocess.run([sys.executable, '-m', 'flake8', '--config', str(ROOT / 'setup.cfg'),
                        *TARGETS], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr


def test_pep257():
    _tool('pydocstyle')
    r = subprocess.run([sys.executable, '-m', 'pydocstyle', '--config',
                        str(ROOT / 'setup.cfg'), *TARGETS], capture_output=True, text=True,
                       cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr


def test_mypy():
    _tool('mypy')
    r = subprocess.run([sys.executable, '-m', 'mypy', '--config-file', str(ROOT / 'setup.cfg')],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
