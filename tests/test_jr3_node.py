"""jr3_node over DDS: compensation, the calibrate service (RLS at rest, saved and reloaded),
rejection of an unexciting pose set, and every kind of bad input.

Readings come from the simulator's JR3 model (``wam_sim.sensors.ForceSensor``: the probe at
rest, the bias and seeded noise of config/wam_sim.yaml) at the poses of
``wam_drivers.poses.CALIBRATION_POSES``, published by the test as sim_node and the driver
would (raw reading first, then the joint state of the same stamp).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin
import pytest
import rclpy
import yaml
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from wam_description import names
from wam_description.model import shared_model
from wam_description.node_support import seconds
from wam_drivers.poses import CALIBRATION_POSES
from wam_interfaces.srv import CalibrateForceSensor
from wam_sim.sensors import ForceSensor, probe_inertia

T = 1e-3
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
BIAS = np.array([0.8, -0.5, 1.2, 0.02, -0.015, 0.005])  # config/wam_sim.yaml
NOISE = np.array([0.05, 0.05, 0.08, 0.002, 0.002, 0.002])
WAM = shared_model("pawn")


def spin_until(node, done: Callable[[], bool], timeout: float = 30.0, what: str = "") -> None:
    end = time.monotonic() + timeout
    while not done():
        if time.monotonic() > end:
            pytest.fail(f"timed out waiting for {what or 'jr3_node'}")
        rclpy.spin_once(node, timeout_sec=0.01)


def stamp(k: int) -> Time:
    ns = k * 1_000_000
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def vector(w) -> np.ndarray:
    return np.array([w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z])


class Sensor:
    """The simulator's JR3 with the probe at rest at joint angles q (seeded noise)."""

    def __init__(self, noise: bool) -> None:
        self.model = ForceSensor(
            WAM.model, probe_inertia("pawn"), BIAS, NOISE, np.random.default_rng(3)
        )
        self.model.noise_on = noise

    def reading(self, q) -> np.ndarray:
        zero = np.zeros(4)
        return self.model.reading(self.model.true_wrench(np.asarray(q, float), zero, zero, None))


class Client:
    def __init__(self, node) -> None:
        self.node = node
        self.k = 0
        self.compensated: dict[int, WrenchStamped] = {}
        self.contact: dict[int, WrenchStamped] = {}
        self.rejected: dict[str, int] = {}
        self.status: dict[str, str] = {}
        pub = node.create_publisher
        self.raw_pub = pub(WrenchStamped, names.FT_RAW_TOPIC, RELIABLE)
        self.state_pub = pub(JointState, names.JOINT_STATES_TOPIC, RELIABLE)
        sub = node.create_subscription
        sub(WrenchStamped, names.FT_COMPENSATED_TOPIC, self.on_compensated, RELIABLE)
        sub(WrenchStamped, names.FT_CONTACT_WRENCH_TOPIC, self.on_contact, RELIABLE)
        sub(DiagnosticArray, names.DIAGNOSTICS_TOPIC, self.on_diag, 100)

    def on_compensated(self, msg) -> None:
        self.compensated[round(seconds(msg.header.stamp) / T)] = msg

    def on_contact(self, msg) -> None:
        self.contact[round(seconds(msg.header.stamp) / T)] = msg

    def on_diag(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if "jr3_node" not in status.name:
                continue
            if status.name.endswith("input validation"):
                self.rejected = {kv.key: int(kv.value) for kv in status.values}
            else:
                self.status = {kv.key: kv.value for kv in status.values}

    def send_raw(self, k: int, wrench, frame: str = names.SENSOR_FRAME) -> None:
        msg = WrenchStamped()
        msg.header.stamp, msg.header.frame_id = stamp(k), frame
        f, t = msg.wrench.force, msg.wrench.torque
        f.x, f.y, f.z, t.x, t.y, t.z = (float(x) for x in wrench)
        self.raw_pub.publish(msg)

    def send_state(self, k: int, q) -> None:
        msg = JointState(name=list(names.JOINT_NAMES), position=[float(x) for x in q])
        msg.header.stamp = stamp(k)
        self.state_pub.publish(msg)

    def exchange(self, q, wrench) -> int:
        """One cycle: reading, then joint state; waits for the compensated output."""
        self.k += 1
        k = self.k
        self.send_raw(k, wrench)
        self.send_state(k, q)
        spin_until(self.node, lambda: k in self.contact, what=f"the output of cycle {k}")
        return k


@pytest.fixture
def client(ros_node) -> Client:
    return Client(ros_node)


def start(start_node, client: Client, path, *args: str):
    node = start_node(
        "wam_drivers", "jr3_node", "--ros-args", "-p", f"calibration_file:={path}", *args
    )
    # generous limits: a loaded machine (the whole suite, other users) starts nodes slowly
    spin_until(client.node, lambda: client.raw_pub.get_subscription_count() > 0, 90.0, "start")
    end = time.monotonic() + 60
    q = CALIBRATION_POSES[0]
    while not client.contact and time.monotonic() < end:  # until discovery is complete
        client.k += 1
        client.send_raw(client.k, np.zeros(6))
        client.send_state(client.k, q)
        rclpy.spin_once(client.node, timeout_sec=0.05)
    assert client.contact, "no output within 60 s"
    return node


def test_compensation_with_the_default_payload_leaves_the_bias(start_node, client, tmp_path):
    start(start_node, client, tmp_path / "none.yaml")
    sensor = Sensor(noise=False)
    for q in CALIBRATION_POSES[:4]:
        k = client.exchange(q, sensor.reading(q))
        compensated = client.compensated[k]
        assert compensated.header.frame_id == names.SENSOR_FRAME
        np.testing.assert_allclose(
            vector(compensated.wrench), BIAS, atol=1e-7
        )  # payloads.yaml: 1e-8 kg·m
        contact = client.contact[k]
        assert contact.header.frame_id == names.BASE_FRAME
        expected = WAM.frame_placement(q, names.SENSOR_FRAME).act(pin.Force(BIAS)).vector
        np.testing.assert_allclose(vector(contact.wrench), expected, atol=1e-7)


def calibrate(client: Client, poses, per_pose: int, min_samples: int, timeout: float):
    cli = client.node.create_client(CalibrateForceSensor, names.CALIBRATE_FORCE_SENSOR_SERVICE)
    assert cli.wait_for_service(timeout_sec=60.0)
    future = cli.call_async(CalibrateForceSensor.Request(min_samples=min_samples, timeout=timeout))
    sensor = Sensor(noise=True)
    time.sleep(0.2)  # the request reaches the node before the readings
    for q in poses:
        for _ in range(per_pose):
            if future.done():
                break
            client.exchange(q, sensor.reading(q))
    spin_until(client.node, future.done, timeout=timeout + 10, what="the calibration reply")
    return future.result()


def test_calibration_recovers_payload_and_bias_and_is_reloaded(start_node, client, tmp_path):
    path = tmp_path / "jr3.yaml"
    node = start(start_node, client, path)
    reply = calibrate(client, CALIBRATION_POSES, 300, min_samples=1800, timeout=60.0)
    assert reply.success, reply.message
    assert reply.mass == pytest.approx(0.2, rel=0.01)
    mass_com = [reply.mass_com.x, reply.mass_com.y, reply.mass_com.z]
    np.testing.assert_allclose(mass_com, [0.0, 0.0, 0.00405], atol=1e-4)
    np.testing.assert_array_less(np.abs(vector(reply.bias) - BIAS), NOISE)
    assert reply.samples >= 1800 and reply.condition_number < 100
    np.testing.assert_allclose(reply.residual_rms, NOISE, rtol=0.3)
    stored = yaml.safe_load(path.read_text())
    assert stored["mass"] == pytest.approx(reply.mass) and stored["payload"] == "pawn"
    # restarted, the node loads the file: no contact -> the compensated wrench is noise
    node.stop()
    client.contact.clear()
    start(start_node, client, path)
    sensor = Sensor(noise=True)
    rng = np.random.default_rng(5)
    for q in rng.uniform(WAM.lower + 0.3, WAM.upper - 0.3, size=(5, 4)):
        k = client.exchange(q, sensor.reading(q))
        assert np.all(np.abs(vector(client.compensated[k].wrench)) < 4 * NOISE)


def test_calibration_refuses_poses_that_do_not_excite_every_parameter(start_node, client, tmp_path):
    path = tmp_path / "jr3.yaml"
    start(start_node, client, path)
    one_pose = [CALIBRATION_POSES[1]]
    reply = calibrate(client, one_pose, 400, min_samples=100, timeout=4.0)
    assert not reply.success
    assert "do not excite all parameters" in reply.message
    assert not path.exists()


def test_calibration_without_readings_at_rest_or_with_a_bad_request_fails(
    start_node, client, tmp_path
):
    path = tmp_path / "jr3.yaml"
    start(start_node, client, path)
    cli = client.node.create_client(CalibrateForceSensor, names.CALIBRATE_FORCE_SENSOR_SERVICE)
    assert cli.wait_for_service(timeout_sec=60.0)
    for request, match in (
        (CalibrateForceSensor.Request(timeout=float("nan")), "finite"),
        (CalibrateForceSensor.Request(timeout=-1.0), "finite"),
        (CalibrateForceSensor.Request(min_samples=100, timeout=0.5), "0 readings collected"),
    ):
        future = cli.call_async(request)
        spin_until(client.node, future.done, what="the reply")
        reply = future.result()
        assert not reply.success and match in reply.message, reply.message
    assert not path.exists()


def test_bad_input_is_rejected_and_counted(start_node, client, tmp_path):
    start(start_node, client, tmp_path / "none.yaml")
    q, sensor = CALIBRATION_POSES[0], Sensor(noise=False)
    k = client.exchange(q, sensor.reading(q))
    published = len(client.contact)
    bad_wrench = sensor.reading(q)
    bad_wrench[2] = np.inf
    client.send_raw(k + 1, bad_wrench)  # not finite
    client.send_raw(k + 2, sensor.reading(q), frame="wam_base")  # wrong frame
    client.send_raw(k - 1, sensor.reading(q))  # stale
    client.send_state(k, q)  # the newest stamp again: a duplicate (resend), dropped
    client.send_state(k + 3, [0.1, 0.2])  # wrong length
    client.send_state(k + 4, [0.1, float("nan"), 0.2, 0.3])  # not finite
    client.send_state(k - 1, q)  # stale
    client.k = k + 5
    client.exchange(q, sensor.reading(q))  # a good cycle still goes through
    spin_until(
        client.node,
        lambda: (
            client.rejected.get("rejected.ft_raw") == 3
            and client.rejected.get("rejected.joint_states") == 3
        ),
        what="3 + 3 rejections on /diagnostics",
    )
    assert len(client.contact) == published + 1


def test_a_malformed_calibration_file_stops_the_node_with_one_line(start_node, tmp_path):
    path = tmp_path / "jr3.yaml"
    path.write_text("mass: 0.2\nmass_com: [0.0, 0.0]\nbias: [0, 0, 0, 0, 0, 0]\n")
    node = start_node("wam_drivers", "jr3_node", "--ros-args", "-p", f"calibration_file:={path}")
    end = time.monotonic() + 20
    while node.alive() and time.monotonic() < end:
        time.sleep(0.1)
    assert not node.alive()
    last = node.output().strip().splitlines()[-1]
    assert last.startswith(f"error: calibration file {path}: mass_com"), last
    assert "Traceback" not in node.output()


def wait_for_log(node, text: str, timeout: float = 60.0) -> None:
    end = time.monotonic() + timeout
    while node.alive() and text not in node.output() and time.monotonic() < end:
        time.sleep(0.1)
    assert node.alive() and text in node.output(), node.output()


def test_the_default_calibration_file_is_the_payloads_own(
    start_node, tmp_path, monkeypatch, jr3_calibration
):
    """$ROS_HOME keeps one calibration per probe: one taken with the dumbbell (§4.5) neither
    stops the node starting with the pawn nor is used for it."""
    home = tmp_path / "ros_home"
    monkeypatch.setenv("ROS_HOME", str(home))
    dumbbell = jr3_calibration(home / "wam_drivers" / "jr3_calibration_dumbbell.yaml")
    dumbbell.write_text(dumbbell.read_text().replace("payload: pawn", "payload: dumbbell"))
    pawn = home / "wam_drivers" / "jr3_calibration_pawn.yaml"
    wait_for_log(start_node("wam_drivers", "jr3_node"), f"no calibration file {pawn}")
    node = start_node("wam_drivers", "jr3_node", "--ros-args", "-p", "payload:=dumbbell")
    wait_for_log(node, f"payload calibration from {dumbbell}: m = 0.2000 kg")
