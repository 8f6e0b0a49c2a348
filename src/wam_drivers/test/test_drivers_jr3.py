"""JR3 gravity compensation (Eq. C.3.1), RLS calibration and the calibration file."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wam_description import names
from wam_description.model import shared_model
from wam_description.reference import gravity
from wam_description.rejections import InputError
from wam_drivers import calibration_file
from wam_drivers.calibration import (
    CalibrationError,
    PayloadCalibrator,
    RecursiveLeastSquares,
    Stillness,
    regressor,
)
from wam_drivers.gravity_compensation import (
    ForceCompensator,
    PayloadCalibration,
    gravity_wrench,
    split_two_contacts,
)
from wam_drivers.poses import CALIBRATION_POSES
from wam_sim.sensors import ForceSensor, probe_inertia

WAM = shared_model("pawn")
TRUTH = PayloadCalibration(0.2, [0.0, 0.0, 0.00405], [0.8, -0.5, 1.2, 0.02, -0.015, 0.005])
NOISE = np.array([0.05, 0.05, 0.08, 0.002, 0.002, 0.002])
ZERO = np.zeros(4)
joint_angles = st.tuples(
    *[st.floats(lo + 0.1, hi - 0.1) for lo, hi in zip(WAM.lower, WAM.upper, strict=True)]
)


def sim_sensor(payload: str = "pawn", noise: bool = False, seed: int = 0) -> ForceSensor:
    sensor = ForceSensor(
        shared_model(payload).model,
        probe_inertia(payload),
        TRUTH.bias,
        NOISE,
        np.random.default_rng(seed),
    )
    sensor.noise_on = noise
    return sensor


@settings(max_examples=30, deadline=None, derandomize=True)
@given(q=joint_angles)
def test_compensation_removes_the_simulated_payload_and_bias_at_rest(q):
    q = np.array(q)
    sensor = sim_sensor()
    compensator = ForceCompensator(WAM, TRUTH, gravity())
    raw = sensor.reading(sensor.true_wrench(q, ZERO, ZERO, None))
    compensated, contact = compensator.compensate(q, raw)
    np.testing.assert_allclose(compensated, 0.0, atol=1e-7)
    np.testing.assert_allclose(contact, 0.0, atol=1e-7)


def test_gravity_wrench_is_eq_c31():
    g_s = np.array([0.0, 0.0, -9.81])  # sensor upright
    np.testing.assert_allclose(
        gravity_wrench(g_s, 0.2, np.array([0.01, 0.0, 0.00405])),
        [0.0, 0.0, -1.962, 0.0, 0.0981, 0.0],
    )


@settings(max_examples=20, deadline=None, derandomize=True)
@given(q=joint_angles, force=st.tuples(*[st.floats(-20, 20)] * 3))
def test_contact_wrench_matches_the_simulators_ground_truth_convention(q, force):
    """A force λn at the tip (sim ground truth: f, c × f about the base origin, base axes)."""
    q, force = np.array(q), np.array(force)
    tip = WAM.frame_position(q, names.TIP_FRAME)
    truth = np.concatenate([force, np.cross(tip, force)])
    sensor = sim_sensor()
    raw = sensor.reading(sensor.true_wrench(q, ZERO, ZERO, truth))
    compensated, contact = ForceCompensator(WAM, TRUTH, gravity()).compensate(q, raw)
    np.testing.assert_allclose(contact, truth, atol=1e-6)
    placement = WAM.frame_placement(q, names.SENSOR_FRAME)
    np.testing.assert_allclose(compensated, placement.actInv(pin.Force(truth)).vector, atol=1e-6)


def test_split_two_contacts_of_the_dumbbell():
    wam = shared_model("dumbbell")
    q = np.array([0.2, 1.0, -0.3, 1.2])
    centres = np.array([wam.frame_position(q, f) for f in names.DUMBBELL_SPHERE_FRAMES])
    normals = np.array([[0.6, 0.0, 0.8], [-0.6, 0.0, 0.8]])
    lam = np.array([3.0, 5.0])
    total = sum(
        np.concatenate([f * n, np.cross(c, f * n)])
        for f, n, c in zip(lam, normals, centres, strict=True)
    )
    np.testing.assert_allclose(split_two_contacts(total, centres, normals), lam, atol=1e-9)


def test_regressor_reproduces_eq_c31_plus_bias():
    rng = np.random.default_rng(0)
    for _ in range(10):
        g_s, theta = rng.normal(size=3), rng.normal(size=10)
        expected = gravity_wrench(g_s, theta[0], theta[1:4]) + theta[4:]
        np.testing.assert_allclose(regressor(g_s) @ theta, expected, atol=1e-12)


def test_rls_equals_batch_weighted_least_squares():
    rng = np.random.default_rng(1)
    rls = RecursiveLeastSquares(10, NOISE, 1e8)
    rows, ys = [], []
    for _ in range(50):
        Phi = regressor(rng.normal(size=3) * 9.81)
        y = Phi @ TRUTH.vector + NOISE * rng.standard_normal(6)
        rls.update(Phi, y)
        rows.append(Phi / NOISE[:, None])
        ys.append(y / NOISE)
    batch = np.linalg.lstsq(np.vstack(rows), np.concatenate(ys), rcond=None)[0]
    np.testing.assert_allclose(rls.theta, batch, rtol=1e-6, atol=1e-9)


def static_samples(poses, per_pose: int, noise: bool = True):
    sensor = sim_sensor(noise=noise, seed=2)
    compensator = ForceCompensator(WAM, TRUTH, gravity())
    for q in poses:
        q = np.array(q, dtype=float)
        g_s = compensator.gravity_in_sensor(q)
        for _ in range(per_pose):
            yield g_s, sensor.reading(sensor.true_wrench(q, ZERO, ZERO, None))


def test_calibration_recovers_payload_and_bias_within_the_targets():
    calibrator = PayloadCalibrator(NOISE, max_condition=100.0, max_normalized_residual=2.0)
    for g_s, reading in static_samples(CALIBRATION_POSES, 300):
        calibrator.add(g_s, reading)
    result = calibrator.result(min_samples=1000)
    c = result.calibration
    assert c.mass == pytest.approx(0.2, rel=0.01)
    np.testing.assert_allclose(c.mass_com, TRUTH.mass_com, atol=1e-4)
    np.testing.assert_array_less(np.abs(c.bias - TRUTH.bias), NOISE / 3)
    np.testing.assert_allclose(result.residual_rms, NOISE, rtol=0.1)
    assert 0.9 < result.normalized_residual < 1.1 and result.condition_number < 10
    assert 10 < result.convergence_samples(np.r_[0.002, [1e-4] * 3, NOISE]) < result.samples


@pytest.mark.parametrize(
    "poses, weakest",
    [
        ([CALIBRATION_POSES[1]], "m"),  # one orientation: mass and force bias inseparable
        (
            [(0.0, 0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (2.0, 0.0, 0.0, 0.0)],
            "m·CoM_z",
        ),  # J1 only: g_s fixed
    ],
)
def test_calibration_refuses_poses_that_do_not_excite_every_parameter(poses, weakest):
    calibrator = PayloadCalibrator(NOISE, max_condition=100.0, max_normalized_residual=2.0)
    for g_s, reading in static_samples(poses, 200):
        calibrator.add(g_s, reading)
    with pytest.raises(CalibrationError, match="do not excite all parameters") as err:
        calibrator.result(min_samples=100)
    assert weakest in str(err.value)


def test_calibration_refuses_readings_that_do_not_fit():
    calibrator = PayloadCalibrator(NOISE, max_condition=100.0, max_normalized_residual=2.0)
    for i, (g_s, reading) in enumerate(static_samples(CALIBRATION_POSES, 200)):
        contact = np.array([0.0, 0.0, 5.0 * (i % 3), 0.0, 0.0, 0.0])  # a probe touching
        calibrator.add(g_s, reading + contact)
    with pytest.raises(CalibrationError, match="do not fit"):
        calibrator.result(min_samples=100)
    with pytest.raises(CalibrationError, match="readings collected"):
        PayloadCalibrator(NOISE, 100.0, 2.0).result(min_samples=100)


def test_stillness():
    still = Stillness(window=5, max_speed=0.01, period=1e-3)
    q = np.zeros(4)
    assert not any(still.still(q) for _ in range(5))  # not enough history yet
    assert still.still(q)
    assert not still.still(q + 1e-3)  # 1 mrad in 5 ms is 0.2 rad/s


def test_calibration_file_round_trip_and_validation(tmp_path):
    calibrator = PayloadCalibrator(NOISE, 100.0, 2.0)
    for g_s, reading in static_samples(CALIBRATION_POSES, 50):
        calibrator.add(g_s, reading)
    result = calibrator.result(min_samples=100)
    path = tmp_path / "sub" / "jr3.yaml"
    calibration_file.save(path, result, "pawn")
    loaded = calibration_file.load(path, "pawn")
    np.testing.assert_allclose(loaded.vector, result.calibration.vector)
    with pytest.raises(InputError, match="dumbbell"):
        calibration_file.load(path, "dumbbell")
    for text, match in (
        ("mass: 0.2\n", "missing field"),
        ("mass: -1\nmass_com: [0, 0, 0]\nbias: [0, 0, 0, 0, 0, 0]\n", "mass"),
        ("mass: 0.2\nmass_com: [0, 0]\nbias: [0, 0, 0, 0, 0, 0]\n", "mass_com"),
        ("mass: 0.2\nmass_com: [0, 0, .nan]\nbias: [0, 0, 0, 0, 0, 0]\n", "mass_com"),
        ("[1, 2]\n", "not a mapping"),
        ("mass: [\n", "calibration file"),
    ):
        path.write_text(text)
        with pytest.raises(InputError, match=match):
            calibration_file.load(path, "pawn")
