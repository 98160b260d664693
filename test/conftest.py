"""Shared fixtures of the test suite, and the guard that keeps the pure tier pure.

The pure tier (``make test-fast``) is every test without one of :data:`TIER_MARKERS`.  A
test that creates an rclpy context or starts a process must carry one of them: during
the setup and the call of an unmarked test, creating a context or a process fails that
test, naming what it started.
"""

import multiprocessing.process
import os
import pathlib
import re
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]

_WORKER = os.environ.get('PYTEST_XDIST_WORKER', '')
if _WORKER.startswith('gw'):
    # A test that takes the environment's domain keeps it apart from the other workers'
    # (fresh_domain's are 10..99).
    os.environ['ROS_DOMAIN_ID'] = str([100, 101, *range(10)][int(_WORKER[2:]) % 12])
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

#: The markers of the tiers beyond the pure one (setup.cfg says what each is for).
TIER_MARKERS = ('graph', 'clients', 'slow')

#: The marker of a test that runs a realtime loop.  Whether such a loop keeps up depends
#: on the machine, so ``make test`` runs these one at a time, after the others (which run
#: on every core); a test that starts a realtime loop without it fails.
REALTIME = 'realtime'
#: How a started process is told to run a realtime loop: on its command line, or in a
#: parameter file it is given.
_REALTIME_ASKED = re.compile(r'(?:timing_)?mode[\'"]?\s*(?::=|=|:|\s)\s*[\'"]?realtime\b')
_YAML_PATH = re.compile(r'[^\s\'"=:]+\.ya?ml')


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


class _RealtimeGuard:
    """The test running now if it lacks the realtime marker (None: it has it, or none runs)."""

    item = None
    started = {}


def _asks_realtime(text):
    """Tell whether a command line, or a parameter file it names, runs a realtime loop."""
    if _REALTIME_ASKED.search(text):
        return True
    for path in _YAML_PATH.findall(text):
        try:
            if _REALTIME_ASKED.search(pathlib.Path(path).read_text(errors='replace')):
                return True
        except OSError:
            continue
    return False


def _note_realtime(self, args, *a, **k):
    """Keep a realtime loop started by a test without the marker (its report fails)."""
    item = _RealtimeGuard.item
    if item is not None and item.nodeid not in _RealtimeGuard.started:
        text = _command(args)
        if _asks_realtime(text):
            _RealtimeGuard.started[item.nodeid] = text[:200]


def _wrap(owner, name, what, note=None):
    original = getattr(owner, name)

    def guarded(*args, **kwargs):
        if note is not None:
            note(*args, **kwargs)
        _Guard.refuse(what(*args, **kwargs))
        return original(*args, **kwargs)

    guarded.__wrapped__ = original
    setattr(owner, name, guarded)


def _command(args):
    return ' '.join(map(str, args)) if isinstance(args, (list, tuple)) else str(args)


def pytest_configure(config):
    """Guard every way a test starts a process or an rclpy context."""
    _wrap(subprocess.Popen, '__init__',
          lambda self, args, *a, **k: f'starts a process ({_command(args)[:120]})',
          note=_note_realtime)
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


#: The files that take longest (pytest --durations), run first: on several workers (make
#: test) the short files then fill in after them.  Only an order; a stale list costs time.
LONG_FIRST = ('test_real_clients.py', 'test_process_faults.py', 'test_recording.py',
              'test_graph_lockstep.py', 'test_campaign_dask.py',
              'test_controller_containment.py', 'test_your_controller.py')


def pytest_collection_modifyitems(session, config, items):
    """Start the longest files first; within a file the order is kept."""
    rank = {name: i for i, name in enumerate(LONG_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(LONG_FIRST)))


def _under_guard(item):
    """Run a phase of ``item`` (its setup, its call) under the guard if it is unmarked."""
    _Guard.item = item if _unmarked(item) else None
    _RealtimeGuard.item = None if item.get_closest_marker(REALTIME) else item
    try:
        yield
    finally:
        _Guard.item = _RealtimeGuard.item = None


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
    loop = _RealtimeGuard.started.get(item.nodeid)
    if loop and call.when in ('setup', 'call') and not report.failed:
        report.outcome = 'failed'
        report.longrepr = (f'{item.nodeid} runs a realtime loop ({loop}) but is not marked '
                           f'{REALTIME}: mark it (setup.cfg), so that make test runs it alone')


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
