"""controller_node on the real node chain over DDS, lockstep: sim_node → stg_driver_node →
velocity_estimator_node (and jr3_node) → controller_node → stg_driver_node → sim_node.

The controller holds the start pose with gravity compensation, then executes a free-motion
goal; both are judged against the simulator's ground truth.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
import rclpy
from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from wam_description import names
from wam_description.node_support import seconds
from wam_interfaces.action import ExecuteHybridTrajectory
from wam_interfaces.msg import JointTorqueCommand

T = 1e-3
Q0 = np.array([0.1, 0.9, 0.2, 1.5])  # sim_node's initial_positions = the driver's home
STEP = np.array([0.15, -0.1, 0.2, 0.15])  # rad
DURATION = 0.6  # s
RELIABLE = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)


def move(start: np.ndarray, t: float):
    """Quintic rest-to-rest move from ``start`` by STEP over DURATION: q, q̇, q̈."""
    s = min(max(t / DURATION, 0.0), 1.0)
    p = 10 * s**3 - 15 * s**4 + 6 * s**5
    dp = (30 * s**2 - 60 * s**3 + 30 * s**4) / DURATION
    ddp = (60 * s - 180 * s**2 + 120 * s**3) / DURATION**2
    return start + STEP * p, STEP * dp, STEP * ddp


def spin_until(node, done, timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while not done():
        if time.monotonic() > end:
            pytest.fail(f"timed out waiting for {what}")
        rclpy.spin_once(node, timeout_sec=0.01)


def test_hold_and_free_motion_goal_through_the_driver_chain(start_node, ros_node):
    slack = ("-p", "command_timeout:=2.0", "-p", "watchdog_cycles:=100000")
    controller = start_node(
        "wam_hybrid_control", "controller_node", "--ros-args", "-p", "state_timeout:=5.0"
    )
    start_node("wam_drivers", "velocity_estimator_node")
    start_node("wam_drivers", "jr3_node")
    driver = start_node(
        "wam_drivers",
        "stg_driver_node",
        "--ros-args",
        "-p",
        "enable_outputs_on_start:=true",
        *slack,
    )
    truth: dict[int, np.ndarray] = {}
    commands: list[int] = []
    ros_node.create_subscription(
        JointState,
        names.SIM_GROUND_TRUTH_JOINT_STATES_TOPIC,
        lambda m: truth.__setitem__(round(seconds(m.header.stamp) / T), np.array(m.position)),
        RELIABLE,
    )
    ros_node.create_subscription(
        JointTorqueCommand,
        names.JOINT_TORQUE_COMMAND_TOPIC,
        lambda m: commands.append(m.cycle),
        RELIABLE,
    )
    client = ActionClient(ros_node, ExecuteHybridTrajectory, names.EXECUTE_HYBRID_TRAJECTORY_ACTION)
    spin_until(ros_node, client.server_is_ready, 60.0, "the controller's action server")
    time.sleep(2.0)  # discovery among the chain before the simulator starts the cycles
    sim = start_node("wam_sim", "sim_node")
    spin_until(ros_node, lambda: len(truth) > 500, 120.0, "500 held cycles")

    # the hold: gravity compensated at the start pose, through counts, estimator and currents
    held = np.array([truth[k] for k in sorted(truth)[-200:]])
    assert np.abs(held - Q0).max() < 5e-3, sim.output()

    goal = ExecuteHybridTrajectory.Goal()
    goal.trajectory = JointTrajectory(joint_names=list(names.JOINT_NAMES))
    start = held[-1]  # the reference starts where the arm is held
    for t in np.arange(0.0, DURATION + 1e-9, 0.02):
        q, v, a = move(start, t)
        point = JointTrajectoryPoint(
            positions=q.tolist(), velocities=v.tolist(), accelerations=a.tolist()
        )
        point.time_from_start.sec, point.time_from_start.nanosec = divmod(round(t * 1e9), 10**9)
        goal.trajectory.points.append(point)
    future = client.send_goal_async(goal)
    spin_until(ros_node, future.done, 30.0, "the goal response")
    handle = future.result()
    assert handle.accepted
    first_cycle = max(truth)
    result_future = handle.get_result_async()
    spin_until(ros_node, result_future.done, 180.0, "the goal's result")
    response = result_future.result()
    result = response.result
    logs = "\n".join(p.output()[-3000:] for p in (controller, driver, sim))
    assert response.status == GoalStatus.STATUS_SUCCEEDED, result.message + logs
    assert result.executed_cycles == round(DURATION / T) + 1
    print(
        f"hold: max |q - q0| {np.abs(held - Q0).max():.2e} rad; goal: RMS "
        f"{result.rms_position_error:.2e} rad, max {result.max_position_error:.2e} rad"
    )
    # through encoder quantization, the Kalman estimator's velocities and DAC quantization
    assert result.rms_position_error < 5e-3  # rad
    assert result.missed_control_cycles == 0
    # judged against the ground truth: the final pose reached and held
    spin_until(
        ros_node,
        lambda: max(truth) > first_cycle + result.executed_cycles + 300,
        60.0,
        "cycles after the goal",
    )
    final = np.array([truth[k] for k in sorted(truth)[-100:]])
    assert np.abs(final - (start + STEP)).max() < 5e-3
    assert len(set(commands)) > 1000  # one command per state, cycles all distinct
    assert len(commands) - len(set(commands)) < 0.05 * len(commands)  # few resends
