"""Work surfaces as holonomic constraints C(p) = 0 on a point p ∈ ℝ³.

Plane n·p = d (Eq. 2.2.2, here with an offset d) and sphere ‖p − c‖ = R (Eq. 2.5.6, with
c = −r the centre). Each is a :class:`~wam_planner.problem.Constraint` on p directly (as in
Example 2.2) and gives the outward unit normal and the closest surface point; the robot layer
composes them with the forward kinematics.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wam_planner.problem import Derivatives


class Plane:
    """C(p) = n·p − d with unit normal n (Eq. 2.2.2)."""

    def __init__(self, normal: ArrayLike, offset: float) -> None:
        normal = np.asarray(normal, dtype=float)
        length = float(np.linalg.norm(normal))
        if normal.shape != (3,) or not np.isfinite(length) or abs(length - 1.0) > 1e-9:
            raise ValueError(f"plane normal must be a unit 3-vector, got {normal}")
        if not np.isfinite(offset):
            raise ValueError("plane offset must be finite")
        self.normal, self.offset = normal / length, float(offset)
        basis = np.linalg.svd(self.normal[None, :])[2]
        self.basis = basis[1:]  # (2, 3) orthonormal in-plane axes

    def __call__(self, p: NDArray) -> Derivatives:
        count = p.shape[0]
        return Derivatives(
            p @ self.normal - self.offset,
            np.broadcast_to(self.normal, (count, 3)).copy(),
            np.zeros((count, 3, 3)),
        )

    def normals(self, p: NDArray) -> NDArray:
        return np.broadcast_to(self.normal, p.shape).copy()

    def project(self, p: NDArray) -> NDArray:
        return p - (p @ self.normal - self.offset)[:, None] * self.normal

    def coordinates(self, p: NDArray) -> NDArray:
        """In-plane coordinates (N, 2) of points (N, 3) (or of vectors, linearly)."""
        return p @ self.basis.T

    def point(self, coordinates: NDArray) -> NDArray:
        """Points on the plane from in-plane coordinates."""
        return coordinates @ self.basis + self.offset * self.normal


class Sphere:
    """C(p) = ‖p − c‖ − R (Eq. 2.5.6), the distance from the sphere in metres."""

    def __init__(self, center: ArrayLike, radius: float) -> None:
        center = np.asarray(center, dtype=float)
        if center.shape != (3,) or not np.all(np.isfinite(center)):
            raise ValueError(f"sphere centre must be a finite 3-vector, got {center}")
        if not (np.isfinite(radius) and radius > 0.0):
            raise ValueError(f"sphere radius must be positive, got {radius}")
        self.center, self.radius = center, float(radius)

    def __call__(self, p: NDArray) -> Derivatives:
        d = p - self.center
        r = np.linalg.norm(d, axis=1)
        n = d / r[:, None]
        hessian = (np.eye(3)[None] - n[:, :, None] * n[:, None, :]) / r[:, None, None]
        return Derivatives(r - self.radius, n, hessian)

    def normals(self, p: NDArray) -> NDArray:
        d = p - self.center
        return d / np.linalg.norm(d, axis=1)[:, None]

    def project(self, p: NDArray) -> NDArray:
        return self.center + self.radius * self.normals(p)


def _plane_alignment(plane: Plane, o: NDArray, p: NDArray) -> Derivatives:
    count = o.shape[0]
    gradient = np.zeros((count, 6))
    gradient[:, :3] = plane.normal
    return Derivatives(o @ plane.normal, gradient, np.zeros((count, 6, 6)))


def _sphere_alignment(sphere: Sphere, o: NDArray, p: NDArray) -> Derivatives:
    d = p - sphere.center
    r = np.linalg.norm(d, axis=1)[:, None, None]
    n = d / r[:, :, 0]
    c = np.einsum("ki,ki->k", o, n)[:, None, None]
    nn = n[:, :, None] * n[:, None, :]
    dn = (np.eye(3)[None] - nn) / r  # ∂ν/∂p
    on = o[:, :, None] * n[:, None, :]
    hessian = np.zeros((o.shape[0], 6, 6))
    hessian[:, :3, 3:] = hessian[:, 3:, :3] = dn
    hessian[:, 3:, 3:] = (3 * c * nn - on - np.swapaxes(on, 1, 2)) / r**2
    hessian[:, 3:, 3:] -= c / r**2 * np.eye(3)
    gradient = np.hstack([n, (o[:, None, :] @ dn)[:, 0]])
    return Derivatives(c[:, 0, 0], gradient, hessian)


def alignment(surface: Plane | Sphere, o: NDArray, p: NDArray) -> Derivatives:
    """cos(π − θ) = oᵀν(p) of Eq. 2.5.9 (ν the outward unit normal, o a unit axis).

    Derivatives are with respect to the stacked (o, p) ∈ ℝ⁶. Minimising it turns o against
    the normal, i.e. into the surface.
    """
    if isinstance(surface, Plane):
        return _plane_alignment(surface, o, p)
    return _sphere_alignment(surface, o, p)
