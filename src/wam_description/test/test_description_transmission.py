"""Transmission matrices, currents and encoder counts against wam4.yaml."""

import numpy as np

from wam_description.reference import wam4
from wam_description.transmission import wam_transmission

TR = wam_transmission()
ACT = wam4()["actuation"]
RNG = np.random.default_rng(7)


def test_matrices_match_reference():
    assert np.allclose(TR.m2jp, ACT["m2jp"], atol=1e-9)
    assert np.allclose(TR.j2mt, ACT["j2mt"], atol=1e-9)
    assert np.allclose(TR.mt2jt, ACT["mt2jt"], atol=1e-12)


def test_power_is_conserved_between_joint_and_motor_side():
    q_dot, tau = RNG.normal(size=4), RNG.normal(size=4)
    assert np.isclose(tau @ q_dot, TR.motor_torques(tau) @ TR.motor_positions(q_dot))


def test_currents_round_trip_to_joint_torques():
    tau = RNG.normal(size=(10, 4)) * 5
    assert np.allclose(TR.joint_torques_from_currents(TR.currents_for(tau)), tau)


def test_cable_limits_give_the_reference_single_joint_torques():
    single = TR.joint_torques(np.diag(TR.motor_torque_limit))  # one motor at a time
    ref = wam4()["limits"]["torque"]["derived_joint_level_single_joint"]["cable_limited"]
    assert np.isclose(abs(single[0, 0]), ref[0], rtol=1e-3)
    assert np.isclose(abs(single[3, 3]), ref[3], rtol=1e-3)


def test_encoder_counts_round_trip_within_one_count():
    q = RNG.uniform(-2, 2, size=(500, 4))
    counts = TR.encoder_counts(TR.motor_positions(q))
    continuous = TR.unwrap_counts(counts, np.floor(TR.motor_positions(q) / TR.radians_per_count))
    q_back = TR.joint_positions_from_counts(continuous)
    resolution = np.abs(TR.m2jp).sum(axis=1) * TR.radians_per_count
    assert np.all(np.abs(q_back - q) <= resolution)


def test_counter_wrap_is_unwrapped():
    span = 1 << TR.counter_bits
    previous = np.array([span - 3, 5, 0, span // 2])
    raw = np.array([2, span - 2, 10, span // 2 - 7])
    assert np.array_equal(TR.unwrap_counts(raw, previous), [span + 2, -2, 10, span // 2 - 7])
