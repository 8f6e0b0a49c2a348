"""Example 3.4 (Galileo satellite): the unwrapped data of Eqs. 3.4.7–3.4.9 and the misprints."""

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from wam_interp import so3
from wam_interp.interpolation import RollingInterpolator
from wam_interp.rolling import RollingMap

S2 = np.sqrt(2) / 2
R0 = np.eye(3)
R1 = np.array([[S2, 0, S2], [0, 1, 0], [-S2, 0, S2]])  # Eq. 3.4.2
RN = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])  # Eq. 3.4.1
W0, WN = np.array([5.0, 0, 0]), np.array([0.0, 0, 5])
P = np.pi / 2

R_N = np.array([[1, -P, 0], [P, 1, 0], [0, 0, 1]])
ETA_0 = np.array([[1.0, 0, 0], [0, 1, -5], [0, 5, 1]])
ETA_N = np.array([[1, -5 - P, 0], [5 + P, 1, 0], [0, 0, 1]])
PRINTED = {  # Eqs. 3.4.7–3.4.9: r_1 for each chart (r_0, r_n, η_0, η_n are shared)
    "exp": np.array([[1.0, -0.0416, 0.8051], [0.0416, 1.0, 0.0], [-0.8051, 0.0, 1.0]]),
    "gram_schmidt": np.array(
        [[1.0, 0.5350, 1.4292], [-0.5350, 1.0, 0.8372], [-1.4292, -0.8372, 1.0]]
    ),
}


def galileo(chart: str) -> RollingInterpolator:
    return RollingInterpolator([R0, R1, RN], [0.0, 0.5, 1.0], W0, WN, chart=chart)


@pytest.mark.parametrize("chart", ["exp", "gram_schmidt"])
def test_unwrapped_data_match_eqs_3_4_7_to_3_4_9(chart):
    curve = galileo(chart)
    r0, r1, rn = curve.unwrapped_keyframes
    np.testing.assert_allclose(r0, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(r1, PRINTED[chart], atol=5e-5)
    np.testing.assert_allclose(rn, R_N, atol=5e-5)
    np.testing.assert_allclose(curve.eta_initial, ETA_0, atol=1e-15)
    np.testing.assert_allclose(curve.eta_final, ETA_N, atol=5e-5)


def test_exp_r1_in_closed_form():
    """r_1 = I + log(U R_1 Vᵀ) + Ω/2 with U = Vᵀ = R_z(−π/8): the print's 0.0 is exact."""
    z = so3.exp([0, 0, -np.pi / 8])
    expected = np.eye(3) + so3.hat(so3.log(z @ R1 @ z)) + so3.hat([0, 0, np.pi / 4])
    np.testing.assert_allclose(galileo("exp").unwrapped_keyframes[1], expected, atol=1e-15)
    assert galileo("exp").unwrapped_keyframes[1][1, 2] == pytest.approx(0.0, abs=1e-15)


@pytest.mark.parametrize("chart", ["exp", "gram_schmidt"])
def test_boundary_conditions_and_keyframes(chart):
    curve = galileo(chart)
    R, w, _ = curve.evaluate(np.array([0.0, 0.5, 1.0]))
    np.testing.assert_allclose(R, [R0, R1, RN], atol=1e-14)
    np.testing.assert_allclose(w[0], W0, atol=1e-12)
    np.testing.assert_allclose(w[-1], WN, atol=1e-12)


def test_eq_3_4_5_is_a_misprint():
    """U = e^{−tΩ}, V = e^{tΩ} (Eq. 3.4.5) do not roll α onto α_dev (Eq. 3.4.6); Eq. 3.3.21 does."""
    rolling = RollingMap(R0, RN, 1.0)
    Omega = so3.hat(rolling.omega)
    np.testing.assert_allclose(Omega, [[0, -P, 0], [P, 0, 0], [0, 0, 0]], atol=1e-15)  # Eq. 3.4.4
    t = 0.3
    alpha = so3.exp(t * rolling.omega)
    np.testing.assert_allclose(rolling.act(t, alpha), np.eye(3) + t * Omega, atol=1e-15)
    printed = so3.exp(-t * rolling.omega) @ alpha @ so3.exp(t * rolling.omega).T + t * Omega
    assert np.linalg.norm(printed - (np.eye(3) + t * Omega)) > 0.3


def _printed_style_spline(curve: RollingInterpolator) -> CubicSpline:
    """The spline of Eqs. 3.4.10–3.4.11: clamped to the skew part of ηₙ itself."""
    coords = so3.vee(curve.unwrapped_keyframes)
    return CubicSpline([0, 0.5, 1], coords, bc_type=((1, W0), (1, so3.vee(curve.eta_final))))


@pytest.mark.parametrize(
    ("chart", "printed_beta1_cubic"),
    [("exp", [15.0, -12.8810, 2.1881]), ("gram_schmidt", [28.3950, -22.8667, 11.4136])],
)
def test_printed_beta_uses_eta_n_as_derivative(chart, printed_beta1_cubic):
    """The printed β coefficients are reproduced only with β̇(T) = 5 + π/2 about z.

    The t³ coefficient of β₁ (Eq. 3.4.10: (x, y, z) = (15, −12.8810, 2.1881); Eq. 3.4.11:
    (28.3950, −22.8667, 11.4136)) comes out of a clamped spline with end slope vee(ηₙ).
    The correct end slope ηₙ − rₙ (5 about z, see interpolation.py) changes z to 3.7589 and
    12.9844, and the printed curve would end with ω = 5 + π/2 ≈ 6.5708 about z, not ωₙ.
    """
    curve = galileo(chart)
    np.testing.assert_allclose(_printed_style_spline(curve).c[0, 0], printed_beta1_cubic, atol=5e-5)
    correct_z = {"exp": 3.7589, "gram_schmidt": 12.9844}[chart]
    assert curve.spline.c[0, 0, 2] == pytest.approx(correct_z, abs=5e-5)
    end_slope = curve.spline(1.0, 1)
    np.testing.assert_allclose(end_slope, [0, 0, 5], atol=1e-12)


def test_printed_beta_misses_final_velocity():
    curve = galileo("exp")
    curve.spline = _printed_style_spline(curve)
    np.testing.assert_allclose(curve(1.0, 1), [0, 0, 5 + P], atol=1e-12)
