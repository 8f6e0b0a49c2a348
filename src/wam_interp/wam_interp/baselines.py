"""Comparison curves through the same keyframes, for benchmarking A3.1 only.

Both follow the ``__call__(t, order)`` convention of :class:`RollingInterpolator`
(order 0: matrices, 1: world-frame ω, 2: world-frame ω̇). Neither can impose end angular
velocities: scipy's ``RotationSpline`` chooses its own (it is C² with natural-type ends) and
piecewise ``Slerp`` has piecewise constant ω, so ω jumps at the inner knots and ω̇ is a sum
of impulses there (infinite ∫‖ω̇‖²dt); :meth:`SlerpBaseline.velocity_jumps` reports them.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation, RotationSpline, Slerp

from wam_interp import so3


class RotationSplineBaseline:
    """scipy ``RotationSpline``, rates converted from its body frame to the world frame."""

    def __init__(self, rotations: NDArray, times: ArrayLike) -> None:
        self.spline = RotationSpline(times, Rotation.from_matrix(rotations))

    def __call__(self, t: ArrayLike, order: int = 0) -> NDArray:
        R = self.spline(t).as_matrix()
        if order == 0:
            return R
        return np.einsum("...ij,...j->...i", R, self.spline(t, order))


class SlerpBaseline:
    """Piecewise geodesic (Slerp) interpolation; ω constant on each interval."""

    def __init__(self, rotations: NDArray, times: ArrayLike) -> None:
        self.times = np.asarray(times, dtype=float)
        self.slerp = Slerp(self.times, Rotation.from_matrix(rotations))
        steps = rotations[1:] @ np.swapaxes(rotations[:-1], -1, -2)
        #: World-frame ω on each interval, log(R_{k+1} R_kᵀ)/Δt.
        self.interval_omega = so3.log(steps) / np.diff(self.times)[:, None]

    def __call__(self, t: ArrayLike, order: int = 0) -> NDArray:
        if order == 0:
            return self.slerp(t).as_matrix()
        index = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 2)
        omega = self.interval_omega[index]
        return omega if order == 1 else np.zeros_like(omega)

    def velocity_jumps(self) -> NDArray:
        """‖Δω‖ at each inner knot: the impulses of ω̇."""
        return np.linalg.norm(np.diff(self.interval_omega, axis=0), axis=-1)
