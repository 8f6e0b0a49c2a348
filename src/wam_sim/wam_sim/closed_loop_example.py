"""``closed_loop_example``: drive ``sim_node`` from a controller in another process, over DDS.

How a controller talks to the simulated robot at motor level, the way it would talk to the
ServoToGo card: each cycle k it reads ``EncoderCounts`` (cycle k), decodes the joint angles
through the transmission (homed on the first sample, where the reset put the arm at ``START``:
the counters start from a power-up offset), and answers with a ``MotorCurrentCommand`` for
cycle k. The control law is a gravity-compensating joint PD,
``τ = g(q) + Kp (q_d − q) + Kd (q̇_d − q̂̇)`` (q̂̇ by differencing
the decoded angles), tracking a smooth sinusoid about the start configuration.
The simulator's ground truth is recorded and a figure of the tracking is saved. In lockstep
mode, the run also reports how many cycles per wall-clock second the loop achieved.

Usage: ``closed_loop_example --output-dir DIR [--seconds 3]`` with ``sim_node`` running.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from wam_description import names
from wam_description.model import shared_model
from wam_description.node_support import ServiceCallError, call_service, run_script, seconds
from wam_description.transmission import wam_transmission
from wam_interfaces.msg import EncoderCounts, MotorCurrentCommand
from wam_interfaces.srv import ResetSimulation

START = np.array([0.0, 0.6, 0.0, 1.6])  # rad, arm forward, elbow bent
AMPLITUDE = np.array([0.4, 0.2, 0.3, 0.3])  # rad
FREQUENCY = 0.5  # Hz
KP = np.array([300.0, 300.0, 100.0, 60.0])  # N·m/rad
KD = np.array([8.0, 8.0, 3.0, 1.5])  # N·m·s/rad


def home(transmission, counts: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Homing at a known pose (the README's homing contract): the counters' power-up offsets
    are the raw counts minus the counts of ``pose``, where the arm stands (after the reset)."""
    span = 1 << transmission.counter_bits
    return (counts - transmission.encoder_counts(transmission.motor_positions(pose))) % span


def joint_positions(transmission, counts: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Joint angles of raw counts once homed: the motors' travel spans far less than half the
    counter range, so the offset-corrected count read as signed is the absolute count."""
    span = 1 << transmission.counter_bits
    signed = (counts - offsets + span // 2) % span - span // 2
    return transmission.joint_positions_from_counts(signed)


def reference(t: float) -> tuple[np.ndarray, np.ndarray]:
    """q_d(t) and q̇_d(t): a sinusoid about START that starts at rest-position START."""
    w = 2 * np.pi * FREQUENCY
    ramp = 1.0 - np.exp(-((t / 0.5) ** 2))  # smooth start from q̇_d ≈ 0
    return START + AMPLITUDE * ramp * np.sin(w * t), AMPLITUDE * ramp * w * np.cos(w * t)


class ClosedLoop(Node):
    """The controller node: counts in, currents out, ground truth recorded."""

    def __init__(self, cycles: int) -> None:
        super().__init__("closed_loop_example")
        self.wam, self.transmission = shared_model("pawn"), wam_transmission()
        self.cycles = cycles
        self.t0 = 0.0
        self.offsets = self.q_previous = self.t_previous = None
        self.command = MotorCurrentCommand()
        self.truth: list[tuple[float, list[float]]] = []
        self.first_cycle: int | None = None
        self.active = False
        self.wall: list[float] = []
        reliable = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
        self.publisher = self.create_publisher(
            MotorCurrentCommand, names.MOTOR_CURRENT_COMMAND_TOPIC, reliable
        )
        self.create_subscription(EncoderCounts, names.ENCODER_COUNTS_TOPIC, self.on_counts, 1)
        self.create_subscription(
            JointState, names.SIM_GROUND_TRUTH_JOINT_STATES_TOPIC, self.on_truth, 10
        )

    @property
    def done(self) -> bool:
        return len(self.wall) >= self.cycles

    def start(self) -> None:
        """Begin controlling with the next cycle (call after the simulator was reset)."""
        self.active = True

    def on_counts(self, msg: EncoderCounts) -> None:
        if not self.active or self.done:
            return
        if msg.cycle == self.command.cycle and self.first_cycle is not None:
            self.publisher.publish(self.command)  # a resend: our command may have been lost
            return
        if self.first_cycle is None:
            self.first_cycle = msg.cycle
            self.offsets = home(self.transmission, np.asarray(msg.counts), START)
        q = joint_positions(self.transmission, np.asarray(msg.counts), self.offsets)
        stamp = seconds(msg.header.stamp)
        if msg.cycle == self.first_cycle:
            self.t0 = stamp
        v = np.zeros(4)
        if self.q_previous is not None and stamp > self.t_previous:
            v = (q - self.q_previous) / (stamp - self.t_previous)
        self.q_previous, self.t_previous = q, stamp
        q_d, v_d = reference(stamp - self.t0)
        tau = self.wam.gravity_torque(q) + KP * (q_d - q) + KD * (v_d - v)
        self.command.header.stamp = msg.header.stamp
        self.command.cycle = msg.cycle
        limit = self.transmission.current_limit  # the amplifiers' limit, as a driver clamps
        self.command.currents = np.clip(self.transmission.currents_for(tau), -limit, limit).tolist()
        self.publisher.publish(self.command)
        self.wall.append(time.monotonic())

    def on_truth(self, msg: JointState) -> None:
        if self.first_cycle is not None:
            stamp = seconds(msg.header.stamp)
            self.truth.append((stamp - self.t0, list(msg.position)))


def reset_simulator(node: Node, timeout: float) -> None:
    request = ResetSimulation.Request(joint_positions=START.tolist())
    try:
        response = call_service(
            node, ResetSimulation, names.SIM_RESET_SERVICE, request, timeout, attempts=2
        )
    except ServiceCallError as err:
        sys.exit(f"error: {err}: start sim_node")
    if not response.success:
        sys.exit(f"error: reset failed: {response.message}")


def save_figure(truth: list[tuple[float, list[float]]], path: Path) -> float:
    """Plot q_d and the true q; return the RMS tracking error (rad)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.array([s for s, _ in truth])
    q = np.array([p for _, p in truth])
    q_d = np.array([reference(s)[0] for s in t])
    rms = float(np.sqrt(np.mean((q - q_d) ** 2)))
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for j in range(4):
        axes[0].plot(t, q_d[:, j], "--", color=f"C{j}")
        axes[0].plot(t, q[:, j], color=f"C{j}", label=names.JOINT_NAMES[j])
        axes[1].plot(t, 1e3 * (q[:, j] - q_d[:, j]), color=f"C{j}")
    axes[0].set_ylabel("q (rad): true, -- desired")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[1].set_ylabel("q − q_d (mrad)")
    axes[1].set_xlabel("sim time (s)")
    fig.suptitle(f"sim_node driven over DDS by a gravity-compensated PD (RMS {rms * 1e3:.2f} mrad)")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return rms


def run(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output-dir", type=Path, default=Path("runs"))
    parser.add_argument("--seconds", type=float, default=3.0, help="sim time to run (s)")
    parser.add_argument("--timeout", type=float, default=20.0)
    parser.add_argument("--no-figure", action="store_true", help="only report the loop rate")
    args = parser.parse_args(argv)
    node = ClosedLoop(cycles=round(args.seconds / 1e-3))
    try:
        reset_simulator(node, args.timeout)
        node.start()
        executor = EventsExecutor()
        executor.add_node(node)
        deadline = time.monotonic() + args.timeout + 10 * args.seconds
        while not node.done and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        if not node.done:
            sys.exit(f"error: only {len(node.wall)} of {node.cycles} cycles within the time limit")
        half = len(node.wall) // 2  # measure the second half: after DDS warm-up
        rate = (len(node.wall) - half - 1) / (node.wall[-1] - node.wall[half])
        print(f"closed loop: {len(node.wall)} cycles, {rate:.0f} cycles per wall-clock second")
        if not args.no_figure:
            args.output_dir.mkdir(parents=True, exist_ok=True)
            rms = save_figure(node.truth, args.output_dir / "closed_loop_tracking.png")
            print(f"RMS joint tracking error {rms * 1e3:.3f} mrad; figure in {args.output_dir}")
    finally:
        node.destroy_node()


def main() -> None:
    run_script(run)
