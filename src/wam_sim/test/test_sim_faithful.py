"""The simulator as a stand-in for the real arm (issue 9): impacts, contact onset, joint stops,
compliant sub-steps, the §4.4/§4.5 geometry, resets, encoder offsets and model mismatch.

Each test here failed on the simulator before the fix it checks.
"""

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wam_description import names
from wam_description.model import shared_model
from wam_description.rejections import InputError
from wam_sim.contact import EnvironmentType, make_environment
from wam_sim.joint_stops import JointStops
from wam_sim.plant import ModelMismatch
from wam_sim.scenarios import (
    Q_PLANE,
    Q_WALLS,
    UP,
    beam_inclination,
    contact_torque,
    plane_under_tip,
    pressing_currents,
    sphere_centres,
    twist,
    walls_at_spheres,
    walls_configuration,
)
from wam_sim.sensors import probe_inertia
from wam_sim.simulator import Disturbances, Simulator, SimulatorConfig

PERIOD = 1e-3
PUSH = 5.0  # N, the static load pressed after the impact


def drop(speed: float, restitution: float = 0.0, cycles: int = 300):
    """The pawn's tip moving straight down at ``speed`` onto a plane 2.5 ms (≥ 20 µm) below,
    pressed with 5 N; returns the simulator and per-cycle truths, gaps and JR3 forces."""
    sim = Simulator(SimulatorConfig(restitution=restitution))
    wam = sim.wam
    jacobian = wam.frame_jacobian(Q_PLANE, names.TIP_FRAME)[:3]
    drop_height = max(speed * 2.5e-3, 2e-5)
    tip = wam.frame_position(Q_PLANE)
    sim.set_environment(make_environment(1, [tip - drop_height * UP], [UP], "pawn"))
    sim.reset(Q_PLANE, np.linalg.pinv(jacobian) @ (-speed * UP))
    command = pressing_currents(sim, [PUSH], Q_PLANE)
    truths, gaps, forces = [], [], []
    for _ in range(cycles):
        truths.append(sim.step(command))
        gaps.append(sim.gaps()[0])
        forces.append(wam.frame_rotation(sim.q, names.SENSOR_FRAME) @ sim.wrench[:3])
    return sim, truths, np.array(gaps), np.array(forces)


def plastic_impulse(q: np.ndarray, v_before: np.ndarray) -> float:
    """Λ = m_eff (−nᵀ J q̇⁻), m_eff = 1/(nᵀ J H⁻¹ Jᵀ n): computed from the controllers' model."""
    wam = shared_model("pawn")
    J = wam.frame_jacobian(q, names.TIP_FRAME)[:3]
    m_eff = 1.0 / (UP @ J @ np.linalg.solve(wam.mass_matrix(q), J.T @ UP))
    return m_eff * float(-(UP @ J @ v_before))


@pytest.mark.parametrize("speed", [0.01, 0.1, 0.5, 1.0, 2.0])
def test_impact_is_located_within_the_step_with_the_plastic_impulse(speed):
    sim, truths, gaps, forces = drop(speed)
    impacts = [i for t in truths for i in t.impacts]
    assert len(impacts) == 1
    impact = impacts[0]
    assert 0.0 < impact.time <= PERIOD
    # located at the surface, not below it
    assert abs(sim.gaps(impact.positions)[0]) <= 1e-9
    impulse = impact.impulses[0]
    assert impulse == pytest.approx(
        plastic_impulse(impact.positions, impact.velocities_before), rel=1e-2
    )
    J = sim.wam.frame_jacobian(impact.positions, names.TIP_FRAME)[:3]
    assert abs(UP @ J @ impact.velocities_after) < 1e-9  # plastic: the tip stops on the plane
    assert gaps.min() >= -1e-6  # penetration ≤ 1 µm after every step, the impact step included
    k = next(i for i, t in enumerate(truths) if t.impacts)
    assert truths[k].contact_impulses[0] == impulse  # in the ground truth of its cycle
    # the JR3 feels the impulse in the sample after it, no force spike anywhere else
    static = 1.5 * PUSH + 2.0 + 0.2 * 9.81  # push, its change as the arm settles, probe weight
    assert np.linalg.norm(forces[k]) > 0.5 * impulse / PERIOD
    assert np.linalg.norm(forces[k]) <= impulse / PERIOD + static
    others = np.delete(np.linalg.norm(forces, axis=1), k)
    assert others.max() <= static
    lam = np.array([t.contact_forces[0] for t in truths])
    assert lam.max() <= static


def test_ground_truth_pairs_post_impact_velocities_with_post_impact_forces():
    sim = Simulator()
    tip = sim.wam.frame_position(Q_PLANE)
    sim.set_environment(make_environment(1, [tip], [UP], "pawn"))
    J = sim.wam.frame_jacobian(Q_PLANE, names.TIP_FRAME)[:3]
    sim.reset(Q_PLANE, np.linalg.pinv(J) @ (-0.3 * UP))  # on the plane, moving into it
    truth = sim.step(pressing_currents(sim, [PUSH], Q_PLANE))
    assert truth.impacts and truth.impacts[0].time == 0.0
    assert abs(UP @ J @ truth.velocities) < 1e-9  # post-impact velocity, with its force
    assert truth.contact_forces[0] > 0.0


def test_restitution_bounces_with_the_coefficient():
    sim, truths, _, _ = drop(0.5, restitution=0.5, cycles=5)
    impact = next(i for t in truths for i in t.impacts)
    J = sim.wam.frame_jacobian(impact.positions, names.TIP_FRAME)[:3]
    before, after = UP @ J @ impact.velocities_before, UP @ J @ impact.velocities_after
    assert after == pytest.approx(-0.5 * before, rel=1e-9)
    assert impact.impulses[0] == pytest.approx(
        1.5 * plastic_impulse(impact.positions, impact.velocities_before), rel=1e-9
    )


def test_no_force_at_a_distance():
    """A tip 8 µm above the plane, pushed down with 10 N, feels nothing until it touches."""
    sim = Simulator()
    tip = sim.wam.frame_position(Q_PLANE)
    sim.set_environment(make_environment(1, [tip - 8e-6 * UP], [UP], "pawn"))
    sim.reset(Q_PLANE)
    command = pressing_currents(sim, [10.0], Q_PLANE)
    touched = False
    for _ in range(50):
        gap_before = sim.gaps()[0]
        truth = sim.step(command)
        if gap_before > 0.0:
            assert truth.contact_forces[0] == 0.0
        touched |= bool(truth.impacts)
    assert touched and sim.sample.forces[0] == pytest.approx(10.0, rel=1e-3)


@settings(deadline=None, max_examples=50, derandomize=True)
@given(
    beyond=st.floats(1e-5, 0.05),
    speed=st.floats(-3.0, 3.0),
    upper=st.booleans(),
)
def test_joint_stops_push_and_never_pull(beyond, speed, upper):
    wam = shared_model("pawn")
    stops = JointStops(wam.lower, wam.upper, 2000.0, 20.0)
    q = (wam.upper + beyond) if upper else (wam.lower - beyond)
    tau = stops.torque(q, np.full(4, speed))
    if upper:
        assert np.all(tau <= 0.0)
    else:
        assert np.all(tau >= 0.0)


def test_joint_stop_lets_a_leaving_joint_go():
    """1 mrad beyond the lower limit, leaving at 0.5 rad/s: an unclamped damper pulled −8 N·m."""
    wam = shared_model("pawn")
    stops = JointStops(wam.lower, wam.upper, 2000.0, 20.0)
    tau = stops.torque(wam.lower - 1e-3, np.full(4, 0.5))
    np.testing.assert_array_equal(tau, 0.0)
    tau = stops.torque(wam.lower - 1e-3, np.full(4, -0.5))  # still entering: spring + damper
    np.testing.assert_allclose(tau, 2000.0 * 1e-3 + 20.0 * 0.5)


@pytest.mark.parametrize("stiffness", [1e5, 1e7, 1e8])
def test_stiff_compliant_contacts_get_enough_substeps(stiffness):
    sim = Simulator()
    sim.reset(Q_PLANE)
    damping = 2.0 * np.sqrt(stiffness * 1.0)  # about critical for a 1 kg effective mass
    note = sim.set_environment(plane_under_tip(kind=1, stiffness=stiffness, damping=damping))
    assert sim.integrator.substeps > 1 or stiffness < 1e6
    assert f"{sim.integrator.substeps} RK4 sub-step" in note
    gaps = []
    for _ in range(300):
        sim.step(pressing_currents(sim, [10.0], sim.q))
        gaps.append(sim.gaps()[0])
    assert sim.sample.forces[0] == pytest.approx(10.0, rel=1e-2)
    assert sim.gaps()[0] == pytest.approx(-10.0 / stiffness, rel=2e-2)
    assert np.max(np.abs(gaps)) < 1e-3  # never thrown off the plane


def test_too_stiff_compliant_contact_is_refused_and_nothing_changes():
    sim = Simulator()
    sim.reset(Q_PLANE)
    with pytest.raises(InputError, match="sub-steps"):
        sim.set_environment(plane_under_tip(kind=1, stiffness=1e12, damping=0.0))
    assert sim.environment.count == 0 and sim.integrator.substeps == 1


def test_plane_scenario_is_horizontal_under_the_pawn():
    env = plane_under_tip()
    np.testing.assert_array_equal(env.surfaces[0].normal, UP)
    assert Simulator().gaps(Q_PLANE) is not None
    sim = Simulator()
    sim.set_environment(env)
    assert abs(sim.gaps(Q_PLANE)[0]) < 1e-12


def test_walls_scenario_has_the_thesis_v_geometry():
    """Fig. 4.12: beam horizontal, two vertical perpendicular walls, both spheres on them."""
    assert abs(beam_inclination(Q_WALLS)) < 1e-6
    env = walls_at_spheres()
    n1, n2 = (s.normal for s in env.surfaces)
    assert abs(n1[2]) < 1e-12 and abs(n2[2]) < 1e-12  # vertical walls
    assert abs(n1 @ n2) < 1e-12  # perpendicular
    u = np.subtract(*sphere_centres(Q_WALLS))
    u /= np.linalg.norm(u)
    np.testing.assert_allclose([abs(n1 @ u), abs(n2 @ u)], np.sqrt(0.5), atol=1e-6)
    sim = Simulator(SimulatorConfig(payload="dumbbell"))
    sim.set_environment(env)
    np.testing.assert_allclose(sim.gaps(Q_WALLS), 0.0, atol=1e-9)


def test_eq_451_motion_keeps_both_contacts():
    """z = z₀ + z_mag sin(z_freq t), θ = θ₀ + θ_mag sin(θ_freq t), f₁ = f₁₀ + f₁mag sin(f₁freq t),
    f₂ = f₂₀ with z_freq = θ_freq = 1.25 f₁freq (Eq. 4.5.1), commanded by the test: the
    currents of the inverse dynamics along the planned joint path plus the contact forces
    (Eq. 4.2.7), and a joint PD on the tracking error projected so that it does not load the
    contacts (``N H⁻¹ τ_pd = 0``)."""
    sim = Simulator(SimulatorConfig(payload="dumbbell"))
    env = walls_at_spheres()
    sim.set_environment(env)
    z0, theta0 = shared_model("dumbbell").frame_position(Q_WALLS)[2], twist(Q_WALLS)
    f1_freq = 2 * np.pi * 0.4
    z_freq = theta_freq = 1.25 * f1_freq
    z_mag, theta_mag = 0.03, 0.08

    def plan(t: float, guess: np.ndarray) -> np.ndarray:
        return walls_configuration(
            env, z0 + z_mag * np.sin(z_freq * t), theta0 + theta_mag * np.sin(theta_freq * t), guess
        )

    h, steps = PERIOD, 2000
    path = [Q_WALLS]
    for k in range(1, steps + 2):
        path.append(plan(k * h, path[-1]))
    path = np.array(path)
    v_path = np.gradient(path, h, axis=0)
    a_path = np.gradient(v_path, h, axis=0)
    sim.reset(path[0], v_path[0])
    wam = sim.wam
    forces, gaps, heights, twists = [], [], [], []
    for k in range(steps):
        f = [8.0 + 3.0 * np.sin(f1_freq * k * h), 6.0]
        tau = wam.inverse_dynamics(path[k], v_path[k], a_path[k]) + contact_torque(sim, f, path[k])
        tau_pd = 200.0 * (path[k] - sim.q) + 20.0 * (v_path[k] - sim.v)
        N = np.array(
            [
                sim.wam.frame_jacobian(sim.q, fr)[:3].T @ s.normal
                for fr, s in zip(env.frames, env.surfaces, strict=True)
            ]
        )
        Hinv_NT = np.linalg.solve(wam.mass_matrix(sim.q), N.T)
        tau += tau_pd - N.T @ np.linalg.solve(N @ Hinv_NT, Hinv_NT.T @ tau_pd)
        truth = sim.step(sim.transmission.currents_for(tau))
        forces.append(truth.contact_forces)
        gaps.append(sim.gaps())
        heights.append(wam.frame_position(sim.q)[2])
        twists.append(twist(sim.q))
    forces, gaps = np.array(forces), np.array(gaps)
    assert forces.min() > 1.0  # both spheres pressed all the time
    assert np.abs(gaps).max() < 1e-6
    z_d = z0 + z_mag * np.sin(z_freq * h * np.arange(1, steps + 1))
    assert np.abs(np.array(heights) - z_d).max() < 1e-3  # the vertical motion happened
    assert np.ptp(twists) > 1.5 * theta_mag  # and the twist


@pytest.mark.parametrize("normals", [(UP, UP), ("beam", "-beam")])
def test_parallel_and_antiparallel_wall_pairs(normals):
    """The dumbbell lying on one plane (both spheres) and in a slot."""
    sim = Simulator(SimulatorConfig(payload="dumbbell"))
    centres, radius = sphere_centres(Q_WALLS), 0.015
    u = (centres[0] - centres[1]) / np.linalg.norm(centres[0] - centres[1])
    if normals[0] is UP:
        n = [UP, UP]
        forces = [4.0, 4.0]
    else:
        n = [-u, u]  # walls beyond each sphere, facing each other
        forces = [4.0, 0.0]
    points = [c - radius * ni for c, ni in zip(centres, n, strict=True)]
    sim.reset(Q_WALLS)
    sim.set_environment(make_environment(EnvironmentType.DUAL_WALLS, points, n, "dumbbell"))
    for _ in range(200):
        truth = sim.step(pressing_currents(sim, forces, Q_WALLS))
    assert np.abs(sim.gaps()).max() < 1e-6
    assert truth.contact_forces.sum() == pytest.approx(sum(forces), rel=1e-3)


def test_reset_restarts_cycle_and_time_and_takes_a_seed():
    config = SimulatorConfig(torque_noise_std=(0.2,) * 4, sensor_noise_std=(0.1,) * 6)

    def run(sim: Simulator, seed=None) -> np.ndarray:
        sim.reset(Q_PLANE, seed=seed)
        assert sim.cycle == 0 and sim.time == 0.0
        rows = []
        for _ in range(30):
            truth = sim.step(np.full(4, 0.3))
            rows.append(np.concatenate([[truth.time], truth.positions, truth.torques, sim.wrench]))
        return np.array(rows)

    sim = Simulator(config)
    sim.set_disturbances(Disturbances(True, True, True, True))
    for _ in range(13):
        sim.step(np.zeros(4))
    first = run(sim)
    for _ in range(12):
        sim.step(np.zeros(4))
    np.testing.assert_array_equal(run(sim), first)  # started at cycles 13 and 12: identical
    assert not np.array_equal(run(sim, seed=5), first)
    np.testing.assert_array_equal(run(sim, seed=5), run(sim, seed=5))
    with pytest.raises(InputError):
        sim.reset(Q_PLANE, seed=-1)
    with pytest.raises(InputError):
        Simulator(SimulatorConfig(seed=-3))


def test_encoders_count_from_a_seeded_random_power_up_offset():
    a, b, c = (
        Simulator(SimulatorConfig(seed=1)),
        Simulator(SimulatorConfig(seed=1)),
        Simulator(SimulatorConfig(seed=2)),
    )
    for sim in (a, b, c):
        sim.reset(np.zeros(4))
    np.testing.assert_array_equal(a.counts, b.counts)
    assert not np.array_equal(a.counts, c.counts)
    assert np.all(a.counts != 0)  # at q = 0 an absolute encoder would read 0 (or 2^24 − 1)


def test_homing_at_a_known_pose_recovers_the_joint_angles():
    """The homing contract: at power-up the arm stands at ``initial_positions``; the offset is
    the first raw count minus the count of that pose; afterwards q follows from raw counts."""
    sim = Simulator(SimulatorConfig(seed=4))
    t = sim.transmission
    home = np.array([0.1, 0.9, 0.2, 1.5])
    sim.reset(home)
    span = 1 << t.counter_bits
    offset = (sim.counts - t.encoder_counts(t.motor_positions(home))) % span
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = rng.uniform(sim.wam.lower, sim.wam.upper)
        sim.reset(q)  # a reset keeps the offsets (no power cycle)
        signed = (sim.counts - offset + span // 2) % span - span // 2
        error = t.motor_positions(t.joint_positions_from_counts(signed) - q)
        assert np.all(np.abs(error) <= 0.5 * t.radians_per_count + 1e-9)
    with pytest.raises(InputError):
        Simulator(SimulatorConfig(encoder_offsets=(0, 0, 1 << 24, 0)))


def test_model_mismatch_changes_the_plant_not_the_controllers_model():
    nominal = Simulator()
    assert pin.Model(nominal.model) == pin.Model(nominal.model)
    mismatch = ModelMismatch(
        link_mass_scale=(1.1, 1.2, 0.9, 1.15),
        link_inertia_scale=(1.3, 0.8, 1.1, 1.2),
        armature_scale=(1.2, 1.2, 0.8, 0.9),
        payload_mass_error=0.05,
        payload_com_error=(0.0, 0.01, 0.02),
    )
    plant = Simulator(SimulatorConfig(mismatch=mismatch))
    wam = shared_model("pawn")
    q = Q_PLANE
    data = plant.model.createData()
    g_plant = pin.computeGeneralizedGravity(plant.model, data, q)
    g_nominal = wam.gravity_torque(q)
    assert np.abs(g_plant - g_nominal).max() > 0.1  # N·m: gravity compensation now imperfect
    np.testing.assert_allclose(
        pin.computeGeneralizedGravity(nominal.model, nominal.model.createData(), q),
        g_nominal,
        atol=1e-12,
    )
    np.testing.assert_allclose(plant.model.armature, wam.model.armature * mismatch.armature_scale)
    # the nominal model's hold no longer holds the plant
    plant.reset(q)
    hold = plant.transmission.currents_for(g_nominal)
    for _ in range(100):
        plant.step(hold)
    assert np.abs(plant.q - q).max() > 1e-3
    # the JR3 senses the plant's probe: (m + Δm) g at rest, about the shifted CoM
    probe = probe_inertia("pawn")
    sim = Simulator(SimulatorConfig(mismatch=ModelMismatch(payload_mass_error=0.05)))
    sim.reset(q)
    g_true = pin.computeGeneralizedGravity(sim.model, sim.model.createData(), q)
    sim.step(sim.transmission.currents_for(g_true))  # held at rest by the plant's own gravity
    E_g = sim.wam.frame_rotation(q, names.SENSOR_FRAME).T @ sim.model.gravity.linear
    np.testing.assert_allclose(sim.true_wrench[:3], (probe.mass + 0.05) * E_g, atol=1e-6)


def test_bad_model_mismatch_is_refused():
    with pytest.raises(InputError):
        Simulator(SimulatorConfig(mismatch=ModelMismatch(link_mass_scale=(1.0, 0.0, 1.0, 1.0))))
    with pytest.raises(InputError):
        Simulator(SimulatorConfig(mismatch=ModelMismatch(payload_mass_error=-1.0)))
