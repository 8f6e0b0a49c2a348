"""Intra-process delivery between the nodes of one process, on stand-ins of rclpy nodes."""

from types import SimpleNamespace

import numpy as np
import pytest
from sensor_msgs.msg import JointState

from wam_description import intra_process, loop_messages, names
from wam_description.fixed_layout import subscribe


class DdsPublisher:
    def __init__(self, topic: str, readers: int = 2, qos=None, event_callbacks=None) -> None:
        self.topic_name, self.sent, self.readers = topic, [], readers  # e.g. a recorder and
        if qos is not None:  # `ros2 topic echo`
            self.qos_profile = qos
        self.event_callbacks = event_callbacks
        self.count_calls = 0

    def publish(self, msg) -> None:
        self.sent.append(msg)

    def get_subscription_count(self) -> int:
        self.count_calls += 1
        return self.readers

    def match(self, readers: int) -> None:
        """Readers (un)matched: the executor delivers the publisher's matched event."""
        self.readers = readers
        self.event_callbacks.matched(SimpleNamespace(current_count=readers))


class Node:
    """What intra_process and fixed_layout.subscribe use of an rclpy node."""

    def __init__(self, namespace: str = "/ns") -> None:
        self.namespace, self.dds_subscriptions = namespace, []

    def resolve_topic_name(self, topic: str) -> str:
        return topic if topic.startswith("/") else f"{self.namespace}/{topic}"

    def create_publisher(self, msg_type, topic: str, qos, event_callbacks=None) -> DdsPublisher:
        return DdsPublisher(self.resolve_topic_name(topic), event_callbacks=event_callbacks)

    def create_subscription(self, msg_type, topic: str, callback, qos, raw: bool):
        self.dds_subscriptions.append((self.resolve_topic_name(topic), callback))
        return object()


@pytest.fixture
def registry(monkeypatch):
    """A fresh process registry with intra-process delivery on."""
    monkeypatch.setattr(intra_process, "_STATE", intra_process._Registry())
    intra_process.enable()
    return intra_process._STATE


def joint_states(position) -> bytes:
    writer = loop_messages.joint_states().writer()
    writer["position"][:] = position
    return writer.serialized()


def test_off_by_default_everything_goes_over_dds(monkeypatch):
    monkeypatch.setattr(intra_process, "_STATE", intra_process._Registry())
    node = Node()
    pub = intra_process.publisher(node, JointState, "joint_states", 1)
    subscribe(node, loop_messages.joint_states(), "joint_states", print, 1)
    assert [t for t, _ in node.dds_subscriptions] == ["/ns/joint_states"]
    assert intra_process.connect() == []
    data = joint_states([0.1, 0.2, 0.3, 0.4])
    pub.publish(data)
    assert pub.publisher.sent == [data] and pub.local == []


def test_a_topic_published_in_the_process_is_delivered_in_process_and_over_dds(registry):
    driver, estimator = Node(), Node()
    received = []
    subscribe(estimator, loop_messages.joint_states(), "joint_states", received.append, 1)
    pub = intra_process.publisher(driver, JointState, "joint_states", 1)  # made after
    assert intra_process.connect() == ["/ns/joint_states"]
    assert estimator.dds_subscriptions == []  # no DDS reader: it would get each one twice
    assert pub.get_subscription_count() == 3  # the two DDS readers and the estimator
    data = joint_states([0.1, 0.2, 0.3, 0.4])
    pub.publish(data)  # from a timer (not a loop callback): delivered at once
    assert pub.publisher.sent == [data]
    assert len(received) == 1
    np.testing.assert_array_equal(received[0].position, [0.1, 0.2, 0.3, 0.4])
    assert list(received[0].name) == list(names.JOINT_NAMES)


def test_a_topic_nobody_in_the_process_publishes_stays_a_dds_subscription(registry):
    node = Node()
    received = []
    subscribe(node, loop_messages.joint_states(), "/other/joint_states", received.append, 1)
    intra_process.publisher(node, JointState, "joint_states", 1)  # another topic
    assert intra_process.connect() == []
    [(topic, callback)] = node.dds_subscriptions
    assert topic == "/other/joint_states"
    callback(joint_states([1.0, 2.0, 3.0, 4.0]))
    np.testing.assert_array_equal(received[0].position, [1.0, 2.0, 3.0, 4.0])


def test_deliveries_run_in_order_after_the_publishing_callback_returns(registry):
    """A chain sensors → a → b (a and b in-process): no callback runs inside another, and
    each one's messages go out in the order published."""
    node, log, depth = Node(), [], [0]
    sensors = node  # the DDS input (e.g. the simulator's counts)
    pub_a = intra_process.publisher(node, JointState, "a", 1)
    pub_b = intra_process.publisher(node, JointState, "b", 1)

    def traced(name, then=None):
        def callback(msg):
            depth[0] += 1
            log.append((name, depth[0], float(msg.position[0])))
            if then is not None:
                then(msg)
            depth[0] -= 1

        return callback

    def on_sensors(msg):
        pub_a.publish(joint_states([1.0, 0, 0, 0]))
        pub_a.publish(joint_states([2.0, 0, 0, 0]))
        log.append(("sensors done", depth[0], 0.0))

    layout = loop_messages.joint_states()
    subscribe(sensors, layout, "sensors", traced("sensors", on_sensors), 1)

    def on_a(msg):
        pub_b.publish(joint_states([msg.position[0] * 10, 0, 0, 0]))

    subscribe(node, layout, "a", traced("a", on_a), 1)
    subscribe(node, layout, "b", traced("b"), 1)
    intra_process.connect()
    [(_, from_dds)] = sensors.dds_subscriptions
    from_dds(joint_states([0.0, 0, 0, 0]))
    assert log == [
        ("sensors", 1, 0.0),
        ("sensors done", 1, 0.0),
        ("a", 1, 1.0),
        ("a", 1, 2.0),
        ("b", 1, 10.0),
        ("b", 1, 20.0),
    ]
    assert not registry.queue and not registry.dispatching


def test_an_exception_in_a_delivery_leaves_nothing_queued(registry):
    node = Node()
    pub = intra_process.publisher(node, JointState, "a", 1)

    def fails(msg):
        raise RuntimeError("callback failed")

    subscribe(node, loop_messages.joint_states(), "a", fails, 1)
    subscribe(node, loop_messages.joint_states(), "a", print, 1)
    intra_process.connect()
    with pytest.raises(RuntimeError, match="callback failed"):
        pub.publish(joint_states([0.0, 0, 0, 0]))
    assert not registry.queue and not registry.dispatching


def test_a_subscription_made_after_connect_is_matched_at_once(registry):
    node = Node()
    pub = intra_process.publisher(node, JointState, "a", 1)
    intra_process.connect()
    received = []
    subscribe(node, loop_messages.joint_states(), "a", received.append, 1)
    pub.publish(JointState(position=[5.0, 6.0, 7.0, 8.0]))  # a message object: serialized
    np.testing.assert_array_equal(received[0].position, [5.0, 6.0, 7.0, 8.0])
    assert node.dds_subscriptions == []


@pytest.mark.parametrize("durability", ["volatile", "transient_local"])
def test_without_a_dds_reader_nothing_is_written_to_dds_unless_latched(registry, durability):
    """As rclcpp: the inter-process write happens only while a DDS reader is matched (a
    recorder starting later gets every message from its match on); transient-local
    publishers always write, for late joiners."""
    from rclpy.qos import DurabilityPolicy, QoSProfile

    qos = QoSProfile(depth=1, durability=DurabilityPolicy[durability.upper()])
    driver, estimator, received = Node(), Node(), []
    driver.create_publisher = lambda msg_type, topic, q, event_callbacks: DdsPublisher(
        driver.resolve_topic_name(topic), readers=0, qos=qos, event_callbacks=event_callbacks
    )
    subscribe(estimator, loop_messages.joint_states(), "joint_states", received.append, 1)
    pub = intra_process.publisher(driver, JointState, "joint_states", qos)
    intra_process.connect()
    first, second = joint_states([0.1, 0.2, 0.3, 0.4]), joint_states([0.5, 0.6, 0.7, 0.8])
    pub.publish(first)
    pub.publisher.match(1)  # e.g. `ros2 bag record` matched
    pub.publish(second)
    pub.publisher.match(0)  # and stopped
    pub.publish(first)
    volatile = [second]
    assert pub.publisher.sent == (
        [first, second, first] if durability == "transient_local" else volatile
    )
    assert len(received) == 3  # in-process delivery does not depend on DDS readers


def test_the_matched_readers_are_counted_by_events_not_asked_at_each_message(registry):
    node = Node()
    pub = intra_process.publisher(node, JointState, "joint_states", 1)
    asked = pub.publisher.count_calls  # once, at creation: readers matched before any event
    assert pub.get_subscription_count() == 2
    pub.publisher.match(0)
    for _ in range(3):
        pub.publish(joint_states([0.0, 0, 0, 0]))
    assert pub.get_subscription_count() == 0 and pub.publisher.sent == []
    pub.publisher.match(1)
    assert pub.get_subscription_count() == 1
    assert pub.publisher.count_calls == asked == 1
