"""Newton's method on the stationarity system of P2.6 (A2.1/A2.2) with the barrier of Eq. 2.4.7.

The unknowns Q are the interior knots, one multiplier μ per equality constraint per interior
knot (Eq. 2.4.5) and, with inequalities, one multiplier λ > 0 per inequality per knot.
Newton solves F(Q) = 0 for

    F = [∇ᵧJ′ + h Σᵢ μᵢₖ ∇Cᵢ(yₖ) + h Σⱼ λⱼₖ ∇C′ⱼ(yₖ);  h Cᵢ(yₖ);  h (λⱼₖ sⱼₖ − τ)],

sⱼₖ = −C′ⱼ(yₖ) > 0. Its first block is ∇J̃′ of Eq. 2.3.26 with the multiplier terms of
Eq. 2.3.29; eliminating λ = τ/s gives exactly the gradient of the log-barrier objective of
Eq. 2.4.7, J′ − τ h Σ log(−C′). Keeping λ as an unknown (the primal–dual form of that
barrier) avoids evaluating τ/s near an active bound, where s has few correct digits, so the
residual ‖F‖ can reach the tolerance. τ decreases geometrically from a strictly feasible
start. Ordered knot by knot (yₖ, μₖ, λₖ), the Jacobian of F is banded with a bandwidth
independent of n; dλ is eliminated knot by knot from the complementarity rows (the linear
system only: F keeps λ) and the remaining (dy, dμ) system is solved by banded LU (LAPACK
gbsv): one iteration costs O(n).

Globalisation (the thesis' Newton is local, appendix A): J̃′ is a saddle in μ, so steps are
judged by the ℓ₁ merit J′ − τ h Σ log s + ρ h Σ|Cᵢ| on the primal unknowns. Where the Newton
step is not a descent direction of it, δ I is added to the y block (inertia-free
regularisation, :func:`_regularised_step`); trial points are moved back onto Cᵢ = 0
(:meth:`_KKT.restore`) and limited by the fraction to the boundary. Close to a minimiser δ = 0
and full steps are accepted, so the last iterations are Newton's and converge quadratically.
The outer loop (A2.2) doubles n and initialises the new knots and multipliers as the mean of
their neighbours; the coarse levels are solved to the looser stage tolerance only (the means
leave ‖F‖ far above it at the next level anyway). The solver returns only when ‖F‖ ≤
tolerance at the final n; otherwise it raises.
"""

from __future__ import annotations

import functools
import itertools
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from wam_planner.discretization import (
    BLOCK_BAND,
    Discretization,
    Evaluation,
    knot_constraints,
    knot_first_order,
)
from wam_planner.problem import VariationalProblem

_GBSV = scipy.linalg.get_lapack_funcs("gbsv", (np.zeros(1),))
_PBTRF = scipy.linalg.get_lapack_funcs("pbtrf", (np.zeros(1),))


class ConvergenceError(RuntimeError):
    """Newton's method did not reach the tolerance (budget, line search or a numerical failure).

    ``residual`` is ‖F‖ of the best iterate seen (∞ if none was evaluated).
    """

    def __init__(self, message: str, residual: float = np.inf) -> None:
        super().__init__(message)
        self.residual = float(residual)


class InfeasibleGuessError(ValueError):
    """The initial guess does not satisfy the inequality constraints strictly."""


@dataclass(frozen=True)
class NewtonSettings:
    """Tolerances and budgets of A2.2, the barrier schedule and the globalisation."""

    tolerance: float = 1e-8  # on ‖F‖ (‖∇J̃′‖ with the multiplier terms) at the final n and τ
    # ‖F‖ cannot fall below its rounding error ≈ ε σ ‖y‖ √N (σ the largest Hessian diagonal
    # entry, growing like h⁻³): the test is ‖F‖ ≤ max(tolerance, roundoff × ε σ max(1, ‖y‖∞) √N)
    roundoff: float = 1.0
    max_iterations: int = 60  # per Newton solve (one n, one τ)
    initial_partitions: int = 16  # the small n of A2.2 step 1 (upper bound)
    barrier_initial: float = 1e-3
    barrier_final: float = 1e-8
    barrier_decrease: float = 0.1
    stage_tolerance: float = 1e-4  # on ‖F‖ in the barrier stages and A2.2 levels before the last
    armijo: float = 1e-4
    min_step: float = 1e-10
    min_shift: float = 1e-8  # first δ > 0, relative to the largest y diagonal entry
    max_shift: float = 1e4  # largest δ tried, relative to the same
    shift_increase: float = 4.0  # (10 took 2.5x the Newton steps on the hardest random tasks)
    curvature: float = 1e-10  # κ of the curvature test, relative to the same
    penalty_margin: float = 1.5  # ρ ≥ margin × max |μ| in the ℓ₁ merit
    # of a slack or λ one step may use up: max(this, 1 − τ) (Wächter & Biegler 2006, Eq. 8)
    boundary_fraction: float = 0.99
    dual_safeguard: float = 1e10  # κ: λ stays within [τ/(κ s), κ τ/s] after each step
    restoration_iterations: int = 5  # Gauss–Newton steps back onto Cᵢ = 0 per trial point
    restoration_tolerance: float = 1e-10  # m: h C then stays far below the final tolerance
    # ... or |C| ≤ this × ‖F‖ at the point the step starts from: far from a solution the
    # restoration need not be exact (fewer Gauss–Newton steps), near it the bound above holds
    restoration_relative: float = 1e-3
    boundary_tolerance: float = 1e-9
    inertia_test: bool = True  # δ until the reduced Hessian is positive definite


@dataclass(frozen=True)
class IterationRecord:
    """One Newton iteration: n, τ, ‖F‖ before the step, step length, shift δ, J′."""

    partitions: int
    barrier: float
    iteration: int
    residual: float
    step: float
    cost: float
    shift: float = 0.0
    seconds: float = 0.0  # wall time of the iteration (direction, line search)


@dataclass
class Solution:
    """The discretized optimum: knots y_k (n+1, p) at ``times``, multipliers μ (n−1, m).

    ``bound_multipliers`` are the λ (n−1, m′) of the inequalities; ``residual`` is ‖F‖ at
    the returned point, at most the requested tolerance.
    """

    times: NDArray
    knots: NDArray
    multipliers: NDArray
    bound_multipliers: NDArray
    cost: float
    residual: float
    iterations: int
    log: list[IterationRecord] = field(default_factory=list)

    @property
    def partitions(self) -> int:
        return self.times.size - 1


def linear_guess(problem: VariationalProblem) -> Callable[[NDArray], NDArray]:
    """y(t) on the straight segment from y₀ to yₙ, the default initial guess."""

    def guess(t: NDArray) -> NDArray:
        s = ((t - problem.t0) / (problem.tn - problem.t0))[:, None]
        return (1.0 - s) * problem.y0 + s * problem.yn

    return guess


def partition_schedule(final: int, initial_max: int) -> list[int]:
    """n values of A2.2: halve ``final`` while even and above ``initial_max``, then double."""
    if final < 2:
        raise ValueError(f"need at least 2 time partitions, got {final}")
    schedule = [final]
    while schedule[0] % 2 == 0 and schedule[0] > initial_max:
        schedule.insert(0, schedule[0] // 2)
    return schedule


def refine(values: NDArray, start: NDArray, end: NDArray) -> NDArray:
    """Interior rows for 2n partitions from n−1 interior rows: old rows, means between (A2.2)."""
    full = np.vstack([start, values, end])
    fine = np.empty((2 * full.shape[0] - 1, full.shape[1]))
    fine[0::2] = full
    fine[1::2] = 0.5 * (full[:-1] + full[1:])
    return fine[1:-1]


class _Jacobian(NamedTuple):
    """The condensed Newton system in gbsv band storage, and what expands its solution.

    ``yy`` are the y blocks of W (blocks[k, d], d ≥ 0, without the barrier term), ``ratio``
    λ/s, ``slack`` s and ``bound_gradient`` ∇C′ at the knots; ``reduced`` the blocks
    Zₖᵀ W_{k,k+d} Z_{k+d} (barrier term included) of the reduced Hessian on the tangent
    spaces of the equalities (Zₖ an orthonormal basis of the null space of ∇Cᵢ(yₖ)ᵀ).
    """

    band: NDArray
    yy: NDArray
    ratio: NDArray
    slack: NDArray
    bound_gradient: NDArray
    reduced: NDArray


@dataclass
class Iterate:
    """Q split into knots x (n−1, p), multipliers μ (n−1, m) and λ (n−1, m′)."""

    x: NDArray
    mu: NDArray
    lam: NDArray


class _KKT:
    """The residual F and its banded Jacobian for one discretization and barrier τ."""

    def __init__(self, disc: Discretization, barrier: float) -> None:
        self.disc, self.barrier = disc, barrier
        self.p = disc.problem.dimension
        self.m = len(disc.problem.equalities)
        self.mi = len(disc.problem.inequalities)
        self.s = self.p + self.m + self.mi
        base = np.arange(disc.n - 1)[:, None] * self.s
        self.y_index = (base + np.arange(self.p)).reshape(-1)
        self.mu_index = (base + self.p + np.arange(self.m)).reshape(-1)
        self.lam_index = (base + self.p + self.m + np.arange(self.mi)).reshape(-1)
        self.block = self.p + self.m  # unknowns per knot of the condensed system (dy, dμ)
        self._band_index, self.bw = self._band_positions()
        self._shift_index = (
            np.arange(disc.n - 1)[:, None] * self.block + np.arange(self.p)
        ).ravel()

    def split(self, v: NDArray) -> Iterate:
        count = self.disc.n - 1
        return Iterate(
            v[self.y_index].reshape(count, self.p),
            v[self.mu_index].reshape(count, self.m),
            v[self.lam_index].reshape(count, self.mi),
        )

    def join(self, q: Iterate) -> NDArray:
        v = np.empty(self.s * (self.disc.n - 1))
        v[self.y_index], v[self.mu_index], v[self.lam_index] = (
            q.x.reshape(-1),
            q.mu.reshape(-1),
            q.lam.reshape(-1),
        )
        return v

    def residual(self, v: NDArray) -> tuple[NDArray, Evaluation | None]:
        """F at v, or ``None`` evaluation outside the barrier's domain (s ≤ 0 or λ ≤ 0)."""
        q = self.split(v)
        ev = self.disc.evaluate(q.x.reshape(-1))
        slack = -ev.inequalities.value
        if slack.size and (np.any(slack <= 0.0) or np.any(q.lam <= 0.0)):
            return np.full(v.size, np.inf), None
        h = self.disc.h
        gy = ev.gradient.reshape(-1, self.p)
        gy = gy + h * np.einsum("km,kmp->kp", q.mu, ev.equalities.gradient)
        gy += h * np.einsum("kj,kjp->kp", q.lam, ev.inequalities.gradient)
        complementarity = h * (q.lam * slack - self.barrier)
        return self.join(Iterate(gy, h * ev.equalities.value, complementarity)), ev

    def jacobian(self, v: NDArray, ev: Evaluation) -> _Jacobian:
        """The Jacobian of F with dλ eliminated (condensed), in LAPACK band storage.

        The complementarity rows h(s dλ − λ ∇C′ᵀdy) = −r_λ give dλ = (λ/s)∇C′ᵀdy − r_λ/(h s),
        so the (dy, dμ) system has W + h Σⱼ (λⱼ/sⱼ) ∇C′ⱼ∇C′ⱼᵀ in its y block (primal–dual
        barrier Hessian) and keeps the knot-by-knot band, with p + m unknowns per knot.
        """
        q = self.split(v)
        yy = ev.hessian.blocks.copy()
        eq, ineq, h = ev.equalities, ev.inequalities, self.disc.h
        yy[:, 0] += h * (
            np.einsum("km,kmpq->kpq", q.mu, eq.hessian)
            + np.einsum("kj,kjpq->kpq", q.lam, ineq.hessian)
        )
        slack = -ineq.value
        ratio = q.lam / slack
        p, m = self.p, self.m
        knot = np.zeros((q.x.shape[0], p + m, p + m))
        barrier = np.swapaxes(ineq.gradient, 1, 2) @ (ratio[:, :, None] * ineq.gradient)
        knot[:, :p, :p] = yy[:, 0] + h * barrier  # Σⱼ (λⱼ/sⱼ) ∇C′ⱼ∇C′ⱼᵀ
        knot[:, p:, :p] = h * eq.gradient
        knot[:, :p, p:] = h * np.swapaxes(eq.gradient, 1, 2)
        data = [knot.reshape(-1)]
        for d in range(1, yy.shape[1]):
            upper = yy[: max(0, yy.shape[0] - d), d].reshape(-1)
            data += [upper, upper]  # block (k, k+d) and, at swapped positions, its transpose
        band = np.zeros((3 * self.bw + 1, q.x.shape[0] * self.block))
        band.flat[self._band_index] = np.concatenate(data)
        reduced = self._reduced(knot[:, :p, :p], yy, eq.gradient)
        return _Jacobian(band, yy, ratio, slack, ineq.gradient, reduced)

    def _reduced(self, diagonal: NDArray, yy: NDArray, eq_gradient: NDArray) -> NDArray:
        """Zₖᵀ W_{k,k+d} Z_{k+d} for d = 0, 1, 2, (n−1, 3, r, r) with r = p − m."""
        count, p, m = diagonal.shape[0], self.p, self.m
        if m == 1:
            null = _householder_null(eq_gradient[:, 0])  # (k, p, p − 1)
        elif m:
            null = np.swapaxes(np.linalg.svd(eq_gradient)[2][:, m:, :], 1, 2)  # (k, p, r)
        else:
            null = np.broadcast_to(np.eye(p), (count, p, p))
        r = p - m
        reduced = np.zeros((count, BLOCK_BAND, r, r))
        reduced[:, 0] = np.swapaxes(null, 1, 2) @ diagonal @ null
        for d in range(1, BLOCK_BAND):
            if count > d:
                reduced[:-d, d] = np.swapaxes(null[:-d], 1, 2) @ yy[:-d, d] @ null[d:]
        return reduced

    def positive_definite(self, jac: _Jacobian, shift: float) -> bool:
        """Is the reduced Hessian plus δ I positive definite (banded Cholesky, LAPACK pbtrf)?

        With full-rank constraint gradients this is the inertia test of Wächter & Biegler
        (2006, §3.1): the condensed matrix then has p − m positive eigenvalues per knot on
        the tangent spaces, so the Newton step is a descent direction of the merit.
        """
        count, _, r, _ = jac.reduced.shape
        size, kd = count * r, BLOCK_BAND * r - 1
        dense_rows, dense_cols, values = self._reduced_entries(jac.reduced, shift)
        band = np.zeros((kd + 1, size))
        band[kd + dense_rows - dense_cols, dense_cols] = values
        _, info = _PBTRF(band, lower=0, overwrite_ab=1)
        return info == 0

    def _reduced_entries(self, reduced: NDArray, shift: float):
        """(row, column, value) of the upper triangle of the reduced matrix + δ I."""
        count, band, r, _ = reduced.shape
        rows, cols, keep = _reduced_positions(count, band, r)
        values = reduced + shift * (np.eye(r) * (np.arange(band) == 0)[:, None, None])
        return rows, cols, values[keep]

    def _band_positions(self) -> tuple[NDArray, int]:
        """Flat positions in band storage of the entries :meth:`jacobian` writes, and bw.

        Entry (i, j) of the condensed matrix is at row 2 bw + i − j, column j (gbsv with
        kl = ku = bw).
        """
        count, p, s = self.disc.n - 1, self.p, self.block
        local = np.arange(s)
        base = np.arange(count)[:, None, None] * s
        rows = [(base + local[:, None] + 0 * local).reshape(-1)]
        cols = [(base + 0 * local[:, None] + local).reshape(-1)]
        for d in range(1, BLOCK_BAND):
            start = np.arange(max(0, count - d))[:, None, None] * s + np.zeros((1, p, p), int)
            r, c = start + np.arange(p)[:, None], start + d * s + np.arange(p)
            rows += [r.reshape(-1), c.reshape(-1)]
            cols += [c.reshape(-1), r.reshape(-1)]
        rows, cols = np.concatenate(rows), np.concatenate(cols)
        bw = int(np.max(cols - rows))
        return (2 * bw + rows - cols) * (count * s) + cols, bw

    def solve(self, jac: _Jacobian, r: NDArray, shift: float) -> NDArray:
        """The Newton step d for F, with δ I added to the y block, by banded LU (stays banded)."""
        res = self.split(r)
        rhs_y = np.einsum("kjp,kj->kp", jac.bound_gradient, res.lam / jac.slack) - res.x
        band = jac.band.copy()
        band[2 * self.bw, self._shift_index] += shift
        rhs = np.hstack([rhs_y, -res.mu]).reshape(-1)
        _, _, solution, info = _GBSV(self.bw, self.bw, band, rhs, overwrite_ab=True)
        if info > 0:  # singular: no direction for this shift (the caller raises it)
            return np.full(r.size, np.nan)
        solution = solution.reshape(-1, self.block)
        dy = solution[:, : self.p]
        along = np.einsum("kjp,kp->kj", jac.bound_gradient, dy)
        dlam = jac.ratio * along - res.lam / (self.disc.h * jac.slack)
        return self.join(Iterate(dy, solution[:, self.p :], dlam))

    def curvature(self, jac: _Jacobian, d: NDArray) -> float:
        """d_yᵀ W d_y with W the y block of the barrier Hessian (λ eliminated: + h λ/s ∇C′∇C′ᵀ)."""
        dy = self.split(d).x
        value = float(np.einsum("kp,kpq,kq->", dy, jac.yy[:, 0], dy))
        for offset in range(1, jac.yy.shape[1]):
            coupled = jac.yy[: max(0, dy.shape[0] - offset), offset]
            value += 2.0 * float(np.einsum("kp,kpq,kq->", dy[:-offset], coupled, dy[offset:]))
        slope = np.einsum("kjp,kp->kj", jac.bound_gradient, dy)
        return value + self.disc.h * float(np.sum(jac.ratio * slope**2))

    def objective(self, ev: Evaluation) -> float:
        """J′ plus the barrier term of Eq. 2.4.7 (the primal objective of the merit)."""
        value = ev.cost
        if self.mi:
            value -= self.barrier * self.disc.h * float(np.sum(np.log(-ev.inequalities.value)))
        return value

    def objective_gradient(self, ev: Evaluation) -> NDArray:
        """∇ᵧ(J′ − τ h Σ log s)."""
        gradient = ev.gradient.reshape(-1, self.p)
        if self.mi:
            inv = 1.0 / ev.inequalities.value
            gradient = gradient - self.barrier * self.disc.h * np.einsum(
                "kj,kjp->kp", inv, ev.inequalities.gradient
            )
        return gradient.reshape(-1)

    def violation(self, ev: Evaluation) -> float:
        """h Σₖ Σᵢ |Cᵢ(yₖ)|, the ℓ₁ constraint violation of the merit."""
        return self.disc.h * float(np.sum(np.abs(ev.equalities.value)))

    def boundary_fraction(self, ev: Evaluation, d: NDArray, fraction: float) -> float:
        """Largest length ≤ 1 that uses up at most ``fraction`` of every linearised slack s."""
        if not self.mi:
            return 1.0
        decrease = np.einsum("kjp,kp->kj", ev.inequalities.gradient, self.split(d).x)
        return _fraction(-ev.inequalities.value, decrease, fraction)

    def dual_fraction(self, v: NDArray, d: NDArray, fraction: float) -> float:
        """Largest length ≤ 1 that uses up at most ``fraction`` of every λ (the dual step)."""
        if not self.mi:
            return 1.0
        return _fraction(self.split(v).lam, -self.split(d).lam, fraction)

    def dual_step(self, d: NDArray, primal: float, dual: float) -> NDArray:
        """d with its (y, μ) part scaled by the primal length and its λ part by the dual one."""
        scaled = primal * d
        scaled[self.lam_index] = dual * d[self.lam_index]
        return scaled

    def safeguard(self, v: NDArray, ev: Evaluation, kappa: float) -> NDArray:
        """v with each λ kept within [τ/(κ s), κ τ/s] (Wächter & Biegler 2006, Eq. 16): the
        separate dual step cannot take λ far from the central path λ s = τ."""
        if not self.mi or self.barrier <= 0.0:
            return v
        central = self.barrier / -ev.inequalities.value.reshape(-1)
        v = v.copy()
        v[self.lam_index] = np.clip(v[self.lam_index], central / kappa, kappa * central)
        return v

    def _equalities(self, y: NDArray) -> tuple[NDArray, NDArray]:
        """Cᵢ and ∇Cᵢ at the interior knots y, evaluated on all knots y₀ … yₙ as
        :meth:`Discretization.evaluate` does (so that the kinematics of the restored knots
        are the cost terms' next, kept by :class:`WamKinematics`)."""
        problem = self.disc.problem
        value, gradient = knot_first_order(
            problem.equalities, np.vstack([problem.y0, y, problem.yn])
        )
        return value[1:-1], gradient[1:-1]

    def restore(self, v: NDArray, settings: NewtonSettings, tolerance: float = 0.0) -> NDArray:
        """v with each knot moved back onto Cᵢ(yₖ) = 0 by minimal-norm Gauss–Newton steps
        (until |C| ≤ max(``tolerance``, ``restoration_tolerance``)).

        yₖ ← yₖ − Gₖᵀ(GₖGₖᵀ)⁻¹Cₖ(yₖ), Gₖ = ∂C/∂y at yₖ: a second-order correction for the
        curvature of the constraints, so that a step along their tangent is not rejected by
        the ℓ₁ merit. Knots where it does not reduce |C|, or would leave the inequalities,
        keep their value.
        """
        if not self.m:
            return v
        q = self.split(v)
        y = q.x
        problem = self.disc.problem
        value, gradient = self._equalities(y)
        for _ in range(settings.restoration_iterations):
            if float(np.max(np.abs(value))) <= max(tolerance, settings.restoration_tolerance):
                break
            gram = np.einsum("kip,kjp->kij", gradient, gradient)
            gram += 1e-14 * np.eye(self.m) * (1.0 + np.trace(gram, axis1=1, axis2=2))[:, None, None]
            correction = np.einsum(
                "kip,ki->kp", gradient, np.linalg.solve(gram, value[..., None])[..., 0]
            )
            candidate = y - correction
            trial_value, trial_gradient = self._equalities(candidate)
            better = np.max(np.abs(trial_value), 1) < np.max(np.abs(value), axis=1)
            better &= np.all(knot_first_order(problem.inequalities, candidate)[0] < 0.0, 1)
            if not np.any(better):
                break
            y = np.where(better[:, None], candidate, y)  # knot by knot: keep C and ∂C too
            value = np.where(better[:, None], trial_value, value)
            gradient = np.where(better[:, None, None], trial_gradient, gradient)
        return self.join(Iterate(y, q.mu, q.lam))


def _householder_null(g: NDArray) -> NDArray:
    """Orthonormal bases (k, p, p − 1) of the planes ⊥ gₖ (rows of g): the last p − 1
    columns of the Householder reflection that maps gₖ onto ± its norm × e₁ (an SVD per row
    costs 8× more)."""
    p = g.shape[1]
    norm = np.linalg.norm(g, axis=1)
    v = g / np.where(norm > 0.0, norm, 1.0)[:, None]
    v[:, 0] += np.where(v[:, 0] >= 0.0, 1.0, -1.0)
    scale = 2.0 / np.einsum("kp,kp->k", v, v)
    return np.eye(p)[None, :, 1:] - scale[:, None, None] * v[:, :, None] * v[:, None, 1:]


def _fraction(room: NDArray, decrease: NDArray, fraction: float) -> float:
    """min(1, fraction × room / decrease) over the entries that decrease (fraction to the
    boundary)."""
    moving = decrease > 0.0
    if not np.any(moving):
        return 1.0
    return min(1.0, float(np.min(fraction * room[moving] / decrease[moving])))


@functools.cache
def _reduced_positions(count: int, band: int, r: int) -> tuple[NDArray, NDArray, NDArray]:
    """Rows, columns and the mask of the upper-triangle entries of the reduced matrix's
    blocks (count, band, r, r) (built once per shape)."""
    k, d, a, b = np.meshgrid(
        np.arange(count), np.arange(band), np.arange(r), np.arange(r), indexing="ij"
    )
    rows, cols = k * r + a, (k + d) * r + b
    keep = (rows <= cols) & (k + d < count)
    return rows[keep], cols[keep], keep


@dataclass
class _Step:
    """A regularised Newton direction d for shift δ, and the merit slope along it."""

    direction: NDArray
    shift: float
    slope: float
    penalty: float


def _regularised_step(
    kkt: _KKT,
    v: NDArray,
    r: NDArray,
    ev: Evaluation,
    penalty: float,
    rejected: float | None,
    settings: NewtonSettings,
    last_shift: list[float],
) -> _Step:
    """The Newton direction with δ I added to the y block, δ raised until the step fits.

    Inertia-free test (after Wächter & Biegler 2006 §3.1 and Chiang & Zavala 2016): δ is
    accepted when the primal step d_y has positive curvature, d_yᵀ(W + δI)d_y ≥ κ σ ‖d_y‖²
    (W the y block of the barrier Hessian, σ its largest diagonal entry), and is a descent
    direction of the ℓ₁ merit with ρ above the new multipliers. δ = 0 is tried first (unless
    a shift ``rejected`` by the line search is to be exceeded), so close to a minimiser the
    step is the pure Newton step. δ I keeps the band. With ``inertia_test``, δ is first
    raised until the reduced Hessian is positive definite (:meth:`_KKT.positive_definite`),
    from max(δ_min, δ_last/3) as in IPOPT, so the threshold scales with the Hessian, not
    with the grid.
    """
    jac = kkt.jacobian(v, ev)
    scale = max(1.0, float(np.max(np.abs(np.diagonal(jac.yy[:, 0], axis1=1, axis2=2)))))
    gradient = kkt.objective_gradient(ev)
    violation = kkt.violation(ev)
    shift = 0.0 if rejected is None else _next_shift(rejected, scale, settings)
    first_shift = True
    while shift <= settings.max_shift * scale:
        if settings.inertia_test and not kkt.positive_definite(jac, shift):
            if shift == 0.0 and first_shift and last_shift[0] > 0.0:
                shift = max(settings.min_shift * scale, last_shift[0] / 3.0)
            else:
                shift = _next_shift(shift, scale, settings)
            first_shift = False
            continue
        d = kkt.solve(jac, r, shift)
        if np.all(np.isfinite(d)):
            dy = d[kkt.y_index]
            length = float(dy @ dy)
            curvature = kkt.curvature(jac, d) + shift * length
            mu_new = kkt.split(v + d).mu
            rho = max(penalty, settings.penalty_margin * float(np.max(np.abs(mu_new), initial=0.0)))
            slope = float(gradient @ dy) - rho * violation
            if curvature >= settings.curvature * scale * length and slope < 0.0:
                last_shift[0] = shift
                return _Step(d, shift, slope, rho)
        shift = _next_shift(shift, scale, settings)
    norm = float(np.linalg.norm(r))
    raise ConvergenceError(
        f"line search failed at n={kkt.disc.n}, barrier {kkt.barrier:.1e} with the Hessian "
        f"shifted by up to {settings.max_shift * scale:.1e}: residual ‖∇J̃′‖ = {norm:.3e}",
        norm,
    )


def _next_shift(shift: float, scale: float, settings: NewtonSettings) -> float:
    return max(settings.min_shift * scale, settings.shift_increase * shift)


def _line_search(
    kkt: _KKT, v: NDArray, r: NDArray, ev: Evaluation, step: _Step, settings: NewtonSettings
) -> tuple[NDArray, float, NDArray, Evaluation] | None:
    """Backtracking on the ℓ₁ merit at restored points (:meth:`_KKT.restore`).

    The first trial length respects the fraction to the boundary of the slacks; λ takes its
    own step, the fraction to the boundary of λ (as in IPOPT, Wächter & Biegler 2006 §2.2),
    so that a bound multiplier going to zero does not stall the primal step, and is then
    kept near the central path (:meth:`_KKT.safeguard`). A pure Newton step (δ = 0) may also
    pass by reducing ‖F‖, which avoids the Maratos effect of the ℓ₁ merit near the solution.
    Returns (point, length, F, evaluation), or ``None`` below ``min_step``.
    """
    merit = kkt.objective(ev) + step.penalty * kkt.violation(ev)
    norm = float(np.linalg.norm(r))
    fraction = max(settings.boundary_fraction, 1.0 - kkt.barrier)  # IPOPT's τ_j
    length = kkt.boundary_fraction(ev, step.direction, fraction)
    dual = kkt.dual_fraction(v, step.direction, fraction)
    while length >= settings.min_step:
        point = kkt.restore(
            v + kkt.dual_step(step.direction, length, dual),
            settings,
            settings.restoration_relative * norm,
        )
        r_trial, ev_trial = kkt.residual(point)
        if ev_trial is not None:
            trial = kkt.objective(ev_trial) + step.penalty * kkt.violation(ev_trial)
            if trial <= merit + settings.armijo * length * step.slope or (
                step.shift == 0.0
                and float(np.linalg.norm(r_trial)) <= (1.0 - settings.armijo * length) * norm
            ):
                guarded = kkt.safeguard(point, ev_trial, settings.dual_safeguard)
                if guarded is not point and np.any(guarded != point):
                    point = guarded
                    r_trial, ev_trial = kkt.residual(point)
                return point, length, r_trial, ev_trial
        length *= 0.5
    return None


def effective_tolerance(
    kkt: _KKT, v: NDArray, ev: Evaluation, settings: NewtonSettings, tolerance: float
) -> float:
    """max(tolerance, roundoff × ε σ max(1, ‖y‖∞) √N): the scaled test of ``roundoff``."""
    diagonal = np.diagonal(ev.hessian.blocks[:, 0], axis1=1, axis2=2)
    sigma = float(np.max(np.abs(diagonal), initial=0.0))
    size = max(1.0, float(np.max(np.abs(kkt.split(v).x), initial=0.0)))
    floor = settings.roundoff * np.finfo(float).eps * sigma * size * np.sqrt(v.size)
    return max(tolerance, floor)


def newton_solve(
    kkt: _KKT,
    v: NDArray,
    settings: NewtonSettings,
    log: list[IterationRecord],
    tolerance: float,
) -> tuple[NDArray, float]:
    """Inner loop of A2.2 (Eq. 2.4.6) until ‖F‖ ≤ tolerance (scaled); returns (Q, ‖F‖).

    Each iteration solves the regularised Newton system (:func:`_regularised_step`) and
    backtracks (:func:`_line_search`); where no step length passes, δ is raised and the
    direction recomputed. Raises :class:`ConvergenceError` when the budget is exhausted or
    on any numerical failure, with the best residual seen.
    """
    best = [np.inf]
    try:
        return _newton_iterations(kkt, v, settings, log, tolerance, best)
    except (np.linalg.LinAlgError, FloatingPointError, ValueError) as err:
        if isinstance(err, InfeasibleGuessError):
            raise
        raise ConvergenceError(
            f"numerical failure at n={kkt.disc.n}: {err}; best residual ‖∇J̃′‖ = {best[0]:.3e}",
            best[0],
        ) from None


def _newton_iterations(kkt, v, settings, log, tolerance, best) -> tuple[NDArray, float]:
    v = kkt.restore(v, settings)
    r, ev = kkt.residual(v)
    if ev is None:
        raise InfeasibleGuessError("the iterate left the barrier's domain")
    tolerance = effective_tolerance(kkt, v, ev, settings, tolerance)
    penalty, last_shift = 0.0, [0.0]
    for iteration in range(settings.max_iterations + 1):
        norm = float(np.linalg.norm(r))
        best[0] = min(best[0], norm)
        if norm <= tolerance:
            log.append(IterationRecord(kkt.disc.n, kkt.barrier, iteration, norm, 0.0, ev.cost))
            return v, norm
        if iteration == settings.max_iterations:
            break
        started = time.perf_counter()
        step = _regularised_step(kkt, v, r, ev, penalty, None, settings, last_shift)
        accepted = _line_search(kkt, v, r, ev, step, settings)
        while accepted is None:
            try:
                step = _regularised_step(kkt, v, r, ev, penalty, step.shift, settings, last_shift)
            except ConvergenceError as err:
                raise ConvergenceError(str(err), best[0]) from None
            accepted = _line_search(kkt, v, r, ev, step, settings)
        penalty = step.penalty
        point, length, r_next, ev_next = accepted
        log.append(
            IterationRecord(
                kkt.disc.n,
                kkt.barrier,
                iteration,
                norm,
                length,
                ev.cost,
                step.shift,
                time.perf_counter() - started,
            )
        )
        v, r, ev = point, r_next, ev_next
    raise ConvergenceError(
        f"no convergence within {settings.max_iterations} Newton iterations at n={kkt.disc.n}: "
        f"residual ‖∇J̃′‖ = {float(np.linalg.norm(r)):.3e} > tolerance {tolerance:.1e}",
        best[0],
    )


def _barrier_schedule(settings: NewtonSettings) -> list[float]:
    """τ from ``barrier_initial`` to ``barrier_final`` (Eq. 2.4.7), superlinearly.

    τ ← max(τ_final, min(κ τ, τ^1.5)) with κ = ``barrier_decrease``, the update of
    Wächter & Biegler (2006, Eq. 7): geometric while τ is large, faster near the end.
    """
    schedule = [settings.barrier_initial]
    while schedule[-1] > settings.barrier_final * (1 + 1e-12):
        tau = schedule[-1]
        schedule.append(max(settings.barrier_final, min(settings.barrier_decrease * tau, tau**1.5)))
    return schedule


def _initial_iterate(
    problem: VariationalProblem, disc: Discretization, guess: Callable, barrier: float
) -> Iterate:
    """Knots from the guess (strictly feasible), μ = 0, λ = τ/s (complementarity holds)."""
    n = disc.n
    x = np.asarray(guess(disc.times[1:-1]), dtype=float).reshape(n - 1, -1)
    _check_strictly_feasible(problem, x)
    slack = -knot_constraints(problem.inequalities, x).value
    return Iterate(x, np.zeros((n - 1, len(problem.equalities))), barrier / slack)


def _refined_iterate(problem: VariationalProblem, q: Iterate) -> Iterate:
    """A2.2 step 3: new knots and multipliers as the means of their neighbours."""

    def means(values: NDArray) -> NDArray:
        if not values.shape[1]:
            return np.zeros((2 * values.shape[0] + 1, 0))
        return refine(values, values[:1], values[-1:])

    return Iterate(refine(q.x, problem.y0, problem.yn), means(q.mu), means(q.lam))


def solve(
    problem: VariationalProblem,
    partitions: int,
    settings: NewtonSettings = NewtonSettings(),
    initial_guess: Callable[[NDArray], NDArray] | None = None,
) -> Solution:
    """Solve P2.6 on ``partitions`` time partitions by A2.2 with the barrier of Eq. 2.4.7.

    Raises:
        ConstraintViolationError: y₀ or yₙ violates a constraint (by how much is stated).
        InfeasibleGuessError: the initial guess is not strictly inside the inequalities.
        ConvergenceError: the tolerance was not met within the iteration budget.
    """
    problem.check_boundary(settings.boundary_tolerance)
    guess = initial_guess or linear_guess(problem)
    log: list[IterationRecord] = []
    levels = partition_schedule(partitions, settings.initial_partitions)
    for level, n in enumerate(levels):
        disc = Discretization(problem, n)
        if level == 0:
            q = _initial_iterate(problem, disc, guess, settings.barrier_initial)
        else:
            q = _refined_iterate(problem, q)
        schedule = [0.0]
        if problem.inequalities:  # a refined level starts close to its solution: final τ only
            schedule = _barrier_schedule(settings)[-1 if level else 0 :]
        for stage, barrier in enumerate(schedule):
            kkt = _KKT(disc, barrier)
            last = stage == len(schedule) - 1 and n == levels[-1]
            tolerance = settings.tolerance if last else settings.stage_tolerance
            v, residual = newton_solve(kkt, kkt.join(q), settings, log, tolerance)
            q = kkt.split(v)
    knots = disc.knots(q.x.reshape(-1))
    return Solution(
        disc.times,
        knots,
        q.mu,
        q.lam,
        disc.cost(knots),
        residual,
        sum(r.step > 0 for r in log),
        log,
    )


def _check_strictly_feasible(problem: VariationalProblem, x: NDArray) -> None:
    for j, constraint in enumerate(problem.inequalities):
        worst = float(np.max(constraint(x).value))
        if worst >= 0.0:
            raise InfeasibleGuessError(
                f"initial guess violates inequality constraint {j} by {worst:.3g}: "
                "the barrier method needs a strictly feasible start"
            )


def quadratic_constants(log: list[IterationRecord]) -> list[float]:
    """‖F⁺‖/‖F‖² for successive iterations of the last Newton solve (final n and τ).

    Bounded constants in the last iterations mean quadratic convergence.
    """
    last = log[-1]
    residuals = [
        r.residual for r in log if r.partitions == last.partitions and r.barrier == last.barrier
    ]
    return [b / a**2 for a, b in itertools.pairwise(residuals) if a > 0.0]


def format_log(log: list[IterationRecord]) -> str:
    """The iteration log as a table (n, τ, iteration, ‖F‖, step length, shift δ, J′)."""
    lines = [
        f"{'n':>5} {'barrier':>9} {'it':>3} {'|grad J~|':>11} {'step':>8} {'shift':>8} {'cost':>16}"
    ]
    lines += [
        f"{r.partitions:5d} {r.barrier:9.1e} {r.iteration:3d} {r.residual:11.3e} "
        f"{r.step:8.2g} {r.shift:8.1e} {r.cost:16.10g}"
        for r in log
    ]
    return "\n".join(lines)
