"""``sim_figures --output-dir DIR``: reference runs of the simulator, as figures.

* ``gravity_swing.png``: the pawn-carrying arm released at rest under gravity with zero
  current, friction on: it falls onto J2's stop. Joint angles and total energy ``T + V``
  (the stop spring's energy is not in it, hence the brief dip while the stop is compressed).
* ``plane_contact.png``: the pawn over a horizontal plane 1 cm below its tip (§4.4): pushed
  down it falls, hits the plane (plastic impact) and presses with ``f = 10 + 5 sin(πt)`` N
  through ``τ = g(q) − J_pᵀ n f`` plus joint damping; at 4 s the command pulls with 3 N
  while a joint PD holds the configuration reached, and the tip leaves the plane.
  Contact force and tip distance to the plane over time.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from wam_sim.contact import make_environment
from wam_sim.scenarios import (
    Q_PLANE,
    UP,
    contact_torque,
    pd_torque,
)
from wam_sim.simulator import Disturbances, Simulator, SimulatorConfig

PULL_OFF_TIME = 4.0  # s


def gravity_swing(seconds: float = 3.0) -> dict[str, np.ndarray]:
    sim = Simulator(SimulatorConfig(coulomb_friction=(0.3, 0.3, 0.2, 0.1)))
    sim.set_disturbances(Disturbances(joint_friction=True))
    sim.reset([0.0, 0.3, 0.2, 0.6])
    t, q, energy = [], [], []
    for _ in range(round(seconds / sim.config.period)):
        truth = sim.step(np.zeros(4))
        t.append(truth.time)
        q.append(truth.positions)
        energy.append(
            sim.wam.kinetic_energy(truth.positions, truth.velocities)
            + sim.wam.potential_energy(truth.positions)
        )
    return {"t": np.array(t), "q": np.array(q), "energy": np.array(energy)}


def plane_contact(seconds: float = 5.0) -> dict[str, np.ndarray]:
    sim = Simulator(SimulatorConfig(payload="pawn"))
    below = sim.wam.frame_position(Q_PLANE) - 0.01 * UP
    sim.set_environment(make_environment(1, [below], [UP], "pawn"))
    sim.reset(Q_PLANE)
    t, force, gap, command = [], [], [], []
    hold = None
    for k in range(round(seconds / sim.config.period)):
        time = k * sim.config.period
        if time < PULL_OFF_TIME:
            f, tau = 10.0 + 5.0 * np.sin(np.pi * time), pd_torque(sim, sim.q, sim.v, sim.q, 0, 2)
        else:
            hold = sim.q.copy() if hold is None else hold
            f, tau = -3.0, pd_torque(sim, sim.q, sim.v, hold, 60.0, 6.0)
        tau = tau + contact_torque(sim, [f], sim.q)
        truth = sim.step(sim.transmission.currents_for(tau))
        t.append(truth.time)
        force.append(truth.contact_forces[0])
        gap.append(float(UP @ truth.contact_points[0] - UP @ below))
        command.append(f)
    return {
        "t": np.array(t),
        "force": np.array(force),
        "gap": np.array(gap),
        "f": np.array(command),
    }


def plot(output_dir: Path) -> list[Path]:
    output_dir.mkdir(parents=True, exist_ok=True)
    swing, contact = gravity_swing(), plane_contact()
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    ax1.plot(swing["t"], swing["q"], label=["q1", "q2", "q3", "q4"])
    ax1.set_ylabel("joint angle [rad]")
    ax1.legend(loc="best")
    ax2.plot(swing["t"], swing["energy"])
    ax2.set_ylabel("total energy [J]")
    ax2.set_xlabel("time [s]")
    fig.suptitle("Gravity swing, zero current, joint friction on")
    paths = [output_dir / "gravity_swing.png"]
    fig.savefig(paths[0], dpi=120)
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    ax1.plot(contact["t"], contact["force"], label="contact force λ")
    ax1.plot(contact["t"], contact["f"], "--", label="commanded f")
    ax1.set_ylabel("force [N]")
    ax1.legend(loc="best")
    ax2.plot(contact["t"], contact["gap"] * 1e3)
    ax2.set_ylabel("tip distance to plane [mm]")
    ax2.set_xlabel("time [s]")
    fig.suptitle("Pawn on a rigid plane: fall, impact, pressing, pull-off")
    paths.append(output_dir / "plane_contact.png")
    fig.savefig(paths[1], dpi=120)
    plt.close("all")
    return paths


def run(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output-dir", type=Path, default=Path("sim_figures"))
    for path in plot(parser.parse_args(argv).output_dir):
        print(f"wrote {path}")


def main() -> None:
    try:  # rclpy loads slowly: a Ctrl-C while it does is an interruption too, not a traceback
        from wam_description.node_support import run_script
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return
    run_script(run)
