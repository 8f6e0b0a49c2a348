"""Joint positions and velocities from quantized joint angles, estimated at motor level.

The encoders quantize the motor angles (thesis §C.2), and joints 2 and 3 share motors 2 and 3
through the cable differential (``wam_description.transmission``). So the measured joint
angles ``q`` are mapped back to motor angles ``m = j2mp q`` (count centres, exact), one
estimator per motor filters them, and the estimates go back through ``q = m2jp m``: each
filter then sees the white, uniform quantization error it models (R = q²/12 per motor),
where a joint-level filter would see a mixture of two motors' errors, correlated between J2
and J3. ``benchmarks/bench_estimator.py`` measures both: with the same Q/R on every motor the
two are the same linear operator (identical gains commute with ``m2jp``) and give identical
numbers; they differ once motors get their own Q, which only the per-motor form models
consistently.

Estimators (:data:`ESTIMATORS`):

* ``kalman_cv``: Eqs. C.2.1–C.2.2, white acceleration of intensity Q (the thesis' filter);
* ``kalman_ca``: constant acceleration, white jerk (beyond the thesis; the default, picked
  by the benchmark: it has no lag on constant acceleration, so a 1 Hz sinusoid passes with
  microseconds of delay while the noise drops several-fold);
* ``polynomial_fit``: causal end-point least-squares polynomial over a sliding window.
"""

from __future__ import annotations

from dataclasses import dataclass

from numpy.typing import NDArray

from wam_description.transmission import Transmission
from wam_drivers.kalman import MEASUREMENT_NOISE, KinematicKalman
from wam_drivers.polynomial_fit import PolynomialFit

ESTIMATORS = ("kalman_cv", "kalman_ca", "polynomial_fit")


@dataclass(frozen=True)
class EstimatorSettings:
    """What selects and tunes an estimator (the node's parameters).

    ``intensity``: per motor, the white-noise intensity Q of ``kalman_cv`` (rad²/s³) or
    ``kalman_ca`` (rad²/s⁵); ``measurement_noise``: ``"quantization"`` (q²/12) or
    ``"thesis"`` (θ_m²/3); ``window``/``degree``: of ``polynomial_fit``.
    """

    estimator: str = "kalman_ca"
    intensity: tuple[float, ...] = (1e5, 1e5, 1e5, 1e5)
    measurement_noise: str = "quantization"
    window: int = 15
    degree: int = 2
    period: float = 1e-3


def estimator_from_settings(settings: EstimatorSettings, quantum: float):
    """A per-motor estimator with ``reset()`` and ``step(m, period) -> (m̂, ṁ̂)``."""
    s = settings
    if s.estimator == "polynomial_fit":
        return PolynomialFit(s.window, s.degree, s.period, len(s.intensity))
    variance = MEASUREMENT_NOISE[s.measurement_noise](quantum)
    order = 2 if s.estimator == "kalman_cv" else 3
    return KinematicKalman(order, s.intensity, variance, s.period)


class JointVelocityEstimator:
    """Joint angles in, joint position and velocity estimates out, filtered per motor."""

    def __init__(self, transmission: Transmission, settings: EstimatorSettings) -> None:
        self.transmission = transmission
        self.settings = settings
        self.estimator = estimator_from_settings(settings, transmission.radians_per_count)
        self._j2mp_t = transmission.j2mp.T.copy()
        self._m2jp_t = transmission.m2jp.T.copy()

    def reset(self) -> None:
        """Restart from the next sample (after a gap in the data)."""
        self.estimator.reset()

    def step(self, q: NDArray, period: float) -> tuple[NDArray, NDArray]:
        """Estimates ``(q̂, q̇̂)`` after the measured joint angles ``q``, ``period`` s after the
        previous sample."""
        m_hat, m_dot = self.estimator.step(q @ self._j2mp_t, period)
        return m_hat @ self._m2jp_t, m_dot @ self._m2jp_t
