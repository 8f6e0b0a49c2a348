"""Local diffeomorphisms between SO(3) and its affine tangent space (thesis §3.3.1).

Two charts, each written at the identity in coordinates ``c ∈ ℝ³`` of the affine tangent
space, the point I₃ + hat(c):

* :class:`ExponentialChart` — φ(R) = I₃ + log R, φ⁻¹(I₃ + hat(c)) = e^{hat(c)} (Eq. 3.3.2);
* :class:`GramSchmidtChart` — φ_GS⁻¹(I₃ + hat(c)) = Q, the special orthogonal factor of the
  QR decomposition (I₃ + hat(c)) = Q U with diag(U) > 0 (Eq. 3.3.4), and φ_GS in closed form
  (Eqs. 3.3.5–3.3.6).

A1 step 1 adapts them from I₃ to R₀ by left translation (:func:`pull_back`,
:func:`push_forward`): φ_{R₀}(R) = R₀ φ(R₀ᵀ R), whose image is T^aff_{R₀}SO₃ = {R₀ + R₀ hat(c)}.
For the exponential chart this equals R₀ + log(R R₀ᵀ) R₀ as well.

``inverse_rates`` pushes a coordinate curve c(t) with ċ, c̈ forward and returns the rotation
with its world-frame angular velocity and acceleration, analytically (used by the wrapping
step of A3.1 to differentiate γ in closed form).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wam_interp import so3

# The Gram-Schmidt chart needs R11 > 0 and R11 R22 − R12 R21 > 0 (Eq. 3.3.6); keyframes
# closer than this to its boundary are rejected.
GRAM_SCHMIDT_MARGIN = 1e-6
# The exponential chart rejects rotations within this angle of π (Eq. 3.3.1).
EXP_MARGIN = 1e-6

Rates = tuple[NDArray, NDArray, NDArray]


class Chart(Protocol):
    """A local diffeomorphism SO(3) ⊃ domain → ℝ³ (coordinates of T^aff_{I₃}SO₃)."""

    name: str

    def coordinates(self, R: ArrayLike) -> NDArray: ...

    def inverse(self, c: ArrayLike) -> NDArray: ...

    def inverse_rates(self, c: NDArray, c_dot: NDArray, c_ddot: NDArray) -> Rates: ...


class ExponentialChart:
    """φ and φ⁻¹ of Eq. 3.3.2: the matrix logarithm and exponential."""

    name = "exp"

    def coordinates(self, R: ArrayLike) -> NDArray:
        """vee(log R); raises :class:`so3.OutsideDomainError` for angles near π."""
        return so3.log(R, max_angle=np.pi - EXP_MARGIN)

    def inverse(self, c: ArrayLike) -> NDArray:
        return so3.exp(c)

    def inverse_rates(self, c: NDArray, c_dot: NDArray, c_ddot: NDArray) -> Rates:
        """e^{hat(c)} with ω = J(c) ċ and ω̇ = J(c) c̈ + J̇ ċ, J the left Jacobian of SO(3).

        J = I + a hat(c) + b hat(c)², a = (1 − cos θ)/θ², b = (θ − sin θ)/θ³, θ = ‖c‖, and
        J̇ċ = (a'/θ)(c·ċ)(c × ċ) + (b'/θ)(c·ċ) c × (c × ċ) + b ċ × (c × ċ).
        """
        theta = np.linalg.norm(c, axis=-1)
        a, b, da, db = _jacobian_coefficients(theta)
        c_x_cd = np.cross(c, c_dot)
        c_x_cdd = np.cross(c, c_ddot)
        w = c_dot + a[..., None] * c_x_cd + b[..., None] * np.cross(c, c_x_cd)
        jac_cdd = c_ddot + a[..., None] * c_x_cdd + b[..., None] * np.cross(c, c_x_cdd)
        c_dot_cd = np.einsum("...i,...i->...", c, c_dot)[..., None]
        jdot_cd = (
            da[..., None] * c_dot_cd * c_x_cd
            + db[..., None] * c_dot_cd * np.cross(c, c_x_cd)
            + b[..., None] * np.cross(c_dot, c_x_cd)
        )
        return so3.exp(c), w, jac_cdd + jdot_cd


def _jacobian_coefficients(theta: NDArray) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """a, b of the left Jacobian and a'/θ, b'/θ; Taylor series below θ = 0.25."""
    small = theta < 0.25
    t = np.where(small, 1.0, theta)
    t2 = theta**2
    a = np.where(small, 1 / 2 - t2 / 24 + t2**2 / 720 - t2**3 / 40320, (1 - np.cos(t)) / t**2)
    b = np.where(small, 1 / 6 - t2 / 120 + t2**2 / 5040 - t2**3 / 362880, (t - np.sin(t)) / t**3)
    da = np.where(
        small,
        -1 / 12 + t2 / 180 - t2**2 / 6720 + t2**3 / 453600,
        (t * np.sin(t) - 2 * (1 - np.cos(t))) / t**4,
    )
    db = np.where(
        small,
        -1 / 60 + t2 / 1260 - t2**2 / 60480 + t2**3 / 4989600,
        (t * (1 - np.cos(t)) - 3 * (t - np.sin(t))) / t**5,
    )
    return a, b, da, db


class GramSchmidtChart:
    """φ_GS and φ_GS⁻¹ of Eqs. 3.3.4–3.3.6: the Q factor of I₃ + hat(c) and its inverse."""

    name = "gram_schmidt"

    def coordinates(self, R: ArrayLike) -> NDArray:
        """(x, y, z) of Eq. 3.3.6; raises :class:`so3.OutsideDomainError` outside its domain.

        The formula needs R11 > 0 and R11 R22 − R12 R21 > 0; this is the whole image of
        φ_GS⁻¹, which contains the set 𝒬 of Eq. 3.3.3 (angles below π/2).
        """
        R = np.asarray(R, dtype=float)
        r11 = R[..., 0, 0]
        minor = r11 * R[..., 1, 1] - R[..., 0, 1] * R[..., 1, 0]
        if np.any(r11 <= GRAM_SCHMIDT_MARGIN) or np.any(minor <= GRAM_SCHMIDT_MARGIN):
            raise so3.OutsideDomainError(
                "outside the Gram-Schmidt chart domain: needs R11 > 0 and "
                f"R11 R22 - R12 R21 > 0 (Eq. 3.3.6), got R11 = {np.min(r11):.6g}, "
                f"minor = {np.min(minor):.6g}"
            )
        x = R[..., 2, 1] / (r11 * minor)
        y = -R[..., 2, 0] / r11
        z = R[..., 1, 0] / r11
        return np.stack([x, y, z], axis=-1)

    def inverse(self, c: ArrayLike) -> NDArray:
        return _gram_schmidt(np.eye(3) + so3.hat(c))

    def inverse_rates(self, c: NDArray, c_dot: NDArray, c_ddot: NDArray) -> Rates:
        """Q of M = I + hat(c) with its rates, from M = QU differentiated twice.

        W = Qᵀ Ṁ U⁻¹ = Ω_b + U̇U⁻¹ splits into the body angular velocity Ω_b (skew) and an
        upper-triangular part N, so Ω_b is fixed by the strictly lower part of W. Likewise
        Ẇ = −Ω_b W + Qᵀ M̈ U⁻¹ − W N gives Ω̇_b; world-frame rates are Q ω_b and Q ω̇_b.
        """
        M = np.eye(3) + so3.hat(c)
        Q = _gram_schmidt(M)
        Qt = np.swapaxes(Q, -1, -2)
        U_inv = np.linalg.inv(Qt @ M)
        W = Qt @ so3.hat(c_dot) @ U_inv
        Omega_b = so3.hat(_lower_vee(W))
        W_dot = -Omega_b @ W + Qt @ so3.hat(c_ddot) @ U_inv - W @ (W - Omega_b)
        w = np.einsum("...ij,...j->...i", Q, _lower_vee(W))
        w_dot = np.einsum("...ij,...j->...i", Q, _lower_vee(W_dot))
        return Q, w, w_dot


def _lower_vee(W: NDArray) -> NDArray:
    """vee of the skew matrix whose strictly lower triangle equals that of ``W``."""
    return np.stack([W[..., 2, 1], -W[..., 2, 0], W[..., 1, 0]], axis=-1)


def _gram_schmidt(M: NDArray) -> NDArray:
    """Special orthogonal Q of M = QU (diag U > 0) for det M > 0, by Gram-Schmidt on columns."""
    q1 = M[..., :, 0] / np.linalg.norm(M[..., :, 0], axis=-1, keepdims=True)
    m2 = M[..., :, 1]
    u2 = m2 - np.einsum("...i,...i->...", q1, m2)[..., None] * q1
    q2 = u2 / np.linalg.norm(u2, axis=-1, keepdims=True)
    return np.stack([q1, q2, np.cross(q1, q2)], axis=-1)


CHARTS: dict[str, Chart] = {"exp": ExponentialChart(), "gram_schmidt": GramSchmidtChart()}


def get_chart(name: str) -> Chart:
    """The chart called ``name`` ("exp" or "gram_schmidt")."""
    try:
        return CHARTS[name]
    except KeyError:
        raise ValueError(f"unknown chart {name!r}: expected one of {sorted(CHARTS)}") from None


def pull_back(chart: Chart, R0: NDArray, R: ArrayLike) -> NDArray:
    """φ adapted to R₀: the point R₀ + R₀ hat(c(R₀ᵀR)) of T^aff_{R₀}SO₃ (A3.1 step 1)."""
    return R0 + R0 @ so3.hat(chart.coordinates(R0.T @ np.asarray(R, dtype=float)))


def push_forward(chart: Chart, R0: NDArray, p: ArrayLike) -> NDArray:
    """φ⁻¹ adapted to R₀: R₀ φ⁻¹(I₃ + R₀ᵀ(p − R₀)) for p in T^aff_{R₀}SO₃."""
    return R0 @ chart.inverse(so3.vee(R0.T @ (np.asarray(p, dtype=float) - R0)))
