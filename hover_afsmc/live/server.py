"""The WebSocket end of the live view: the Foxglove SDK's server, its channels, services.

No rclpy node here.  The channels carry the bags' bytes under the bags' schemas; the
services decode a call, hand it to the node (:class:`~hover_afsmc.live.services.CallRelay`)
and answer with the plant's response.  The server keeps a bounded backlog per client and
drops a slow client's oldest messages: nothing here ever waits for a client.
"""

from typing import Callable, Dict, Sequence, Set

from hover_afsmc.live.services import decode_request, encode_response, ENCODING
from hover_afsmc.live.services import LiveService, service_definitions
from hover_afsmc.live.topics import LiveTopic
from hover_afsmc.recording.msgdefs import message_definition

#: What the view's SDK needs (requirements/lock.txt pins it).
REQUIREMENT = 'foxglove-sdk==0.30.3'


class SdkMissing(ImportError):
    """The Foxglove SDK is not installed."""


def _sdk():
    try:
        import foxglove  # optional: the Foxglove SDK, the live view only
        from foxglove.websocket import Capability  # optional: as above
    except ImportError as exc:
        raise SdkMissing(f'the live view needs the Python package foxglove-sdk '
                         f'(pip install {REQUIREMENT}): {exc}') from None
    return foxglove, Capability


class LiveServer:
    """A Foxglove WebSocket server with one channel per loop topic and the plant services.

    Parameters
    ----------
    host : str
        Address to bind (127.0.0.1: this machine only).
    port : int
        TCP port; 0 = any free port (see :attr:`port`).
    topics : sequence of LiveTopic
    services : sequence of LiveService
    forward : callable
        ``forward(service, request) -> response``: the plant's answer (blocking; called
        on the server's threads).
    backlog : int
        Messages kept per client that does not read; the oldest go first.

    Raises
    ------
    SdkMissing
        foxglove-sdk is not installed.
    RuntimeError
        The server cannot bind (the port is in use, the host unknown).

    """

    def __init__(self, host: str, port: int, topics: Sequence[LiveTopic],
                 services: Sequence[LiveService], forward: Callable, backlog: int):
        foxglove, capability = _sdk()
        self._context = foxglove.Context()
        schemas: Dict[str, object] = {}
        self.channels: Dict[str, object] = {}
        for t in topics:
            if t.type_name not in schemas:
                schemas[t.type_name] = foxglove.Schema(
                    name=t.type_name, encoding='ros2msg',
                    data=message_definition(t.type_name).encode())
            self.channels[t.topic] = foxglove.Channel(
                t.topic, schema=schemas[t.type_name], message_encoding=ENCODING,
                context=self._context)
        self._forward = forward
        self.server = foxglove.start_server(
            name='hover_afsmc live view', host=host, port=port,
            capabilities=[capability.Services, capability.Time],
            supported_encodings=[ENCODING], services=[self._service(s) for s in services],
            context=self._context, message_backlog_size=backlog)
        self.port = self.server.port

    def _service(self, service: LiveService):
        """Build the SDK's service: ros2msg request and response schemas, CDR both ways."""
        import foxglove  # optional: the Foxglove SDK, the live view only
        request_text, response_text = service_definitions(service.srv_type)
        schema = foxglove.ServiceSchema(
            service.srv_type,
            request=foxglove.MessageSchema(encoding=ENCODING, schema=foxglove.Schema(
                name=service.request_schema_name, encoding='ros2msg',
                data=request_text.encode())),
            response=foxglove.MessageSchema(encoding=ENCODING, schema=foxglove.Schema(
                name=service.response_schema_name, encoding='ros2msg',
                data=response_text.encode())))
        srv_class = service.srv_class()

        def handler(call) -> bytes:
            # An exception is the caller's refusal (a Service Call Failure with its text).
            request = decode_request(srv_class, call.payload, call.encoding)
            return encode_response(self._forward(service, request))

        return foxglove.Service(service.name, schema=schema, handler=handler)

    def wanted(self) -> Set[str]:
        """Return the topics some client subscribes to now."""
        return {topic for topic, ch in self.channels.items() if ch.has_sinks()}

    def log(self, topic: str, data: bytes, stamp_ns: int) -> None:
        """Send one message to the clients subscribed to ``topic`` (never waits)."""
        self.channels[topic].log(data, log_time=stamp_ns)

    def broadcast_time(self, stamp_ns: int) -> None:
        """Tell the clients the loops' time (ns)."""
        self.server.broadcast_time(stamp_ns)

    def clear_session(self) -> None:
        """Make the clients forget what they hold (time went back: a new run)."""
        self.server.clear_session()

    def stop(self) -> None:
        """Close every connection and the port."""
        self.server.stop()
