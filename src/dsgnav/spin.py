"""`TakeLoop`: a light spin for a node of subscriptions, services and clients.

rclpy's single-threaded executor rebuilds its wait set in Python on every wake-up and
takes one message per wake-up and callback, the largest CPU user of a lockstep step in
the processes that only listen (the recorder, the launcher: `dsgnav bench loop`). Its
events executor is cheaper, but this rclpy's cannot call subscription callbacks that
take the message info (where a bag's receive times come from). `TakeLoop` does the
executor's work for the entities such a node has, in a fraction of the CPU:

- one wait set, built once and refilled with the same handles on every wait, holds the
  node's subscriptions, services and clients;
- each wake-up takes every message a ready subscription holds, subscription by
  subscription in the order they were created, and calls its callback as the executor
  does (with the message info where the callback takes it); requests are answered and
  responses complete their futures as the executor does it;
- the QoS event handlers (incompatible QoS or type: a warning) are polled every
  `EVENT_PERIOD_S` rather than on every wait;
- with `take_period_s`, a loop that took something waits that long before it takes
  again: DDS keeps what arrives meanwhile in the reader's queue, stamped on arrival, and
  one wake-up for several messages costs less CPU than one wake-up per message. For
  nodes off the lockstep's critical path only (a recorder, a launcher following the
  status), and with queues deep enough to hold a period's messages.

Timers, guard conditions and other waitables are not served: a node with any is refused
(ValueError). Entities created after the loop are not served either. Callbacks run in
the thread that calls `spin_once`, one at a time.
"""

from __future__ import annotations

import time
from typing import Any


class TakeLoop:
    """Spins one node (see the module docstring)."""

    EVENT_PERIOD_S = 0.25

    def __init__(self, node: Any, take_period_s: float = 0.0) -> None:
        from rclpy.event_handler import EventHandler
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
        from rclpy.subscription import Subscription

        if list(node.timers) or list(node.guards):
            raise ValueError(f"{node.get_name()}: TakeLoop serves no timers or guard conditions")
        waitables = list(node.waitables)
        self.events = [w for w in waitables if isinstance(w, EventHandler)]
        if len(self.events) != len(waitables):
            raise ValueError(f"{node.get_name()}: TakeLoop serves no waitables but QoS events")
        self.subs = list(node.subscriptions)
        self.services = list(node.services)
        self.clients = list(node.clients)
        self.take_period_s = float(take_period_s)
        with_info = Subscription.CallbackType.WithMessageInfo
        self._subs = {s.handle.pointer: (s, s._callback_type == with_info) for s in self.subs}
        self._services = {s.handle.pointer: s for s in self.services}
        self._clients = {c.handle.pointer: c for c in self.clients}
        context = node.context.handle
        self._wait_set = _rclpy.WaitSet(
            len(self.subs), 0, 0, len(self.clients), len(self.services), 0, context
        )
        self._event_set = _rclpy.WaitSet(0, 0, 0, 0, 0, len(self.events), context)
        self._next_events = 0.0
        self._next_take = 0.0

    def spin_once(self, timeout_s: float) -> int:
        """Wait up to `timeout_s` (after the rest of a take period) for messages, requests
        or responses and handle them all; how many there were."""
        delay = self._next_take - time.monotonic()
        if delay > 0:
            time.sleep(delay)  # let messages gather (see take_period_s)
        ws = self._wait_set
        ws.clear_entities()
        for sub in self.subs:
            ws.add_subscription(sub.handle)
        for cli in self.clients:
            ws.add_client(cli.handle)
        for srv in self.services:
            ws.add_service(srv.handle)
        ws.wait(max(0, round(timeout_s * 1e9)))
        handled = 0
        for pointer in ws.get_ready_entities("subscription"):
            sub, with_info = self._subs[pointer]
            take, msg_type, raw, callback = (
                sub.handle.take_message,
                sub.msg_type,
                sub.raw,
                sub.callback,
            )
            while (got := take(msg_type, raw)) is not None:  # all it holds
                if with_info:
                    callback(*got)
                else:
                    callback(got[0])
                handled += 1
        for pointer in ws.get_ready_entities("client"):
            handled += self._complete(self._clients[pointer])
        for pointer in ws.get_ready_entities("service"):
            handled += self._serve(self._services[pointer])
        now = time.monotonic()
        if now >= self._next_events:
            self._next_events = now + self.EVENT_PERIOD_S
            self._poll_events()
        if handled and self.take_period_s > 0:
            self._next_take = time.monotonic() + self.take_period_s
        return handled

    @staticmethod
    def _serve(srv: Any) -> int:
        """Answer one request (rclpy's Executor._take_service)."""
        request, header = srv.handle.service_take_request(srv.srv_type.Request)
        if header is None:
            return 0
        srv.send_response(srv.callback(request, srv.srv_type.Response()), header)
        return 1

    @staticmethod
    def _complete(cli: Any) -> int:
        """Complete the future of one response (rclpy's Executor._take_client)."""
        header, response = cli.handle.take_response(cli.srv_type.Response)
        if header is None:
            return 0
        try:
            future = cli.get_pending_request(header.request_id.sequence_number)
        except KeyError:  # the request was cancelled
            return 1
        future.set_result(response)
        return 1

    def _poll_events(self) -> None:
        if not self.events:
            return
        es = self._event_set
        es.clear_entities()
        for w in self.events:
            w.add_to_wait_set(es)
        es.wait(0)
        for w in self.events:
            if w.is_ready(es):
                _run(w.execute(w.take_data()))


def _run(coro: Any) -> None:
    """Run a coroutine that awaits nothing pending (an event handler's `execute`)."""
    try:
        coro.send(None)
    except StopIteration:
        pass
    else:  # pragma: no cover (rclpy's event handlers call plain functions)
        coro.close()
