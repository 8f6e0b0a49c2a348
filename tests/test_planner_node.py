"""planner_node over DDS: Example 2.3 as a valid request, and each kind of bad request."""

from __future__ import annotations

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Duration
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from wam_description.model import shared_model
from wam_description.names import BASE_FRAME, JOINT_NAMES, PLAN_TRAJECTORY_SERVICE
from wam_description.node_support import seconds
from wam_interfaces.srv import PlanConstrainedTrajectory
from wam_planner.examples import example_2_3
from wam_planner.kinematics import WamKinematics

TIMEOUT = 120.0  # s, a plan takes about a second


def request(**changes) -> PlanConstrainedTrajectory.Request:
    r = example_2_3.service_request()
    for name, value in changes.items():
        setattr(r, name, value)
    return r


def bad_requests() -> list[tuple[str, PlanConstrainedTrajectory.Request, str]]:
    q = example_2_3.START_SEED.tolist()
    model = shared_model("pawn")
    above_limit = [q[0], float(model.upper[1]) + 0.1, q[2], q[3]]
    return [
        ("short start", request(start_positions=q[:3]), "start_positions: 3 values, expected 4"),
        ("nan goal", request(goal_positions=[math.nan, *q[1:]]), "goal_positions[0]: not a finite"),
        ("inf velocity", request(start_velocities=[0.0, math.inf, 0.0, 0.0]),
         "start_velocities[1]: not a finite"),
        ("zero duration", request(duration=0.0), "duration: must be a finite number > 0"),
        ("negative duration", request(duration=-1.0), "duration: must be"),
        ("unknown constraint", request(constraint="cylinder"), "constraint: unknown 'cylinder'"),
        ("sphere parameters", request(constraint_parameters=[0.6, 0.0, 0.0]),
         "constraint_parameters: 3 values for 'sphere', expected 4"),
        ("zero radius", request(constraint_parameters=[0.6, 0.0, 0.0, 0.0]), "(radius): must be"),
        ("non-unit normal", request(constraint="plane", constraint_parameters=[0.0, 0.0, 2.0, 0.1]),
         "plane normal has length 2"),
        ("parameters for none", request(constraint="none"),
         "constraint_parameters: 4 values for 'none', expected 0"),
        ("negative weight", request(ee_speed_weight=-0.5), "ee_speed_weight: must be"),
        ("no joint-space weight", request(joint_speed_weight=0.0, joint_acceleration_weight=0.0),
         "at least one must be > 0"),
        ("off the surface", request(project_endpoints=False), "start_positions: end-effector"),
        ("outside joint limits", request(start_positions=above_limit),
         "start_positions[1]: 2.1 rad outside the joint limits"),
        ("non-tangent velocity", request(goal_velocities=[0.0, 0.0, 0.0, 1.0]),
         "goal_velocities: the end-effector leaves the surface"),
        ("negative period", request(sample_period=-0.001), "sample_period: must be"),
        ("too many samples", request(sample_period=1e-9), "more than max_samples"),
        ("too many partitions", request(time_partitions=5000), "time_partitions: 5000 outside"),
        ("one partition", request(time_partitions=1), "time_partitions: 1 outside"),
        ("one-point warm start", request(initial_trajectory=warm_start([0.0], [q])),
         "initial_trajectory: 1 times"),
        ("warm start too short", request(initial_trajectory=warm_start([0.0, 1.0], [q, q])),
         "initial_trajectory: last time 1 s, expected the duration 2.0 s"),
    ]  # fmt: skip


def warm_start(times, positions) -> JointTrajectory:
    return JointTrajectory(
        joint_names=list(JOINT_NAMES),
        points=[
            JointTrajectoryPoint(
                time_from_start=Duration(sec=int(t), nanosec=round((t - int(t)) * 1e9)),
                positions=list(map(float, q)),
            )
            for t, q in zip(times, positions, strict=True)
        ],
    )


def check_example_2_3(reply) -> None:
    """The A2.3 samples stay on the sphere, inside the limits, and meet the boundary data."""
    assert reply.success, reply.message
    residuals = [float(line.split()[3]) for line in reply.message.splitlines()[3:]]
    assert residuals[-1] <= 1e-8  # the iteration log in the reply ends converged
    trajectory = reply.trajectory
    assert trajectory.header.frame_id == BASE_FRAME
    assert tuple(trajectory.joint_names) == JOINT_NAMES
    t = np.array([seconds(p.time_from_start) for p in trajectory.points])
    np.testing.assert_allclose(np.diff(t)[:-1], example_2_3.SAMPLE_PERIOD, atol=1e-9)
    q = np.array([p.positions for p in trajectory.points])
    qd = np.array([p.velocities for p in trajectory.points])
    assert np.array([p.accelerations for p in trajectory.points]).shape == q.shape
    model = shared_model("pawn")
    assert np.all(q > model.lower) and np.all(q < model.upper)
    assert np.all(np.abs(qd) <= model.velocity_limit * (1 + 1e-9))
    distance = np.abs(
        np.linalg.norm(WamKinematics(model).position(q) - example_2_3.SPHERE_CENTER, axis=1)
        - example_2_3.SPHERE_RADIUS
    )
    assert distance.max() <= 1e-6 and reply.max_constraint_violation <= 1e-6
    np.testing.assert_allclose(q[0], reply.start_positions_used, atol=1e-9)
    np.testing.assert_allclose(q[-1], reply.goal_positions_used, atol=1e-9)
    np.testing.assert_allclose(qd[[0, -1]], 0.0, atol=1e-9)
    knots = np.array([p.positions for p in reply.knots.points])
    assert knots.shape == (example_2_3.PARTITIONS + 1, 4)
    assert reply.iterations > 0 and reply.solve_time > 0.0 and math.isfinite(reply.cost)
    # the actual duration and time-scale factor as fields (issue 10), the stage empty
    assert reply.time_scale > 1.0 and reply.duration == pytest.approx(t[-1], abs=1e-9)
    assert reply.duration == pytest.approx(reply.time_scale * example_2_3.DURATION, rel=1e-12)
    assert reply.failed_stage == "" and reply.best_residual <= 1e-8


@pytest.fixture
def planner_node(start_node):
    return start_node("wam_planner", "planner_node")


def test_example_2_3_and_bad_requests(planner_node, service_caller):
    def call(r):
        return service_caller(PlanConstrainedTrajectory, PLAN_TRAJECTORY_SERVICE, r, TIMEOUT)

    reply = call(request())
    check_example_2_3(reply)
    # warm start from the reply's own knots (at the requested pace): Newton at n = 64 from
    # the optimum needs fewer iterations (only the barrier stages) and returns the same cost
    knot_times = [seconds(p.time_from_start) / reply.time_scale for p in reply.knots.points]
    knots = [p.positions for p in reply.knots.points]
    warm = call(request(initial_trajectory=warm_start(knot_times, knots)))
    check_example_2_3(warm)
    assert warm.iterations < reply.iterations and warm.cost == pytest.approx(reply.cost, rel=1e-9)
    cases = bad_requests()
    for label, bad, expected in cases:
        reply = call(bad)
        assert not reply.success and reply.failed_stage == "request", label
        assert expected in reply.message, f"{label}: {reply.message}"
    reply = call(request(constraint="none", constraint_parameters=[], time_partitions=16))
    assert reply.success, f"node keeps serving after rejections: {reply.message}"
    assert planner_node.alive()
    assert planner_node.output().count("rejected request") == len(cases)


def test_no_convergence_is_reported(start_node, service_caller):
    start_node(
        "wam_planner", "planner_node", "--ros-args", "-p", "newton_max_iterations:=1",
        "-p", "newton_direct_max_iterations:=1",
    )  # fmt: skip
    reply = service_caller(PlanConstrainedTrajectory, PLAN_TRAJECTORY_SERVICE, request(), TIMEOUT)
    assert not reply.success and reply.failed_stage == "newton"
    assert "planning failed at newton: " in reply.message
    assert "no convergence within 1 Newton iterations" in reply.message
    assert 0.0 < reply.best_residual < math.inf
    assert f"best residual ‖∇J̃′‖ = {reply.best_residual:.3e}" in reply.message


def test_bad_parameters_stop_the_node_with_one_line(start_node):
    for argument, expected in (
        ("payload:=anvil", "error: parameter payload: 'anvil' is not one of ['pawn', 'dumbbell']"),
        ("newton_tolerance:=0.5", "error: parameter newton_tolerance: 0.5 outside"),
    ):
        node = start_node("wam_planner", "planner_node", "--ros-args", "-p", argument)
        assert node.process.wait(120) == 2
        assert expected in node.output() and "Traceback" not in node.output()


def test_live_parameters_take_effect_or_are_refused(planner_node, service_caller, parameters):
    results = parameters.set(
        "planner_node", newton_max_iterations=1, newton_direct_max_iterations=1
    )
    assert all(result.successful for result in results), results
    reply = service_caller(PlanConstrainedTrajectory, PLAN_TRAJECTORY_SERVICE, request(), TIMEOUT)
    assert "no convergence within 1 Newton iterations" in reply.message
    (result,) = parameters.set("planner_node", default_time_partitions=2048)
    assert not result.successful and "above max_time_partitions" in result.reason
    (result,) = parameters.set("planner_node", payload="dumbbell")
    assert not result.successful and "read-only" in result.reason
    (descriptor,) = parameters.describe("planner_node", "payload")
    assert descriptor.read_only and "dumbbell" in descriptor.additional_constraints
