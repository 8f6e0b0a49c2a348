"""sim_node over DDS: services, the lockstep exchange, command rejection and determinism,
real-time scheduling, honest topics, /tf and /robot_description, clean shutdown."""

from __future__ import annotations

import math
import os
import signal
import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Point, Vector3, WrenchStamped
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

from wam_description import names
from wam_description.model import shared_model
from wam_description.node_support import seconds
from wam_interfaces.msg import ContactModel, EncoderCounts, JointAccelerations, MotorCurrentCommand
from wam_interfaces.srv import ResetSimulation, SetDisturbances, SetEnvironment
from wam_sim.loop_timing import AGE_KEYS, OLDEST_AGE

Q0 = [0.1, 0.9, 0.2, 1.5]  # config/wam_sim.yaml initial_positions
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
ARGS = ()  # the default lockstep waits indefinitely: without a command nothing moves
# real time with the schedule started at start-up (no lockstep warm-up): a test drives it
REAL_TIME_AT_ONCE = ("--ros-args", "-p", "timing_mode:=real_time", "-p", "warmup_cycles:=0")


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
        self.timing: dict[str, int] = {}
        self.stall_at: int | None = None  # cycle at which to stop answering for stall seconds
        self.stall = 0.0
        self.stall_until = 0.0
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
        assert len(msg.counts) == 4 and msg.header.frame_id == names.BASE_FRAME
        self.cycle = msg.cycle
        if self.stall_at is not None and msg.cycle == self.stall_at:
            self.stall_at, self.stall_until = None, time.monotonic() + self.stall
        if time.monotonic() < self.stall_until:
            return  # the controller stalls: no answer (the resends go unanswered too)
        if self.answer:
            self.send(self.currents)

    def send(self, currents) -> None:
        self.pub.publish(MotorCurrentCommand(cycle=self.cycle, currents=list(currents)))

    def on_truth(self, msg: JointState) -> None:
        stamp = seconds(msg.header.stamp)
        self.truth[round(stamp / 1e-3)] = list(msg.position) + list(msg.velocity)

    def on_diagnostics(self, msg: DiagnosticArray) -> None:
        """The rejections; the timing counters with the counts per command age (one report:
        consistent with each other)."""
        timing = {}
        for status in msg.status:
            if status.name.endswith("sim_node: input validation"):
                self.rejected = {v.key: int(v.value) for v in status.values}
            if status.name.endswith("sim_node: timing"):
                timing.update({v.key: int(v.value) for v in status.values})
            if status.name.endswith("sim_node: command latency"):
                timing.update({v.key: int(v.value) for v in status.values if v.key in AGE_KEYS})
        if timing:
            self.timing = timing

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

    def run_from_reset(stall: float = 0.0) -> list[list[float]]:
        reset = ResetSimulation.Request(joint_positions=Q0)
        client = ros_node.create_client(ResetSimulation, names.SIM_RESET_SERVICE)
        assert client.wait_for_service(timeout_sec=10.0)
        loop.answer = False
        future = client.call_async(reset)
        spin_until(ros_node, future.done)
        assert future.result().success
        ros_node.destroy_client(client)
        loop.truth.clear()
        loop.stall, loop.stall_at = stall, (10 if stall else None)
        loop.cycle = 0  # a reset restarts the cycle count at zero
        loop.answer = True
        loop.send(loop.currents)
        loop.run(30)
        loop.answer = False
        spin_until(ros_node, lambda: all(k in loop.truth for k in range(30)))
        return [loop.truth[k] for k in range(30)]

    first, second = run_from_reset(), run_from_reset(stall=1.0)
    assert first == second  # bit-identical ground truth, a 1 s controller stall in the second
    assert first[0][:4] == Q0 and first[-1] != first[0]
    spin_until(ros_node, lambda: loop.timing.get("waits", 0) >= 40)  # the stall's resends
    assert loop.timing["stale_command_steps"] == 0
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
    loop = Lockstep(ros_node)
    loop.answer = False
    spin_until(ros_node, lambda: len(set(seen.cycles)) >= 4)  # no controller answers
    assert sorted(set(seen.cycles)) == list(range(min(seen.cycles), max(seen.cycles) + 1))
    ticks = np.array(seen.clock) / 1e-3  # /clock carries t_k = k T
    np.testing.assert_allclose(ticks, np.round(ticks), atol=1e-6)
    assert ticks.max() >= min(seen.cycles)
    spin_until(ros_node, lambda: loop.timing.get("stale_command_steps", 0) >= 4)
    assert node.alive()


def test_default_lockstep_waits_indefinitely_resending_at_the_resend_period(start_node, ros_node):
    node = start_node("wam_sim", "sim_node", "--ros-args", "-p", "resend_period:=0.02")
    seen = Watcher(ros_node)
    arrivals: list[float] = []
    ros_node.create_subscription(
        EncoderCounts, names.ENCODER_COUNTS_TOPIC, lambda m: arrivals.append(time.monotonic()), 10
    )
    spin_until(ros_node, lambda: len(arrivals) >= 5)
    start, count = arrivals[-1], len(arrivals)
    spin_until(ros_node, lambda: time.monotonic() > start + 2.0, timeout=10.0)
    rate = (len(arrivals) - count) / (arrivals[-1] - start)
    assert rate == pytest.approx(50.0, rel=0.1)  # 25 Hz before: every other tick skipped
    assert set(seen.cycles) == {0}  # nothing was integrated without a command
    assert len(set(seen.clock)) == 1
    assert node.alive()


def test_late_commands_are_counted_and_dropped(start_node, ros_node):
    node = start_node("wam_sim", "sim_node")
    loop = Lockstep(ros_node)
    loop.run(10)
    loop.answer = False
    for late in range(1, 4):  # one at a time: the simulator keeps only the newest command
        loop.pub.publish(MotorCurrentCommand(cycle=0, currents=loop.currents))
        spin_until(ros_node, lambda n=late: loop.timing.get("late_commands", 0) >= n)
    assert loop.timing["late_commands"] == 3
    assert node.alive()


def test_honest_topics_contact_wrench_every_cycle_accelerations_message(start_node, ros_node):
    node = start_node("wam_sim", "sim_node")
    call = lambda srv, name, req: _call(ros_node, srv, name, req)  # noqa: E731
    tip = shared_model("pawn").frame_position(np.array(Q0))
    env = SetEnvironment.Request(environment=plane(tip - np.array([0.0, 0.0, 0.05])))
    assert call(SetEnvironment, names.SIM_SET_ENVIRONMENT_SERVICE, env).success
    wrenches: list[WrenchStamped] = []
    accelerations: list[JointAccelerations] = []
    every = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    ros_node.create_subscription(
        WrenchStamped, names.sim_contact_wrench_topic(0), wrenches.append, every
    )
    ros_node.create_subscription(
        JointAccelerations,
        names.SIM_GROUND_TRUTH_JOINT_ACCELERATIONS_TOPIC,
        accelerations.append,
        every,
    )
    loop = Lockstep(ros_node)
    loop.currents = [0.0, 0.0, 0.0, 0.0]
    loop.run(30)
    loop.answer = False
    spin_until(ros_node, lambda: len(wrenches) >= 30 and len(accelerations) >= 30)
    assert all(w.header.frame_id == names.BASE_FRAME for w in wrenches)
    free = wrenches[:10]  # the tip starts 5 cm above the plane: free
    assert all(w.wrench.force.z == 0.0 and w.wrench.torque.x == 0.0 for w in free)
    stamps = sorted(round(seconds(w.header.stamp) / 1e-3) for w in wrenches)
    assert stamps[:30] == list(range(30))  # every cycle (from the start of the lockstep run)
    a = accelerations[-1]
    assert list(a.name) == list(names.JOINT_NAMES) and len(a.acceleration) == 4
    assert np.all(np.isfinite(a.acceleration)) and np.abs(a.acceleration).max() > 0.1  # falling
    assert node.alive()


def _call(ros_node, srv, name, request):
    client = ros_node.create_client(srv, name)
    assert client.wait_for_service(timeout_sec=20.0)
    future = client.call_async(request)
    spin_until(ros_node, future.done)
    ros_node.destroy_client(client)
    return future.result()


def test_tf_and_robot_description_from_the_one_model(start_node, ros_node):
    node = start_node("wam_sim", "sim_node", "--ros-args", "-p", "tf_publish_rate:=100.0")
    descriptions: list[String] = []
    static: list[TFMessage] = []
    moving: list[TFMessage] = []
    ros_node.create_subscription(
        String, names.ROBOT_DESCRIPTION_TOPIC, descriptions.append, LATCHED
    )
    ros_node.create_subscription(TFMessage, names.TF_STATIC_TOPIC, static.append, LATCHED)
    ros_node.create_subscription(TFMessage, names.TF_TOPIC, moving.append, RELIABLE)
    loop = Lockstep(ros_node)
    spin_until(ros_node, lambda: descriptions and static and len(moving) >= 3)
    assert descriptions[0].data.startswith("<") and 'name="wam_j4"' in descriptions[0].data
    children = {t.child_frame_id for t in static[0].transforms}
    assert {names.SENSOR_FRAME, names.TIP_FRAME} <= children
    wam = shared_model("pawn")
    msg = moving[-1]
    assert [t.child_frame_id for t in msg.transforms] == list(names.LINK_FRAMES)
    cycle = round(seconds(msg.transforms[0].header.stamp) / 1e-3)
    assert cycle % 10 == 0  # 100 Hz of sim time at T = 1 ms
    # chain the transforms base → link4 and compare with the model's FK at the true q
    spin_until(ros_node, lambda: cycle in loop.truth)
    truth = loop.truth[cycle][:4]
    chained = pin.SE3.Identity()
    for t in msg.transforms:
        r, p = t.transform.rotation, t.transform.translation
        chained = chained * pin.SE3(
            pin.Quaternion(r.w, r.x, r.y, r.z).toRotationMatrix(), np.array([p.x, p.y, p.z])
        )
    expected = wam.frame_placement(np.array(truth), names.LINK_FRAMES[-1])
    np.testing.assert_allclose(chained.homogeneous, expected.homogeneous, atol=1e-12)
    assert node.alive()


def test_bad_parameters_stop_with_one_line(run_executable):
    for bad in (
        "seed:=-1",
        "restitution:=2.0",
        "encoder_offsets:=[1, 2]",
        "model_mismatch.link_mass_scale:=[1.0, 0.0, 1.0, 1.0]",
        "command_timeout:=-1.0",
        "warmup_cycles:=-1",
        "warmup_cycles:=1.5",
    ):
        result = run_executable("wam_sim", "sim_node", "--ros-args", "-p", bad, timeout=60.0)
        assert result.returncode != 0, bad
        assert "Traceback" not in result.stderr, result.stderr
        assert "error:" in result.stderr


def test_real_time_runs_on_absolute_deadlines(start_node, ros_node):
    """The schedule follows the wall clock and every lost period is counted: elapsed periods
    track wall time, lost periods = elapsed periods − cycles (whatever the CPU load; whether
    the node keeps up at 1 kHz is benchmarks/bench_sim.py's measurement)."""
    node = start_node("wam_sim", "sim_node", *REAL_TIME_AT_ONCE)
    clock: list[tuple[float, float]] = []
    timing: list[tuple[float, dict[str, int]]] = []

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.endswith("sim_node: timing"):
                timing.append((time.monotonic(), {v.key: int(v.value) for v in status.values}))

    first_clock = ros_node.create_subscription(
        Clock, names.CLOCK_TOPIC, lambda m: clock.append((time.monotonic(), seconds(m.clock))), 1
    )
    ros_node.create_subscription(DiagnosticArray, names.DIAGNOSTICS_TOPIC, on_diagnostics, 10)
    spin_until(ros_node, lambda: len(clock) > 0)
    ros_node.destroy_subscription(first_clock)  # 1 kHz of /clock would delay the test's reads
    wall0, sim0 = clock[0]
    spin_until(ros_node, lambda: len(timing) >= 1 and timing[-1][0] > wall0 + 10.0, timeout=40.0)
    received, last = timing[-1]
    assert last["lost_periods"] == last["elapsed_periods"] - last["steps"]
    since_start = received - wall0 + sim0  # wall time since cycle 0 was due, seen by the test
    # the report is as old as the node's last tick plus its delivery: on a loaded machine
    # either can lag by tens of ms
    assert last["elapsed_periods"] * 1e-3 == pytest.approx(since_start, rel=5e-3, abs=0.25)
    assert node.alive()


def test_real_time_counts_missed_cycles_and_the_answer_latency(start_node, ros_node):
    """Real time: a cycle integrated with a command that does not answer it is a missed cycle
    (a stale-command step) and /diagnostics reports the sensors-to-answer latency. Unanswered,
    every cycle is missed; answered by the test's controller, not all are."""
    start_node("wam_sim", "sim_node", *REAL_TIME_AT_ONCE)
    loop = Lockstep(ros_node)
    loop.answer = False
    latency: dict[str, float] = {}

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.endswith("sim_node: command latency"):
                latency.update({v.key: float(v.value) for v in status.values})

    ros_node.create_subscription(DiagnosticArray, names.DIAGNOSTICS_TOPIC, on_diagnostics, 10)
    spin_until(ros_node, lambda: loop.timing.get("steps", 0) >= 500 and latency, timeout=30.0)
    unanswered = dict(loop.timing)  # one report: its counters are consistent
    assert unanswered["stale_command_steps"] == unanswered["steps"]
    # every cycle drove the arm with the start's zero command, older each cycle
    assert sum(unanswered[k] for k in AGE_KEYS) == unanswered["steps"]
    assert unanswered["command_age_1"] == 0
    assert unanswered[AGE_KEYS[-1]] >= unanswered["steps"] - OLDEST_AGE
    assert math.isnan(latency["latency_p50_ms"])
    loop.answer = True
    spin_until(ros_node, lambda: loop.timing["steps"] >= unanswered["steps"] + 3000, timeout=60.0)
    answered = {k: loop.timing[k] - unanswered[k] for k in ("steps", "stale_command_steps",
                                                            *AGE_KEYS)}  # fmt: skip
    print(f"answered by the test: {answered}, latency {latency}")
    assert answered["stale_command_steps"] < answered["steps"]
    # the cycles integrated with their own answer drove the arm with a torque 1 period old
    assert answered["command_age_1"] == answered["steps"] - answered["stale_command_steps"]
    assert sum(answered[k] for k in AGE_KEYS) == answered["steps"]
    assert 0.0 < latency["latency_p50_ms"] <= latency["latency_p99_ms"] < 1000.0


def test_real_time_catch_up_publishes_every_truth_but_only_the_newest_sensors(start_node, ros_node):
    """Stopped for 0.15 s, the real-time simulator catches up the missed periods back to
    back: every caught-up cycle publishes its ground truth, only the last of each batch its
    sensors (the loop would read only the newest)."""
    node = start_node("wam_sim", "sim_node", *REAL_TIME_AT_ONCE)  # unanswered: it just runs
    counted: list[int] = []
    truths: list[int] = []
    deep = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)  # (no sample lost)
    ros_node.create_subscription(
        EncoderCounts, names.ENCODER_COUNTS_TOPIC, lambda m: counted.append(m.cycle), deep
    )
    ros_node.create_subscription(
        JointState, names.SIM_GROUND_TRUTH_JOINT_STATES_TOPIC,
        lambda m: truths.append(round(seconds(m.header.stamp) / 1e-3)), deep,
    )  # fmt: skip
    spin_until(ros_node, lambda: len(truths) >= 300, timeout=30.0)
    os.kill(node.pid, signal.SIGSTOP)
    time.sleep(0.15)
    os.kill(node.pid, signal.SIGCONT)
    stopped_at = counted[-1]
    spin_until(ros_node, lambda: counted[-1] >= stopped_at + 400, timeout=30.0)
    assert truths == list(range(truths[0], truths[-1] + 1))  # every cycle's truth, in order
    jumps = np.diff(counted)
    assert jumps.min() >= 1
    assert jumps.max() >= 10, jumps.max()  # the catch-up sent only its newest sensors
    assert node.alive()


def test_real_time_speculates_after_a_late_answer(start_node, ros_node):
    """Real time: an answer that comes after its deadline makes the current cycle integrate
    at once with it held (a speculation, released at the deadline as a missed cycle); the
    cycle's own answer, if it comes in time, replaces the speculation (not missed)."""
    start_node("wam_sim", "sim_node", *REAL_TIME_AT_ONCE)
    loop = Lockstep(ros_node)
    loop.answer = False
    timely = [False]

    def on_counts(msg: EncoderCounts) -> None:
        if msg.cycle > 0:
            loop.pub.publish(MotorCurrentCommand(cycle=msg.cycle - 1, currents=loop.currents))
        if timely[0]:
            loop.send(loop.currents)

    ros_node.create_subscription(EncoderCounts, names.ENCODER_COUNTS_TOPIC, on_counts, 1)

    def counted(cycles: int) -> dict[str, int]:
        keys = ("steps", "stale_command_steps", "speculations", *AGE_KEYS)
        before = dict(loop.timing or dict.fromkeys(keys, 0))
        spin_until(ros_node, lambda: loop.timing.get("steps", 0) >= before["steps"] + cycles,
                   timeout=60.0)  # fmt: skip
        return {k: loop.timing[k] - before[k] for k in before}

    counted(300)  # past the start
    late = counted(2000)
    assert late["stale_command_steps"] == late["steps"]  # no cycle ever got its own answer
    # each drove the arm with the previous cycle's answer (a speculation released in time)
    # or an older one (the test's answers can come more than a period late)
    assert late["command_age_1"] == 0 and sum(late[k] for k in AGE_KEYS) == late["steps"]
    assert late["command_age_2"] > 0
    # (two late answers in a period: one; with this test's process slow, fewer answers come
    # right after their deadline: 5 % of the cycles at a load average of 5, against ≥ 25 %)
    assert late["speculations"] >= 0.02 * late["steps"]
    timely[0] = True
    counted(300)
    replaced = counted(2000)
    print(f"late answers only: {late}; and the timely answers: {replaced}")
    assert replaced["speculations"] >= 0.02 * replaced["steps"]
    # (how many own answers come in time depends on the machine's load)
    assert replaced["stale_command_steps"] < replaced["steps"]
    assert replaced["command_age_1"] == replaced["steps"] - replaced["stale_command_steps"]


def test_real_time_warms_up_in_lockstep_then_follows_the_wall_clock(start_node, ros_node):
    """The first ``warmup_cycles`` wait for their commands: unanswered, the arm stands still at
    cycle 0 (sensors resent, no step, nothing missed); answered, they pass as fast as the
    answers come, then the wall-clock schedule starts: elapsed periods count from there."""
    start_node("wam_sim", "sim_node", "--ros-args", "-p", "timing_mode:=real_time",
               "-p", "warmup_cycles:=200")  # fmt: skip
    loop = Lockstep(ros_node)
    loop.answer = False
    spin_until(ros_node, lambda: loop.timing.get("waits", 0) >= 3, timeout=30.0)
    waiting = dict(loop.timing)
    assert waiting["steps"] == 0 and waiting["stale_command_steps"] == 0
    assert loop.cycle == 0 and waiting["elapsed_periods"] == 0
    loop.answer = True
    loop.send(loop.currents)  # answer the cycle the resends show
    spin_until(ros_node, lambda: loop.timing.get("steps", 0) >= 1200, timeout=60.0)
    running = dict(loop.timing)
    # warm-up: each of the 200 cycles integrated with its own answer; after it the schedule
    # counts elapsed periods from cycle 200 on, and every one is released
    assert running["elapsed_periods"] == running["steps"] + running["lost_periods"]
    assert running["elapsed_periods"] >= 1200
    assert running["stale_command_steps"] <= running["steps"] - 200  # the warm-up: all answered


def test_real_time_sigint_exits_cleanly(start_node, ros_node):
    node = start_node("wam_sim", "sim_node", *REAL_TIME_AT_ONCE)
    seen = Watcher(ros_node)
    spin_until(ros_node, lambda: len(seen.cycles) >= 10 and max(seen.cycles) >= 200)
    code = node.stop()
    output = node.log_path.read_text(errors="replace")
    assert code == 0, output
    assert (
        "Traceback" not in output and "FATAL" not in output and "context is invalid" not in output
    )


def test_live_parameters_take_effect_or_are_refused(start_node, ros_node, parameters):
    node = start_node("wam_sim", "sim_node")
    loop = Lockstep(ros_node)
    loop.run(5)
    (result,) = parameters.set("sim_node", command_limit=1.0)
    assert result.successful, result.reason
    loop.currents = [0.0, 2.0, 0.0, 0.0]  # within the default 13.8 A, beyond the new 1 A
    spin_until(ros_node, lambda: "exceeds the ±1.0 A" in node.output())
    (result,) = parameters.set("sim_node", joint_stop_damping=-1.0)
    assert not result.successful and "joint_stop_damping" in result.reason
    (result,) = parameters.set("sim_node", payload="dumbbell")
    assert not result.successful  # read-only: the plant is built at start-up
    (result,) = parameters.set("sim_node", **{"model_mismatch.payload_mass_error": 0.1})
    assert not result.successful
    (descriptor,) = parameters.describe("sim_node", "command_limit")
    assert "rejected" in descriptor.description
    assert descriptor.floating_point_range[0].to_value == 1e3
    (descriptor,) = parameters.describe("sim_node", "encoder_offsets")
    assert descriptor.read_only
    assert node.alive()


def test_tf_message_type_hash_is_the_stock_one():
    """Built from src/tf2_msgs or installed by ROS: the same type as a stock Jazzy install's."""
    import json
    from pathlib import Path

    from ament_index_python.packages import get_package_share_directory

    description = Path(get_package_share_directory("tf2_msgs")) / "msg" / "TFMessage.json"
    hashes = json.loads(description.read_text())["type_hashes"]
    tf = next(h for h in hashes if h["type_name"] == "tf2_msgs/msg/TFMessage")
    assert tf["hash_string"] == (
        "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"
    )


def test_divergence_resets_are_counted(rclpy_context, monkeypatch):
    """In process: a diverging step resets the arm to initial_positions, logged and counted."""
    from wam_sim.sim_node import SimNode

    node = SimNode()
    try:
        node.sim.reset([0.3, 0.4, -0.5, 1.2])
        node.advance(node.command)
        cycle = node.sim.cycle

        def diverge(currents):
            raise FloatingPointError("integration diverged at cycle 1")

        monkeypatch.setattr(node.sim, "step", diverge)
        node.advance(node.command)
        assert node.timing["divergence_resets"] == 1
        np.testing.assert_array_equal(node.sim.q, Q0)
        assert node.sim.cycle == cycle  # the count goes on (sim time never runs backwards)
    finally:
        node.destroy_node()


def test_live_command_timeout_and_read_only_parameters(start_node, ros_node, parameters):
    start_node("wam_sim", "sim_node", *ARGS)  # waits indefinitely for a command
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


def test_impact_impulse_is_published_in_the_ground_truth(start_node, ros_node):
    node = start_node("wam_sim", "sim_node")
    tip = shared_model("pawn").frame_position(np.array(Q0))
    below = SetEnvironment.Request(environment=plane(tip - np.array([0.0, 0.0, 0.002])))
    assert _call(ros_node, SetEnvironment, names.SIM_SET_ENVIRONMENT_SERVICE, below).success
    impulses: list[WrenchStamped] = []
    ros_node.create_subscription(
        WrenchStamped, names.sim_contact_impulse_topic(0), impulses.append, RELIABLE
    )
    loop = Lockstep(ros_node)
    loop.currents = [0.0, 0.0, 0.0, 0.0]  # the unpowered arm falls 2 mm onto the plane
    spin_until(ros_node, lambda: len(impulses) >= 1)
    msg = impulses[0]
    assert msg.header.frame_id == names.BASE_FRAME and msg.wrench.force.z > 0.0
    assert msg.wrench.force.x == 0.0 and msg.wrench.force.y == 0.0
    assert node.alive()
