"""Benchmark of the ServoToGo driver: per-cycle cost of the card layer, and the lockstep rate.

1. Cost of one driver cycle (:meth:`StgDriver.sample` + :meth:`StgDriver.command`) on the
   emulated card, every count and DAC code going through the register protocol, against a
   baseline of the same mathematics without the card (unwrap, transmission, clamps, codes):
   µs per cycle, the register layer's factor, and the share of the 1 ms period; and the
   cycle with the ripple feed-forward (thesis §C.1) on, against the same driver without it.
2. Lockstep rate over DDS: a controller in this process answering with gravity-compensating
   commands, (a) through ``stg_driver_node`` (sim → driver → controller → driver → sim, joint
   torques) and (b) straight to ``sim_node`` (counts in, currents out, the baseline): cycles
   per wall-clock second and their ratio (the cost of the driver's two extra hops).

Run after ``scripts/bootstrap`` in ``source scripts/env.sh``:
``python benchmarks/bench_stg_driver.py``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from wam_description.node_process import NodeProcess
from wam_description.transmission import wam_transmission
from wam_drivers.emulated_card import EmulatedServoToGo
from wam_drivers.homing import Homing
from wam_drivers.motor_output import MotorOutput
from wam_drivers.ripple import RippleTable
from wam_drivers.safety import OutputSafety
from wam_drivers.servotogo import ServoToGoCard
from wam_drivers.stg_driver import StgDriver

INSTALL = Path(__file__).resolve().parents[1] / "install"
HOME = np.array([0.1, 0.9, 0.2, 1.5])
TR = wam_transmission()


def counts_along(cycles: int) -> np.ndarray:
    t = np.arange(cycles)[:, None] * 1e-3
    q = HOME + 0.3 * np.sin(2 * np.pi * 1.0 * t + np.arange(4))
    return TR.encoder_counts(TR.motor_positions(q))


def ripple_table() -> RippleTable:
    theta = (np.arange(TR.counts_per_revolution) + 0.5) * TR.radians_per_count
    f1 = np.tile(TR.torque_constant * 0.04 * np.sin(6 * theta), (4, 1))
    return RippleTable(f1, np.tile(0.005 * np.sin(24 * theta), (4, 1)), {"method": "table"})


def driver_cycle_cost(counts: np.ndarray, torques: np.ndarray, table=None) -> float:
    emulator = EmulatedServoToGo()
    driver = StgDriver(
        ServoToGoCard(emulator, 0x200, 4),
        Homing(TR, HOME),
        MotorOutput(TR, 1.0, 1.0),
        OutputSafety(10, enabled=True),
    )
    driver.ripple = table
    start = time.perf_counter()
    for k, raw in enumerate(counts):
        emulator.feed_encoder_counts(raw)
        driver.sample(k)
        driver.command(k, torques)
    return (time.perf_counter() - start) / len(counts)


def baseline_cycle_cost(counts: np.ndarray, torques: np.ndarray) -> float:
    output = MotorOutput(TR, 1.0, 1.0)
    previous = counts[0].astype(np.int64)
    start = time.perf_counter()
    for raw in counts:
        previous = TR.unwrap_counts(raw, previous)
        TR.joint_positions_from_counts(previous)
        output.codes_for(output.validate(torques))
    return (time.perf_counter() - start) / len(counts)


def cycle_costs(cycles: int) -> None:
    counts, torques = counts_along(cycles), np.array([1.0, -8.0, 2.0, 0.5])
    driver = min(driver_cycle_cost(counts, torques) for _ in range(3))
    baseline = min(baseline_cycle_cost(counts, torques) for _ in range(3))
    table = ripple_table()
    compensated = min(driver_cycle_cost(counts, torques, table) for _ in range(3))
    print(
        f"1. driver cycle on the emulated card: {driver * 1e6:.1f} µs "
        f"({driver / 1e-3:.1%} of 1 ms); without the card layer {baseline * 1e6:.1f} µs; "
        f"register layer factor {driver / baseline:.2f}; with ripple compensation "
        f"{compensated * 1e6:.1f} µs (factor {compensated / driver:.2f})"
    )


def lockstep_rate(through_driver: bool, seconds: float) -> float:
    """Cycles per wall-clock second of a gravity-compensating loop, measured in-process."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from wam_description import names
    from wam_description.model import shared_model
    from wam_description.node_support import seconds as to_seconds
    from wam_interfaces.msg import EncoderCounts, JointTorqueCommand, MotorCurrentCommand

    wam = shared_model("pawn")
    namespace = f"/bench_{os.getpid()}_{int(through_driver)}"
    ros_args = ["--ros-args", "-r", f"__ns:={namespace}"]
    logs = Path(tempfile.mkdtemp())
    processes = [NodeProcess(INSTALL, "wam_sim", "sim_node", ros_args, logs)]
    if through_driver:
        args = [*ros_args, "-p", "enable_outputs_on_start:=true", "-p", "watchdog_cycles:=100000"]
        processes.append(NodeProcess(INSTALL, "wam_drivers", "stg_driver_node", args, logs))
    node = rclpy.create_node("bench_controller", namespace=namespace)
    reliable = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
    best_effort = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
    wall: list[float] = []
    q_counts = {"previous": None}

    if through_driver:
        pub = node.create_publisher(JointTorqueCommand, names.JOINT_TORQUE_COMMAND_TOPIC, reliable)

        def on_state(msg: JointState) -> None:
            tau = wam.gravity_torque(np.array(msg.position))
            cycle = round(to_seconds(msg.header.stamp) / 1e-3)
            pub.publish(JointTorqueCommand(cycle=cycle, effort=tau.tolist()))
            wall.append(time.monotonic())

        node.create_subscription(JointState, names.JOINT_STATES_TOPIC, on_state, best_effort)
    else:
        pub = node.create_publisher(
            MotorCurrentCommand, names.MOTOR_CURRENT_COMMAND_TOPIC, reliable
        )

        def on_counts(msg: EncoderCounts) -> None:
            raw = np.asarray(msg.counts)
            previous = q_counts["previous"]
            q_counts["previous"] = counts = (
                raw if previous is None else TR.unwrap_counts(raw, previous)
            )
            q = TR.joint_positions_from_counts(counts)  # homed at the sim's absolute counts
            currents = TR.currents_for(wam.gravity_torque(q))
            pub.publish(MotorCurrentCommand(cycle=msg.cycle, currents=currents.tolist()))
            wall.append(time.monotonic())

        node.create_subscription(EncoderCounts, names.ENCODER_COUNTS_TOPIC, on_counts, best_effort)
    executor = EventsExecutor()
    executor.add_node(node)
    try:
        deadline = time.monotonic() + 30.0 + seconds
        while time.monotonic() < deadline and (not wall or wall[-1] - wall[0] < seconds + 2.0):
            executor.spin_once(timeout_sec=0.05)
    finally:
        executor.remove_node(node)
        node.destroy_node()
        for process in processes:
            process.stop()
    window = [t for t in wall if t >= wall[0] + 2.0]  # after warm-up
    return (len(window) - 1) / (window[-1] - window[0])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=5000)
    parser.add_argument("--seconds", type=float, default=5.0)
    args = parser.parse_args()
    cycle_costs(args.cycles)
    import rclpy

    rclpy.init()
    try:
        via_driver = lockstep_rate(True, args.seconds)
        direct = lockstep_rate(False, args.seconds)
    finally:
        rclpy.shutdown()
    print(
        f"2. lockstep: {via_driver:.0f} cycles/s through stg_driver_node, {direct:.0f} "
        f"cycles/s straight to sim_node; ratio {via_driver / direct:.2f}"
    )


if __name__ == "__main__":
    main()
