"""Shared fixtures of the test suite, and the guard that keeps the pure tier pure.

The pure tier (``make test-fast``) is every test without one of :data:`TIER_MARKERS`.  A
test that creates an rclpy context or starts a process must carry one of them: during
the setup and the call of an unmarked test, creating a context or a process fails that
test, naming what it started.
"""

import multiprocessing.process
import os
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

#: The markers of the tiers beyond the pure one (setup.cfg says what each is for).
TIER_MARKERS = ('graph', 'clients', 'slow')


class UnmarkedTierError(RuntimeError):
    """An unmarked (pure tier) test created an rclpy context or started a process."""


#: Library code that may start a process under any test: matplotlib lists the system's
#: fonts once (``fc-list``) to build its font cache, on a machine without that cache.
EXEMPT_CALLERS = (os.path.join('matplotlib', 'font_manager.py'),)
_MACHINERY = (__file__, subprocess.__file__, os.__file__, multiprocessing.process.__file__)


def _caller():
    """Return the file that asked: the first frame outside this guard and the stdlib."""
    frame = sys._getframe(2)
    while frame is not None and frame.f_code.co_filename in _MACHINERY:
        frame = frame.f_back
    return frame.f_code.co_filename if frame is not None else ''


class _Guard:
    """What the unmarked test running now has started (None: no unmarked test runs)."""

    item = None
    started = {}

    @classmethod
    def refuse(cls, what):
        if cls.item is None or _caller().endswith(EXEMPT_CALLERS):
            return
        # Kept as well as raised: the code under test may catch the exception.
        cls.started.setdefault(cls.item.nodeid, what)
        raise UnmarkedTierError(f'{what}, but the test carries none of the markers '
                                f'{", ".join(TIER_MARKERS)}')


def _wrap(owner, name, what):
    original = getattr(owner, name)

    def guarded(*args, **kwargs):
        _Guard.refuse(what(*args, **kwargs))
        return original(*args, **kwargs)

    guarded.__wrapped__ = original
    setattr(owner, name, guarded)


def _command(args):
    return ' '.join(map(str, args)) if isinstance(args, (list, tuple)) else str(args)


def pytest_configure(config):
    """Guard every way a test starts a process or an rclpy context."""
    _wrap(subprocess.Popen, '__init__',
          lambda self, args, *a, **k: f'starts a process ({_command(args)[:120]})')
    for name in ('fork', 'forkpty', 'posix_spawn', 'posix_spawnp', 'system'):
        if hasattr(os, name):
            _wrap(os, name, lambda *a, _name=name, **k: f'starts a process (os.{_name})')
    _wrap(multiprocessing.process.BaseProcess, 'start',
          lambda self: f'starts a process (multiprocessing: {self.name})')
    try:
        from rclpy.context import Context
    except ImportError:             # no rclpy: no test can create a context either
        return
    # rclpy.init() initializes the default context through Context.init as well.
    _wrap(Context, 'init', lambda *a, **k: 'creates an rclpy context')


def _unmarked(item):
    return not any(item.get_closest_marker(m) for m in TIER_MARKERS)


def _under_guard(item):
    """Run a phase of ``item`` (its setup, its call) under the guard if it is unmarked."""
    _Guard.item = item if _unmarked(item) else None
    try:
        yield
    finally:
        _Guard.item = None


pytest_runtest_setup = pytest.hookimpl(hookwrapper=True)(_under_guard)
pytest_runtest_call = pytest.hookimpl(hookwrapper=True)(_under_guard)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """Fail an unmarked test that started something, even if it caught the refusal."""
    outcome = yield
    report = outcome.get_result()
    what = _Guard.started.get(item.nodeid)
    if what and call.when in ('setup', 'call') and not report.failed:
        report.outcome = 'failed'
        report.longrepr = (f'{item.nodeid} {what}: mark it {" or ".join(TIER_MARKERS)} '
                           '(setup.cfg), so that make test-fast stays free of them')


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
