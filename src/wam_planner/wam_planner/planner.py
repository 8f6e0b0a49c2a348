"""The two-step planner of §2.4 for the WAM: Newton's method on P2.6, then A2.3.

Builds problem Pr2.6 (Eqs. 2.5.5–2.5.9, or a plane surface, or no surface) from the WAM
model, solves it (:func:`wam_planner.newton.solve`), interpolates
(:mod:`wam_planner.interpolation`) and, if the samples exceed the joint velocity limits,
stretches time linearly (:mod:`wam_planner.time_scaling`). Before it returns, the samples
pass the usability checks of :mod:`wam_planner.usability`; every failure raises
:class:`PlanningError` naming the stage.

On a surface, P2.6's knots are kept in the start's piece of the on-surface configurations
(elbow branch and shoulder side, :mod:`wam_planner.components`) by bounds on two joints, and
a goal outside that piece is refused before Newton (no continuous trajectory reaches it), as
is a goal that a joint can reach only through values where no on-surface configuration of
the piece lies within the joint limits (certified,
:func:`~wam_planner.components.unreachable_value`);
the knots' speeds are held near ``penalty_speed`` × the velocity limits by the
:class:`~wam_planner.lagrangians.VelocityPenalty` in L₁. Both only act where the optimum
would otherwise jump between two knots (Example 2.3 reaches neither).

Attempts (the thesis leaves the initial guess open), in turn until Newton converges:

1. the request's own initial trajectory (a warm start), if any, Newton at the final n from
   the barrier ``warm_barrier``;
2. A2.2 from joint-space straight-line knots, each moved to the nearest on-surface
   configuration (the thesis' examples);
3. Newton at the final n (``direct_iterations``) from the straight joint line (the first
   restoration moves its knots onto the surface);
4. the same from the surface path from the start tip to the goal tip (geodesic on a sphere,
   straight on a plane) lifted to joint space on the start's branch, relative to the
   straight joint line (:func:`wam_planner.lifting.continuation`).

The first converged solution whose knots do not jump is interpolated; where A2.3 fails on
it, the next attempt's solution is tried (:meth:`Planner.solutions`, solved only then), and
where A2.3 fails on all of them, A2.2 continues from the first with n doubled.

When none converges, the planner continues on the problem data from the first curve solved
at the final n: it solves with the alignment weight of Eq. 2.5.9 scaled down and the
joint-space weights β, γ scaled up (``continuation``: (0.1, 100), (0.3, 10), i.e. a better
conditioned, nearly convex problem first) and starts each next solve from the previous
knots, ending with the requested weights.

Joint limits for all t (Eq. 2.5.5): P2.6 bounds the knots only. Where a sample of the A2.3
trajectory leaves a limit, the bound of that joint is tightened by the excess (plus
``limit_refinement_margin``) and P2.6 is solved again from the previous knots, up to
``limit_refinement_rounds`` times. The tightened bounds hold for the interior knots even
where they exclude the start or goal (an end near a limit, approached along it: the cubic
through knots at the bound overshoots it); the ends are checked against the joint limits.
The final check (:mod:`wam_planner.usability`) refuses any sample outside them.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import interp1d

from wam_description.model import WamModel
from wam_planner.components import Piece, piece, piece_limits, room, unreachable_value
from wam_planner.constraints import box_bounds
from wam_planner.interpolation import Interpolant, InterpolationError, Samples
from wam_planner.kinematics import WamKinematics
from wam_planner.lagrangians import SquaredNorm, VelocityPenalty
from wam_planner.lifting import (
    LiftError,
    LiftSettings,
    continuation,
    direction_path,
    null_directions,
)
from wam_planner.newton import (
    ConvergenceError,
    InfeasibleGuessError,
    NewtonSettings,
    Solution,
    linear_guess,
    solve,
)
from wam_planner.problem import ConstraintViolationError, VariationalProblem
from wam_planner.projection import (
    ProjectionError,
    nearest_on_surface,
    nearest_on_surface_batch,
)
from wam_planner.surfaces import Plane, Sphere
from wam_planner.time_scaling import scale_time, velocity_scale
from wam_planner.usability import Expected, Tolerances, UnusablePlanError, check
from wam_planner.wam_costs import EndEffectorSpeed, NormalAlignment, SurfaceConstraint

STAGES = ("projection", "newton", "interpolation", "time scaling", "check")


class PlanningError(RuntimeError):
    """A plan failed at ``stage`` (one of :data:`STAGES`); ``residual`` is the best ‖F‖ of
    Newton's iterates (∞ if Newton did not run, 0 when it converged)."""

    def __init__(self, stage: str, message: str, residual: float = np.inf) -> None:
        super().__init__(f"{stage}: {message}")
        self.stage, self.residual = stage, float(residual)


class InfeasibleTaskError(PlanningError):
    """No trajectory exists (certified, stage "projection"): a joint would have to pass a
    value where no on-surface configuration of the start's piece lies within the limits."""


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
    # warm start: knots (M, nq) at times (M,) from 0 to duration, or None
    initial_times: NDArray | None = None
    initial_knots: NDArray | None = None


@dataclass(frozen=True)
class PlannerSettings:
    newton: NewtonSettings = field(default_factory=NewtonSettings)
    interpolation_tolerance: float = 1e-9  # m, Eq. 2.4.10 stopping distance
    limit_margin: float = 1e-6  # rad, the initial guess stays this far inside the limits
    # (alignment factor, β and γ factor) of the fallback's stages before the requested weights
    continuation: tuple[tuple[float, float], ...] = ((0.1, 100.0), (0.3, 10.0))
    velocity_limit_fraction: float = 1.0  # of the model's joint velocity limits
    time_scaling_rounds: int = 5
    time_scaling_margin: float = 1e-3  # stretch this much beyond the factor the samples need
    direct_iterations: int = 300  # budget of the Newton solves at the final n (no A2.2)
    limit_refinement_rounds: int = 3
    max_partitions: int = 1024  # A2.2 doubles n up to this when A2.3 fails on too few knots
    interpolation_refinements: int = 1  # at most this many doublings of n for A2.3
    limit_refinement_margin: float = 1e-3  # rad, beyond a sample's excess
    lift_points: int = 64  # continuation points of the lifted surface path (initial curve 3)
    usability: Tolerances = field(default_factory=Tolerances)
    branch_margin: float = 0.3  # rad, projections and knots stay this far inside a piece
    warm_barrier: float = 1e-6  # first τ of a warm start (near its optimum: few stages)
    # VelocityPenalty: weight, and the speeds (× the velocity limits) beyond which it acts
    velocity_penalty: float = 100.0
    penalty_speed: float = 2.0
    jump_factor: float = 2.0  # knots farther apart than this × the penalty speeds: a jump


@dataclass
class Plan:
    solution: Solution
    samples: Samples
    time_scale: float
    solve_time: float  # s, in Planner.solve: Newton (all initial curves and rounds tried)

    @property
    def duration(self) -> float:
        """s, the duration of the returned trajectory (the request's × time_scale)."""
        return float(self.samples.times[-1] - self.samples.times[0])


class Planner:
    """Plans for one :class:`WamModel` (holds its kinematics workspace: one per thread)."""

    def __init__(self, model: WamModel, settings: PlannerSettings = PlannerSettings()) -> None:
        self.model, self.settings = model, settings
        self.kinematics = WamKinematics(model)
        self.solve_seconds = 0.0  # s spent in :meth:`solve` (initial curves, Newton) so far

    def problem(self, request: PlanRequest, margins: NDArray | None = None) -> VariationalProblem:
        """Pr2.6: Eq. 2.5.8 with the surface constraint and, if asked, joint limits (2.5.5).

        ``margins`` (rad, per joint) tighten both limits (the refinement of the module doc).
        """
        w = request.weights
        velocity_terms = [EndEffectorSpeed(self.kinematics, w.ee_speed), SquaredNorm(w.joint_speed)]
        if self.settings.velocity_penalty > 0.0:
            velocity_terms.append(VelocityPenalty(*self.velocity_penalty()))
        acceleration_terms = [SquaredNorm(w.joint_acceleration)]
        equalities = []
        if request.surface is not None:
            equalities.append(SurfaceConstraint(self.kinematics, request.surface))
            acceleration_terms.insert(
                0, NormalAlignment(self.kinematics, request.surface, w.alignment)
            )
        inequalities = box_bounds(*self.bounds(request, margins))
        ends = None if margins is None or not np.any(margins) else box_bounds(*self.bounds(request))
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
            ends,
        )

    def velocity_penalty(self) -> tuple[float, NDArray]:
        """(weight, speeds u) of the :class:`~wam_planner.lagrangians.VelocityPenalty` in P2.6."""
        return (
            self.settings.velocity_penalty,
            self.settings.penalty_speed * self.settings.velocity_limit_fraction
            * self.model.velocity_limit,
        )  # fmt: skip

    def project(
        self,
        q: NDArray,
        surface: Plane | Sphere,
        start: NDArray | None = None,
        of: Piece | None = None,
    ) -> NDArray:
        """The nearest configuration on ``surface`` inside the joint limits (searched from
        ``start``, default q) in piece ``of`` (:mod:`wam_planner.components`; default: the
        nearest one's) at least ``branch_margin`` inside it: the nearest one if it is so,
        else the result of a second search within the piece's bounds."""
        lower, upper, inside = self._projection_bounds()
        constraint = SurfaceConstraint(self.kinematics, surface)
        nearest = nearest_on_surface(constraint, q, lower, upper, start=start)
        of = of or self.piece(nearest, surface)
        if room(self.kinematics, of, nearest) >= inside:
            return nearest
        lower, upper = piece_limits(self.kinematics, of, float(nearest[-1]), lower, upper, inside)
        if np.any(lower >= upper):
            raise ProjectionError(f"{of} lies outside the joint limits")
        start = np.clip(q if start is None else start, lower, upper)
        return nearest_on_surface(constraint, q, lower, upper, start=start)

    def _projection_bounds(self) -> tuple[NDArray, NDArray, float]:
        """The joint limits less ``limit_margin``, and how far inside its piece a projected
        configuration must lie (``branch_margin`` + ``limit_margin``)."""
        margin = self.settings.limit_margin
        inside = self.settings.branch_margin + margin
        return self.model.lower + margin, self.model.upper - margin, inside

    def piece(self, q: NDArray, surface: Plane | Sphere, enforce_limits: bool = True) -> Piece:
        """The piece of on-surface configuration q (:func:`wam_planner.components.piece`)."""
        lower, upper = self._limits(enforce_limits)
        return piece(self.kinematics, surface, q, lower, upper)

    def check_pieces(self, request: PlanRequest) -> None:
        """Refuse a surface task whose goal is not in the start's piece of the on-surface
        configurations (another elbow branch or shoulder side, :mod:`wam_planner.components`):
        P2.6 may still have discrete optima, with two consecutive knots in different pieces,
        but no continuous trajectory joins them on the surface."""
        if request.surface is None:
            return
        of = self.piece(request.start, request.surface, request.enforce_joint_limits)
        if room(self.kinematics, of, request.goal) > 0.0:
            self._check_reachable(request, of)
            return
        stretched = self.kinematics.stretched_elbow
        raise PlanningError(
            "projection",
            f"the goal is not in the start's piece of the on-surface configurations (start: "
            f"q2={request.start[1]:.4g}, q{self.model.nq}={request.start[-1]:.4g}; goal: "
            f"q2={request.goal[1]:.4g}, q{self.model.nq}={request.goal[-1]:.4g} rad): on this "
            f"surface no trajectory takes the elbow across the stretched arm "
            f"(q{self.model.nq}={stretched:.4g} rad)"
            + (" or q2 across 0 (the tip cannot be on it there)" if of.side else "")
            + "; choose the goal in the start's piece",
        )

    def _check_reachable(self, request: PlanRequest, of: Piece) -> None:
        """Refuse a surface task for which some joint must pass a value where no on-surface
        configuration of the piece lies within the joint limits (certified,
        :func:`wam_planner.components.unreachable_value`): P2.6's knots would jump there.
        Without joint limits a joint may turn the other way round: nothing is refused."""
        if not request.enforce_joint_limits:
            return
        lower, upper = self._limits(True)
        found = unreachable_value(
            self.kinematics, request.surface, of, request.start, request.goal, lower, upper
        )
        if found is None:
            return
        j, value = found
        raise InfeasibleTaskError(
            "projection",
            f"no trajectory on the surface joins the start and the goal: joint {j + 1} would "
            f"have to pass {value:.4g} rad (from {request.start[j]:.4g} to "
            f"{request.goal[j]:.4g} rad), where no configuration within the joint limits "
            "and in the start's piece of the on-surface configurations puts the tip on the "
            "surface (certified by interval bounds); choose a goal the arm can reach "
            "without that joint crossing there",
        )

    def _limits(self, enforce: bool, margins: NDArray | None = None):
        """The joint limits of Eq. 2.5.5 tightened by ``margins``, or ±∞ if not ``enforce``."""
        if not enforce:
            return np.full(self.model.nq, -np.inf), np.full(self.model.nq, np.inf)
        margins = np.zeros(self.model.nq) if margins is None else margins
        return self.model.lower + margins, self.model.upper - margins

    def bounds(self, request: PlanRequest, margins: NDArray | None = None):
        """(lower, upper) on the knots of P2.6: :meth:`_limits` and, on a surface, the start's
        piece (:mod:`wam_planner.components`), ``branch_margin`` inside it or as far as the
        nearer endpoint is (less ``limit_margin``).

        A continuous on-surface path cannot leave the piece, but without these bounds the
        knots of P2.6 can: its optimum may jump the elbow or the shoulder between two knots.
        ``margins`` may exclude the start or goal (an end near a limit that the interpolant
        overshoots): they bound the interior knots only, and P2.6 checks its ends against
        the bounds without margins (``end_inequalities``).
        """
        lower, upper = self._limits(request.enforce_joint_limits, margins)
        if request.surface is None:
            return lower, upper
        of = self.piece(request.start, request.surface, request.enforce_joint_limits)
        rooms = [room(self.kinematics, of, q) for q in (request.start, request.goal)]
        margin = max(0.0, min(self.settings.branch_margin, min(rooms) - self.settings.limit_margin))
        return piece_limits(self.kinematics, of, float(request.start[-1]), lower, upper, margin)

    def initial_guess(self, problem: VariationalProblem, surface: Plane | Sphere | None):
        """Straight joint-space knots, each moved to the nearest on-surface configuration in
        the start's piece (:meth:`bounds`).

        All at once (:func:`~wam_planner.projection.nearest_on_surface_batch`), as
        :meth:`project` does one: the nearest point inside the limits, and where that is not
        ``branch_margin`` inside the piece, the nearest one within the piece's bounds. A knot
        whose point that does not find is projected by :meth:`project`, and where that fails
        from the knot itself, from the previous knot's projection (continuation along the
        line).
        """
        line = linear_guess(problem)
        if surface is None:
            return line
        of = self.piece(problem.y0, surface)
        constraint = SurfaceConstraint(self.kinematics, surface)
        lower, upper, inside = self._projection_bounds()
        near = float(problem.y0[-1])
        piece_lower, piece_upper = piece_limits(self.kinematics, of, near, lower, upper, inside)

        def guess(t: NDArray) -> NDArray:
            straight = line(t)
            knots, found = nearest_on_surface_batch(constraint, straight, lower, upper)
            found &= np.array([room(self.kinematics, of, q) >= inside for q in knots])
            if not np.all(found) and np.all(piece_lower < piece_upper):
                missing = np.flatnonzero(~found)
                within, ok = nearest_on_surface_batch(
                    constraint, straight[missing], piece_lower, piece_upper
                )
                knots[missing[ok]], found[missing[ok]] = within[ok], True
            previous = problem.y0
            for k, q in enumerate(straight):
                if not found[k]:
                    try:
                        knots[k] = self.project(q, surface, of=of)
                    except ProjectionError:
                        knots[k] = self.project(q, surface, start=previous, of=of)
                previous = knots[k]
            return knots

        return guess

    def lifted_guess(self, problem: VariationalProblem, surface: Plane | Sphere):
        """The surface path from the start tip to the goal tip lifted on the start's branch.

        Geodesic on a sphere, straight on a plane, at the straight line's pace; the lift is
        the crossing of the hyperplanes through the straight joint line normal to the
        interpolated null directions of the ends (:mod:`wam_planner.lifting`).
        It may end on another branch than the goal's (the last interval then jumps, which
        Newton's iterations remove). Raises :class:`~wam_planner.lifting.LiftError` if the
        continuation stalls.
        """
        line = linear_guess(problem)
        duration = problem.tn - problem.t0
        tips = self.kinematics.position(np.vstack([problem.y0, problem.yn]))

        def target(t: NDArray):
            s = ((t - problem.t0) / duration)[:, None]
            if isinstance(surface, Sphere):
                u = (tips - surface.center) / surface.radius
                angle = float(np.arccos(np.clip(u[0] @ u[1], -1.0, 1.0)))
                if angle < 1e-9:
                    return np.broadcast_to(tips[0], (t.size, 3)), *2 * (np.zeros((t.size, 3)),)
                # slerp and its derivatives in s
                a, b = np.sin((1 - s) * angle), np.sin(s * angle)
                da, db = -angle * np.cos((1 - s) * angle), angle * np.cos(s * angle)
                scale = surface.radius / np.sin(angle)
                p = surface.center + scale * (a * u[0] + b * u[1])
                pd = scale * (da * u[0] + db * u[1]) / duration
                pdd = -(angle**2) * (p - surface.center) / duration**2
                return p, pd, pdd
            rate = (tips[1] - tips[0]) / duration
            return (
                tips[0] + s * (tips[1] - tips[0]),
                np.broadcast_to(rate, (t.size, 3)),
                (np.zeros((t.size, 3))),
            )

        def reference(t: NDArray):
            rate = (problem.yn - problem.y0) / duration
            return (
                line(t),
                np.broadcast_to(rate, (t.size, rate.size)),
                np.zeros((t.size, rate.size)),
            )

        times = np.linspace(problem.t0, problem.tn, self.settings.lift_points + 1)
        ends = np.array([problem.t0, problem.tn])
        direction = direction_path(
            ends, null_directions(self.kinematics, np.vstack([problem.y0, problem.yn]))
        )
        path = continuation(self.kinematics, target, reference, direction, times, problem.y0)
        lower, upper, _ = self._projection_bounds()
        return interp1d(times, np.clip(path.positions, lower, upper), axis=0)

    def _inside(self, guess, request: PlanRequest, margins: NDArray | None):
        """``guess`` clipped strictly inside the (tightened) bounds of :meth:`bounds`."""
        lower, upper = self.bounds(request, margins)
        inside = self.settings.limit_margin
        return lambda t: np.clip(guess(t), lower + inside, upper - inside)

    def _attempts(self, request: PlanRequest, problem: VariationalProblem, margins):
        """(name, Newton settings, initial curve) in the order of the module docstring."""
        direct = replace(
            self.settings.newton,
            initial_partitions=request.partitions,
            max_iterations=self.settings.direct_iterations,
        )
        if request.initial_knots is not None:
            warm = interp1d(request.initial_times, request.initial_knots, axis=0)
            settings = replace(direct, barrier_initial=self.settings.warm_barrier)
            yield "warm start", settings, self._inside(warm, request, margins)
        yield (
            "A2.2 from the straight line",
            self.settings.newton,
            self.initial_guess(problem, request.surface),
        )
        line = self._inside(linear_guess(problem), request, margins)
        if request.surface is not None:
            yield "Newton at the final n from the straight line", direct, line
            try:
                lifted = self.lifted_guess(problem, request.surface)
            except LiftError:
                return
            yield (
                "Newton at the final n from the lifted surface path",
                direct,
                self._inside(lifted, request, margins),
            )

    def solve(self, request: PlanRequest, margins: NDArray | None = None) -> Solution:
        """Newton's method on P2.6 from each initial curve, then by continuation: the first
        solution of :meth:`solutions`.

        Raises :class:`ConvergenceError` (with the best residual) when all fail. The time it
        takes is added to ``solve_seconds``.
        """
        return self._timed_next(self.solutions(request, margins))

    def _timed_next(self, solutions) -> Solution:
        """The next of ``solutions``, its time added to ``solve_seconds``."""
        started = time.perf_counter()
        try:
            return next(solutions)
        finally:
            self.solve_seconds += time.perf_counter() - started

    def solutions(self, request: PlanRequest, margins: NDArray | None = None):
        """The converged solutions of P2.6 whose knots do not jump (:meth:`jump`), lazily, in
        the order of the attempts (module doc), then from continuation in the weights on the
        first curve that failed; last, if there was none, one whose knots jump.

        Each next solution costs its Newton solves only when asked for (A2.3 failing on the
        previous one). Raises :class:`ConvergenceError` (with the best residual) if none
        converged.
        """
        problem = self.problem(request, margins)
        errors, best, curves, jumping, found = [], np.inf, [], None, False
        for name, settings, guess in self._attempts(request, problem, margins):
            try:
                solution = solve(problem, request.partitions, settings, guess)
            except (ConvergenceError, InfeasibleGuessError, ProjectionError) as err:
                best = min(best, getattr(err, "residual", np.inf))
                errors.append(f"{name}: {err}")
                if settings is not self.settings.newton:
                    curves.append((settings, guess))
                continue
            jump = self.jump(solution)
            if jump is None:
                found = True
                yield solution
                continue
            errors.append(f"{name}: {jump}")
            jumping = jumping or solution
        for settings, guess in curves[:1]:
            try:
                solution = self._continuation(request, settings, guess, margins)
            except (ConvergenceError, InfeasibleGuessError) as err:
                best = min(best, getattr(err, "residual", np.inf))
                errors.append(f"continuation in the weights: {err}")
            else:
                found = True
                yield solution
        if jumping is not None:
            yield jumping
        elif not found:
            raise ConvergenceError("; ".join(errors) or "no initial curve", best)

    def jump(self, solution: Solution) -> str | None:
        """Where two consecutive knots of ``solution`` are farther apart than ``jump_factor``
        × the penalty speeds allow in one interval, as a message (``None`` if nowhere).

        Such a discrete optimum of P2.6 has no continuous trajectory on the surface near it
        (A2.3 cannot interpolate it): the knots pass between configurations that only the
        cost's blindness between knots joins, e.g. across a joint limit.
        """
        h = float(solution.times[1] - solution.times[0])
        _, speeds = self.velocity_penalty()
        ratio = np.abs(np.diff(solution.knots, axis=0)) / (h * speeds)
        k, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
        if ratio[k, j] <= self.settings.jump_factor:
            return None
        move = abs(solution.knots[k + 1, j] - solution.knots[k, j])
        return (
            f"the knots of P2.6's optimum jump: joint {j + 1} moves {move:.3g} rad between "
            f"t={solution.times[k]:.4g} s and t={solution.times[k + 1]:.4g} s, "
            f"{ratio[k, j] * self.settings.penalty_speed:.3g} times its velocity limit; no "
            "continuous trajectory on the surface was found (the goal may not be reachable "
            "from the start on the surface within the joint limits)"
        )

    def _continuation(
        self, request: PlanRequest, settings: NewtonSettings, guess, margins: NDArray | None
    ) -> Solution:
        """Solve with the scaled weights of each stage, warm-starting the next from its knots."""
        w = request.weights
        for alignment, joint in (*self.settings.continuation, (1.0, 1.0)):
            weights = replace(
                w,
                alignment=alignment * w.alignment,
                joint_speed=joint * w.joint_speed,
                joint_acceleration=joint * w.joint_acceleration,
            )
            problem = self.problem(replace(request, weights=weights), margins)
            solution = solve(problem, request.partitions, settings, guess)
            guess = interp1d(solution.times, solution.knots, axis=0)
        return solution

    def plan(self, request: PlanRequest) -> Plan:
        """Solve P2.6, sample A2.3 inside the joint limits, stretch time, check the samples.

        Raises :class:`PlanningError` with the failed stage.
        """
        self.solve_seconds = 0.0
        self.check_pieces(request)
        margins = np.zeros(self.model.nq)
        previous = None  # (margins, excess) of the round before
        for _ in range(self.settings.limit_refinement_rounds + 1):
            request, solution, interpolant, samples = self._interpolated(request, margins)
            excess = np.max(
                np.maximum(
                    self.model.lower - samples.positions, samples.positions - self.model.upper
                ),
                axis=0,
            )
            if not request.enforce_joint_limits or np.all(excess + margins <= margins):
                break
            step = excess / self._limit_response(margins, excess, previous)
            previous = margins, excess
            margins = np.where(
                excess > 0.0, margins + step + self.settings.limit_refinement_margin, margins
            )
            request = self._warm(request, solution, margins)
        plan = self._time_scaled(request, solution, interpolant, samples, self.solve_seconds)
        self._check(request, plan.samples)
        return plan

    @staticmethod
    def _limit_response(margins: NDArray, excess: NDArray, previous) -> NDArray:
        """κ per joint: how much a sample's excess fell per radian the bound was tightened
        in the round before (secant, within [0.1, 1]; 1 in the first round). The cubic's
        overshoot past knots at a bound moves with the bound only in part (κ ≈ 0.6 for
        seed-1 table 0, whose excess fell by a third a round with the margin grown by the
        excess alone)."""
        if previous is None:
            return np.ones_like(margins)
        grown = margins - previous[0]
        with np.errstate(divide="ignore", invalid="ignore"):
            response = np.where(grown > 0.0, (previous[1] - excess) / grown, 1.0)
        return np.clip(np.nan_to_num(response, nan=1.0), 0.1, 1.0)

    def _interpolated(self, request: PlanRequest, margins: NDArray):
        """A2.3 on the first of :meth:`solutions` it interpolates at the request's n; if it
        interpolates none, A2.2 continues from the first one: n doubled, warm-started, up to
        ``interpolation_refinements`` times (§2.4: A2.3 assumes enough knots). Returns the
        request, solution, interpolant, samples."""
        candidates = self.solutions(request, margins)
        failures: list[tuple[Solution, PlanningError]] = []
        while True:
            try:
                solution = self._timed_next(candidates)
            except StopIteration:
                break
            except ConvergenceError as err:
                raise PlanningError("newton", str(err), err.residual) from None
            except (ConstraintViolationError, ProjectionError) as err:
                raise PlanningError("projection", str(err)) from None
            try:
                return self._interpolate(request, solution)
            except PlanningError as err:
                if err.stage != "interpolation":
                    raise
                failures.append((solution, err))
        solution, error = failures[0]
        for _ in range(self.settings.interpolation_refinements):
            if (
                self.jump(solution) is not None
                or 2 * request.partitions > self.settings.max_partitions
            ):
                break
            request, solution = self._refined(request, solution, margins)
            try:
                return self._interpolate(request, solution)
            except PlanningError as err:
                error = err
        raise error

    def _interpolate(self, request: PlanRequest, solution: Solution):
        """A2.3 samples of ``solution`` at the request's period. Returns the request,
        solution, interpolant, samples; raises :class:`PlanningError` at "interpolation"
        where its knots jump (:meth:`jump`) or A2.3 fails."""
        jump = self.jump(solution)
        if jump is not None:
            raise PlanningError("interpolation", jump, solution.residual)
        try:
            interpolant = Interpolant(
                self.kinematics,
                request.surface,
                solution.times,
                solution.knots,
                request.start_velocity,
                request.goal_velocity,
                LiftSettings(tolerance=self.settings.interpolation_tolerance),
            )
            samples = interpolant.sample(self._times(request, request.duration))
        except InterpolationError as err:
            raise PlanningError(
                "interpolation", f"{err} (n={request.partitions})", solution.residual
            ) from None
        return request, solution, interpolant, samples

    def _refined(self, request: PlanRequest, solution: Solution, margins: NDArray):
        """The request with n doubled and its solution warm-started from ``solution``."""
        request = self._warm(replace(request, partitions=2 * request.partitions), solution, margins)
        try:
            return request, self.solve(request, margins)
        except ConvergenceError as err:
            raise PlanningError("newton", str(err), err.residual) from None

    def _warm(self, request: PlanRequest, solution: Solution, margins: NDArray) -> PlanRequest:
        """The request warm-started from ``solution``'s knots moved inside the tighter limits."""
        lower, upper = self.bounds(request, margins)
        inside = self.settings.limit_margin
        knots = np.clip(solution.knots, lower + inside, upper - inside)
        knots[[0, -1]] = solution.knots[[0, -1]]
        return replace(request, initial_times=solution.times, initial_knots=knots)

    def _time_scaled(self, request, solution, interpolant, samples, solve_time) -> Plan:
        """Stretch time by s (§2.4.1) until the samples at the request's period respect the
        velocity limits (a finer sampling can reveal a higher peak than the first one)."""
        limits = self.settings.velocity_limit_fraction * self.model.velocity_limit
        scale = 1.0
        excess = velocity_scale(samples.velocities, limits)
        for _ in range(self.settings.time_scaling_rounds):
            if excess <= 1.0:
                return Plan(solution, samples, scale, solve_time)
            if np.any(request.start_velocity) or np.any(request.goal_velocity):
                raise PlanningError(
                    "time scaling",
                    f"joint velocities exceed the limits by a factor {excess:.3g}; time "
                    "scaling would change the non-zero start/goal velocities: lengthen the "
                    "duration",
                    solution.residual,
                )
            scale *= excess * (1.0 + self.settings.time_scaling_margin)
            t = self._times(request, scale * request.duration)
            try:
                scaled = interpolant.sample(t * request.duration / (scale * request.duration))
            except InterpolationError as err:
                raise PlanningError("interpolation", str(err), solution.residual) from None
            times, qd, qdd = scale_time(
                scaled.times, scaled.velocities, scaled.accelerations, scale
            )
            samples = scaled._replace(times=times, velocities=qd, accelerations=qdd)
            excess = velocity_scale(qd, limits)
        if excess <= 1.0:
            return Plan(solution, samples, scale, solve_time)
        raise PlanningError(
            "time scaling",
            f"time scaling by {scale:.4g} still leaves the joint velocities {excess:.4g} times "
            "over the limits",
            solution.residual,
        )

    def _check(self, request: PlanRequest, samples: Samples) -> None:
        expected = Expected(
            request.start,
            request.goal,
            request.start_velocity,
            request.goal_velocity,
            self.model.lower,
            self.model.upper,
            self.settings.velocity_limit_fraction * self.model.velocity_limit,
        )
        try:
            check(
                self.kinematics,
                request.surface,
                samples.times,
                samples.positions,
                samples.velocities,
                samples.accelerations,
                expected,
                self.settings.usability,
            )
        except UnusablePlanError as err:
            raise PlanningError("check", str(err), 0.0) from None

    @staticmethod
    def _times(request: PlanRequest, duration: float) -> NDArray:
        """Sample times at the request's period over ``duration``, the last one at its end."""
        count = int(np.floor(duration / request.sample_period + 1e-9)) + 1
        t = np.minimum(np.arange(count) * request.sample_period, duration)
        if t[-1] < duration:
            t = np.append(t, duration)
        return t
