"""Pieces of the on-surface configurations (elbow branch, shoulder side) and the velocity
penalty of P2.6: seeded properties."""

from __future__ import annotations

import re

import numpy as np
import pytest
import scipy.optimize

from wam_description.model import shared_model
from wam_planner.components import has_zero, piece_limits, pole_on_surface, room
from wam_planner.examples import example_2_3
from wam_planner.lagrangians import VelocityPenalty
from wam_planner.newton import Solution
from wam_planner.planner import Planner, PlanningError, PlanRequest
from wam_planner.projection import nearest_on_surface, nearest_on_surface_batch
from wam_planner.random_tasks import KINDS, random_task
from wam_planner.surfaces import Plane, Sphere
from wam_planner.wam_costs import SurfaceConstraint


@pytest.fixture(scope="module")
def planner() -> Planner:
    return Planner(shared_model("pawn"))


def test_the_shoulder_tip_distance_depends_on_the_elbow_only_and_peaks_at_q_star(planner):
    kin = planner.kinematics
    rng = np.random.default_rng(3)
    q = rng.uniform(planner.model.lower, planner.model.upper, (200, 4))
    flat = q.copy()
    flat[:, :3] = 0.0
    distance = np.linalg.norm(kin.position(q), axis=1)  # the shoulder is the base origin
    np.testing.assert_allclose(distance, np.linalg.norm(kin.position(flat), axis=1), atol=1e-12)
    elbow = np.zeros((2001, 4))
    elbow[:, 3] = kin.stretched_elbow + np.linspace(-np.pi, np.pi, 2001)
    reach = np.linalg.norm(kin.position(elbow), axis=1)
    assert abs(elbow[np.argmax(reach), 3] - kin.stretched_elbow) <= 2 * np.pi / 2000
    # J loses rank at the stretched arm only on the elbow's side (branch boundary)
    _, jac, _, _ = kin.first_order(elbow[[1000]] + [[0.3, 0.7, -0.2, 0.0]])
    assert np.linalg.svd(jac[0], compute_uv=False)[-1] <= 1e-9


def test_the_example_sphere_misses_the_pole_and_a_table_meets_it(planner) -> None:
    kin, elbow = planner.kinematics, (planner.kinematics.stretched_elbow, np.pi)
    assert not pole_on_surface(kin, example_2_3.sphere(), elbow)
    assert pole_on_surface(kin, Plane([0.0, 0.0, 1.0], 0.3), elbow)


@pytest.mark.parametrize("kind", KINDS)
def test_random_endpoints_lie_inside_one_piece_and_on_the_surface(planner, kind) -> None:
    task = random_task(planner, kind, 0, seed=1)
    request = task.request
    of = planner.piece(request.start, request.surface)
    assert room(planner.kinematics, of, request.start) > 0.0
    assert room(planner.kinematics, of, request.goal) > 0.0
    lower, upper = planner.bounds(request)
    for q in (request.start, request.goal):
        assert np.all(q >= lower) and np.all(q <= upper)
        assert abs(SurfaceConstraint(planner.kinematics, request.surface)(q[None]).value[0]) < 1e-9
    guess = planner.initial_guess(planner.problem(request), request.surface)
    knots = guess(np.linspace(0.0, request.duration, 17)[1:-1])
    assert np.all(knots > lower) and np.all(knots < upper)


def test_a_goal_in_another_piece_is_refused_before_newton(planner) -> None:
    """Elbow across the stretched arm, or q₂ across the pole the sphere misses: no plan."""
    sphere = example_2_3.sphere()
    start = planner.project(example_2_3.START_SEED, sphere)
    of = planner.piece(start, sphere)
    lower, upper = piece_limits(planner.kinematics, of._replace(side=-of.side), start[-1],
                                planner.model.lower, planner.model.upper, 0.1)  # fmt: skip
    other_side = planner.project(np.clip(example_2_3.GOAL_SEED, lower, upper), sphere,
                                 of=of._replace(side=-of.side))  # fmt: skip
    other_elbow = planner.project(np.array([0.2, 0.8, 0.0, -0.5]), sphere)
    zero = np.zeros(4)
    for goal, pattern in ((other_side, "or q2 across 0"), (other_elbow, "stretched arm")):
        assert room(planner.kinematics, of, goal) < 0.0
        request = PlanRequest(start, goal, zero, zero, 2.0, sphere, example_2_3.WEIGHTS)
        with pytest.raises(PlanningError, match=pattern) as err:
            planner.plan(request)
        assert err.value.stage == "projection"


def test_velocity_penalty_is_zero_inside_and_matches_finite_differences() -> None:
    bound = np.array([1.0, 2.0, 3.0, 4.0])
    term = VelocityPenalty(100.0, bound)
    rng = np.random.default_rng(5)
    inside = rng.uniform(-1.0, 1.0, (50, 4)) * bound
    d = term(np.zeros(50), np.zeros((50, 4)), inside)
    assert not np.any(d.value) and not np.any(d.gradient) and not np.any(d.hessian)
    z = rng.uniform(-3.0, 3.0, 4) * bound
    d = term(np.zeros(1), np.zeros((1, 4)), z[None])
    step = 1e-6
    for j in range(4):
        e = np.eye(4)[j] * step
        up, down = (
            term(np.zeros(1), np.zeros((1, 4)), (z + e)[None]),
            term(np.zeros(1), np.zeros((1, 4)), (z - e)[None]),
        )
        assert d.gradient[0, 4 + j] == pytest.approx((up.value[0] - down.value[0]) / (2 * step))
        np.testing.assert_allclose(
            d.hessian[0, 4:, 4 + j], (up.gradient[0, 4:] - down.gradient[0, 4:]) / (2 * step),
            rtol=1e-6, atol=1e-6,
        )  # fmt: skip


def test_batch_projection_finds_the_nearest_on_surface_configurations(planner) -> None:
    """Near the surface the batched KKT Newton agrees with SLSQP's nearest point."""
    sphere = example_2_3.sphere()
    constraint = SurfaceConstraint(planner.kinematics, sphere)
    rng = np.random.default_rng(7)
    task = random_task(planner, "sphere-across", 0, seed=0).request
    seeds = np.linspace(task.start, task.goal, 30) + rng.normal(scale=0.05, size=(30, 4))
    x, found = nearest_on_surface_batch(constraint, seeds)
    assert found.sum() >= 25
    assert np.max(np.abs(constraint(x[found]).value)) <= 1e-10
    wide = np.full(4, 10.0)
    for q, nearest in zip(seeds[found], x[found], strict=True):
        np.testing.assert_allclose(
            nearest, nearest_on_surface(constraint, q, -wide, wide), atol=1e-6
        )


def test_a_jump_between_two_knots_is_named(planner) -> None:
    """Knots that move faster than jump_factor × the penalty speeds are not a trajectory."""
    times = np.linspace(0.0, 4.0, 65)
    knots = np.linspace([0.0, 0.5, 0.0, 1.5], [0.4, 0.8, -0.3, 1.9], 65)
    smooth = Solution(times, knots, np.zeros((63, 1)), np.zeros((63, 0)), 0.0, 0.0, 1)
    assert planner.jump(smooth) is None
    knots = knots.copy()
    knots[33:, 0] += 2.0  # joint 1 jumps 2 rad in 62.5 ms
    jumping = Solution(times, knots, np.zeros((63, 1)), np.zeros((63, 0)), 0.0, 0.0, 1)
    assert re.match(r"the knots of P2\.6's optimum jump: joint 1 moves 2\.0\d* rad between "
                    r"t=2 s and t=2\.062 s", planner.jump(jumping))  # fmt: skip


def test_a_task_no_trajectory_can_do_is_refused_before_newton(planner) -> None:
    """sphere-far 0: start and goal at the opposite limits of joint 1, the arm reaching over
    its head (q₂ < 0); the long way round joint 1 points it away from the sphere, so no
    trajectory exists (P2.6's knots jump: before, 3 s of Newton and a refusal at
    interpolation). Refused at projection, with the value joint 1 cannot pass."""
    request = random_task(planner, "sphere-far", 0, seed=0).request
    with pytest.raises(PlanningError, match=r"joint 1 would have to pass (-?[\d.]+) rad") as err:
        planner.plan(request)
    assert err.value.stage == "projection"
    value = float(re.search(r"pass (-?[\d.]+) rad", str(err.value)).group(1))
    # no seeded sample of that slice of the piece is near the surface
    of = planner.piece(request.start, request.surface)
    lower, upper = piece_limits(planner.kinematics, of, request.start[-1], planner.model.lower,
                                planner.model.upper, 0.0)  # fmt: skip
    q = np.random.default_rng(11).uniform(lower, upper, (20000, 4))
    q[:, 0] = value
    distance = SurfaceConstraint(planner.kinematics, request.surface)(q).value
    assert np.min(distance) > 0.05


def test_the_pole_test_finds_a_plane_that_only_grazes_the_pole(planner) -> None:
    """A tilted plane 10 µm below the highest tip over q₂ = 0 (azimuth between the old
    grid's columns): the pole meets it, so q₂ may change sign (the 360 × 120 grid said no)."""
    kin, elbow = planner.kinematics, (planner.kinematics.stretched_elbow, np.pi)
    azimuth, tilt = np.deg2rad(0.5), 1.0
    normal = np.array(
        [np.cos(azimuth) * np.sin(tilt), np.sin(azimuth) * np.sin(tilt), np.cos(tilt)]
    )

    def height(x):
        return -float(kin.position(np.array([[x[0], 0.0, 0.0, x[1]]]))[0] @ normal)

    highest = -min(
        (scipy.optimize.minimize(height, [t, a], bounds=[(-np.pi, np.pi), elbow]).fun
         for t in np.linspace(-3.0, 3.0, 7) for a in np.linspace(*elbow, 4)),
    )  # fmt: skip
    assert pole_on_surface(kin, Plane(normal, highest - 1e-5), elbow)
    lower, upper = np.zeros(4), np.zeros(4)
    lower[0], upper[0], lower[3], upper[3] = -np.pi, np.pi, *elbow
    assert has_zero(kin, Plane(normal, highest + 1e-3), lower, upper) is False


def test_has_zero_is_certified_both_ways(planner) -> None:
    """Seeded spheres: a zero is claimed only where samples find both signs, none only where
    dense samples find one sign."""
    kin, rng = planner.kinematics, np.random.default_rng(4)
    lower, upper = planner.model.lower, planner.model.upper
    answers = []
    for _ in range(16):
        box_lower = rng.uniform(lower, upper)
        box_upper = np.minimum(box_lower + rng.uniform(0.05, 1.0, 4), upper)
        tip = kin.position(rng.uniform(box_lower, box_upper)[None])[0]
        radius = rng.uniform(0.02, 0.3)  # a sphere about as far from a reachable tip
        sphere = Sphere(tip + radius * rng.uniform(0.5, 2.0) * rng.normal(size=3) / 1.7, radius)
        answer = has_zero(kin, sphere, box_lower, box_upper)
        answers.append(answer)
        values = sphere(kin.position(rng.uniform(box_lower, box_upper, (20000, 4)))).value
        if answer is False:
            assert np.all(values > 0.0) or np.all(values < 0.0)
        if np.min(values) < 0.0 < np.max(values):
            assert answer is True
    assert answers.count(True) >= 4 and answers.count(False) >= 4
