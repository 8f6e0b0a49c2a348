"""Benchmark of wam_sim: cost of one control step, and lockstep steps per wall-clock second.

1. Cost of :meth:`Simulator.step` at the default 1 ms period: free motion (pawn, gravity and
   joint friction on, gravity-compensating currents), rigid plane contact (pawn pressing with
   10 N) and rigid dual walls (dumbbell); in µs and as a share of the period (target < 10 %).
2. Real-time tracking: ``sim_node`` in ``real_time`` mode for ``--real-time-seconds`` (20 s):
   sim time (``/clock``) against wall time (target within 0.5 %) and its own counts of
   elapsed and lost periods (lost = elapsed − cycles).
3. Lockstep rate: ``sim_node`` (lockstep) in one process and the gravity-compensating PD of
   ``closed_loop_example`` in another exchange counts and currents over DDS; the controller
   reports cycles per wall-clock second (target ≥ 1000).

Run after ``scripts/bootstrap`` in ``source scripts/env.sh``: ``python benchmarks/bench_sim.py``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from wam_description.node_process import NodeProcess, installed_executable
from wam_sim.loop_timing import TIMING_REPORT
from wam_sim.scenarios import Q_PLANE, Q_WALLS, plane_under_tip, pressing_currents, walls_at_spheres
from wam_sim.simulator import Disturbances, Simulator, SimulatorConfig

INSTALL = Path(__file__).resolve().parents[1] / "install"


def step_cost(sim: Simulator, currents: np.ndarray, steps: int) -> tuple[float, float]:
    """Medians over 5 batches of the wall time and of the CPU time of one step (s); on a shared
    machine the CPU time is the step's own cost, the wall time adds waiting for a core."""
    walls, cpus = [], []
    for _ in range(5):
        wall, cpu = time.perf_counter(), time.process_time()
        for _ in range(steps):
            sim.step(currents)
        walls.append((time.perf_counter() - wall) / steps)
        cpus.append((time.process_time() - cpu) / steps)
    return float(np.median(walls)), float(np.median(cpus))


def rk4_floor(steps: int) -> float:
    """CPU time (s) of the bare RK4 step: four Pinocchio ABA solves and the stage sums, no
    contacts, friction, sensors or glue; the same-run baseline the step costs are relative to
    (stable against the machine's load, unlike absolute times)."""
    import pinocchio as pin

    from wam_description.model import shared_model

    model = shared_model("pawn").model
    data = model.createData()
    q, v, tau, h = Q_PLANE.copy(), np.zeros(4), np.zeros(4), 1e-3
    cpus = []
    for _ in range(5):
        cpu = time.process_time()
        for _ in range(steps):
            a1 = pin.aba(model, data, q, v, tau)
            a2 = pin.aba(model, data, q + 0.5 * h * v, v + 0.5 * h * a1, tau)
            a3 = pin.aba(model, data, q + 0.5 * h * v, v + 0.5 * h * a2, tau)
            a4 = pin.aba(model, data, q + h * v, v + h * a3, tau)
            _ = v + h / 6.0 * (a1 + 2.0 * (a2 + a3) + a4)
        cpus.append((time.process_time() - cpu) / steps)
    return float(np.median(cpus))


def step_costs(steps: int) -> None:
    floor = rk4_floor(steps)
    print(f"baseline: bare RK4 step (4 ABA) CPU {floor * 1e6:.1f} us")
    cases = []
    free = Simulator(SimulatorConfig())
    free.set_disturbances(Disturbances(joint_friction=True))
    free.reset(Q_PLANE)
    hold = free.transmission.currents_for(free.wam.gravity_torque(Q_PLANE))
    cases.append(("free motion (pawn)", free, hold))
    plane = Simulator(SimulatorConfig())
    plane.reset(Q_PLANE)
    plane.set_environment(plane_under_tip())
    cases.append(
        ("rigid plane contact (pawn, 10 N)", plane, pressing_currents(plane, [10.0], Q_PLANE))
    )
    walls = Simulator(SimulatorConfig(payload="dumbbell"))
    walls.reset(Q_WALLS)
    walls.set_environment(walls_at_spheres())
    cases.append(
        ("rigid dual walls (dumbbell, 8+3 N)", walls, pressing_currents(walls, [8.0, 3.0], Q_WALLS))
    )
    for name, sim, currents in cases:
        wall, cpu = step_cost(sim, currents, steps)
        period = sim.config.period
        print(
            f"step cost {name:36s} CPU {cpu * 1e6:6.1f} us = {cpu / period:6.1%} of the period"
            f" (wall {wall * 1e6:6.1f} us = {wall / period:6.1%}); {cpu / floor:4.1f} x baseline"
        )


def real_time_tracking(seconds: float) -> None:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rosgraph_msgs.msg import Clock

    from wam_description import names
    from wam_description.node_support import seconds as to_seconds

    os.environ["ROS_DOMAIN_ID"] = str(os.getpid() % 100 + 101)
    log_dir = Path(tempfile.mkdtemp(prefix="bench_sim_"))
    sim = NodeProcess(
        INSTALL,
        "wam_sim",
        "sim_node",
        ["--ros-args", "-p", "timing_mode:=real_time", "-p", "warmup_cycles:=0"],
        log_dir,
    )
    rclpy.init()
    node = rclpy.create_node("bench_sim_real_time")
    clock: list[tuple[float, float]] = []
    timing: list[dict[str, int]] = []

    def on_diagnostics(msg) -> None:
        for status in msg.status:
            if status.name.endswith(f"sim_node: {TIMING_REPORT}"):
                timing.append({v.key: int(v.value) for v in status.values})

    node.create_subscription(
        Clock, names.CLOCK_TOPIC, lambda m: clock.append((time.monotonic(), to_seconds(m.clock))), 1
    )
    node.create_subscription(DiagnosticArray, names.DIAGNOSTICS_TOPIC, on_diagnostics, 10)
    try:
        while not clock:
            rclpy.spin_once(node, timeout_sec=0.1)
        end = clock[0][0] + seconds
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        sim.stop()
    (wall0, sim0), (wall1, sim1) = clock[0], clock[-1]
    wall, simulated = wall1 - wall0, sim1 - sim0
    last = timing[-1]
    print(
        f"real time: {wall:.2f} s wall, {simulated:.3f} s sim ({simulated / wall - 1:+.2%}); "
        f"elapsed periods {last['elapsed_periods']}, cycles {last['steps']}, "
        f"lost {last['lost_periods']} (elapsed - cycles = "
        f"{last['elapsed_periods'] - last['steps']}), late {last['late_periods']}"
    )


def lockstep_rate(seconds: float) -> None:
    os.environ["ROS_DOMAIN_ID"] = str(os.getpid() % 100 + 101)
    log_dir = Path(tempfile.mkdtemp(prefix="bench_sim_"))
    sim = NodeProcess(INSTALL, "wam_sim", "sim_node", [], log_dir)
    try:
        command = [str(installed_executable(INSTALL, "wam_sim", "closed_loop_example"))]
        command += ["--seconds", str(seconds), "--no-figure"]
        result = subprocess.run(command, capture_output=True, text=True, timeout=seconds * 10 + 60)
    finally:
        sim.stop()
    print(result.stdout.strip() or result.stderr.strip())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--real-time-seconds", type=float, default=20.0)
    args = parser.parse_args()
    print(f"load average: {os.getloadavg()}")
    step_costs(args.steps)
    real_time_tracking(args.real_time_seconds)
    lockstep_rate(args.seconds)


if __name__ == "__main__":
    main()
