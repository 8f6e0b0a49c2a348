"""A2.3: interpolation of the knots that keeps the end-effector on the surface.

1. q_org: clamped cubic spline through the knots q_k (end velocities ξ₀, ξₙ);
2. the end-effector path p(t) through p_k = κₚ(q_k), on the surface: on a sphere by the
   rolling-and-wrapping interpolation of ``wam_interp.sphere``, on a plane by a clamped cubic
   spline in plane coordinates;
3. the correction of Eq. 2.4.10, position only (the 4-DOF WAM can track p but not R), done
   on one branch of the self-motion: q(t) is the configuration on κₚ(q) = p(t) closest to
   q_org(t), followed by continuation along t from q₀ with damped least squares, and q̇, q̈
   are the time derivatives of that q(t) (implicit-function theorem), see
   :mod:`wam_planner.lifting`. At the ends q = q_org, so the knots q₀, qₙ and the
   velocities ξ₀, ξₙ are kept.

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
from wam_planner.lifting import LiftError, LiftSettings, Path, continuation, correct
from wam_planner.surfaces import Plane, Sphere

COARSE_PER_INTERVAL = 2  # continuation points per knot interval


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
        fine = np.linspace(times[0], times[-1], COARSE_PER_INTERVAL * (len(times) - 1) + 1)
        try:
            self.coarse = continuation(
                kinematics, self.target, self.reference, fine, knots[0], settings
            )
        except LiftError as err:
            raise InterpolationError(f"Eq. 2.4.10 correction: {err}") from None
        end = float(np.max(np.abs(self.coarse.positions[-1] - knots[-1])))
        if end > 1e-6:
            raise InterpolationError(
                f"Eq. 2.4.10 correction ends {end:.3g} rad from the goal (another branch of "
                "the self-motion)"
            )

    def sample(self, t: NDArray) -> Samples:
        """q, q̇, q̈ at the times ``t`` (within the knots' time span)."""
        if self.surface is None:
            return Samples(t, *self.reference(t), 0.0)
        try:
            path = correct(
                self.kinematics, self.target, self.reference, self.coarse, t, self.settings
            )
        except LiftError as err:
            raise InterpolationError(f"Eq. 2.4.10 correction: {err}") from None
        violation = float(
            np.max(np.abs(self.surface(self.kinematics.position(path.positions)).value))
        )
        return Samples(t, path.positions, path.velocities, path.accelerations, violation)


def interpolate(
    kinematics: WamKinematics,
    surface: Plane | Sphere | None,
    times: NDArray,
    knots: NDArray,
    xi0: NDArray,
    xin: NDArray,
    t: NDArray,
) -> Samples:
    """Sample the A2.3 trajectory through ``knots`` at ``t``."""
    return Interpolant(kinematics, surface, times, knots, xi0, xin).sample(t)
