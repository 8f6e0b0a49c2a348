"""The same discretized Example 2.3 solved by CasADi+IPOPT reaches the same cost and knots."""

from __future__ import annotations

import numpy as np
import pytest

from wam_description.model import shared_model
from wam_planner.constraints import box_bounds
from wam_planner.discretization import Discretization
from wam_planner.examples import example_2_3
from wam_planner.newton import solve
from wam_planner.planner import Planner

ipopt_reference = pytest.importorskip("wam_planner.ipopt_reference")  # needs casadi


@pytest.mark.parametrize("partitions", [16, 64])
def test_ipopt_reaches_the_same_cost_within_1e_6(partitions: int) -> None:
    model = shared_model("pawn")
    planner = Planner(model)
    sphere = example_2_3.sphere()
    start = planner.project(example_2_3.START_SEED, sphere)
    goal = planner.project(example_2_3.GOAL_SEED, sphere)
    request = example_2_3.plan_request(start, goal, partitions)
    ours = planner.solve(request)
    problem = planner.problem(request)
    disc = Discretization(problem, partitions)
    guess = planner.initial_guess(problem, sphere)(disc.times[1:-1])
    reference = ipopt_reference.solve_with_ipopt(model, request, guess)
    assert reference.status == "Solve_Succeeded"
    assert ours.cost == pytest.approx(reference.cost, rel=1e-6)
    assert disc.cost(reference.knots) == pytest.approx(reference.cost, rel=1e-12)
    np.testing.assert_allclose(ours.knots, reference.knots, atol=1e-6)


def test_an_active_joint_limit_matches_ipopt() -> None:
    """Example 2.3 with q₁ < 1.525 (its free optimum reaches 1.535): the bound is active."""
    model = shared_model("pawn")
    planner = Planner(model)
    sphere = example_2_3.sphere()
    start = planner.project(example_2_3.START_SEED, sphere)
    goal = planner.project(example_2_3.GOAL_SEED, sphere)
    request = example_2_3.plan_request(start, goal, 32)
    problem = planner.problem(request)
    upper = model.upper.copy()
    upper[0] = 1.525
    problem.inequalities = box_bounds(model.lower, upper)
    guess = planner.initial_guess(problem, sphere)
    ours = solve(problem, 32, planner.settings.newton, guess)
    assert ours.residual <= 1e-8
    assert 1.525 - 1e-6 < np.max(ours.knots[:, 0]) < 1.525
    disc = Discretization(problem, 32)
    reference = ipopt_reference.solve_with_ipopt(
        model, request, guess(disc.times[1:-1]), limits=(model.lower, upper)
    )
    assert reference.status == "Solve_Succeeded"
    assert ours.cost == pytest.approx(reference.cost, rel=1e-6)
