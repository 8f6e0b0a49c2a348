"""JR3 payload/bias calibration by RLS in closed-loop simulation (thesis appendix C.3).

The simulator (pawn probe, sensor bias and noise of config/wam_sim.yaml switched on, joint
friction on) is driven through ``wam_drivers.poses.CALIBRATION_POSES`` by the
gravity-compensated PD of ``pose_sequence`` (minimum-jerk moves, dwell at each pose). Every
cycle's raw wrench and quantized joint angles (as the driver reports them) feed the
calibrator, as ``jr3_node`` does during ``wam/ft/calibrate``. Printed: the estimates against
the truth (payloads.yaml: m = 0.200 kg, m·CoM = (0, 0, 0.00405) kg·m; the bias of
wam_sim.yaml), the residuals, the condition number, the samples needed to converge, then the
compensated wrench (no contact) at random poses over the workspace, held at rest, against the
sensor noise. Targets (issue 11): m within 1 %, m·CoM within 1e-4 kg·m, biases within the
noise, compensated wrench within the noise of zero.

Run: ``python benchmarks/bench_jr3_calibration.py``.
"""

from __future__ import annotations

from functools import partial

import numpy as np

from wam_description.model import shared_model
from wam_description.parameters import node_defaults
from wam_description.reference import gravity
from wam_description.transmission import wam_transmission
from wam_drivers.calibration import PARAMETER_NAMES, PayloadCalibrator, Stillness
from wam_drivers.gravity_compensation import ForceCompensator
from wam_drivers.poses import CALIBRATION_POSES, GravityCompensatedPD, PoseSequence
from wam_sim.sim_node import config_from_parameters
from wam_sim.simulator import Disturbances, Simulator

MOVE_TIME, DWELL_TIME = 2.0, 1.0
WINDOW, MAX_SPEED = 50, 0.01  # samples used when no joint moved faster (rad/s) over 50 ms
TRUTH_PAYLOAD = np.array([0.2, 0.0, 0.0, 0.00405])


def measured_angles(sim: Simulator) -> np.ndarray:
    tr = sim.transmission
    return tr.joint_positions_from_counts(
        np.floor(tr.motor_positions(sim.q) / tr.radians_per_count)
    )


def drive(sim, controller, sequence, duration, sink=None) -> None:
    """Run the PD along ``sequence`` for ``duration`` s; ``sink(q_measured, raw)`` per cycle."""
    tr, T = sim.transmission, sim.config.period
    for _ in range(round(duration / T)):
        q = measured_angles(sim)
        if sink is not None:
            sink(q, sim.wrench)
        q_d, v_d = sequence.reference(sim.time)
        sim.step(tr.currents_for(controller.torques(sim.time, q, q_d, v_d)))


def record(compensator: ForceCompensator, readings: list, q, raw) -> None:
    readings.append(compensator.compensate(q, raw)[0])


def make_sim() -> Simulator:
    sim = Simulator(config_from_parameters(node_defaults_sim()))
    sim.set_disturbances(Disturbances(joint_friction=True, sensor_noise=True))
    return sim


def node_defaults_sim() -> dict:
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "src/wam_sim/config/wam_sim.yaml"
    return node_defaults("wam_sim", "sim_node", path)


def main() -> None:
    sim = make_sim()
    wam, tr = shared_model("pawn"), wam_transmission()
    noise = np.array(sim.config.sensor_noise_std)
    bias = np.array(sim.config.sensor_bias)
    start = np.array(sim.q)
    sequence = PoseSequence(wam, start, CALIBRATION_POSES, MOVE_TIME, DWELL_TIME)
    controller = GravityCompensatedPD(wam, tr)
    from wam_drivers.gravity_compensation import PayloadCalibration

    compensator = ForceCompensator(
        wam, PayloadCalibration(0.0, np.zeros(3), np.zeros(6)), gravity()
    )
    calibrator = PayloadCalibrator(noise, max_condition=1e3, max_normalized_residual=3.0)
    stillness = Stillness(WINDOW, MAX_SPEED)

    def collect(q, raw):
        if stillness.still(q):
            calibrator.add(compensator.gravity_in_sensor(q), raw)

    drive(sim, controller, sequence, sequence.duration, collect)
    result = calibrator.result(min_samples=1000)
    truth = np.concatenate([TRUTH_PAYLOAD, bias])
    estimate = result.calibration.vector
    print(
        f"{len(CALIBRATION_POSES)} poses, {MOVE_TIME:g} s moves + {DWELL_TIME:g} s dwell, "
        f"{result.samples} samples at 1 kHz; condition number {result.condition_number:.1f}"
    )
    print(f"{'parameter':10s} {'truth':>10s} {'estimate':>10s} {'error':>10s} {'target':>10s}")
    targets = np.concatenate([[0.01 * 0.2], [1e-4] * 3, noise])
    for name, t, e, tol in zip(PARAMETER_NAMES, truth, estimate, targets, strict=True):
        flag = "ok" if abs(e - t) <= tol else "MISSED"
        print(f"{name:10s} {t:10.5f} {e:10.5f} {e - t:+10.2e} {tol:10.1e} {flag}")
    print("residual RMS per axis:", np.array2string(result.residual_rms, precision=4))
    print(f"normalized residual {result.normalized_residual:.3f} sigma")
    tolerance = np.concatenate([[0.002], [1e-4] * 3, noise / 4])
    converged = result.convergence_samples(tolerance)
    print(
        f"samples to converge (every estimate within [1% m, 1e-4 kg·m, noise/4] of its final "
        f"value for good): {converged} ({converged * sim.config.period:.2f} s)"
    )

    # compensated wrench, no contact, random poses held at rest by the PD
    compensator.calibration = result.calibration
    rng = np.random.default_rng(7)
    poses = rng.uniform(wam.lower + 0.3, wam.upper - 0.3, size=(12, 4))
    errors = []
    for pose in poses:
        hold = PoseSequence(wam, sim.q, [pose], MOVE_TIME, DWELL_TIME)
        drive(sim, controller, hold, hold.duration - 0.5)
        readings: list[np.ndarray] = []
        drive(sim, controller, hold, 0.5, partial(record, compensator, readings))
        errors.append(np.mean(readings, axis=0))
    errors = np.array(errors)
    print(f"compensated wrench at rest (mean of 0.5 s) at {len(poses)} random poses:")
    print("  max |mean| per axis:", np.array2string(np.abs(errors).max(axis=0), precision=4))
    print("  sensor noise std:   ", np.array2string(noise, precision=4))
    ratio = np.abs(errors).max(axis=0) / noise
    print(
        f"  worst |mean| / noise std: {ratio.max():.3f} "
        f"({'within' if ratio.max() <= 1 else 'beyond'} the noise)"
    )


if __name__ == "__main__":
    main()
