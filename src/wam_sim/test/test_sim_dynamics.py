"""Dynamics of the simulated WAM: energy, Pinocchio's KKT contact dynamics, rigid contacts."""

import numpy as np
import pinocchio as pin
import pytest

from wam_sim.contact import make_environment
from wam_sim.scenarios import (
    Q_PLANE,
    Q_WALLS,
    UP,
    pd_torque,
    plane_under_tip,
    pressing_currents,
    walls_at_spheres,
)
from wam_sim.simulator import Disturbances, Simulator, SimulatorConfig


def energy(sim: Simulator) -> float:
    return sim.wam.kinetic_energy(sim.q, sim.v) + float(
        pin.computePotentialEnergy(sim.model, sim.model.createData(), sim.q)
    )


def energy_drift(sim: Simulator, steps: int) -> float:
    """Largest |E − E₀| over ``steps`` unforced cycles, all inside the joint limits (the
    joint stops would dissipate)."""
    e0, drift = energy(sim), 0.0
    for _ in range(steps):
        sim.step(np.zeros(4))
        assert sim.wam.within_limits(sim.q)
        drift = max(drift, abs(energy(sim) - e0))
    return drift


def plane_sim() -> Simulator:
    sim = Simulator(SimulatorConfig(payload="pawn"))
    sim.reset(Q_PLANE)
    sim.set_environment(plane_under_tip())
    return sim


def walls_sim() -> Simulator:
    sim = Simulator(SimulatorConfig(payload="dumbbell"))
    sim.reset(Q_WALLS)
    sim.set_environment(walls_at_spheres())
    return sim


def test_free_energy_is_conserved_without_gravity_and_friction():
    sim = Simulator(SimulatorConfig(gravity=False))
    sim.reset([0.3, 0.4, -0.5, 1.2], [0.08, -0.06, 0.1, 0.15])
    assert energy_drift(sim, 10_000) / energy(sim) < 1e-6


def test_gravity_swing_conserves_total_energy():
    sim = Simulator(SimulatorConfig())
    sim.reset([0.3, 0.4, -0.5, 1.2])
    swing = 10.0  # J: the order of the swing's kinetic energy
    assert energy_drift(sim, 500) / swing < 1e-6  # 0.5 s: the arm falls onto J2's stop later


def test_joint_stop_catches_the_falling_arm():
    sim = Simulator(SimulatorConfig())
    sim.reset([0.3, 0.4, -0.5, 1.2])
    for _ in range(3_000):
        sim.step(np.zeros(4))
    assert np.all(sim.q <= sim.wam.upper + 0.02) and np.all(sim.q >= sim.wam.lower - 0.02)


def test_friction_dissipates_energy_monotonically():
    sim = Simulator(SimulatorConfig(gravity=False, coulomb_friction=(0.3, 0.3, 0.2, 0.1)))
    sim.set_disturbances(Disturbances(joint_friction=True))
    sim.reset([0.3, 0.4, -0.5, 1.2], [0.8, -0.6, 1.0, 1.5])
    energies = [energy(sim)]
    for _ in range(3_000):
        sim.step(np.zeros(4))
        energies.append(energy(sim))
    assert np.all(np.diff(energies) < 0.0)
    assert energies[-1] < 0.01 * energies[0]


@pytest.mark.parametrize("make", [plane_sim, walls_sim])
def test_constrained_dynamics_match_pinocchio_kkt(make):
    sim = make()
    dyn, rng = sim.dynamics, np.random.default_rng(7)
    active = list(range(sim.environment.count))
    data = sim.model.createData()
    for _ in range(50):
        q = sim.q + rng.uniform(-0.05, 0.05, 4)
        v, tau = rng.uniform(-1.0, 1.0, 4), rng.uniform(-20.0, 20.0, 4)
        a, lam = dyn.constrained_acceleration(q, v, tau, active)
        rows, gamma = dyn.contacts.rows.copy(), dyn.stabilised_drift()
        a_ref = pin.forwardDynamics(sim.model, data, q, v, tau, rows, gamma)
        np.testing.assert_allclose(a, a_ref, atol=1e-8, rtol=1e-8)
        np.testing.assert_allclose(lam, data.lambda_c, atol=1e-8, rtol=1e-8)


@pytest.mark.parametrize("make", [plane_sim, walls_sim])
def test_contact_kinematics_match_pinocchio_frame_quantities(make):
    """Gaps, rows N_jᵀ, gap rates and drifts Ṅ_jᵀ q̇ (Eqs. 4.2.7, 4.2.18) at seeded random
    states, against each frame's own Pinocchio placement, Jacobian and classical acceleration."""
    sim = make()
    contacts, rng = sim.dynamics.contacts, np.random.default_rng(11)
    data, ref = sim.model.createData(), sim.model.createData()
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    for _ in range(50):
        q, v = (
            rng.uniform(sim.model.lowerPositionLimit, sim.model.upperPositionLimit),
            rng.uniform(-2.0, 2.0, 4),
        )
        contacts.evaluate(data, q, v)
        pin.forwardKinematics(sim.model, ref, q, v, np.zeros(4))
        pin.computeJointJacobians(sim.model, ref, q)
        for i, (fid, n) in enumerate(zip(contacts.frame_ids, contacts.normals, strict=True)):
            centre = pin.updateFramePlacement(sim.model, ref, fid).translation
            row = n @ pin.getFrameJacobian(sim.model, ref, fid, lwa)[:3]
            drift = n @ pin.getFrameClassicalAcceleration(sim.model, ref, fid, lwa).linear
            np.testing.assert_allclose(contacts.centres[i], centre, atol=1e-14)
            assert contacts.gap[i] == pytest.approx(n @ centre - contacts.offsets[i], abs=1e-14)
            np.testing.assert_allclose(contacts.rows[i], row, atol=1e-13)
            assert contacts.gap_rate[i] == pytest.approx(row @ v, abs=1e-13)
            assert contacts.drift[i] == pytest.approx(drift, abs=1e-12)


def test_rigid_plane_contact_holds_the_tip_on_the_surface_for_10_s():
    sim = plane_sim()
    gaps, forces = [], []
    for k in range(10_000):
        q_ref = Q_PLANE + 0.1 * np.sin(2 * np.pi * 0.5 * k * 1e-3) * np.array([1, 0, 1, 0])
        tau = pd_torque(sim, sim.q, sim.v, q_ref, 60.0, 6.0)
        currents = pressing_currents(sim, [10.0], sim.q) + sim.transmission.currents_for(
            tau - sim.wam.gravity_torque(sim.q)
        )
        truth = sim.step(currents)
        gaps.append(sim.gaps()[0])
        forces.append(truth.contact_forces[0])
    assert np.max(np.abs(gaps)) < 1e-6
    assert min(forces) > 0.0


def test_pull_off_separates_the_contact():
    sim = plane_sim()
    for _ in range(200):
        sim.step(pressing_currents(sim, [10.0], Q_PLANE))
    assert sim.sample.forces[0] == pytest.approx(10.0, rel=1e-6)
    for _ in range(100):
        sim.step(pressing_currents(sim, [-5.0], Q_PLANE))
    assert sim.sample.forces[0] == 0.0
    assert sim.gaps()[0] > 1e-3


def test_static_press_gives_the_force_of_the_transposed_jacobian():
    sim = plane_sim()
    truth = sim.step(pressing_currents(sim, [12.5], Q_PLANE))
    np.testing.assert_allclose(truth.contact_forces, [12.5], rtol=1e-9)
    np.testing.assert_allclose(truth.accelerations, 0.0, atol=1e-9)


def test_dual_walls_static_press_and_one_sided_release():
    sim = walls_sim()
    truth = sim.step(pressing_currents(sim, [8.0, 3.0], Q_WALLS))
    np.testing.assert_allclose(truth.contact_forces, [8.0, 3.0], rtol=1e-9)
    sim.reset(Q_WALLS)
    truth = sim.step(pressing_currents(sim, [8.0, -3.0], Q_WALLS))
    assert truth.contact_forces[1] == 0.0
    assert truth.contact_forces[0] > 0.0


def test_compliant_contact_settles_at_force_over_stiffness():
    sim = plane_sim()
    sim.set_environment(plane_under_tip(kind=1, stiffness=2e4, damping=400.0))
    for _ in range(3_000):
        sim.step(pressing_currents(sim, [10.0], sim.q))
    assert sim.sample.forces[0] == pytest.approx(10.0, rel=1e-3)
    assert sim.gaps()[0] == pytest.approx(-10.0 / 2e4, rel=1e-2)


def test_falling_tip_hits_the_plane_and_stays():
    sim = Simulator(SimulatorConfig(payload="pawn"))
    below = sim.wam.frame_position(Q_PLANE) - np.array([0.0, 0.0, 0.01])
    sim.set_environment(make_environment(1, [below], [UP], "pawn"))
    sim.reset(Q_PLANE)
    hold = sim.transmission.currents_for(sim.wam.gravity_torque(Q_PLANE))
    push = pressing_currents(sim, [5.0], Q_PLANE) - hold
    for _ in range(600):
        sim.step(hold + push)
    assert sim.gaps()[0] == pytest.approx(0.0, abs=1e-6)
    assert sim.sample.forces[0] > 0.0


def test_rk4_stage_rows_are_the_classical_method():
    """Integrator._rk4 (stage states as products with rk4_coefficients) equals the textbook
    RK4 on ``x = [q; q̇]`` for a nonlinear ``q̈ = f(q, q̇)``, at seeded random states and steps."""
    sim, rng = Simulator(SimulatorConfig()), np.random.default_rng(5)
    integrator = sim.integrator
    K, D = rng.uniform(1.0, 50.0, 4), rng.uniform(0.0, 5.0, 4)

    def f(q, v, tau, evaluated=False):
        return tau - K * np.sin(q) - D * v * np.abs(v)

    integrator.derivative = f
    for _ in range(20):
        q, v, tau = rng.normal(size=4), rng.normal(size=4), rng.normal(size=4)
        h = float(rng.choice([integrator.period, rng.uniform(1e-5, 2e-3)]))
        q1, v1, a4 = integrator._rk4(q, v, tau, h, f(q, v, tau))

        def slope(x, tau=tau):
            return np.concatenate((x[4:], f(x[:4], x[4:], tau)))

        x = np.concatenate((q, v))
        k1 = slope(x)
        k2 = slope(x + 0.5 * h * k1)
        k3 = slope(x + 0.5 * h * k2)
        x4 = x + h * k3
        k4 = slope(x4)
        expected = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        np.testing.assert_allclose(np.concatenate((q1, v1)), expected, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(a4, k4[4:], rtol=1e-13, atol=1e-15)
