"""``compare_ripple``: does the driver's ripple compensation (thesis §C.1) pay off on sim_node?

For each configuration — compensation off, and one per ``--tables LABEL=FILE`` (tables of
``identify_ripple``: e.g. ``table=ripple_table.npz iterative=ripple_iterative.npz``) — it starts
``sim_node`` with its ripple model on (Eq. C.1.1; Coulomb and viscous friction on as by
default) and ``stg_driver_node`` with ``ripple_table_file`` set, then tracks a slow sinusoid on
every joint (``q_d = q₀ + A (1 − cos 2π f t)``, from rest, the gravity-compensated PD of
:mod:`wam_drivers.poses`), measured by the driver's encoder-derived joint angles. It prints a
table of RMS and max joint tracking errors per configuration (``--baseline``: also with
the simulator's ripple off, the floor compensation could reach) and saves ``comparison.json``,
``tracking.png`` (errors over time) and, for the tables, ``tables.png`` (the identified ripple
per motor, like Fig. C.1b) and ``convergence.png`` (the iterative residuals, like Fig. C.2b).
With ``--task`` it also runs the §4.4 task (``run_task --scenario plane --disturbances all
--calibration exact``, the driver's ``ripple_table_file`` set through ``--driver-param``) per
configuration and tabulates its RMS joint and force errors (``task.md``).

Usage: ``compare_ripple [--tables LABEL=FILE ...] [--duration S] [--frequency HZ]``
``[--amplitude RAD RAD RAD RAD] [--baseline] [--task] [--output-dir DIR]``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool

from wam_bringup import compare_laws
from wam_bringup.launcher import workspace_install
from wam_description import names
from wam_description.model import shared_model
from wam_description.node_process import NodeProcess
from wam_description.node_support import (
    LOOP_PUBLISHED,
    call_service,
    loop_received,
    run_script,
    seconds,
)
from wam_description.transmission import wam_transmission
from wam_drivers import ripple
from wam_drivers.poses import GravityCompensatedPD, minimum_jerk
from wam_interfaces.msg import JointTorqueCommand

START = np.array([0.1, 0.9, 0.2, 1.5])  # sim_node's initial_positions
MOVE_TIME, SETTLE_TIME = 1.0, 0.5  # s: to the start, then at rest before tracking


class SlowTracking(Node):
    """The gravity-compensated PD on ``q₀ + A sin(2π f t)``; records the tracking error."""

    def __init__(self, amplitude: np.ndarray, frequency: float, duration: float) -> None:
        super().__init__("compare_ripple")
        self.pd = GravityCompensatedPD(shared_model("pawn"), wam_transmission())
        self.amplitude, self.frequency, self.duration = amplitude, frequency, duration
        self.t0: float | None = None
        self.q_first: np.ndarray | None = None
        self.errors: list[list[float]] = []
        self.times: list[float] = []
        self.done = False
        self.command = JointTorqueCommand()
        self.pub = self.create_publisher(
            JointTorqueCommand, names.JOINT_TORQUE_COMMAND_TOPIC, LOOP_PUBLISHED
        )
        self.create_subscription(
            JointState, names.JOINT_STATES_TOPIC, self.on_state, loop_received()
        )
        self.started = False

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        if t < MOVE_TIME + SETTLE_TIME:
            s, rate = minimum_jerk(t / MOVE_TIME)
            return self.q_first + s * (START - self.q_first), rate / MOVE_TIME * (
                START - self.q_first
            )
        w = 2.0 * math.pi * self.frequency
        tau = t - MOVE_TIME - SETTLE_TIME
        a = self.amplitude
        return START + a * (1.0 - math.cos(w * tau)), a * w * math.sin(w * tau)

    def on_state(self, msg: JointState) -> None:
        if self.done or len(msg.position) != 4:
            return
        q, t = np.asarray(msg.position, dtype=float), seconds(msg.header.stamp)
        if not self.started:
            q_d, v_d = q, np.zeros(4)
        else:
            if self.t0 is None:
                self.t0, self.q_first = t, q.copy()
            q_d, v_d = self.reference(t - self.t0)
            tracking = t - self.t0 - MOVE_TIME - SETTLE_TIME
            if tracking >= 0.0:
                self.times.append(tracking)
                self.errors.append((q - q_d).tolist())
            self.done = tracking >= self.duration
        self.command.header.stamp = msg.header.stamp
        self.command.cycle = round(t / 1e-3)
        self.command.effort = self.pd.torques(t, q, q_d, v_d).tolist()
        self.pub.publish(self.command)


def run_configuration(
    label: str, table: str, args, ros_args: list[str], ripple_on: bool = True
) -> dict:
    """Start sim_node (ripple on or off) and stg_driver_node (table or none), track, stop."""
    install, logs = workspace_install(), args.output_dir / "logs"
    ros_args = ros_args or ["--ros-args"]
    ripple_arg = f"disturbances.torque_ripple:={str(ripple_on).lower()}"
    table_args = ["-p", f"ripple_table_file:={table}"] if table else []
    node = SlowTracking(np.asarray(args.amplitude), args.frequency, args.duration)
    processes: list[NodeProcess] = []
    try:
        processes.append(
            NodeProcess(install, "wam_sim", "sim_node", [*ros_args, "-p", ripple_arg], logs)
        )
        driver_args = [*ros_args, *table_args, "-p", "command_timeout:=5.0"]
        driver = NodeProcess(install, "wam_drivers", "stg_driver_node", driver_args, logs)
        processes.append(driver)
        response = call_service(node, SetBool, names.DRIVER_ENABLE_SERVICE,
                                SetBool.Request(data=True), 60.0)  # fmt: skip
        print(f"== {label}: driver {response.message}", flush=True)
        node.started = True
        executor = EventsExecutor()
        executor.add_node(node)
        deadline = time.monotonic() + args.timeout
        while not node.done and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        executor.remove_node(node)
        if not node.done:
            sys.exit(f"error: {label}: tracking not finished within {args.timeout} s")
        compensated = "ripple compensation on" in driver.output()
    finally:
        node.destroy_node()
        for process in reversed(processes):  # also when interrupted: no node outlives us
            process.stop()
    errors = np.array(node.errors)
    row = {
        "configuration": label,
        "table": table,
        "compensated": compensated,
        "ripple": ripple_on,
        "rms_error_mrad": (np.sqrt(np.mean(errors**2, axis=0)) * 1e3).tolist(),
        "max_error_mrad": (np.abs(errors).max(axis=0) * 1e3).tolist(),
        "rms_total_mrad": float(np.sqrt(np.mean(errors**2)) * 1e3),
    }
    return row | {"times": node.times, "errors": errors.tolist()}


def run_task(label: str, table: str, args, ros_args: list[str]) -> dict:
    """The §4.4 task (one ``run_task`` process) with the driver's table; its numbers."""
    out = args.output_dir / "task" / label.replace(" ", "_")
    command = [
        "--scenario", "plane", "--disturbances", "all", "--calibration", "exact",
        "--duration", str(args.task_duration), "--output-dir", str(out),
        *([f"--driver-param=ripple_table_file:={table}"] if table else []), *ros_args,
    ]  # fmt: skip
    print(f"== task, {label}: run_task {' '.join(command)}", flush=True)
    summary = compare_laws.run_task_summary(command, out)
    return {"configuration": label} | compare_laws.row("plane", "joint_space", summary)


def task_markdown(rows: list[dict]) -> str:
    lines = [
        "| configuration | completed | RMS joint error (mrad) | in contact: RMS joint error "
        "(mrad) | RMS force error (N) | max force error (N) |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['configuration']} | {r['completed']} | {r['rms_joint_error_mrad']:.3f} | "
            f"{r['contact_rms_joint_error_mrad']:.3f} | {r['rms_force_error']:.3f} | "
            f"{r['max_force_error']:.3f} |"
        )
    return "\n".join(lines) + "\n"


def markdown(rows: list[dict]) -> str:
    lines = [
        "| configuration | sim ripple | compensated | RMS error J1..J4 (mrad) | "
        "max error J1..J4 (mrad) | RMS all (mrad) |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        rms_j = " ".join(f"{v:.3f}" for v in r["rms_error_mrad"])
        max_j = " ".join(f"{v:.3f}" for v in r["max_error_mrad"])
        lines.append(
            f"| {r['configuration']} | {r['ripple']} | {r['compensated']} | {rms_j} | {max_j} | "
            f"{r['rms_total_mrad']:.3f} |"
        )
    return "\n".join(lines) + "\n"


def save_figures(rows: list[dict], tables: dict[str, str], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 1, figsize=(8, 8), sharex=True)
    for r in rows:
        t, e = np.array(r["times"]), np.array(r["errors"]) * 1e3
        for j, ax in enumerate(axes):
            ax.plot(t, e[:, j], label=r["configuration"], lw=0.8)
            ax.set_ylabel(f"{names.JOINT_NAMES[j]}\nerror (mrad)", fontsize=8)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle("slow-speed joint tracking on sim_node, torque ripple on")
    fig.savefig(out / "tracking.png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    if not tables:
        return
    tr = wam_transmission()
    theta = np.arange(tr.counts_per_revolution)
    fig, axes = plt.subplots(4, 1, figsize=(8, 8), sharex=True)
    fig2, ax2 = plt.subplots(figsize=(6, 4))
    for label, path in tables.items():
        table = ripple.load(Path(path), 4, tr.counts_per_revolution)
        for motor, info in table.metadata.get("identified", {}).items():
            m = int(motor[1:]) - 1
            for current in info["mean_currents"]:
                curve = table.fluctuation[m] * current + table.cogging[m]
                axes[m].plot(theta, curve * 1e3, lw=0.8, label=f"{label}, I = {current:.2f} A")
                axes[m].set_ylabel(f"{motor} ripple (mN·m)", fontsize=8)
                axes[m].legend(fontsize=7)
            for p, residuals in enumerate(info.get("residual_rms") or []):
                ax2.semilogy(np.arange(1, len(residuals) + 1), np.array(residuals) * 1e3, "o-",
                             label=f"{label} {motor} pose {p + 1}")  # fmt: skip
    axes[-1].set_xlabel("rotor position (counts)")
    fig.suptitle("identified torque ripple tables (cf. Fig. C.1b)")
    fig.savefig(out / "tables.png", dpi=110, bbox_inches="tight")
    ax2.set_xlabel("iteration")
    ax2.set_ylabel("residual ripple RMS (mN·m)")
    ax2.set_title("iterative identification (cf. Fig. C.2b)")
    if ax2.lines:
        ax2.legend(fontsize=8)
    fig2.savefig(out / "convergence.png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    plt.close(fig2)


def run(argv: list[str], ros_args: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tables", nargs="*", default=[], help="LABEL=FILE of each table")
    parser.add_argument("--duration", type=float, default=4.0, help="s of tracking")
    parser.add_argument("--frequency", type=float, default=0.25, help="Hz of the sinusoid")
    parser.add_argument("--amplitude", type=float, nargs=4, default=[0.15, 0.1, 0.1, 0.15])
    parser.add_argument("--baseline", action="store_true",
                        help="also run with the simulator's ripple off (the floor)")  # fmt: skip
    parser.add_argument("--task", action="store_true", help="also run the §4.4 task")
    parser.add_argument("--task-duration", type=float, default=4.0, help="task motion (s)")
    parser.add_argument("--timeout", type=float, default=300.0, help="wall-clock s per run")
    parser.add_argument("--output-dir", type=Path, default=None,
                        help="default: runs/ripple-<time>")  # fmt: skip
    args = parser.parse_args(argv)
    tables = {}
    for item in args.tables:
        label, _, path = item.partition("=")
        if not (label and path and Path(path).is_file()):
            sys.exit(f"error: --tables {item!r}: expected LABEL=FILE of an existing file")
        tables[label] = str(Path(path).resolve())
    args.output_dir = args.output_dir or Path(time.strftime("runs/ripple-%Y%m%d-%H%M%S"))
    args.output_dir.mkdir(parents=True, exist_ok=True)
    rows = [run_configuration("off", "", args, ros_args)]
    if args.baseline:
        rows.append(run_configuration("no ripple", "", args, ros_args, ripple_on=False))
    rows += [run_configuration(label, path, args, ros_args) for label, path in tables.items()]
    summary = [{k: v for k, v in r.items() if k not in ("times", "errors")} for r in rows]
    settings = {"duration": args.duration, "frequency": args.frequency,
                "amplitude": args.amplitude}  # fmt: skip
    (args.output_dir / "comparison.json").write_text(
        json.dumps({"settings": settings, "rows": summary}, indent=2)
    )
    table = markdown(summary)
    (args.output_dir / "comparison.md").write_text(table)
    save_figures(rows, tables, args.output_dir)
    print(table)
    if args.task:
        configurations = {"off": "", **tables}
        task_rows = [
            run_task(label, path, args, ros_args) for label, path in configurations.items()
        ]
        (args.output_dir / "task.json").write_text(json.dumps(task_rows, indent=2))
        (args.output_dir / "task.md").write_text(task_markdown(task_rows))
        print(task_markdown(task_rows))
    print(f"written: {args.output_dir}/comparison.json, comparison.md, tracking.png")


def main() -> None:
    ros_args = sys.argv[sys.argv.index("--ros-args") :] if "--ros-args" in sys.argv else []
    run_script(lambda argv: run(argv, ros_args))
