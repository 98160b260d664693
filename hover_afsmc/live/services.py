"""The plant's services as the live view offers them: schemas, requests, answers.

A call from Foxglove's Service Call panel arrives as the CDR bytes of the request, encoded
against the ``ros2msg`` schema advertised here (as ``foxglove_bridge`` advertises a ROS 2
service: the ``.srv`` file's request and response halves, each with the definitions it
uses).  The view decodes it, forwards it to the plant's own service and sends back the
plant's answer as CDR bytes: the answer is the plant's, refusals included.  Bytes that
do not decode are refused here and never reach the plant.

No DDS here: :mod:`rclpy.serialization` decodes and encodes.
"""

import concurrent.futures
from dataclasses import dataclass
import importlib
import queue
from typing import Any, List, Set, Tuple

from rclpy.serialization import deserialize_message, serialize_message

from hover_afsmc.recording.msgdefs import _dependencies, _find, _msg_text, SEPARATOR

#: The plant's services, relative to its loop: name -> service type.
PLANT_SERVICES = (('plant_sim/inject_fault', 'rcl_interfaces/srv/SetParameters'),
                  ('plant_sim/clear_faults', 'std_srvs/srv/Trigger'))

#: The only encoding the view takes and gives (that of the bags).
ENCODING = 'cdr'


class ServiceCallError(Exception):
    """A call the view cannot forward; the message is what the caller is told."""


def _with_dependencies(text: str, pkg: str) -> str:
    """Return ``text`` followed by every definition it uses, as rosbag2 writes them."""
    seen: Set[str] = set()

    def text_of(own: str, own_pkg: str) -> str:
        out = own
        for dep in _dependencies(own, own_pkg):
            if dep not in seen:
                seen.add(dep)
                dep_pkg, dep_text = _msg_text(dep)
                out += f'\n{SEPARATOR}\nMSG: {dep}\n' + text_of(dep_text, dep_pkg)
        return out

    return text_of(text, pkg)


def service_definitions(srv_type: str) -> Tuple[str, str]:
    """Return the ``ros2msg`` schema texts of a service's request and response.

    ``srv_type`` is ``pkg/srv/Name``; each half of its ``.srv`` file, then the
    definitions that half uses (``MSG:`` sections, as in a bag's schema).
    """
    pkg = srv_type.split('/')[0]
    text = _find(srv_type, '.srv').read_text()
    lines = text.splitlines(keepends=True)
    cut = next(i for i, line in enumerate(lines) if line.strip() == '---')
    request, response = ''.join(lines[:cut]), ''.join(lines[cut + 1:])
    return _with_dependencies(request, pkg), _with_dependencies(response, pkg)


@dataclass(frozen=True)
class LiveService:
    """One plant service as the view advertises it.

    Attributes
    ----------
    name : str
        The ROS service, ``/afsmc/plant_sim/inject_fault``: the name Foxglove shows.
    srv_type : str
        ``rcl_interfaces/srv/SetParameters``.
    loop : str
        The loop's namespace.

    """

    name: str
    srv_type: str
    loop: str

    @property
    def request_schema_name(self) -> str:
        """Return the request's schema name, ``pkg/srv/Name_Request``."""
        return self.srv_type + '_Request'

    @property
    def response_schema_name(self) -> str:
        """Return the response's schema name, ``pkg/srv/Name_Response``."""
        return self.srv_type + '_Response'

    def srv_class(self) -> Any:
        """Import the service's Python class (needs the ROS interfaces)."""
        pkg, _, name = self.srv_type.split('/')
        return getattr(importlib.import_module(f'{pkg}.srv'), name)


def loop_services(namespaces) -> List[LiveService]:
    """Return the plant services of the loops in ``namespaces``."""
    return [LiveService(f'{ns}/{name}', srv_type, ns)
            for ns in namespaces for name, srv_type in PLANT_SERVICES]


def decode_request(srv_class, payload: bytes, encoding: str):
    """Return the request message of ``payload``; ServiceCallError if it does not decode.

    A request without fields (std_srvs/Trigger) takes any payload: there is nothing in it
    to get wrong.
    """
    if encoding != ENCODING:
        raise ServiceCallError(f'request encoding must be {ENCODING!r}, got {encoding!r}')
    request_class = srv_class.Request
    if not request_class.get_fields_and_field_types():
        return request_class()
    try:
        return deserialize_message(bytes(payload), request_class)
    except Exception as exc:   # noqa: B902 - rclpy raises RMWError, UnicodeError, ...
        raise ServiceCallError(f'malformed request: {len(payload)} bytes that are not a CDR '
                               f'{srv_class.__name__} request ({exc})') from None


def encode_response(response) -> bytes:
    """Return the CDR bytes of a response message (the plant's answer, as it gave it)."""
    return bytes(serialize_message(response))


class CallRelay:
    """Hands calls from the server's threads to the node's executor thread, and back.

    rclpy's clients belong to the executor's thread.  A server thread puts a call here
    and waits (:meth:`forward`); the executor thread takes it (:meth:`take`), sends it
    with its client and completes the call's future with the plant's answer.

    Parameters
    ----------
    timeout : float
        s a call waits for the plant's answer.

    """

    def __init__(self, timeout: float):
        self.timeout = timeout
        self._inbox: 'queue.SimpleQueue' = queue.SimpleQueue()

    def forward(self, service: LiveService, request) -> Any:
        """Hand ``request`` over and wait for the answer (a server thread only)."""
        future: concurrent.futures.Future = concurrent.futures.Future()
        self._inbox.put((service, request, future))
        try:
            return future.result(timeout=self.timeout)
        except concurrent.futures.TimeoutError:
            raise ServiceCallError(f'no answer from {service.name} within '
                                   f'{self.timeout:g} s') from None

    def take(self) -> List[Tuple[LiveService, Any, Any]]:
        """Return the calls waiting: (service, request, future), oldest first."""
        out = []
        while True:
            try:
                out.append(self._inbox.get_nowait())
            except queue.Empty:
                return out
