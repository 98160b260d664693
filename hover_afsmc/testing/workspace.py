"""The real clients a user types: a colcon workspace, ``ros2`` in a bash that sourced it.

Every command runs as ``bash -c 'source install/setup.bash && <command>'`` in a fresh
working directory, with its own ROS_DOMAIN_ID and localhost-only discovery, exactly as a
user would type it after ``colcon build``.
"""

import os
import pathlib
import re
import shlex
import shutil
import signal
import subprocess
import sys
import time

#: The source tree this module belongs to (a workspace is built from a copy of it).
ROOT = pathlib.Path(__file__).resolve().parents[2]
SKIP = {'.venv', 'build', 'install', 'log', 'runs', '.git', '__pycache__', 'node_modules'}


def ros2_path():
    """Return the ``ros2`` executable beside this Python, or on PATH, or None."""
    here = pathlib.Path(sys.executable).parent / 'ros2'
    return str(here) if here.exists() else shutil.which('ros2')


def colcon_path():
    """Return the ``colcon`` executable beside this Python, or on PATH, or None."""
    here = pathlib.Path(sys.executable).parent / 'colcon'
    return str(here) if here.exists() else shutil.which('colcon')


def build_workspace(tmp):
    """Copy the package into ``tmp/src`` and ``colcon build`` it; return the workspace."""
    ws = pathlib.Path(tmp)
    shutil.copytree(ROOT, ws / 'src' / 'hover_afsmc',
                    ignore=lambda d, names: [n for n in names if n in SKIP
                                             or n.endswith('.egg-info')])
    r = subprocess.run([colcon_path(), 'build', '--event-handlers', 'console_direct-'],
                       cwd=ws, capture_output=True, text=True, timeout=300,
                       env=dict(os.environ, PYTHONDONTWRITEBYTECODE='1'))
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    return ws


class Shell:
    """Run commands in bash after ``source install/setup.bash`` of a workspace."""

    #: Every shell made, so that their ros2 daemons can be stopped at the end.
    made: list = []

    def __init__(self, workspace, cwd, domain_id):
        self.workspace = pathlib.Path(workspace)
        self.cwd = pathlib.Path(cwd)
        self.cwd.mkdir(parents=True, exist_ok=True)
        bindir = str(pathlib.Path(sys.executable).parent)
        self.env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
                        ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1',
                        RCUTILS_COLORIZED_OUTPUT='0',
                        PATH=bindir + os.pathsep + os.environ.get('PATH', ''))
        # The venv of the Jazzy wheels plays /opt/ros/jazzy here: its prefix is the
        # underlay that install/setup.bash extends.
        self.env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
        Shell.made.append(self)

    def stop_daemon(self):
        """Stop the ros2 daemon the CLI started for this shell's domain."""
        self.run('ros2 daemon stop', timeout=30)

    def _script(self, command):
        return f'source {shlex.quote(str(self.workspace / "install" / "setup.bash"))} && ' \
               f'{command}'

    def run(self, command, timeout=120):
        """Run ``command`` to its end; return the CompletedProcess (text)."""
        return subprocess.run(['bash', '-c', self._script(command)], cwd=self.cwd,
                              env=self.env, capture_output=True, text=True, timeout=timeout)

    def run_on_node(self, command, attempts=5, timeout=45):
        """Run a ``ros2`` command that names a node; again while it is not found or unanswered.

        The CLI's graph can lag a node that ``ros2 node list`` already showed (its daemon
        restarting, a busy machine), and a service's answer to a new client can be lost in
        the middleware, which the CLI waits for without end (docs/realtime.md): a user
        retries both.
        """
        for attempt in range(attempts):
            try:
                r = self.run(command, timeout)
            except subprocess.TimeoutExpired:
                if attempt == attempts - 1:
                    raise
                continue
            if 'Node not found' not in r.stderr:
                break
            time.sleep(1.0)
        return r

    def wait_for_nodes(self, names, timeout=60):
        """Wait until ``ros2 node list`` shows every node of ``names``, as a user looks.

        The CLI learns the graph by discovery (through its daemon), which lags a node's
        own "started" log line, the more so on a busy machine.
        """
        names, listed = list(names), []
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            listed = self.run('ros2 node list', timeout=60).stdout.split()
            if all(n in listed for n in names):
                return
            time.sleep(0.5)
        raise AssertionError(f'ros2 node list shows {listed}, not all of {names}')

    def start(self, command, log):
        """Start ``command`` in its own process group (a terminal's foreground job)."""
        return subprocess.Popen(['bash', '-c', self._script(command)],
                                cwd=self.cwd, env=self.env, stdout=open(log, 'wb'),
                                stderr=subprocess.STDOUT, start_new_session=True)


def ctrl_c(proc, timeout=30):
    """Send SIGINT to a started command's process group, as Ctrl-C does; return its code."""
    try:
        os.killpg(proc.pid, signal.SIGINT)
    except ProcessLookupError:
        pass
    try:
        return proc.wait(timeout)
    finally:
        kill_group(proc)


def kill_group(proc):
    """SIGKILL whatever is left of a started command's process group."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait()


def group_alive(pgid):
    """Return the ids of the processes still alive in process group ``pgid``."""
    alive = []
    for pid in os.listdir('/proc'):
        if pid.isdigit():
            try:
                if os.getpgid(int(pid)) == pgid:
                    alive.append(int(pid))
            except (ProcessLookupError, PermissionError):
                pass
    return alive


def wait_for_text(path, needle, timeout):
    """Wait until the file at ``path`` contains ``needle`` (regex); True if it did."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if path.exists() and re.search(needle, path.read_text(errors='replace')):
            return True
        time.sleep(0.2)
    return False
