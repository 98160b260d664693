"""What every hover_afsmc node shares: parameters from dataclasses, messages, main()."""

from dataclasses import fields
import enum
import gc
import os
import sys

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult

from hover_afsmc.core.config import ConfigError
from hover_afsmc.core.params import from_mapping, ParameterError, require_positive
from hover_afsmc.nodes.cdr import step_of_ns

AXIS_NAMES = ['roll', 'pitch', 'yaw']
ROTOR_NAMES = ['rotor_r', 'rotor_f', 'rotor_l', 'rotor_b']

#: Publishers of the loop's topics: RELIABLE, and a writer history of 1 s at 1 kHz.  A
#: reliable writer drops a sample that falls out of its history even when a reader has
#: not acknowledged it, so the depth is what lets a slower reader (the recorder) lag by up
#: to a second without losing anything.
PUB_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
#: Subscriptions inside the loop: RELIABLE (lockstep waits on every sample), short queue.
LOOP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


class NodeExit(enum.IntEnum):
    """Exit codes of the node executables."""

    OK = 0
    BAD_PARAMETER = 2
    DIVERGED = 3
    ERROR = 1


class StartupError(Exception):
    """A node cannot start; the message says why (a parameter, a file)."""


#: The nodes' timing modes (parameter ``timing_mode``); see plant_sim.
TIMING_MODES = ('lockstep', 'realtime')


def check_timing_mode(mode):
    """Return ``mode`` if it is a timing mode, else raise :class:`StartupError`."""
    if mode not in TIMING_MODES:
        raise StartupError(f"parameter 'timing_mode': must be one of {TIMING_MODES}, "
                           f'got {mode!r}')
    return mode


def node_dt(dt):
    """Validate a node's period ``dt`` (s); return (dt, dt in integer ns)."""
    try:
        dt = require_positive('dt', dt)
    except ParameterError as exc:
        raise StartupError(f'parameter {exc}') from None
    return dt, int(round(dt * 1e9))


def step_index(stamp, dt_ns):
    """Step k of a message stamp (builtin_interfaces/Time) for a period of dt_ns ns."""
    return step_of_ns(stamp.sec * 1_000_000_000 + stamp.nanosec, dt_ns)


def stamp_of_step(k, dt_ns, stamp):
    """Fill ``stamp`` (builtin_interfaces/Time) with the time of step k."""
    ns = k * dt_ns
    stamp.sec, stamp.nanosec = divmod(ns, 1_000_000_000)
    return stamp


def _ros_value(value):
    """Return the value to declare for a dataclass default (tuples become lists)."""
    return list(value) if isinstance(value, tuple) else value


def declare_dataclass(node, cls, read_only=(), skip=()):
    """Declare one ROS parameter per field of ``cls``, with the dataclass default.

    Returns the names declared.  A type mismatch in the parameter file raises
    :class:`StartupError` naming the parameter.
    """
    names = []
    for f in fields(cls):
        if f.name in skip:
            continue
        default = _ros_value(getattr(cls, f.name, None))
        desc = ParameterDescriptor(read_only=f.name in read_only,
                                   description=f'{cls.__name__}.{f.name}')
        declare(node, f.name, default, desc)
        names.append(f.name)
    return names


def declare(node, name, default, descriptor=None):
    """Declare one parameter; a bad override from the file becomes :class:`StartupError`."""
    try:
        node.declare_parameter(name, default, descriptor or ParameterDescriptor())
    except Exception as exc:   # noqa: B902 - rclpy raises several types here
        raise StartupError(f'parameter {name!r}: {exc}') from None


def values(node, names):
    """Return the current values of the named parameters as a dict of Python values."""
    out = {}
    for name in names:
        v = node.get_parameter(name).value
        out[name] = list(v) if isinstance(v, (list, tuple)) or hasattr(v, 'tolist') else v
    return out


def build_dataclass(cls, mapping, what):
    """``from_mapping`` with the error turned into :class:`StartupError`."""
    try:
        return from_mapping(cls, mapping, what)
    except ParameterError as exc:
        raise StartupError(str(exc)) from None


def validating_callback(node, check):
    """Make an on-set callback: ``check(changes)`` raises ParameterError to refuse them all."""
    def callback(params):
        changes = {p.name: (list(p.value) if isinstance(p.value, (list, tuple))
                            or hasattr(p.value, 'tolist') else p.value) for p in params}
        try:
            check(changes)
        except (ParameterError, ConfigError, StartupError, ValueError, TypeError) as exc:
            node.get_logger().warning(f'refused parameter change {sorted(changes)}: {exc}')
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)
    return callback


#: Executors a node can spin in, chosen by the environment variable HOVER_EXECUTOR.
EXECUTORS = ('events', 'single')


def make_executor(kind=None):
    """Return (executor, spin function) for ``kind`` (default ``$HOVER_EXECUTOR``, events).

    Both are driven by ``spin_once`` with a timeout, until the context is shut down or
    ``stop()`` (the spin function's second argument) is true.
    ``events``: rclpy's EventsExecutor (its ``spin()`` busy-waits in this build).
    Measured here it costs about 40 % less CPU than the SingleThreadedExecutor at 1 kHz
    (``bench/bench_realtime.py``).
    ``single``: the SingleThreadedExecutor.
    """
    kind = kind or os.environ.get('HOVER_EXECUTOR', 'events')
    if kind not in EXECUTORS:
        raise StartupError(f'HOVER_EXECUTOR must be one of {EXECUTORS}, got {kind!r}')

    def spin(ex, stop=lambda: False):
        while rclpy.ok() and not stop():
            try:
                ex.spin_once(timeout_sec=0.1)
            except RuntimeError:
                # Seen on SIGTERM: a message taken as the context went down could not be
                # handed to Python ('Unable to convert call argument').  The shutdown wins;
                # while the context is up, the error is real.
                if rclpy.ok():
                    raise

    if kind == 'single':
        return SingleThreadedExecutor(), spin
    from rclpy.experimental import EventsExecutor
    return EventsExecutor(), spin


#: The ROS parameter every loop node declares for its scheduling in realtime mode.
PRIORITY_PARAMETER = 'realtime_priority'


def declare_priority(node, mode):
    """Declare ``realtime_priority``; return the SCHED_FIFO priority to use (0: none).

    Only realtime mode uses it: the lockstep loop runs flat out, and a real-time class
    process that never sleeps would starve the rest of the machine.
    """
    declare(node, PRIORITY_PARAMETER, 0, ParameterDescriptor(
        read_only=True, description='SCHED_FIFO priority 1-99 of this process in realtime '
                                    'mode (every thread, DDS ones included); 0 = normal'))
    value = node.get_parameter(PRIORITY_PARAMETER).value
    if not isinstance(value, int) or not 0 <= value <= 99:
        raise StartupError(f"parameter '{PRIORITY_PARAMETER}': must be an integer 0-99, "
                           f'got {value!r}')
    return value if mode == 'realtime' else 0


def apply_priority(priority, logger):
    """Put every thread of this process in SCHED_FIFO at ``priority``; True if done.

    Threads created later (by the DDS layer) inherit the policy from the thread that
    creates them.  Without the privilege (``ulimit -r``, ``rtprio`` in limits.conf, or
    CAP_SYS_NICE) the process keeps normal scheduling and one warning says so.
    """
    if priority <= 0:
        return False
    try:
        param = os.sched_param(priority)
        tids = [int(t) for t in os.listdir('/proc/self/task')]
        for tid in tids:
            os.sched_setscheduler(tid, os.SCHED_FIFO, param)
    except (AttributeError, OSError) as exc:
        logger.warning(f'could not set SCHED_FIFO priority {priority} ({exc}); running with '
                       'normal scheduling.  Allow it with an rtprio limit (README, '
                       'Real-time scheduling) or set realtime_priority to 0.')
        return False
    logger.info(f'SCHED_FIFO priority {priority} on {len(tids)} threads')
    return True


def run_node(factory, args=None, executor=None):
    """Run one node; see :func:`run_nodes`."""
    return run_nodes([factory], args, executor)


def run_nodes(factories, args=None, executor=None):
    """Jazzy ``main()`` idiom: init, build, spin; shut down on Ctrl-C or external shutdown.

    Each ``factory()`` builds a node; all spin in one executor (composition).  A
    :class:`StartupError` is printed as one line and exits with
    :attr:`NodeExit.BAD_PARAMETER`.  ``executor(node)`` may choose the executor
    kind for the built node (default: :func:`make_executor`'s).  A node may set
    ``exit_code`` and call ``rclpy.try_shutdown()`` to stop with that code.
    """
    rclpy.init(args=args)
    nodes = []
    code = NodeExit.OK
    try:
        try:
            for factory in factories:
                current = factory
                nodes.append(factory())
            ex, spin = make_executor(executor(nodes[0]) if executor else None)
        except StartupError as exc:
            sys.stderr.write(f'[{_name(current)}] cannot start: {exc}\n')
            return int(NodeExit.BAD_PARAMETER)
        for node in nodes:
            ex.add_node(node)
        priority = max(getattr(n, 'realtime_priority', 0) for n in nodes)
        apply_priority(priority, nodes[0].get_logger())
        # Everything built so far (rclpy, NumPy, the nodes) lives for the whole run: keep
        # the cyclic collector from rescanning it, which stalled the loop for milliseconds.
        gc.collect()
        gc.freeze()
        for node in nodes:
            hook = getattr(node, 'before_spin', None)
            if hook is not None:
                hook()
        try:
            spin(ex, lambda: any(getattr(n, 'stop_requested', False) for n in nodes))
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        codes = [int(getattr(n, 'exit_code', NodeExit.OK)) for n in nodes]
        code = max(codes) if codes else NodeExit.OK
    finally:
        for node in reversed(nodes):
            shutdown = getattr(node, 'on_shutdown', None)
            if shutdown is not None:
                shutdown()
            node.destroy_node()
        rclpy.try_shutdown()
    return int(code)


def _name(factory):
    return getattr(factory, '__name__', None) or getattr(factory.func, '__name__', 'node')


def parameter_to_python(value):
    """Convert rcl_interfaces/ParameterValue to a Python value (None if NOT_SET)."""
    kind = value.type
    if kind == 1:
        return value.bool_value
    if kind == 2:
        return int(value.integer_value)
    if kind == 3:
        return float(value.double_value)
    if kind == 4:
        return value.string_value
    arrays = {5: 'byte_array_value', 6: 'bool_array_value', 7: 'integer_array_value',
              8: 'double_array_value', 9: 'string_array_value'}
    if kind in arrays:
        return list(getattr(value, arrays[kind]))
    return None
