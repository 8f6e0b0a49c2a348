"""``identify_ripple``: identify the motors' torque ripple (thesis §C.1) through the driver.

Runs Barrett's table method and/or the thesis' iterative open-loop method
(:mod:`wam_drivers.ripple_experiment`, the mathematics in :mod:`wam_drivers.ripple`) for the
chosen motors at the chosen load poses, against the running ``stg_driver_node`` (with
``sim_node`` by default, in lockstep, or the real arm): it answers every
``wam/joint_states`` of cycle k with a ``wam/joint_torque_command`` for cycle k, using only
what the driver publishes (encoder-derived joint angles, applied torques). Progress is
printed as it goes. Each method's table is saved as ``ripple_<method>.npz`` in
``--output-dir`` (metadata: motors, counts per revolution, method, date, settings, poses, the
current of each load, the iterative residuals), for ``stg_driver_node``'s
``ripple_table_file``. Motors not identified have zero rows; ``f₁`` is zero (and marked not
identified in the metadata) for a motor whose loads span less than ``--min-current-span``.

Which motors, which loads: with gravity compensated by the model, each motor can be held or
driven open loop at any pose; the load (current) a pose gives is its gravity torque. M1 (base
yaw) carries no gravity load at any pose: only its ``f₂`` (and ``f₁ I`` at the small currents
of the runs) is observable. M2–M4 get different currents at poses with different shoulder
and elbow angles, which separates ``f₁`` from ``f₂`` (Eq. C.1.1). Each experiment first moves
the arm to its pose (the arm may have sagged while the outputs were off).

Run with the driver's ``ripple_table_file`` empty (compensation off): identification must see
the raw ripple.

Usage: ``identify_ripple [--methods table iterative] [--motors 1 4] [--poses "q; q"]``
``[--positions N] [--torque NM] [--revolutions R] [--iterations K] [--fraction A]``
``[--output-dir DIR] [--timeout S]``.
"""

from __future__ import annotations

import argparse
import dataclasses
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
from wam_drivers import ripple
from wam_drivers.commanding import drive
from wam_drivers.poses import GravityCompensatedPD, parse_poses
from wam_drivers.ripple_experiment import ExperimentSettings, RippleExperiment
from wam_interfaces.msg import JointTorqueCommand

DEFAULT_POSE = (0.1, 0.9, 0.2, 1.5)  # sim_node's initial_positions


class IdentifyRippleNode(Node):
    """Joint states in, torque commands out: the experiments one after another."""

    def __init__(self, plan: list[tuple[str, int]], poses, settings: dict, period: float):
        super().__init__("identify_ripple")
        self.wam, self.tr = shared_model("pawn"), wam_transmission()
        self.plan, self.poses, self.settings, self.period = plan, poses, settings, period
        self.results: dict[str, dict[int, RippleExperiment]] = {}
        self.experiment: RippleExperiment | None = None
        self.started = self.done = False
        self.error: str | None = None
        self.hold: np.ndarray | None = None
        self.command = JointTorqueCommand()
        self.publisher = self.create_publisher(
            JointTorqueCommand, names.JOINT_TORQUE_COMMAND_TOPIC, LOOP_PUBLISHED
        )
        self.create_subscription(
            JointState, names.JOINT_STATES_TOPIC, self.on_state, loop_received()
        )
        self.pd = GravityCompensatedPD(self.wam, self.tr)
        for method, motor in plan:  # validates every experiment before anything moves
            self._experiment(method, motor)

    def _experiment(self, method: str, motor: int) -> RippleExperiment:
        poses = np.asarray(self.poses, dtype=float)
        settings = ExperimentSettings(method=method, **self.settings)
        return RippleExperiment(self.wam, self.tr, motor, poses, settings, self._progress)

    def _progress(self, text: str) -> None:
        print(f"identify_ripple: {text}", flush=True)

    def start(self) -> None:
        """Begin the first experiment at the next joint state (the outputs are on)."""
        self.started = True

    def on_state(self, msg: JointState) -> None:
        if self.done:
            return
        q, effort = np.asarray(msg.position, dtype=float), np.asarray(msg.effort, dtype=float)
        if q.shape != (4,) or effort.shape != (4,) or not np.all(np.isfinite(q)):
            self.get_logger().warning(f"ignored joint state: {list(msg.position)}")
            return
        t = seconds(msg.header.stamp)
        try:
            tau = self._torques(t, q, effort)
        except InputError as err:
            self.error, self.done = str(err), True
            return
        self.command.header.stamp = msg.header.stamp
        self.command.cycle = round(t / self.period)
        self.command.effort = tau.tolist()
        self.publisher.publish(self.command)

    def _torques(self, t: float, q: np.ndarray, effort: np.ndarray) -> np.ndarray:
        if self.experiment is None and self.started and self.plan:
            method, motor = self.plan.pop(0)
            self.experiment = self._experiment(method, motor)
        if self.experiment is None:  # before the start and after the end: hold, gravity on
            self.hold = q if self.hold is None else self.hold
            return self.pd.torques(t, q, self.hold, np.zeros(4))
        tau = self.experiment.step(t, q, effort)
        if self.experiment.done:
            e = self.experiment
            self.results.setdefault(e.settings.method, {})[e.motor] = e
            self.experiment, self.hold = None, q
            self.done = not self.plan
        return tau


def save_tables(node: IdentifyRippleNode, args: argparse.Namespace) -> list[Path]:
    """One table file per method: the identified motors' rows, zeros for the others."""
    tr, paths = node.tr, []
    n = tr.counts_per_revolution
    for method, experiments in node.results.items():
        f1, f2 = np.zeros((4, n)), np.zeros((4, n))
        motors = {}
        for motor, e in sorted(experiments.items()):
            f1[motor], f2[motor] = ripple.separate(e.curves, args.min_current_span)
            motors[f"M{motor + 1}"] = {
                "poses": e.poses.tolist(),
                "mean_currents": [float(c.current.mean()) for c in e.curves],
                "fluctuation_identified": bool(np.any(f1[motor] != 0.0)),
                "ripple_rms": [ripple.rms(c.ripple) for c in e.curves],
                "residual_rms": e.residuals,
                "constant_torques": e.torques,
            }
        settings = dataclasses.asdict(ExperimentSettings(method=method, **node.settings))
        metadata = {"method": method, "parameters": settings, "identified": motors}
        path = args.output_dir / f"ripple_{method}.npz"
        ripple.RippleTable(f1, f2, metadata).save(path)
        print(f"identify_ripple: {method} table of {sorted(motors)} saved to {path}", flush=True)
        paths.append(path)
    return paths


def parse(argv: list[str]) -> argparse.Namespace:
    d = ExperimentSettings()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add = parser.add_argument
    add("--methods", nargs="+", choices=ripple.METHODS, default=list(ripple.METHODS))
    add("--motors", nargs="+", type=int, choices=(1, 2, 3, 4), default=[1, 2, 3, 4])
    pose = " ".join(map(str, DEFAULT_POSE))
    add("--poses", default=pose, help=f'load poses "q1 q2 q3 q4; ..." (rad); default "{pose}"')
    add("--positions", type=int, default=d.positions, help="table: hold positions per turn")
    add("--step-time", type=float, default=d.step_time, help="table: s per step")
    add("--settle-time", type=float, default=d.settle_time, help="table: s before averaging")
    add("--average-time", type=float, default=d.average_time, help="table: s averaged")
    add("--torque", type=float, default=d.torque, help="iterative: N·m at the motor")
    add("--revolutions", type=float, default=d.revolutions, help="iterative: turns per run")
    add("--run-time", type=float, default=d.run_time, help="iterative: longest run (s)")
    add("--iterations", type=int, default=d.iterations, help="iterative: iterations")
    add("--fraction", type=float, default=d.fraction, help="iterative: fed-forward fraction")
    add("--harmonics", type=int, default=d.harmonics, help="harmonics per turn kept")
    add("--bandwidth", type=float, default=d.bandwidth, help="holding PD (rad/s)")
    add("--min-current-span", type=float, default=0.2, help="A needed to identify f1")
    add("--period", type=float, default=1e-3, help="control period T (s)")
    add("--keep-enabled", action="store_true", help="leave the outputs on")
    add("--timeout", type=float, default=3600.0, help="wall-clock limit (s)")
    add("--output-dir", type=Path, default=Path("ripple_tables"), help="where tables go")
    return parser.parse_args(argv)


def main(argv: list[str]) -> None:
    args = parse(argv)
    keys = ("positions", "step_time", "settle_time", "average_time", "torque", "revolutions")
    keys += ("run_time", "iterations", "fraction", "harmonics", "bandwidth")
    settings = {k: getattr(args, k) for k in keys}
    plan = [(m, motor - 1) for m in args.methods for motor in args.motors]
    try:
        poses = parse_poses(args.poses)
        node = IdentifyRippleNode(plan, poses, settings, args.period)
    except InputError as err:
        sys.exit(f"error: {err}")
    try:
        finished = drive(node, node.start, lambda: node.done, args.timeout, args.keep_enabled)
        if node.error:
            sys.exit(f"error: {node.error}")
        if not finished:
            sys.exit(f"error: not finished within {args.timeout} s")
        save_tables(node, args)
    finally:
        node.destroy_node()


def entry_point() -> None:
    run_script(main)


if __name__ == "__main__":
    entry_point()
