"""Example 2.1: the cubic spline as the minimiser of ∫ ÿ² dt (Figs. 2.5 and 2.6).

y(0) = 0, y(1) = 10, ẏ(0) = ẏ(1) = −10; the Euler–Lagrange equation y⁗ = 0 (Eq. 2.5.3) gives
the cubic y(t) = −40t³ + 60t² − 10t, compared with the knots computed for 9, 19, 29 points.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from wam_planner.examples.common import output_directory, plt, save
from wam_planner.lagrangians import SquaredNorm
from wam_planner.newton import Solution, solve
from wam_planner.problem import VariationalProblem

POINT_COUNTS = (9, 19, 29)


def exact_cubic(t: NDArray) -> NDArray:
    """The Euler–Lagrange solution for y₀ = 0, y₁ = 10, ξ₀ = ξ₁ = −10."""
    return -40.0 * t**3 + 60.0 * t**2 - 10.0 * t


def solve_cubic(points: int) -> Solution:
    """The discretized optimum with ``points`` interior knots (n = points + 1)."""
    problem = VariationalProblem(
        0.0, 1.0, [0.0], [10.0], [-10.0], [-10.0], acceleration_terms=[SquaredNorm(1.0)]
    )
    return solve(problem, points + 1)


def relative_error(solution: Solution) -> float:
    """max |y_k − y(t_k)| relative to max |y(t)| on [0, 1]."""
    fine = exact_cubic(np.linspace(0.0, 1.0, 2001))
    error = solution.knots[:, 0] - exact_cubic(solution.times)
    return float(np.max(np.abs(error)) / np.max(np.abs(fine)))


def run(argv: list[str]) -> None:
    out = output_directory(__doc__.splitlines()[0], argv)
    solutions = {points: solve_cubic(points) for points in POINT_COUNTS}
    for points, solution in solutions.items():
        print(f"{points:2d} points: max error {100 * relative_error(solution):.3f} % of max |y|")
    t = np.linspace(0.0, 1.0, 400)
    figure, axes = plt.subplots()
    axes.plot(t, exact_cubic(t), "b-", label="cubic spline (Eq. 2.5.3)")
    axes.plot(solutions[19].times, solutions[19].knots[:, 0], "ro", label="computed points")
    axes.set(xlabel="t", ylabel="y", title="Fig. 2.5")
    axes.legend()
    save(figure, out / "fig_2_5_cubic_spline.png")
    figure, axes = plt.subplots()
    for (points, solution), style in zip(solutions.items(), ("r.-", "b.-", "g.-"), strict=True):
        error = solution.knots[:, 0] - exact_cubic(solution.times)
        axes.plot(solution.times, error, style, label=f"{points} points")
    axes.set(xlabel="t", ylabel="y_k − y(t_k)", title="Fig. 2.6: numerical error")
    axes.legend()
    save(figure, out / "fig_2_6_error.png")


def main() -> None:
    from wam_description.node_support import run_script

    run_script(run)
