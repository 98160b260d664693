"""Shared fixtures of the test suite."""

import pathlib
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


@pytest.fixture(scope='session')
def root():
    """Return the repository root."""
    return ROOT


@pytest.fixture(scope='session')
def scenarios():
    """Load the paper's four scenarios once."""
    from hover_afsmc.core.runconfig import load_scenario
    return {n: load_scenario(n) for n in ('normal', 'loe_u2', 'lip_u2', 'loe_u1')}


@pytest.fixture(scope='session')
def healthy_runs(scenarios):
    """Simulate the healthy scenario once per controller."""
    from hover_afsmc.core.simulator import simulate
    return {c: simulate(scenarios['normal'], c) for c in ('afsmc', 'lqr')}
