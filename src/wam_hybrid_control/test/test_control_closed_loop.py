"""Closed loop on ``wam_sim.simulator.Simulator`` without ROS (``wam_hybrid_control.lockstep``).

Perfect model, exact state, rigid contacts: the decoupled response of Eqs. 4.3.5 and 4.3.24
(through the split of Eq. 4.2.20) to solver precision at every cycle; what remains after the
transients is the zero-order hold of the torque over the 1 ms period (it halves with the
period). With disturbances the errors stay bounded and converge as Eq. 4.3.25 predicts.
"""

from dataclasses import replace

import numpy as np
import pytest

from wam_description import names
from wam_hybrid_control.contact import joint_constraint_basis, point_contact_basis
from wam_hybrid_control.hybrid_law import Gains, JointSpaceHybridLaw, PointContacts
from wam_hybrid_control.lockstep import Record, run
from wam_hybrid_control.operational_space import OperationalSpaceHybridLaw
from wam_hybrid_control.projectors import dynamical_projectors
from wam_hybrid_control.references import ConstrainedReference
from wam_sim.scenarios import Q_PLANE, Q_WALLS, UP, plane_under_tip, walls_at_spheres
from wam_sim.simulator import Disturbances, Simulator, SimulatorConfig

OMEGA = 20.0  # rad/s: critically damped motion servo, K_p = ω², K_v = 2ω
KI = 20.0  # 1/s
AMPLITUDE = np.array([0.3, 0.0, 0.3, 0.3])  # rad (joint 2 is solved to stay on the plane)
FREQUENCY = 0.5  # Hz
OFFSET = np.array([0.02, 0.0, -0.02, 0.01])  # rad: initial error (moved onto the plane)


def joint_gains(omega=OMEGA, ki=KI, n=4) -> Gains:
    return Gains(np.full(n, omega**2), np.full(n, 2 * omega), np.full(n, ki), np.full(n, 5.0))


def normal_force(t, amplitude=2.0):
    return 5.0 + amplitude * np.sin(2 * np.pi * 0.4 * t)  # N, the §4.4 fluctuating force


class PlaneTask:
    """§4.4: the pawn's tip on a horizontal plane, joints 1, 3, 4 swinging, joint 2 solved."""

    contacts = PointContacts((names.TIP_FRAME,), UP[None])

    def __init__(self, period=1e-3, force_amplitude=2.0, **config):
        self.sim = Simulator(SimulatorConfig(payload="pawn", period=period, **config))
        self.environment = plane_under_tip()
        self.sim.set_environment(self.environment)
        self.path = ConstrainedReference(
            self.sim.wam, self.contacts, self.environment.surfaces[0].point[None], (1,)
        )
        self.force_amplitude = force_amplitude

    def reference(self, t):
        w = 2 * np.pi * FREQUENCY
        s, c = np.sin(w * t), np.cos(w * t)
        return self.path.sample(
            Q_PLANE + AMPLITUDE * s,
            AMPLITUDE * w * c,
            -AMPLITUDE * w * w * s,
            [normal_force(t, self.force_amplitude)],
        )

    def start(self, offset=OFFSET):
        """Start at rest-error ``offset`` from the reference, on the plane."""
        ref = self.reference(0.0)
        q = self.path.project(ref.q + offset)
        self.sim.reset(q, self.path.sample(q, ref.v, ref.a, [0.0]).v)

    def run(self, law, seconds) -> Record:
        return run(self.sim, law, self.reference, round(seconds / self.sim.config.period))


def identity_residuals(record: Record, normals: np.ndarray, frames) -> tuple[float, float]:
    """Largest violations of the decoupled response over the cycles in contact:
    ``Φ_mj (q̈ − q̈_cmd) = 0`` and ``Jᵀŵ − Jᵀŵ_d + Ψ_fj K_i ∫ = H Φ′_mj (q̈ − q̈_cmd)``
    (Eq. 4.2.20 under Eq. 4.3.6), relative to the size of the terms."""
    from wam_description.model import shared_model

    wam = shared_model("pawn" if len(frames) == 1 else "dumbbell")
    data = wam.create_data()
    motion, force = 0.0, 0.0
    for k in np.flatnonzero(np.all(record.forces > 0.0, axis=1)):
        points = np.array([wam.frame_position(record.q[k], f, data) for f in frames])
        N = point_contact_basis(points, normals)
        H, J = record.H[k], record.J[k]
        Phi = dynamical_projectors(H, joint_constraint_basis(J, N))
        slip = record.acceleration[k] - record.commanded[k]
        scale = 1.0 + np.abs(record.acceleration[k]).max()
        motion = max(motion, np.abs(Phi.motion @ slip).max() / scale)
        joint_force = J.T @ (record.wrench[k] - record.wrench_d[k]) + record.force_feedback[k]
        scale = 1.0 + np.abs(J.T @ record.wrench[k]).max()
        force = max(force, np.abs(joint_force - H @ Phi.motion_complement @ slip).max() / scale)
    return motion, force


def late(record: Record, after: float) -> np.ndarray:
    return record.time >= after


def test_closed_loop_decouples_motion_and_force_to_solver_precision():
    """Eqs. 4.3.5/4.3.24 from an initial error: the identities hold at every cycle."""
    task = PlaneTask()
    task.start()
    law = JointSpaceHybridLaw(task.sim.wam, joint_gains(), task.sim.wam.effort_limit, task.contacts)
    record = task.run(law, 2.0)
    assert np.all(record.forces > 0.0)  # the contact held at every cycle
    motion, force = identity_residuals(record, UP[None], task.contacts.frames)
    assert motion < 1e-10
    assert force < 1e-10
    # after the transients q̈ = q̈_d and Jᵀŵ = Jᵀŵ_d up to the torque's zero-order hold
    tail = late(record, 1.0)
    assert np.abs(record.q - record.q_d)[tail].max() < 3e-5  # rad (from 20 mrad)
    assert np.abs(record.acceleration - record.a_d)[tail].max() < 1.5e-2  # rad/s²
    joint_force = np.einsum(
        "kij,kj->ki", record.J.transpose(0, 2, 1), record.wrench_d - record.wrench
    )
    assert np.abs(joint_force)[tail].max() < 5e-3  # N·m (desired force 3–7 N)


def test_what_remains_is_the_zero_order_hold():
    """Halving the period halves the residual tracking and force errors (first order in T)."""
    errors = []
    for period in (1e-3, 5e-4):
        task = PlaneTask(period=period)
        task.start()
        law = JointSpaceHybridLaw(
            task.sim.wam, joint_gains(), task.sim.wam.effort_limit, task.contacts
        )
        record = task.run(law, 1.5)
        tail = late(record, 1.0)
        force = np.abs(record.forces[:, 0] - normal_force(record.time))[tail].max()
        errors.append((np.abs(record.q - record.q_d)[tail].max(), force))
    (q1, f1), (q2, f2) = errors
    assert 0.4 < q2 / q1 < 0.6
    assert 0.4 < f2 / f1 < 0.6


def test_dual_contact_on_two_walls_decouples():
    """§4.5: the dumbbell between two perpendicular walls, f₁ sinusoidal, f₂ constant."""
    sim = Simulator(SimulatorConfig(payload="dumbbell"))
    sim.reset(Q_WALLS)
    environment = walls_at_spheres()
    sim.set_environment(environment)
    normals = np.array([s.normal for s in environment.surfaces])
    contacts = PointContacts(names.DUMBBELL_SPHERE_FRAMES, normals)
    path = ConstrainedReference(
        sim.wam,
        contacts,
        np.array([s.point for s in environment.surfaces]),
        (0, 1),
        environment.radii,
    )
    amplitude, w = np.array([0.0, 0.0, 0.1, 0.1]), 2 * np.pi * 0.5
    forces = lambda t: [4.0 + 2.0 * np.sin(2 * np.pi * 0.4 * t), 4.0]  # noqa: E731

    def reference(t):
        s, c = np.sin(w * t), np.cos(w * t)
        return path.sample(
            Q_WALLS + amplitude * s, amplitude * w * c, -amplitude * w * w * s, forces(t)
        )

    start = reference(0.0)
    sim.reset(start.q, start.v)
    law = JointSpaceHybridLaw(sim.wam, joint_gains(), sim.wam.effort_limit, contacts)
    record = run(sim, law, reference, 2000)
    assert np.all(record.forces > 1.0)
    motion, force = identity_residuals(record, normals, contacts.frames)
    # exact up to Eq. 4.3.23 at the actual orientation: the desired wrench's lever arms are
    # those of q_d, so with tracking errors of ~1e-5 rad it leaves N_j(q) by that order
    assert motion < 1e-4
    assert force < 1e-4
    tail = late(record, 1.0)
    assert np.abs(record.q - record.q_d)[tail].max() < 3e-5
    desired = np.array([forces(t) for t in record.time])
    assert np.abs(record.forces - desired)[tail].max() < 5e-3  # N


def test_motion_error_converges_as_eq_4_3_25():
    """From 20 mrad, ë + Ψ_mj K_v ė + Ψ_mj K_p e = 0 with K_p = ω², K_v = 2ω: the error
    envelope follows (1 + ωt) e^{−ωt} of the initial error while it dominates (then the
    manifold's curvature and the zero-order-hold floor of a few 1e-5 rad show)."""
    task = PlaneTask()
    task.start()
    law = JointSpaceHybridLaw(task.sim.wam, joint_gains(), task.sim.wam.effort_limit, task.contacts)
    record = task.run(law, 0.6)
    error = np.linalg.norm(record.q - record.q_d, axis=1)
    for t in (0.02, 0.05, 0.1, 0.15, 0.2):
        k = round(t / 1e-3)
        predicted = (1 + OMEGA * t) * np.exp(-OMEGA * t) * error[0]
        assert error[k] == pytest.approx(predicted, rel=0.15)
    assert error[-1] < 2e-3 * error[0]


def test_force_integral_removes_a_joint_torque_bias_as_eq_4_3_25():
    """A constant joint-torque bias (a miscalibrated amplifier): without the force integral
    the normal force keeps an offset; with K_i it decays as e^{−K_i t} (e_f + Ψ_fj K_i ∫ e_f
    = 0), and the motion error stays bounded (PD only)."""
    bias = np.array([0.0, 1.5, 0.0, 0.8])  # N·m

    class Biased(JointSpaceHybridLaw):
        def torque(self, *args):
            return super().torque(*args) + bias

    offsets = {}
    for ki in (0.0, KI):
        task = PlaneTask(force_amplitude=0.0)
        task.start(np.zeros(4))
        law = Biased(task.sim.wam, joint_gains(ki=ki), task.sim.wam.effort_limit, task.contacts)
        record = task.run(law, 0.6)
        offsets[ki] = np.abs(record.forces[:, 0] - 5.0)
        assert np.abs(record.q - record.q_d).max() < 0.01
    assert offsets[0.0][-100:].min() > 0.2  # N: the bias shows as a force error
    for t in (0.01, 0.05, 0.1):
        k = round(t / 1e-3)
        assert offsets[KI][k] == pytest.approx(offsets[0.0][k] * np.exp(-KI * t), rel=0.1)
    assert offsets[KI][-1] < 5e-3 * offsets[0.0][-1]


def test_errors_stay_bounded_under_joint_disturbances():
    """Torque ripple, viscous and Coulomb friction and white torque noise (§4.4, app. C): the
    contact holds and the errors stay bounded."""
    task = PlaneTask(
        torque_noise_std=(0.2, 0.2, 0.1, 0.05), coulomb_friction=(0.4, 0.4, 0.2, 0.1), seed=7
    )
    task.sim.set_disturbances(
        Disturbances(torque_ripple=True, joint_friction=True, torque_noise=True)
    )
    task.start(np.zeros(4))
    law = JointSpaceHybridLaw(
        task.sim.wam, joint_gains(omega=40.0), task.sim.wam.effort_limit, task.contacts
    )
    record = task.run(law, 3.0)
    assert np.all(record.forces > 0.0)
    error = np.abs(record.q - record.q_d)
    rms = np.sqrt(np.mean(error**2))
    assert rms < 2e-3  # rad
    first, last = error[:1500].max(), error[1500:].max()
    assert last < 1.5 * first  # bounded: no growth over the run
    force_error = record.forces[:, 0] - normal_force(record.time)
    assert np.sqrt(np.mean(force_error**2)) < 1.0  # N


def test_operational_space_baseline_tracks_the_plane_task():
    """With a perfect model the §4.1 baseline also decouples on this task (its task-space
    inertia exists on Image J): same ZOH-level residuals as the joint-space law."""
    task = PlaneTask()
    task.start()
    gains = Gains(np.full(6, OMEGA**2), np.full(6, 2 * OMEGA), np.full(6, KI), np.full(6, 5.0))
    law = OperationalSpaceHybridLaw(task.sim.wam, gains, task.sim.wam.effort_limit, task.contacts)
    record = task.run(law, 1.5)
    assert np.all(record.forces > 0.0)
    tail = late(record, 1.0)
    assert np.abs(record.q - record.q_d)[tail].max() < 5e-5
    assert np.abs(record.forces[:, 0] - normal_force(record.time))[tail].max() < 5e-3


def test_fisher_baseline_is_unstable_on_the_plane_task():
    """Fisher's projector (Eq. 4.3.17) turns part of the tangent feedback negative (see the
    projector tests): on the same task the error grows instead of converging."""
    task = PlaneTask()
    task.start()
    law = JointSpaceHybridLaw(
        task.sim.wam, joint_gains(), task.sim.wam.effort_limit, task.contacts, "fisher"
    )
    record = task.run(law, 1.0)
    error = np.linalg.norm(record.q - record.q_d, axis=1)
    assert error[-1] > 5 * error[0]


def test_free_motion_law_is_computed_torque():
    task = PlaneTask()
    sim = task.sim
    law = JointSpaceHybridLaw(sim.wam, joint_gains(), sim.wam.effort_limit, None)
    ref = replace(task.reference(0.3), wrench=np.zeros(6))
    q, v = ref.q + 0.01, ref.v - 0.02
    tau = law.torque(q, v, ref, np.zeros(6), 1e-3)
    a = ref.a + OMEGA**2 * (ref.q - q) + 2 * OMEGA * (ref.v - v)
    np.testing.assert_allclose(tau, sim.wam.inverse_dynamics(q, v, a), atol=1e-10)
