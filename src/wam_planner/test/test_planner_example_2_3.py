"""Example 2.3 (the WAM on the sphere): convergence, A2.3 samples, projection, time scaling."""

from __future__ import annotations

import numpy as np
import pytest

from wam_description.model import shared_model
from wam_planner.examples import example_2_3
from wam_planner.newton import quadratic_constants
from wam_planner.planner import Planner, PlanRequest, Weights
from wam_planner.surfaces import Plane
from wam_planner.time_scaling import scale_time, velocity_scale
from wam_planner.wam_costs import SurfaceConstraint


@pytest.fixture(scope="module")
def planner() -> Planner:
    return Planner(shared_model("pawn"))


@pytest.fixture(scope="module")
def example(planner: Planner):
    sphere = example_2_3.sphere()
    start = planner.project(example_2_3.START_SEED, sphere)
    goal = planner.project(example_2_3.GOAL_SEED, sphere)
    request = example_2_3.plan_request(start, goal)
    return request, planner.plan(request)


def test_example_2_3_converges_quadratically_inside_the_joint_limits(planner, example) -> None:
    request, plan = example
    solution = plan.solution
    assert solution.partitions == example_2_3.PARTITIONS
    assert solution.residual <= 1e-8
    constants = quadratic_constants(solution.log)
    assert len(constants) >= 2 and max(constants[-2:]) <= 100.0  # ‖F⁺‖ ≤ 100 ‖F‖²
    knots = solution.knots
    assert np.all(knots > planner.model.lower) and np.all(knots < planner.model.upper)
    constraint = SurfaceConstraint(planner.kinematics, request.surface)
    assert np.max(np.abs(constraint(knots).value)) <= 1e-10


def test_example_2_3_keeps_its_numbers(example) -> None:
    """The optimum and the time scaling of Example 2.3 as first reproduced (issue 8 keeps them)."""
    _, plan = example
    assert plan.solution.cost == pytest.approx(-1.976014980666138, rel=1e-12)
    assert plan.time_scale == pytest.approx(1.5471679096366298, rel=1e-9)
    np.testing.assert_allclose(
        plan.solution.knots[32], [1.53365594, 1.32066676, -1.56159869, 2.39114536], atol=1e-8
    )


def test_a2_3_samples_stay_on_the_sphere_at_1_khz(planner, example) -> None:
    request, plan = example
    s = plan.samples
    np.testing.assert_allclose(np.diff(s.times)[:-1], example_2_3.SAMPLE_PERIOD, atol=1e-9)
    distance = np.abs(SurfaceConstraint(planner.kinematics, request.surface)(s.positions).value)
    assert distance.max() <= 1e-6 and s.max_violation <= 1e-6
    assert np.all(s.positions > planner.model.lower) and np.all(s.positions < planner.model.upper)
    np.testing.assert_allclose(s.positions[[0, -1]], [request.start, request.goal], atol=1e-9)
    np.testing.assert_allclose(s.velocities[[0, -1]], 0.0, atol=1e-9)
    # the time-scaled samples respect the velocity limits and keep J q̇ tangent
    assert plan.time_scale > 1.0 and s.times[-1] == pytest.approx(plan.time_scale * 2.0)
    assert np.all(np.abs(s.velocities) <= planner.model.velocity_limit)
    gradient = SurfaceConstraint(planner.kinematics, request.surface)(s.positions).gradient
    assert np.max(np.abs(np.einsum("kq,kq->k", gradient, s.velocities))) <= 1e-6


def test_a2_3_on_a_plane_with_end_velocities(planner) -> None:
    plane = Plane([0.0, 0.0, 1.0], 0.2)
    start = planner.project(np.array([0.3, 0.9, 0.0, 1.6]), plane)
    goal = planner.project(np.array([-0.3, 0.8, 0.2, 1.7]), plane)
    _, jac, _, _ = planner.kinematics.first_order(start[None])
    # a start velocity with the tip moving in the plane (null of n·J)
    normal_row = plane.normal @ jac[0]
    v0 = 0.05 * (np.eye(4)[0] - normal_row * normal_row[0] / (normal_row @ normal_row))
    weights = Weights(alignment=0.2, ee_speed=0.5, joint_speed=1e-3, joint_acceleration=1e-5)
    request = PlanRequest(start, goal, v0, np.zeros(4), 3.0, plane, weights, True, 32, 2e-3)
    plan = planner.plan(request)
    s = plan.samples
    assert plan.solution.residual <= 1e-8 and plan.time_scale == 1.0
    heights = planner.kinematics.position(s.positions) @ plane.normal - plane.offset
    assert np.max(np.abs(heights)) <= 1e-6
    np.testing.assert_allclose(s.velocities[0], v0, atol=1e-9)
    np.testing.assert_allclose(s.positions[-1], goal, atol=1e-9)


def test_projection_is_the_nearest_on_surface_configuration(planner) -> None:
    sphere = example_2_3.sphere()
    seed = example_2_3.START_SEED
    q = planner.project(seed, sphere)
    constraint = SurfaceConstraint(planner.kinematics, sphere)
    d = constraint(q[None])
    assert abs(d.value[0]) <= 1e-10
    # stationarity of ½‖q − seed‖² on C = 0: q − seed is parallel to ∇C
    gradient = d.gradient[0]
    step = q - seed
    residual = step - (step @ gradient) / (gradient @ gradient) * gradient
    assert np.linalg.norm(residual) <= 1e-6 * np.linalg.norm(step)


def test_time_scaling_divides_rates_by_the_factor() -> None:
    limits = np.array([1.0, 2.0])
    velocities = np.array([[0.5, -5.0], [1.5, 1.0]])
    factor = velocity_scale(velocities, limits)
    assert factor == pytest.approx(2.5)
    assert velocity_scale(velocities / 10.0, limits) == 1.0
    times, v, a = scale_time(np.array([0.0, 1.0]), velocities, np.ones((2, 2)), factor)
    np.testing.assert_allclose(times, [0.0, 2.5])
    assert np.all(np.abs(v) <= limits)
    np.testing.assert_allclose(a, 1.0 / 6.25)
