"""Rolling SO(3) on its affine tangent space at R₀ along the geodesic to Rₙ (thesis §3.3.2).

The rolling curve is α(τ) = e^{τΩ} R₀ with Ω = log(Rₙ R₀ᵀ)/T (Eqs. 3.3.18–3.3.19), and the
rolling map without slipping or twisting is r(τ) = (U, V, X) (Eq. 3.3.21, derived in
appendix B, Eq. B.2.9)::

    U(τ) = e^{−τΩ/2},   V(τ) = R₀ᵀ e^{τΩ/2} R₀,   X(τ) = τ Ω R₀,

acting on p ∈ ℝ^{3×3} by r∘p = U p Vᵀ + X and r⁻¹∘p = Uᵀ(p − X)V (Eq. 3.3.22). The
development of α is α_dev(τ) = R₀ + τΩR₀ (Eq. 3.3.23). Here τ is time since the first
keyframe. Eq. 3.4.5 of the example prints U = e^{−tΩ}, V = e^{tΩ} without the factor 1/2;
that contradicts Eq. 3.3.21 and B.2.9, and with it r∘α = e^{−tΩ} + tΩ would not be the
development I₃ + tΩ printed in Eq. 3.4.6, so it is a misprint.

Velocities are carried by the linear part of the action: a tangent vector ξ at α(τ) rolls
to U ξ Vᵀ at α_dev(τ) (the rolling has zero velocity at the contact point, condition C2).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wam_interp import so3


class RollingMap:
    """r(τ) = (U(τ), V(τ), X(τ)) rolling SO(3) from R₀ towards Rₙ in time T (Eq. 3.3.21)."""

    def __init__(self, R0: ArrayLike, Rn: ArrayLike, duration: float) -> None:
        self.R0 = np.asarray(R0, dtype=float)
        self.duration = float(duration)
        #: ω with hat(ω) = Ω = log(Rₙ R₀ᵀ)/T (Eq. 3.3.19), world frame.
        self.omega = so3.log(np.asarray(Rn, dtype=float) @ self.R0.T) / self.duration
        #: R₀ᵀ ω: the same rotation rate seen from R₀, so that V(τ) = e^{τ hat(omega_body)/2}.
        self.omega_body = self.R0.T @ self.omega

    def U(self, tau: ArrayLike) -> NDArray:  # noqa: N802 (thesis notation)
        return so3.exp(-0.5 * np.multiply.outer(tau, self.omega))

    def V(self, tau: ArrayLike) -> NDArray:  # noqa: N802
        return so3.exp(0.5 * np.multiply.outer(tau, self.omega_body))

    def X(self, tau: ArrayLike) -> NDArray:  # noqa: N802
        return np.multiply.outer(tau, so3.hat(self.omega) @ self.R0)

    def rolling_curve(self, tau: ArrayLike) -> NDArray:
        """α(τ) = e^{τΩ} R₀ (Eq. 3.3.18)."""
        return so3.exp(np.multiply.outer(tau, self.omega)) @ self.R0

    def development(self, tau: ArrayLike) -> NDArray:
        """α_dev(τ) = r(τ)∘α(τ) = R₀ + τΩR₀ (Eq. 3.3.23)."""
        return self.R0 + self.X(tau)

    def act(self, tau: ArrayLike, p: ArrayLike) -> NDArray:
        """r(τ)∘p = U p Vᵀ + X (Eq. 3.3.22)."""
        return self.U(tau) @ p @ np.swapaxes(self.V(tau), -1, -2) + self.X(tau)

    def act_inverse(self, tau: ArrayLike, p: ArrayLike) -> NDArray:
        """r(τ)⁻¹∘p = Uᵀ (p − X) V (Eq. 3.3.22)."""
        return np.swapaxes(self.U(tau), -1, -2) @ (p - self.X(tau)) @ self.V(tau)

    def act_on_velocity(self, tau: ArrayLike, xi: ArrayLike) -> NDArray:
        """Linear part U ξ Vᵀ of r(τ): the rolled image of a tangent vector ξ."""
        return self.U(tau) @ xi @ np.swapaxes(self.V(tau), -1, -2)

    def half_rotation_rates(self, tau: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """V(τ) = R₀ᵀ U(τ)ᵀ R₀ = e^{τ hat(ω_b)/2} with its constant world-frame rate ω_b/2."""
        half = 0.5 * self.omega_body
        rate = np.broadcast_to(half, (*np.shape(tau), 3))
        return so3.exp(np.multiply.outer(tau, half)), rate, np.zeros_like(rate)
