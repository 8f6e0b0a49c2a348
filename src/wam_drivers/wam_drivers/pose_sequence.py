"""``pose_sequence``: drive the WAM through a pose set via ``stg_driver_node``.

A joint-level controller for calibration runs (the JR3 payload calibration, thesis §C.3)
before any hybrid controller exists: it answers every ``wam/joint_states`` of cycle k
(k = stamp / period) with a ``wam/joint_torque_command`` for cycle k from the
gravity-compensated PD of :class:`wam_drivers.poses.GravityCompensatedPD`, tracking
minimum-jerk moves through the poses (:class:`wam_drivers.poses.PoseSequence`; default
:data:`wam_drivers.poses.CALIBRATION_POSES`) with a dwell at each. Timing follows the joint
states' stamps (sim time in lockstep), so a run is deterministic.

It enables the driver's outputs (``wam/driver/enable``) once it is answering, starts the
sequence from the pose the arm is in at that moment, and disables them at the end (unless
``--keep-enabled``). It prints the error at the end of each dwell and exits with status 1 if
a pose was missed by more than ``--tolerance``; with ``--output-dir`` it saves a figure of
the measured and desired joint angles.

Usage: ``pose_sequence [--poses "q1 q2 q3 q4; ..."] [--move-time S] [--dwell-time S]``
``[--period S] [--tolerance RAD] [--keep-enabled] [--timeout S] [--output-dir DIR]`` with
``sim_node`` and ``stg_driver_node`` running.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState

from wam_description import names
from wam_description.model import shared_model
from wam_description.node_support import (
    LOOP_PUBLISHED,
    loop_received,
    run_script,
    seconds,
)
from wam_description.rejections import InputError
from wam_description.transmission import wam_transmission
from wam_drivers.commanding import drive
from wam_drivers.poses import CALIBRATION_POSES, GravityCompensatedPD, PoseSequence, parse_poses
from wam_interfaces.msg import JointTorqueCommand


class PoseSequenceNode(Node):
    """Joint states in, torque commands out; holds the arm until :meth:`start`."""

    def __init__(self, poses, move_time: float, dwell_time: float, period: float) -> None:
        super().__init__("pose_sequence")
        self.wam = shared_model("pawn")
        self.pd = GravityCompensatedPD(self.wam, wam_transmission())
        self.poses, self.move_time, self.dwell_time = poses, move_time, dwell_time
        PoseSequence(self.wam, np.zeros(4), poses, move_time, dwell_time)  # validates
        self.period = period
        self.sequence: PoseSequence | None = None
        self.started = False
        self.t0 = 0.0
        self.hold: np.ndarray | None = None
        self.errors: list[float] = []
        self.record: list[tuple[float, list[float], list[float]]] = []  # t, q, q_d
        self.segment = 0
        self.done = False
        self.command = JointTorqueCommand()
        self.publisher = self.create_publisher(
            JointTorqueCommand, names.JOINT_TORQUE_COMMAND_TOPIC, LOOP_PUBLISHED
        )
        self.create_subscription(
            JointState, names.JOINT_STATES_TOPIC, self.on_state, loop_received()
        )

    def start(self) -> None:
        """Begin the sequence at the next joint state, from the pose the arm is in."""
        self.started = True

    def on_state(self, msg: JointState) -> None:
        if self.done:
            return
        try:
            q = np.asarray(msg.position, dtype=float)
            if q.shape != (4,) or not np.all(np.isfinite(q)):
                raise InputError(f"joint state positions {list(msg.position)}")
        except InputError as err:
            self.get_logger().warning(f"ignored joint state: {err}")
            return
        t = seconds(msg.header.stamp)
        if self.started and self.sequence is None:
            self.sequence = PoseSequence(self.wam, q, self.poses, self.move_time, self.dwell_time)
            self.t0 = t
        if self.sequence is None:
            self.hold = q if self.hold is None else self.hold  # gravity-compensated hold
            q_d, v_d = self.hold, np.zeros(4)
        else:
            q_d, v_d = self.sequence.reference(t - self.t0)
            self.record.append((t - self.t0, q.tolist(), q_d.tolist()))
            self._track(t - self.t0, q)
        self.command.header.stamp = msg.header.stamp
        self.command.cycle = round(t / self.period)
        self.command.effort = self.pd.torques(t, q, q_d, v_d).tolist()
        self.publisher.publish(self.command)

    def _track(self, elapsed: float, q: np.ndarray) -> None:
        """Report each pose at the end of its dwell; mark the run done after the last."""
        sequence = self.sequence
        finished = elapsed >= sequence.duration
        if sequence.segment(elapsed) == self.segment and not finished:
            return
        error = float(np.abs(q - sequence.poses[self.segment]).max())
        self.errors.append(error)
        print(
            f"pose {self.segment} {sequence.poses[self.segment].tolist()} rad: "
            f"max |q − pose| = {error * 1e3:.2f} mrad at t = {elapsed:.3f} s",
            flush=True,
        )
        self.segment += 1
        self.done = finished


def save_figure(record: list[tuple[float, list[float], list[float]]], path: Path) -> None:
    """Measured (solid) and desired (dashed) joint angles over the run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.array([r[0] for r in record])
    q, q_d = np.array([r[1] for r in record]), np.array([r[2] for r in record])
    fig, ax = plt.subplots(figsize=(8, 4))
    for j in range(4):
        ax.plot(t, q_d[:, j], "--", color=f"C{j}")
        ax.plot(t, q[:, j], color=f"C{j}", label=names.JOINT_NAMES[j])
    ax.set_xlabel("time (s, joint-state stamps)")
    ax.set_ylabel("q (rad): measured, -- desired")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title("pose_sequence through stg_driver_node: gravity-compensated PD")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--poses",
        type=str,
        default="; ".join(" ".join(map(str, p)) for p in CALIBRATION_POSES),
        help='joint poses (rad) "q1 q2 q3 q4; ..." (default: wam_drivers.poses)',
    )
    parser.add_argument("--move-time", type=float, default=2.0, help="s per move")
    parser.add_argument("--dwell-time", type=float, default=1.0, help="s at rest at each pose")
    parser.add_argument("--period", type=float, default=1e-3, help="control period T (s)")
    parser.add_argument("--tolerance", type=float, default=0.02, help="rad at each dwell end")
    parser.add_argument("--keep-enabled", action="store_true", help="leave outputs on")
    parser.add_argument("--timeout", type=float, default=300.0, help="wall-clock limit (s)")
    parser.add_argument("--output-dir", type=Path, help="save a figure of the run here")
    args = parser.parse_args(argv)
    try:
        poses = parse_poses(args.poses)
        node = PoseSequenceNode(poses, args.move_time, args.dwell_time, args.period)
    except InputError as err:
        sys.exit(f"error: {err}")
    try:
        if not drive(node, node.start, lambda: node.done, args.timeout, args.keep_enabled):
            sys.exit(f"error: only {len(node.errors)} of {len(poses)} poses within the time limit")
        worst = max(node.errors)
        print(f"pose_sequence: {len(poses)} poses, worst error {worst * 1e3:.2f} mrad")
        if args.output_dir is not None:
            args.output_dir.mkdir(parents=True, exist_ok=True)
            save_figure(node.record, args.output_dir / "pose_sequence.png")
        if worst > args.tolerance:
            sys.exit(1)
    finally:
        node.destroy_node()


def entry_point() -> None:
    run_script(main)


if __name__ == "__main__":
    entry_point()
