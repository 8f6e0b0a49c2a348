"""The finite problem P2.6: the discretized objective of Eqs. 2.3.14–2.3.29 and its derivatives.

On the grid t_k = t₀ + k h (Eq. 2.3.6) with midpoints t*_k = t_k + h/2 (Eq. 2.3.11):

* y*_k ≈ (y_k + y_{k+1})/2 and ẏ*_k ≈ (y_{k+1} − y_k)/h (Eqs. 2.3.14–2.3.15, matrices 𝒜, ℬ of
  Eqs. 2.3.20–2.3.21), and ∫L₁ ≈ h Σ_k L₁(t*_k, y*_k, ẏ*_k) (midpoint rule, Eq. 2.3.24);
* ÿ_k by the central difference, at the ends by ξ₀, ξₙ (Eq. 2.3.16, matrices 𝒞, 𝒟 of
  Eqs. 2.3.22–2.3.23), and ∫L₂ by the trapezoidal rule (Eq. 2.3.25, 𝐋₂ of Eq. 2.3.28);
* the multiplier terms h Σ_{k=1}^{n−1} μ_{i,k} Cᵢ(y_k) (Eq. 2.3.29), one μ per constraint
  per interior knot; the boundary points are fixed and must satisfy the constraints.

The unknowns are the interior knots y₁ … y_{n−1}. Each stencil is a fixed sparse linear map
S from the unknowns to the stacked arguments of a term, so the gradient is Sᵀ g and the
Hessian Sᵀ blockdiag(Hₖ) S: banded, with O(n) non-zeros and O(n) assembly cost.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from wam_planner.problem import (
    Constraint,
    Derivatives,
    LagrangianTerm,
    VariationalProblem,
    sum_derivatives,
)


class KnotConstraints(NamedTuple):
    """Constraints at the interior knots: values (n−1, m), gradients (n−1, m, p), Hessians."""

    value: NDArray
    gradient: NDArray
    hessian: NDArray


class Evaluation(NamedTuple):
    """J′ without multiplier terms, its gradient and sparse Hessian, and the constraints."""

    cost: float
    gradient: NDArray
    hessian: sp.csr_matrix
    equalities: KnotConstraints
    inequalities: KnotConstraints


def _difference_matrices(n: int, h: float) -> tuple[sp.csr_matrix, sp.csr_matrix, sp.csr_matrix]:
    """𝒜, ℬ ∈ ℝ^{n×(n+1)} and 𝒞 ∈ ℝ^{(n+1)×(n+1)} of Eqs. 2.3.20–2.3.22."""
    a = sp.diags([0.5, 0.5], [0, 1], shape=(n, n + 1))
    b = sp.diags([-1.0 / h, 1.0 / h], [0, 1], shape=(n, n + 1))
    c = sp.diags([1.0, -2.0, 1.0], [-1, 0, 1], shape=(n + 1, n + 1)).tolil()
    c[0, :2] = [-2.0, 2.0]
    c[n, n - 1 :] = [2.0, -2.0]
    return a.tocsr(), b.tocsr(), (c / h**2).tocsr()


def _block_diagonal(blocks: NDArray) -> sp.bsr_matrix:
    """Block-diagonal sparse matrix from (N, b, b) blocks."""
    count = blocks.shape[0]
    return sp.bsr_matrix(
        (blocks, np.arange(count), np.arange(count + 1)),
        shape=(count * blocks.shape[1], count * blocks.shape[2]),
    )


class _Stencil:
    """z = S x + z_offset for the stacked term arguments (y, ẏ) or (y, ÿ), x the unknowns."""

    def __init__(self, full: sp.spmatrix, offset: NDArray, problem: VariationalProblem, n: int):
        p = problem.dimension
        full = full.tocsc()
        interior = full[:, p : n * p]
        self.matrix = interior.tocsr()
        self.transpose = interior.T.tocsr()
        boundary = full[:, :p] @ problem.y0 + full[:, n * p :] @ problem.yn
        self.offset = boundary + offset
        self.p = p

    def arguments(self, x: NDArray) -> tuple[NDArray, NDArray]:
        z = (self.matrix @ x + self.offset).reshape(-1, 2 * self.p)
        return z[:, : self.p], z[:, self.p :]

    def assemble(self, d: Derivatives, weights: NDArray) -> tuple[float, NDArray, sp.csr_matrix]:
        """Weighted Σ wₖ Lₖ with gradient Sᵀ(w g) and Hessian Sᵀ blockdiag(w H) S."""
        gradient = self.transpose @ (weights[:, None] * d.gradient).reshape(-1)
        blocks = _block_diagonal(weights[:, None, None] * d.hessian)
        hessian = (self.transpose @ blocks @ self.matrix).tocsr()
        return float(weights @ d.value), gradient, hessian


class Discretization:
    """P2.6 for a problem on n time partitions: evaluate J′ and its exact derivatives."""

    def __init__(self, problem: VariationalProblem, n: int) -> None:
        if n < 2:
            raise ValueError(f"need at least 2 time partitions, got {n}")
        self.problem, self.n = problem, n
        p = problem.dimension
        self.h = (problem.tn - problem.t0) / n
        self.times = problem.t0 + self.h * np.arange(n + 1)
        self.midpoint_times = self.times[:-1] + 0.5 * self.h
        a, b, c = _difference_matrices(n, self.h)
        eye = sp.identity(p, format="csr")
        upper = sp.vstack([eye, sp.csr_matrix((p, p))])
        lower = sp.vstack([sp.csr_matrix((p, p)), eye])
        self._velocity = _Stencil(
            sp.kron(a, upper) + sp.kron(b, lower), np.zeros(2 * n * p), problem, n
        )
        offset = np.zeros((n + 1, 2 * p))
        offset[0, p:] = -2.0 / self.h * problem.xi0
        offset[n, p:] = 2.0 / self.h * problem.xin
        self._acceleration = _Stencil(
            sp.kron(sp.identity(n + 1), upper) + sp.kron(c, lower),
            offset.reshape(-1),
            problem,
            n,
        )
        self.midpoint_weights = np.full(n, self.h)
        self.trapezoid_weights = np.full(n + 1, self.h)
        self.trapezoid_weights[[0, n]] = 0.5 * self.h

    @property
    def unknowns(self) -> int:
        """(n − 1) p interior knot coordinates."""
        return (self.n - 1) * self.problem.dimension

    def knots(self, x: NDArray) -> NDArray:
        """All knots y₀ … yₙ, (n+1, p), from the unknowns x."""
        return np.vstack([self.problem.y0, x.reshape(self.n - 1, -1), self.problem.yn])

    def evaluate(self, x: NDArray) -> Evaluation:
        """J′ (Eq. 2.3.26 without 𝐋₃), gradient, Hessian, and the knot constraints."""
        n = self.problem.dimension * (self.n - 1)
        cost, gradient, hessian = 0.0, np.zeros(n), sp.csr_matrix((n, n))
        for terms, stencil, times, weights in (
            (
                self.problem.velocity_terms,
                self._velocity,
                self.midpoint_times,
                self.midpoint_weights,
            ),
            (
                self.problem.acceleration_terms,
                self._acceleration,
                self.times,
                self.trapezoid_weights,
            ),
        ):
            if terms:
                part = stencil.assemble(
                    _evaluate_terms(terms, times, *stencil.arguments(x)), weights
                )
                cost, gradient, hessian = cost + part[0], gradient + part[1], hessian + part[2]
        interior = x.reshape(self.n - 1, -1)
        return Evaluation(
            cost,
            gradient,
            hessian.tocsr(),
            knot_constraints(self.problem.equalities, interior),
            knot_constraints(self.problem.inequalities, interior),
        )

    def cost(self, knots: NDArray) -> float:
        """J′ of a full knot array (n+1, p) whose ends are the problem's boundary points."""
        return self.evaluate(knots[1:-1].reshape(-1)).cost


def _evaluate_terms(terms: list[LagrangianTerm], t: NDArray, y: NDArray, z: NDArray) -> Derivatives:
    return sum_derivatives([term(t, y, z) for term in terms])


def knot_constraints(constraints: list[Constraint], y: NDArray) -> KnotConstraints:
    count, p = y.shape
    if not constraints:
        return KnotConstraints(
            np.zeros((count, 0)), np.zeros((count, 0, p)), np.zeros((count, 0, p, p))
        )
    parts = [constraint(y) for constraint in constraints]
    return KnotConstraints(
        np.stack([d.value for d in parts], axis=1),
        np.stack([d.gradient for d in parts], axis=1),
        np.stack([d.hessian for d in parts], axis=1),
    )
