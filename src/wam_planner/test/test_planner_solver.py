"""General solver: Examples 2.1 and 2.2, exact derivatives, barrier, and clear failures."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.optimize

from wam_planner.constraints import box_bounds
from wam_planner.discretization import Discretization
from wam_planner.examples import example_2_1, example_2_2
from wam_planner.lagrangians import SquaredNorm, TangentialAcceleration
from wam_planner.newton import (
    ConvergenceError,
    InfeasibleGuessError,
    NewtonSettings,
    partition_schedule,
    refine,
    solve,
)
from wam_planner.problem import ConstraintViolationError, VariationalProblem
from wam_planner.surfaces import Sphere


def test_example_2_1_knots_match_the_cubic_within_0_1_percent() -> None:
    errors = {
        points: example_2_1.relative_error(example_2_1.solve_cubic(points))
        for points in (9, 19, 29)
    }
    assert errors[19] < 1e-3 and errors[29] < 1e-3
    assert 3e-3 < errors[9] < 5e-3  # the discretization error quoted as about 0.4 %


def test_examples_2_1_and_2_2_keep_their_numbers() -> None:
    """Costs and errors as first reproduced (issue 8 keeps them)."""
    for points, error, cost in (
        (9, 0.003604898041299129, 4705.882352941173),
        (19, 0.000914675622419083, 4776.11940298507),
        (29, 0.0004076492241826613, 4789.3569844789345),
    ):
        solution = example_2_1.solve_cubic(points)
        assert example_2_1.relative_error(solution) == pytest.approx(error, rel=1e-9)
        assert solution.cost == pytest.approx(cost, rel=1e-12)
    assert example_2_2.solve_sphere().cost == pytest.approx(86.30296820706695, rel=1e-12)


def test_example_2_1_error_decreases_as_h_squared() -> None:
    def max_error(points: int) -> float:
        s = example_2_1.solve_cubic(points)
        return float(np.max(np.abs(s.knots[:, 0] - example_2_1.exact_cubic(s.times))))

    for coarse, fine in ((9, 19), (19, 39), (29, 59)):
        ratio = max_error(coarse) / max_error(fine)
        assert ratio == pytest.approx(((fine + 1) / (coarse + 1)) ** 2, rel=0.05)


def test_example_2_2_converges_quadratically_on_the_sphere() -> None:
    solution = example_2_2.solve_sphere()
    assert solution.residual <= 1e-8
    np.testing.assert_allclose(np.linalg.norm(solution.knots, axis=1), 1.0, atol=1e-10)
    assert_quadratic(solution.log)


def assert_quadratic(log) -> None:
    """Within each n, the last Newton iterations satisfy ‖r⁺‖ ≤ 10 ‖r‖² (quadratic)."""
    pairs = []
    for n in {r.partitions for r in log}:
        residuals = [r.residual for r in log if r.partitions == n and r.barrier == log[-1].barrier]
        pairs += [(a, b) for a, b in itertools.pairwise(residuals) if a < 1.0 and b > 1e-11]
    assert len(pairs) >= 2 and all(b <= 10.0 * a**2 for a, b in pairs)


def _random_problem(rng: np.random.Generator) -> VariationalProblem:
    y0, yn = rng.normal(size=3), rng.normal(size=3)
    y0, yn = y0 / np.linalg.norm(y0), yn / np.linalg.norm(yn)
    return VariationalProblem(
        0.0,
        2.0,
        y0,
        yn,
        rng.normal(size=3),
        rng.normal(size=3),
        velocity_terms=[SquaredNorm(0.7)],
        acceleration_terms=[TangentialAcceleration(), SquaredNorm(0.1)],
        equalities=[Sphere(np.zeros(3), 1.0)],
    )


def test_discretized_gradient_and_hessian_match_finite_differences() -> None:
    rng = np.random.default_rng(3)
    disc = Discretization(_random_problem(rng), 7)
    x = rng.normal(size=disc.unknowns)
    ev = disc.evaluate(x)
    step = 1e-6
    fd_gradient = np.array(
        [
            (disc.evaluate(x + step * e).cost - disc.evaluate(x - step * e).cost) / (2 * step)
            for e in np.eye(x.size)
        ]
    )
    np.testing.assert_allclose(ev.gradient, fd_gradient, rtol=1e-6, atol=1e-6)
    fd_hessian = np.array(
        [
            (disc.evaluate(x + step * e).gradient - disc.evaluate(x - step * e).gradient)
            / (2 * step)
            for e in np.eye(x.size)
        ]
    )
    np.testing.assert_allclose(ev.hessian.toarray(), fd_hessian, rtol=1e-5, atol=1e-5)


def test_tangential_acceleration_derivatives_match_finite_differences() -> None:
    rng = np.random.default_rng(4)
    y, z = rng.normal(size=(1, 3)), rng.normal(size=(1, 3))
    term = TangentialAcceleration()
    d = term(np.zeros(1), y, z)
    w = np.hstack([y, z])[0]
    step = 1e-6

    def at(v):
        return term(np.zeros(1), v[None, :3], v[None, 3:])

    fd_g = [(at(w + step * e).value[0] - at(w - step * e).value[0]) / (2 * step) for e in np.eye(6)]
    fd_h = [
        (at(w + step * e).gradient[0] - at(w - step * e).gradient[0]) / (2 * step)
        for e in np.eye(6)
    ]
    np.testing.assert_allclose(d.gradient[0], fd_g, rtol=1e-7, atol=1e-7)
    np.testing.assert_allclose(d.hessian[0], np.array(fd_h), rtol=1e-6, atol=1e-6)


def _bounded_cubic(upper: float) -> VariationalProblem:
    return VariationalProblem(
        0.0,
        1.0,
        [0.0],
        [10.0],
        [-10.0],
        [-10.0],
        acceleration_terms=[SquaredNorm(1.0)],
        inequalities=box_bounds([-np.inf], [upper]),
    )


def test_barrier_solution_matches_bounded_least_squares_with_an_active_bound() -> None:
    problem = _bounded_cubic(10.05)
    solution = solve(problem, 32, initial_guess=lambda t: 5.0 * t[:, None])
    y = solution.knots[:, 0]
    assert solution.residual <= 1e-8
    assert np.all(y < 10.05) and np.max(y) > 10.049  # the unconstrained maximum is 10.19
    # J′ is the quadratic ½ xᵀHx + gᵀx + J′(0): the reference is the exact bounded least
    # squares min ½‖Lᵀx + L⁻¹g‖² (H = LLᵀ) by scipy's active-set solver.
    disc = Discretization(problem, 32)
    at_zero = disc.evaluate(np.zeros(31))
    factor = np.linalg.cholesky(at_zero.hessian.toarray())
    reference = scipy.optimize.lsq_linear(
        factor.T,
        -np.linalg.solve(factor, at_zero.gradient),
        bounds=(-np.inf, 10.05),
        method="bvls",
        tol=1e-14,
    )
    assert reference.success
    assert solution.cost == pytest.approx(disc.evaluate(reference.x).cost, rel=1e-6)


def test_infeasible_initial_guess_is_reported() -> None:
    with pytest.raises(InfeasibleGuessError, match=r"by 0\.95"):
        solve(_bounded_cubic(10.05), 16, initial_guess=lambda t: np.full((t.size, 1), 11.0))


def test_boundary_off_the_constraint_is_reported_with_its_size() -> None:
    problem = example_2_2.problem()
    problem.yn = np.array([0.0, 1.1, 0.0])
    with pytest.raises(
        ConstraintViolationError, match=r"goal violates equality constraint 0 by 0\.1"
    ):
        solve(problem, 8)


def test_iteration_budget_exhaustion_reports_the_residual() -> None:
    with pytest.raises(ConvergenceError, match=r"residual ‖∇J̃′‖ = \d"):
        solve(example_2_2.problem(), 16, NewtonSettings(max_iterations=1), example_2_2.geodesic)


def test_a2_2_schedule_and_refinement() -> None:
    assert partition_schedule(64, 8) == [8, 16, 32, 64]
    assert partition_schedule(30, 8) == [15, 30]
    fine = refine(np.array([[2.0], [4.0]]), np.array([0.0]), np.array([6.0]))
    np.testing.assert_allclose(fine[:, 0], [1.0, 2.0, 3.0, 4.0, 5.0])
