"""Recursive least-squares payload and bias calibration of the JR3 (thesis appendix C.3).

Eq. C.3.1 plus a constant bias is linear in ``θ = [m, m·CoM (3), b_f (3), b_τ (3)]``: for a
reading ``w`` taken with gravity ``g_s`` in sensor axes (slow motion, inertia neglected),

    w = Φ(g_s) θ,   Φ = [[g_s, 0, I, 0], [0, −[g_s]×, 0, I]]   (6×10),

since ``(m CoM) × g_s = −g_s × (m CoM)``. The thesis estimated ``m`` and ``m·CoM`` by
recursive least squares (its Figs. C.5–C.6 show their convergence); we add the six biases,
which real JR3s have, and weight each axis by its noise variance (``W = diag(σ⁻²)``, so
forces and torques are comparable).

Identifiability: ``m`` and ``b_f`` need ``g_s`` in at least two directions, ``m·CoM`` and
``b_τ`` need ``g_s`` to span 3-D space, i.e. sensor orientations that tilt gravity about two
independent axes. :meth:`PayloadCalibrator.result` checks this on the information matrix
``J = Σ Φᵀ W Φ`` after Jacobi scaling (unit diagonal) and refuses a pose set whose condition
number exceeds the limit, naming the least excited parameter combination.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from wam_description.rejections import InputError
from wam_drivers.gravity_compensation import PayloadCalibration

PARAMETER_NAMES = (
    "m",
    "m·CoM_x",
    "m·CoM_y",
    "m·CoM_z",
    "bias_fx",
    "bias_fy",
    "bias_fz",
    "bias_tx",
    "bias_ty",
    "bias_tz",
)
N_PARAMETERS = len(PARAMETER_NAMES)
INITIAL_COVARIANCE = 1e6  # prior variance of every parameter (uninformative)


class CalibrationError(InputError):
    """The collected readings do not determine the parameters (or do not fit them)."""


def regressor(gravity_sensor: NDArray) -> NDArray:
    """``Φ(g_s)`` (6×10) with ``w = Φ θ`` (Eq. C.3.1 plus bias)."""
    gx, gy, gz = gravity_sensor
    Phi = np.zeros((6, N_PARAMETERS))
    Phi[:3, 0] = gravity_sensor
    Phi[3:, 1:4] = [[0.0, gz, -gy], [-gz, 0.0, gx], [gy, -gx, 0.0]]  # −[g_s]×
    Phi[:, 4:] = np.eye(6)
    return Phi


class Stillness:
    """Whether the arm is (nearly) at rest: no joint moved faster than ``max_speed`` (rad/s,
    mean over the last ``window`` samples). Eq. C.3.1 neglects the probe's inertial wrench,
    so the calibration uses only readings taken at rest."""

    def __init__(self, window: int, max_speed: float, period: float = 1e-3) -> None:
        self.window, self.max_step = window, max_speed * window * period
        self._history: deque[NDArray] = deque(maxlen=window + 1)

    def reset(self) -> None:
        self._history.clear()

    def still(self, q: NDArray) -> bool:
        self._history.append(np.array(q, dtype=float))
        if len(self._history) <= self.window:
            return False
        return bool(np.all(np.abs(self._history[-1] - self._history[0]) <= self.max_step))


class RecursiveLeastSquares:
    """Weighted RLS for ``y = Φ θ + e``, ``cov(e) = Σ = diag(σ²)``, one vector sample at a time.

    Information form: ``J ← J + Φᵀ Σ⁻¹ Φ``, ``h ← h + Φᵀ Σ⁻¹ y``, ``θ = J⁻¹ h`` with the prior
    ``J₀ = I / initial_covariance``. Algebraically the covariance-form update ``K = P Φᵀ
    (Σ + Φ P Φᵀ)⁻¹``, ``θ ← θ + K (y − Φ θ)``, ``P ← (I − K Φ) P`` with ``P = J⁻¹``, but
    without its cancellation when one sample shrinks ``P`` by many orders of magnitude (a
    1e6 prior against torque weights of 1/(2 mN·m)²).
    """

    def __init__(self, n: int, noise_std: NDArray, initial_covariance: float) -> None:
        self.weights = np.asarray(noise_std, dtype=float) ** -2
        self.prior = np.eye(n) / initial_covariance
        self.information = np.zeros((n, n))  # Σ Φᵀ W Φ
        self._h = np.zeros(n)
        self.theta = np.zeros(n)

    @property
    def covariance(self) -> NDArray:
        """The estimate's covariance ``(J₀ + Σ Φᵀ W Φ)⁻¹``."""
        return np.linalg.pinv(self.prior + self.information)

    def update(self, Phi: NDArray, y: NDArray) -> NDArray:
        weighted = Phi.T * self.weights
        self.information += weighted @ Phi
        self._h += weighted @ y
        # least squares (SVD): robust while few orientations leave J nearly singular
        self.theta = np.linalg.lstsq(self.prior + self.information, self._h, rcond=None)[0]
        return self.theta


@dataclass(frozen=True)
class CalibrationResult:
    calibration: PayloadCalibration
    samples: int
    residual_rms: NDArray  # per axis, N and N·m
    normalized_residual: float  # RMS of residual / σ over all axes (≈ 1 for a good fit)
    condition_number: float
    history: NDArray  # θ after every sample (samples × 10)

    def convergence_samples(self, tolerance: NDArray) -> int:
        """Samples after which every estimate stays within ``tolerance`` of its final value."""
        outside = np.any(np.abs(self.history - self.history[-1]) > tolerance, axis=1)
        bad = np.flatnonzero(outside)
        return 1 if bad.size == 0 else int(bad[-1]) + 2


class PayloadCalibrator:
    """Collects (``g_s``, raw wrench) samples, runs RLS, checks excitation and fit.

    Args:
        noise_std: per-axis noise standard deviation of the readings (weights, and the scale
            of the fit check).
        max_condition: largest accepted condition number of the scaled information matrix.
        max_normalized_residual: largest accepted RMS residual in units of ``noise_std``
            (readings taken during contact or fast motion do not fit Eq. C.3.1).
    """

    def __init__(
        self, noise_std: NDArray, max_condition: float, max_normalized_residual: float
    ) -> None:
        self.noise_std = np.asarray(noise_std, dtype=float)
        self.max_condition = max_condition
        self.max_normalized_residual = max_normalized_residual
        self.clear()

    def clear(self) -> None:
        self.rls = RecursiveLeastSquares(N_PARAMETERS, self.noise_std, INITIAL_COVARIANCE)
        self._gravity: list[NDArray] = []
        self._readings: list[NDArray] = []
        self._history: list[NDArray] = []

    @property
    def samples(self) -> int:
        return len(self._readings)

    def add(self, gravity_sensor: NDArray, reading: NDArray) -> None:
        self._history.append(self.rls.update(regressor(gravity_sensor), reading))
        self._gravity.append(np.array(gravity_sensor, dtype=float))
        self._readings.append(np.array(reading, dtype=float))

    def excitation(self) -> tuple[float, NDArray]:
        """Condition number of the Jacobi-scaled information matrix and its weakest direction
        (a unit vector over :data:`PARAMETER_NAMES`)."""
        information = self.rls.information
        d = np.sqrt(np.diag(information))
        if np.any(d == 0.0):
            weakest = np.zeros(N_PARAMETERS)
            weakest[int(np.argmin(d))] = 1.0
            return np.inf, weakest
        eigenvalues, vectors = np.linalg.eigh(information / np.outer(d, d))
        low = max(eigenvalues[0], 0.0)
        return (np.inf if low == 0.0 else eigenvalues[-1] / low), vectors[:, 0]

    def result(self, min_samples: int) -> CalibrationResult:
        """The estimate, or :class:`CalibrationError` with the reason it cannot be trusted."""
        if self.samples < max(min_samples, 2):
            raise CalibrationError(f"{self.samples} readings collected, {min_samples} needed")
        condition, weakest = self.excitation()
        if not condition <= self.max_condition:
            raise CalibrationError(
                f"the poses do not excite all parameters: condition number {condition:.3g} > "
                f"{self.max_condition:.3g}; least excited: {describe(weakest)}. Move the "
                "sensor through orientations that tilt gravity about two independent axes."
            )
        theta = self.rls.theta
        G, W = np.array(self._gravity), np.array(self._readings)
        predicted = np.einsum("kij,j->ki", np.array([regressor(g) for g in G]), theta)
        residual = W - predicted
        residual_rms = np.sqrt(np.mean(residual**2, axis=0))
        normalized = float(np.sqrt(np.mean((residual / self.noise_std) ** 2)))
        if not normalized <= self.max_normalized_residual:
            raise CalibrationError(
                f"the readings do not fit Eq. C.3.1: RMS residual {normalized:.3g} sigma > "
                f"{self.max_normalized_residual:g} sigma (contact or fast motion during "
                "calibration?)"
            )
        if not theta[0] > 0.0:
            raise CalibrationError(f"estimated mass {theta[0]:.4g} kg is not positive")
        calibration = PayloadCalibration.from_vector(theta)
        return CalibrationResult(
            calibration, self.samples, residual_rms, normalized, condition, np.array(self._history)
        )


def describe(direction: NDArray, threshold: float = 0.3) -> str:
    """A parameter combination as text, e.g. ``0.71 m·CoM_z − 0.71 bias_tz``."""
    order = np.argsort(-np.abs(direction))
    terms = [
        f"{direction[i]:+.2f} {PARAMETER_NAMES[i]}"
        for i in order
        if abs(direction[i]) >= threshold * np.abs(direction).max()
    ]
    return " ".join(terms)
