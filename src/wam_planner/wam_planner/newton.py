"""Newton's method on the stationarity system of P2.6 (A2.1/A2.2) with the barrier of Eq. 2.4.7.

The unknowns Q are the interior knots and one multiplier per equality constraint per interior
knot (Eq. 2.4.5). Newton solves ∇J̃′(Q) = 0 for

    J̃′ = J′(y) + h Σₖ Σᵢ μᵢₖ Cᵢ(yₖ) − τ h Σₖ Σⱼ log(−C′ⱼ(yₖ)),

i.e. Eq. 2.3.26 plus the interior-point barrier of Eq. 2.4.7 with barrier parameter τ,
decreased geometrically from a strictly feasible start. The Hessian is assembled with the
unknowns ordered knot by knot (y_k, μ_k), which makes the KKT matrix banded with a bandwidth
independent of n; it is solved by banded LU (LAPACK gbsv), so one iteration costs O(n).

J̃′ is a saddle in μ, so the step length δ of Eq. 2.4.6 is found by backtracking on the merit
½‖∇J̃′‖², for which the Newton direction is a descent direction (directional derivative
−‖∇J̃′‖²); trial points outside the barrier's domain are rejected. The outer loop (A2.2)
doubles n and initialises the new knots and multipliers as the mean of their neighbours.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from wam_planner.discretization import Discretization, Evaluation
from wam_planner.problem import VariationalProblem


class ConvergenceError(RuntimeError):
    """Newton's method did not reach the tolerance within the iteration budget."""


class InfeasibleGuessError(ValueError):
    """The initial guess does not satisfy the inequality constraints strictly."""


@dataclass(frozen=True)
class NewtonSettings:
    """Tolerances and budgets of A2.2 and the barrier schedule."""

    tolerance: float = 1e-8  # on ‖∇J̃′‖
    max_iterations: int = 50  # per Newton solve (one n, one τ)
    initial_partitions: int = 8  # the small n of A2.2 step 1 (upper bound)
    barrier_initial: float = 1e-3
    barrier_final: float = 1e-8
    barrier_decrease: float = 0.1
    armijo: float = 1e-4
    min_step: float = 1e-10
    rounding_residual: float = 1e-12  # relative floor of ‖∇J̃′‖ (see _at_rounding_floor)
    stage_tolerance: float = 1e-4  # on ‖∇J̃′‖ in the barrier stages before the last
    inactive_slack: float = 1e-2  # min −C′ above which a refined level skips the τ schedule
    boundary_tolerance: float = 1e-9


@dataclass(frozen=True)
class IterationRecord:
    """One Newton iteration: partitions, barrier τ, ‖∇J̃′‖ before the step, step length δ."""

    partitions: int
    barrier: float
    iteration: int
    residual: float
    step: float
    cost: float


@dataclass
class Solution:
    """The discretized optimum: knots y_k (n+1, p) at ``times``, multipliers μ (n−1, m)."""

    times: NDArray
    knots: NDArray
    multipliers: NDArray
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


class _KKT:
    """Residual ∇J̃′ and its banded Hessian for one discretization and barrier τ."""

    def __init__(self, disc: Discretization, barrier: float) -> None:
        self.disc, self.barrier = disc, barrier
        self.p = disc.problem.dimension
        self.m = len(disc.problem.equalities)
        self.s = self.p + self.m
        knots = disc.n - 1
        self.y_index = (np.arange(knots)[:, None] * self.s + np.arange(self.p)).reshape(-1)
        self.mu_index = (np.arange(knots)[:, None] * self.s + self.p + np.arange(self.m)).reshape(
            -1
        )

    def split(self, v: NDArray) -> tuple[NDArray, NDArray]:
        return v[self.y_index], v[self.mu_index].reshape(self.disc.n - 1, self.m)

    def join(self, x: NDArray, mu: NDArray) -> NDArray:
        v = np.empty(x.size + mu.size)
        v[self.y_index], v[self.mu_index] = x, mu.reshape(-1)
        return v

    def feasible(self, v: NDArray) -> bool:
        if not self.disc.problem.inequalities:
            return True
        x, _ = self.split(v)
        return bool(np.all(self.disc.evaluate(x).inequalities.value < 0.0))

    def residual(self, v: NDArray) -> tuple[NDArray, Evaluation | None]:
        """∇J̃′ at v, or ``None`` evaluation where the barrier is +∞."""
        x, mu = self.split(v)
        ev = self.disc.evaluate(x)
        ineq = ev.inequalities
        if ineq.value.size and np.any(ineq.value >= 0.0):
            return np.full(v.size, np.inf), None
        h = self.disc.h
        gy = ev.gradient.reshape(-1, self.p) + h * np.einsum(
            "km,kmp->kp", mu, ev.equalities.gradient
        )
        if ineq.value.size:
            gy -= self.barrier * h * np.einsum("kj,kjp->kp", 1.0 / ineq.value, ineq.gradient)
        return self.join(gy.reshape(-1), h * ev.equalities.value), ev

    def solve(self, v: NDArray, ev: Evaluation, rhs: NDArray) -> tuple[NDArray, float]:
        """Solve (Hessian of J̃′) d = rhs by banded LU; also return the largest |entry|."""
        rows, cols, data = self._entries(v, ev)
        bw = int(np.max(np.abs(rows - cols)))
        banded = np.zeros((2 * bw + 1, v.size))
        np.add.at(banded, (bw + rows - cols, cols), data)
        step = scipy.linalg.solve_banded((bw, bw), banded, rhs, check_finite=False)
        return step, float(np.max(np.abs(banded)))

    def _entries(self, v: NDArray, ev: Evaluation) -> tuple[NDArray, NDArray, NDArray]:
        _, mu = self.split(v)
        h, p, s = self.disc.h, self.p, self.s
        coo = ev.hessian.tocoo()
        rows = [coo.row // p * s + coo.row % p]
        cols = [coo.col // p * s + coo.col % p]
        data = [coo.data]
        knot = np.zeros((mu.shape[0], s, s))
        eq = ev.equalities
        knot[:, :p, :p] = h * np.einsum("km,kmpq->kpq", mu, eq.hessian)
        knot[:, p:, :p] = h * eq.gradient
        knot[:, :p, p:] = h * np.swapaxes(eq.gradient, 1, 2)
        ineq = ev.inequalities
        if ineq.value.size:
            inv = 1.0 / ineq.value
            knot[:, :p, :p] += (
                self.barrier
                * h
                * (
                    np.einsum("kj,kjp,kjq->kpq", inv**2, ineq.gradient, ineq.gradient)
                    - np.einsum("kj,kjpq->kpq", inv, ineq.hessian)
                )
            )
        base = np.arange(mu.shape[0])[:, None, None] * s
        local = np.arange(s)
        rows.append((base + local[None, :, None] + 0 * local[None, None, :]).reshape(-1))
        cols.append((base + local[None, None, :] + 0 * local[None, :, None]).reshape(-1))
        data.append(knot.reshape(-1))
        return np.concatenate(rows), np.concatenate(cols), np.concatenate(data)


def newton_solve(
    kkt: _KKT,
    v: NDArray,
    settings: NewtonSettings,
    log: list[IterationRecord],
    tolerance: float,
) -> tuple[NDArray, float]:
    """Inner loop of A2.2 (Eq. 2.4.6) until ‖∇J̃′‖ ≤ tolerance; returns (Q, ‖∇J̃′‖).

    Also stops when no step reduces the merit and ‖∇J̃′‖ is at its floating-point floor
    (:func:`_at_rounding_floor`), which for badly scaled systems (large J′, small h, or a
    nearly active barrier) can lie above ``tolerance``; the returned norm says where.
    """
    r, ev = kkt.residual(v)
    if ev is None:
        raise InfeasibleGuessError("the iterate left the barrier's domain")
    for iteration in range(settings.max_iterations + 1):
        norm = float(np.linalg.norm(r))
        if norm <= tolerance:
            log.append(IterationRecord(kkt.disc.n, kkt.barrier, iteration, norm, 0.0, ev.cost))
            return v, norm
        if iteration == settings.max_iterations:
            break
        d, scale = kkt.solve(v, ev, -r)
        step, merit = 1.0, 0.5 * norm**2
        while True:
            trial = v + step * d
            r_trial, ev_trial = kkt.residual(trial)
            if ev_trial is not None and 0.5 * float(r_trial @ r_trial) <= merit * (
                1.0 - 2.0 * settings.armijo * step
            ):
                break
            step *= 0.5
            if step < settings.min_step:
                if _at_rounding_floor(norm, v, scale, settings):
                    log.append(
                        IterationRecord(kkt.disc.n, kkt.barrier, iteration, norm, 0.0, ev.cost)
                    )
                    return v, norm
                raise ConvergenceError(
                    f"line search failed at n={kkt.disc.n}, barrier {kkt.barrier:.1e}: "
                    f"residual ‖∇J̃′‖ = {norm:.3e} after {iteration} iterations"
                )
        log.append(IterationRecord(kkt.disc.n, kkt.barrier, iteration, norm, step, ev.cost))
        v, r, ev = trial, r_trial, ev_trial
    raise ConvergenceError(
        f"no convergence within {settings.max_iterations} Newton iterations at n={kkt.disc.n}: "
        f"residual ‖∇J̃′‖ = {float(np.linalg.norm(r)):.3e} > tolerance {tolerance:.1e}"
    )


def _at_rounding_floor(norm: float, v: NDArray, scale: float, settings: NewtonSettings) -> bool:
    """‖∇J̃′‖ is at its floating-point floor: ≤ ``rounding_residual`` ‖K‖ₘₐₓ (1 + ‖Q‖∞)."""
    return norm <= settings.rounding_residual * scale * (1.0 + float(np.max(np.abs(v))))


def _barrier_schedule(settings: NewtonSettings, start: float) -> list[float]:
    """τ from ``start`` down to ``barrier_final`` by ``barrier_decrease`` (Eq. 2.4.7)."""
    schedule = [start]
    while schedule[-1] * settings.barrier_decrease >= settings.barrier_final * (1 - 1e-12):
        schedule.append(schedule[-1] * settings.barrier_decrease)
    return schedule


def _barrier_start(
    problem: VariationalProblem, x: NDArray, settings: NewtonSettings, first: bool
) -> float:
    """τ₀: the full schedule on the first level or near active bounds, else the final τ."""
    if first:
        return settings.barrier_initial
    slack = min(float(np.min(-c(x).value)) for c in problem.inequalities)
    return settings.barrier_final if slack > settings.inactive_slack else settings.barrier_initial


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
    v = mu = None
    x = None
    residual = np.inf
    for level, n in enumerate(partition_schedule(partitions, settings.initial_partitions)):
        disc = Discretization(problem, n)
        m = len(problem.equalities)
        if level == 0:
            x = np.asarray(guess(disc.times[1:-1]), dtype=float).reshape(n - 1, -1)
            mu = np.zeros((n - 1, m))
            _check_strictly_feasible(problem, x)
        else:
            x = refine(x, problem.y0, problem.yn)
            mu = refine(mu, mu[:1], mu[-1:]) if m else np.zeros((n - 1, 0))
        schedule = [0.0]
        if problem.inequalities:
            schedule = _barrier_schedule(settings, _barrier_start(problem, x, settings, level == 0))
        for stage, barrier in enumerate(schedule):
            kkt = _KKT(disc, barrier)
            last = stage == len(schedule) - 1
            tolerance = settings.tolerance if last else settings.stage_tolerance
            v, residual = newton_solve(kkt, kkt.join(x.reshape(-1), mu), settings, log, tolerance)
            x, mu = kkt.split(v)
            x = x.reshape(n - 1, -1)
    knots = disc.knots(x.reshape(-1))
    return Solution(
        disc.times, knots, mu, disc.cost(knots), residual, sum(r.step > 0 for r in log), log
    )


def _check_strictly_feasible(problem: VariationalProblem, x: NDArray) -> None:
    for j, constraint in enumerate(problem.inequalities):
        worst = float(np.max(constraint(x).value))
        if worst >= 0.0:
            raise InfeasibleGuessError(
                f"initial guess violates inequality constraint {j} by {worst:.3g}: "
                "the barrier method needs a strictly feasible start"
            )


def format_log(log: list[IterationRecord]) -> str:
    """The iteration log as a table (n, τ, iteration, ‖∇J̃′‖, δ, J′)."""
    lines = [f"{'n':>5} {'barrier':>9} {'it':>3} {'|grad J~|':>11} {'step':>8} {'cost':>16}"]
    lines += [
        f"{r.partitions:5d} {r.barrier:9.1e} {r.iteration:3d} {r.residual:11.3e} "
        f"{r.step:8.2g} {r.cost:16.10g}"
        for r in log
    ]
    return "\n".join(lines)
