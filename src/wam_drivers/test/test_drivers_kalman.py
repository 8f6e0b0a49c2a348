"""Velocity estimators (thesis appendix C.2): discretization, gain, consistency with the model."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import expm

from wam_description.rejections import InputError
from wam_description.transmission import wam_transmission
from wam_drivers.kalman import (
    ORDERS,
    KinematicKalman,
    chain_discretization,
    quantization_variance,
    steady_state_gain,
    thesis_variance,
)
from wam_drivers.polynomial_fit import PolynomialFit, end_point_weights
from wam_drivers.stamps import DuplicateStampError, StampOrder
from wam_drivers.velocity_estimation import EstimatorSettings, JointVelocityEstimator

T = 1e-3
QUANTUM = 2 * math.pi / 4096
R = QUANTUM**2 / 12


def integrator_chain(order: int) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of ``order`` integrators, the last driven by the white noise (Eq. C.2.1)."""
    A = np.diag(np.ones(order - 1), 1)
    B = np.zeros((order, 1))
    B[-1, 0] = 1.0
    return A, B


def discretize(A, B, intensity: float, period: float) -> tuple[np.ndarray, np.ndarray]:
    """Reference: ``F = exp(A T)`` and ``Q_d`` by Van Loan (1978), ``exp([[−A, B Bᵀ], [0, Aᵀ]]
    T) = [[·, F⁻¹ Q_d/Q], [0, Fᵀ]]``, for any linear model (here: the integrator chain)."""
    n = A.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A
    M[:n, n:] = B @ B.T
    M[n:, n:] = A.T
    E = expm(M * period)
    F = expm(A * period)
    Qd = intensity * (F @ E[:n, n:])
    return F, 0.5 * (Qd + Qd.T)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(order=st.sampled_from(ORDERS), period=st.floats(1e-5, 1e-1))
def test_closed_form_discretization_equals_van_loan(order, period):
    F, Q = chain_discretization(order, period)
    F_ref, Q_ref = discretize(*integrator_chain(order), 1.0, period)
    np.testing.assert_allclose(F, F_ref, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(Q, Q_ref, rtol=1e-8, atol=1e-30)


def test_discretization_of_eq_c21_is_exact():
    F, Qd = discretize(*integrator_chain(2), 7.0, T)
    np.testing.assert_allclose(F, [[1, T], [0, 1]], atol=1e-15)
    np.testing.assert_allclose(Qd, 7.0 * np.array([[T**3 / 3, T**2 / 2], [T**2 / 2, T]]), rtol=1e-9)


def test_constant_acceleration_discretization():
    F, Qd = discretize(*integrator_chain(3), 3.0, T)
    np.testing.assert_allclose(F, [[1, T, T**2 / 2], [0, 1, T], [0, 0, 1]], atol=1e-15)
    expected = [
        [T**5 / 20, T**4 / 8, T**3 / 6],
        [T**4 / 8, T**3 / 3, T**2 / 2],
        [T**3 / 6, T**2 / 2, T],
    ]
    np.testing.assert_allclose(Qd, 3.0 * np.array(expected), rtol=1e-8)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    order=st.sampled_from([2, 3]),
    period=st.floats(1e-4, 1e-2),
    intensity=st.floats(1e-2, 1e8),
)
def test_discretization_composes_over_two_periods(order, period, intensity):
    """Two steps of T are one step of 2T: F₂ = F², Q₂ = F Q F^T + Q (property of the model)."""
    A, B = integrator_chain(order)
    F, Qd = discretize(A, B, intensity, period)
    F2, Q2 = discretize(A, B, intensity, 2 * period)
    np.testing.assert_allclose(F2, F @ F, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(Q2, F @ Qd @ F.T + Qd, rtol=1e-7, atol=1e-30)
    assert np.all(np.linalg.eigvalsh(Qd) > -1e-12 * np.abs(Qd).max())


def test_filter_gain_converges_to_the_riccati_gain():
    kf = KinematicKalman(2, [1e4, 1e3], R, T)
    for k in range(3000):
        kf.step(np.array([0.01, -0.02]) * k)
    gain = kf.gain
    for channel, intensity in enumerate((1e4, 1e3)):
        expected = steady_state_gain(2, intensity, R, T)
        np.testing.assert_allclose(
            gain[2 * channel : 2 * channel + 2, channel], expected, rtol=1e-6
        )
    # a real filter, not finite differencing (k = [1, 1/T]): the measurement is not trusted fully
    assert gain[0, 0] < 0.98 and gain[2, 1] < 0.9 and gain[3, 1] * T < 0.8


def test_printed_equations_taken_literally_degenerate_to_finite_differences():
    """C.2.4 with [0, 1]^T and C.2.7's B_d = T Q [0, 1]^T [1, 0]: k -> [1, 1/T]."""
    F = np.array([[1.0, T], [0.0, 1.0]])
    Bd = T * 1e4 * np.array([[0.0, 0.0], [1.0, 0.0]])
    H = np.array([[1.0, 0.0]])
    P = np.eye(2)
    for _ in range(3000):
        P = F @ P @ F.T + Bd
        k = P @ np.array([[0.0], [1.0]]) / (P[0, 1] + R)
        P = (np.eye(2) - k @ H) @ P @ (np.eye(2) - k @ H).T + R * k @ k.T
    np.testing.assert_allclose(k[:, 0] * [1.0, T], [1.0, 1.0], rtol=1e-3)
    ours = steady_state_gain(2, 1e4, R, T)
    assert ours[0] < 0.98


@pytest.mark.parametrize("order", [2, 3])
def test_errors_match_the_filters_covariance_on_its_own_model(order):
    """Simulate the model (Eqs. C.2.1-C.2.2 exactly discretized, uniform quantization error):
    the estimation errors' covariance equals the filter's P and the errors are unbiased."""
    rng = np.random.default_rng(1)
    intensity = 1e4 if order == 2 else 1e6
    A, B = integrator_chain(order)
    F, Qd = discretize(A, B, intensity, T)
    L = np.linalg.cholesky(Qd + 1e-30 * np.eye(order))
    channels, steps = 12, 4000
    kf = KinematicKalman(order, [intensity] * channels, R, T)
    x = np.zeros((channels, order))
    errors = []
    for k in range(steps):
        x = x @ F.T + rng.standard_normal((channels, order)) @ L.T
        z = x[:, 0] + rng.uniform(-QUANTUM / 2, QUANTUM / 2, channels)
        position, velocity = kf.step(z)
        if k > 500:
            errors.append(np.column_stack([position - x[:, 0], velocity - x[:, 1]]))
    e = np.concatenate(errors)
    empirical = np.cov(e.T)
    P = kf.filter.P[:2, :2]
    np.testing.assert_allclose(np.diag(empirical), np.diag(P), rtol=0.1)
    assert np.all(np.abs(e.mean(axis=0)) < 0.1 * np.sqrt(np.diag(P)))


def test_constant_acceleration_model_tracks_acceleration_without_lag():
    kf = KinematicKalman(3, [1e5], R, T)
    for k in range(2000):
        t = k * T
        _, v = kf.step(np.array([0.5 * 40.0 * t**2]))
    assert abs(v[0] - 40.0 * (1999 * T)) < 1e-6


def test_measurement_noise_choices():
    assert quantization_variance(QUANTUM) == pytest.approx(QUANTUM**2 / 12)
    assert thesis_variance(QUANTUM) == pytest.approx(4 * quantization_variance(QUANTUM))
    # steady state depends on Q/R only: R x4 is Q /4
    np.testing.assert_allclose(
        steady_state_gain(2, 1e4, thesis_variance(QUANTUM), T),
        steady_state_gain(2, 2.5e3, quantization_variance(QUANTUM), T),
        rtol=1e-8,
    )


def test_rediscretizes_at_the_actual_period():
    kf = KinematicKalman(2, [1e3], R, T)
    kf.step(np.zeros(1))
    kf.step(np.array([0.002]), period=2e-3)
    np.testing.assert_allclose(kf.filter.F, [[1, 2e-3], [0, 1]])
    np.testing.assert_allclose(kf.filter.Q, discretize(*integrator_chain(2), 1e3, 2e-3)[1])


def test_rounding_of_stamp_differences_does_not_rediscretize():
    """Periods from float stamps (k+1)T − kT differ from T by ~1e-16 s: one discretization."""
    kf = KinematicKalman(3, [1e5] * 4, R, T)
    kf.step(np.zeros(4))
    F = kf.filter.F.copy()
    kf.step(np.full(4, 1e-4), period=(1235 * T) - (1234 * T))
    assert kf.period == T
    np.testing.assert_array_equal(kf.filter.F, F)
    kf.step(np.full(4, 2e-4), period=T + 1e-6)
    assert kf.period == T + 1e-6


def quantized_motion(rng: np.random.Generator, periods: np.ndarray) -> tuple[np.ndarray, ...]:
    """Seeded random sinusoids per channel sampled after ``periods``: (the angles quantized
    to their count centres, the true velocities)."""
    t = np.cumsum(periods)
    frequency, phase = rng.uniform(0.2, 3.0, 4), rng.uniform(0.0, 6.0, 4)
    amplitude = rng.uniform(0.5, 3.0, 4)
    arg = 2 * np.pi * np.outer(t, frequency) + phase
    angles = (np.floor(amplitude * np.sin(arg) / QUANTUM) + 0.5) * QUANTUM
    return angles, amplitude * 2 * np.pi * frequency * np.cos(arg)


@pytest.mark.parametrize("order", ORDERS)
def test_the_converged_gain_gives_the_full_recursions_estimates(order, monkeypatch):
    """Seeded random quantized motions at a constant period: the filter that freezes its
    gain once the covariance converged gives the estimates of one that never does, to 1e-9
    of their range, and the frozen gain is the Riccati equation's steady-state gain."""
    rng = np.random.default_rng(order)
    intensity = [1e3, 1e4, 1e5, 1e6] if order == 3 else [1e1, 1e2, 1e3, 1e4]
    frozen = KinematicKalman(order, intensity, R, T)
    full = KinematicKalman(order, intensity, R, T, steady_state=False)
    frozen_steps = 0
    for k, m in enumerate(quantized_motion(rng, np.full(3000, T))[0]):
        x1, v1 = frozen.step(m, T)
        frozen_steps += frozen.converged_gain is not None
        x2, v2 = full.step(m, T)
        np.testing.assert_allclose(x1, x2, rtol=0, atol=1e-9 * 3.0)
        np.testing.assert_allclose(v1, v2, rtol=0, atol=1e-9 * 30.0, err_msg=f"sample {k}")
    assert frozen_steps > 3000 / 10  # the frozen gain was used (low Q: slow to converge)
    steady = np.array([steady_state_gain(order, q, R, T) for q in intensity])
    gain = frozen.converged_gain.reshape(4, order, 4)
    np.testing.assert_allclose(np.einsum("iji->ij", gain), steady, rtol=1e-9)


@pytest.mark.parametrize(
    ("order", "intensity", "lost"),
    [(2, 1e3, 0.02), (2, 1e3, 0.1), (3, 1e5, 0.02), (3, 1e5, 0.1)],
)
def test_after_lost_samples_the_steady_state_returns(order, intensity, lost, monkeypatch):
    """Seeded random motions with a fraction ``lost`` of the samples lost (gaps of 2 or 3
    periods): after each gap the filter runs two exact steps (the gap's and the next) and
    takes the steady state again (the never-frozen recursion takes ~90 steps for the default
    filter); its velocity errors against the truth are those of the never-frozen filter:
    RMS within 1 %, the largest within 2 %."""
    rng = np.random.default_rng(round(lost * 1000) + order)
    periods = np.where(rng.random(20000) < lost, rng.integers(2, 4, 20000) * T, T)
    angles, velocities = quantized_motion(rng, periods)
    steady = KinematicKalman(order, [intensity] * 4, R, T)
    exact = KinematicKalman(order, [intensity] * 4, R, T, steady_state=False)
    steady_errors, exact_errors, full_steps = [], [], 0
    for k, (period, m, v) in enumerate(zip(periods, angles, velocities, strict=True)):
        frozen = steady.converged_gain is not None
        steady_errors.append(steady.step(m, period)[1] - v)
        full_steps += k > 500 and (not frozen or steady.converged_gain is None)
        exact_errors.append(exact.step(m, period)[1] - v)
    gaps = np.sum(periods[500:] > 1.5 * T)
    assert gaps > 300
    assert full_steps <= 2 * gaps
    e_steady, e_exact = np.array(steady_errors[500:]), np.array(exact_errors[500:])
    rms_exact = np.sqrt(np.mean(e_exact**2))
    assert np.sqrt(np.mean(e_steady**2)) == pytest.approx(rms_exact, rel=0.01)
    assert np.abs(e_steady).max() <= 1.02 * np.abs(e_exact).max()


def test_a_period_change_thaws_the_gain():
    """A gap thaws the gain for the recursion; a lasting new period converges to its own
    steady state."""
    kf = KinematicKalman(2, [1e3], R, T)
    for _ in range(100):
        kf.step(np.zeros(1), T)
    assert kf.converged_gain is not None
    kf.step(np.zeros(1), 2 * T)
    assert kf.converged_gain is None
    for _ in range(200):
        kf.step(np.zeros(1), 2 * T)
    np.testing.assert_allclose(
        kf.converged_gain[:, 0], steady_state_gain(2, 1e3, R, 2 * T), rtol=1e-9
    )


def test_block_diagonal_model_of_four_channels():
    """The stacked filter is four independent channels: F and Q are block diagonal with each
    channel's intensity, every other entry zero."""
    intensity = np.array([1.0, 2.0, 3.0, 4.0]) * 1e5
    kf = KinematicKalman(3, intensity, R, T)
    F1, Q1 = chain_discretization(3, T)
    expected_F = np.kron(np.eye(4), F1)
    expected_Q = np.kron(np.diag(intensity), Q1)
    np.testing.assert_array_equal(kf.filter.F, expected_F)
    np.testing.assert_allclose(kf.filter.Q, expected_Q, rtol=1e-15)


@settings(max_examples=30, deadline=None, derandomize=True)
@given(
    window=st.integers(3, 40),
    degree=st.integers(1, 2),
    coeffs=st.lists(st.floats(-5, 5), min_size=3, max_size=3),
)
def test_polynomial_fit_is_exact_on_polynomials_of_its_degree(window, degree, coeffs):
    c0, c1, c2 = coeffs
    if degree == 1:
        c2 = 0.0
    fit = PolynomialFit(window, degree, T, 1)
    for k in range(window + 5):
        t = k * T
        x, v = fit.step(np.array([c0 + c1 * t + c2 * t**2]))
    assert v[0] == pytest.approx(c1 + 2 * c2 * t, abs=1e-6)
    assert x[0] == pytest.approx(c0 + c1 * t + c2 * t**2, abs=1e-9)


def test_polynomial_fit_rejects_a_window_too_short():
    with pytest.raises(ValueError):
        end_point_weights(2, 2, T)


@pytest.mark.parametrize("estimator", ["kalman_cv", "kalman_ca", "polynomial_fit"])
def test_joint_estimator_on_quantized_motion(estimator):
    """Quantized joint ramps (J2/J3 through the differential): the velocity is unbiased and
    less noisy than finite differences of the same measurements."""
    tr = wam_transmission()
    intensity = (1e2,) * 4 if estimator == "kalman_cv" else (1e5,) * 4
    est = JointVelocityEstimator(tr, EstimatorSettings(estimator, intensity))
    velocity = np.array([0.3, -0.2, 0.5, 1.0])
    t = np.arange(2000) * T
    q = np.array([0.1, 0.9, 0.2, 1.5]) + velocity * t[:, None]
    counts = np.floor(tr.motor_positions(q) / tr.radians_per_count)
    z = tr.joint_positions_from_counts(counts)
    estimates = np.array([est.step(z[k], T)[1] for k in range(len(t))])[1000:]
    fd = np.diff(z, axis=0)[999:] / T
    np.testing.assert_allclose(estimates.mean(axis=0), velocity, atol=2e-3)
    rms = np.sqrt(np.mean((estimates - velocity) ** 2, axis=0))
    rms_fd = np.sqrt(np.mean((fd - velocity) ** 2, axis=0))
    assert np.all(rms < 0.7 * rms_fd)


def test_stamp_order():
    order = StampOrder(max_gap=0.01)
    assert order.check("s", 1.0) == math.inf  # first sample
    assert order.check("s", 1.001) == pytest.approx(0.001)
    with pytest.raises(DuplicateStampError):
        order.check("s", 1.001)
    for bad in (1.0005, math.nan, math.inf):
        with pytest.raises(InputError, match=r"stale|finite"):
            order.check("s", bad)
    assert order.check("s", 2.0) == math.inf  # gap: restart
    assert order.newest == 2.0


def counting_full_steps(kf: KinematicKalman, monkeypatch) -> list:
    """The calls of ``kf``'s filterpy step, counted."""
    calls, step = [], kf._full_step
    monkeypatch.setattr(kf, "_full_step", lambda m: (calls.append(1), step(m)))
    return calls


@pytest.mark.parametrize("order", ORDERS)
def test_off_nominal_steps_are_filterpys_exact_steps(order, monkeypatch):
    """Seeded random quantized motions with 5 % of the samples lost (isolated gaps of 2–4
    periods): the gap steps by cached gains give the estimates of filterpy's exact steps
    over each gap (the general path) to 1e-9 of their range, and cost no filterpy step."""
    rng = np.random.default_rng(40 + order)
    intensity = [1e5] * 4 if order == 3 else [1e3] * 4
    lost = rng.random(6000) < 0.05
    lost[1:] &= ~lost[:-1]  # no two in a row
    periods = np.where(lost, rng.integers(2, 5, 6000) * T, T)
    angles, _ = quantized_motion(rng, periods)
    cached, general = (
        KinematicKalman(order, intensity, R, T),
        KinematicKalman(order, intensity, R, T),
    )
    monkeypatch.setattr(general, "_off_nominal_step", lambda positions, period: False)
    full_steps = counting_full_steps(cached, monkeypatch)
    for k, (period, m) in enumerate(zip(periods, angles, strict=True)):
        before = len(full_steps)
        x1, v1 = cached.step(m, period)
        x2, v2 = general.step(m, period)
        np.testing.assert_allclose(x1, x2, rtol=0, atol=1e-9 * 3.0, err_msg=f"sample {k}")
        np.testing.assert_allclose(v1, v2, rtol=0, atol=1e-9 * 30.0, err_msg=f"sample {k}")
        if k > 1000:
            assert len(full_steps) == before  # converged: no filterpy step, gaps included
    assert np.sum(periods[1000:] > 1.5 * T) > 200


@pytest.mark.parametrize("order", ORDERS)
def test_half_rate_runs_take_their_steady_state_without_filterpy(order, monkeypatch):
    """The loop at half rate for a while (every other sample lost, then back): the filter
    takes the half rate's steady state at once and the exact step back from it, with no
    filterpy step, and its velocity errors against the truth stay those of the never-frozen
    recursion (RMS within 2 %, the largest within 5 %, over the run and after it)."""
    rng = np.random.default_rng(50 + order)
    intensity = [1e5] * 4 if order == 3 else [1e3] * 4
    periods = np.full(5000, T)
    for start in (1500, 3000):
        periods[start : start + 400] = 2 * T
    angles, velocities = quantized_motion(rng, periods)
    steady = KinematicKalman(order, intensity, R, T)
    exact = KinematicKalman(order, intensity, R, T, steady_state=False)
    full_steps = counting_full_steps(steady, monkeypatch)
    errors, exact_errors = [], []
    for k, (period, m, v) in enumerate(zip(periods, angles, velocities, strict=True)):
        before = len(full_steps)
        errors.append(steady.step(m, period)[1] - v)
        exact_errors.append(exact.step(m, period)[1] - v)
        if k > 1000:
            assert len(full_steps) == before
    e, e_exact = np.array(errors[1400:]), np.array(exact_errors[1400:])
    assert np.sqrt(np.mean(e**2)) == pytest.approx(np.sqrt(np.mean(e_exact**2)), rel=0.02)
    assert np.abs(e).max() <= 1.05 * np.abs(e_exact).max()
