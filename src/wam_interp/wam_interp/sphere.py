"""C²-smooth interpolation on a 2-sphere by rolling and wrapping (Hüper & Silva Leite, [31]).

The planner uses it for the end-effector position on a spherical work surface (example 2.3)::

    from wam_interp.sphere import SphereInterpolator

    curve = SphereInterpolator(points, times, initial_velocity, final_velocity,
                               center=(0.0, 0.0, 0.0), radius=0.3)
    p = curve(t)                 # (m, 3) positions, on the sphere to machine precision
    v = curve(t, 1)              # (m, 3) velocities ṗ(t)
    a = curve(t, 2)              # (m, 3) accelerations p̈(t)
    p, v, a = curve.evaluate(t)  # all three in one pass

``points`` (k, 3) lie on the sphere, ``times`` (k,) increase strictly (any t₀), the end
velocities (3,) are tangent to the sphere at the first and last point. Arguments that are
off the sphere or not tangent by more than 1e-6 (relative) raise ``ValueError``; smaller
deviations are projected away.

Construction, on the unit sphere u = (p − centre)/radius, mirroring A3.1 for SO(3):
the rolling curve is the geodesic α(τ) = e^{τ hat(a)} u₀ from u₀ to uₙ (τ = t − t₀), and
the rolling map without slipping or twisting is r(τ) = (e^{−τ hat(a)}, τ a × u₀), acting by
r∘x = e^{−τ hat(a)} x + τ a × u₀, with development α_dev(τ) = u₀ + τ a × u₀. The chart is the
sphere's exponential map at u₀: φ⁻¹(u₀ + v) = cos‖v‖ u₀ + sin‖v‖ v/‖v‖ for v ⊥ u₀, written
as e^{hat(u₀ × v)} u₀, so the tangent plane is coordinatized by w = u₀ × v. Keyframes unwrap
to φ(r(τ_k)∘u_k − α_dev(τ_k) + u₀) + α_dev(τ_k) − u₀, end velocities by the linear part of
r; a clamped cubic spline interpolates them and the result wraps back as
γ(t) = r(τ)⁻¹∘(φ⁻¹(β(t) − α_dev(τ) + u₀) + α_dev(τ) − u₀) = e^{τ hat(a)} e^{hat(β_w(t) − τa)} u₀,
i.e. a rotation of u₀, which keeps γ on the sphere to rounding. Derivatives are analytic.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicSpline

from wam_interp import checks, so3
from wam_interp.charts import EXP_MARGIN, ExponentialChart

_ON_SPHERE_TOLERANCE = 1e-6


class SphereSamples(NamedTuple):
    """Positions, velocities and accelerations, each (..., 3)."""

    positions: NDArray
    velocities: NDArray
    accelerations: NDArray


def sphere_log(u0: NDArray, x: NDArray) -> NDArray:
    """w = θ (u₀ × x)/‖u₀ × x‖: chart coordinates of unit x (e^{hat(w)} u₀ = x, ‖w‖ < π)."""
    cross = np.cross(u0, x)
    sin = np.linalg.norm(cross, axis=-1)
    theta = np.arctan2(sin, np.einsum("...i,...i->...", u0, x))
    if np.any(theta > np.pi - EXP_MARGIN):
        raise so3.OutsideDomainError("antipodal to the first point, outside the chart domain")
    ratio = np.where(sin < 1e-8, 1.0 + theta**2 / 6.0, theta / np.where(sin < 1e-8, 1.0, sin))
    return ratio[..., None] * cross


class SphereInterpolator:
    """C² curve on the sphere through ``points`` at ``times`` with given end velocities."""

    def __init__(
        self,
        points: ArrayLike,
        times: ArrayLike,
        initial_velocity: ArrayLike,
        final_velocity: ArrayLike,
        center: ArrayLike = (0.0, 0.0, 0.0),
        radius: float = 1.0,
    ) -> None:
        self.center = checks.finite_array("center", center, (3,))
        self.radius = float(radius)
        if not np.isfinite(self.radius) or self.radius <= 0.0:
            raise ValueError("radius: must be positive and finite")
        u = self._unit_points(checks.finite_array("points", points, (None, 3)))
        self.times = checks.knot_times(times, u.shape[0])
        v0 = self._tangent("initial_velocity", initial_velocity, u[0])
        vn = self._tangent("final_velocity", final_velocity, u[-1])
        self.u0 = u[0]
        tau = self.times - self.times[0]
        try:
            #: Angular velocity a of the geodesic rolling curve α(τ) = e^{τ hat(a)} u₀.
            self.axis_rate = sphere_log(u[0], u[-1]) / tau[-1]
        except so3.OutsideDomainError as err:
            raise so3.OutsideDomainError(f"points[-1]: {err}") from None
        unwrapped = [self._unwrap(k, tk, uk) for k, (tk, uk) in enumerate(zip(tau, u, strict=True))]
        rolled_vn = so3.exp(-tau[-1] * self.axis_rate) @ vn
        self.spline = CubicSpline(
            self.times,
            np.stack(unwrapped),
            bc_type=((1, np.cross(u[0], v0)), (1, np.cross(u[0], rolled_vn))),
        )
        self._chart = ExponentialChart()

    def _unit_points(self, points: NDArray) -> NDArray:
        offsets = (points - self.center) / self.radius
        norms = np.linalg.norm(offsets, axis=-1)
        bad = np.flatnonzero(np.abs(norms - 1.0) > _ON_SPHERE_TOLERANCE)
        if bad.size:
            raise ValueError(f"points[{bad[0]}]: not on the sphere (|p - c|/r = {norms[bad[0]]})")
        return offsets / norms[:, None]

    def _tangent(self, name: str, velocity: ArrayLike, u: NDArray) -> NDArray:
        """Unit-sphere velocity from a velocity (3,) tangent to the sphere at radius·u."""
        v = checks.finite_array(name, velocity, (3,)) / self.radius
        normal = float(v @ u)
        if abs(normal) > _ON_SPHERE_TOLERANCE * max(1.0, float(np.linalg.norm(v))):
            raise ValueError(f"{name}: not tangent to the sphere (normal part {normal})")
        return v - normal * u

    def _unwrap(self, k: int, tau: float, uk: NDArray) -> NDArray:
        """Chart coordinates of φ(r(τ_k)∘u_k − α_dev(τ_k) + u₀) + α_dev(τ_k) − u₀."""
        try:
            return sphere_log(self.u0, so3.exp(-tau * self.axis_rate) @ uk) + tau * self.axis_rate
        except so3.OutsideDomainError as err:
            raise so3.OutsideDomainError(f"points[{k}]: rolled point {err}") from None

    def __call__(self, t: ArrayLike, order: int = 0) -> NDArray:
        """Positions (order 0), velocities (1) or accelerations (2) at times ``t``."""
        if order not in (0, 1, 2):
            raise ValueError(f"order: expected 0, 1 or 2, got {order}")
        return self.evaluate(t)[order]

    def evaluate(self, t: ArrayLike) -> SphereSamples:
        """p(t), ṗ(t), p̈(t): γ = Γu₀ with Γ = e^{τ hat(a)} e^{hat(c)}, c = β(t) − τa."""
        t = checks.sample_times(t, self.times[0], self.times[-1])
        tau = t - self.times[0]
        c = self.spline(t) - np.multiply.outer(tau, self.axis_rate)
        psi = self._chart.inverse_rates(c, self.spline(t, 1) - self.axis_rate, self.spline(t, 2))
        rate = np.broadcast_to(self.axis_rate, c.shape)
        geodesic = (so3.exp(np.multiply.outer(tau, self.axis_rate)), rate, np.zeros_like(rate))
        G, w, w_dot = so3.compose(geodesic, psi)
        u = G @ self.u0
        u_dot = np.cross(w, u)
        u_ddot = np.cross(w_dot, u) + np.cross(w, u_dot)
        return SphereSamples(
            self.center + self.radius * u, self.radius * u_dot, self.radius * u_ddot
        )
