"""Start the planned nodes as separate processes, watch them, and always stop them.

No rclpy here: the processes are ordinary children.  ``stop()`` sends SIGINT (the nodes
shut down cleanly), then SIGTERM, then SIGKILL, and waits for each by its own PID.
"""

import os
import pathlib
import signal
import subprocess
import sys
import time


def ros_env(domain_id=None, base=None):
    """Build the environment for ROS children: localhost discovery, a domain, the ament prefix."""
    env = dict(os.environ if base is None else base)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    prefixes = [p for p in env.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    if sys.prefix not in prefixes:
        prefixes.append(sys.prefix)
    env['AMENT_PREFIX_PATH'] = os.pathsep.join(prefixes)
    env.setdefault('PYTHONUNBUFFERED', '1')
    env.setdefault('RCUTILS_COLORIZED_OUTPUT', '0')
    return env


class Graph:
    """A set of node processes started from :class:`NodeSpec` s.

    Use as a context manager: every child is stopped on exit, even after an exception.
    Each child's stdout and stderr go to ``log_dir/<namespace>_<name>.log``.
    """

    def __init__(self, specs, log_dir, env=None):
        self.specs = list(specs)
        self.log_dir = pathlib.Path(log_dir)
        self.env = env if env is not None else ros_env()
        self.procs = {}
        self._logs = {}

    def start(self, spec=None):
        """Start every planned node (or one spec); returns self."""
        self.log_dir.mkdir(parents=True, exist_ok=True)
        for s in ([spec] if spec is not None else self.specs):
            log = open(self.log_dir / f'{s.key.replace("/", "_")}.log', 'ab')
            self._logs[s.key] = log
            self.procs[s.key] = subprocess.Popen(s.command(), stdout=log,
                                                 stderr=subprocess.STDOUT, env=self.env,
                                                 start_new_session=True)
        return self

    def __enter__(self):
        """Start the graph."""
        return self.start()

    def __exit__(self, *exc):
        """Stop the graph whatever happened."""
        self.stop()

    def poll(self):
        """Return the exit codes by key (None while running)."""
        return {k: p.poll() for k, p in self.procs.items()}

    def wait(self, keys, timeout, progress=None):
        """Wait until every process in ``keys`` has exited; False on timeout."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            codes = self.poll()
            if all(codes[k] is not None for k in keys):
                return True
            if progress:
                progress()
            time.sleep(0.05)
        return False

    def signal(self, key, sig):
        """Send ``sig`` to one child."""
        p = self.procs[key]
        if p.poll() is None:
            p.send_signal(sig)

    def stop_one(self, key, timeout=5.0, interrupted=False):
        """Stop one child: SIGINT, then SIGTERM, then SIGKILL; returns its exit code.

        ``interrupted``: SIGINT was sent already; a second one would interrupt the
        child's own clean shutdown (a recorder finishing its bag), so it is not repeated.
        """
        p = self.procs[key]
        steps = ((None if interrupted else signal.SIGINT, timeout), (signal.SIGTERM, 3.0),
                 (signal.SIGKILL, 2.0))
        for sig, wait in steps:
            if p.poll() is not None:
                break
            if sig is not None:
                try:
                    p.send_signal(sig)
                except ProcessLookupError:
                    break
            try:
                p.wait(wait)
            except subprocess.TimeoutExpired:
                continue
        code = p.wait()
        log = self._logs.pop(key, None)
        if log:
            log.close()
        return code

    def stop(self, keys=None, timeout=5.0):
        """Stop children (all by default), in reverse start order; returns their codes."""
        order = [k for k in reversed(list(self.procs)) if keys is None or k in keys]
        for k in order:
            if self.procs[k].poll() is None:
                try:
                    self.procs[k].send_signal(signal.SIGINT)
                except ProcessLookupError:
                    pass
        return {k: self.stop_one(k, timeout, interrupted=True) for k in order}

    def log_text(self, key):
        """Return the log of one child so far."""
        path = self.log_dir / f'{key.replace("/", "_")}.log'
        return path.read_text(errors='replace') if path.exists() else ''
