"""launch/hover.launch.py: imports, and names only executables and files that exist.

``launch`` and ``launch_ros`` are not on PyPI, so they are replaced here by recording
stand-ins; on a Jazzy install ``ros2 launch`` runs the real thing.
"""

import importlib.util
import os
import pathlib
import sys
import types

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


class _Recorder:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


@pytest.fixture
def launch_module(monkeypatch):
    mods = {}
    for name in ('launch', 'launch.actions', 'launch.substitutions', 'launch_ros',
                 'launch_ros.actions'):
        mods[name] = types.ModuleType(name)
        monkeypatch.setitem(sys.modules, name, mods[name])
    mods['launch'].LaunchDescription = _Recorder
    for n in ('DeclareLaunchArgument', 'OpaqueFunction'):
        setattr(mods['launch.actions'], n, type(n, (_Recorder,), {}))
    mods['launch.substitutions'].LaunchConfiguration = type('LaunchConfiguration',
                                                            (_Recorder,), {})
    mods['launch_ros.actions'].Node = type('Node', (_Recorder,), {})
    spec = importlib.util.spec_from_file_location('hover_launch',
                                                  ROOT / 'launch' / 'hover.launch.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _console_scripts():
    text = (ROOT / 'setup.py').read_text()
    start = text.index('EXECUTABLES = {')
    ns = {}
    exec(text[start:text.index('}', start) + 1], ns)   # noqa: S102 - our own file
    return set(ns['EXECUTABLES'])


def test_description_declares_every_argument_with_a_description(launch_module):
    desc = launch_module.generate_launch_description()
    entities = desc.args[0]
    args = [e for e in entities if type(e).__name__ == 'DeclareLaunchArgument']
    assert {a.args[0] for a in args} == {'controller', 'scenario', 'mode'}
    assert all(a.kwargs['description'] for a in args)


@pytest.mark.parametrize('controller', ['afsmc', 'lqr', 'both'])
@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_every_named_executable_and_file_exists(launch_module, controller, mode):
    nodes = launch_module.nodes_for(controller, 'loe_u2', mode)
    scripts = _console_scripts()
    assert len(nodes) == (6 if controller == 'both' else 3)
    for n in nodes:
        assert n.kwargs['package'] == 'hover_afsmc'
        assert n.kwargs['executable'] in scripts
        for p in n.kwargs['parameters']:
            if isinstance(p, str):
                assert os.path.isfile(p), p
            else:
                assert p['scenario'] == 'loe_u2' and p['timing_mode'] == mode
    namespaces = {n.kwargs['namespace'] for n in nodes}
    assert namespaces == ({'/afsmc', '/lqr'} if controller == 'both' else {f'/{controller}'})
