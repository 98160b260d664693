"""``mcap_recorder``: record a closed loop's topics into a rosbag2 MCAP bag, as they came.

Subscribes to serialized messages (no decode) on the listed ``topics`` (``name`` for the
loop's own topics, whose types are known, or ``name:pkg/msg/Type``), or, with no list, on
every topic under ``namespace`` (default: its own) as publishers appear.  With a list, it
takes ``state`` last, once the publishers of the other topics have been matched: the plant
steps once its ``state`` readers are, so the bag has every topic from the first step
(:mod:`hover_afsmc.recording.hold`).  As rosbag2 does,
each message is written with its receive time on the node's clock as log time (sim time
with ``use_sim_time``), the publisher's source time as publish time, and each topic with
the QoS its publishers offer.  A loop topic's message that repeats a step already
recorded (a plant that published its step again) is not written twice.

Receiving never waits for the disk: a writer thread compresses and writes the chunks, and
what waits for it is bounded by ``max_cache_size``.  A message that would take it beyond
is dropped (the newest is dropped: the bag keeps what came first), the log says so at
most once a second, and the bag's metadata counts it.  Chunks are closed every
``chunk_period`` s at least, so a SIGKILL loses that much and what waits for the writer;
``bag_recover`` rebuilds a complete bag from a cut file.  SIGINT or SIGTERM write what the
readers already hold (waiting for the disk rather than dropping), then finish the bag; its
metadata and the last log line give the states received, written, dropped and missing.
In realtime mode the recorder runs at ``realtime_priority`` (SCHED_FIFO, below the loop),
so that other programs at normal priority cannot starve it.
"""

import functools
import json
import sys
import time

from rclpy.clock import Clock as RosClock, ClockType
from rclpy.node import Node
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.serialization import deserialize_message
from std_msgs.msg import Header

from hover_afsmc import __version__
from hover_afsmc.core.node_params import RECORDER_PARAMS
from hover_afsmc.core.stepper import StepClock
from hover_afsmc.interfaces import LOOP_TOPIC_TYPES
from hover_afsmc.recording.cdr import CdrError, read_clock
from hover_afsmc.ros.diagnostics import time_origin
from hover_afsmc.ros.parameters import declare_params, StartupError
from hover_afsmc.ros.qos import RECORD_QOS, rosbag2_profile, SLOW_QOS
from hover_afsmc.ros.runtime import NodeExit, run_node, RUNTIME
from hover_afsmc.ros.scheduling import priority_for
from hover_afsmc.recording.bag import BagError, BagWriter, COUNTS_RECORD, qos_yaml
from hover_afsmc.revision import source_revision
from hover_afsmc.recording.counts import RecorderCounts
from hover_afsmc.recording.hold import StateHold
from hover_afsmc.recording.msgdefs import message_class

#: Loop topics whose messages lead with a stamp of their step: repeats are dropped.
STAMPED = ('state', 'reference', 'rotor_command', 'applied_thrust', 'clock')
#: A message repeating one of the last REPEAT_WINDOW steps counts as a repeat.
REPEAT_WINDOW = 64


class McapRecorder(Node):
    """Write every message of the recorded topics into one bag."""

    NODE_NAME = 'mcap_recorder'

    def __init__(self):
        super().__init__('mcap_recorder')
        p = declare_params(self, RECORDER_PARAMS)
        if not p['output']:
            raise StartupError("parameter 'output': the bag directory is required")
        context = {}
        if p['context_file']:
            try:
                with open(p['context_file']) as fh:
                    context = json.load(fh)
            except (OSError, ValueError) as exc:
                raise StartupError(f"parameter 'context_file': {p['context_file']}: "
                                   f'{exc}') from None
        for name in ('run_scenario', 'run_controller', 'run_mode'):
            if p[name]:
                context[name[4:]] = p[name]
        self.realtime_priority = priority_for(p['realtime_priority'], p['timing_mode'])
        self.wake_period = p['batch_period']
        self.needs_info = True                # the loop executor: it gives the message info
        ns = p['namespace'] or self.get_namespace()
        self.prefix = '/' + ns.strip('/') + '/' if ns.strip('/') else '/'
        self.wanted = {}
        for entry in p['topics']:
            if not entry:
                continue
            name, _, type_name = entry.partition(':')
            type_name = type_name or LOOP_TOPIC_TYPES.get(name.rsplit('/', 1)[-1])
            if not type_name:
                raise StartupError(f"parameter 'topics': type of {name!r} unknown; write "
                                   f"'{name}:pkg/msg/Type'")
            self.wanted[self.resolve_topic_name(name)] = type_name
        if 0 < p['max_cache_size'] < 2 * p['chunk_size']:
            raise StartupError('parameter max_cache_size must be 0 or at least twice '
                               f"chunk_size ({2 * p['chunk_size']}), got {p['max_cache_size']}")
        try:
            self.writer = BagWriter(p['output'], chunk_size=p['chunk_size'],
                                    compression=p['compression'],
                                    max_chunk_age=p['chunk_period'],
                                    max_cache_size=p['max_cache_size'],
                                    library=f'hover_afsmc {__version__} mcap_recorder')
        except (BagError, OSError) as exc:
            raise StartupError(f"parameter 'output': {exc}") from None
        context.setdefault('package_version', __version__)
        context.setdefault('source_revision', source_revision())
        self.writer.add_metadata('hover_afsmc', {k: v if isinstance(v, str) else
                                                 json.dumps(v, sort_keys=True)
                                                 for k, v in context.items()})
        self.sim_time = bool(self.get_parameter('use_sim_time').value)
        self._clock_topic = (self.resolve_topic_name(p['sim_time_topic'])
                             if p['sim_time_topic'] else None)
        self._sim_now = 0
        self.writer.custom_data.update({
            'recorder': 'hover_afsmc mcap_recorder',
            'clock': 'sim' if self.sim_time or self._clock_topic else 'system'})
        self.subs = {}
        self.types = {}
        self.counts = {}
        self._stamped = {}            # topic -> newest stamp (ns), for the loop's topics
        self._clock = self.get_clock()
        # Lockstep flow control: tell the plant how far the bag has got.
        # record_progress names this recorder: the plant waits for each one that reports.
        self.pub_progress = self.create_publisher(Header, 'record_progress', SLOW_QOS)
        self._progress = Header(frame_id=self.get_fully_qualified_name())
        self._state_topic = self.resolve_topic_name('state')
        self._status_topic = self.resolve_topic_name('fault_status')
        self._clock_steps = StepClock(p['dt'])
        self._dt_ns = self._clock_steps.dt_ns
        self.tally = RecorderCounts(self.writer, self._state_topic, self._dt_ns)
        self._bagged_state_ns = None       # newest state taken into the bag
        self._reported_ns = None
        self._signalled = None
        self._quiet_since = None           # after a signal: (time, messages received then)
        self._writer_failed = False
        steady = RosClock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(p['flush_period'], self._tick, clock=steady)
        self._hold = None
        if self.wanted:
            for topic, type_name in sorted(self.wanted.items()):
                if topic != self._state_topic:
                    self._subscribe(topic, type_name)
            if self._state_topic in self.wanted:
                # state last: the plant starts once it is matched (see recording/hold.py).
                self._hold = StateHold(time.monotonic())
                self._hold_timer = self.create_timer(0.02, self._take_state, clock=steady)
                self._take_state()
        else:
            self.create_timer(p['discovery_period'], self._discover, clock=steady)
            self._discover()
        what = f'topics {sorted(self.wanted)}' if self.wanted else f'{self.prefix}*'
        self.get_logger().info(f'recording {what} into {self.writer.path}')

    def _take_state(self):
        """Subscribe to state once the publishers of the other topics have been matched."""
        subs = {t: s for t, s in self.subs.items() if s is not None}
        decision = self._hold.poll(time.monotonic(),
                                   {t: s.get_publisher_count() for t, s in subs.items()},
                                   {t: self.count_publishers(t) for t in subs})
        if decision.say:
            self.get_logger().info(decision.say)
        if decision.go:
            self._hold_timer.cancel()
            self._subscribe(self._state_topic, self.wanted[self._state_topic])

    def _discover(self):
        """Subscribe to recorded topics whose publishers have appeared."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self.subs or not types:
                continue
            if not topic.startswith(self.prefix) or topic.endswith('/rosout'):
                continue
            self._subscribe(topic, types[0])

    def _subscribe(self, topic, type_name):
        """Subscribe to a topic raw; its channel is written with its first message."""
        try:
            cls = message_class(type_name)
        except (ImportError, AttributeError, ValueError):
            self.get_logger().warning(f'{topic}: type {type_name} not importable; skipped')
            self.subs[topic] = None
            return
        self.types[topic] = type_name
        self.counts[topic] = 0
        stamped = topic.rsplit('/', 1)[-1] in STAMPED
        # (data, info) -> _on_message(topic, stamped, data, info); a partial costs less than
        # a closure on every message.
        callback = functools.partial(self._on_message, topic, stamped)
        self.subs[topic] = self.create_subscription(cls, topic, callback, RECORD_QOS, raw=True)
        self.get_logger().info(f'recording {topic} ({type_name})')

    def _add_channel(self, topic):
        """Register the topic's channel with the QoS its publishers offer."""
        profiles = [rosbag2_profile(e.qos_profile)
                    for e in self.get_publishers_info_by_topic(topic)]
        self.writer.add_topic(topic, self.types[topic], qos_yaml(profiles or None))

    def _on_message(self, topic, stamped, data, info):
        """Write one serialized message with its receive and source times."""
        stamp = None
        if stamped:
            try:
                stamp = read_clock(data)       # the header stamp leads the loop's messages
            except CdrError:
                stamp = None
            if stamp is not None:
                last = self._stamped.get(topic)
                if last is not None and last - REPEAT_WINDOW * self._dt_ns < stamp <= last:
                    self.tally.repeats += 1
                    return
                self._stamped[topic] = stamp
        if topic not in self.writer.topics:
            self._add_channel(topic)
        if self._clock_topic is not None:
            # Sim time is the plant's: its clock, or the state it has just published.
            if stamp is not None and (topic == self._clock_topic or topic == self._state_topic):
                self._sim_now = max(self._sim_now, stamp)
            log_ns = self._sim_now
        elif self.sim_time:
            log_ns = self._clock.now().nanoseconds
        else:
            log_ns = info['received_timestamp']
        # False: dropped, the writer's buffer is full (counted by the writer, logged by _tick).
        kept = self.writer.write(topic, data, log_ns, info['source_timestamp'] or log_ns,
                                 info['publication_sequence_number'] or 0)
        self.counts[topic] += 1
        self.tally.message(topic)
        if topic == self._state_topic and stamped and stamp is not None:
            self._check_gap(stamp)
            if kept:
                self._bagged_state_ns = stamp
                if (stamp // self._dt_ns) % 100 == 0:
                    self._report(stamp)
        elif topic == self._status_topic:
            self._take_origin(data)
            self._flush()                     # a status ends a run: report at once

    def _report(self, stamp_ns):
        """Publish record_progress: the state of this stamp is in the bag."""
        if not self.tally.may_report_progress():
            return                # a lockstep plant waits for the disk, nothing is dropped
        self._reported_ns = stamp_ns
        self._progress.stamp.sec, self._progress.stamp.nanosec = divmod(stamp_ns, 10 ** 9)
        self.pub_progress.publish(self._progress)

    def _flush(self):
        """Close an old chunk; report the last state in the bag if it moved on."""
        self.writer.flush()
        if self._bagged_state_ns is not None and self._bagged_state_ns != self._reported_ns:
            self._report(self._bagged_state_ns)

    def _tick(self):
        """Flush; sample the backlog; log drops and keep the counts in the file (1 s at most)."""
        self._flush()
        self.tally.sample_backlog()
        now = time.monotonic()
        line = self.tally.drop_report(now)
        if line is not None:
            self.get_logger().warning(line)
        counts = self.tally.counts_record(now)
        if counts is not None and self.writer.error is None:
            self.writer.add_metadata(COUNTS_RECORD, counts)
        if self.writer.error is not None and not self._writer_failed:
            self._writer_failed = True
            self.get_logger().error(f'writing {self.writer.path} failed: {self.writer.error}; '
                                    'every message from now on is dropped; stopping')
            RUNTIME.stop(NodeExit.ERROR)

    def _take_origin(self, data):
        """Learn the plant's time origin from its fault_status: steps from stamps."""
        try:
            origin = time_origin(deserialize_message(data, DiagnosticArray))
        except Exception:   # noqa: B902 - a status that does not decode says nothing
            return
        if origin is not None and origin != self._clock_steps.origin_ns:
            self._clock_steps = StepClock(self._clock_steps.dt, origin)

    def _step(self, stamp_ns):
        """Return the plant's step of a stamp (the origin from its fault_status)."""
        return self._clock_steps.step_of(stamp_ns)

    def _check_gap(self, stamp_ns):
        """Count states missing between consecutive stamps (lost before they reached us)."""
        gap = self.tally.state_stamp(stamp_ns)
        if gap:
            self.get_logger().warning(
                f'{gap} state(s) missing before step {self._step(stamp_ns)}: the recorder '
                f'fell behind the loop and they are lost ({self.tally.missing_states} so far)',
                throttle_duration_sec=1.0)

    def on_signal(self):
        """SIGINT/SIGTERM: drain the readers first, waiting for the disk (see stop_hook)."""
        if self._signalled is None:
            self._signalled = time.monotonic()
            self.writer.block_when_full()
        return True

    def stop_hook(self):
        """After a signal: stop once no message came for 0.2 s, or after 2 s.

        What the DDS readers already hold is written first: at the end of a run the
        subscriptions of different topics were found hundreds of samples apart.
        """
        if self._signalled is None:
            return
        now = time.monotonic()
        if self._quiet_since is None or self._quiet_since[1] != self.tally.received:
            self._quiet_since = (now, self.tally.received)
        if now - self._quiet_since[0] > 0.2 or now - self._signalled > 2.0:
            RUNTIME.stop()

    def _drain(self):
        """Write what the readers hold now (a composed plant stopped the process)."""
        for topic, sub in self.subs.items():
            if sub is None:
                continue
            stamped = topic.rsplit('/', 1)[-1] in STAMPED
            while True:
                got = sub.handle.take_message(sub.msg_type, sub.raw)
                if got is None:
                    break
                self._on_message(topic, stamped, got[0], got[1])

    def on_shutdown(self):
        """Finish the bag: what the readers hold, last chunk, summary, footer, metadata."""
        self.writer.block_when_full()
        self._drain()
        self.writer.flush_all()            # then written = received - dropped, all counted
        custom = self.writer.custom_data
        custom.update(self.tally.custom_data())
        first_ns = self.tally.first_state_ns
        first = None if first_ns is None else self._step(first_ns)
        custom['states_recorded'] = str(self.tally.written_states())
        if first is not None:
            custom['first_step'] = str(first)
            custom['joined_running_loop'] = 'true' if first > 0 else 'false'
        if not self.tally.received_states:
            what = 'no states recorded'
        else:
            what = (f'{self.tally.written_states()} states from step {first}'
                    + (' (joined a running loop)' if first else ''))
        try:
            self.writer.finish()
        except OSError as exc:
            sys.stderr.write(f'[mcap_recorder] bag NOT complete: {exc}; bag_recover '
                             f'{self.writer.directory} keeps its complete chunks; '
                             f'{self.tally.summary()}\n')
            return
        sys.stderr.write(f'[mcap_recorder] bag complete: {self.writer.count} messages on '
                         f'{len(self.writer.topics)} topics -> {self.writer.directory}; '
                         f'{self.tally.summary()}; {what}\n')


def main(args=None):
    """Run the mcap_recorder node (on the lean executor: it gives the source times)."""
    return run_node(McapRecorder, args)


if __name__ == '__main__':
    sys.exit(main())
