"""Motor-level I/O of the simulated WAM: currents, ripple, encoders, JR3, validation, seeds."""

import numpy as np
import pytest

from wam_description.rejections import InputError
from wam_sim.contact import make_environment
from wam_sim.scenarios import Q_PLANE, UP, plane_under_tip, pressing_currents
from wam_sim.sensors import probe_inertia
from wam_sim.simulator import Disturbances, Simulator, SimulatorConfig

M_PROBE, M_COM = 0.200, np.array([0.0, 0.0, 0.00405])  # Eqs. C.3.2–C.3.5
PRINTED = 1e-8  # N, N·m: payloads.yaml meets Eqs. C.3.2-C.3.5 exactly; residual q̈ ~ 1e-9


def holding_sim(**config) -> Simulator:
    sim = Simulator(SimulatorConfig(**config))
    sim.reset(Q_PLANE)
    sim.step(sim.transmission.currents_for(sim.wam.gravity_torque(Q_PLANE)))
    sim.reset(Q_PLANE)
    return sim


def gravity_wrench(sim: Simulator, q: np.ndarray) -> np.ndarray:
    """Eq. C.3.1 with the identified m and m·CoM."""
    Eg = sim.wam.frame_rotation(q, "jr3_sensor").T @ sim.model.gravity.linear
    return np.concatenate([M_PROBE * Eg, np.cross(M_COM, Eg)])


ZERO_OFFSETS = SimulatorConfig(encoder_offsets=(0, 0, 0, 0))  # counters zeroed at q = 0


def test_encoder_counts_round_trip_within_one_count_and_unwrap():
    sim, rng = Simulator(ZERO_OFFSETS), np.random.default_rng(3)
    t = sim.transmission
    previous = t.unwrap_counts(sim.counts, np.zeros(4, dtype=np.int64))
    for _ in range(200):
        q = rng.uniform(sim.wam.lower, sim.wam.upper)
        sim.reset(q)
        assert np.all((sim.counts >= 0) & (sim.counts < 1 << t.counter_bits))
        continuous = t.unwrap_counts(sim.counts, previous)
        motor_error = t.motor_positions(t.joint_positions_from_counts(continuous) - q)
        assert np.all(np.abs(motor_error) <= 0.5 * t.radians_per_count + 1e-9)
        previous = continuous


def test_counter_wrap_across_zero_is_continuous():
    sim = Simulator(ZERO_OFFSETS)
    t = sim.transmission
    sim.reset([1e-4, 1e-4, 1e-4, 1e-4])
    before = t.unwrap_counts(sim.counts, np.zeros(4, dtype=np.int64))
    sim.reset([-1e-4, -1e-4, -1e-4, -1e-4])
    raw = sim.counts
    assert np.any(raw > (1 << t.counter_bits) - 100)  # some counters wrapped below zero
    after = t.unwrap_counts(raw, before)
    np.testing.assert_allclose(t.joint_positions_from_counts(after), -1e-4, atol=2e-4)


def test_currents_map_through_the_transmission_and_saturate():
    sim = Simulator()
    tau = np.array([5.0, -10.0, 3.0, 1.0])
    currents = sim.transmission.currents_for(tau)
    np.testing.assert_allclose(sim.actuators.joint_torque(currents, Q_PLANE), tau, rtol=1e-12)
    limit = sim.actuators.saturation_current
    np.testing.assert_allclose(
        sim.actuators.applied_currents(np.full(4, 10.0)), np.minimum(10.0, limit)
    )


def test_ripple_follows_eq_c11():
    sim = Simulator()
    sim.set_disturbances(Disturbances(torque_ripple=True))
    ripple, t = sim.config.ripple, sim.transmission
    rng = np.random.default_rng(5)
    for _ in range(20):
        q, currents = rng.uniform(-1, 1, 4), rng.uniform(-2, 2, 4)
        theta = t.motor_positions(q)
        motor = t.torque_constant * currents * (
            1 + ripple.fluctuation_fraction * np.sin(ripple.fluctuation_periods * theta)
        ) + ripple.cogging_torque * np.sin(ripple.cogging_periods * theta)
        np.testing.assert_allclose(
            sim.actuators.joint_torque(currents, q), t.joint_torques(motor), rtol=1e-12
        )


@pytest.mark.parametrize(
    "currents",
    [[0.1, np.nan, 0.0, 0.0], [np.inf, 0.0, 0.0, 0.0], [0.0, 0.0, 99.0, 0.0], [0.1, 0.2]],
)
def test_bad_commands_are_rejected_and_not_integrated(currents):
    sim = holding_sim()
    q, v, cycle = sim.q.copy(), sim.v.copy(), sim.cycle
    with pytest.raises(InputError):
        sim.step(currents)
    assert sim.cycle == cycle
    np.testing.assert_array_equal(sim.q, q)
    np.testing.assert_array_equal(sim.v, v)


def test_jr3_reads_payload_gravity_plus_bias_at_rest():
    bias = (0.5, -0.3, 0.8, 0.01, -0.02, 0.003)
    sim = holding_sim(sensor_bias=bias)
    hold = sim.transmission.currents_for(sim.wam.gravity_torque(Q_PLANE))
    sim.step(hold)
    np.testing.assert_allclose(sim.sample.accelerations, 0.0, atol=1e-9)
    np.testing.assert_allclose(sim.wrench, gravity_wrench(sim, sim.q) + bias, atol=PRINTED)


def test_jr3_adds_the_contact_force_in_the_sensor_frame():
    sim = holding_sim()
    tip = sim.wam.frame_position(Q_PLANE)
    sim.set_environment(make_environment(1, [tip], [UP], "pawn"))
    sim.step(pressing_currents(sim, [10.0], Q_PLANE))
    R = sim.wam.frame_rotation(sim.q, "jr3_sensor")
    r = R.T @ (tip - sim.wam.frame_position(sim.q, "jr3_sensor"))
    f = R.T @ (10.0 * UP)
    expected = gravity_wrench(sim, sim.q) + np.concatenate([f, np.cross(r, f)])
    np.testing.assert_allclose(sim.wrench, expected, atol=PRINTED)


def noisy_run(seed: int) -> np.ndarray:
    sim = Simulator(
        SimulatorConfig(seed=seed, torque_noise_std=(0.2,) * 4, sensor_noise_std=(0.1,) * 6)
    )
    sim.set_disturbances(Disturbances(True, True, True, True))
    sim.reset(Q_PLANE)
    rows = []
    for _ in range(50):
        truth = sim.step(np.full(4, 0.3))
        rows.append(np.concatenate([truth.positions, truth.velocities, truth.torques, sim.wrench]))
    return np.array(rows)


def test_same_seed_repeats_bit_for_bit_and_other_seed_differs():
    np.testing.assert_array_equal(noisy_run(11), noisy_run(11))
    assert not np.array_equal(noisy_run(11), noisy_run(12))


def test_jr3_force_balances_the_probe_momentum_while_swinging():
    """Newton for the probe: reading = m g − m p̈_com (world axes), p̈ by differences."""
    sim = Simulator()
    sim.reset([0.3, 0.4, -0.5, 1.2], [0.5, -0.8, 1.0, 1.5])
    com = np.array(probe_inertia("pawn").lever)
    positions, readings = [], []
    for _ in range(40):
        q = sim.q
        R, p = sim.wam.frame_rotation(q, "jr3_sensor"), sim.wam.frame_position(q, "jr3_sensor")
        positions.append(p + R @ com)
        readings.append(R @ sim.wrench[:3])
        sim.step(np.zeros(4))
    p, h = np.array(positions), sim.config.period
    p_dd = (p[2:] - 2 * p[1:-1] + p[:-2]) / h**2
    expected = M_PROBE * (sim.model.gravity.linear - p_dd)
    np.testing.assert_allclose(np.array(readings)[1:-1], expected, atol=5e-5)


def speculating_run(speculate: bool) -> list[np.ndarray]:
    """A noisy arm on the plane, pressed and lifted in turns (so contacts break and impacts
    happen); with ``speculate``, every third cycle is first integrated with another
    command and undone (``snapshot``/``restore``), as sim_node does after a late answer."""
    sim = Simulator(
        SimulatorConfig(seed=3, torque_noise_std=(0.2,) * 4, sensor_noise_std=(0.1,) * 6)
    )
    sim.set_disturbances(Disturbances(True, True, True, True))
    sim.reset(Q_PLANE)
    sim.set_environment(plane_under_tip())
    press, lift = pressing_currents(sim, [10.0], Q_PLANE), pressing_currents(sim, [-3.0], Q_PLANE)
    rng, rows = np.random.default_rng(0), []
    for k in range(120):
        if speculate and k % 3 == 0:
            snapshot = sim.snapshot()
            sim.step((press if k % 2 else lift) + rng.normal(0.0, 0.5, 4))
            sim.restore(snapshot)
        truth = sim.step(press if (k // 20) % 2 == 0 else lift)
        rows.append(
            np.concatenate([truth.positions, truth.velocities, truth.accelerations,
                            truth.torques, truth.contact_forces, truth.contact_impulses,
                            sim.wrench, sim.counts, [truth.cycle, len(truth.impacts)]])
        )  # fmt: skip
    return rows


def test_a_step_undone_by_restore_leaves_no_trace():
    plain, speculated = speculating_run(False), speculating_run(True)
    impacts = sum(row[-1] for row in plain)
    assert impacts > 0  # the lifts break the contact, the presses land again
    np.testing.assert_array_equal(np.array(speculated), np.array(plain))
