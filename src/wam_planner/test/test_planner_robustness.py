"""A success is usable: the usability checks, A2.3 on one branch, seeded random tasks, Ex. 2.2 at
large n against IPOPT. The full random task set:
``benchmarks/bench_planner.py --robustness``."""

from __future__ import annotations

import numpy as np
import pytest

from wam_description.model import shared_model
from wam_planner.examples import example_2_2, example_2_3
from wam_planner.interpolation import Interpolant, InterpolationError
from wam_planner.planner import STAGES, Planner, PlanningError
from wam_planner.random_tasks import random_task
from wam_planner.usability import Expected, UnusablePlanError, check
from wam_planner.wam_costs import SurfaceConstraint


@pytest.fixture(scope="module")
def planner() -> Planner:
    return Planner(shared_model("pawn"))


def _smooth(planner: Planner, period: float = 1e-3):
    """A quintic rest-to-rest joint path inside the limits (no surface), and what it meets."""
    t = np.arange(0.0, 1.0 + period / 2, period)
    s, sd, sdd = (
        10 * t**3 - 15 * t**4 + 6 * t**5,
        30 * t**2 - 60 * t**3 + 30 * t**4,
        (60 * t - 180 * t**2 + 120 * t**3),
    )
    start, goal = np.array([0.0, 0.5, 0.0, 1.5]), np.array([0.4, 0.8, -0.3, 1.9])
    q = start + s[:, None] * (goal - start)
    qd, qdd = sd[:, None] * (goal - start), sdd[:, None] * (goal - start)
    m = planner.model
    expected = Expected(start, goal, np.zeros(4), np.zeros(4), m.lower, m.upper, m.velocity_limit)
    return t, q, qd, qdd, expected


def test_usability_check_names_each_defect(planner) -> None:
    t, q, qd, qdd, expected = _smooth(planner)
    check(planner.kinematics, None, t, q, qd, qdd, expected)  # the smooth path passes
    jump = q.copy()
    jump[500:, 1] += 0.3
    with pytest.raises(UnusablePlanError, match=r"joint 2 jumps by 0\.3\d* rad between t=0\.499"):
        check(planner.kinematics, None, t, jump, qd, qdd, expected)
    outside = q.copy()
    outside[:, 3] += 1.3  # q₄ up to 3.2 > 3.14
    with pytest.raises(UnusablePlanError, match=r"joint 4 outside its limits by 0\.05\d* rad"):
        check(planner.kinematics, None, t, outside, qd, qdd, expected)
    with pytest.raises(UnusablePlanError, match=r"velocities disagree with the finite diff"):
        check(planner.kinematics, None, t, q, 1.1 * qd, qdd, expected)
    with pytest.raises(UnusablePlanError, match=r"accelerations disagree with the finite diff"):
        check(planner.kinematics, None, t, q, qd, 0.8 * qdd, expected)
    sphere = example_2_3.sphere()
    with pytest.raises(UnusablePlanError, match=r"tip 0\.\d+ m off the surface at t="):
        check(planner.kinematics, sphere, t, q, qd, qdd, expected)


def _finite_difference_errors(t, q, qd, qdd) -> tuple[float, float]:
    dt = np.diff(t)[:, None]
    velocity = np.abs(np.diff(q, axis=0) / dt - 0.5 * (qd[1:] + qd[:-1])).max()
    acceleration = np.abs(np.diff(qd, axis=0) / dt - 0.5 * (qdd[1:] + qdd[:-1])).max()
    return float(velocity), float(acceleration)


def test_a2_3_passes_through_the_knots_with_consistent_derivatives(planner) -> None:
    """Example 2.3: the lifted path meets every knot, J q̇ = ṗ, and q̇, q̈ are q's derivatives."""
    sphere = example_2_3.sphere()
    start = planner.project(example_2_3.START_SEED, sphere)
    goal = planner.project(example_2_3.GOAL_SEED, sphere)
    solution = planner.solve(example_2_3.plan_request(start, goal))
    zero = np.zeros(4)
    interpolant = Interpolant(
        planner.kinematics, sphere, solution.times, solution.knots, zero, zero
    )
    at_knots = interpolant.sample(solution.times)
    np.testing.assert_allclose(at_knots.positions, solution.knots, atol=1e-9)
    t = np.linspace(0.0, example_2_3.DURATION, 8001)  # the knots on the grid (q⃛ jumps there)
    s = interpolant.sample(t)
    constraint = SurfaceConstraint(planner.kinematics, sphere)(s.positions)
    assert np.max(np.abs(constraint.value)) <= 1e-10
    assert np.max(np.abs(np.einsum("kq,kq->k", constraint.gradient, s.velocities))) <= 1e-9
    velocity, acceleration = _finite_difference_errors(
        t, s.positions, s.velocities, s.accelerations
    )
    # O(Δt²) of the trapezoidal rule, relative to the largest rates
    assert velocity <= 1e-4 * (1 + np.abs(s.velocities).max())
    assert acceleration <= 1e-4 * (1 + np.abs(s.accelerations).max())
    assert np.max(np.abs(np.diff(s.positions, axis=0))) <= 0.01  # 0.25 ms apart: no jumps


# a seeded random subset of the benchmark's tasks (see random_tasks), fast ones; table 1
# has samples near the end whose Hermite prediction is poor (lifted again by continuation)
SUBSET = [("sphere-across", 0), ("table", 1), ("table", 2), ("wall", 2), ("limits", 2)]


@pytest.mark.parametrize(("kind", "index"), SUBSET)
def test_a_random_task_is_usable_or_refused_with_its_stage(planner, kind, index) -> None:
    task = random_task(planner, kind, index, seed=0)
    request = task.request
    try:
        plan = planner.plan(request)
    except PlanningError as err:
        assert err.stage in STAGES and str(err).startswith(err.stage)
        return
    s, model = plan.samples, planner.model
    distance = SurfaceConstraint(planner.kinematics, request.surface)(s.positions).value
    assert np.max(np.abs(distance)) <= 1e-6
    assert np.all(s.positions >= model.lower) and np.all(s.positions <= model.upper)
    assert np.all(np.abs(s.velocities) <= model.velocity_limit)
    steps = np.abs(np.diff(s.positions, axis=0))
    assert np.all(steps <= 1.01 * model.velocity_limit * np.diff(s.times)[:, None])
    velocity, acceleration = _finite_difference_errors(s.times, s.positions, s.velocities,
                                                       s.accelerations)  # fmt: skip
    assert velocity <= 1e-3 * (1 + np.abs(s.velocities).max())
    assert acceleration <= 1e-2 * (1 + np.abs(s.accelerations).max())
    np.testing.assert_allclose(s.positions[[0, -1]], [request.start, request.goal], atol=1e-8)
    assert plan.duration == pytest.approx(plan.time_scale * request.duration)


@pytest.mark.parametrize("partitions", [256, 512, 1024])
def test_example_2_2_converges_at_large_n_to_the_ipopt_cost(partitions: int) -> None:
    """The scaled test (ε σ ‖y‖ √N) lets Newton stop at the rounding floor of ‖F‖ ∝ h⁻³."""
    ipopt_reference = pytest.importorskip("wam_planner.ipopt_reference")
    ours = example_2_2.solve_sphere(partitions)
    reference = ipopt_reference.solve_example_2_2_with_ipopt(partitions)
    assert reference.status == "Solve_Succeeded"
    assert ours.cost == pytest.approx(reference.cost, rel=1e-10)
    np.testing.assert_allclose(ours.knots, reference.knots, atol=1e-7)


def test_an_end_near_a_limit_stays_inside_it_for_all_t(planner) -> None:
    """tilted 2: joint 1 runs along its upper limit and ends 6 mrad from it; the spline
    through knots at the bound overshoots it by 19 mrad. The refinement's margins bound the
    interior knots even where they exclude the goal (P2.6's ends are data): usable plan."""
    request = random_task(planner, "tilted", 2, seed=0).request
    assert planner.model.upper[0] - request.goal[0] < 0.01
    plan = planner.plan(request)
    positions = plan.samples.positions
    assert np.all(positions >= planner.model.lower) and np.all(positions <= planner.model.upper)
    assert np.max(positions[:, 0]) > planner.model.upper[0] - 0.05  # the bound is active


def test_where_a2_3_fails_on_one_optimum_the_next_attempt_is_interpolated(planner) -> None:
    """table 0: the A2.2 optimum sweeps the arm through q₂ = 0 between two knots and A2.3
    stalls there; the straight line's optimum at the final n is usable."""
    request = random_task(planner, "table", 0, seed=0).request
    first = planner.solve(request)
    with pytest.raises(InterpolationError):
        Interpolant(planner.kinematics, request.surface, first.times, first.knots,
                    request.start_velocity, request.goal_velocity).sample(
                        np.linspace(0.0, request.duration, 4001))  # fmt: skip
    plan = planner.plan(request)
    assert plan.solution.cost > first.cost  # another (local) optimum
    positions = plan.samples.positions
    assert np.all(positions >= planner.model.lower) and np.all(positions <= planner.model.upper)


def test_the_limit_refinement_follows_the_overshoot(planner) -> None:
    """seed-1 table 0: the cubic through knots at joint 3's bound overshoots it; the
    overshoot moves with the bound only in part (its excess fell by a third a round and
    0.36 mrad were left after the three rounds). With the bound tightened by the excess
    over the measured response, the plan stays inside the limits."""
    request = random_task(planner, "table", 0, seed=1).request
    plan = planner.plan(request)
    positions = plan.samples.positions
    assert np.all(positions >= planner.model.lower) and np.all(positions <= planner.model.upper)
    assert np.max(positions[:, 2]) > planner.model.upper[2] - 0.06  # near the bound
