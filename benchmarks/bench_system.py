"""System benchmark: the full node set's closed loop, per process layout, in one run.

For each layout of ``config/system.yaml`` (``loop``: driver, estimator and controller share
one process; ``separate``: one process per node) it starts the main job's node set with the
controller holding the arm, and measures over a window after a warm-up:

* lockstep: steps per wall-clock second, i.e. the real-time factor (1 kHz = 1.0);
* real time (1 kHz on the wall clock): achieved rate, lost cycles (no torque command for the
  cycle's state), latency from the driver publishing a state to the torque command computed
  from it (seen by a probe subscriber: p50/p99/max), the torque's age in cycles at p99, and
  CPU per process (utime + stime from /proc).

It prints the numbers and the ratio of the chosen layout (``loop``) to the alternative as
measured in the same run. Targets (issue 13, 2 cores): lockstep RTF >= 1.0; real time
>= 999 Hz, loss <= 0.1 %, p99 <= 1 ms with SCHED_FIFO (``chrt -f 50``), p99 <= 2 ms and loss
<= 1 % without.

Run inside ``source scripts/env.sh``: ``python benchmarks/bench_system.py [--window S]``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from wam_bringup.launcher import realtime_prefix, start_processes, stop_processes
from wam_bringup.system import loop_nodes, node_set, processes
from wam_description import names
from wam_interfaces.msg import JointTorqueCommand

PERIOD = 1e-3


class Probe:
    """Receive times of each cycle's driver state and torque command."""

    def __init__(self, node) -> None:
        self.state: dict[int, int] = {}
        self.torque: dict[int, int] = {}
        self.clock = node.get_clock()
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
        node.create_subscription(JointState, names.JOINT_STATES_TOPIC, self.on_state, qos)
        node.create_subscription(
            JointTorqueCommand, names.JOINT_TORQUE_COMMAND_TOPIC, self.on_torque, qos
        )

    def on_state(self, msg: JointState) -> None:
        stamp = msg.header.stamp
        self.state[round((stamp.sec + 1e-9 * stamp.nanosec) / PERIOD)] = (
            self.clock.now().nanoseconds
        )

    def on_torque(self, msg: JointTorqueCommand) -> None:
        self.torque.setdefault(msg.cycle, self.clock.now().nanoseconds)

    def clear(self) -> None:
        self.state.clear()
        self.torque.clear()


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def measure(
    layout: str, timing: str, window: float, warmup: float, realtime: tuple[str, ...] = ()
) -> dict:
    values = {"timing_mode": timing}
    launches = [
        p for p in processes(node_set(values, main_job=True), layout)
        if any(n.executable in loop_nodes() for n in p.nodes)
    ]  # fmt: skip
    namespace = f"/bench_{os.getpid()}_{layout}_{timing}_{len(realtime)}"
    with tempfile.TemporaryDirectory() as logs:
        started = start_processes(
            launches, namespace, Path(logs), 120.0, say=lambda _: None, realtime=realtime
        )
        node = rclpy.create_node("bench_probe", namespace=namespace)
        probe = Probe(node)
        executor = EventsExecutor()
        executor.add_node(node)
        try:
            spin(executor, warmup)
            probe.clear()
            cpu0 = {p.name: cpu_seconds(p.pid) for p in started}
            t0 = time.monotonic()
            spin(executor, window)
            elapsed = time.monotonic() - t0
            cpu = {p.name: (cpu_seconds(p.pid) - cpu0[p.name]) / elapsed for p in started}
        finally:
            executor.shutdown(timeout_sec=1.0)
            node.destroy_node()
            stop_processes(started)
    cycles = sorted(probe.state)
    span = (cycles[-1] - cycles[0] + 1) if cycles else 0
    answered = [k for k in cycles if k in probe.torque]
    latency = np.array([probe.torque[k] - probe.state[k] for k in answered]) * 1e-6  # ms
    return {
        "rate": span / elapsed,
        "real_time_factor": span * PERIOD / elapsed,
        "lost_percent": 100.0 * (span - len(answered)) / max(span, 1),
        "latency_ms": [*np.percentile(latency, [50, 99]).tolist(), float(latency.max())]
        if latency.size else [float("nan")] * 3,
        "cpu_percent": {k: 100.0 * v for k, v in cpu.items()},
    }  # fmt: skip


def spin(executor, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.01)


def report(name: str, r: dict) -> None:
    p50, p99, worst = r["latency_ms"]
    cpu = ", ".join(f"{k} {v:.0f}%" for k, v in r["cpu_percent"].items())
    print(
        f"{name:>28}: {r['rate']:7.0f} cycles/s (RTF {r['real_time_factor']:.2f}), "
        f"lost {r['lost_percent']:.2f} %, state->torque p50/p99/max "
        f"{p50:.2f}/{p99:.2f}/{worst:.2f} ms; CPU {cpu}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--window", type=float, default=10.0, help="measured seconds per case")
    parser.add_argument("--warmup", type=float, default=3.0)
    parser.add_argument("--realtime-priority", type=int, default=50,
                        help="SCHED_FIFO priority of the real-time case with priority")  # fmt: skip
    args = parser.parse_args()
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    print(f"load average before: {os.getloadavg()}")
    realtime = realtime_prefix(args.realtime_priority)
    cases = [(layout, timing, ()) for layout in ("loop", "separate")
             for timing in ("lockstep", "real_time")]  # fmt: skip
    if realtime:
        cases += [("loop", "real_time", realtime), ("separate", "real_time", realtime)]
    rclpy.init()
    results = {}
    try:
        for layout, timing, prefix in cases:
            r = measure(layout, timing, args.window, args.warmup, prefix)
            results[layout, timing, bool(prefix)] = r
            report(f"{layout} {timing}{' SCHED_FIFO' if prefix else ''}", r)
    finally:
        rclpy.shutdown()
    for timing, rt in (("lockstep", False), ("real_time", False), ("real_time", True)):
        if ("loop", timing, rt) not in results:
            continue
        loop, separate = results["loop", timing, rt], results["separate", timing, rt]
        print(
            f"{timing}{' SCHED_FIFO' if rt else ''}: loop/separate rate ratio "
            f"{loop['rate'] / separate['rate']:.2f}, "
            f"p99 latency ratio {loop['latency_ms'][1] / separate['latency_ms'][1]:.2f}"
        )
    lockstep = results["loop", "lockstep", False]["real_time_factor"]
    print(f"targets: lockstep RTF {lockstep:.2f} (>= 1.0)")
    for rt, (loss, p99_target) in ((True, (0.1, 1.0)), (False, (1.0, 2.0))):
        r = results.get(("loop", "real_time", rt))
        if r is None:
            print("  real time with SCHED_FIFO: not permitted here (README: real-time priority)")
            continue
        p99 = r["latency_ms"][1]
        print(
            f"  real time{' with SCHED_FIFO' if rt else ', normal priority'}: {r['rate']:.0f} Hz "
            f"(>= 999), lost {r['lost_percent']:.2f} % (<= {loss}), p99 {p99:.2f} ms "
            f"(<= {p99_target}), torque age p99 {1 + int(p99 / (PERIOD * 1e3))} cycles (<= 2)"
        )
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
