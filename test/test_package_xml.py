"""package.xml: every dependency resolves with rosdep, and it declares what the code uses.

Checked against the rosdistro files of Jazzy (the released package names and every rosdep
key), kept beside this repository in ``../shared/data/rosdistro``; without them the checks
that need them skip.
"""

import ast
import functools
import importlib.metadata
import importlib.util
import pathlib
import re
import sys
import xml.etree.ElementTree as ET

import pytest
import yaml

from hover_afsmc.cli.campaign import NEEDS

ROOT = pathlib.Path(__file__).resolve().parents[1]
ROSDISTRO = ROOT.parent / 'shared' / 'data' / 'rosdistro'

#: Python modules the code imports that are not ROS packages, and their rosdep keys.
PYTHON_KEYS = {'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'yaml': 'python3-yaml',
               'matplotlib': 'python3-matplotlib', 'mcap': 'mcap-ros2-support',
               'mcap_ros2': 'mcap-ros2-support', 'rosbags': 'python3-rosbags-pip',
               'zstandard': 'mcap-ros2-support', 'lz4': 'mcap-ros2-support',
               'pytest': 'python3-pytest', 'hypothesis': 'python3-hypothesis',
               'flake8': 'python3-flake8', 'flake8_quotes': 'python3-flake8-quotes',
               'pydocstyle': 'pydocstyle', 'mypy': 'python3-mypy', 'numba': 'python3-numba',
               'psutil': 'python3-psutil'}
#: Python modules that have no rosdep key (none in rosdistro's rosdep files, not even a pip
#: one, as python3-rosbags-pip is), and their PyPI names: they cannot be declared in
#: package.xml; requirements/run.in or top.in pins them, package.xml says how to install them, and
#: only the modules in PIP_ONLY_USERS import them, so that the loop's nodes never need them.
PIP_ONLY = {'foxglove': 'foxglove-sdk',
            'dask': 'dask', 'distributed': 'distributed', 'pyarrow': 'pyarrow'}
PIP_ONLY_USERS = ('live/server.py', 'campaign/cluster.py', 'campaign/store.py',
                  'cli/campaign.py')
#: Modules of a ROS package under another name.
ROS_MODULES = {'rclpy': 'rclpy', 'launch_ros': 'launch_ros', 'launch': 'launch'}


def _deps():
    root = ET.parse(ROOT / 'package.xml').getroot()
    out = {}
    for tag in ('depend', 'exec_depend', 'build_depend', 'test_depend', 'buildtool_depend'):
        out[tag] = [e.text.strip() for e in root.findall(tag)]
    return root, out


def _load(text):
    """safe_load, by libyaml where PyYAML has it (ten times faster on these files)."""
    return yaml.load(text, Loader=getattr(yaml, 'CSafeLoader', yaml.SafeLoader))  # noqa: S506


@functools.lru_cache(maxsize=None)
def _jazzy():
    """Jazzy's released packages and rosdep keys (read once: the files are large)."""
    if not ROSDISTRO.is_dir():
        pytest.skip(f'no rosdistro data at {ROSDISTRO}')
    dist = _load((ROSDISTRO / 'jazzy_distribution.yaml').read_text())
    packages = set()
    for repo in dist['repositories'].values():
        release = repo.get('release') or {}
        packages.update(release.get('packages') or [])
        if not release.get('packages') and release:
            packages.add(next(k for k, v in dist['repositories'].items() if v is repo))
    keys = set()
    for name in ('rosdep_base.yaml', 'rosdep_python.yaml'):
        keys.update(_load((ROSDISTRO / name).read_text()))
    return frozenset(packages), frozenset(keys)


#: The package's test support (the tests' helpers): what it imports is declared as the
#: tests' imports are, pytest among them; nothing of the loop imports it.
TESTING = ROOT / 'hover_afsmc' / 'testing'


def _imports(paths, without=()):
    """Top-level modules imported by the Python files under ``paths`` (not ``without``)."""
    mods = set()
    for base in paths:
        files = [base] if base.is_file() else sorted(base.rglob('*.py'))
        for f in files:
            if any(f.is_relative_to(w) for w in without):
                continue
            tree = ast.parse(f.read_text())
            for node in ast.walk(tree):
                if isinstance(node, ast.Import):
                    mods.update(a.name.split('.')[0] for a in node.names)
                elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
                    mods.add(node.module.split('.')[0])
    return mods


def _third_party(mods, packages):
    local = {'hover_afsmc', 'graph_bench', 'load'}
    stdlib = set(sys.stdlib_module_names)
    return {m for m in mods if m not in local and m not in stdlib and m not in PIP_ONLY}


def test_every_dependency_is_a_jazzy_package_or_a_rosdep_key():
    packages, keys = _jazzy()
    _, deps = _deps()
    unknown = [d for tag in deps.values() for d in tag if d not in packages and d not in keys]
    assert not unknown, f'not released into Jazzy and no rosdep key: {unknown}'


def _declared_for(mod, packages):
    """The package.xml name a module needs, or None if it is not a dependency at all."""
    if mod in PYTHON_KEYS:
        return PYTHON_KEYS[mod]
    if mod in ROS_MODULES:
        return ROS_MODULES[mod]
    return mod if mod in packages else None


def test_what_the_package_imports_is_declared_as_a_run_dependency():
    packages, _ = _jazzy()
    _, deps = _deps()
    run = set(deps['exec_depend'] + deps['depend'])
    mods = _third_party(_imports([ROOT / 'hover_afsmc', ROOT / 'launch'], without=[TESTING]),
                        packages)
    mods -= set(PIP_ONLY)                # test_pip_only_modules_are_pinned_and_named
    loop = [p for p in (ROOT / 'hover_afsmc').rglob('*.py') if not p.is_relative_to(TESTING)]
    assert not [p for p in loop if 'hover_afsmc.testing' in p.read_text()]
    missing = {m: _declared_for(m, packages) for m in mods
               if _declared_for(m, packages) not in run}
    assert not missing, f'imported but not an exec_depend: {missing}'
    unknown = [m for m in mods if _declared_for(m, packages) is None]
    assert not unknown, f'imported, and neither a ROS package nor a known key: {unknown}'


def test_what_the_tests_import_is_declared():
    packages, _ = _jazzy()
    _, deps = _deps()
    declared = set(deps['exec_depend'] + deps['depend'] + deps['test_depend'])
    mods = _third_party(_imports([ROOT / 'test', TESTING]), packages)
    missing = {m: _declared_for(m, packages) for m in mods
               if _declared_for(m, packages) not in declared}
    assert not missing, f'imported by the tests but not declared: {missing}'
    # And the test dependencies are used: by an import, or as a program the tests run
    # (the ros2 clients, Node.js, and the lint tools test_lint.py runs as modules).
    runs = {'ros2cli', 'ros2run', 'ros2launch', 'ros2param', 'ros2service', 'ros2topic',
            'nodejs', 'npm', 'python3-flake8', 'python3-flake8-quotes', 'pydocstyle',
            'python3-mypy'}
    used = {_declared_for(m, packages) for m in mods} | runs
    assert not [d for d in deps['test_depend'] if d not in used]


def test_pip_only_modules_are_pinned_and_named():
    packages, keys = _jazzy()
    pinned = ''.join((ROOT / 'requirements' / f).read_text() for f in ('run.in', 'top.in'))
    xml = (ROOT / 'package.xml').read_text()
    installs = ' '.join(re.findall(r'pip install ([^.(]+)', xml)).split()
    for module, name in PIP_ONLY.items():
        assert name not in keys and f'python3-{name}' not in keys, \
            f'{name} has a rosdep key now: declare it in package.xml instead'
        assert re.search(rf'^{re.escape(name)}==\S+', pinned, re.M), f'{name} is not pinned'
        assert any(i.split('==')[0] == name for i in installs), \
            f'package.xml does not say how to install {name}'


def test_license_changelog_and_version_agree():
    root, _ = _deps()
    from hover_afsmc import __version__
    assert root.findtext('version') == __version__
    assert root.findtext('license') == 'Apache-2.0'
    assert 'Apache License' in (ROOT / 'LICENSE').read_text()[:200]
    log = (ROOT / 'CHANGELOG.rst').read_text()
    assert re.search(rf'^{re.escape(__version__)} \(\d{{4}}-\d\d-\d\d\)\n-+$', log, re.M), \
        'CHANGELOG.rst lacks a section for the version, in the ROS format'


def test_the_modules_without_a_rosdep_key_are_pinned_and_kept_to_their_users():
    packages, keys = _jazzy()
    lock = (ROOT / 'requirements' / 'lock.txt').read_text().lower().splitlines()
    for mod, dist in PIP_ONLY.items():
        assert not any(k in keys for k in (f'python3-{dist}', f'python3-{dist}-pip', dist)), \
            f'{dist} has a rosdep key now: declare it in package.xml'
        assert any(line.startswith(f'{dist}==') for line in lock), f'{dist} is not pinned'
    pkg = ROOT / 'hover_afsmc'
    users = {str(p.relative_to(pkg)) for p in pkg.rglob('*.py')
             if _imports([p]) & set(PIP_ONLY)}
    assert users <= set(PIP_ONLY_USERS), users - set(PIP_ONLY_USERS)


def _canonical(name):
    """PEP 503's name of a distribution."""
    return re.sub(r'[-_.]+', '-', name).lower()


def _closure():
    spec = importlib.util.spec_from_file_location('closure', ROOT / 'requirements' / 'closure.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_make_demo_installs_the_tree_the_package_imports_at_the_locks_pins():
    closure, req = _closure(), ROOT / 'requirements'
    assert (req / 'run.txt').read_text() == closure.run_txt(), \
        'requirements/run.txt is stale: python requirements/closure.py > requirements/run.txt'
    lock, run = closure.pins(req / 'lock.txt'), closure.pins(req / 'run.txt')
    assert '-r run.in' in (req / 'top.in').read_text().splitlines()
    for r in closure.direct(req / 'run.in'):
        name = _canonical(r.name)
        assert r.specifier.contains(lock[name].split('==')[1]), (str(r), lock[name])
    assert set(run) <= set(lock) and all(run[n] == lock[n] for n in run)
    # Every module the package imports (but the campaign tool's) comes with run.txt, where
    # the lock installs it at all (launch and launch_ros come with the ros2 clients).
    providers = importlib.metadata.packages_distributions()
    mods = {m for m in _imports([ROOT / 'hover_afsmc'], without=[TESTING])
            if m not in sys.stdlib_module_names and m != 'hover_afsmc'}
    # numba: imported by name (kernels.py); the campaign tool's own needs: make setup's.
    mods = (mods | {'numba'}) - set(NEEDS['run']) - set(NEEDS['report'])
    pinned = {m: {_canonical(d) for d in providers.get(m, ())} & set(lock) for m in mods}
    assert not [m for m, d in pinned.items() if d and not d & set(run)], pinned
    assert pinned['numba'] and pinned['foxglove'], pinned
