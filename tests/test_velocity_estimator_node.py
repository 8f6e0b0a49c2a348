"""velocity_estimator_node over DDS: same stamps, estimates on quantized motion, bad input."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import pytest
import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from wam_description import names
from wam_description.node_support import seconds
from wam_description.transmission import wam_transmission

T = 1e-3
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
TR = wam_transmission()
VELOCITY = np.array([0.3, -0.2, 0.5, 1.0])
START = np.array([0.1, 0.9, 0.2, 1.5])


def spin_until(node, done: Callable[[], bool], timeout: float = 20.0, what: str = "") -> None:
    end = time.monotonic() + timeout
    while not done():
        if time.monotonic() > end:
            pytest.fail(f"timed out waiting for {what or 'the estimator'}")
        rclpy.spin_once(node, timeout_sec=0.01)


def stamp(k: int) -> Time:
    ns = k * 1_000_000
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def measured(k: int) -> list[float]:
    q = START + VELOCITY * k * T
    counts = np.floor(TR.motor_positions(q) / TR.radians_per_count)
    return TR.joint_positions_from_counts(counts).tolist()


class Client:
    def __init__(self, node) -> None:
        self.node = node
        self.k = 0  # the newest sample index sent
        self.out: dict[int, JointState] = {}  # by sample index
        self.rejected: dict[str, int] = {}
        self.status: dict[str, str] = {}
        self.pub = node.create_publisher(JointState, names.JOINT_STATES_TOPIC, RELIABLE)
        node.create_subscription(
            JointState, names.JOINT_STATES_ESTIMATED_TOPIC, self.on_estimate, RELIABLE
        )
        node.create_subscription(DiagnosticArray, names.DIAGNOSTICS_TOPIC, self.on_diag, 100)

    def on_estimate(self, msg: JointState) -> None:
        self.out[round(seconds(msg.header.stamp) / T)] = msg

    def on_diag(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if "velocity_estimator_node" not in status.name:
                continue
            values = {kv.key: kv.value for kv in status.values}
            if status.name.endswith("input validation"):
                self.rejected = {k: int(v) for k, v in values.items()}
            else:
                self.status = values

    def send(self, k: int, position, names_=names.JOINT_NAMES, effort=(1.0, 2.0, 3.0, 4.0)):
        msg = JointState(name=list(names_), position=list(position), effort=list(effort))
        msg.header.stamp = stamp(k)
        self.pub.publish(msg)

    def exchange(self, k: int, position=None) -> JointState:
        self.k = k
        self.send(k, measured(k) if position is None else position)
        spin_until(self.node, lambda: k in self.out, what=f"the estimate of sample {k}")
        return self.out[k]


@pytest.fixture
def client(start_node, ros_node) -> Client:
    start_node("wam_drivers", "velocity_estimator_node")
    c = Client(ros_node)
    # generous limits: a loaded machine (the whole suite, other users) starts nodes slowly
    spin_until(ros_node, lambda: c.pub.get_subscription_count() > 0, 90.0, "the node")
    # samples may be lost before discovery completes: send new ones until one is answered
    end = time.monotonic() + 60
    while not c.out and time.monotonic() < end:
        c.k += 1
        c.send(c.k, measured(c.k))
        rclpy.spin_once(ros_node, timeout_sec=0.05)
    assert c.out, "no estimate within 60 s"
    spin_until(ros_node, lambda: c.k in c.out, what="the last warm-up sample")
    return c


def test_estimates_quantized_joint_ramps_with_the_input_stamps(client):
    for k in range(client.k + 1, 800):
        out = client.exchange(k)
    assert seconds(out.header.stamp) == pytest.approx(799 * T, abs=1e-12)
    assert list(out.name) == list(names.JOINT_NAMES)
    assert list(out.effort) == [1.0, 2.0, 3.0, 4.0]
    velocities = np.array([client.out[k].velocity for k in range(600, 800)])
    np.testing.assert_allclose(velocities.mean(axis=0), VELOCITY, atol=3e-3)
    np.testing.assert_allclose(out.position, START + VELOCITY * 799 * T, atol=2e-4)


def test_bad_input_is_rejected_and_counted(client):
    b = client.k + 20  # sample indices after the warm-up
    for k in range(client.k + 1, b):
        client.exchange(k)
    published = len(client.out)
    client.send(b, [0.1, 0.2, 0.3])  # wrong length
    client.send(b + 1, [0.1, float("nan"), 0.3, 0.4])  # not finite
    client.send(b + 2, measured(b + 2), names_=("a", "b", "c", "d"))  # wrong joints
    client.send(b - 1, measured(b - 1))  # repeated stamp: a duplicate, dropped
    client.send(b - 10, measured(b - 10))  # stale, out of order
    client.exchange(b + 3)  # a good sample still goes through
    spin_until(
        client.node,
        lambda: (
            client.rejected.get("rejected.joint_states") == 4
            and client.status.get("duplicates") == "1"
        ),
        what="4 rejections and 1 duplicate on /diagnostics",
    )
    assert len(client.out) == published + 1
    assert not any(k in client.out for k in (b, b + 1, b + 2))
    np.testing.assert_allclose(client.out[b + 3].velocity, VELOCITY, atol=0.15)


def test_a_gap_restarts_the_filter(client):
    for k in range(client.k + 1, 50):
        client.exchange(k)
    out = client.exchange(2000)  # 1.95 s later: beyond max_gap
    np.testing.assert_allclose(out.velocity, 0.0)  # restarted at the measurement
    np.testing.assert_allclose(out.position, measured(2000), atol=1e-12)
    spin_until(client.node, lambda: client.status.get("restarts") == "1", what="a restart")


def test_live_parameters_restart_the_filter_or_are_refused(client, parameters):
    for k in range(client.k + 1, 200):
        client.exchange(k)
    (result,) = parameters.set("velocity_estimator_node", estimator="kalman_cv")
    assert result.successful, result.reason
    out = client.exchange(200)  # a new filter: starts at the measurement, at rest
    np.testing.assert_allclose(out.velocity, 0.0)
    (result,) = parameters.set("velocity_estimator_node", **{"polynomial_fit.window": 2})
    assert not result.successful and "must exceed the degree" in result.reason
    (result,) = parameters.set("velocity_estimator_node", estimator="tachometer")
    assert not result.successful and "not one of" in result.reason
    for k in range(201, 400):
        out = client.exchange(k)
    np.testing.assert_allclose(out.velocity, VELOCITY, atol=0.1)  # kalman_cv, still running


def test_bad_start_up_parameter_stops_with_one_line(start_node):
    node = start_node(
        "wam_drivers", "velocity_estimator_node", "--ros-args", "-p", "measurement_noise:=none"
    )
    end = time.monotonic() + 20
    while node.alive() and time.monotonic() < end:
        time.sleep(0.1)
    assert not node.alive()
    lines = node.output().strip().splitlines()
    assert lines[-1].startswith("error: parameter measurement_noise"), lines
    assert "Traceback" not in node.output()
