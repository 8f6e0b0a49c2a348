"""Causal sliding-window polynomial fit: velocity from the last N quantized angles.

A least-squares polynomial of degree ``d`` through the newest ``N`` samples, differentiated at
the newest sample (the end point of a Savitzky–Golay filter), is a fixed FIR filter: with
sample ages ``s_i = −i T`` (``i = 0 … N−1``) and the Vandermonde matrix ``V[i, j] = s_i^j``,
the fit is ``c = V⁺ z`` and the end-point estimates are ``x̂ = c₀ = (V⁺)[0] z`` and
``v̂ = c₁ = (V⁺)[1] z``. Degree ``d`` reproduces polynomial motion of degree ≤ d exactly (no
lag); the window trades quantization noise (∝ N^{-3/2} for the velocity) against the error
of higher-order motion inside the window. A further estimator beyond the thesis, compared
with the Kalman filters of :mod:`wam_drivers.kalman` in ``benchmarks/bench_estimator.py``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def end_point_weights(window: int, degree: int, period: float) -> tuple[NDArray, NDArray]:
    """FIR weights ``(w_x, w_v)`` on samples newest-first: ``x̂ = w_x · z``, ``v̂ = w_v · z``."""
    if degree < 1 or window < degree + 1:
        raise ValueError(f"need degree >= 1 and window > degree, got {window=} {degree=}")
    ages = -np.arange(window) * period
    V = np.vander(ages, degree + 1, increasing=True)
    pinv = np.linalg.pinv(V)
    return pinv[0], pinv[1]


class PolynomialFit:
    """End-point velocity of a sliding least-squares polynomial fit, per channel.

    Until ``window`` samples arrived, the fit uses the samples it has (a lower degree when
    needed); the first sample gives zero velocity.
    """

    def __init__(self, window: int, degree: int, period: float, channels: int) -> None:
        end_point_weights(window, degree, period)  # validates
        self.window, self.degree, self.channels = window, degree, channels
        self.period = float("nan")
        self._history = np.zeros((2 * window, channels))  # newest at _head, mirrored
        self._head = 0
        self.samples = 0
        self.set_period(period)

    def set_period(self, period: float) -> None:
        if period != self.period:
            self.period = period
            self._weights = {}

    def _weights_for(self, count: int) -> tuple[NDArray, NDArray]:
        if count not in self._weights:
            degree = min(self.degree, count - 1)
            self._weights[count] = end_point_weights(count, degree, self.period)
        return self._weights[count]

    def reset(self) -> None:
        """Forget the history (the next sample starts a new fit)."""
        self.samples = 0

    def _append(self, positions: NDArray) -> None:
        self._head = (self._head - 1) % self.window
        self._history[self._head] = positions
        self._history[self._head + self.window] = positions
        self.samples = min(self.samples + 1, self.window)

    def step(self, positions: NDArray, period: float | None = None) -> tuple[NDArray, NDArray]:
        """Add the newest ``positions``; returns ``(x̂, v̂)`` per channel."""
        if period is not None:
            self.set_period(period)
        self._append(positions)
        if self.samples == 1:
            return np.array(positions, dtype=float), np.zeros(self.channels)
        recent = self._history[self._head : self._head + self.samples]
        w_x, w_v = self._weights_for(self.samples)
        return w_x @ recent, w_v @ recent
