"""Linear time scaling to meet joint velocity limits (§2.4.1, last paragraph).

Stretching time by s ≥ 1 (t′ = s t) divides velocities by s and accelerations by s²; the
smallest s that brings every |q̇ⱼ| within its limit is max(|q̇ⱼ|/limitⱼ).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def velocity_scale(velocities: NDArray, limits: NDArray) -> float:
    """s ≥ 1 such that velocities/s respect the limits (1 when they already do)."""
    return max(1.0, float(np.max(np.abs(velocities) / limits)))


def scale_time(
    times: NDArray, velocities: NDArray, accelerations: NDArray, factor: float
) -> tuple[NDArray, NDArray, NDArray]:
    """Times, velocities and accelerations of the same path traversed ``factor`` times slower."""
    return times * factor, velocities / factor, accelerations / factor**2
