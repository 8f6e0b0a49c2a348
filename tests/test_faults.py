"""Fault tests over DDS (issue 13, item 6): the node set in lockstep, one node per process.

* a killed velocity estimator: the controller aborts its goal into the hold within its
  stale-input limit (``state_timeout``), the driver's watchdog zeroes the currents once
  torque commands stop, and the simulator's ground truth shows the joints unpowered;
* NaN, infinite and spiking raw wrenches on ``wam/ft/raw`` (published by the test next to
  the simulator's): jr3_node rejects and counts the non-finite ones, no non-finite torque is
  ever published, and a spike beyond ``max_force`` aborts a contact goal;
* a killed and restarted controller: the currents stay zero until ``wam/driver/enable``,
  then the arm tracks a goal again;
* SIGINT on the main job (``run_task``): no traceback, no process and no Fast DDS shared
  memory left behind, a readable bag.

Each node runs from its installed executable in the test's namespace; every node is
stopped by signal (SIGTERM/SIGINT: rclpy's clean stop), never SIGKILL, so nothing leaks.
"""

from __future__ import annotations

import math
import os
import re
import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3, Wrench, WrenchStamped
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from wam_bringup.bag import read_bag
from wam_bringup.run_task import contact_model, goal_message
from wam_bringup.scenarios import Surfaces
from wam_bringup.system import node_set, processes
from wam_bringup.task import hold_with_wrench, min_jerk_segment
from wam_description import names
from wam_description.model import shared_model
from wam_description.node_support import seconds
from wam_interfaces.action import ExecuteHybridTrajectory
from wam_interfaces.msg import (
    ContactModel,
    HybridReference,
    JointTorqueCommand,
    MotorCurrentCommand,
)
from wam_interfaces.srv import SetEnvironment
from wam_sim.scenarios import Q_PLANE, UP

T = 1e-3
UP_TIMEOUT = 120.0  # s for a node process to come up on a loaded machine
WAIT = 120.0  # s for anything that takes a few hundred lockstep cycles
STATE_TIMEOUT = 10.0  # s: controller_node's stale-input limit (wall clock)
WATCHDOG_PERIOD = 0.25 * STATE_TIMEOUT  # its check timer (controller_node: state_timeout / 4)
COMMAND_TIMEOUT = 2.0  # s: a lockstep cycle waits this long for its torque command
WATCHDOG_CYCLES = 4  # consecutive missed cycles that trip the driver's watchdog
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
CONTROLLER = ("-p", f"state_timeout:={STATE_TIMEOUT}", "-p", "wrench_wait:=1.0")  # lockstep
SPIKE_LEAD = 12  # cycles (below the controller's stale_cycles, 20)


def wait_for(done: Callable[[], bool], what: str, timeout: float = WAIT) -> None:
    deadline = time.monotonic() + timeout
    while not done():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.01)


def wait_up(*processes) -> None:
    for process in processes:
        wait_for(
            lambda p=process: "publishes:" in p.output() or not p.alive(),
            f"{process.name} to come up",
            UP_TIMEOUT,
        )
        assert process.alive(), process.output()


class Received(dict):
    """A dict that the spin thread fills while the test reads it: iterating goes over a copy
    (taken in one step under the GIL), so a reader never sees it change size."""

    def __iter__(self):
        return iter(list(super().keys()))

    def keys(self):
        return list(super().keys())

    def values(self):
        return list(super().values())

    def items(self):
        return list(super().items())


class Observer:
    """The test's view of the loop: every torque and current command, the ground truth, the
    controller's references and /diagnostics, spun in a background thread."""

    def __init__(self, node) -> None:
        self.node = node
        self.torques: dict[int, list[float]] = Received()
        self.currents: dict[int, list[float]] = Received()
        self.truth: dict[int, tuple[np.ndarray, np.ndarray]] = Received()
        self.references: dict[int, bool] = Received()
        self.reference_positions: dict[int, np.ndarray] = Received()
        self.raw_stamp = -math.inf
        self.diagnostics: dict[str, dict[str, str]] = Received()
        self.messages: dict[str, str] = Received()
        sub = node.create_subscription
        sub(JointTorqueCommand, names.JOINT_TORQUE_COMMAND_TOPIC, self._torque, RELIABLE)
        sub(MotorCurrentCommand, names.MOTOR_CURRENT_COMMAND_TOPIC, self._current, RELIABLE)
        sub(JointState, names.SIM_GROUND_TRUTH_JOINT_STATES_TOPIC, self._truth, RELIABLE)
        sub(HybridReference, names.HYBRID_REFERENCE_TOPIC, self._reference, RELIABLE)
        sub(WrenchStamped, names.FT_RAW_TOPIC, self._raw, RELIABLE)
        sub(DiagnosticArray, names.DIAGNOSTICS_TOPIC, self._diagnostics, 100)
        self.raw_pub = node.create_publisher(WrenchStamped, names.FT_RAW_TOPIC, 10)
        self.action = ActionClient(
            node, ExecuteHybridTrajectory, names.EXECUTE_HYBRID_TRAJECTORY_ACTION
        )
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.02)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5.0)
        self.executor.remove_node(self.node)

    # --- callbacks ------------------------------------------------------------------------
    def _torque(self, msg) -> None:
        self.torques[msg.cycle] = list(msg.effort)

    def _current(self, msg) -> None:
        self.currents[msg.cycle] = list(msg.currents)

    def _truth(self, msg) -> None:
        cycle = round(seconds(msg.header.stamp) / T)
        self.truth[cycle] = (np.array(msg.position), np.array(msg.effort))

    def _reference(self, msg) -> None:
        self.references[msg.cycle] = msg.active
        self.reference_positions[msg.cycle] = np.array(msg.positions)

    def _raw(self, msg) -> None:
        stamp = seconds(msg.header.stamp)
        if math.isfinite(msg.wrench.force.z) and abs(msg.wrench.force.z) < 100.0:
            self.raw_stamp = max(self.raw_stamp, stamp)  # the simulator's, not ours

    def _diagnostics(self, msg) -> None:
        for status in msg.status:
            self.diagnostics[status.name] = {v.key: v.value for v in status.values}
            self.messages[status.name] = status.message

    # --- queries --------------------------------------------------------------------------
    def status(self, suffix: str) -> dict[str, str]:
        """The newest values of the /diagnostics status whose name ends with ``suffix``
        (``{}`` until one arrived)."""
        found = [v for k, v in self.diagnostics.items() if k.endswith(suffix)]
        return found[-1] if found else {}

    def message(self, suffix: str) -> str:
        found = [v for k, v in self.messages.items() if k.endswith(suffix)]
        return found[-1] if found else ""

    @property
    def cycle(self) -> int:
        return max(self.truth, default=-1)

    def q(self) -> np.ndarray:
        wait_for(lambda: self.truth, "the ground truth")
        return self.truth[self.cycle][0].copy()

    def settled(self, since: int = 0, window: int = 200, tolerance: float = 1e-4) -> np.ndarray:
        """The pose once the arm has moved less than ``tolerance`` rad over ``window`` cycles
        (all after cycle ``since``)."""

        def still() -> bool:
            k = self.cycle
            if k - window < since or k - window not in self.truth:
                return False
            return np.abs(self.truth[k][0] - self.truth[k - window][0]).max() < tolerance

        wait_for(still, "the arm to come to rest")
        return self.q()

    def call(self, srv_type, name: str, request, timeout: float = WAIT):
        client = self.node.create_client(srv_type, name)
        assert client.wait_for_service(timeout_sec=timeout), name
        future = client.call_async(request)
        wait_for(future.done, f"the reply of {name}", timeout)
        self.node.destroy_client(client)
        return future.result()

    def send(self, goal) -> Any:
        """Send ``goal``; returns the future of its result (the goal must be accepted)."""
        assert self.action.wait_for_server(timeout_sec=WAIT)
        sent = self.action.send_goal_async(goal)
        wait_for(sent.done, "the goal response")
        assert sent.result().accepted
        return sent.result().get_result_async()

    def result(self, future) -> Any:
        wait_for(future.done, "the goal's result", 4 * WAIT)
        return future.result().result

    def free_move(self, target, duration: float) -> Any:
        segment = min_jerk_segment("move", self.q(), np.asarray(target), duration, dwell=0.1)
        return self.send(goal_message(segment, ContactModel(type=ContactModel.NONE)))

    def enable(self, on: bool = True) -> None:
        reply = self.call(SetBool, names.DRIVER_ENABLE_SERVICE, SetBool.Request(data=on))
        assert reply.success, reply.message


@pytest.fixture
def loop(start_node, ros_node, tmp_path, jr3_calibration):
    """The 1 kHz chain in lockstep, each node in a process of its own (sim_node last, as
    the main job starts it): returns (processes by executable, observer)."""
    driver = ("-p", "enable_outputs_on_start:=true", "-p", f"command_timeout:={COMMAND_TIMEOUT}",
              "-p", f"watchdog_cycles:={WATCHDOG_CYCLES}")  # fmt: skip
    jr3 = ("-p", f"calibration_file:={jr3_calibration(tmp_path / 'jr3.yaml')}")
    processes = {
        "stg_driver_node": start_node("wam_drivers", "stg_driver_node", "--ros-args", *driver),
        "velocity_estimator_node": start_node("wam_drivers", "velocity_estimator_node"),
        "jr3_node": start_node("wam_drivers", "jr3_node", "--ros-args", *jr3),
        "controller_node": start_node(
            "wam_hybrid_control", "controller_node", "--ros-args", *CONTROLLER
        ),
    }
    wait_up(*processes.values())
    observer = Observer(ros_node)
    processes["sim_node"] = start_node("wam_sim", "sim_node")
    wait_up(processes["sim_node"])
    wait_for(lambda: len(observer.torques) > 20, "the loop to run")
    # holding, the controller needs no contact wrench: wait until the JR3 chain reached it
    # (a discovery delayed under load once left it without any when a contact goal began)
    wait_for(lambda: int(observer.status("controller_node: controller").get("wrenches", 0)) > 0,
             "the controller's first contact wrench")  # fmt: skip
    yield processes, observer
    observer.close()


def terminate(process) -> None:
    """``kill PID`` (SIGTERM): the node stops (cleanly, releasing its shared memory)."""
    os.kill(process.pid, signal.SIGTERM)
    wait_for(lambda: not process.alive(), f"{process.name} to exit")


def test_killed_estimator_aborts_goal_and_trips_the_watchdog(loop):
    processes, obs = loop
    future = obs.free_move(obs.q() + np.array([0.0, -0.3, 0.0, 0.3]), duration=3.0)
    wait_for(lambda: sum(obs.references.values()) > 100, "the goal to run 100 cycles")
    terminate(processes["velocity_estimator_node"])
    killed_at = obs.cycle
    result = obs.result(future)
    assert not result.success
    # whichever comes first: the controller's stale-state limit, or the driver's watchdog
    # trip (the outputs go off: wam/driver/outputs_enabled)
    stale = re.search(r"stale joint state: none for ([0-9.]+) s", result.message)
    if stale:
        age = float(stale.group(1))
        print(f"abort after {age:.3f} s without a state (state_timeout {STATE_TIMEOUT} s)")
        assert STATE_TIMEOUT < age < STATE_TIMEOUT + WATCHDOG_PERIOD + 1.0  # timer jitter
    else:
        assert result.message.startswith("driver outputs off"), result.message
        print("abort on the driver's watchdog trip, before the stale-state limit")

    # the driver: no command for WATCHDOG_CYCLES cycles -> fault, zero currents from then on
    wait_for(lambda: obs.message("outputs").startswith("watchdog fault"), "the watchdog fault")
    driver = processes["stg_driver_node"]
    wait_for(lambda: "watchdog tripped" in driver.output(), "the driver's log")
    wait_for(lambda: obs.cycle > killed_at + 200, "the arm to move unpowered")
    last_command = max(obs.torques)
    no_command = [k for k in sorted(obs.currents) if k > last_command]
    held = no_command[: WATCHDOG_CYCLES - 1]  # missed cycles hold the last currents
    zeroed = no_command[WATCHDOG_CYCLES - 1 :]
    print(f"last torque command of cycle {last_command}, killed at cycle {killed_at}; "
          f"watchdog tripped at cycle {zeroed[0]}")  # fmt: skip
    for k in held:
        np.testing.assert_array_equal(obs.currents[k], obs.currents[last_command])
    assert zeroed[0] - last_command == WATCHDOG_CYCLES
    assert all(not any(obs.currents[k]) for k in zeroed)
    # ground truth: the motors apply nothing (effort = applied joint torque, no torque noise)
    # and the arm sags under gravity
    efforts = np.array([obs.truth[k][1] for k in obs.truth if k > zeroed[0]])
    np.testing.assert_array_equal(efforts, 0.0)
    drop = obs.truth[obs.cycle][0] - obs.truth[zeroed[0]][0]
    print(f"joint drift unpowered over {obs.cycle - zeroed[0]} cycles: {drop.round(3)} rad")
    assert np.abs(drop).max() > 0.01
    wait_for(lambda: obs.status("outputs").get("watchdog_trips") == "1", "one watchdog trip")


def test_nan_and_spikes_in_the_raw_wrench(loop):
    _, obs = loop
    q = obs.q()
    tip_plane = _plane_under_tip(q)
    reply = obs.call(SetEnvironment, names.SIM_SET_ENVIRONMENT_SERVICE,
                     SetEnvironment.Request(environment=contact_model(tip_plane)))  # fmt: skip
    assert reply.success, reply.message
    # non-finite readings next to the simulator's: rejected, counted, the loop goes on
    bad = [math.nan, math.inf, -math.inf] * 4
    for value in bad:
        obs.raw_pub.publish(_raw(obs.raw_stamp, [0.0, 0.0, value, 0.0, 0.0, 0.0]))
        time.sleep(0.05)
    jr3 = "jr3_node: input validation"
    wait_for(lambda: obs.status(jr3).get("rejected.ft_raw") == str(len(bad)),
             "jr3_node to count the non-finite readings")  # fmt: skip
    print(f"jr3_node counted {len(bad)} non-finite raw readings: {obs.status(jr3)}")

    # a contact goal pressing 5 N at the held pose, then a 200 N spike: over-force abort
    q = obs.q()
    push = np.array([0.0, 0.0, 5.0, 0.0, 0.0, 0.0])
    segment = hold_with_wrench("press", q, np.zeros(6), push, duration=2.0)
    future = obs.send(goal_message(segment, contact_model(_plane_under_tip(q))))
    wait_for(lambda: sum(obs.references.values()) > 300 or future.done(), "the goal to press")
    assert not future.done(), obs.result(future).message
    # the spike is stamped SPIKE_LEAD cycles ahead: jr3_node takes it as that cycle's reading
    # (the simulator's readings in between are out of order, the one of that cycle a
    # duplicate); if it arrived too late (rejected as out of order), try again
    spikes = []
    for _attempt in range(5):
        spikes.append(round(obs.raw_stamp / T) + SPIKE_LEAD)
        obs.raw_pub.publish(_raw(spikes[-1] * T, [0.0, 0.0, -200.0, 0.0, 0.0, 0.0]))
        wait_for(lambda s=spikes[-1]: future.done() or obs.cycle > s + 100, "the spike's cycle")
        if future.done():
            break
    result = obs.result(future)
    assert not result.success
    assert "beyond max_force" in result.message, result.message
    # the abort: the first hold after the goal's references (the result may reach this
    # observer after it saw 100 more cycles, so the spike may be an earlier attempt's)
    pressed = min(k for k, active in obs.references.items() if active)

    def holds() -> list[int]:
        return [k for k, active in obs.references.items() if k > pressed and not active]

    wait_for(lambda: holds(), "the hold's references after the abort")
    aborted = min(holds())
    spiked = max((s for s in spikes if s <= aborted), default=None)
    assert spiked is not None, (spikes, aborted)
    print(f"spike at cycle {spiked}, goal aborted at cycle {aborted}: {result.message}")
    assert spiked <= aborted <= spiked + 2

    wait_for(lambda: obs.cycle > aborted + 100, "100 cycles of hold")
    torques = np.array(list(obs.torques.values()))
    span = max(obs.torques) - min(obs.torques) + 1
    print(f"{len(torques)} torque commands recorded of {span} cycles, all finite")
    assert len(torques) > 0.9 * span
    assert np.all(np.isfinite(torques))
    # the driver never saw a non-finite command (late ones, on a loaded machine, it may reject)
    assert "not a finite number" not in loop[0]["stg_driver_node"].output()


def _plane_under_tip(q) -> Surfaces:
    tip = shared_model("pawn").frame_position(q, names.TIP_FRAME)
    return Surfaces(ContactModel.PLANE, np.array([tip]), np.array([UP]))


def _raw(stamp: float, wrench) -> WrenchStamped:
    msg = WrenchStamped()
    ns = round(stamp * 1e9) if math.isfinite(stamp) else 0
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
    msg.header.frame_id = names.SENSOR_FRAME
    w = [float(x) for x in wrench]
    msg.wrench = Wrench(force=Vector3(x=w[0], y=w[1], z=w[2]),
                        torque=Vector3(x=w[3], y=w[4], z=w[5]))  # fmt: skip
    return msg


def test_restarted_controller_needs_an_explicit_enable(loop, start_node):
    processes, obs = loop
    terminate(processes["controller_node"])
    wait_for(lambda: obs.message("outputs").startswith("watchdog fault"), "the watchdog fault")
    last_old = max(obs.torques)
    restarted = start_node("wam_hybrid_control", "controller_node", "--ros-args", *CONTROLLER)
    wait_up(restarted)
    wait_for(lambda: len([k for k in obs.torques if k > last_old]) > 200, "commands again")
    # commands flow again, yet the outputs stay off: zero currents, a disabled driver
    first = min(k for k in obs.torques if k > last_old)
    # the currents reach this observer on their own topic, maybe behind the commands
    wait_for(lambda: len([k for k in obs.currents if k >= first]) > 150, "the answers")
    answered = [k for k in obs.currents if k >= first]
    print(f"old controller's last command: cycle {last_old}; the restarted one's first: "
          f"cycle {first}; {len(answered)} cycles answered with zero currents")  # fmt: skip
    assert len(answered) > 150
    assert all(not any(obs.currents[k]) for k in answered)
    assert obs.message("outputs").startswith("watchdog fault")
    fallen = obs.settled()
    obs.enable()
    enabled = obs.cycle
    # the restarted controller knew the outputs were off (latched): it holds where the arm is
    held = obs.settled(since=enabled)
    print(f"fallen onto the stops at {fallen.round(3)} rad; after the enable the hold moved "
          f"the arm by {np.abs(held - fallen).max():.3f} rad to {held.round(3)}")  # fmt: skip
    assert np.abs(held - fallen).max() < 0.02  # held where it lay: no jump
    # then back to the start pose, from within the joint limits
    wam = shared_model("pawn")
    start = np.clip(held, wam.lower, wam.upper)
    segment = min_jerk_segment("back", start, Q_PLANE, 1.5, dwell=0.1)
    future = obs.send(goal_message(segment, ContactModel(type=ContactModel.NONE)))
    result = obs.result(future)
    assert result.success, result.message
    print(f"after the re-enable: rms joint error {result.rms_position_error:.2e} rad "
          f"over {result.executed_cycles} cycles")  # fmt: skip
    assert result.rms_position_error < 5e-3
    later = [k for k in obs.currents if k > enabled + 10]
    assert any(any(obs.currents[k]) for k in later)


def test_outputs_off_abort_the_goal_and_the_arm_is_held_where_it_lies_after(loop):
    processes, obs = loop
    future = obs.free_move(obs.q() + np.array([0.0, -0.3, 0.0, 0.3]), duration=3.0)
    wait_for(lambda: sum(obs.references.values()) > 100, "the goal to run 100 cycles")
    obs.call(Trigger, names.DRIVER_EMERGENCY_STOP_SERVICE, Trigger.Request())
    stopped = obs.q()
    result = obs.result(future)
    assert not result.success and "driver outputs off" in result.message, result.message
    # unpowered, the arm falls away from where the outputs went off
    wait_for(lambda: np.abs(obs.q() - stopped).max() > 0.1, "the arm to fall 0.1 rad")
    refused = obs.action.send_goal_async(
        goal_message(
            min_jerk_segment("up", obs.q(), Q_PLANE, 1.0, dwell=0.1),
            ContactModel(type=ContactModel.NONE),
        )
    )
    wait_for(refused.done, "the goal response")
    reply = obs.result(refused.result().get_result_async())
    assert not reply.success and "outputs are off" in reply.message, reply.message
    obs.enable()
    enabled = obs.cycle

    # The controller learns of the enable from the driver's outputs topic, some cycles after
    # the observer (how many depends on the machine's load and on how fast the lockstep loop
    # runs); meanwhile the arm falls and the hold follows it. From the cycle the controller
    # held it on, the hold target is fixed: where the arm was then, not where it stopped.
    def references_after() -> list[int]:
        return sorted(k for k in obs.reference_positions if k > enabled)

    def held_still(cycles: int = 200) -> bool:
        after = references_after()
        last = obs.reference_positions[after[-1]] if after else None
        return len(after) > cycles and all(
            np.array_equal(obs.reference_positions[k], last) for k in after[-cycles:]
        )

    wait_for(held_still, "the hold target to stand still for 200 cycles after the enable")
    after = references_after()
    target = obs.reference_positions[after[-1]]
    fixed = next(k for k in after if np.array_equal(obs.reference_positions[k], target))
    for k in after:
        if k >= fixed:  # once held, never moved again
            np.testing.assert_array_equal(obs.reference_positions[k], target)
    lying = obs.truth[min(obs.truth, key=lambda k: abs(k - fixed))][0]
    print(f"outputs off at {stopped.round(3)} rad; held after the enable at {target.round(3)} "
          f"rad, {np.abs(target - lying).max():.2e} rad from the arm's pose at that moment, "
          f"{np.abs(target - stopped).max():.3f} rad from the stop pose")  # fmt: skip
    assert np.abs(target - stopped).max() > 0.05  # no pull back to the stop pose
    assert np.abs(target - lying).max() < 0.05
    assert "driver outputs off" in processes["controller_node"].output()


def _shm() -> set[str]:
    return set(os.listdir("/dev/shm"))


def _children(pid: int) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                found.append(int(entry.name))
    return found


def _mapped_shm(pid: int) -> set[str]:
    try:
        maps = Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return set()
    return {Path(line.split()[-1]).name for line in maps.splitlines() if "/dev/shm/" in line}


def _running(pid: int, command: str) -> bool:
    try:
        cmdline = Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace")
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z" and command in cmdline


def test_sigint_on_the_main_job(start_node, tmp_path, calibrated_ros_home):
    before = _shm()
    job = start_node("wam_bringup", "run_task", "--calibration", "skip", "--disturbances",
                     "none", "--output-dir", str(tmp_path))  # fmt: skip
    wait_for(lambda: "executing 'approach'" in job.output() or not job.alive(),
             "the main job to execute its first goal", 4 * WAIT)  # fmt: skip
    assert job.alive(), job.output()
    children = {pid: Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace")
                for pid in _children(job.pid)}  # fmt: skip
    mapped = set().union(*(_mapped_shm(pid) for pid in [job.pid, *children]))
    status = job.stop(timeout=120.0)
    output = job.log_path.read_text(errors="replace")
    assert status == 0, output
    assert "Traceback" not in output, output
    print(f"run_task exited {status} after SIGINT; {len(children)} node processes")
    assert len(children) == len(processes(node_set())) + 1  # the layout and bag_recorder
    left = [pid for pid, cmd in children.items() if _running(pid, cmd)]
    assert not left, left
    created = _shm() - before
    leaked = {name for name in created & mapped if "port" not in name}
    left_behind = created & mapped
    print(f"{len(mapped)} shared-memory files mapped by the job's processes; created during "
          f"the test and still there: {sorted(left_behind)}")  # fmt: skip
    assert not leaked, leaked
    (bag,) = tmp_path.glob("task-plane-*/bag")
    messages = list(read_bag(bag))
    print(f"bag readable: {len(messages)} messages")
    assert messages
