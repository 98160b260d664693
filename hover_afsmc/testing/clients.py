"""The pytest side of the real clients: skips where a client is absent, README commands.

The workspace, the shell and the process helpers are :mod:`hover_afsmc.testing.workspace`
(the benchmarks use them too).  A test that needs ``ros2`` or ``node`` skips, saying why,
only where it is absent.
"""

import json
import re
import shlex
import shutil
import socket
import subprocess

import pytest

from hover_afsmc.recording.bag import bag_topics
from hover_afsmc.testing.workspace import colcon_path, ROOT, ros2_path

FOXGLOVE = ROOT / 'test' / 'foxglove'


def require_ros2():
    """Skip unless the ros2 CLI and colcon are installed."""
    if ros2_path() is None:
        pytest.skip('the ros2 command-line client is not installed (Jazzy ros2cli; here: '
                    'make setup installs it where the shared client tarballs exist)')
    if colcon_path() is None:
        pytest.skip('colcon is not installed')


def require_node():
    """Skip unless Node.js and Foxglove's decoders (npm ci in test/foxglove) are there."""
    if shutil.which('node') is None:
        pytest.skip('Node.js is not installed (Foxglove decoders run on it)')
    if not (FOXGLOVE / 'node_modules' / '@mcap' / 'core').is_dir():
        pytest.skip("Foxglove's decoders are not installed (npm ci --prefix test/foxglove)")


def require_live_client():
    """Skip unless Node.js and Foxglove's WebSocket client (npm ci in test/foxglove) are there."""
    if shutil.which('node') is None:
        pytest.skip("Node.js is not installed (Foxglove's WebSocket client runs on it)")
    for module in ('@foxglove/ws-protocol', 'ws', '@foxglove/rosmsg2-serialization'):
        if not (FOXGLOVE / 'node_modules' / module).is_dir():
            pytest.skip(f"Foxglove's client is not installed ({module}: npm ci --prefix "
                        'test/foxglove)')


def free_port():
    """Return a TCP port of 127.0.0.1 that nothing listens on now."""
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def readme_commands(prefixes, readme=ROOT / 'README.md'):
    """Return the commands of the README's ``sh`` blocks that start with ``prefixes``.

    A command continues over lines that end with a backslash or leave a quote open, as
    a shell reads it.
    """
    commands = []
    for block in re.findall(r'```sh\n(.*?)```', readme.read_text(), flags=re.S):
        pending = ''
        for line in block.splitlines():
            if not pending and (not line.strip() or line.lstrip().startswith('#')):
                continue
            pending = f'{pending}\n{line}' if pending else line
            if pending.endswith('\\'):
                continue
            joined = pending.replace('\\\n', ' ')
            try:
                words = shlex.split(joined, comments=True)
            except ValueError:           # an open quote: the command goes on
                continue
            pending = ''
            text = shlex.join(words)
            if text.startswith(tuple(prefixes)):
                commands.append(text)
    return commands


def foxglove(paths):
    """Decode every message of every bag with Foxglove's readers; {file: {topic: count}}."""
    require_node()
    r = subprocess.run(['node', str(FOXGLOVE / 'decode.mjs'), *map(str, paths)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    out = {}
    for line in r.stdout.splitlines():
        doc = json.loads(line)
        out[doc['file']] = {t: v['count'] for t, v in doc['topics'].items()}
    return out


def assert_foxglove_reads_all(bags):
    """Foxglove's decoders read every message of every topic of each bag, as ours count."""
    decoded = foxglove(bags)
    assert len(decoded) == len(bags)
    for bag in bags:
        ours = {t: n for t, (_, n) in bag_topics(bag).items()}
        theirs = next(v for k, v in decoded.items() if k.startswith(str(bag)))
        assert theirs == ours, (bag, theirs, ours)
