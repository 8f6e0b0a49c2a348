"""``bag_recorder``: records topics into a rosbag2 MCAP bag, as ``ros2 bag record`` would.

For installs without rosbag2 (``ros2 bag`` is not on PyPI): serialized subscriptions
(``raw=True``, no deserialization on the hot path) written through the ``rosbags`` library
(:mod:`wam_bringup.bag`). Like ``ros2 bag record TOPIC...`` it subscribes to each listed topic
as soon as a publisher appears, with the publishers' reliability and durability (QoS
adaptation), and stamps each message with its receive time. SIGINT closes the bag, so a bag of
an interrupted run stays readable. ``/diagnostics`` reports messages recorded per topic.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from wam_bringup.bag import BagWriter
from wam_description.node_support import log_interfaces, publish_rejections_periodically, run_node
from wam_description.parameters import LiveParameters, Spec
from wam_description.rejections import InputError, RejectionCounter

NODE_NAME = "bag_recorder"
ALL_SUBSCRIBED = "subscribed to every topic"  # logged once, for scripts that wait for it
PARAMETERS = {
    "output": Spec("Bag directory to create (must not exist).", read_only=True),
    "topics": Spec("Topics to record (relative names resolve in the namespace).", read_only=True),
    "queue_depth": Spec("Subscription history depth per topic.", 1, 100_000, read_only=True),
    "discovery_period": Spec("How often (s) to look for publishers of missing topics.", 0.01, 10.0),
    "diagnostics_period": Spec("Period (s) of the counts on /diagnostics.", 0.01, 3600.0),
}


def message_class(type_name: str) -> type:
    """The rclpy message class of ``pkg/msg/Name``."""
    package, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


def adapted_qos(publishers: list[Any], depth: int) -> QoSProfile:
    """Reliable (and transient-local) only if every publisher offers it, as rosbag2 adapts."""
    reliable = all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in publishers)
    latched = all(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publishers)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


class BagRecorder(Node):
    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.rejections = RejectionCounter()
        self.params = LiveParameters(
            self, "wam_bringup", NODE_NAME, PARAMETERS, rejections=self.rejections
        )
        output = Path(self.params["output"])
        if not self.params["output"] or output.exists():
            raise InputError(f"parameter output: {output!r} must name a new directory")
        topics = self.params["topics"]
        if not topics or any(not t for t in topics):
            raise InputError("parameter topics: list the topics to record")
        self.pending = {self.resolve_topic_name(t) for t in topics}
        self.bag = BagWriter(output)
        publish_rejections_periodically(
            self, self.rejections, self.params["diagnostics_period"], {"recorded": self.bag.counts}
        )
        self.create_timer(self.params["discovery_period"], self.subscribe_new)
        log_interfaces(self)
        self.get_logger().info(f"recording {sorted(self.pending)} into {output}")
        self.subscribe_new()

    def subscribe_new(self) -> None:
        if not self.pending:
            return
        types = dict(self.get_topic_names_and_types())
        for topic in sorted(self.pending & set(types)):
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue
            type_name = types[topic][0]
            self.bag.add_topic(topic, type_name)
            self.create_subscription(
                message_class(type_name),
                topic,
                self._writer(topic),
                adapted_qos(publishers, self.params["queue_depth"]),
                raw=True,
            )
            self.pending.discard(topic)
            self.get_logger().info(f"recording {topic} ({type_name})")
        if not self.pending:
            self.get_logger().info(f"{ALL_SUBSCRIBED}: {len(self.bag.counts)} topics")

    def _writer(self, topic: str):
        clock, write = self.get_clock(), self.bag.write

        def record(data: bytes) -> None:
            write(topic, clock.now().nanoseconds, data)

        return record

    def destroy_node(self) -> None:
        self.bag.close()
        counts = ", ".join(f"{t}: {n}" for t, n in sorted(self.bag.counts.items()))
        self.get_logger().info(f"bag closed ({counts})")
        super().destroy_node()


def main() -> None:
    run_node(BagRecorder, executor_factory=EventsExecutor)
