"""Lagrangian terms that do not need the robot model (see :mod:`wam_planner.problem`)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from wam_planner.problem import Derivatives


class SquaredNorm:
    """w ‖z‖² with z = ẏ (in L₁) or z = ÿ (in L₂): β q̇ᵀq̇ and γ q̈ᵀq̈ of Eq. 2.5.8, ÿ² of Ex. 2.1."""

    def __init__(self, weight: float) -> None:
        self.weight = float(weight)

    def __call__(self, t: NDArray, y: NDArray, z: NDArray) -> Derivatives:
        count, p = z.shape
        gradient = np.zeros((count, 2 * p))
        gradient[:, p:] = 2.0 * self.weight * z
        hessian = np.zeros((count, 2 * p, 2 * p))
        hessian[:, p:, p:] = 2.0 * self.weight * np.eye(p)
        return Derivatives(self.weight * np.einsum("kp,kp->k", z, z), gradient, hessian)


class TangentialAcceleration:
    """ÿᵀ(I − y yᵀ/yᵀy) ÿ, the squared tangential acceleration of Eq. 2.5.4 (Example 2.2)."""

    def __call__(self, t: NDArray, y: NDArray, z: NDArray) -> Derivatives:
        p = y.shape[1]
        a = np.einsum("kp,kp->k", y, z)[:, None, None]
        b = np.einsum("kp,kp->k", y, y)[:, None, None]
        yc, zc = y[:, :, None], z[:, :, None]
        yr, zr = y[:, None, :], z[:, None, :]
        eye = np.eye(p)[None]
        a1, b1 = a[:, :, 0], b[:, :, 0]
        value = np.einsum("kp,kp->k", z, z) - (a1**2 / b1)[:, 0]
        grad_y = -2.0 * a1 * z / b1 + 2.0 * a1**2 * y / b1**2
        grad_z = 2.0 * z - 2.0 * a1 * y / b1
        h_zz = 2.0 * eye - 2.0 * yc * yr / b
        h_zy = -2.0 * (yc * zr + a * eye) / b + 4.0 * a * yc * yr / b**2
        h_yy = (
            -2.0 * zc * zr / b
            + 4.0 * a * (zc * yr + yc * zr) / b**2
            + 2.0 * a**2 * eye / b**2
            - 8.0 * a**2 * yc * yr / b**3
        )
        hessian = np.block([[h_yy, np.swapaxes(h_zy, 1, 2)], [h_zy, h_zz]])
        return Derivatives(value, np.hstack([grad_y, grad_z]), hessian)
