"""Property-based checks of A3.1 (both charts) and of the S² version on random data."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from wam_interp import so3
from wam_interp.charts import get_chart, push_forward
from wam_interp.interpolation import RollingInterpolator
from wam_interp.sphere import SphereInterpolator

SEEDS = st.integers(min_value=0, max_value=2**32 - 1)
PROPERTY = settings(derandomize=True, database=None, max_examples=25, deadline=None)
# Largest keyframe offset from R₀: keeps rolled keyframes inside each chart's domain
# (below π for φ; below π/2, inside 𝒬 of Eq. 3.3.3, for φ_GS).
MAX_OFFSET = {"exp": 1.2, "gram_schmidt": 0.7}


def random_problem(seed: int, chart: str):
    rng = np.random.default_rng(seed)
    count = int(rng.integers(2, 7))
    R0 = Rotation.random(random_state=rng).as_matrix()
    offsets = rng.normal(size=(count, 3))
    offsets *= (
        MAX_OFFSET[chart] * rng.uniform(0, 1, (count, 1)) / np.linalg.norm(offsets, axis=1)[:, None]
    )
    offsets[0] = 0.0
    rotations = so3.exp(offsets) @ R0
    times = rng.uniform(-5, 5) + np.concatenate(
        [[0.0], np.cumsum(rng.uniform(0.2, 2.0, count - 1))]
    )
    w0, wn = 3.0 * rng.normal(size=(2, 3))
    return RollingInterpolator(rotations, times, w0, wn, chart=chart), rotations, times, w0, wn


def inner_times(times: np.ndarray, per_interval: int = 7) -> np.ndarray:
    s = np.linspace(0.05, 0.95, per_interval)
    return (times[:-1, None] + np.diff(times)[:, None] * s).ravel()


def check_rolling_interpolator(seed: int, chart: str) -> None:
    curve, rotations, times, w0, wn = random_problem(seed, chart)
    np.testing.assert_allclose(curve(times), rotations, atol=1e-9)
    xi = curve.tangent(times[[0, -1]])
    np.testing.assert_allclose(xi[0], so3.hat(w0) @ rotations[0], atol=1e-9)
    np.testing.assert_allclose(xi[1], so3.hat(wn) @ rotations[-1], atol=1e-9)

    dense = np.linspace(times[0], times[-1], 2001)
    R = curve(dense)
    assert so3.orthonormality_error(R).max() < 1e-12
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)

    eps = 1e-9 * max(1.0, abs(times[-1]))
    for order in (1, 2):
        left, right = curve(times[1:-1] - eps, order), curve(times[1:-1] + eps, order)
        scale = max(1.0, np.abs(curve(dense, order)).max())
        assert np.abs(left - right).max(initial=0.0) < 1e-6 * scale, (
            f"order {order} jumps at a knot"
        )


def check_rates_match_finite_differences(seed: int, chart: str) -> None:
    """The analytic ω, ω̇ agree with central differences of γ and ω (inside intervals)."""
    curve, *_, times, _, _ = random_problem(seed, chart)
    t, h = inner_times(times), 1e-5
    R, w, w_dot = curve.evaluate(t)
    w_fd = so3.vee((curve(t + h) - curve(t - h)) / (2 * h) @ np.swapaxes(R, -1, -2))
    w_dot_fd = (curve(t + h, 1) - curve(t - h, 1)) / (2 * h)
    np.testing.assert_allclose(w, w_fd, atol=1e-6 * max(1.0, np.abs(w).max()))
    np.testing.assert_allclose(w_dot, w_dot_fd, atol=1e-5 * max(1.0, np.abs(w_dot).max()))


def check_closed_form_is_step_7(seed: int, chart: str) -> None:
    """γ(t) = r(τ)⁻¹∘(φ⁻¹(β(t) − α_dev(τ) + R₀) + α_dev(τ) − R₀), evaluated literally."""
    curve, *_, times, _, _ = random_problem(seed, chart)
    R0, rolling = curve.R0, curve.rolling
    for t in inner_times(times, 3):
        tau = t - times[0]
        beta = R0 + R0 @ so3.hat(curve.spline(t))
        shift = rolling.development(tau) - R0
        inner = push_forward(get_chart(chart), R0, beta - shift) + shift
        np.testing.assert_allclose(curve(t), rolling.act_inverse(tau, inner), atol=1e-12)


@PROPERTY
@given(SEEDS, st.sampled_from(["exp", "gram_schmidt"]))
def test_interpolates_and_meets_end_velocities(seed, chart):
    check_rolling_interpolator(seed, chart)


@PROPERTY
@given(SEEDS, st.sampled_from(["exp", "gram_schmidt"]))
def test_analytic_rates(seed, chart):
    check_rates_match_finite_differences(seed, chart)


@settings(derandomize=True, database=None, max_examples=10, deadline=None)
@given(SEEDS, st.sampled_from(["exp", "gram_schmidt"]))
def test_factored_evaluation_equals_step_7(seed, chart):
    check_closed_form_is_step_7(seed, chart)


def random_sphere_problem(seed: int):
    rng = np.random.default_rng(seed)
    count = int(rng.integers(2, 7))
    center, radius = rng.normal(size=3), rng.uniform(0.1, 3.0)
    u0 = rng.normal(size=3)
    u0 /= np.linalg.norm(u0)
    # Rotating u₀ by less than 1.4 rad keeps every rolled point well inside the chart.
    offsets = rng.normal(size=(count, 3))
    offsets *= 1.4 * rng.uniform(0, 1, (count, 1)) / np.linalg.norm(offsets, axis=1)[:, None]
    u = np.einsum("kij,j->ki", so3.exp(offsets), u0)
    points = center + radius * u
    times = rng.uniform(-5, 5) + np.concatenate(
        [[0.0], np.cumsum(rng.uniform(0.2, 2.0, count - 1))]
    )
    v0 = radius * np.cross(u[0], rng.normal(size=3))
    vn = radius * np.cross(u[-1], rng.normal(size=3))
    curve = SphereInterpolator(points, times, v0, vn, center=center, radius=radius)
    return curve, points, times, v0, vn, center, radius


@PROPERTY
@given(SEEDS)
def test_sphere_interpolator(seed):
    curve, points, times, v0, vn, center, radius = random_sphere_problem(seed)
    np.testing.assert_allclose(curve(times), points, atol=1e-9 * radius)
    ends = curve(times[[0, -1]], 1)
    np.testing.assert_allclose(ends, [v0, vn], atol=1e-9 * max(1.0, np.abs(ends).max()))
    dense = np.linspace(times[0], times[-1], 2001)
    p, v, a = curve.evaluate(dense)
    assert np.abs(np.linalg.norm(p - center, axis=1) - radius).max() < 1e-12 * max(1.0, radius)
    normal = (p - center) / radius
    assert np.abs(np.einsum("ij,ij->i", v, normal)).max() < 1e-12 * max(1.0, np.abs(v).max())
    t, h = inner_times(times), 1e-5
    np.testing.assert_allclose(
        curve(t, 1), (curve(t + h) - curve(t - h)) / (2 * h), atol=1e-6 * max(1.0, np.abs(v).max())
    )
    np.testing.assert_allclose(
        curve(t, 2),
        (curve(t + h, 1) - curve(t - h, 1)) / (2 * h),
        atol=1e-5 * max(1.0, np.abs(a).max()),
    )
    eps = 1e-9 * max(1.0, abs(times[-1]))
    jump = np.abs(curve(times[1:-1] + eps, 2) - curve(times[1:-1] - eps, 2)).max(initial=0.0)
    assert jump < 1e-6 * max(1.0, np.abs(a).max())
