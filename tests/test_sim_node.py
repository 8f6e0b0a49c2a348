"""sim_node over DDS: services, the lockstep exchange, command rejection and determinism."""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Point, Vector3
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from wam_description import names
from wam_description.model import shared_model
from wam_description.node_support import seconds
from wam_interfaces.msg import ContactModel, EncoderCounts, MotorCurrentCommand
from wam_interfaces.srv import ResetSimulation, SetDisturbances, SetEnvironment

Q0 = [0.1, 0.9, 0.2, 1.5]  # config/wam_sim.yaml initial_positions
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
# a long timeout: without a valid command the simulator must not move during a test
ARGS = ("--ros-args", "-p", "command_timeout:=60.0")


def spin_until(node, done: Callable[[], bool], timeout: float = 20.0) -> None:
    end = time.monotonic() + timeout
    while not done():
        if time.monotonic() > end:
            pytest.fail("timed out waiting for the simulator")
        rclpy.spin_once(node, timeout_sec=0.05)


def plane(point, normal=(0.0, 0.0, 1.0), frame=names.BASE_FRAME) -> ContactModel:
    env = ContactModel(type=ContactModel.PLANE)
    env.header.frame_id = frame
    env.surface_points = [Point(x=float(point[0]), y=float(point[1]), z=float(point[2]))]
    env.surface_normals = [Vector3(x=normal[0], y=normal[1], z=normal[2])]
    return env


class Lockstep:
    """A test-side controller: answers each cycle's encoder counts with a current command."""

    def __init__(self, node) -> None:
        self.node = node
        self.cycle = -1
        self.truth: dict[int, list[float]] = {}
        self.currents = [0.0, 0.6, 0.6, 0.0]
        self.answer = True
        self.rejected: dict[str, int] = {}
        self.pub = node.create_publisher(
            MotorCurrentCommand, names.MOTOR_CURRENT_COMMAND_TOPIC, RELIABLE
        )
        node.create_subscription(EncoderCounts, names.ENCODER_COUNTS_TOPIC, self.on_counts, 1)
        node.create_subscription(
            JointState, names.SIM_GROUND_TRUTH_JOINT_STATES_TOPIC, self.on_truth, RELIABLE
        )
        node.create_subscription(DiagnosticArray, names.DIAGNOSTICS_TOPIC, self.on_diagnostics, 10)

    def on_counts(self, msg: EncoderCounts) -> None:
        assert msg.counter_bits == 24 and msg.counts_per_revolution == 4096
        assert len(msg.counts) == 4
        self.cycle = msg.cycle
        if self.answer:
            self.send(self.currents)

    def send(self, currents) -> None:
        self.pub.publish(MotorCurrentCommand(cycle=self.cycle, currents=list(currents)))

    def on_truth(self, msg: JointState) -> None:
        stamp = seconds(msg.header.stamp)
        self.truth[round(stamp / 1e-3)] = list(msg.position) + list(msg.velocity)

    def on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.endswith("sim_node: input validation"):
                self.rejected = {v.key: int(v.value) for v in status.values}

    def run(self, cycles: int) -> None:
        start = self.cycle
        spin_until(self.node, lambda: self.cycle >= start + cycles and self.cycle >= 0)


def test_services_answer_valid_and_bad_requests(start_node, service_caller):
    node = start_node("wam_sim", "sim_node", *ARGS)
    call = service_caller
    ok = call(ResetSimulation, names.SIM_RESET_SERVICE, ResetSimulation.Request(joint_positions=Q0))
    assert ok.success, ok.message
    np.testing.assert_allclose(ok.joint_positions_used, Q0)
    for bad in (
        ResetSimulation.Request(joint_positions=[0.1, 0.2]),
        ResetSimulation.Request(joint_positions=[0.0, math.nan, 0.0, 0.0]),
        ResetSimulation.Request(joint_positions=[0.0, 2.5, 0.0, 0.0]),
        ResetSimulation.Request(joint_positions=Q0, joint_velocities=[0.0, 50.0, 0.0, 0.0]),
        ResetSimulation.Request(joint_positions=Q0, project_onto_surface=True),
    ):
        answer = call(ResetSimulation, names.SIM_RESET_SERVICE, bad)
        assert not answer.success and answer.message
    tip = shared_model("pawn").frame_position(np.array(Q0))
    env_ok = SetEnvironment.Request(environment=plane(tip + np.array([0.0, 0.0, 0.005])))
    answer = call(SetEnvironment, names.SIM_SET_ENVIRONMENT_SERVICE, env_ok)
    assert answer.success and "moved onto the surface" in answer.message
    walls = ContactModel(type=ContactModel.DUAL_WALLS)
    walls.surface_points, walls.surface_normals = [Point()] * 2, [Vector3(x=1.0), Vector3(y=1.0)]
    for bad in (
        SetEnvironment.Request(environment=ContactModel(type=7)),
        SetEnvironment.Request(environment=walls),  # needs the dumbbell payload
        SetEnvironment.Request(environment=plane(tip, normal=(0.0, 0.0, 0.0))),
        SetEnvironment.Request(environment=plane(tip, frame="wam_tip")),
        SetEnvironment.Request(environment=plane(tip), contact_kind=1, stiffness=0.0),
        SetEnvironment.Request(environment=plane(tip), contact_kind=5),
    ):
        answer = call(SetEnvironment, names.SIM_SET_ENVIRONMENT_SERVICE, bad)
        assert not answer.success and answer.message
    projected = call(
        ResetSimulation,
        names.SIM_RESET_SERVICE,
        ResetSimulation.Request(joint_positions=Q0, project_onto_surface=True),
    )
    assert projected.success, projected.message
    used = np.array(projected.joint_positions_used)
    tip_used = shared_model("pawn").frame_position(used)
    assert tip_used[2] == pytest.approx(tip[2] + 0.005, abs=1e-9)
    toggled = call(
        SetDisturbances,
        names.SIM_SET_DISTURBANCES_SERVICE,
        SetDisturbances.Request(torque_ripple=True, sensor_noise=True),
    )
    assert toggled.success
    assert node.alive()


def test_lockstep_exchange_rejects_bad_currents_and_repeats_exactly(start_node, ros_node):
    node = start_node("wam_sim", "sim_node", *ARGS)
    loop = Lockstep(ros_node)
    loop.run(20)
    assert len(loop.truth) >= 15
    loop.answer = False
    settle = time.monotonic() + 0.5  # the command already in flight may still advance a cycle
    spin_until(ros_node, lambda: time.monotonic() > settle)
    waiting = loop.cycle
    bad_commands = {
        "non-finite": [math.nan, 0.0, 0.0, 0.0],
        "command range": [0.0, 0.0, 1e3, 0.0],
        "needs 4 currents": [0.1, 0.1],
    }
    for reason, currents in bad_commands.items():  # one at a time: the inbox holds one

        def rejected(reason=reason, currents=currents) -> bool:
            loop.send(currents)
            return reason in node.output()

        spin_until(ros_node, rejected)
    spin_until(ros_node, lambda: loop.rejected.get("rejected.current_command", 0) >= 3)
    assert loop.cycle == waiting  # nothing was integrated
    assert waiting not in loop.truth

    def run_from_reset() -> list[list[float]]:
        reset = ResetSimulation.Request(joint_positions=Q0)
        client = ros_node.create_client(ResetSimulation, names.SIM_RESET_SERVICE)
        assert client.wait_for_service(timeout_sec=10.0)
        future = client.call_async(reset)
        spin_until(ros_node, future.done)
        assert future.result().success
        ros_node.destroy_client(client)
        start = loop.cycle  # a reset keeps the cycle count (sim time never runs backwards)
        loop.truth.clear()
        loop.answer = True
        loop.send(loop.currents)
        loop.run(30)
        loop.answer = False
        spin_until(ros_node, lambda: all(start + k in loop.truth for k in range(30)))
        return [loop.truth[start + k] for k in range(30)]

    first, second = run_from_reset(), run_from_reset()
    assert first == second  # bit-identical ground truth
    assert first[0][:4] == Q0 and first[-1] != first[0]
    assert node.alive()


class Watcher:
    """Records the sim cycles seen on the encoder counts and /clock."""

    def __init__(self, node) -> None:
        self.cycles: list[int] = []
        self.clock: list[float] = []
        node.create_subscription(
            EncoderCounts, names.ENCODER_COUNTS_TOPIC, lambda m: self.cycles.append(m.cycle), 10
        )
        node.create_subscription(
            Clock,
            names.CLOCK_TOPIC,
            lambda m: self.clock.append(seconds(m.clock)),
            10,
        )


def test_lockstep_timeout_integrates_with_the_held_command(start_node, ros_node):
    node = start_node("wam_sim", "sim_node", "--ros-args", "-p", "command_timeout:=0.05")
    seen = Watcher(ros_node)
    spin_until(ros_node, lambda: len(set(seen.cycles)) >= 4)  # no controller answers
    assert sorted(set(seen.cycles)) == list(range(min(seen.cycles), max(seen.cycles) + 1))
    ticks = np.array(seen.clock) / 1e-3  # /clock carries t_k = k T
    np.testing.assert_allclose(ticks, np.round(ticks), atol=1e-6)
    assert ticks.max() >= min(seen.cycles)
    assert node.alive()


def test_real_time_mode_free_runs(start_node, ros_node):
    node = start_node("wam_sim", "sim_node", "--ros-args", "-p", "timing_mode:=real_time")
    seen = Watcher(ros_node)
    spin_until(ros_node, lambda: len(seen.cycles) >= 10 and max(seen.cycles) >= 200)
    assert node.alive()


def test_live_parameters_take_effect_or_are_refused(start_node, ros_node, parameters):
    start_node("wam_sim", "sim_node", *ARGS)  # waits 60 s for a command before stepping
    seen = Watcher(ros_node)
    spin_until(ros_node, lambda: len(seen.cycles) >= 1)
    (result,) = parameters.set("sim_node", command_timeout=0.05)
    assert result.successful, result.reason
    spin_until(ros_node, lambda: len(set(seen.cycles)) >= 4)  # now steps on the timeout
    (result,) = parameters.set("sim_node", control_period=0.002)
    assert not result.successful and "read-only" in result.reason
    (result,) = parameters.set("sim_node", initial_positions=[0.0, 5.0, 0.0, 0.0])
    assert not result.successful and "initial_positions" in result.reason
    (descriptor,) = parameters.describe("sim_node", "control_period")
    assert descriptor.read_only and descriptor.description.startswith("Control period")
