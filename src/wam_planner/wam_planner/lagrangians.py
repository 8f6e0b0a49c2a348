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


class VelocityPenalty:
    """w Σⱼ max(0, |żⱼ|/uⱼ − 1)³ with z = ẏ (an L₁ term): joint speeds beyond u.

    §2.4.1 names joint velocity limits among the inequalities on the discrete joint
    positions; here the differences of Eq. 2.3.15 are held near |ẏ*ₖ| ≤ u by this exterior
    penalty (zero, with its derivatives, wherever |ẏ| ≤ u; twice continuously
    differentiable), so that consecutive knots stay close enough for A2.3 to interpolate
    them, and time scaling has at most a factor about max(u / q̇_max) left to do.
    """

    def __init__(self, weight: float, bound: NDArray) -> None:
        self.weight, self.bound = float(weight), np.asarray(bound, float)

    def __call__(self, t: NDArray, y: NDArray, z: NDArray) -> Derivatives:
        count, p = z.shape
        excess = np.maximum(0.0, np.abs(z) / self.bound - 1.0)
        gradient = np.zeros((count, 2 * p))
        gradient[:, p:] = 3.0 * self.weight * excess**2 * np.sign(z) / self.bound
        hessian = np.zeros((count, 2 * p, 2 * p))
        diagonal = 6.0 * self.weight * excess / self.bound**2
        hessian[:, np.arange(p, 2 * p), np.arange(p, 2 * p)] = diagonal
        return Derivatives(self.weight * np.sum(excess**3, axis=1), gradient, hessian)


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
