"""A2.3: interpolation of the knots that keeps the end-effector on the surface.

1. q_org: clamped cubic spline through the knots q_k (end velocities ξ₀, ξₙ);
2. the end-effector path p(t) through p_k = κₚ(q_k), on the surface: on a sphere by the
   rolling-and-wrapping interpolation of ``wam_interp.sphere``, on a plane by a clamped cubic
   spline in plane coordinates;
3. the correction of Eq. 2.4.10, position only (the 4-DOF WAM can track p but not R), done
   on one branch of the self-motion: q(t) is where the self-motion curve of p(t) crosses
   the hyperplane through q_org(t) normal to ν(t), the spline through the null vectors of J
   at the knots; it is followed by continuation along t from q₀ with damped least squares,
   and q̇, q̈ are the time derivatives of that q(t) (implicit-function theorem), see
   :mod:`wam_planner.lifting`. At every knot q = q_k (checked: a mismatch is a change of
   branch), so the ends q₀, qₙ are kept; at the ends q̇ = ξ₀, ξₙ.

:class:`Interpolant` does the sequential part (the continuation on a grid of two points per
knot interval) once; :meth:`Interpolant.sample` then corrects any sample grid at once, so
the time-scaling rounds of the planner resample without repeating it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline

from wam_interp.sphere import SphereInterpolator
from wam_planner.kinematics import WamKinematics
from wam_planner.lifting import (
    LiftError,
    LiftSettings,
    Path,
    continuation,
    correct,
    direction_path,
    null_directions,
)
from wam_planner.surfaces import Plane, Sphere

COARSE_PER_INTERVAL = 2  # continuation points per knot interval
BRANCH_TOLERANCE = 1e-6  # rad, largest distance of the corrected path from a knot


class InterpolationError(RuntimeError):
    """The correction of Eq. 2.4.10 failed (singular configuration, branch change)."""


class Samples(NamedTuple):
    """The sampled joint trajectory and its largest distance from the surface (m)."""

    times: NDArray
    positions: NDArray
    velocities: NDArray
    accelerations: NDArray
    max_violation: float


def surface_path(
    surface: Plane | Sphere, points: NDArray, times: NDArray, v0: NDArray, vn: NDArray
) -> Path:
    """t ↦ (p, ṗ, p̈) of the on-surface interpolation of ``points`` (A2.3 step 2)."""
    points = surface.project(points)
    if isinstance(surface, Sphere):
        normals = surface.normals(points[[0, -1]])
        v0 = v0 - (v0 @ normals[0]) * normals[0]
        vn = vn - (vn @ normals[1]) * normals[1]
        return SphereInterpolator(points, times, v0, vn, surface.center, surface.radius).evaluate
    spline = CubicSpline(
        times,
        surface.coordinates(points),
        bc_type=((1, surface.coordinates(v0[None])[0]), (1, surface.coordinates(vn[None])[0])),
    )

    def evaluate(t: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        return (
            surface.point(spline(t)),
            spline(t, 1) @ surface.basis,
            spline(t, 2) @ surface.basis,
        )

    return evaluate


def spline_path(times: NDArray, knots: NDArray, xi0: NDArray, xin: NDArray) -> Path:
    """t ↦ (q_org, q̇_org, q̈_org) of the clamped cubic spline through the knots (step 1)."""
    spline = CubicSpline(times, knots, bc_type=((1, xi0), (1, xin)))
    return lambda t: (spline(t), spline(t, 1), spline(t, 2))


class Interpolant:
    """The A2.3 trajectory through ``knots`` at ``times`` (with ξ₀, ξₙ) on ``surface``."""

    def __init__(
        self,
        kinematics: WamKinematics,
        surface: Plane | Sphere | None,
        times: NDArray,
        knots: NDArray,
        xi0: NDArray,
        xin: NDArray,
        settings: LiftSettings | None = None,
    ) -> None:
        self.kinematics, self.surface = kinematics, surface
        self.settings = settings = settings or LiftSettings()
        self.reference = spline_path(times, knots, xi0, xin)
        if surface is None:
            return
        _, jac, _, _ = kinematics.first_order(knots[[0, -1]])
        self.target = surface_path(
            surface, kinematics.position(knots), times, jac[0] @ xi0, jac[1] @ xin
        )
        self.direction = direction_path(times, null_directions(kinematics, knots))
        fine = np.linspace(times[0], times[-1], COARSE_PER_INTERVAL * (len(times) - 1) + 1)
        try:
            self.coarse = continuation(
                kinematics, self.target, self.reference, self.direction, fine, knots[0], settings
            )
        except LiftError as err:
            raise InterpolationError(f"Eq. 2.4.10 correction: {err}") from None
        miss = np.max(np.abs(self.coarse.positions[::COARSE_PER_INTERVAL] - knots), axis=1)
        k = int(np.argmax(miss))
        if miss[k] > BRANCH_TOLERANCE:
            raise InterpolationError(
                f"Eq. 2.4.10 correction passes {miss[k]:.3g} rad from knot {k} "
                f"(t={times[k]:.4g} s): another branch of the self-motion"
            )

    def sample(self, t: NDArray) -> Samples:
        """q, q̇, q̈ at the times ``t`` (within the knots' time span)."""
        if self.surface is None:
            return Samples(t, *self.reference(t), 0.0)
        try:
            path = correct(
                self.kinematics,
                self.target,
                self.reference,
                self.direction,
                self.coarse,
                t,
                self.settings,
            )
        except LiftError as err:
            raise InterpolationError(f"Eq. 2.4.10 correction: {err}") from None
        violation = float(
            np.max(np.abs(self.surface(self.kinematics.position(path.positions)).value))
        )
        return Samples(t, path.positions, path.velocities, path.accelerations, violation)
