"""The finite problem P2.6: the discretized objective of Eqs. 2.3.14–2.3.29 and its derivatives.

On the grid t_k = t₀ + k h (Eq. 2.3.6) with midpoints t*_k = t_k + h/2 (Eq. 2.3.11):

* y*_k ≈ (y_k + y_{k+1})/2 and ẏ*_k ≈ (y_{k+1} − y_k)/h (Eqs. 2.3.14–2.3.15, matrices 𝒜, ℬ of
  Eqs. 2.3.20–2.3.21), and ∫L₁ ≈ h Σ_k L₁(t*_k, y*_k, ẏ*_k) (midpoint rule, Eq. 2.3.24);
* ÿ_k by the central difference, at the ends by ξ₀, ξₙ (Eq. 2.3.16, matrices 𝒞, 𝒟 of
  Eqs. 2.3.22–2.3.23), and ∫L₂ by the trapezoidal rule (Eq. 2.3.25, 𝐋₂ of Eq. 2.3.28);
* the multiplier terms h Σ_{k=1}^{n−1} μ_{i,k} Cᵢ(y_k) (Eq. 2.3.29), one μ per constraint
  per interior knot; the boundary points are fixed and must satisfy the constraints.

The unknowns are the interior knots y₁ … y_{n−1}. Each term k reads the w consecutive knots
of its stencil (w = 2 for L₁, 3 for L₂) through a fixed local map Tₖ (rows of 𝒜, ℬ or of the
identity and 𝒞), so its gradient in those knots is Tₖᵀgₖ and its Hessian TₖᵀHₖTₖ. Summed
over k, the Hessian is block-banded (block (k, k+d) non-zero for d < w only): O(n) non-zeros
and O(n) assembly cost, stored by blocks without a sparse-matrix round trip.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from wam_planner.constraints import CoordinateBound, stacked_bounds
from wam_planner.problem import (
    Constraint,
    Derivatives,
    LagrangianTerm,
    VariationalProblem,
    sum_derivatives,
)

BLOCK_BAND = 3  # block diagonals of the Hessian: the L₂ stencil couples y_{k−1}, y_k, y_{k+1}


class KnotConstraints(NamedTuple):
    """Constraints at the interior knots: values (n−1, m), gradients (n−1, m, p), Hessians."""

    value: NDArray
    gradient: NDArray
    hessian: NDArray


class BlockBand(NamedTuple):
    """A symmetric block-banded matrix by its upper blocks: blocks[k, d] = block (k, k+d)."""

    blocks: NDArray  # (n−1, BLOCK_BAND, p, p); rows past the last knot are zero

    def toarray(self) -> NDArray:
        """The dense matrix (for checks; Newton's method uses the blocks)."""
        count, band, p, _ = self.blocks.shape
        dense = np.zeros((count * p, count * p))
        for k in range(count):
            for d in range(min(band, count - k)):
                block = self.blocks[k, d]
                dense[k * p : (k + 1) * p, (k + d) * p : (k + d + 1) * p] = block
                dense[(k + d) * p : (k + d + 1) * p, k * p : (k + 1) * p] = block.T
        return dense


class Evaluation(NamedTuple):
    """J′ without multiplier terms, its gradient and block-banded Hessian, the constraints."""

    cost: float
    gradient: NDArray
    hessian: BlockBand
    equalities: KnotConstraints
    inequalities: KnotConstraints


class _Stencil:
    """zₖ = Tₖ (y_{first+k}, …, y_{first+k+w−1}) + offsetₖ, the arguments (y, ẏ) or (y, ÿ).

    ``local`` (N, 2p, wp) holds the Tₖ; knots are indexed with one padding row on each side
    (the knots −1 and n+1, with zero coefficients), so every stencil has w knots.
    """

    def __init__(self, local: NDArray, first: int, offset: NDArray) -> None:
        self.local, self.offset = local, offset
        self.start = first + 1  # padded index of the first term's first knot
        self.count, self.width = local.shape[0], local.shape[2] // (local.shape[1] // 2)
        self.p = local.shape[1] // 2

    def _rows(self, e: int) -> slice:
        return slice(self.start + e, self.start + e + self.count)

    def arguments(self, padded: NDArray) -> tuple[NDArray, NDArray]:
        window = np.concatenate([padded[self._rows(e)] for e in range(self.width)], axis=1)
        z = np.einsum("kab,kb->ka", self.local, window) + self.offset
        return z[:, : self.p], z[:, self.p :]

    def assemble(self, d: Derivatives, weights: NDArray, gradient: NDArray, band: NDArray):
        """Add Σ wₖ Lₖ's gradient Tₖᵀ(w g) and Hessian blocks of Tₖᵀ(w H)Tₖ; return Σ wₖ Lₖ."""
        w, p = self.width, self.p
        g = np.einsum("kab,ka->kb", self.local, weights[:, None] * d.gradient)
        hessian = np.swapaxes(self.local, 1, 2) @ (weights[:, None, None] * d.hessian)
        hessian = (hessian @ self.local).reshape(self.count, w, p, w, p)
        for e in range(w):
            gradient[self._rows(e)] += g[:, e * p : (e + 1) * p]
            for f in range(e, w):
                band[self._rows(e), f - e] += hessian[:, e, :, f, :]
        return float(weights @ d.value)


def _velocity_stencil(n: int, h: float, p: int) -> _Stencil:
    """y*_k = (y_k + y_{k+1})/2, ẏ*_k = (y_{k+1} − y_k)/h: rows of 𝒜, ℬ (Eqs. 2.3.20–2.3.21)."""
    eye = np.eye(p)
    local = np.block([[0.5 * eye, 0.5 * eye], [-eye / h, eye / h]])
    return _Stencil(np.broadcast_to(local, (n, 2 * p, 2 * p)), 0, np.zeros((n, 2 * p)))


def _acceleration_stencil(problem: VariationalProblem, n: int, h: float) -> _Stencil:
    """y_k and ÿ_k from y_{k−1}, y_k, y_{k+1}: rows of 𝒞 and 𝒟 (Eqs. 2.3.16, 2.3.22–2.3.23)."""
    p = problem.dimension
    coefficients = np.tile([1.0, -2.0, 1.0], (n + 1, 1))
    coefficients[0], coefficients[n] = [0.0, -2.0, 2.0], [2.0, -2.0, 0.0]
    local = np.zeros((n + 1, 2 * p, 3 * p))
    local[:, :p, p : 2 * p] = np.eye(p)
    local[:, p:] = np.einsum("ke,ab->kaeb", coefficients / h**2, np.eye(p)).reshape(n + 1, p, -1)
    offset = np.zeros((n + 1, 2 * p))
    offset[0, p:] = -2.0 / h * problem.xi0
    offset[n, p:] = 2.0 / h * problem.xin
    return _Stencil(local, -1, offset)


class Discretization:
    """P2.6 for a problem on n time partitions: evaluate J′ and its exact derivatives."""

    def __init__(self, problem: VariationalProblem, n: int) -> None:
        if n < 2:
            raise ValueError(f"need at least 2 time partitions, got {n}")
        self.problem, self.n = problem, n
        self.h = (problem.tn - problem.t0) / n
        self.times = problem.t0 + self.h * np.arange(n + 1)
        self.midpoint_times = self.times[:-1] + 0.5 * self.h
        self._velocity = _velocity_stencil(n, self.h, problem.dimension)
        self._acceleration = _acceleration_stencil(problem, n, self.h)
        self.midpoint_weights = np.full(n, self.h)
        self.trapezoid_weights = np.full(n + 1, self.h)
        self.trapezoid_weights[[0, n]] = 0.5 * self.h
        self._last: tuple[bytes, Evaluation] | None = None

    @property
    def unknowns(self) -> int:
        """(n − 1) p interior knot coordinates."""
        return (self.n - 1) * self.problem.dimension

    def knots(self, x: NDArray) -> NDArray:
        """All knots y₀ … yₙ, (n+1, p), from the unknowns x."""
        return np.vstack([self.problem.y0, x.reshape(self.n - 1, -1), self.problem.yn])

    def evaluate(self, x: NDArray) -> Evaluation:
        """J′ (Eq. 2.3.26 without 𝐋₃), gradient, Hessian, and the knot constraints.

        The last result is kept (read-only): the barrier stages start from the previous
        stage's point and the solution's cost is that of the last iterate.
        """
        key = np.ascontiguousarray(x, dtype=float).tobytes()
        if self._last is None or self._last[0] != key:
            self._last = key, self._evaluate(x)
        return self._last[1]

    def _evaluate(self, x: NDArray) -> Evaluation:
        n, p = self.n, self.problem.dimension
        interior = x.reshape(n - 1, p)
        padded = np.zeros((n + 3, p))
        padded[1], padded[2 : n + 1], padded[n + 1] = self.problem.y0, interior, self.problem.yn
        gradient, band = np.zeros((n + 3, p)), np.zeros((n + 3, BLOCK_BAND, p, p))
        cost = 0.0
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
                d = _evaluate_terms(terms, times, *stencil.arguments(padded))
                cost += stencil.assemble(d, weights, gradient, band)
        blocks = band[2 : n + 1]
        for d in range(1, BLOCK_BAND):  # couplings with the fixed knot yₙ
            blocks[max(0, n - 1 - d) :, d] = 0.0
        return Evaluation(
            cost,
            gradient[2 : n + 1].reshape(-1),
            BlockBand(blocks),
            _interior(knot_constraints(self.problem.equalities, padded[1 : n + 2])),
            knot_constraints(self.problem.inequalities, interior),
        )

    def cost(self, knots: NDArray) -> float:
        """J′ of a full knot array (n+1, p) whose ends are the problem's boundary points."""
        return self.evaluate(knots[1:-1].reshape(-1)).cost


def _interior(constraints: KnotConstraints) -> KnotConstraints:
    """Rows 1 … n−1 of constraints evaluated at all knots y₀ … yₙ.

    The L₂ terms see the same knots, so their kinematics are evaluated once for both.
    """
    return KnotConstraints(*(part[1:-1] for part in constraints))


def _evaluate_terms(terms: list[LagrangianTerm], t: NDArray, y: NDArray, z: NDArray) -> Derivatives:
    return sum_derivatives([term(t, y, z) for term in terms])


def knot_constraints(constraints: list[Constraint], y: NDArray) -> KnotConstraints:
    """Values (N, m), gradients (N, m, p) and Hessians of the constraints at the knots y."""
    count, p = y.shape
    if not constraints:
        return KnotConstraints(
            np.zeros((count, 0)), np.zeros((count, 0, p)), np.zeros((count, 0, p, p))
        )
    if all(isinstance(c, CoordinateBound) for c in constraints):
        return KnotConstraints(*stacked_bounds(constraints, y))
    parts = [constraint(y) for constraint in constraints]
    return KnotConstraints(
        np.stack([d.value for d in parts], axis=1),
        np.stack([d.gradient for d in parts], axis=1),
        np.stack([d.hessian for d in parts], axis=1),
    )


def knot_first_order(constraints: list[Constraint], y: NDArray) -> tuple[NDArray, NDArray]:
    """Values (N, m) and gradients (N, m, p) only, by a constraint's ``first_order`` if any."""
    count, p = y.shape
    if not constraints:
        return np.zeros((count, 0)), np.zeros((count, 0, p))
    if all(isinstance(c, CoordinateBound) for c in constraints):
        return stacked_bounds(constraints, y)[:2]
    parts = [
        c.first_order(y) if hasattr(c, "first_order") else tuple(c(y)[:2]) for c in constraints
    ]
    return np.stack([v for v, _ in parts], axis=1), np.stack([g for _, g in parts], axis=1)
