"""Example 2.2: minimum tangential acceleration on S² (Eq. 2.5.4, Fig. 2.7).

y₀ = (0, 0, 1), y₁ = (0, 1, 0); the printed boundary velocities are garbled and read as
ξ₀ = (2, −2, 0), ξ₁ = (1, 0, −1), the only reading tangent to the sphere at y₀ and y₁. The
initial guess is equally spaced points on the geodesic, as in the thesis.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from wam_planner.examples.common import output_directory, plt, save
from wam_planner.lagrangians import TangentialAcceleration
from wam_planner.newton import Solution, format_log, solve
from wam_planner.problem import VariationalProblem
from wam_planner.surfaces import Sphere

START, GOAL = np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0])
START_VELOCITY, GOAL_VELOCITY = np.array([2.0, -2.0, 0.0]), np.array([1.0, 0.0, -1.0])
PARTITIONS = 64


def problem() -> VariationalProblem:
    return VariationalProblem(
        0.0,
        1.0,
        START,
        GOAL,
        START_VELOCITY,
        GOAL_VELOCITY,
        acceleration_terms=[TangentialAcceleration()],
        equalities=[Sphere(np.zeros(3), 1.0)],
    )


def geodesic(t: NDArray) -> NDArray:
    """Equally spaced points on the great circle from START to GOAL."""
    angle = 0.5 * np.pi * t
    return np.cos(angle)[:, None] * START + np.sin(angle)[:, None] * GOAL


def solve_sphere(partitions: int = PARTITIONS) -> Solution:
    return solve(problem(), partitions, initial_guess=geodesic)


def run(argv: list[str]) -> None:
    out = output_directory(__doc__.splitlines()[0], argv)
    solution = solve_sphere()
    print(format_log(solution.log))
    radius_error = np.max(np.abs(np.linalg.norm(solution.knots, axis=1) - 1.0))
    print(f"n = {solution.partitions}, ‖∇J̃′‖ = {solution.residual:.2e}, cost {solution.cost:.8g}")
    print(f"max | ‖y_k‖ − 1 | = {radius_error:.2e}")
    figure = plt.figure()
    axes = figure.add_subplot(projection="3d")
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 40), np.linspace(0, np.pi, 20))
    axes.plot_wireframe(
        np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v), color="0.8", linewidth=0.5
    )
    axes.plot(*solution.knots.T, "r.", label="computed points")
    axes.set(xlabel="x", ylabel="y", zlabel="z", title="Fig. 2.7")
    axes.legend()
    save(figure, out / "fig_2_7_sphere.png")


def main() -> None:
    from wam_description.node_support import run_script

    run_script(run)
