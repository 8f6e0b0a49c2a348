"""The default pose set and the pose_sequence control law, without ROS."""

from __future__ import annotations

import numpy as np
import pytest

from wam_description import names
from wam_description.model import shared_model
from wam_description.rejections import InputError
from wam_description.transmission import wam_transmission
from wam_drivers.poses import (
    CALIBRATION_POSES,
    GravityCompensatedPD,
    PoseSequence,
    minimum_jerk,
    parse_poses,
)

WAM = shared_model("pawn")
TR = wam_transmission()


def test_calibration_poses_are_inside_the_limits_and_above_the_floor():
    for pose in CALIBRATION_POSES:
        q = np.array(pose)
        assert WAM.within_limits(q, 0.1)
        assert WAM.frame_position(q, names.TIP_FRAME)[2] > -0.25


def test_calibration_poses_turn_gravity_through_all_sensor_axes():
    """Gravity in sensor axes, E^T g: both signs on x, y and z, and the directions span 3-D,
    so the gravity-wrench regressor [m Eᵀg; c × m Eᵀg] with six biases has full rank."""
    g = np.array([0.0, 0.0, -1.0])
    directions = np.array(
        [WAM.frame_rotation(np.array(q), names.SENSOR_FRAME).T @ g for q in CALIBRATION_POSES]
    )
    assert np.all(directions.max(axis=0) > 0.4) and np.all(directions.min(axis=0) < -0.4)
    assert np.linalg.matrix_rank(directions[1:] - directions[0], tol=0.1) == 3
    rows = []
    for d in directions:
        skew = np.array([[0, -d[2], d[1]], [d[2], 0, -d[0]], [-d[1], d[0], 0]])
        rows.append(np.hstack([d[:, None], np.zeros((3, 3)), np.eye(3), np.zeros((3, 3))]))
        rows.append(np.hstack([np.zeros((3, 1)), -skew, np.zeros((3, 3)), np.eye(3)]))
    singular = np.linalg.svd(np.vstack(rows), compute_uv=False)
    assert singular[-1] > 0.2 and singular[0] / singular[-1] < 20


def test_sequence_is_smooth_and_rests_at_each_pose():
    start = np.array(CALIBRATION_POSES[0]) + 0.1
    seq = PoseSequence(WAM, start, CALIBRATION_POSES, 2.0, 1.0)
    assert seq.duration == pytest.approx(24.0)
    t = np.arange(0.0, seq.duration, 1e-3)
    q = np.array([seq.reference(s)[0] for s in t])
    v = np.array([seq.reference(s)[1] for s in t])
    np.testing.assert_allclose(np.gradient(q, t, axis=0)[1:-1], v[1:-1], atol=2e-3)
    np.testing.assert_allclose(q[0], start)
    for i, pose in enumerate(CALIBRATION_POSES):
        q_d, v_d = seq.reference(i * 3.0 + 2.5)  # in the dwell
        np.testing.assert_allclose(q_d, pose, atol=1e-12)
        assert not v_d.any()
    assert minimum_jerk(0.5) == (0.5, 1.875)


def test_pd_holds_a_pose_against_gravity_and_limits_to_the_cables():
    pd = GravityCompensatedPD(WAM, TR)
    q = np.array(CALIBRATION_POSES[4])
    np.testing.assert_allclose(pd.torques(0.0, q, q, np.zeros(4)), WAM.gravity_torque(q))
    tau = pd.torques(1e-3, q, q + 1.0, np.zeros(4))  # far from the target: saturates
    assert np.all(np.abs(TR.motor_torques(tau)) <= TR.motor_torque_limit + 1e-12)


def test_bad_poses_are_refused():
    assert parse_poses("0 0 0 0; 0.1, 0.2, 0.3, 0.4;") == ((0, 0, 0, 0), (0.1, 0.2, 0.3, 0.4))
    for text, reason in (
        ("", "no poses"),
        ("0 0 0", "not 4"),
        ("0 0 nan 0", "finite"),
        ("a b c d", "not 4"),
    ):
        with pytest.raises(InputError, match=reason):
            parse_poses(text)
    with pytest.raises(InputError, match="inside the limits"):
        PoseSequence(WAM, np.zeros(4), [(0.0, 2.5, 0.0, 0.0)], 1.0, 1.0)
    with pytest.raises(InputError, match="move time"):
        PoseSequence(WAM, np.zeros(4), CALIBRATION_POSES, 0.0, 1.0)
