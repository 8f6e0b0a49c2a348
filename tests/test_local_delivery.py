"""Local delivery between the nodes of one process (the node container's transport), with a
reader outside it over DDS: every message once, in order, and nothing lost outside."""

from __future__ import annotations

import time

import pytest
import rclpy
from rclpy.experimental import EventsExecutor
from sensor_msgs.msg import JointState

from wam_description import local_delivery, loop_messages, names
from wam_description.fixed_layout import subscribe
from wam_description.local_delivery import LocalDelivery, LocalPublisher
from wam_description.node_support import LOOP_PUBLISHED, loop_received


@pytest.fixture
def delivery(monkeypatch, rclpy_context, namespace):
    """An active delivery with its executor, and a factory of nodes in the test namespace."""
    active = LocalDelivery()
    monkeypatch.setattr(local_delivery, "_active", active)
    active.executor = EventsExecutor()
    nodes = []

    def make(name: str):
        node = rclpy.create_node(name, namespace=namespace)
        active.executor.add_node(node)
        nodes.append(node)
        return node

    yield active, make
    active.executor.shutdown(timeout_sec=1.0)
    for node in nodes:
        node.destroy_node()


def spin_until(executor, condition, timeout: float = 10.0) -> None:
    end = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < end, "timed out"
        executor.spin_once(timeout_sec=0.01)


def test_each_message_once_in_order_inside_and_over_dds_outside(delivery, ros_node):
    active, make = delivery
    early, late = [], []
    subscriber = make("early_subscriber")  # before the publisher: its DDS reader goes later
    assert subscribe(subscriber, loop_messages.joint_states(), names.JOINT_STATES_TOPIC,
                     early.append, loop_received()) is not None  # fmt: skip
    publisher = LocalPublisher(make("publisher"), JointState, names.JOINT_STATES_TOPIC,
                               LOOP_PUBLISHED)  # fmt: skip
    assert list(subscriber.subscriptions) == []  # replaced by local delivery
    assert subscribe(make("late_subscriber"), loop_messages.joint_states(),
                     names.JOINT_STATES_TOPIC, late.append, loop_received()) is None  # fmt: skip
    outside = []  # the test's own node: a plain reliable reader, spun by its own executor
    ros_node.create_subscription(JointState, names.JOINT_STATES_TOPIC, outside.append,
                                 LOOP_PUBLISHED)  # fmt: skip
    observer = EventsExecutor()
    observer.add_node(ros_node)
    try:
        spin_until(active.executor, lambda: publisher.publisher.get_subscription_count() == 1)
        writer = loop_messages.joint_states().writer()
        for k in range(200):
            writer.stamp(k, 0)
            writer["position"][:] = k
            publisher.publish(writer.serialized())
            active.executor.spin_once(timeout_sec=0.0)
        spin_until(active.executor, lambda: len(early) == len(late) == 200)
        spin_until(observer, lambda: len(outside) == 200)
    finally:
        observer.shutdown(timeout_sec=1.0)
    for received in (early, late, outside):
        assert [m.header.stamp.sec for m in received] == list(range(200))
        assert [float(m.position[0]) for m in received] == [float(k) for k in range(200)]
    assert publisher.get_subscription_count() == 3  # two inside, one outside
    active.executor.spin_once(timeout_sec=0.2)
    assert len(early) == len(late) == 200  # no second copy over DDS


def test_a_failing_subscriber_is_reported_and_the_others_go_on(delivery, capfd):
    active, make = delivery
    received = []

    def failing(msg) -> None:
        if msg.header.stamp.sec == 3:
            raise ValueError("a subscriber's bug")
        received.append(msg.header.stamp.sec)

    publisher = LocalPublisher(make("publisher"), JointState, names.JOINT_STATES_TOPIC,
                               LOOP_PUBLISHED)  # fmt: skip
    subscribe(make("subscriber"), loop_messages.joint_states(), names.JOINT_STATES_TOPIC,
              failing, loop_received())  # fmt: skip
    writer = loop_messages.joint_states().writer()
    for k in range(6):
        writer.stamp(k, 0)
        publisher.publish(writer.serialized())
    spin_until(active.executor, lambda: len(received) == 5)
    assert received == [0, 1, 2, 4, 5] and active.failures == 1
    assert "a subscriber's bug" in capfd.readouterr().err


def test_without_an_active_delivery_everything_goes_over_dds(rclpy_context, namespace):
    assert local_delivery.active() is None  # a single-node process
    node = rclpy.create_node("plain", namespace=namespace)
    try:
        publisher = LocalPublisher(node, JointState, names.JOINT_STATES_TOPIC, LOOP_PUBLISHED)
        subscription = subscribe(node, loop_messages.joint_states(), names.JOINT_STATES_TOPIC,
                                 lambda _: None, loop_received())  # fmt: skip
        assert subscription is not None and publisher.local == []
        end = time.monotonic() + 10.0  # its own DDS reader matches the publisher
        while publisher.get_subscription_count() != 1:
            assert time.monotonic() < end, "the DDS reader never matched"
            time.sleep(0.01)
    finally:
        node.destroy_node()
