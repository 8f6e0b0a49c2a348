"""The two-step planner of §2.4 for the WAM: Newton's method on P2.6, then A2.3.

Builds problem Pr2.6 (Eqs. 2.5.5–2.5.9, or a plane surface, or no surface) from the WAM
model, solves it (:func:`wam_planner.newton.solve`) from joint-space straight-line knots moved
onto the surface, interpolates (:mod:`wam_planner.interpolation`) and, if the samples exceed
the joint velocity limits, stretches time linearly (:mod:`wam_planner.time_scaling`).

The thesis leaves the initial guess open. When Newton's method does not converge from the
straight-line guess, the planner continues on the problem data: it solves with the alignment
weight of Eq. 2.5.9 scaled down and the joint-space weights β, γ scaled up (``continuation``:
(0.1, 100), (0.3, 10), i.e. a better conditioned, nearly convex problem first) and starts
each next solve from the previous knots, ending with the requested weights.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import interp1d

from wam_description.model import WamModel
from wam_planner.constraints import box_bounds
from wam_planner.interpolation import Samples, interpolate
from wam_planner.kinematics import WamKinematics
from wam_planner.lagrangians import SquaredNorm
from wam_planner.newton import ConvergenceError, NewtonSettings, Solution, linear_guess, solve
from wam_planner.problem import VariationalProblem
from wam_planner.projection import nearest_on_surface
from wam_planner.surfaces import Plane, Sphere
from wam_planner.time_scaling import scale_time, velocity_scale
from wam_planner.wam_costs import EndEffectorSpeed, NormalAlignment, SurfaceConstraint


class VelocityLimitError(ValueError):
    """The velocity limits need time scaling, which non-zero end velocities forbid."""


@dataclass(frozen=True)
class Weights:
    """Weights of Eq. 2.5.8: cos(π − θ), α ‖ṗ‖², β ‖q̇‖², γ ‖q̈‖²."""

    alignment: float = 1.0
    ee_speed: float = 0.5
    joint_speed: float = 2.5e-4
    joint_acceleration: float = 5e-7


@dataclass(frozen=True)
class PlanRequest:
    start: NDArray
    goal: NDArray
    start_velocity: NDArray
    goal_velocity: NDArray
    duration: float
    surface: Plane | Sphere | None
    weights: Weights
    enforce_joint_limits: bool = True
    partitions: int = 64
    sample_period: float = 1e-3


@dataclass(frozen=True)
class PlannerSettings:
    newton: NewtonSettings = field(default_factory=NewtonSettings)
    interpolation_tolerance: float = 1e-9  # m, Eq. 2.4.10 stopping distance
    interpolation_iterations: int = 20
    limit_margin: float = 1e-6  # rad, the initial guess stays this far inside the limits
    # (alignment factor, β and γ factor) of the fallback's stages before the requested weights
    continuation: tuple[tuple[float, float], ...] = ((0.1, 100.0), (0.3, 10.0))
    velocity_limit_fraction: float = 1.0  # of the model's joint velocity limits
    time_scaling_rounds: int = 5
    time_scaling_margin: float = 1e-3  # stretch this much beyond the factor the samples need


@dataclass
class Plan:
    solution: Solution
    samples: Samples
    time_scale: float
    solve_time: float


class Planner:
    """Plans for one :class:`WamModel` (holds its kinematics workspace: one per thread)."""

    def __init__(self, model: WamModel, settings: PlannerSettings = PlannerSettings()) -> None:
        self.model, self.settings = model, settings
        self.kinematics = WamKinematics(model)

    def problem(self, request: PlanRequest) -> VariationalProblem:
        """Pr2.6: Eq. 2.5.8 with the surface constraint and, if asked, joint limits (2.5.5)."""
        w = request.weights
        velocity_terms = [EndEffectorSpeed(self.kinematics, w.ee_speed), SquaredNorm(w.joint_speed)]
        acceleration_terms = [SquaredNorm(w.joint_acceleration)]
        equalities = []
        if request.surface is not None:
            equalities.append(SurfaceConstraint(self.kinematics, request.surface))
            acceleration_terms.insert(
                0, NormalAlignment(self.kinematics, request.surface, w.alignment)
            )
        inequalities = (
            box_bounds(self.model.lower, self.model.upper) if request.enforce_joint_limits else []
        )
        return VariationalProblem(
            0.0,
            request.duration,
            request.start,
            request.goal,
            request.start_velocity,
            request.goal_velocity,
            velocity_terms,
            acceleration_terms,
            equalities,
            inequalities,
        )

    def project(self, q: NDArray, surface: Plane | Sphere) -> NDArray:
        """The nearest configuration on ``surface`` inside the joint limits."""
        margin = self.settings.limit_margin
        return nearest_on_surface(
            SurfaceConstraint(self.kinematics, surface),
            q,
            self.model.lower + margin,
            self.model.upper - margin,
        )

    def initial_guess(self, problem: VariationalProblem, surface: Plane | Sphere | None):
        """Straight joint-space knots, each moved to the nearest on-surface configuration."""
        line = linear_guess(problem)
        if surface is None:
            return line
        return lambda t: np.array([self.project(q, surface) for q in line(t)])

    def solve(self, request: PlanRequest) -> Solution:
        """Newton's method on P2.6 from the straight-line guess, else by continuation."""
        problem = self.problem(request)
        guess = self.initial_guess(problem, request.surface)
        try:
            return solve(problem, request.partitions, self.settings.newton, guess)
        except ConvergenceError as direct:
            try:
                return self._continuation(request, guess)
            except ConvergenceError as error:
                raise ConvergenceError(
                    f"{direct}; continuation in the weights also failed: {error}"
                ) from error

    def _continuation(self, request: PlanRequest, guess) -> Solution:
        """Solve with the scaled weights of each stage, warm-starting the next from its knots."""
        w = request.weights
        for alignment, joint in (*self.settings.continuation, (1.0, 1.0)):
            weights = replace(
                w,
                alignment=alignment * w.alignment,
                joint_speed=joint * w.joint_speed,
                joint_acceleration=joint * w.joint_acceleration,
            )
            problem = self.problem(replace(request, weights=weights))
            solution = solve(problem, request.partitions, self.settings.newton, guess)
            guess = interp1d(solution.times, solution.knots, axis=0)
        return solution

    def plan(self, request: PlanRequest) -> Plan:
        """Solve P2.6, sample A2.3 and, if needed, stretch time to meet the velocity limits.

        The stretch factor s (§2.4.1) is raised until the samples at the request's period of
        the stretched trajectory respect the limits (a finer sampling can reveal a higher
        peak than the first one).
        """
        started = time.perf_counter()
        solution = self.solve(request)
        solve_time = time.perf_counter() - started
        limits = self.settings.velocity_limit_fraction * self.model.velocity_limit
        scale = 1.0
        samples = self._sample(request, solution, request.duration)
        excess = velocity_scale(samples.velocities, limits)
        for _ in range(self.settings.time_scaling_rounds):
            if excess <= 1.0:
                return Plan(solution, samples, scale, solve_time)
            if np.any(request.start_velocity) or np.any(request.goal_velocity):
                raise VelocityLimitError(
                    f"joint velocities exceed the limits by a factor {excess:.3g}; time "
                    "scaling would change the non-zero start/goal velocities: lengthen the "
                    "duration"
                )
            scale *= excess * (1.0 + self.settings.time_scaling_margin)
            scaled = self._sample(request, solution, scale * request.duration)
            times, qd, qdd = scale_time(
                scaled.times, scaled.velocities, scaled.accelerations, scale
            )
            samples = scaled._replace(times=times, velocities=qd, accelerations=qdd)
            excess = velocity_scale(qd, limits)
        raise VelocityLimitError(
            f"time scaling by {scale:.4g} still leaves the joint velocities {excess:.4g} times "
            "over the limits"
        )

    def _sample(self, request: PlanRequest, solution: Solution, duration: float) -> Samples:
        """A2.3 samples at the request's period over ``duration``, in the solution's time."""
        count = int(np.floor(duration / request.sample_period + 1e-9)) + 1
        t = np.minimum(np.arange(count) * request.sample_period, duration)
        if t[-1] < duration:
            t = np.append(t, duration)
        return interpolate(
            self.kinematics,
            request.surface,
            solution.times,
            solution.knots,
            request.start_velocity,
            request.goal_velocity,
            t * request.duration / duration,
            self.settings.interpolation_tolerance,
            self.settings.interpolation_iterations,
        )
