"""Benchmark of wam_hybrid_control: compute time of one control cycle (target p99 <= 200 us).

The states of a closed-loop run of the §4.4 plane task (pawn, rigid plane, 5 N ± 2 N) and of
the §4.5 dual-wall task (dumbbell) on ``wam_sim.Simulator`` are replayed through each law; every
call of ``law.torque`` (model terms, projectors, law, saturation) is timed on its own, in CPU
time of the calling thread (the compute a cycle needs) and in wall time (plus the preemption by
other processes on a loaded machine). The
baseline from the same run is the gravity-compensated joint PD of ``wam_sim``'s
``closed_loop_example`` (``g(q) + K_p e + K_d ė`` through ``WamModel``), the least a 1 kHz
Python controller on this model does. Printed: p50 and p99 per cycle, and the CPU p50 ratio to
the baseline.

Run after ``scripts/bootstrap`` in ``source scripts/env.sh``:
``python benchmarks/bench_control.py [--cycles 3000]``. The machine's load average is printed:
other processes on the cores show up in p99 and max.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from wam_description import names
from wam_hybrid_control.hybrid_law import Gains, JointSpaceHybridLaw, PointContacts
from wam_hybrid_control.lockstep import run
from wam_hybrid_control.operational_space import OperationalSpaceHybridLaw
from wam_hybrid_control.references import ConstrainedReference
from wam_sim.scenarios import Q_PLANE, Q_WALLS, UP, plane_under_tip, walls_at_spheres
from wam_sim.simulator import Simulator, SimulatorConfig

PERIOD = 1e-3
W = 2 * np.pi * 0.5


def joint_gains() -> Gains:
    return Gains(np.full(4, 400.0), np.full(4, 40.0), np.full(4, 20.0), np.full(4, 5.0))


def task_gains() -> Gains:
    return Gains(np.full(6, 400.0), np.full(6, 40.0), np.full(6, 20.0), np.full(6, 5.0))


def plane_task():
    sim = Simulator(SimulatorConfig(payload="pawn"))
    environment = plane_under_tip()
    sim.set_environment(environment)
    contacts = PointContacts((names.TIP_FRAME,), UP[None])
    path = ConstrainedReference(sim.wam, contacts, environment.surfaces[0].point[None], (1,))
    amplitude = np.array([0.3, 0.0, 0.3, 0.3])

    def reference(t):
        s, c = np.sin(W * t), np.cos(W * t)
        force = 5.0 + 2.0 * np.sin(2 * np.pi * 0.4 * t)
        return path.sample(
            Q_PLANE + amplitude * s, amplitude * W * c, -amplitude * W * W * s, [force]
        )

    return sim, contacts, reference


def walls_task():
    sim = Simulator(SimulatorConfig(payload="dumbbell"))
    sim.reset(Q_WALLS)
    environment = walls_at_spheres()
    sim.set_environment(environment)
    normals = np.array([s.normal for s in environment.surfaces])
    contacts = PointContacts(names.DUMBBELL_SPHERE_FRAMES, normals)
    points = np.array([s.point for s in environment.surfaces])
    path = ConstrainedReference(sim.wam, contacts, points, (0, 1), environment.radii)
    amplitude = np.array([0.0, 0.0, 0.1, 0.1])

    def reference(t):
        s, c = np.sin(W * t), np.cos(W * t)
        forces = [4.0 + 2.0 * np.sin(2 * np.pi * 0.4 * t), 4.0]
        return path.sample(
            Q_WALLS + amplitude * s, amplitude * W * c, -amplitude * W * W * s, forces
        )

    return sim, contacts, reference


def recorded_cycles(task, cycles: int):
    """States of a closed-loop run and the references of its cycles."""
    sim, contacts, reference = task()
    start = reference(0.0)
    sim.reset(start.q, start.v)
    law = JointSpaceHybridLaw(sim.wam, joint_gains(), sim.wam.effort_limit, contacts)
    record = run(sim, law, reference, cycles)
    references = [reference(t) for t in record.time]
    rng = np.random.default_rng(0)
    measured = record.wrench + rng.normal(0.0, 0.05, record.wrench.shape)
    return sim.wam, contacts, list(zip(record.q, record.v, references, measured, strict=True))


class GravityPD:
    """The baseline: closed_loop_example's law, τ = g(q) + K_p (q_d − q) + K_d (q̇_d − q̇)."""

    def __init__(self, wam) -> None:
        self.wam, self.data = wam, wam.create_data()
        self.kp, self.kd = np.array([300.0, 300.0, 100.0, 60.0]), np.array([8.0, 8.0, 3.0, 1.5])

    def torque(self, q, v, ref, wrench, dt):
        return self.wam.gravity_torque(q, self.data) + self.kp * (ref.q - q) + self.kd * (ref.v - v)


def per_cycle_times(law, cycles) -> tuple[np.ndarray, np.ndarray]:
    """Per-call wall time and CPU time of this thread (us). The CPU time is the compute the
    cycle needs; the wall time adds whatever the scheduler gave other processes meanwhile."""
    wall, cpu = np.empty(len(cycles)), np.empty(len(cycles))
    wall_clock, cpu_clock = time.perf_counter_ns, time.thread_time_ns
    for k, (q, v, ref, wrench) in enumerate(cycles):
        start_wall, start_cpu = wall_clock(), cpu_clock()
        law.torque(q, v, ref, wrench, PERIOD)
        cpu[k] = cpu_clock() - start_cpu
        wall[k] = wall_clock() - start_wall
    return wall * 1e-3, cpu * 1e-3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=3000)
    args = parser.parse_args()
    print(f"load average: {os.getloadavg()}")
    header = f"{'task / law':52s} {'CPU p50':>8s} {'CPU p99':>8s} {'wall p50':>9s} {'wall p99':>9s}"
    print(header + f" {'p50/base':>9s}  (us)")
    for name, task in (("plane (pawn)", plane_task), ("dual walls (dumbbell)", walls_task)):
        wam, contacts, cycles = recorded_cycles(task, args.cycles)
        laws = {
            "gravity PD (baseline)": GravityPD(wam),
            "joint space, Eq. 4.3.6": JointSpaceHybridLaw(
                wam, joint_gains(), wam.effort_limit, contacts
            ),
            "joint space, Fisher's projector": JointSpaceHybridLaw(
                wam, joint_gains(), wam.effort_limit, contacts, "fisher"
            ),
            "operational space, §4.1 cat. 3": OperationalSpaceHybridLaw(
                wam, task_gains(), wam.effort_limit, contacts
            ),
        }
        per_cycle_times(laws["joint space, Eq. 4.3.6"], cycles[:200])  # warm-up
        base = None
        for law_name, law in laws.items():
            wall, cpu = per_cycle_times(law, cycles)
            cpu50, cpu99 = np.percentile(cpu, [50, 99])
            wall50, wall99 = np.percentile(wall, [50, 99])
            base = base or cpu50
            print(
                f"{name + ': ' + law_name:52s} {cpu50:8.1f} {cpu99:8.1f} {wall50:9.1f}"
                f" {wall99:9.1f} {cpu50 / base:9.2f}"
            )
    print(f"load average: {os.getloadavg()}  (target: CPU p99 <= 200 us = 20 % of the period)")


if __name__ == "__main__":
    main()
