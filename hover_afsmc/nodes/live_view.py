"""``live_view``: the running loops over the Foxglove WebSocket protocol, faults from the app.

Serves every loop topic of each loop in ``namespaces`` on ``ws://host:port`` (Foxglove:
Open connection > Foxglove WebSocket), under the bags' names, schemas and CDR bytes,
thinned out per topic by plant time (``<topic>_rate``), and advertises each plant's
``inject_fault`` and ``clear_faults`` as services: a call is forwarded to the plant and
answered with the plant's own response.  The server's time is the loops' newest stamp
(plant time in lockstep), so plots line up with the bags.

Off the loop's critical path: the subscriptions are best-effort with short queues, taken
in batches every 10 ms, made only while a client subscribes, and never before a plant's
first step (a plant counts its state readers before it starts).  A client that reads too
slowly loses its oldest messages (``message_backlog``); the loop never waits for it.
The message handling is in :mod:`hover_afsmc.live`.
"""

import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from hover_afsmc.core.params import Range
from hover_afsmc.live.server import LiveServer, SdkMissing
from hover_afsmc.live.services import CallRelay, loop_services, ServiceCallError
from hover_afsmc.live.topics import check_namespaces, Decimator, DEFAULT_NAMESPACES
from hover_afsmc.live.topics import DEFAULT_RATES, live_topics, LoopGate, plant_started
from hover_afsmc.live.topics import queue_depth
from hover_afsmc.recording.cdr import CdrError, read_clock
from hover_afsmc.recording.msgdefs import message_class
from hover_afsmc.ros.parameters import declare_params, NodeParam, StartupError
from hover_afsmc.ros.parameters import validating_callback
from hover_afsmc.ros.runtime import run_node

#: s between wake-ups: the view takes what came in between in one batch (at least two
#: wake-ups per 20 ms cell of the default 50 Hz).
WAKE_PERIOD = 0.01
#: s between looks at who publishes each loop's state (a plant gone, a new one).
GRAPH_PERIOD = 0.2
#: s between time updates to the clients: smooth plots, and few control messages for a
#: client that reads slowly (the SDK keeps ``message_backlog`` of them per client).
TIME_PERIOD = 0.05
#: Topics whose stamps are the plant's time now (the reference runs ahead in lockstep).
CLOCK_TOPICS = ('state', 'clock', 'fault_status')

LIVE_PARAMS = (
    NodeParam('host', '127.0.0.1', 'address the WebSocket server binds: 127.0.0.1 serves '
                                   'this machine only; another address (0.0.0.0: every '
                                   'network) lets anyone who reaches the port watch the '
                                   'loops and inject faults', read_only=True),
    NodeParam('port', 8765, 'TCP port of the WebSocket server; 0 = any free port (logged)',
              '', True, Range(0, 65535)),
    NodeParam('namespaces', list(DEFAULT_NAMESPACES), 'the loops to serve, by namespace',
              read_only=True),
) + tuple(
    NodeParam(f'{name}_rate', rate, f'{name} messages per second of plant time sent to a '
                                    'client; 0 = every message', 'Hz', False,
              Range(0.0, 1000.0))
    for name, rate in DEFAULT_RATES.items()
) + (
    NodeParam('message_backlog', 1024, 'messages kept per client that reads too slowly; '
                                       'beyond that its oldest are dropped', 'messages',
              True, Range(1, 1000000)),
    NodeParam('service_timeout', 5.0, "time a forwarded call waits for the plant's answer",
              's', False, Range(0.0, 60.0, True)),
)


def _qos(depth: int) -> QoSProfile:
    """Best-effort, volatile, the newest ``depth``: a reader nothing ever waits for."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


class LiveView(Node):
    """The live view node: thin wrapper of :class:`~hover_afsmc.live.server.LiveServer`."""

    NODE_NAME = 'live_view'

    def __init__(self):
        super().__init__('live_view')
        p = declare_params(self, LIVE_PARAMS)
        try:
            namespaces = check_namespaces(p['namespaces'])
        except ValueError as exc:
            raise StartupError(f'parameter namespaces: {exc}') from None
        self.params = p
        # The loop executor, woken at most every WAKE_PERIOD: batched takes.
        self.executor_kind = 'loop'
        self.wake_period = WAKE_PERIOD
        self.topics = {t.topic: t for t in live_topics(namespaces)}
        self.decimators = {t.topic: Decimator(p[f'{t.name}_rate']) for t in self.topics.values()}
        self.gates = {ns: LoopGate() for ns in namespaces}
        self.newest = {ns: None for ns in namespaces}
        self.relay = CallRelay(p['service_timeout'])
        services = loop_services(namespaces)
        self.plant_clients = {s.name: self.create_client(s.srv_class(), s.name)
                              for s in services}
        self.subs = {}
        self._unwanted = set()
        self._resubscribe = set()
        self.malformed = 0
        self._sent_time = None
        self._graph_due = 0.0
        self._time_due = 0.0
        try:
            self.server = LiveServer(p['host'], p['port'], list(self.topics.values()),
                                     services, self.relay.forward, p['message_backlog'])
        except SdkMissing as exc:
            raise StartupError(str(exc)) from None
        except RuntimeError as exc:
            raise StartupError(f'parameter port: cannot serve ws://{p["host"]}:{p["port"]}: '
                               f'{exc}') from None
        # Every fault_status, always: it says when a plant has started.
        for ns in namespaces:
            self._subscribe(f'{ns}/fault_status')
        self.create_timer(WAKE_PERIOD, self._tick)
        self.add_on_set_parameters_callback(validating_callback(self, LIVE_PARAMS))
        self.add_post_set_parameters_callback(self._apply_runtime)
        self.get_logger().info(
            f'serving ws://{p["host"]}:{self.server.port}: {len(self.topics)} channels and '
            f'{len(services)} services of the loops {", ".join(namespaces)}; in Foxglove: '
            'Open connection > Foxglove WebSocket')

    # -- parameters -------------------------------------------------------------------
    def _apply_runtime(self, params):
        """Take new rates and the service timeout into use, and say so."""
        for prm in params:
            if prm.name.endswith('_rate'):
                name = prm.name[:-len('_rate')]
                for topic, t in self.topics.items():
                    if t.name == name:
                        self.decimators[topic].set_rate(prm.value)
                        # Taken anew with the queue this rate needs (between spins).
                        self._resubscribe.add(topic)
            elif prm.name == 'service_timeout':
                self.relay.timeout = prm.value
            else:
                continue
            self.params[prm.name] = prm.value
            self.get_logger().info(f'{prm.name} = {prm.value!r} from now on')

    # -- subscriptions ----------------------------------------------------------------
    def _subscribe(self, topic):
        """Take ``topic`` raw, best-effort, with a queue for its rate."""
        t = self.topics[topic]
        depth = queue_depth(self.params[f'{t.name}_rate'], WAKE_PERIOD)
        self.decimators[topic].last = None
        self.subs[topic] = self.create_subscription(
            message_class(t.type_name), topic, lambda data, tp=topic: self._on_message(tp, data),
            _qos(depth), raw=True)

    def _on_message(self, topic, data):
        """Pass a message on if its rate allows (the stamp is all that is decoded)."""
        try:
            stamp = read_clock(data)
        except CdrError:
            self.malformed += 1
            return
        t = self.topics[topic]
        if t.name == 'fault_status':
            self._on_status(t.loop, data)
        if t.name in CLOCK_TOPICS:
            newest = self.newest[t.loop]
            self.newest[t.loop] = stamp if newest is None else max(newest, stamp)
        if self.decimators[topic].accept(stamp):
            self.server.log(topic, data, stamp)

    def _on_status(self, loop, data):
        """Open the loop's gate once its plant says it steps."""
        try:
            msg = deserialize_message(data, DiagnosticArray)
        except Exception:   # noqa: B902 - a malformed status opens nothing
            self.malformed += 1
            return
        self.gates[loop].on_status(plant_started(msg))

    # -- the tick ---------------------------------------------------------------------
    def _tick(self):
        """Forward calls, take answers, follow the plants, match what clients watch."""
        for service, request, future in self.relay.take():
            self._call(service, request, future)
        for client in self.plant_clients.values():
            self._take_responses(client)
        now = time.monotonic()
        if now >= self._graph_due:
            self._graph_due = now + GRAPH_PERIOD
            self._follow_plants()
        self._match_clients()
        if now >= self._time_due:
            self._time_due = now + TIME_PERIOD
            self._broadcast_time()

    def _match_clients(self):
        """Take what clients subscribe to (gated topics once the plant steps)."""
        wanted = self.server.wanted()
        self._unwanted = set()
        for topic, t in self.topics.items():
            want = t.name == 'fault_status' or (
                topic in wanted and (not t.gated or self.gates[t.loop].open))
            if want and topic not in self.subs:
                self._subscribe(topic)
            elif not want and topic in self.subs:
                self._unwanted.add(topic)

    def stop_hook(self):
        """Between spins: drop the subscriptions no longer wanted.

        Never inside a wake-up, where the loop executor may still take from them.
        """
        for topic in (self._unwanted | self._resubscribe) & set(self.subs):
            self.destroy_subscription(self.subs.pop(topic))
        self._unwanted, self._resubscribe = set(), set()

    def _follow_plants(self):
        """Close a loop's gate when its state publishers change (a plant went or came)."""
        for loop, gate in self.gates.items():
            gids = frozenset(bytes(e.endpoint_gid)
                             for e in self.get_publishers_info_by_topic(f'{loop}/state'))
            if gate.on_publishers(gids):
                self.newest[loop] = None
                self.get_logger().info(f'{loop}: the plant is gone or new; waiting for its '
                                       'first step')

    def _broadcast_time(self):
        """Send the loops' newest stamp as the server's time; a new session if it fell."""
        times = [t for t in self.newest.values() if t is not None]
        if not times or max(times) == self._sent_time:
            return
        now = max(times)
        if self._sent_time is not None and now < self._sent_time:
            self.server.clear_session()
        self._sent_time = now
        self.server.broadcast_time(now)

    # -- service calls ----------------------------------------------------------------
    def _call(self, service, request, future):
        """Send one call to the plant; its answer completes ``future``."""
        client = self.plant_clients[service.name]
        if not client.service_is_ready():
            future.set_exception(ServiceCallError(f'no plant serves {service.name}: is the '
                                                  f'loop {service.loop} running?'))
            return
        answer = client.call_async(request)
        answer.add_done_callback(lambda f: future.set_result(f.result()))

    def _take_responses(self, client):
        """Take the plant's answers (the loop executor serves no clients)."""
        while True:
            with client.handle:
                header, response = client.handle.take_response(client.srv_type.Response)
            if header is None:
                return
            try:
                answer = client.get_pending_request(header.request_id.sequence_number)
            except KeyError:
                continue
            answer.set_result(response)

    def on_shutdown(self):
        """Close the port and every connection; count messages that were not CDR."""
        self.server.stop()
        if self.malformed:
            sys.stderr.write(f'[{self.get_name()}] dropped {self.malformed} malformed '
                             'message(s)\n')


def main(args=None):
    """Run the live_view node."""
    return run_node(LiveView, args)


if __name__ == '__main__':
    sys.exit(main())
