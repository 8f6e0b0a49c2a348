"""A trivial joint controller for the lockstep benchmark: gravity-compensating PD from counts.

Reads the simulator's encoder counts, decodes joint angles through the transmission, and
answers each cycle with the motor currents of ``g(q) + Kp (q₀ − q) − Kd q̇`` (``q̇`` by
differencing). Prints the steps per wall-clock second it saw after a warm-up.

Usage: ``python benchmarks/lockstep_controller.py --seconds 5 --warmup 2``
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy

from wam_description import names
from wam_description.model import shared_model
from wam_description.transmission import wam_transmission
from wam_interfaces.msg import EncoderCounts, MotorCurrentCommand

KP, KD = 60.0, 6.0
PERIOD = 1e-3


class Controller:
    def __init__(self, node, warmup: float, seconds: float) -> None:
        self.wam, self.t = shared_model("pawn"), wam_transmission()
        self.pub = node.create_publisher(
            MotorCurrentCommand,
            names.MOTOR_CURRENT_COMMAND_TOPIC,
            QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE),
        )
        node.create_subscription(EncoderCounts, names.ENCODER_COUNTS_TOPIC, self.on_counts, 1)
        self.counts = self.q0 = self.q = None
        self.command = MotorCurrentCommand()
        self.start = time.monotonic() + warmup
        self.end = self.start + seconds
        self.first_cycle = self.last_cycle = None

    def on_counts(self, msg: EncoderCounts) -> None:
        raw = np.asarray(msg.counts, dtype=np.int64)
        self.counts = raw if self.counts is None else self.t.unwrap_counts(raw, self.counts)
        q = self.t.joint_positions_from_counts(self.counts)
        v = np.zeros(4) if self.q is None else (q - self.q) / PERIOD
        self.q0 = q if self.q0 is None else self.q0
        self.q = q
        tau = self.wam.gravity_torque(q) + KP * (self.q0 - q) - KD * v
        self.command.cycle = msg.cycle
        self.command.currents = self.t.currents_for(tau).tolist()
        self.pub.publish(self.command)
        now = time.monotonic()
        if self.first_cycle is None and now >= self.start:
            self.first_cycle, self.start = msg.cycle, now
        if now <= self.end:
            self.last_cycle, self.last_time = msg.cycle, now

    def done(self) -> bool:
        return time.monotonic() > self.end


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--warmup", type=float, default=2.0)
    args = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node("lockstep_controller")
    controller = Controller(node, args.warmup, args.seconds)
    executor = EventsExecutor()
    executor.add_node(node)
    try:
        while not controller.done():
            executor.spin_once(timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    finally:
        if controller.first_cycle is not None:
            steps = controller.last_cycle - controller.first_cycle
            rate = steps / (controller.last_time - controller.start)
            print(f"lockstep: {steps} steps in {controller.last_time - controller.start:.2f} s")
            print(f"lockstep_steps_per_second {rate:.0f}")
        else:
            print("lockstep: no encoder counts received")
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
