"""stg_driver_node over DDS: lockstep with sim_node through the emulated card (positions
within one encoder quantum of the ground truth, applied torques within DAC resolution or
clamped and reported), the watchdog when the commanding process dies, the safety services,
and every kind of bad input."""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import SetBool, Trigger

from wam_description import names
from wam_description.model import shared_model
from wam_description.node_support import LATCHED, seconds
from wam_description.transmission import wam_transmission
from wam_drivers.homing import Homing
from wam_drivers.motor_output import MotorOutput, peak_currents
from wam_interfaces.msg import EncoderCounts, JointTorqueCommand, MotorCurrentCommand

T = 1e-3
HOME = np.array([0.1, 0.9, 0.2, 1.5])  # both packages' YAML defaults (a core test checks)
TR = wam_transmission()
WAM = shared_model("pawn")
QUANTUM = Homing(TR, HOME).joint_quantum()
OUTPUT = MotorOutput(TR, 1.0, 1.0)  # the node's default gain and limit
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def spin_until(node, done: Callable[[], bool], timeout: float = 90.0, what: str = "") -> None:
    end = time.monotonic() + timeout
    while not done():
        if time.monotonic() > end:
            pytest.fail(f"timed out waiting for {what or 'the driver'}")
        rclpy.spin_once(node, timeout_sec=0.01)


def cycle_runs(cycles) -> list[tuple[int, int]]:
    """The runs of consecutive cycles in ``cycles``: [(first, last), ...]."""
    keys = sorted(cycles)
    ends = [i for i in range(1, len(keys)) if keys[i] != keys[i - 1] + 1]
    return [(keys[a], keys[b - 1]) for a, b in zip([0, *ends], [*ends, len(keys)], strict=True)]


def cycle_of(stamp) -> int:
    return round(seconds(stamp) / T)


class Observer:
    """Records the driver's joint states, currents and diagnostics, and sim ground truth."""

    def __init__(self, node) -> None:
        self.node = node
        self.states: dict[int, JointState] = {}
        self.truth: dict[int, JointState] = {}
        self.currents: dict[int, list[float]] = {}
        self.commands_seen: dict[int, list[float]] = {}
        self.rejected: dict[str, int] = {}
        self.driver: dict[str, str] = {}
        self.level: int | None = None
        self.message = ""
        # rclpy.spin_once takes the first ready subscription in creation order: the joint
        # states, which pace a test's controller, come last, or they would starve the others
        sub = node.create_subscription
        sub(JointState, names.SIM_GROUND_TRUTH_JOINT_STATES_TOPIC, self.on_truth, RELIABLE)
        sub(MotorCurrentCommand, names.MOTOR_CURRENT_COMMAND_TOPIC, self.on_currents, RELIABLE)
        sub(JointTorqueCommand, names.JOINT_TORQUE_COMMAND_TOPIC, self.on_command, RELIABLE)
        sub(DiagnosticArray, names.DIAGNOSTICS_TOPIC, self.on_diagnostics, 100)
        sub(JointState, names.JOINT_STATES_TOPIC, self.on_state, RELIABLE)

    def on_state(self, msg: JointState) -> None:
        self.states[cycle_of(msg.header.stamp)] = msg
        self.answer(msg)

    def answer(self, msg: JointState) -> None:
        """Overridden by controllers."""

    def on_truth(self, msg: JointState) -> None:
        self.truth[cycle_of(msg.header.stamp)] = msg

    def on_currents(self, msg: MotorCurrentCommand) -> None:
        self.currents[msg.cycle] = list(msg.currents)

    def on_command(self, msg: JointTorqueCommand) -> None:
        self.commands_seen[msg.cycle] = list(msg.effort)

    def on_diagnostics(self, msg: DiagnosticArray) -> None:
        own = f"{self.node.get_namespace()}/stg_driver_node"
        for status in msg.status:
            values = {v.key: v.value for v in status.values}
            if status.name == f"{own}: input validation":
                self.rejected = {k: int(v) for k, v in values.items()}
            elif status.name == f"{own}: outputs":
                self.driver, self.level, self.message = values, status.level, status.message


class Controller(Observer):
    """A test controller: answers each joint state of cycle k with a torque command for k."""

    def __init__(self, node) -> None:
        super().__init__(node)
        self.pub = node.create_publisher(
            JointTorqueCommand, names.JOINT_TORQUE_COMMAND_TOPIC, RELIABLE
        )
        self.sent: dict[int, np.ndarray] = {}
        self.extra = np.zeros(4)
        self.active = True
        self.hold: np.ndarray | None = None

    def law(self, k: int, q: np.ndarray) -> np.ndarray:
        """Gravity compensation, a PD about the first pose seen, a 2 Hz torque excitation."""
        self.hold = q if self.hold is None else self.hold
        wave = np.array([2.0, 4.0, 2.0, 1.0]) * math.sin(2 * math.pi * 2.0 * k * T)
        return WAM.gravity_torque(q) + 40.0 * (self.hold - q) + wave + self.extra

    def answer(self, msg: JointState) -> None:
        if not self.active:
            return
        k = cycle_of(msg.header.stamp)
        tau = self.law(k, np.array(msg.position))
        self.sent[k] = tau
        self.pub.publish(JointTorqueCommand(cycle=k, effort=tau.tolist()))


def enable(call, on: bool = True) -> str:
    response = call(SetBool, names.DRIVER_ENABLE_SERVICE, SetBool.Request(data=on))
    assert response.success
    return response.message


def test_lockstep_positions_within_a_quantum_and_torques_within_dac_resolution(
    start_node, ros_node, service_caller
):
    # The test's controller paces the loop from cycle 0 (with the outputs off the arm would
    # run free, faster than this reader takes its messages): outputs on from the start.
    loop = Controller(ros_node)
    loop.active = False  # until the simulator's ground truth is discovered too
    driver = start_node(
        "wam_drivers",
        "stg_driver_node",
        # a loaded CI machine may delay the test's own controller: no cycle may be missed here
        *("--ros-args", "-p", "command_timeout:=10.0", "-p", "diagnostics_period:=0.2"),
        *("-p", "enable_outputs_on_start:=true"),
    )
    states = ros_node.resolve_topic_name(names.JOINT_STATES_TOPIC)
    spin_until(
        ros_node,
        lambda: loop.pub.get_subscription_count() > 0 and ros_node.count_publishers(states) > 0,
        what="matching the driver",
    )
    sim = start_node("wam_sim", "sim_node")  # last: its first sample starts the loop
    truth = ros_node.resolve_topic_name(names.SIM_GROUND_TRUTH_JOINT_STATES_TOPIC)
    spin_until(
        ros_node,
        lambda: loop.states and ros_node.count_publishers(truth) > 0,
        what="the first joint state, and the ground truth's publisher",
    )
    end = time.monotonic() + 0.5  # the graph knows the publisher: let the readers match
    while time.monotonic() < end:
        rclpy.spin_once(ros_node, timeout_sec=0.01)
    loop.active = True
    loop.answer(loop.states[max(loop.states)])  # the driver waits for cycle 0's command
    first = 0
    spin_until(ros_node, lambda: len(loop.sent) >= 700, what="700 commanded cycles")
    clamp_from = max(loop.sent) + 5
    loop.extra = np.array([120.0, 0.0, 0.0, 0.0])  # J1: 6.2 A on M1, beyond the 3.94 A cable limit
    spin_until(ros_node, lambda: max(loop.sent) >= clamp_from + 30, what="clamped cycles")
    loop.extra = np.zeros(4)
    last = max(loop.sent) + 20
    spin_until(
        ros_node,
        lambda: max(loop.states) > last + 1 and max(loop.truth, default=-1) > last,
        what=f"truth beyond cycle {last} (states to {max(loop.states)}, truth to "
        f"{max(loop.truth, default=None)})",
    )

    # positions: every cycle, enabled or not, within one count per motor of the ground truth
    both = sorted(set(loop.states) & set(loop.truth))  # a loaded reader may miss some truth
    assert len(both) >= 200, (cycle_runs(loop.states), cycle_runs(loop.truth))
    errors = np.array([np.subtract(loop.states[k].position, loop.truth[k].position) for k in both])
    assert np.all(np.abs(errors) < QUANTUM), np.abs(errors).max(axis=0) / QUANTUM
    print(f"position error / quantum, per joint: {np.abs(errors).max(axis=0) / QUANTUM}")
    moved = np.ptp([loop.truth[k].position for k in both], axis=0)
    assert np.all(moved[:3] > 50 * QUANTUM[:3])  # the check covers real motion

    # torques: effort at t_{k+1} is what was applied for cycle k
    clamped, exact, with_truth = [], [], 0
    for k, tau in loop.sent.items():
        applied = loop.currents.get(k, [])
        if k <= first or k + 1 not in loop.states or not any(applied):
            continue
        effort = np.array(loop.states[k + 1].effort)
        if k in loop.truth:
            np.testing.assert_allclose(effort, loop.truth[k].effort, atol=1e-9)  # sim's torque
            with_truth += 1
        wanted = TR.currents_for(tau)
        over = np.abs(wanted) > TR.current_limit
        if over.any():
            clamped.append(k)
            np.testing.assert_allclose(np.abs(applied)[over], TR.current_limit[over], atol=2.5e-3)
            np.testing.assert_allclose(np.array(applied)[~over], wanted[~over], atol=1.3e-3)
        else:
            exact.append(k)
            assert np.all(np.abs(effort - tau) <= OUTPUT.resolution() / 2 + 1e-9), (k, effort - tau)
    assert len(exact) >= 600 and len(clamped) >= 25 and with_truth >= 200
    worst = max(np.abs(np.array(loop.states[k + 1].effort) - loop.sent[k]).max() for k in exact)
    print(
        f"{len(exact)} exact cycles, worst |effort - command| {worst:.2e} N·m; "
        f"{len(clamped)} clamped; resolution/2 {OUTPUT.resolution() / 2} N·m"
    )

    def clamps_reported() -> int:
        return sum(int(loop.driver.get(f"clamps.cable_limit.M{m}", 0)) for m in range(1, 5))

    spin_until(ros_node, lambda: clamps_reported() >= len(clamped), 10.0, "clamp counts")
    # every effort above answers its command
    assert loop.driver.get("missed_cycles", "0") == "0", loop.driver.get("last_missed_cycle")
    assert loop.rejected.get("rejected_total", 0) == 0
    assert loop.driver["state"] == "enabled" and loop.level == DiagnosticStatus.OK
    assert sim.alive() and driver.alive()


def check_watchdog_trip(watch: Observer, last: int, trips: int) -> None:
    """Currents held from ``last`` (the last commanded cycle), zero within watchdog_cycles."""
    after = sorted(k for k in watch.currents if k > last)
    zero = [k for k in after if not any(watch.currents[k])]
    assert zero, "the currents were never zeroed"
    assert zero[0] - last <= 10, cycle_runs(after)  # within the configured watchdog cycles
    print(f"currents zero {zero[0] - last} cycles after the last command; {len(after)} checked")
    assert all(not any(watch.currents[k]) for k in after if k >= zero[0])  # and stay off
    held = [k for k in after if k < zero[0]]
    assert all(watch.currents[k] == watch.currents[held[0]] for k in held)  # codes held before
    assert watch.level == DiagnosticStatus.ERROR and "no valid torque command" in watch.message
    assert int(watch.driver["watchdog_trips"]) == trips


def test_watchdog_zeroes_currents_when_the_commanding_process_dies(
    start_node, ros_node, service_caller
):
    start_node("wam_sim", "sim_node")
    start_node(
        "wam_drivers",
        "stg_driver_node",
        *("--ros-args", "-p", "watchdog_cycles:=10", "-p", "diagnostics_period:=0.2"),
    )
    watch = Observer(ros_node)
    # a long dwell: the sequence may not end by itself before this (lagging) reader saw 300
    # of its commands (it exits 1 when a pose is missed, and the test means to stop it)
    commander = start_node(
        "wam_drivers", "pose_sequence", "--keep-enabled", "--move-time", "1.0",
        "--dwell-time", "60.0",
    )  # fmt: skip
    spin_until(ros_node, lambda: len(watch.commands_seen) >= 300, 60.0, "pose_sequence")
    assert commander.alive(), commander.output()
    assert commander.stop() == 0, commander.output()  # the commanding process is gone
    spin_until(ros_node, lambda: watch.driver.get("state") == "watchdog fault", 20.0, "the trip")
    # The free-running arm's messages outpace this reader, which may miss the last commands:
    # the cycle of the trip is the driver's count, the currents after it are checked here.
    tripped = int(watch.driver["cycles"])
    spin_until(ros_node, lambda: len([k for k in watch.currents if k > tripped]) >= 100, 30.0)
    assert not any(any(c) for k, c in watch.currents.items() if k > tripped)
    assert watch.level == DiagnosticStatus.ERROR and "no valid torque command" in watch.message
    assert int(watch.driver["watchdog_trips"]) == 1

    # Re-enabled with this test's controller in the loop (it paces the arm: nothing is missed)
    loop = Controller(ros_node)
    spin_until(ros_node, lambda: loop.pub.get_subscription_count() > 0, what="matching")
    enable(service_caller)
    resumed = max(watch.currents) + 5
    spin_until(ros_node, lambda: any(any(c) for k, c in loop.currents.items() if k > resumed))
    spin_until(ros_node, lambda: len([k for k in loop.sent if k > resumed]) >= 100)
    loop.active = False  # then the controller falls silent: the exact trip cycle is known
    last = max(loop.sent)
    spin_until(ros_node, lambda: len([k for k in loop.currents if k > last]) >= 100, 30.0)
    check_watchdog_trip(loop, last, trips=2)


class FakeSim(Observer):
    """The test plays sim_node: publishes encoder counts of cycle k, one at a time."""

    def __init__(self, node) -> None:
        super().__init__(node)
        self.counts_pub = node.create_publisher(EncoderCounts, names.ENCODER_COUNTS_TOPIC, RELIABLE)
        self.command_pub = node.create_publisher(
            JointTorqueCommand, names.JOINT_TORQUE_COMMAND_TOPIC, RELIABLE
        )
        self.cycle = -1
        self.offset = np.array([1234, 16_777_000, 99, 5_000_000])  # power-up offset

    def sample(self, q=HOME, cycle: int | None = None, **fields) -> None:
        self.cycle = self.cycle + 1 if cycle is None else cycle
        counts = (TR.encoder_counts(TR.motor_positions(q)) + self.offset) % (1 << 24)
        msg = EncoderCounts(
            cycle=self.cycle, counts=counts.tolist(), counter_bits=24, counts_per_revolution=4096
        )
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(self.cycle * 1_000_000, 10**9)
        for key, value in fields.items():
            setattr(msg, key, value)
        self.counts_pub.publish(msg)

    def command(self, cycle: int, effort) -> None:
        self.command_pub.publish(JointTorqueCommand(cycle=cycle, effort=list(effort)))

    def step(self, effort=None) -> None:
        """One cycle: sample, wait for its joint state, command (if given), wait for currents."""
        self.sample()
        k = self.cycle
        spin_until(self.node, lambda: k in self.states, what=f"joint state {k}")
        if effort is not None:
            self.command(k, effort)
        spin_until(self.node, lambda: k in self.currents, what=f"currents of {k}")


def start_alone(start_node, ros_node, *params: str):
    args = ["--ros-args", "-p", "diagnostics_period:=0.1", "-p", "command_timeout:=5.0"]
    for p in params:
        args += ["-p", p]
    node = start_node("wam_drivers", "stg_driver_node", *args)
    sim = FakeSim(ros_node)
    states = ros_node.resolve_topic_name(names.JOINT_STATES_TOPIC)

    def matched() -> bool:
        return (
            sim.command_pub.get_subscription_count() > 0
            and sim.counts_pub.get_subscription_count() > 0
            and ros_node.count_publishers(states) > 0
        )

    spin_until(ros_node, matched, what="matching")
    deadline = time.monotonic() + 30
    while sim.cycle < 0 or 0 not in sim.states:  # until the driver hears us
        assert time.monotonic() < deadline, node.output()
        sim.sample(cycle=0)
        time.sleep(0.05)
        rclpy.spin_once(ros_node, timeout_sec=0.05)
    return node, sim


def test_bad_commands_are_rejected_counted_and_never_applied(start_node, ros_node):
    node, sim = start_alone(start_node, ros_node, "enable_outputs_on_start:=true")
    sim.command(0, np.zeros(4))
    spin_until(ros_node, lambda: 0 in sim.currents)
    good = TR.joint_torques_from_currents([0.5, -0.3, 0.2, 0.1])
    sim.step(good)
    applied = sim.currents[sim.cycle]
    np.testing.assert_allclose(applied, [0.5, -0.3, 0.2, 0.1], atol=1.3e-3)
    beyond_peak = TR.joint_torques_from_currents(peak_currents(TR) * [0.0, 1.05, 0.0, 0.0])
    answering = {  # each answers the waiting cycle as missed: the codes are held
        "3 values": [1.0, 2.0, 3.0],
        "not a finite": [0.0, math.nan, 0.0, 0.0],
        "beyond its peak": beyond_peak.tolist(),
    }
    for reason, effort in answering.items():
        sim.step(effort)
        assert sim.currents[sim.cycle] == applied, reason
        spin_until(ros_node, lambda reason=reason: reason in node.output(), what=reason)
    sim.sample()
    k = sim.cycle
    spin_until(ros_node, lambda: k in sim.states)
    for cycle, reason in ((k - 1, "is stale"), (k + 1, "is ahead of")):  # one at a time:
        sim.command(cycle, [50.0] * 4)  # the driver's inbox holds one message
        spin_until(ros_node, lambda reason=reason: reason in node.output(), what=reason)
    assert k not in sim.currents  # still waiting for the command of cycle k
    sim.command(k, good)
    spin_until(ros_node, lambda: k in sim.currents)
    np.testing.assert_allclose(sim.currents[k], applied)
    spin_until(ros_node, lambda: sim.rejected.get("rejected.joint_torque_command") == 5, 10.0)
    spin_until(ros_node, lambda: sim.driver.get("missed_cycles") == "3", 10.0)  # own report
    assert sim.driver["state"] == "enabled"
    assert node.alive()


def test_bad_encoder_counts_are_rejected(start_node, ros_node):
    node, sim = start_alone(start_node, ros_node)
    before = len(sim.states)
    bad = (
        {"counts": [1, 2, 3]},
        {"counter_bits": 16},
        {"counts": [0, 0, 0, 1 << 24]},
        {"cycle": 0},  # older than cycle 2, the last accepted sample (below)
    )
    for i, fields in enumerate(bad, start=1):  # one at a time: the inbox holds one
        if i == len(bad):
            sim.sample(cycle=2)
            spin_until(ros_node, lambda: 2 in sim.states)
        sim.sample(**fields)
        counted = f"rejected encoder_counts ({i} so far)"
        spin_until(ros_node, lambda counted=counted: counted in node.output(), what=counted)
    spin_until(ros_node, lambda: sim.rejected.get("rejected.encoder_counts") == 4, 10.0)
    assert sorted(sim.states)[before:] == [2]
    assert node.alive()


def test_outputs_start_off_until_enabled_and_their_state_is_latched(
    start_node, ros_node, service_caller
):
    node, sim = start_alone(start_node, ros_node)
    outputs: list[bool] = []
    ros_node.create_subscription(
        Bool, names.DRIVER_OUTPUTS_ENABLED_TOPIC, lambda m: outputs.append(m.data), LATCHED
    )
    spin_until(ros_node, lambda: outputs, what="the latched output state")
    assert outputs[-1] is False
    effort = TR.joint_torques_from_currents([0.5, 0.5, 0.5, 0.5])
    for _ in range(3):  # answered at once with zero currents; commands ignored
        sim.sample()
        spin_until(ros_node, lambda: sim.cycle in sim.currents)
        sim.command(sim.cycle, effort)
        assert not any(sim.currents[sim.cycle])
    assert "outputs enabled" in enable(service_caller)
    spin_until(ros_node, lambda: outputs[-1] is True, what="outputs_enabled true")
    sim.step(effort)
    np.testing.assert_allclose(sim.currents[sim.cycle], [0.5, 0.5, 0.5, 0.5], atol=1.3e-3)
    service_caller(Trigger, names.DRIVER_EMERGENCY_STOP_SERVICE, Trigger.Request())
    spin_until(ros_node, lambda: outputs[-1] is False, what="outputs_enabled false")
    assert node.alive()


def test_emergency_stop_latches_until_re_enabled(start_node, ros_node, service_caller):
    node, sim = start_alone(start_node, ros_node, "enable_outputs_on_start:=true")
    effort = TR.joint_torques_from_currents([0.5, 0.5, 0.5, 0.5])
    sim.step(effort)
    assert any(sim.currents[sim.cycle])
    sim.sample()
    k = sim.cycle
    spin_until(ros_node, lambda: k in sim.states)
    stop = service_caller(Trigger, names.DRIVER_EMERGENCY_STOP_SERVICE, Trigger.Request())
    assert stop.success and "latched" in stop.message
    spin_until(ros_node, lambda: k in sim.currents)  # the waiting cycle answered with zeros
    assert not any(sim.currents[k])
    for _ in range(3):
        sim.sample()
        spin_until(ros_node, lambda: sim.cycle in sim.currents)  # answered at once, zero
        sim.command(sim.cycle, effort)
        assert not any(sim.currents[sim.cycle])
    spin_until(ros_node, lambda: int(sim.driver.get("ignored_while_off", 0)) >= 3)
    assert sim.driver["state"] == "emergency stop" and sim.level == DiagnosticStatus.ERROR
    assert "cleared emergency stop" in enable(service_caller)
    sim.step(effort)
    assert any(sim.currents[sim.cycle])
    assert "outputs disabled" in enable(service_caller, False)
    sim.step(effort)
    assert not any(sim.currents[sim.cycle])
    assert node.alive()


def test_parameters_live_refused_and_at_start_up(start_node, ros_node, parameters):
    node, sim = start_alone(start_node, ros_node, "enable_outputs_on_start:=true")
    sim.command(0, np.zeros(4))
    sim.step(TR.joint_torques_from_currents([3.0, 0.0, 0.0, 0.0]))
    assert sim.currents[sim.cycle][0] == pytest.approx(3.0, abs=1.3e-3)
    ok = parameters.set("stg_driver_node", current_limit_fraction=0.5)
    assert ok[0].successful
    sim.step(TR.joint_torques_from_currents([3.0, 0.0, 0.0, 0.0]))
    assert sim.currents[sim.cycle][0] == pytest.approx(0.5 * TR.current_limit[0], abs=2.5e-3)
    for bad in ({"watchdog_cycles": 0}, {"backend": "hardware"}, {"command_timeout": math.nan}):
        result = parameters.set("stg_driver_node", **bad)
        assert not result[0].successful and result[0].reason
    described = parameters.describe("stg_driver_node", "watchdog_cycles", "home_positions")
    assert described[0].description and described[1].read_only
    spin_until(ros_node, lambda: sim.rejected.get("rejected.parameter", 0) >= 2, 10.0)
    node.stop()
    bad = start_node(
        "wam_drivers", "stg_driver_node", "--ros-args", "-p", "home_positions:=[0.0, 3.0, 0.0, 0.0]"
    )
    deadline = time.monotonic() + 30
    while bad.alive() and time.monotonic() < deadline:
        time.sleep(0.1)
    output = bad.output()
    assert bad.stop() == 2
    lines = [line for line in output.splitlines() if line.strip()]
    assert lines[-1].startswith("error: parameter home_positions")
    assert "Traceback" not in output


def test_pose_sequence_drives_the_arm_through_poses_via_the_driver(
    start_node, run_executable, tmp_path
):
    start_node("wam_sim", "sim_node")
    driver = start_node("wam_drivers", "stg_driver_node")
    poses = "0.1 0.9 0.2 1.5; 0.0 0.6 -0.4 1.2"
    result = run_executable(
        "wam_drivers",
        "pose_sequence",
        *("--poses", poses, "--move-time", "0.8", "--dwell-time", "0.4"),
        *("--output-dir", str(tmp_path)),
        timeout=120.0,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "outputs enabled" in result.stdout and "outputs disabled" in result.stdout
    errors = [
        float(line.split("= ")[1].split()[0])
        for line in result.stdout.splitlines()
        if "max |q" in line
    ]
    assert len(errors) == 2 and max(errors) < 5.0  # mrad at the end of each dwell
    assert (tmp_path / "pose_sequence.png").is_file()
    assert "watchdog tripped" not in driver.output()


def test_hardware_backend_without_port_access_stops_with_one_line(start_node, tmp_path):
    """The hardware backend is untested on a real card; without one it must fail clearly."""
    for device, reason in (
        (tmp_path / "missing", "CAP_SYS_RAWIO"),
        (tmp_path / "image", "no ServoToGo card"),
    ):
        if device.name == "image":
            device.write_bytes(bytes(0x800))  # port space without a card
        process = start_node(
            "wam_drivers",
            "stg_driver_node",
            *("--ros-args", "-p", "backend:=hardware", "-p", f"port_device:={device}"),
        )
        deadline = time.monotonic() + 30
        while process.alive() and time.monotonic() < deadline:
            time.sleep(0.1)
        output = process.output()
        assert process.stop() == 2
        assert output.strip().splitlines()[-1].startswith("error: ") and reason in output
        assert "Traceback" not in output
