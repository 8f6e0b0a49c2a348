"""so3 exp/log, the two charts and the interpolators' argument errors."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from wam_interp import so3
from wam_interp.charts import GramSchmidtChart, get_chart
from wam_interp.interpolation import RollingInterpolator
from wam_interp.sphere import SphereInterpolator


def test_hat_vee():
    w, v = np.array([1.0, -2.0, 0.5]), np.array([0.3, 0.7, -1.1])
    np.testing.assert_allclose(so3.hat(w) @ v, np.cross(w, v), atol=1e-15)
    np.testing.assert_allclose(so3.vee(so3.hat(w)), w, atol=1e-15)


@pytest.mark.parametrize("angle", [0.0, 1e-12, 1e-7, 1e-3, 1.0, 2.0, 3.0, np.pi - 1e-5])
def test_log_inverts_exp(angle):
    axis = np.array([0.6, -0.48, 0.64])
    w = angle * axis
    np.testing.assert_allclose(so3.log(so3.exp(w)), w, rtol=1e-10, atol=1e-15)
    np.testing.assert_allclose(so3.exp(w), Rotation.from_rotvec(w).as_matrix(), atol=1e-15)


def test_log_rejects_rotation_by_pi():
    with pytest.raises(so3.OutsideDomainError, match="π"):
        so3.log(np.diag([-1.0, -1.0, 1.0]))
    with pytest.raises(so3.OutsideDomainError):  # any axis, not only those of Eq. 3.3.1
        so3.log(so3.exp(np.pi * np.array([0.0, 0.6, 0.8])))


def test_gram_schmidt_chart_round_trip_and_domain():
    chart = GramSchmidtChart()
    c = np.array([[0.3, -1.2, 2.0], [5.0, 0.1, -0.4]])
    Q = chart.inverse(c)
    assert so3.orthonormality_error(Q).max() < 1e-15
    np.testing.assert_allclose(chart.coordinates(Q), c, rtol=1e-12)
    with pytest.raises(so3.OutsideDomainError, match="Gram-Schmidt"):
        chart.coordinates(so3.exp([0.0, 0.0, 2.0]))  # R11 = cos 2 < 0


def test_unknown_chart():
    with pytest.raises(ValueError, match="unknown chart 'cayley'"):
        get_chart("cayley")


@pytest.mark.parametrize(
    ("rotations", "times", "w0", "match"),
    [
        ([np.eye(3)], [0.0], [0, 0, 0], "at least 2"),
        ([np.eye(3)] * 2, [0.0, 1.0, 2.0], [0, 0, 0], "3 times for 2"),
        ([np.eye(3)] * 2, [1.0, 1.0], [0, 0, 0], "strictly increasing"),
        ([np.eye(3)] * 2, [0.0, 1.0], [0, np.nan, 0], "initial_velocity: contains non-finite"),
        ([np.eye(3), 2 * np.eye(3)], [0.0, 1.0], [0, 0, 0], r"rotations\[1\]: not a rotation"),
        (
            [np.eye(3), so3.exp([0, 0, 3.0]), np.eye(3)],
            [0.0, 1.0, 2.0],
            [0, 0, 0],
            r"rotations\[1\]",
        ),
        ([np.eye(3), np.diag([1.0, -1, -1])], [0.0, 1.0], [0, 0, 0], "last keyframe"),
    ],
)
def test_interpolator_argument_errors(rotations, times, w0, match):
    with pytest.raises(ValueError, match=match):
        RollingInterpolator(rotations, times, w0, [0, 0, 0], chart="gram_schmidt")


def test_velocity_as_tangent_matrix_and_sample_range():
    R = [np.eye(3), so3.exp([0.0, 0.4, 0.0])]
    xi_n = so3.hat([1.0, 2.0, 3.0]) @ R[1]
    curve = RollingInterpolator(R, [2.0, 3.0], np.zeros((3, 3)), xi_n)
    np.testing.assert_allclose(curve(3.0, 1), [1.0, 2.0, 3.0], atol=1e-12)
    with pytest.raises(ValueError, match="tangent"):
        RollingInterpolator(R, [2.0, 3.0], np.eye(3), xi_n)
    with pytest.raises(ValueError, match="sample times"):
        curve(3.5)


def test_sphere_argument_errors():
    points = [[1.0, 0, 0], [0, 1.0, 0]]
    with pytest.raises(ValueError, match=r"points\[1\]: not on the sphere"):
        SphereInterpolator([[1.0, 0, 0], [0, 2.0, 0]], [0, 1], [0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="initial_velocity: not tangent"):
        SphereInterpolator(points, [0, 1], [1.0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="antipodal"):
        SphereInterpolator([[1.0, 0, 0], [-1.0, 0, 0]], [0, 1], [0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="radius"):
        SphereInterpolator(points, [0, 1], [0, 0, 0], [0, 0, 0], radius=-1.0)
