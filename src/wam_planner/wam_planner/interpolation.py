"""A2.3: interpolation of the knots that keeps the end-effector on the surface.

1. q_org: clamped cubic spline through the knots q_k (end velocities ξ₀, ξₙ);
2. the end-effector path p(t) through p_k = κₚ(q_k), on the surface: on a sphere by the
   rolling-and-wrapping interpolation of ``wam_interp.sphere``, on a plane by a clamped cubic
   spline in plane coordinates;
3. the Newton–Raphson correction of Eq. 2.4.10, position only (the 4-DOF WAM can track p but
   not R): q ← q + J′(q)† (p(t) − κₚ(q)) with J′ the linear rows of the Jacobian of Eq. 2.4.11
   (the velocity of the tip point itself), repeated until ‖p(t) − κₚ(q)‖ ≤ tolerance.

Velocities and accelerations are those of q_org moved, with minimal norm, onto the surface's
tangent: q̇ = q̇_org + J†(ṗ − J q̇_org), q̈ = q̈_org + J†(p̈ − J̇q̇ − J q̈_org), so that J q̇ = ṗ
and J q̈ + J̇ q̇ = p̈ hold at every sample.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline

from wam_interp.sphere import SphereInterpolator
from wam_planner.kinematics import WamKinematics
from wam_planner.surfaces import Plane, Sphere

HALVINGS = 10  # step halvings per Newton–Raphson iteration of Eq. 2.4.10


class InterpolationError(RuntimeError):
    """The Newton–Raphson correction of Eq. 2.4.10 did not reach its tolerance."""


class Samples(NamedTuple):
    """The sampled joint trajectory and its largest distance from the surface (m)."""

    times: NDArray
    positions: NDArray
    velocities: NDArray
    accelerations: NDArray
    max_violation: float


def surface_path(
    surface: Plane | Sphere, points: NDArray, times: NDArray, v0: NDArray, vn: NDArray, t: NDArray
) -> tuple[NDArray, NDArray, NDArray]:
    """p, ṗ, p̈ at ``t`` of the on-surface interpolation of ``points`` (A2.3 step 2)."""
    points = surface.project(points)
    if isinstance(surface, Sphere):
        normals = surface.normals(points[[0, -1]])
        v0 = v0 - (v0 @ normals[0]) * normals[0]
        vn = vn - (vn @ normals[1]) * normals[1]
        curve = SphereInterpolator(points, times, v0, vn, surface.center, surface.radius)
        return curve.evaluate(t)
    spline = CubicSpline(
        times,
        surface.coordinates(points),
        bc_type=((1, surface.coordinates(v0[None])[0]), (1, surface.coordinates(vn[None])[0])),
    )
    return (
        surface.point(spline(t)),
        spline(t, 1) @ surface.basis,
        spline(t, 2) @ surface.basis,
    )


def _newton_raphson(
    kinematics: WamKinematics, q: NDArray, p: NDArray, tolerance: float, max_iterations: int
) -> NDArray:
    """Eq. 2.4.10 at every sample: q ← q + δ J′(q)†(p − κₚ(q)), until ‖p − κₚ(q)‖ ≤ tolerance.

    δ = 1 (the thesis' step) unless it does not reduce a sample's distance; then δ is halved
    for that sample (near a singular configuration the full step can overshoot).
    """
    position = kinematics.position(q)
    distance = np.linalg.norm(p - position, axis=1)
    for _ in range(max_iterations):
        if np.max(distance) <= tolerance:
            return q
        _, jac, _, _ = kinematics.first_order(q)
        step = np.einsum("kqi,ki->kq", np.linalg.pinv(jac), p - position)
        length = np.ones(len(q))
        for _ in range(HALVINGS):
            trial = q + length[:, None] * step
            trial_distance = np.linalg.norm(p - kinematics.position(trial), axis=1)
            worse = (trial_distance >= distance) & (distance > tolerance)
            if not np.any(worse):
                break
            length[worse] *= 0.5
        q = np.where(worse[:, None], q, trial)
        position = kinematics.position(q)
        distance = np.linalg.norm(p - position, axis=1)
    if np.max(distance) <= tolerance:
        return q
    raise InterpolationError(
        f"Eq. 2.4.10 correction left {np.max(distance):.3g} m after {max_iterations} "
        "iterations (too few knots, or the path crosses a singular configuration?)"
    )


def interpolate(
    kinematics: WamKinematics,
    surface: Plane | Sphere | None,
    times: NDArray,
    knots: NDArray,
    xi0: NDArray,
    xin: NDArray,
    t: NDArray,
    tolerance: float = 1e-9,
    max_iterations: int = 20,
) -> Samples:
    """Sample the A2.3 trajectory through ``knots`` at ``t``."""
    spline = CubicSpline(times, knots, bc_type=((1, xi0), (1, xin)))
    q, qd, qdd = spline(t), spline(t, 1), spline(t, 2)
    if surface is None:
        return Samples(t, q, qd, qdd, 0.0)
    _, jac0, _, _ = kinematics.first_order(knots[[0, -1]])
    p, pd, pdd = surface_path(
        surface, kinematics.position(knots), times, jac0[0] @ xi0, jac0[1] @ xin, t
    )
    q = _newton_raphson(kinematics, q, p, tolerance, max_iterations)
    kin = kinematics.evaluate(q)
    pinv = np.linalg.pinv(kin.jacobian)
    qd = qd + np.einsum("kqi,ki->kq", pinv, pd - np.einsum("kiq,kq->ki", kin.jacobian, qd))
    drift = np.einsum("kiqr,kq,kr->ki", kin.hessian, qd, qd)
    residual = pdd - drift - np.einsum("kiq,kq->ki", kin.jacobian, qdd)
    qdd = qdd + np.einsum("kqi,ki->kq", pinv, residual)
    violation = float(np.max(np.abs(surface(kin.position).value)))
    return Samples(t, q, qd, qdd, violation)
