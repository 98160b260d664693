"""``mcap_recorder``: record a closed loop's topics into a rosbag2 MCAP bag, as they came.

Subscribes to serialized messages (no decode) on the listed ``topics`` (``name`` for the
loop's own topics, whose types are known, or ``name:pkg/msg/Type``), all created before
spinning; or, with no list, on every topic under ``namespace`` (default: its own
namespace) as publishers appear.  Discovery mode spins the SingleThreadedExecutor: the
EventsExecutor does not pick up subscriptions created while it spins.  Each
message is written with its receive time on the node's clock (sim time in lockstep, wall
time in realtime) as log time.  SIGINT or SIGTERM finish the bag; after SIGKILL every
chunk written so far can be read back with ``bag_recover``.
"""

import json
import signal
import subprocess
import sys
import time

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from hover_afsmc import __version__
from hover_afsmc.nodes.cdr import CdrError, read_clock
from hover_afsmc.nodes.common import declare, run_node, StartupError
from hover_afsmc.recording.bag import BagError, BagWriter, qos_yaml
from hover_afsmc.recording.msgdefs import message_class
from hover_afsmc.recording.topics import LOOP_TOPIC_TYPES

#: Reader QoS: every sample (RELIABLE), and KEEP_ALL so that a full reader queue holds
#: samples back (unacknowledged) instead of overwriting the oldest: nothing is lost
#: while the writer's own history (1000 samples) lasts.
RECORD_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)


def source_revision():
    """Return the git revision of the package source, or '' outside a checkout."""
    try:
        out = subprocess.run(['git', 'rev-parse', 'HEAD'], capture_output=True, text=True,
                             timeout=5, cwd=__file__.rsplit('/', 3)[0])
        return out.stdout.strip() if out.returncode == 0 else ''
    except (OSError, subprocess.SubprocessError):
        return ''


class McapRecorder(Node):
    """Write every message of the recorded topics into one bag."""

    def __init__(self):
        super().__init__('mcap_recorder')
        ro = ParameterDescriptor(read_only=True)
        declare(self, 'output', '', ro)
        declare(self, 'namespace', '', ro)
        declare(self, 'topics', [''], ro)
        declare(self, 'chunk_size', 262144, ro)
        declare(self, 'compression', 'zstd', ro)
        declare(self, 'context_file', '', ro)
        for name in ('run_scenario', 'run_controller', 'run_mode'):
            declare(self, name, '', ro)
        declare(self, 'flush_period', 0.2, ro)
        declare(self, 'discovery_period', 0.1, ro)
        declare(self, 'dt', 0.001, ParameterDescriptor(
            read_only=True, description="s, the loop's step: gaps in the state stamps are "
                                        'counted as missing states'))
        out = self.get_parameter('output').value
        if not out:
            raise StartupError("parameter 'output': the bag directory is required")
        chunk = self.get_parameter('chunk_size').value
        if chunk < 1024:
            raise StartupError(f"parameter 'chunk_size': must be >= 1024 bytes, got {chunk}")
        comp = self.get_parameter('compression').value
        if comp not in ('zstd', 'lz4', 'none'):
            raise StartupError(f"parameter 'compression': zstd, lz4 or none, got {comp!r}")
        context = {}
        path = self.get_parameter('context_file').value
        if path:
            try:
                with open(path) as fh:
                    context = json.load(fh)
            except (OSError, ValueError) as exc:
                raise StartupError(f"parameter 'context_file': {path}: {exc}") from None
        for name in ('run_scenario', 'run_controller', 'run_mode'):
            if self.get_parameter(name).value:
                context[name[4:]] = self.get_parameter(name).value
        ns = self.get_parameter('namespace').value or self.get_namespace()
        self.prefix = '/' + ns.strip('/') + '/' if ns.strip('/') else '/'
        self.wanted = {}
        for entry in self.get_parameter('topics').value:
            if not entry:
                continue
            name, _, type_name = entry.partition(':')
            type_name = type_name or LOOP_TOPIC_TYPES.get(name.rsplit('/', 1)[-1])
            if not type_name:
                raise StartupError(f"parameter 'topics': type of {name!r} unknown; write "
                                   f"'{name}:pkg/msg/Type'")
            self.wanted[self.resolve_topic_name(name)] = type_name
        try:
            self.writer = BagWriter(out, chunk_size=chunk, compression=comp,
                                    library=f'hover_afsmc {__version__} mcap_recorder')
        except (BagError, OSError) as exc:
            raise StartupError(f"parameter 'output': {exc}") from None
        context.setdefault('package_version', __version__)
        context.setdefault('source_revision', source_revision())
        self.writer.add_metadata('hover_afsmc', {k: v if isinstance(v, str) else
                                                 json.dumps(v, sort_keys=True)
                                                 for k, v in context.items()})
        self.writer.custom_data.update({'recorder': 'hover_afsmc mcap_recorder',
                                        'clock': 'sim' if self._sim_time() else 'system'})
        self.subs = {}
        self.counts = {}
        self._clock = self.get_clock()
        # Lockstep flow control: tell the plant how far the bag has got (every 100 states).
        self.pub_progress = self.create_publisher(Clock, 'record_progress', 10)
        self._progress = Clock()
        self._state_topic = self.resolve_topic_name('state')
        self._dt_ns = max(1, int(round(self.get_parameter('dt').value * 1e9)))
        self._last_state_ns = None
        self._reported_ns = None
        self._signalled = None
        self._last_message = 0.0
        self.missing_states = 0
        self.create_timer(self.get_parameter('flush_period').value, self._flush)
        if self.wanted:
            for topic, type_name in sorted(self.wanted.items()):
                self._subscribe(topic, type_name)
        else:
            self.create_timer(self.get_parameter('discovery_period').value, self._discover)
            self._discover()
        what = f'topics {sorted(self.wanted)}' if self.wanted else f'{self.prefix}*'
        self.get_logger().info(f'recording {what} into {self.writer.path}')

    def _sim_time(self):
        return bool(self.get_parameter('use_sim_time').value)

    def _discover(self):
        """Subscribe to recorded topics whose publishers have appeared."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self.subs or not types:
                continue
            if not topic.startswith(self.prefix) or topic.endswith('/rosout'):
                continue
            self._subscribe(topic, types[0])

    def _subscribe(self, topic, type_name):
        """Add a topic to the bag and subscribe to it raw."""
        try:
            cls = message_class(type_name)
        except (ImportError, AttributeError, ValueError):
            self.get_logger().warning(f'{topic}: type {type_name} not importable; skipped')
            self.subs[topic] = None
            return
        self.writer.add_topic(topic, type_name, qos_yaml())
        self.counts[topic] = 0
        self.subs[topic] = self.create_subscription(
            cls, topic, lambda data, t=topic: self._on_message(t, data), RECORD_QOS,
            raw=True)
        self.get_logger().info(f'recording {topic} ({type_name})')

    def _on_message(self, topic, data):
        """Write one serialized message with its receive time."""
        self.writer.write(topic, data, self._clock.now().nanoseconds)
        self._last_message = time.monotonic()
        n = self.counts[topic] = self.counts[topic] + 1
        if topic == self._state_topic:
            try:
                stamp_ns = read_clock(data)        # the header stamp leads a JointState
            except CdrError:
                return
            self._check_gap(stamp_ns)
            if n % 100 == 0:
                self._report(stamp_ns)

    def _report(self, stamp_ns):
        """Publish record_progress: the state of this stamp is in the bag."""
        self._reported_ns = stamp_ns
        self._progress.clock.sec, self._progress.clock.nanosec = divmod(stamp_ns, 10 ** 9)
        self.pub_progress.publish(self._progress)

    def _flush(self):
        """Push the bag to the OS; report the last state written if it moved on.

        Between the reports of every 100th state, this one tells a plant at the end of its
        run that the last states are in: it waits for them before it exits.
        """
        self.writer.flush()
        if self._last_state_ns is not None and self._last_state_ns != self._reported_ns:
            self._report(self._last_state_ns)

    def _check_gap(self, stamp_ns):
        """Count states missing between consecutive stamps (lost before they reached us)."""
        last, self._last_state_ns = self._last_state_ns, stamp_ns
        if last is None or stamp_ns <= last + self._dt_ns * 3 // 2:
            return
        gap = (stamp_ns - last + self._dt_ns // 2) // self._dt_ns - 1
        self.missing_states += gap
        self.get_logger().warning(
            f'{gap} state(s) missing before t = {stamp_ns * 1e-9:.3f} s: the recorder fell '
            f'behind the loop and they are lost ({self.missing_states} so far)',
            throttle_duration_sec=1.0)

    def before_spin(self):
        """Take SIGINT and SIGTERM from rclpy: write what the readers hold, then finish.

        rclpy's handlers end in a KeyboardInterrupt raised wherever the main thread is, and
        once that was inside the MCAP writer, half-way through a record: the finished
        bag then had a corrupt chunk.  This handler only asks the spin loop to stop.
        """
        signal.signal(signal.SIGINT, self._on_signal)
        signal.signal(signal.SIGTERM, self._on_signal)

    def _on_signal(self, signum, frame):
        if self._signalled is None:
            self._signalled = time.monotonic()

    @property
    def stop_requested(self):
        """After a signal: stop once no message came for 0.2 s, or after 2 s.

        What the DDS readers already hold is written first: at the end of a run the
        subscriptions of different topics were found hundreds of samples apart.
        """
        if self._signalled is None:
            return False
        now = time.monotonic()
        return now - self._last_message > 0.2 or now - self._signalled > 2.0

    def on_shutdown(self):
        """Finish the bag: last chunk, summary, footer, metadata.yaml."""
        # A second Ctrl-C or SIGTERM must not cut the finishing bag short.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        self.writer.custom_data['missing_states'] = str(self.missing_states)
        self.writer.finish()
        total = sum(self.counts.values())
        sys.stderr.write(f'[mcap_recorder] bag complete: {total} messages on '
                         f'{len(self.counts)} topics, {self.missing_states} state(s) missing '
                         f'-> {self.writer.directory}\n')


def main(args=None):
    """Run the mcap_recorder node."""
    return run_node(McapRecorder, args, executor=_executor_for)


def _executor_for(node):
    return 'events' if node.wanted else 'single'


if __name__ == '__main__':
    sys.exit(main())
