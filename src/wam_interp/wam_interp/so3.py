"""The rotation group SO(3): hat/vee, exponential and logarithm (thesis Eq. 3.3.2).

All functions are vectorized over leading axes: a vector argument has shape ``(..., 3)``
and a matrix argument ``(..., 3, 3)``. ``hat`` is the map ℝ³ → so(3) of Eq. 2.4.12,
``hat(w) @ v == np.cross(w, v)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

# Below this angle the ratios in exp/log are evaluated by their Taylor series.
_SMALL_ANGLE = 1e-4


class OutsideDomainError(ValueError):
    """A rotation lies outside the domain of a logarithm or a chart."""


def hat(w: ArrayLike) -> NDArray:
    """Skew-symmetric matrix of ``w`` (Eq. 2.4.12): ``hat(w) @ v = w × v``."""
    w = np.asarray(w, dtype=float)
    x, y, z = w[..., 0], w[..., 1], w[..., 2]
    zero = np.zeros_like(x)
    return np.stack(
        [
            np.stack([zero, -z, y], axis=-1),
            np.stack([z, zero, -x], axis=-1),
            np.stack([-y, x, zero], axis=-1),
        ],
        axis=-2,
    )


def vee(W: ArrayLike) -> NDArray:
    """Inverse of :func:`hat` applied to the skew-symmetric part of ``W``."""
    W = np.asarray(W, dtype=float)
    return 0.5 * np.stack(
        [W[..., 2, 1] - W[..., 1, 2], W[..., 0, 2] - W[..., 2, 0], W[..., 1, 0] - W[..., 0, 1]],
        axis=-1,
    )


def exp(w: ArrayLike) -> NDArray:
    """Rodrigues' formula e^{hat(w)} (Eq. 3.3.2), exact also at and near ``w = 0``."""
    w = np.asarray(w, dtype=float)
    theta2 = np.einsum("...i,...i->...", w, w)
    theta = np.sqrt(theta2)
    small = theta < _SMALL_ANGLE
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - theta2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    K = hat(w)
    return np.eye(3) + a[..., None, None] * K + b[..., None, None] * (K @ K)


def rotation_angle(R: ArrayLike) -> NDArray:
    """Angle θ ∈ [0, π] of ``R``, from atan2 of the skew and trace parts (accurate at 0 and π)."""
    R = np.asarray(R, dtype=float)
    cos = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)
    sin = np.linalg.norm(vee(R), axis=-1)
    return np.arctan2(sin, cos)


def log(R: ArrayLike, max_angle: float = np.pi - 1e-6) -> NDArray:
    """Rotation vector ``w`` with ``exp(w) = R`` and ‖w‖ < π: the vee of log(R) in Eq. 3.3.2.

    For θ < π/2 the thesis formula θ/(2 sin θ)(R − Rᵀ) is used, with its Taylor series near
    the identity; for θ ≥ π/2 the axis comes from the symmetric part (R + Rᵀ)/2 − cos θ I =
    (1 − cos θ) a aᵀ, which stays accurate close to π. A rotation by (nearly) π has no unique
    logarithm (every one of them, not only the three listed in Eq. 3.3.1), so an angle above
    ``max_angle`` raises :class:`OutsideDomainError`.
    """
    R = np.asarray(R, dtype=float)
    theta = rotation_angle(R)
    if np.any(theta > max_angle):
        worst = float(np.max(theta))
        raise OutsideDomainError(
            f"rotation angle {worst:.9f} rad is within {np.pi - max_angle:.1e} rad of π, "
            "where the logarithm is not unique"
        )
    w = vee(R)
    small = theta < _SMALL_ANGLE
    near_pi = theta >= np.pi / 2
    sin = np.sin(np.where(small, 1.0, theta))
    ratio = np.where(small, 1.0 + theta**2 / 6.0, theta / sin)
    result = ratio[..., None] * w
    if np.any(near_pi):
        result = np.where(near_pi[..., None], _log_large_angle(R, theta, w), result)
    return result


def _log_large_angle(R: NDArray, theta: NDArray, w: NDArray) -> NDArray:
    cos = np.cos(theta)[..., None, None]
    B = 0.5 * (R + np.swapaxes(R, -1, -2)) - cos * np.eye(3)
    column = np.argmax(np.diagonal(B, axis1=-2, axis2=-1), axis=-1)
    axis = np.take_along_axis(B, column[..., None, None], axis=-1)[..., 0]
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    sign = np.where(np.einsum("...i,...i->...", axis, w) < 0.0, -1.0, 1.0)
    return (sign * theta)[..., None] * axis


def orthonormality_error(R: ArrayLike) -> NDArray:
    """‖RᵀR − I‖ (Frobenius) of each matrix."""
    R = np.asarray(R, dtype=float)
    return np.linalg.norm(np.swapaxes(R, -1, -2) @ R - np.eye(3), axis=(-2, -1))


def compose(
    first: tuple[NDArray, NDArray, NDArray], second: tuple[NDArray, NDArray, NDArray]
) -> tuple[NDArray, NDArray, NDArray]:
    """Product A(t)B(t) of two rotation curves given as (R, ω, ω̇) with world-frame rates.

    With hat(ω) = Ṙ Rᵀ: ω_AB = ω_A + A ω_B and ω̇_AB = ω̇_A + ω_A × (A ω_B) + A ω̇_B.
    """
    A, wA, aA = first
    B, wB, aB = second
    A_wB = np.einsum("...ij,...j->...i", A, wB)
    return (
        A @ B,
        wA + A_wB,
        aA + np.cross(wA, A_wB) + np.einsum("...ij,...j->...i", A, aB),
    )
