"""Validation of a planning request's fields into a :class:`~wam_planner.planner.PlanRequest`.

Plain Python (no rclpy): ``planner_node`` passes the fields of
``wam_interfaces/srv/PlanConstrainedTrajectory`` here. Every problem raises
:class:`~wam_description.rejections.InputError` with a message naming the field.

* lengths must equal the model's nq, values must be finite, empty velocities mean zeros;
* duration > 0; sample_period > 0 (0 means the default) and not more samples than allowed;
  time_partitions ≥ 2 (0 means the default) and not above the configured maximum;
* constraint "none" (no parameters), "plane" [nx, ny, nz, d] (n·p = d; a normal within
  ``normal_tolerance`` of unit length is normalised, others are rejected) or "sphere"
  [cx, cy, cz, R] with R > 0;
* weights finite and ≥ 0, and β or γ positive (the joint-space terms make P2.6 well posed);
* start and goal within the joint limits, and on the surface within ``surface_tolerance``
  unless ``project_endpoints`` asks for the nearest on-surface configurations (the goal's
  in the start's piece, elbow branch and shoulder side, :mod:`wam_planner.components`, where
  a trajectory can reach it; both clear of the singular stretched arm);
* on a surface, the end-effector velocities J(q₀)ξ₀ and J(qₙ)ξₙ tangent to it;
* an initial trajectory (warm start) is empty, or ≥ 2 points of nq finite positions at
  strictly increasing times from 0 to the duration; its first and last points are replaced
  by the start and goal used.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from wam_description.rejections import InputError
from wam_description.validation import finite_vector, non_negative, positive
from wam_planner.planner import Planner, PlanRequest, Weights
from wam_planner.projection import ProjectionError
from wam_planner.surfaces import Plane, Sphere
from wam_planner.wam_costs import SurfaceConstraint

CONSTRAINTS = ("none", "plane", "sphere")


@dataclass(frozen=True)
class RequestLimits:
    """Defaults and bounds of planner_node (config/wam_planner.yaml)."""

    default_time_partitions: int
    max_time_partitions: int
    default_sample_period: float
    max_samples: int
    surface_tolerance: float  # m
    normal_tolerance: float
    tangent_tolerance: float  # m/s


@dataclass(frozen=True)
class RequestFields:
    """The request as plain values (one field per service field)."""

    start_positions: Sequence[float]
    goal_positions: Sequence[float]
    start_velocities: Sequence[float]
    goal_velocities: Sequence[float]
    duration: float
    constraint: str
    constraint_parameters: Sequence[float]
    normal_alignment_weight: float
    ee_speed_weight: float
    joint_speed_weight: float
    joint_acceleration_weight: float
    enforce_joint_limits: bool
    project_endpoints: bool
    time_partitions: int
    sample_period: float
    initial_times: Sequence[float] = ()
    initial_positions: Sequence[Sequence[float]] = ()


def _joint_vector(name: str, values: Sequence[float], size: int, empty_is_zero=False) -> NDArray:
    if empty_is_zero and len(values) == 0:
        return np.zeros(size)
    return finite_vector(name, values, size)


def surface(name: str, parameters: Sequence[float], normal_tolerance: float):
    """The work surface of ``constraint`` = ``name`` (``None`` for "none")."""
    if name not in CONSTRAINTS:
        raise InputError(f"constraint: unknown {name!r}, expected one of {list(CONSTRAINTS)}")
    expected = 0 if name == "none" else 4
    if len(parameters) != expected:
        raise InputError(
            f"constraint_parameters: {len(parameters)} values for {name!r}, expected {expected}"
        )
    values = finite_vector("constraint_parameters", parameters, expected)
    if name == "none":
        return None
    if name == "sphere":
        return Sphere(values[:3], positive("constraint_parameters[3] (radius)", values[3]))
    length = float(np.linalg.norm(values[:3]))
    if abs(length - 1.0) > normal_tolerance:
        raise InputError(f"constraint_parameters: plane normal has length {length:.6g}, not 1")
    return Plane(values[:3] / length, values[3] / length)


def weights(fields: RequestFields) -> Weights:
    values = {
        "normal_alignment_weight": fields.normal_alignment_weight,
        "ee_speed_weight": fields.ee_speed_weight,
        "joint_speed_weight": fields.joint_speed_weight,
        "joint_acceleration_weight": fields.joint_acceleration_weight,
    }
    for name, value in values.items():
        non_negative(name, value)
    if fields.joint_speed_weight == 0.0 and fields.joint_acceleration_weight == 0.0:
        raise InputError("joint_speed_weight, joint_acceleration_weight: at least one must be > 0")
    return Weights(*values.values())


def _within_limits(name: str, q: NDArray, lower: NDArray, upper: NDArray) -> None:
    excess = np.maximum(lower - q, q - upper)
    j = int(np.argmax(excess))
    if excess[j] >= 0.0:
        raise InputError(
            f"{name}[{j}]: {q[j]:.6g} rad outside the joint limits "
            f"({lower[j]:.6g}, {upper[j]:.6g}) by {max(excess[j], 0.0):.3g} rad"
        )


def _on_surface(
    name: str, q: NDArray, planner: Planner, target, project: bool, tol: float, of=None
):
    """q, or the nearest on-surface configuration (asked for, or a move of at most tol), in
    piece ``of`` if given (:meth:`Planner.project`)."""
    distance = abs(float(SurfaceConstraint(planner.kinematics, target)(q[None]).value[0]))
    if distance > tol and not project:
        raise InputError(
            f"{name}: end-effector {distance:.3g} m off the surface (tolerance {tol:.3g} m; "
            "set project_endpoints to move it onto the surface)"
        )
    if distance <= 1e-12:
        return q
    try:
        return planner.project(q, target, of=of)
    except ProjectionError as err:
        raise InputError(f"{name}: {err}") from None


def _tangent(name: str, q: NDArray, velocity: NDArray, planner: Planner, target, tol: float):
    rate = float(SurfaceConstraint(planner.kinematics, target)(q[None]).gradient[0] @ velocity)
    if abs(rate) > tol:
        raise InputError(
            f"{name}: the end-effector leaves the surface at {abs(rate):.3g} m/s "
            f"(tolerance {tol:.3g} m/s)"
        )


def _initial_trajectory(fields: RequestFields, nq: int, duration: float, start, goal):
    """(times, knots) of the warm start, or (None, None)."""
    count = len(fields.initial_times)
    if count == 0 and len(fields.initial_positions) == 0:
        return None, None
    if count < 2 or len(fields.initial_positions) != count:
        raise InputError(
            f"initial_trajectory: {count} times and {len(fields.initial_positions)} positions; "
            "need at least 2 points with positions"
        )
    times = finite_vector("initial_trajectory times", fields.initial_times, count)
    knots = np.array(
        [finite_vector(f"initial_trajectory.points[{k}].positions", q, nq)
         for k, q in enumerate(fields.initial_positions)]
    )  # fmt: skip
    tolerance = 1e-6 * duration
    if np.any(np.diff(times) <= 0.0) or abs(times[0]) > tolerance:
        raise InputError("initial_trajectory: times must increase strictly from 0")
    if abs(times[-1] - duration) > tolerance:
        raise InputError(
            f"initial_trajectory: last time {times[-1]:.6g} s, expected the duration {duration} s"
        )
    times[0], times[-1] = 0.0, duration
    knots[0], knots[-1] = start, goal
    return times, knots


def plan_request(fields: RequestFields, planner: Planner, limits: RequestLimits) -> PlanRequest:
    """Validate ``fields`` for ``planner``'s model; raise :class:`InputError` on any problem."""
    model = planner.model
    nq = model.nq
    start = _joint_vector("start_positions", fields.start_positions, nq)
    goal = _joint_vector("goal_positions", fields.goal_positions, nq)
    v0 = _joint_vector("start_velocities", fields.start_velocities, nq, empty_is_zero=True)
    vn = _joint_vector("goal_velocities", fields.goal_velocities, nq, empty_is_zero=True)
    duration = positive("duration", fields.duration)
    period = fields.sample_period or limits.default_sample_period
    period = positive("sample_period", period)
    if duration / period > limits.max_samples:
        raise InputError(
            f"sample_period: {period} s gives {duration / period:.0f} samples over "
            f"{duration} s, more than max_samples={limits.max_samples}"
        )
    partitions = fields.time_partitions or limits.default_time_partitions
    if not 2 <= partitions <= limits.max_time_partitions:
        raise InputError(f"time_partitions: {partitions} outside [2, {limits.max_time_partitions}]")
    target = surface(fields.constraint, fields.constraint_parameters, limits.normal_tolerance)
    cost_weights = weights(fields)
    for name, q in (("start_positions", start), ("goal_positions", goal)):
        _within_limits(name, q, model.lower, model.upper)
    if target is not None:
        start = _on_surface(
            "start_positions", start, planner, target, fields.project_endpoints,
            limits.surface_tolerance,
        )  # fmt: skip
        goal = _on_surface(
            "goal_positions", goal, planner, target, fields.project_endpoints,
            limits.surface_tolerance, planner.piece(start, target),
        )  # fmt: skip
        _tangent("start_velocities", start, v0, planner, target, limits.tangent_tolerance)
        _tangent("goal_velocities", goal, vn, planner, target, limits.tangent_tolerance)
    initial_times, initial_knots = _initial_trajectory(fields, nq, duration, start, goal)
    return PlanRequest(
        start,
        goal,
        v0,
        vn,
        duration,
        target,
        cost_weights,
        bool(fields.enforce_joint_limits),
        int(partitions),
        period,
        initial_times,
        initial_knots,
    )
