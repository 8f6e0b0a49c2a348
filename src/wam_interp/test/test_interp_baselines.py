"""The benchmark baselines report world-frame rates consistent with their orientations."""

import numpy as np
from scipy.spatial.transform import Rotation

from wam_interp import so3
from wam_interp.baselines import RotationSplineBaseline, SlerpBaseline

ROTATIONS = Rotation.random(4, random_state=3).as_matrix()
TIMES = np.array([0.0, 0.7, 1.5, 2.0])
T_INNER = np.array([0.3, 1.1, 1.8])


def test_rotation_spline_world_rates():
    curve = RotationSplineBaseline(ROTATIONS, TIMES)
    h = 1e-6
    R = curve(T_INNER)
    w_fd = so3.vee((curve(T_INNER + h) - curve(T_INNER - h)) / (2 * h) @ np.swapaxes(R, 1, 2))
    np.testing.assert_allclose(curve(T_INNER, 1), w_fd, atol=1e-6)
    a_fd = (curve(T_INNER + h, 1) - curve(T_INNER - h, 1)) / (2 * h)
    np.testing.assert_allclose(curve(T_INNER, 2), a_fd, atol=1e-5)


def test_slerp_rates_and_jumps():
    curve = SlerpBaseline(ROTATIONS, TIMES)
    np.testing.assert_allclose(curve(TIMES), ROTATIONS, atol=1e-12)
    np.testing.assert_allclose(curve(0.4) @ curve(0.3).T, so3.exp(0.1 * curve(0.3, 1)), atol=1e-12)
    np.testing.assert_allclose(curve(T_INNER, 2), 0.0)
    assert curve.velocity_jumps().shape == (2,)
    assert np.all(curve.velocity_jumps() > 0.0)
