"""The WAM's cost terms (Eq. 2.5.8) and surface constraint (Eq. 2.5.6) through its kinematics.

J = ∫ w cos(π − θ) + α ṗᵀṗ + β q̇ᵀq̇ + γ q̈ᵀq̈ dt: the speed terms α‖ṗ‖² = α‖J(q)q̇‖² and β‖q̇‖²
form L₁ (midpoint rule), the position-only alignment term (Eq. 2.5.9) and γ‖q̈‖² form L₂
(trapezoidal rule, at the knots where the constraints are also evaluated). All derivatives
are exact, composed from :mod:`wam_planner.kinematics` by the chain rule.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from wam_planner.kinematics import WamKinematics
from wam_planner.problem import Derivatives
from wam_planner.surfaces import Plane, Sphere, alignment


def _compose(outer: Derivatives, first: NDArray, second: NDArray) -> Derivatives:
    """g(q) = φ(x(q)): ∇g = Xᵀ∇φ, ∇²g = Xᵀ∇²φX + Σₗ ∂φ/∂xₗ ∇²xₗ (X = ∂x/∂q)."""
    gradient = np.einsum("kl,klq->kq", outer.gradient, first)
    hessian = np.swapaxes(first, 1, 2) @ outer.hessian @ first  # (a 3-operand einsum: 8× slower)
    hessian += np.einsum("kl,klqr->kqr", outer.gradient, second)
    return Derivatives(outer.value, gradient, hessian)


class EndEffectorSpeed:
    """α ṗᵀṗ with ṗ = J(q) q̇ (Eqs. 2.2.9, 2.5.8), an L₁ term in (q, q̇)."""

    def __init__(self, kinematics: WamKinematics, weight: float) -> None:
        self.kinematics, self.weight = kinematics, float(weight)

    def __call__(self, t: NDArray, q: NDArray, v: NDArray) -> Derivatives:
        kin = self.kinematics.evaluate(q, third_order=True, axis=False)
        nq = q.shape[1]
        pd = np.einsum("kiq,kq->ki", kin.jacobian, v)  # ṗ
        dpd = np.einsum("kiqj,kj->kiq", kin.hessian, v)  # ∂ṗ/∂q
        count = q.shape[0]  # ∂²ṗ/∂q²:
        ddpd = (kin.third.reshape(count, -1, nq) @ v[:, :, None]).reshape(count, 3, nq, nq)
        w2 = 2.0 * self.weight
        gradient = np.hstack(
            [w2 * np.einsum("ki,kiq->kq", pd, dpd), w2 * np.einsum("ki,kiq->kq", pd, kin.jacobian)]
        )
        hessian = np.empty((q.shape[0], 2 * nq, 2 * nq))
        hessian[:, :nq, :nq] = w2 * (
            np.einsum("kiq,kir->kqr", dpd, dpd) + np.einsum("ki,kiqr->kqr", pd, ddpd)
        )
        hessian[:, :nq, nq:] = w2 * (
            np.einsum("kiq,kij->kqj", dpd, kin.jacobian)
            + np.einsum("ki,kiqj->kqj", pd, kin.hessian)
        )
        hessian[:, nq:, :nq] = np.swapaxes(hessian[:, :nq, nq:], 1, 2)
        hessian[:, nq:, nq:] = w2 * np.einsum("kiq,kir->kqr", kin.jacobian, kin.jacobian)
        return Derivatives(self.weight * np.einsum("ki,ki->k", pd, pd), gradient, hessian)


class NormalAlignment:
    """w cos(π − θ(q)) of Eq. 2.5.9, an L₂ term that depends on q only."""

    def __init__(self, kinematics: WamKinematics, surface: Plane | Sphere, weight: float) -> None:
        self.kinematics, self.surface, self.weight = kinematics, surface, float(weight)

    def __call__(self, t: NDArray, q: NDArray, a: NDArray) -> Derivatives:
        kin = self.kinematics.evaluate(q)
        outer = alignment(self.surface, kin.axis, kin.position)
        first = np.concatenate([kin.axis_jacobian, kin.jacobian], axis=1)
        second = np.concatenate([kin.axis_hessian, kin.hessian], axis=1)
        d = _compose(outer, first, second)
        count, nq = q.shape
        gradient = np.zeros((count, 2 * nq))
        gradient[:, :nq] = self.weight * d.gradient
        hessian = np.zeros((count, 2 * nq, 2 * nq))
        hessian[:, :nq, :nq] = self.weight * d.hessian
        return Derivatives(self.weight * d.value, gradient, hessian)


class SurfaceConstraint:
    """C(q) = S(κₚ(q)) = 0: the end-effector on the surface (Eqs. 2.2.2, 2.5.6)."""

    def __init__(self, kinematics: WamKinematics, surface: Plane | Sphere) -> None:
        self.kinematics, self.surface = kinematics, surface

    def __call__(self, q: NDArray) -> Derivatives:
        kin = self.kinematics.evaluate(q)
        return _compose(self.surface(kin.position), kin.jacobian, kin.hessian)

    def first_order(self, q: NDArray) -> tuple[NDArray, NDArray]:
        """C and ∇C only (no second-order kinematics), for the restoration steps."""
        p, jacobian, _, _ = self.kinematics.first_order(q)
        outer = self.surface(p)
        return outer.value, np.einsum("kl,klq->kq", outer.gradient, jacobian)
