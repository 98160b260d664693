"""A lean single-threaded executor for the loop's nodes: one rcl wait set, batched takes.

What rclpy's executors do, without their per-callback machinery: the wait set is built
once per change of the nodes' entities and refilled before each wait; every ready
subscription is drained (all queued messages in one wake-up), timers and services are
served, and a subscription callback that takes two arguments gets the message info
(source and receive timestamps), which the EventsExecutor of this rclpy cannot deliver.
Guard conditions, clients and waitables (QoS event handlers) are not served: the nodes of
this package use none.
"""

import time
from typing import Optional

import rclpy
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.subscription import Subscription

#: s between looks at the services: a parameter call is answered within this.
SERVICE_PERIOD = 0.02


class LoopExecutor:
    """Spin nodes on one thread until a stop condition.

    Parameters
    ----------
    context : rclpy.Context, optional
        The context of the nodes (default: rclpy's default context).

    """

    def __init__(self, context=None):
        self._context = context or rclpy.get_default_context()
        self._nodes: list = []
        self._signature = None
        self._ws = None
        self._subs: list = []
        self._timers: list = []
        self._services: list = []
        self._by_pointer: dict = {}
        self._ws_services = None
        self._sub_handles: list = []
        self._timer_handles: list = []
        self._next_services = 0.0

    def add_node(self, node) -> bool:
        """Add a node; its entities are served from the next wait on."""
        if node in self._nodes:
            return False
        self._nodes.append(node)
        self._signature = None
        return True

    def remove_node(self, node) -> None:
        """Stop serving a node."""
        if node in self._nodes:
            self._nodes.remove(node)
            self._signature = None

    def get_nodes(self) -> list:
        """Return the nodes served."""
        return list(self._nodes)

    def _rebuild(self) -> None:
        """Collect the entities of every node and size the wait sets for them."""
        self._subs, self._timers, self._services = [], [], []
        for node in self._nodes:
            self._subs.extend(node.subscriptions)
            self._timers.extend(node.timers)
            self._services.extend(node.services)
        handle = self._context.handle
        self._ws = _rclpy.WaitSet(len(self._subs), 0, len(self._timers), 0, 0, 0, handle)
        self._ws_services = _rclpy.WaitSet(0, 0, 0, 0, len(self._services), 0, handle)
        self._by_pointer = {}
        for sub in self._subs:
            with_info = sub._callback_type is Subscription.CallbackType.WithMessageInfo
            self._by_pointer[sub.handle.pointer] = (sub, with_info)
        for tmr in self._timers:
            self._by_pointer[tmr.handle.pointer] = tmr
        for srv in self._services:
            self._by_pointer[srv.handle.pointer] = srv
        self._sub_handles = [s.handle for s in self._subs]
        self._timer_handles = [t.handle for t in self._timers]

    def _current_signature(self):
        return tuple((len(n._subscriptions), len(n._timers), len(n._services))
                     for n in self._nodes)

    def spin_once(self, timeout_sec: Optional[float] = None) -> None:
        """Wait for work (up to ``timeout_sec``; None = forever) and do all that is ready.

        Services (parameters, the plant's fault injection) are looked at every
        ``SERVICE_PERIOD`` s, not on every wake-up: each node has seven, and adding them
        all to every wait cost more than the loop's own messages.
        """
        signature = self._current_signature()
        if signature != self._signature:
            self._rebuild()
            self._signature = signature
        now = time.monotonic()
        if now >= self._next_services:
            self._next_services = now + SERVICE_PERIOD
            self._serve_services()
            if timeout_sec is None or timeout_sec > SERVICE_PERIOD:
                timeout_sec = SERVICE_PERIOD
        ws = self._ws
        ws.clear_entities()
        for h in self._sub_handles:
            ws.add_subscription(h)
        for h in self._timer_handles:
            ws.add_timer(h)
        ws.wait(-1 if timeout_sec is None else int(timeout_sec * 1e9))
        if not self._context.ok():
            return
        by_pointer = self._by_pointer
        if self._timer_handles:
            for ptr in ws.get_ready_entities('timer'):
                tmr = by_pointer.get(ptr)
                if tmr is not None and tmr.handle.is_timer_ready():
                    tmr.handle.call_timer()
                    tmr.callback()
        for ptr in ws.get_ready_entities('subscription'):
            entry = by_pointer.get(ptr)
            if entry is None:
                continue
            sub, with_info = entry
            take, msg_type, raw, callback = sub.handle.take_message, sub.msg_type, sub.raw, \
                sub.callback
            while True:
                got = take(msg_type, raw)
                if got is None:
                    break
                if with_info:
                    callback(got[0], got[1])
                else:
                    callback(got[0])

    def _serve_services(self) -> None:
        """Answer every pending service request (no wait)."""
        if not self._services:
            return
        ws = self._ws_services
        ws.clear_entities()
        for srv in self._services:
            ws.add_service(srv.handle)
        ws.wait(0)
        for ptr in ws.get_ready_entities('service'):
            srv = self._by_pointer.get(ptr)
            if srv is None:
                continue
            while True:
                request, header = srv.handle.service_take_request(srv.srv_type.Request)
                if header is None:
                    break
                response = srv.callback(request, srv.srv_type.Response())
                srv.send_response(response, header)

    def spin_until_future_complete(self, future, timeout_sec: Optional[float] = None) -> None:
        """Spin until ``future`` is done, the context goes down or ``timeout_sec`` passes."""
        end = None if timeout_sec is None else time.monotonic() + timeout_sec
        while self._context.ok() and not future.done():
            wait = 0.1 if end is None else min(0.1, end - time.monotonic())
            if wait < 0:
                return
            self.spin_once(wait)

    def shutdown(self, timeout_sec=None) -> bool:
        """Forget the nodes (rclpy's Executor API)."""
        self._nodes = []
        self._signature = None
        return True
