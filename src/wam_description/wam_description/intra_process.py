"""Intra-process delivery of serialized messages between the nodes of one process.

rclcpp's intra-process communication, for rclpy (which has none): when several nodes share a
process (``wam_bringup node_container``, like a component container), a message one of them
publishes on a topic another of them subscribes to is handed to the subscriber's callback
in the process, without Fast DDS' intra-process path and the executor's take and dispatch,
which cost ~40 µs of CPU per message here (README: process layout). The publication over DDS
happens whenever a DDS reader is matched (as rclcpp publishes inter-process only when
``get_subscription_count()`` exceeds the intra-process subscriptions), so every other process
(recorders, ``ros2 topic echo``, the simulator) sees every message exactly as before, and a
topic nobody outside reads costs no DDS write; transient-local publishers always write, so
late joiners get their history.

Semantics, as rclcpp's with intra-process communication on:

* a subscription (through :func:`wam_description.fixed_layout.subscribe`) to a topic that a
  node of the process publishes (through :func:`publisher`) takes that node's messages
  in-process and creates no DDS reader: messages other processes publish on that topic do
  not reach it (each loop topic has one publisher), and ``ros2 topic info`` does not list it;
* every other subscription is a DDS subscription as without intra-process delivery;
* deliveries are queued and run in order after the callback that published returns (so no
  callback runs inside another), or at once when a timer or service callback published.

Intra-process delivery is off unless :func:`enable` is called before the nodes are made; it
matches publishers and subscriptions once every node exists (:func:`connect`, called by
``node_support.run_node``). On or off, a publisher made by :func:`publisher` writes to DDS
only while a DDS reader is matched (or transient local); it counts its readers by its
*matched* event, so no message costs a middleware query.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import Any

from rclpy.event_handler import PublisherEventCallbacks
from rclpy.qos import DurabilityPolicy
from rclpy.serialization import serialize_message

Callback = Callable[[bytes], None]


class IntraPublisher:
    """A DDS publisher that also hands each message to the process' subscribers of its
    topic (:attr:`local`, set by :func:`connect`). Other attributes are the publisher's.

    :attr:`readers` is the number of matched DDS readers, kept by the publisher's *matched*
    event (as the executor delivers it) instead of asking the middleware at each message
    (``get_subscription_count()``, ~1.6 µs a call, several per cycle in the loop).
    """

    def __init__(self, node: Any, msg_type: Any, topic: str, qos: Any) -> None:
        self.local: list[Callback] = []
        self.publisher = node.create_publisher(
            msg_type, topic, qos, event_callbacks=PublisherEventCallbacks(matched=self._matched)
        )
        self.readers = self.publisher.get_subscription_count()  # matched before any event
        qos = getattr(self.publisher, "qos_profile", None)
        self._latched = qos is not None and qos.durability == DurabilityPolicy.TRANSIENT_LOCAL

    def _matched(self, status: Any) -> None:
        self.readers = status.current_count

    def publish(self, msg: Any) -> None:
        if self._latched or self.readers:  # a DDS reader is matched
            self.publisher.publish(msg)
        if self.local:
            _deliver(self.local, msg if isinstance(msg, bytes) else serialize_message(msg))

    def get_subscription_count(self) -> int:
        """Matched DDS readers and in-process subscriptions (no middleware call)."""
        return self.readers + len(self.local)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.publisher, name)


class _Registry:
    """The process' intra-process publishers, subscriptions not yet matched, and queue."""

    def __init__(self) -> None:
        self.enabled = False
        self.connected = False
        self.dispatching = False
        self.queue: deque[tuple[Callback, bytes]] = deque()
        self.publishers: dict[str, list[IntraPublisher]] = {}
        self.pending: list[tuple[Callable[[], Any], str, Callback]] = []


_STATE = _Registry()


def enable() -> None:
    """Turn intra-process delivery on for the nodes made from now on in this process."""
    _STATE.enabled = True


def publisher(node: Any, msg_type: Any, topic: str, qos: Any) -> IntraPublisher:
    """``node.create_publisher(msg_type, topic, qos)`` as an :class:`IntraPublisher`: it
    writes to DDS only while a DDS reader is matched (or transient local), and delivers
    in-process too when intra-process delivery is on."""
    wrapped = IntraPublisher(node, msg_type, topic, qos)
    if _STATE.enabled:
        _STATE.publishers.setdefault(wrapped.topic_name, []).append(wrapped)
    return wrapped


def subscription(node: Any, topic: str, callback: Callback, create: Callable[[], Any]) -> Any:
    """A subscription of ``node`` to ``topic`` with ``callback`` (serialized messages):
    ``create()`` (the DDS subscription) when intra-process delivery is off; otherwise
    decided at :func:`connect` (in-process if a node of the process publishes the topic),
    every callback then running its deliveries after it (None is returned)."""
    if not _STATE.enabled:
        return create()
    name = node.resolve_topic_name(topic)
    _STATE.pending.append((create, name, callback))
    if _STATE.connected:
        connect()
    return None


def connect() -> list[str]:
    """Match the subscriptions made so far with the process' publishers; returns the topics
    now delivered in-process (none when intra-process delivery is off)."""
    _STATE.connected = True
    pending, _STATE.pending = _STATE.pending, []
    matched = []
    for create, name, callback in pending:
        local = _STATE.publishers.get(name)
        if local:
            for pub in local:
                pub.local.append(callback)
            matched.append(name)
        else:
            create()
    return sorted(set(matched))


def dispatched(callback: Callback) -> Callback:
    """``callback`` as a DDS subscription callback that runs the deliveries it causes
    after it returns."""

    def run(data: bytes) -> None:
        if _STATE.dispatching:  # a spin within a callback: the outer one delivers
            callback(data)
        else:
            _dispatch(callback, data)

    return run if _STATE.enabled else callback


def _deliver(callbacks: list[Callback], data: bytes) -> None:
    _STATE.queue.extend((callback, data) for callback in callbacks)
    if not _STATE.dispatching:  # published from a timer or service callback: deliver now
        _dispatch()


def _dispatch(first: Callback | None = None, data: bytes = b"") -> None:
    """Run ``first`` (if any), then every queued delivery in order, including those the
    deliveries cause; the queue is empty afterwards, also after an exception."""
    queue = _STATE.queue
    _STATE.dispatching = True
    try:
        if first is not None:
            first(data)
        while queue:
            callback, message = queue.popleft()
            callback(message)
    finally:
        _STATE.dispatching = False
        queue.clear()
