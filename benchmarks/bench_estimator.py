"""Joint velocity estimators on simulated encoder data with ground truth (thesis appendix C.2).

Motion (analytic, so the truth is exact): every joint follows a 1 Hz sinusoid of amplitude
``AMPLITUDE``; the second signal adds a velocity step of ``STEP`` rad/s at ``STEP_TIME``. The
motors' angles ``m = j2mp q`` are quantized by the 4096-count encoders exactly as the driver
sees them (``Transmission.encoder_counts``, count centres back through the transmission), at
T = 1 ms. Estimators, causal unless marked:

* finite differences of the quantized joint angles (the thesis' starting point);
* the Kalman filter of Eqs. C.2.1–C.2.2 per motor (white acceleration of intensity Q), with
  R = q²/12 and with the thesis' θ_m²/3, over a sweep of Q (the RMS–lag trade-off);
* the constant-acceleration Kalman filter (white jerk) over a sweep of its intensity;
* the causal end-point polynomial fit over windows;
* offline: a zero-phase Gaussian derivative filter (non-causal best case, σ swept).

Printed per estimator: RMS velocity error over all joints (rad/s) on each signal (after a
0.2 s start-up), the lag at 1 Hz (phase of the estimate against the true velocity, ms) and,
for the step signal, the 90 % settling time after the step (ms). Targets (issue 11): the
default estimator's RMS at least 1.5× below finite differences on both signals, its lag at
1 Hz under 2 ms; goal: causal RMS within 2× of the offline filter.

Lost samples (the real-time loop's missed cycles): the default estimator on the sine with
``LOST`` of the samples dropped (seeded, gaps of 2–3 periods): RMS error, the full
(filterpy) steps per lost sample and the CPU per sample, against the same filter never
frozen (the full recursion at every sample).

Run: ``python benchmarks/bench_estimator.py``.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.ndimage import gaussian_filter1d

from wam_description.transmission import wam_transmission
from wam_drivers.kalman import KinematicKalman, quantization_variance, thesis_variance
from wam_drivers.polynomial_fit import PolynomialFit
from wam_drivers.velocity_estimation import EstimatorSettings, JointVelocityEstimator

PERIOD = 1e-3
DURATION = 3.0
FREQUENCY = 1.0
AMPLITUDE = np.array([0.4, 0.3, 0.3, 0.5])  # rad per joint
OFFSET = np.array([0.1, 0.9, 0.2, 1.5])
STEP = 0.2  # rad/s, every joint
STEP_TIME = 1.6
SKIP = 0.2  # s excluded from the RMS at both ends
TRANSIENT = 0.1  # s after the step: the transient's RMS
LOST = 0.01  # share of samples lost in the lost-samples case


def motion(step: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(t, q, q̇)`` of the test motion."""
    t = np.arange(round(DURATION / PERIOD)) * PERIOD
    w = 2 * np.pi * FREQUENCY
    q = OFFSET + AMPLITUDE * np.sin(w * t)[:, None]
    v = AMPLITUDE * w * np.cos(w * t)[:, None]
    if step:
        ramp = np.clip(t - STEP_TIME, 0.0, None)[:, None]
        q = q + STEP * ramp
        v = v + STEP * (t >= STEP_TIME)[:, None]
    return t, q, v


def measured(q: np.ndarray) -> np.ndarray:
    """Joint angles as the driver reports them: motor counts' centres through m2jp."""
    tr = wam_transmission()
    counts = np.floor(tr.motor_positions(q) / tr.radians_per_count)
    return tr.joint_positions_from_counts(counts)


def run_causal(estimator, z: np.ndarray) -> np.ndarray:
    out = np.empty_like(z)
    for k in range(len(z)):
        out[k] = estimator.step(z[k])[1]
    return out


def at_motors(make):
    """A joint-level estimator running ``make()`` per motor (filter before the differential)."""
    tr = wam_transmission()

    def run(z):
        return run_causal(make(), tr.motor_positions(z)) @ tr.m2jp.T

    return run


def finite_differences(z: np.ndarray) -> np.ndarray:
    v = np.zeros_like(z)
    v[1:] = np.diff(z, axis=0) / PERIOD
    return v


def gaussian_offline(sigma: float):
    def run(z):
        return gaussian_filter1d(z, sigma, axis=0, order=1, mode="nearest") / PERIOD

    return run


def lag_at_frequency(t: np.ndarray, estimate: np.ndarray, truth: np.ndarray) -> float:
    """Mean delay (s) of ``estimate`` behind ``truth`` at FREQUENCY, by a sin/cos fit."""
    keep = t >= SKIP
    w = 2 * np.pi * FREQUENCY
    basis = np.column_stack([np.sin(w * t[keep]), np.cos(w * t[keep]), np.ones(keep.sum())])
    phase = []
    for j in range(truth.shape[1]):
        a = np.linalg.lstsq(basis, estimate[keep, j], rcond=None)[0]
        b = np.linalg.lstsq(basis, truth[keep, j], rcond=None)[0]
        phase.append(np.angle(complex(a[1], a[0]) / complex(b[1], b[0])))
    return float(np.mean(phase) / w)


def rms(t, estimate, truth, start: float = SKIP, end: float = DURATION - SKIP) -> float:
    """RMS error over ``start <= t < end`` (default: without the first and last SKIP s, where
    the offline filter lacks data)."""
    keep = (t >= start) & (t < end)
    return float(np.sqrt(np.mean((estimate[keep] - truth[keep]) ** 2)))


class Result:
    def __init__(self, name: str, run, causal: bool = True) -> None:
        self.name, self.causal = name, causal
        t, q, v = motion(False)
        e = run(measured(q))
        self.rms_sine, self.lag = rms(t, e, v), lag_at_frequency(t, e, v)
        t, q, v = motion(True)
        e = run(measured(q))
        self.rms_step = rms(t, e, v)
        self.transient = rms(t, e, v, STEP_TIME, STEP_TIME + TRANSIENT)

    def row(self, baseline: Result | None = None) -> str:
        text = (
            f"{self.name:44s} {self.rms_sine:9.5f} {self.rms_step:9.5f} "
            f"{self.lag * 1e3:8.3f} {self.transient:9.5f}"
        )
        if baseline is not None:
            sine, step = baseline.rms_sine / self.rms_sine, baseline.rms_step / self.rms_step
            text += f"   {sine:5.2f}x {step:5.2f}x"
        return text


HEADER = (
    f"{'estimator':44s} {'RMS sine':>9s} {'RMS step':>9s} {'lag ms':>8s} {'transient':>9s}"
    "   FD/RMS (sine, step)"
)


def kalman(order: int, intensity: float, variance: float):
    return at_motors(lambda: KinematicKalman(order, [intensity] * 4, variance, PERIOD))


def default_estimator(z: np.ndarray) -> np.ndarray:
    """The node's default (EstimatorSettings(), the values of config/wam_drivers.yaml)."""
    estimator = JointVelocityEstimator(wam_transmission(), EstimatorSettings())
    return np.array([estimator.step(row, PERIOD)[1] for row in z])


def at_joints(order: int, intensity: float, variance: float):
    """The same filter on the joint angles (R and Q mapped through m2jp, diagonal part)."""
    scale = np.sum(wam_transmission().m2jp ** 2, axis=1)

    def run(z):
        return run_causal(KinematicKalman(order, intensity * scale, variance * scale, PERIOD), z)

    return run


def lost_samples(freeze: bool) -> tuple[float, float, float]:
    """The default estimator on the sine with LOST of the samples dropped: (RMS error, full
    steps per lost sample, CPU µs per sample), its gain frozen as the node does or never."""
    t, q, v = motion(step=False)
    rng = np.random.default_rng(0)
    keep = np.ones(len(t), dtype=bool)
    for start in np.flatnonzero(rng.random(len(t)) < LOST):
        keep[start : start + rng.integers(1, 3)] = False  # a gap of 2 or 3 periods
    keep[0] = True
    t, z, v = t[keep], measured(q[keep]), v[keep]
    estimator = JointVelocityEstimator(wam_transmission(), EstimatorSettings())
    filter_ = estimator.estimator
    if not freeze:
        s = EstimatorSettings()
        filter_ = estimator.estimator = KinematicKalman(
            3, s.intensity, quantization_variance(wam_transmission().radians_per_count),
            PERIOD, steady_state=False,
        )  # fmt: skip
    estimates, full_steps, start = np.empty_like(z), 0, time.process_time()
    for k in range(len(t)):
        period = t[k] - t[k - 1] if k else PERIOD
        was_frozen = filter_.converged_gain is not None
        estimates[k] = estimator.step(z[k], period)[1]
        full_steps += t[k] > SKIP and not (was_frozen and filter_.converged_gain is not None)
    cpu = (time.process_time() - start) / len(t)
    gaps = int(np.sum(np.diff(t[t > SKIP]) > 1.5 * PERIOD))
    return rms(t, estimates, v), full_steps / max(gaps, 1), cpu * 1e6


def main() -> None:
    quantum = wam_transmission().radians_per_count
    fd = Result("finite differences", finite_differences)
    print(f"T = {PERIOD * 1e3:g} ms, motor quantum q = {quantum:.3e} rad, step {STEP} rad/s")
    print(HEADER)
    print(fd.row(fd))
    print("-- Kalman, Eqs. C.2.1-C.2.2 (white acceleration), per motor; Q in rad^2/s^3")
    for name, variance in (
        ("q^2/12", quantization_variance(quantum)),
        ("thesis q^2/3", thesis_variance(quantum)),
    ):
        for intensity in (1e2, 1e3, 1e4, 1e5, 1e6, 1e7):
            r = Result(f"  KF-CV R={name} Q={intensity:.0e}", kalman(2, intensity, variance))
            print(r.row(fd))
    print("-- Kalman, constant acceleration (white jerk), per motor, R = q^2/12; Q in rad^2/s^5")
    for intensity in (1e3, 1e4, 3e4, 1e5, 3e5, 1e6, 1e7, 1e8):
        r = Result(
            f"  KF-CA Q={intensity:.0e}", kalman(3, intensity, quantization_variance(quantum))
        )
        print(r.row(fd))
    print("-- causal polynomial end-point fit, per motor")
    for degree in (1, 2):
        for window in (10, 15, 20, 30, 40):
            r = Result(
                f"  fit degree {degree} window {window}",
                at_motors(lambda w=window, d=degree: PolynomialFit(w, d, PERIOD, 4)),
            )
            print(r.row(fd))
    print("-- filter per motor vs per joint (KF-CA Q=1e5, R = q^2/12)")
    variance = quantization_variance(quantum)
    print(Result("  per motor, then m2jp (the node)", kalman(3, 1e5, variance)).row(fd))
    print(Result("  per joint (R, Q mapped)", at_joints(3, 1e5, variance)).row(fd))
    print("-- offline zero-phase Gaussian derivative (non-causal), sigma in samples")
    offline = []
    for sigma in (2, 3, 4, 6, 8, 12, 16, 32):
        r = Result(f"  Gaussian sigma {sigma}", gaussian_offline(sigma), causal=False)
        offline.append(r)
        print(r.row(fd))
    default = Result(f"default: {EstimatorSettings().estimator}", default_estimator)
    best_sine = min(r.rms_sine for r in offline)
    best_step = min(r.rms_step for r in offline)
    print("== default estimator (config/wam_drivers.yaml)")
    print(default.row(fd))
    print(
        f"target RMS >= 1.5x below finite differences: sine {fd.rms_sine / default.rms_sine:.2f}x,"
        f" step {fd.rms_step / default.rms_step:.2f}x; lag at 1 Hz {default.lag * 1e3:.3f} ms "
        "(target < 2 ms)"
    )
    print(
        f"goal RMS within 2x of the best offline Gaussian: sine "
        f"{default.rms_sine / best_sine:.2f}x, step {default.rms_step / best_step:.2f}x"
    )
    print(f"== lost samples: {LOST:.0%} of the sine's samples dropped (gaps of 2-3 periods)")
    back = lost_samples(freeze=True)
    stay = lost_samples(freeze=False)
    for name, (error, full, cpu) in (
        ("back to the steady state after two exact steps", back),
        ("baseline: never frozen, the full recursion every sample", stay),
    ):
        print(
            f"  {name:56s} RMS {error:.5f} rad/s, {full:5.1f} full steps per lost sample,"
            f" {cpu:6.1f} us CPU per sample"
        )
    print(f"  CPU per sample: {stay[2] / back[2]:.2f}x less than the baseline")


if __name__ == "__main__":
    main()
