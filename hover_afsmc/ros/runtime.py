"""The Jazzy ``main()`` idiom of every hover_afsmc executable: init, build, spin, stop.

Signals are the process's own: SIGINT and SIGTERM only ask the nodes to stop, and the
spin loop returns; then each node's ``on_shutdown`` runs, the nodes are destroyed and the
context is shut down.  No callback ever runs on a shut-down context, so a Ctrl-C never
ends in a publish on an invalid context (rclpy's own handlers shut the context down
while a timer may still be due).
"""

import enum
import gc
import os
import signal
import sys
from typing import Callable, List, Optional, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from hover_afsmc.core.config import ConfigError, config_dir
from hover_afsmc.ros.executor import LoopExecutor
from hover_afsmc.ros.parameters import StartupError
from hover_afsmc.ros.scheduling import apply_priority


class NodeExit(enum.IntEnum):
    """Exit codes of the node executables."""

    OK = 0
    ERROR = 1
    BAD_PARAMETER = 2
    DIVERGED = 3


#: Executors a node can spin in: this package's LoopExecutor (lockstep and the recorder: it
#: delivers the message info, and is the fastest in lockstep, docs/design.md), rclpy's
#: EventsExecutor (the realtime loop nodes: its timers kept the 1 ms tick fresher) and
#: SingleThreadedExecutor (for comparison).  A node says which it wants
#: (``executor_kind``); ``$HOVER_EXECUTOR`` overrides that for the loop nodes.
EXECUTORS = ('events', 'loop', 'single')


class Runtime:
    """What the nodes of one process share: the stop request and the exit code.

    A node calls :meth:`stop` (with an exit code) when its work is done; a signal calls
    it too.  The spin loop then returns at once.
    """

    def __init__(self):
        self.stopped = Future()
        self.exit_code = NodeExit.OK
        self.signalled = False

    def stop(self, code: int = NodeExit.OK) -> None:
        """Ask the process to stop, keeping the worst exit code asked for."""
        self.exit_code = max(self.exit_code, NodeExit(code))
        if not self.stopped.done():
            self.stopped.set_result(True)


#: The runtime of this process; nodes find it here (one per process).
RUNTIME = Runtime()


def executor_for_mode(mode: str) -> str:
    """Return the executor a loop node asks for in timing ``mode`` (see EXECUTORS)."""
    return 'events' if mode == 'realtime' else 'loop'


def make_executor(kind: Optional[str] = None, min_period: float = 0.0):
    """Return the executor ``kind`` (default ``loop``).

    ``min_period`` (s) batches the wake-ups of the loop executor (see LoopExecutor).
    """
    kind = kind or 'loop'
    if kind not in EXECUTORS:
        raise StartupError(f'HOVER_EXECUTOR must be one of {EXECUTORS}, got {kind!r}')
    if kind == 'single':
        return SingleThreadedExecutor()
    if kind == 'loop':
        return LoopExecutor(min_period=min_period)
    return EventsExecutor()


def spin(executor, runtime: Runtime, hooks: Sequence[Callable[[], None]] = ()) -> None:
    """Spin until the runtime is stopped or the context goes down.

    ``hooks`` are called between spins (every 0.1 s at most): a recorder draining its
    readers after a signal stops the runtime from there.
    """
    while rclpy.ok() and not runtime.stopped.done():
        try:
            executor.spin_until_future_complete(runtime.stopped, timeout_sec=0.1)
        except (KeyboardInterrupt, ExternalShutdownException):
            break
        except RuntimeError:
            # A message taken as the context went down could not be handed to Python.
            if rclpy.ok():
                raise
            break
        for hook in hooks:
            hook()


def _install_signal_handlers(runtime: Runtime, nodes) -> None:
    def handler(signum, frame):
        runtime.signalled = True
        for node in nodes:
            on_signal = getattr(node, 'on_signal', None)
            if on_signal is not None and on_signal():
                return                 # the node stops by itself once it has drained
        runtime.stop()
    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)


#: Environment variables naming a Fast DDS profile file (Fast DDS 2 and 3 spellings).
DDS_PROFILE_VARS = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')


def use_package_dds_profile(environ=os.environ) -> Optional[str]:
    """Point Fast DDS at the package's ``config/fastdds.xml``, unless a profile is set.

    Only for Fast DDS (the Jazzy default) and only where the user names no profile file
    of their own; return the file used, or None.  Its 100 ms heartbeat bounds the wait of
    a plant ending a run for its readers' acknowledgments (3 s by default).
    """
    rmw = environ.get('RMW_IMPLEMENTATION', '')
    if any(environ.get(v) for v in DDS_PROFILE_VARS) or (rmw and 'fastrtps' not in rmw):
        return None
    try:
        path = config_dir() / 'fastdds.xml'
    except ConfigError:
        return None
    if not path.is_file():
        return None
    environ[DDS_PROFILE_VARS[0]] = str(path)
    return str(path)


def run_nodes(factories: List[Callable[[], object]], args=None,
              executor: Optional[Callable[[object], str]] = None) -> int:
    """Init, build every node (one process, one executor), spin, shut down; exit code.

    A :class:`StartupError` is printed as one line and gives exit code 2.  A node stops
    the process with ``RUNTIME.stop(code)``.  ``node.on_signal()`` returning True defers
    the stop to the node (it calls ``RUNTIME.stop`` when done); ``node.stop_hook()`` is
    polled between spins.  ``node.before_spin()`` and ``node.on_shutdown()`` run around
    the spin loop.
    """
    use_package_dds_profile()
    missing = missing_params_files(sys.argv if args is None else args)
    if missing:
        # rcl would end in a traceback; a user gets one line (a relative path is read from
        # the directory the node runs in).
        sys.stderr.write(f'[{_name(factories[0]) if factories else "node"}] cannot start: '
                         f'--params-file {missing}: no such file (from {os.getcwd()})\n')
        return int(NodeExit.BAD_PARAMETER)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    runtime = RUNTIME
    nodes: list = []
    current = factories[0] if factories else None
    try:
        try:
            for factory in factories:
                current = factory
                nodes.append(factory())
            # A process of nodes that all wait for batches wakes up once per batch.
            period = min(getattr(n, 'wake_period', 0.0) for n in nodes)
            ex = make_executor(executor(nodes[0]) if executor else _kind(nodes), period)
        except StartupError as exc:
            sys.stderr.write(f'[{_name(current)}] cannot start: {exc}\n')
            return int(NodeExit.BAD_PARAMETER)
        _install_signal_handlers(runtime, nodes)
        for node in nodes:
            ex.add_node(node)
        priority = max(getattr(n, 'realtime_priority', 0) for n in nodes)
        apply_priority(priority, nodes[0].get_logger())
        # Everything built so far lives for the whole run: keep the cyclic collector
        # from rescanning it (it stalled the 1 kHz loop for milliseconds).
        gc.collect()
        gc.freeze()
        for node in nodes:
            hook = getattr(node, 'before_spin', None)
            if hook is not None:
                hook()
        hooks = [h for h in (getattr(n, 'stop_hook', None) for n in nodes) if h is not None]
        spin(ex, runtime, hooks)
        return int(runtime.exit_code)
    finally:
        # A second signal must not cut the shutdown short (a recorder finishing its bag).
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        for node in reversed(nodes):
            shutdown = getattr(node, 'on_shutdown', None)
            if shutdown is not None:
                shutdown()
            node.destroy_node()
        rclpy.try_shutdown()


def missing_params_files(argv: Sequence[str]) -> Optional[str]:
    """Return the first ``--params-file`` of the ROS arguments that does not exist, or None."""
    args = list(argv)
    ros = False
    for i, a in enumerate(args):
        if a == '--ros-args':
            ros = True
        elif a == '--':
            ros = False
        elif ros and a == '--params-file' and i + 1 < len(args):
            if not os.path.isfile(args[i + 1]):
                return args[i + 1]
    return None


def _kind(nodes) -> str:
    """Choose the executor of these nodes.

    The loop executor where one needs the message info (a recorder), else
    ``$HOVER_EXECUTOR``, else what the nodes ask for (``executor_kind``).
    """
    if any(getattr(n, 'needs_info', False) for n in nodes):
        return 'loop'
    kinds = {getattr(n, 'executor_kind', None) for n in nodes} - {None}
    return os.environ.get('HOVER_EXECUTOR') or (kinds.pop() if len(kinds) == 1 else 'loop')


def run_node(factory: Callable[[], object], args=None, executor=None) -> int:
    """Run one node; see :func:`run_nodes`."""
    return run_nodes([factory], args, executor)


def _name(factory) -> str:
    """Return the ROS name of the node a factory builds (its ``NODE_NAME``, formatted)."""
    func = getattr(factory, 'func', factory)
    name = getattr(func, 'NODE_NAME', None) or getattr(func, '__name__', 'node')
    return name.format(*getattr(factory, 'args', ()))
