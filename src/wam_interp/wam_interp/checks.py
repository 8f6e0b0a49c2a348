"""Argument checks shared by the SO(3) and S² interpolators; errors name the argument."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

# Relative slack on the interval ends for sample times (rounding in t₀ + τ).
_TIME_SLACK = 1e-12


def finite_array(name: str, value: ArrayLike, shape: tuple[int | None, ...]) -> NDArray:
    """``value`` as a float array of ``shape`` (None = any length) with finite entries."""
    array = np.asarray(value, dtype=float)
    if array.ndim != len(shape) or any(
        want is not None and got != want for got, want in zip(array.shape, shape, strict=True)
    ):
        wanted = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{name}: expected shape {wanted}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name}: contains non-finite numbers")
    return array


def knot_times(times: ArrayLike, count: int) -> NDArray:
    """``count`` ≥ 2 strictly increasing finite knot times."""
    t = finite_array("times", times, (None,))
    if t.shape[0] != count:
        raise ValueError(f"times: {t.shape[0]} times for {count} keyframes")
    if count < 2:
        raise ValueError("times: at least 2 keyframes are needed")
    if np.any(np.diff(t) <= 0.0):
        raise ValueError("times: not strictly increasing")
    return t


def sample_times(t: ArrayLike, start: float, end: float) -> NDArray:
    """Sample times inside [start, end] (up to rounding), clipped to it."""
    t = np.asarray(t, dtype=float)
    slack = _TIME_SLACK * max(1.0, abs(start), abs(end))
    if not np.all(np.isfinite(t)) or np.any(t < start - slack) or np.any(t > end + slack):
        raise ValueError(f"sample times: must lie in [{start}, {end}]")
    return np.clip(t, start, end)
