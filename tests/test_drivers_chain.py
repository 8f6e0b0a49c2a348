"""The driver chain over DDS: sim_node → stg_driver_node → velocity_estimator_node and jr3_node,
with pose_sequence closing the loop (lockstep).

* velocity: the estimates against the simulator's ground truth, and against finite
  differences of the driver's joint states, while the PD moves the arm;
* JR3: ``wam/ft/calibrate`` while pose_sequence drives the arm through poses (the
  simulator's JR3 bias and noise on), then the compensated wrench at rest at another pose.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import WrenchStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from wam_description import names
from wam_description.node_support import seconds
from wam_drivers.poses import CALIBRATION_POSES
from wam_interfaces.srv import CalibrateForceSensor

T = 1e-3
RELIABLE = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
BIAS = np.array([0.8, -0.5, 1.2, 0.02, -0.015, 0.005])  # config/wam_sim.yaml
NOISE = np.array([0.05, 0.05, 0.08, 0.002, 0.002, 0.002])


def spin_until(node, done: Callable[[], bool], timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while not done():
        if time.monotonic() > end:
            pytest.fail(f"timed out waiting for {what}")
        rclpy.spin_once(node, timeout_sec=0.01)


def poses_argument(indices) -> str:
    return "; ".join(" ".join(str(x) for x in CALIBRATION_POSES[i]) for i in indices)


class Recorder:
    def __init__(self, node) -> None:
        self.truth: dict[int, np.ndarray] = {}  # velocities
        self.truth_q: dict[int, np.ndarray] = {}
        self.measured: dict[int, np.ndarray] = {}
        self.estimated: dict[int, np.ndarray] = {}
        self.compensated: dict[int, np.ndarray] = {}
        sub = node.create_subscription
        sub(JointState, names.SIM_GROUND_TRUTH_JOINT_STATES_TOPIC, self.on_truth, RELIABLE)
        sub(JointState, names.JOINT_STATES_TOPIC, self.on_measured, RELIABLE)
        sub(JointState, names.JOINT_STATES_ESTIMATED_TOPIC, self.on_estimated, RELIABLE)
        sub(WrenchStamped, names.FT_COMPENSATED_TOPIC, self.on_compensated, RELIABLE)

    @staticmethod
    def cycle(msg) -> int:
        return round(seconds(msg.header.stamp) / T)

    def on_truth(self, msg) -> None:
        self.truth[self.cycle(msg)] = np.array(msg.velocity)
        self.truth_q[self.cycle(msg)] = np.array(msg.position)

    def on_measured(self, msg) -> None:
        self.measured[self.cycle(msg)] = np.array(msg.position)

    def on_estimated(self, msg) -> None:
        self.estimated[self.cycle(msg)] = np.array(msg.velocity)

    def on_compensated(self, msg) -> None:
        w = msg.wrench
        self.compensated[self.cycle(msg)] = np.array(
            [w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z]
        )


def run_poses(start_node, node, indices, move: float, dwell: float, timeout: float = 180.0):
    process = start_node(
        "wam_drivers",
        "pose_sequence",
        *("--poses", poses_argument(indices), "--move-time", str(move)),
        *("--dwell-time", str(dwell), "--keep-enabled"),
    )
    spin_until(node, lambda: not process.alive(), timeout, "pose_sequence to finish")
    assert "max |q" in process.output(), process.output()


def test_chain_estimates_velocity_and_calibrates_the_jr3(start_node, ros_node, tmp_path):
    start_node("wam_sim", "sim_node", "--ros-args", "-p", "disturbances.sensor_noise:=true")
    start_node("wam_drivers", "stg_driver_node")
    start_node("wam_drivers", "velocity_estimator_node")
    path = tmp_path / "jr3.yaml"
    start_node("wam_drivers", "jr3_node", "--ros-args", "-p", f"calibration_file:={path}")
    rec = Recorder(ros_node)
    client = ros_node.create_client(CalibrateForceSensor, names.CALIBRATE_FORCE_SENSOR_SERVICE)
    assert client.wait_for_service(timeout_sec=90.0)
    spin_until(ros_node, lambda: len(rec.compensated) > 0, 90.0, "jr3_node's first output")
    future = client.call_async(CalibrateForceSensor.Request(min_samples=2000, timeout=300.0))
    # the calibration pose set: gravity tilted about two axes in the sensor frame
    run_poses(start_node, ros_node, (2, 3, 5), move=0.8, dwell=1.0)
    spin_until(ros_node, future.done, 60.0, "the calibration reply")
    reply = future.result()
    assert reply.success, reply.message
    print(reply.message)
    assert reply.mass == pytest.approx(0.2, rel=0.01)
    mass_com = [reply.mass_com.x, reply.mass_com.y, reply.mass_com.z]
    np.testing.assert_allclose(mass_com, [0.0, 0.0, 0.00405], atol=1e-4)
    f, t = reply.bias.force, reply.bias.torque
    bias = np.array([f.x, f.y, f.z, t.x, t.y, t.z])
    np.testing.assert_array_less(np.abs(bias - BIAS), NOISE)
    assert path.is_file()

    # velocity: estimates vs truth while the PD moves the arm (the fall onto the joint stops
    # before pose_sequence enables the outputs, an impact, is left out: ±50 cycles around any
    # true velocity jump above 0.05 rad/s per cycle)
    cycles = sorted(set(rec.truth) & set(rec.estimated) & set(rec.measured))
    jumps = [
        k
        for k in cycles
        if k - 1 in rec.truth and np.abs(rec.truth[k] - rec.truth[k - 1]).max() > 0.05
    ]
    near_jump = {k + j for k in jumps for j in range(-50, 51)}
    # the estimator is outside this loop's handshake (pose_sequence answers the driver's
    # states): on a loaded machine it may lag and skip samples, and after a gap beyond max_gap
    # it restarts. Judged where it had every sample of the last 50 cycles.
    moving = [
        k
        for k in cycles
        if k - 1 in rec.measured
        and k not in near_jump
        and np.abs(rec.truth[k]).max() > 0.05
        and all(k - j in rec.estimated for j in range(1, 51))
    ]
    assert len(moving) > 1000
    truth = np.array([rec.truth[k] for k in moving])
    estimate = np.array([rec.estimated[k] for k in moving])
    fd = np.array([(rec.measured[k] - rec.measured[k - 1]) / T for k in moving])
    rms_estimate = np.sqrt(np.mean((estimate - truth) ** 2))
    rms_fd = np.sqrt(np.mean((fd - truth) ** 2))
    # closed-loop motion (PD chatter, friction) has more high-frequency content than the
    # benchmark's sinusoids, where the default is ~8x better: here it must still beat FD
    print(f"velocity RMS error: estimator {rms_estimate:.4f}, finite differences {rms_fd:.4f}")
    assert rms_estimate < rms_fd, (rms_estimate, rms_fd)

    # compensated wrench at rest at another pose (+z in the sensor frame), with the new
    # calibration: noise only. At rest *at that pose*, in its dwell (the PD settles to
    # < 0.02 rad/s, whose inertial wrench is far below the noise): between two runs the arm,
    # no longer commanded, comes to rest elsewhere (on the joint stops), where the
    # calibration's small mass and centre errors give another mean
    pose = np.array(CALIBRATION_POSES[4])
    # a dwell long enough that the arm rests for well over 250 cycles however slowly the PD
    # settles on a loaded machine (a fresh-clone run with 0.8 s had 207)
    run_poses(start_node, ros_node, (4,), move=0.8, dwell=1.5)
    still = [
        k
        for k in sorted(rec.compensated)
        if all(k - j in rec.truth for j in range(0, 101, 10))
        and max(np.abs(rec.truth[k - j]).max() for j in range(0, 101, 10)) < 0.02
        and np.abs(rec.truth_q[k] - pose).max() < 0.01
    ]
    at_rest = np.array([rec.compensated[k] for k in still])
    assert 250 < len(at_rest) <= 1500, len(at_rest)  # within the 1.5 s dwell
    np.testing.assert_array_less(np.abs(at_rest.mean(axis=0)), 0.5 * NOISE)
    np.testing.assert_allclose(at_rest.std(axis=0), NOISE, rtol=0.3)
