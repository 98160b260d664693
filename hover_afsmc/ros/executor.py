"""A lean single-threaded executor for the loop's nodes: one rcl wait set, batched takes.

What rclpy's executors do, without their per-callback machinery: the wait set is built
once per change of the nodes' entities and refilled before each wait; every ready
subscription is drained (all queued messages in one wake-up), timers and services are
served, and a subscription callback that takes two arguments gets the message info
(source and receive timestamps), which the EventsExecutor of this rclpy cannot deliver.
Guard conditions, clients and waitables (QoS event handlers) are not served: the nodes of
this package use none.
"""

import math
import time
from typing import Optional

import rclpy
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.subscription import Subscription

InvalidHandle = _rclpy.InvalidHandle
RCLError = _rclpy.RCLError

#: s between looks at the services: a parameter call is answered within this.
SERVICE_PERIOD = 0.02


class LoopExecutor:
    """Spin nodes on one thread until a stop condition.

    Parameters
    ----------
    context : rclpy.Context, optional
        The context of the nodes (default: rclpy's default context).
    min_period : float
        s between two wake-ups at least: a node off the loop's critical path (the
        recorder, a reference generator publishing ahead) then takes its messages in
        batches, and costs the machine one wake-up per batch instead of one per message.

    """

    def __init__(self, context=None, min_period=0.0):
        self._context = context or rclpy.get_default_context()
        self.min_period = float(min_period)
        self._last_wake = 0.0
        self._nodes: list = []
        self._signature = None
        self._ws = None
        self._services: list = []
        self._by_pointer: dict = {}
        self._timers_by_pointer: dict = {}
        self._services_by_pointer: dict = {}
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
        subs, timers, services = [], [], []
        for node in self._nodes:
            subs.extend(node.subscriptions)
            timers.extend(node.timers)
            services.extend(node.services)
        handle = self._context.handle
        self._ws = _rclpy.WaitSet(len(subs), 0, len(timers), 0, 0, 0, handle)
        self._ws_services = _rclpy.WaitSet(0, 0, 0, 0, len(services), 0, handle)
        self._services = services
        self._sub_handles = [s.handle for s in subs]
        self._timer_handles = [t.handle for t in timers]
        # Per subscription, what draining it needs, bound once.
        self._by_pointer = {
            s.handle.pointer: (s.handle.take_message, s.msg_type, s.raw, s.callback,
                               s._callback_type is Subscription.CallbackType.WithMessageInfo)
            for s in subs}
        self._timers_by_pointer = {t.handle.pointer: t for t in timers}
        self._services_by_pointer = {s.handle.pointer: s for s in services}

    def _current_signature(self):
        """Identify the entities of every node (a timer destroyed and made anew differs)."""
        return tuple((tuple(map(id, n._subscriptions)), tuple(map(id, n._timers)),
                      tuple(map(id, n._services))) for n in self._nodes)

    def _housekeeping(self) -> None:
        """Pick up new entities and answer the services (every SERVICE_PERIOD s)."""
        signature = self._current_signature()
        if signature != self._signature:
            self._rebuild()
            self._signature = signature
        self._serve_services()

    def spin_once(self, timeout_sec: Optional[float] = None) -> None:
        """Wait for work (up to ``timeout_sec``; None = forever) and do all that is ready.

        Services (parameters, the plant's fault injection) and new entities are looked at
        every ``SERVICE_PERIOD`` s, not on every wake-up: each node has seven services,
        and adding them all to every wait cost more than the loop's own messages.
        """
        now = time.monotonic()
        if self.min_period > 0.0:
            rest = self._last_wake + self.min_period - now
            if rest > 0.0:
                time.sleep(rest)
                now += rest
            self._last_wake = now
        if now >= self._next_services:
            self._next_services = now + SERVICE_PERIOD
            self._housekeeping()
        if timeout_sec is None or timeout_sec > SERVICE_PERIOD:
            timeout_sec = SERVICE_PERIOD
        ws = self._ws
        try:
            self._fill(ws)
        except (InvalidHandle, RCLError):
            # An entity was destroyed since the last look (a timer replaced by a new one).
            self._signature = self._current_signature()
            self._rebuild()
            ws = self._ws
            self._fill(ws)
        ws.wait(int(timeout_sec * 1e9))
        if self._timer_handles:
            for ptr in ws.get_ready_entities('timer'):
                tmr = self._timers_by_pointer.get(ptr)
                if tmr is not None and tmr.handle.is_timer_ready():
                    tmr.handle.call_timer()
                    tmr.callback()
        by_pointer = self._by_pointer
        for ptr in ws.get_ready_entities('subscription'):
            entry = by_pointer.get(ptr)
            if entry is None:
                continue
            take, msg_type, raw, callback, with_info = entry
            got = take(msg_type, raw)
            while got is not None:
                if with_info:
                    callback(got[0], got[1])
                else:
                    callback(got[0])
                got = take(msg_type, raw)

    def _fill(self, ws) -> None:
        ws.clear_entities()
        for h in self._sub_handles:
            ws.add_subscription(h)
        for h in self._timer_handles:
            ws.add_timer(h)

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
            srv = self._services_by_pointer.get(ptr)
            if srv is None:
                continue
            while True:
                request, header = srv.handle.service_take_request(srv.srv_type.Request)
                if header is None:
                    break
                response = srv.callback(request, srv.srv_type.Response())
                srv.send_response(response, header)

    def spin_until_future_complete(self, future, timeout_sec: Optional[float] = None) -> None:
        """Spin until ``future`` is done, the context goes down or ``timeout_sec`` passes.

        The future and the context are looked at every SERVICE_PERIOD s: a stop is noticed
        within that, and a wake-up for one message costs no more than it must.
        """
        end = math.inf if timeout_sec is None else time.monotonic() + timeout_sec
        check = 0.0
        while True:
            now = time.monotonic()
            if now >= check:
                if future.done() or not self._context.ok() or now >= end:
                    return
                check = now + SERVICE_PERIOD
            self.spin_once(SERVICE_PERIOD)

    def shutdown(self, timeout_sec=None) -> bool:
        """Forget the nodes (rclpy's Executor API)."""
        self._nodes = []
        self._signature = None
        return True
