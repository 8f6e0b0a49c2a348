"""In-process delivery of serialized messages between the nodes that share one process.

The Python counterpart of rclcpp's intra-process communication, for the node container
(``wam_bringup node_container``, :func:`~wam_description.node_support.run_node` with
``local_delivery=True``). Over DDS, a message from one node of a process to another costs
the process a publish, a listener event and a take (~50 µs of CPU per message on the 2-core
reference machine, README: process layout), several times per 1 kHz cycle. With local delivery:

* a :class:`LocalPublisher` hands each message (its serialized bytes, immutable) to the
  subscribers of its topic in the same process as an executor task, so a subscriber runs
  after the publishing callback has returned, as with DDS (no re-entrancy);
* it publishes over DDS only while a subscriber outside the process is matched (a recorder,
  ``ros2 topic echo``, another process), so the wire, the graph and every outside reader are
  as before;
* a subscription of :func:`~wam_description.fixed_layout.subscribe` to a topic that a node
  of the process publishes has no DDS reader: it gets that node's messages only. (Of a topic
  of the loop, the node that publishes it is its only legitimate source.)

Without an active delivery (every single-node process), publishers and subscriptions are the
plain rclpy ones.
"""

from __future__ import annotations

import traceback
from collections.abc import Callable
from typing import Any

Deliver = Callable[[bytes], None]

_active: LocalDelivery | None = None


class LocalDelivery:
    """The process' registry of local publishers and subscribers, by resolved topic name."""

    def __init__(self) -> None:
        self.executor: Any = None  # set once the process' executor exists
        self.subscribers: dict[str, list[Deliver]] = {}
        self.published: set[str] = set()
        self._readers: dict[str, list[tuple[Any, Any]]] = {}  # DDS readers to replace
        self.failures = 0

    def add_subscriber(self, topic: str, deliver: Deliver, node: Any = None,
                       subscription: Any = None) -> None:  # fmt: skip
        """``deliver`` gets the topic's local messages; ``subscription`` (of ``node``), its
        DDS reader, is destroyed once a local publisher of the topic appears."""
        self.subscribers.setdefault(topic, []).append(deliver)
        if subscription is not None:
            self._readers.setdefault(topic, []).append((node, subscription))

    def add_publisher(self, topic: str) -> list[Deliver]:
        """Register a local publisher of ``topic``: its subscribers (a live list)."""
        self.published.add(topic)
        for node, subscription in self._readers.pop(topic, []):
            node.destroy_subscription(subscription)
        return self.subscribers.setdefault(topic, [])

    def post(self, deliver: Deliver, data: bytes) -> None:
        """Run ``deliver(data)`` as a task of the executor."""
        self.executor.create_task(self._guarded, deliver, data)

    def _guarded(self, deliver: Deliver, data: bytes) -> None:
        # An exception escaping an EventsExecutor task crashes the process (segfault), so it
        # is printed and counted here instead.
        try:
            deliver(data)
        except Exception:
            self.failures += 1
            traceback.print_exc()


def activate() -> LocalDelivery:
    """Local delivery for the nodes created from now on in this process."""
    global _active
    _active = LocalDelivery()
    return _active


def active() -> LocalDelivery | None:
    return _active


class LocalPublisher:
    """A publisher of serialized messages (``bytes``) that delivers them to the process'
    own subscribers of the topic directly when local delivery is active (module docstring),
    and over DDS to the others."""

    def __init__(self, node: Any, msg_type: type, topic: str, qos: Any) -> None:
        self.publisher = node.create_publisher(msg_type, topic, qos)
        self.delivery = active()
        self.local: list[Deliver] = (
            [] if self.delivery is None else self.delivery.add_publisher(self.publisher.topic_name)
        )

    def publish(self, data: bytes) -> None:
        for deliver in self.local:
            self.delivery.post(deliver, data)
        if not self.local or self.publisher.get_subscription_count():
            self.publisher.publish(data)

    def get_subscription_count(self) -> int:
        """Subscribers outside the process (matched over DDS) and inside it."""
        return self.publisher.get_subscription_count() + len(self.local)
