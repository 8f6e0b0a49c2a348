"""C²-smooth interpolation on SO(3) by rolling and wrapping: algorithm A3.1 (thesis §3.3.3).

Given keyframes R₀ … Rₙ at strictly increasing times t₀ < … < tₙ and end velocities
ξ₀ ∈ T_{R₀}SO₃, ξₙ ∈ T_{Rₙ}SO₃, :class:`RollingInterpolator` builds

1. a chart φ adapted to R₀ (Eq. 3.3.16/3.3.17, :mod:`wam_interp.charts`);
2. the rolling map r(τ) along the geodesic from R₀ to Rₙ, τ = t − t₀, T = tₙ − t₀
   (Eqs. 3.3.18–3.3.23, :mod:`wam_interp.rolling`);
3. the unwrapped data (Eqs. 3.3.24–3.3.25)
   r_k = φ(r(τ_k)∘R_k − α_dev(τ_k) + R₀) + α_dev(τ_k) − R₀,
   η₀ = ξ₀ + R₀, ηₙ = r(T)∘(ξₙ + Rₙ);
4. the clamped cubic spline β through r_k (Eq. 3.3.26), with scipy's ``CubicSpline``;
5. the wrapped curve γ(t) = r(τ)⁻¹∘(φ⁻¹(β(t) − α_dev(τ) + R₀) + α_dev(τ) − R₀) (step 7).

End derivatives of β. The η of Eq. 3.3.25 are points of the affine tangent space; the
velocity they stand for is their offset from the unwrapped keyframe, β̇(t₀) = η₀ − r₀ = ξ₀
and β̇(tₙ) = ηₙ − rₙ = U(T) ξₙ V(T)ᵀ. Differentiating step 7 at the ends (using C2 and
φ⁻¹ having unit derivative at R₀) shows that exactly these give γ̇(t₀) = ξ₀, γ̇(tₙ) = ξₙ.
The coefficients printed in Eqs. 3.4.10–3.4.11 use the skew part of ηₙ itself (5 + π/2
instead of 5 about z) and so do not meet γ̇(T) = ξₙ.

Evaluation uses the closed form in coordinates: with β(t) = R₀ + R₀ hat(b(t)),
E(τ) = V(τ) = e^{τ hat(R₀ᵀω_Ω)/2} and ψ = φ⁻¹ at the identity,
γ(t) = R₀ E(τ) ψ(b(t) − τ R₀ᵀω_Ω) E(τ), where hat(ω_Ω) = Ω. Its world-frame angular
velocity ω (hat(ω) = γ̇γᵀ, the convention ξ = hat(ω)R of Eq. 3.4.1) and acceleration ω̇ are
composed analytically from the chart's rates; nothing is differentiated numerically.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation

from wam_interp import checks, so3
from wam_interp.charts import get_chart, pull_back
from wam_interp.rolling import RollingMap

# Keyframes whose ‖RᵀR − I‖ exceeds this are not rotations.
_ROTATION_TOLERANCE = 1e-6
# Gauss-Legendre nodes per knot interval for the acceleration cost.
_COST_NODES = 16


class OrientationSamples(NamedTuple):
    """γ(t) as matrices (..., 3, 3), world-frame ω(t) and ω̇(t) as (..., 3)."""

    rotations: NDArray
    angular_velocity: NDArray
    angular_acceleration: NDArray


class RollingInterpolator:
    """The C² curve γ of A3.1 through ``rotations`` at ``times`` with the given end velocities.

    ``rotations``: (n+1, 3, 3) rotation matrices or a scipy ``Rotation``; ``times``: (n+1,)
    strictly increasing; ``initial_velocity``/``final_velocity``: world-frame angular
    velocities ω (3,), meaning ξ = hat(ω) R (Eq. 3.4.1), or tangent vectors ξ (3, 3);
    ``chart``: "exp" (φ, Eq. 3.3.2) or "gram_schmidt" (φ_GS, Eqs. 3.3.4–3.3.6).

    Raises ``ValueError`` naming the argument at fault; a keyframe outside the chart's domain
    raises :class:`wam_interp.so3.OutsideDomainError` (a ``ValueError``) naming its index.
    """

    def __init__(
        self,
        rotations: ArrayLike | Rotation,
        times: ArrayLike,
        initial_velocity: ArrayLike,
        final_velocity: ArrayLike,
        chart: str = "exp",
    ) -> None:
        R = _rotation_matrices(rotations)
        self.times = checks.knot_times(times, R.shape[0])
        self.chart = get_chart(chart)
        self.R0 = R[0]
        self.initial_omega = _angular_velocity("initial_velocity", initial_velocity, R[0])
        self.final_omega = _angular_velocity("final_velocity", final_velocity, R[-1])
        tau = self.times - self.times[0]
        try:
            self.rolling = RollingMap(R[0], R[-1], tau[-1])
        except so3.OutsideDomainError as err:
            raise so3.OutsideDomainError(
                f"rotations: last keyframe relative to first: {err}"
            ) from None
        self.unwrapped_keyframes = np.stack(
            [self._unwrap(k, tk, Rk) for k, (tk, Rk) in enumerate(zip(tau, R, strict=True))]
        )
        xi0 = so3.hat(self.initial_omega) @ R[0]
        xin = so3.hat(self.final_omega) @ R[-1]
        #: η₀ and ηₙ of Eq. 3.3.25 (points of T^aff_{R₀}SO₃).
        self.eta_initial = xi0 + R[0]
        self.eta_final = self.rolling.act(tau[-1], xin + R[-1])
        self.spline = CubicSpline(
            self.times,
            self._coordinates(self.unwrapped_keyframes - self.R0),
            bc_type=(
                (1, self._coordinates(self.eta_initial - self.unwrapped_keyframes[0])),
                (1, self._coordinates(self.eta_final - self.unwrapped_keyframes[-1])),
            ),
        )

    def _unwrap(self, k: int, tau: float, Rk: NDArray) -> NDArray:
        """r_k of Eq. 3.3.24."""
        shift = self.rolling.development(tau) - self.R0
        try:
            return pull_back(self.chart, self.R0, self.rolling.act(tau, Rk) - shift) + shift
        except so3.OutsideDomainError as err:
            raise so3.OutsideDomainError(f"rotations[{k}]: rolled keyframe {err}") from None

    def _coordinates(self, p: NDArray) -> NDArray:
        """b with p − R₀ = R₀ hat(b) for offsets p − R₀ in T_{R₀}SO₃ (b is body-frame)."""
        return so3.vee(self.R0.T @ p)

    def _chart_argument(
        self, t: ArrayLike
    ) -> tuple[NDArray, tuple[NDArray, NDArray, NDArray], NDArray]:
        t = checks.sample_times(t, self.times[0], self.times[-1])
        tau = t - self.times[0]
        return (
            t,
            self.rolling.half_rotation_rates(tau),
            self.spline(t) - np.multiply.outer(tau, self.rolling.omega_body),
        )

    def __call__(self, t: ArrayLike, order: int = 0) -> NDArray:
        """γ(t) (order 0, matrices (..., 3, 3)), ω(t) (order 1) or ω̇(t) (order 2), world frame."""
        if order == 0:
            _, (E, _, _), c = self._chart_argument(t)
            return self.R0 @ E @ self.chart.inverse(c) @ E
        if order in (1, 2):
            return self.evaluate(t)[order]
        raise ValueError(f"order: expected 0, 1 or 2, got {order}")

    def evaluate(self, t: ArrayLike) -> OrientationSamples:
        """γ(t), ω(t), ω̇(t) in one pass (step 7 differentiated in closed form)."""
        t, half, c = self._chart_argument(t)
        c_dot = self.spline(t, 1) - self.rolling.omega_body
        psi = self.chart.inverse_rates(c, c_dot, self.spline(t, 2))
        A, w, w_dot = so3.compose(so3.compose(half, psi), half)
        return OrientationSamples(self.R0 @ A, w @ self.R0.T, w_dot @ self.R0.T)

    def tangent(self, t: ArrayLike) -> NDArray:
        """γ̇(t) = hat(ω(t)) γ(t) ∈ T_{γ(t)}SO₃."""
        R, w, _ = self.evaluate(t)
        return so3.hat(w) @ R

    def acceleration_cost(self) -> float:
        """∫ ‖ω̇‖² dt over [t₀, tₙ] (the performance index discussed in §3.5)."""
        return acceleration_cost(lambda t: self(t, 2), self.times)


def acceleration_cost(angular_acceleration, knots: NDArray) -> float:
    """∫ ‖ω̇‖² dt by Gauss-Legendre quadrature on each interval between ``knots``.

    ``angular_acceleration(t)`` must be smooth inside each interval (true for splines).
    """
    nodes, weights = np.polynomial.legendre.leggauss(_COST_NODES)
    left, right = knots[:-1, None], knots[1:, None]
    t = 0.5 * (left + right) + 0.5 * (right - left) * nodes
    accel = angular_acceleration(t.ravel()).reshape(*t.shape, 3)
    return float(np.sum(0.5 * (right - left) * weights * np.sum(accel**2, axis=-1)))


def _rotation_matrices(rotations: ArrayLike | Rotation) -> NDArray:
    if isinstance(rotations, Rotation):
        return np.atleast_3d(rotations.as_matrix()).reshape(-1, 3, 3)
    R = checks.finite_array("rotations", rotations, (None, 3, 3))
    bad = np.flatnonzero(
        (so3.orthonormality_error(R) > _ROTATION_TOLERANCE) | (np.linalg.det(R) <= 0.0)
    )
    if bad.size:
        raise ValueError(f"rotations[{bad[0]}]: not a rotation matrix")
    return R


def _angular_velocity(name: str, velocity: ArrayLike, R: NDArray) -> NDArray:
    """ω from ω (3,) or from ξ = hat(ω) R ∈ T_R SO₃ (3, 3)."""
    v = np.asarray(velocity, dtype=float)
    if v.shape == (3, 3):
        xi = checks.finite_array(name, v, (3, 3))
        W = xi @ R.T
        if np.linalg.norm(W + W.T) > _ROTATION_TOLERANCE * max(1.0, np.linalg.norm(W)):
            raise ValueError(f"{name}: not tangent to SO(3) at its keyframe")
        return so3.vee(W)
    return checks.finite_array(name, v, (3,))
