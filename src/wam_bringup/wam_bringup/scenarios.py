"""The main job's scenarios: surface, start pose, planned or solved reference, forces.

* ``plane`` (default, §4.4, Figs. 4.6–4.9): the pawn's tip on a horizontal plane through its
  position at the simulator's start pose. ``planner_node`` plans two pieces under the plane
  constraint — out to the left, then across to the right — so the tip draws an S while
  the body (joint 1) swings; the normal force fluctuates as ``5 + 2 sin(2π·1 Hz t)`` N.
* ``sphere`` (Example 2.3, Figs. 2.10–2.12): the tip on the example's sphere, planned by
  ``planner_node``; the simulator has no sphere to touch, so it is executed in free motion.
* ``walls`` (§4.5, Fig. 4.12, Eq. 4.5.1): the dumbbell in the V of two perpendicular vertical
  walls, rod-centre height and twist sinusoidal, f₁ = 8 + 3 sin(2π·0.8 Hz t) N,
  f₂ = 6 N, z and θ at 1.25 × 0.8 = 1 Hz.

The geometry (start poses, surfaces) is the simulator's (:mod:`wam_sim.scenarios`), the one
definition of the thesis' set-ups.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from wam_bringup.task import (
    Segment,
    concatenate,
    contact_wrench,
    hold_with_wrench,
    min_jerk_segment,
    normal_wrenches,
    plane_segments,
    ramped,
    walls_segment,
)
from wam_description import names
from wam_description.model import shared_model
from wam_description.node_support import seconds
from wam_interfaces.msg import ContactModel
from wam_interfaces.srv import PlanConstrainedTrajectory
from wam_sim import scenarios as sim_scenarios

WEIGHTS = {  # Example 2.3's weights (α, β, γ and the alignment weight of Eq. 2.5.9)
    "normal_alignment_weight": 1.0,
    "ee_speed_weight": 0.5,
    "joint_speed_weight": 2.5e-4,
    "joint_acceleration_weight": 5e-7,
}
# The plane task weighs joint accelerations more (γ = 1e-2): with Example 2.3's γ = 5e-7 the
# optimum starts and stops with ~200 rad/s² for a few ms, which the motors cannot follow in
# contact (torque saturation, force spikes); γ = 1e-2 keeps |q̈| below ~5 rad/s².
PLANE_WEIGHTS = WEIGHTS | {"joint_acceleration_weight": 1e-2}
LIFT = 0.03  # m: leaving contact, the tip rises this far along the normal
Planner = Callable[[PlanConstrainedTrajectory.Request], PlanConstrainedTrajectory.Response]


@dataclass(frozen=True)
class Surfaces:
    """A ContactModel's content: type and one point and outward normal per surface."""

    type: int
    points: NDArray
    normals: NDArray


def surfaces_of(kind: int, environment) -> Surfaces:
    """The :class:`Surfaces` of a simulator environment (``wam_sim.contact.Environment``)."""
    return Surfaces(
        kind,
        np.array([s.point for s in environment.surfaces]),
        np.array([s.normal for s in environment.surfaces]),
    )


def plan_arrays(reply: PlanConstrainedTrajectory.Response):
    """(times, q, q̇, q̈) of a planner reply."""
    points = reply.trajectory.points
    return (
        np.array([seconds(p.time_from_start) for p in points]),
        np.array([p.positions for p in points]),
        np.array([p.velocities for p in points]),
        np.array([p.accelerations for p in points]),
    )


def plan_request(start: NDArray, goal: NDArray, duration: float, constraint: str,
                 parameters: list[float], weights: dict[str, float] = WEIGHTS,
                 ) -> PlanConstrainedTrajectory.Request:  # fmt: skip
    request = PlanConstrainedTrajectory.Request(
        start_positions=list(map(float, start)),
        goal_positions=list(map(float, goal)),
        duration=float(duration),
        constraint=constraint,
        constraint_parameters=parameters,
        enforce_joint_limits=True,
        project_endpoints=True,
        **weights,
    )
    return request


def lift(payload: str, q: NDArray, normal: NDArray, height: float = LIFT) -> NDArray:
    """Joint angles with the tip ``height`` m further along ``normal`` (least-norm Newton)."""
    wam = shared_model(payload)
    target = wam.frame_position(q, names.TIP_FRAME) + height * np.asarray(normal)
    q = np.array(q, dtype=float)
    for _ in range(20):
        error = target - wam.frame_position(q, names.TIP_FRAME)
        if np.linalg.norm(error) < 1e-9:
            break
        q += np.linalg.pinv(wam.frame_jacobian(q, names.TIP_FRAME)[:3]) @ error
    return q


def seat_pose(payload: str, q0: NDArray, frames: Sequence[str], normals: NDArray,
              forces: Sequence[float], hold_kp: NDArray) -> NDArray:  # fmt: skip
    """Where a free-motion *seat* goal aims once the surfaces are there, so that the hold
    about it (``controller_node``'s free-motion law ``τ = H K_p (q_s − q) + g`` with
    ``K_p = hold_kp``) rests at ``q0`` pressing the contact frames on their surfaces with the
    normal forces ``Fᵢ``: at rest the surfaces' ``Σ Jᵢᵀ nᵢ Fᵢ`` balances it, so

        q_s = q₀ − K_p⁻¹ H(q₀)⁻¹ Σᵢ Jᵢ(q₀)ᵀ nᵢ Fᵢ,

    a pose beyond the surfaces: ``Σ Fᵢ nᵢᵀ Jᵢ (q_s − q₀) = −uᵀ K_p⁻¹ H⁻¹ u`` with
    ``u = Σ Jᵢᵀ nᵢ Fᵢ``, negative for a uniform ``K_p`` (the default; the tests check each
    contact's depth for the scenarios). The contact goal then starts at rest in contact at
    its first point, its desired forces ramping from the ``Fᵢ``, so they do not step at the
    hand-over.
    Holding ``q0`` itself leaves the probe touching the surfaces with nothing keeping it
    there: the hold's velocity noise bounces it at ~2 mm/s, and a contact goal whose force
    ramp starts at zero lets it float ~0.1 mm before it falls back, an impact.
    """
    wam = shared_model(payload)
    push = sum(
        force * wam.frame_jacobian(q0, frame)[:3].T @ normal
        for frame, normal, force in zip(frames, normals, forces, strict=True)
    )
    return q0 - np.linalg.solve(wam.mass_matrix(q0), push) / np.asarray(hold_kp)


class Plane:
    payload, contacts = "pawn", 1
    start = sim_scenarios.Q_PLANE
    # waypoints relative to the start: out to the robot's left, then across to its right
    waypoints = (np.array([0.3, 0.1, 0.0, -0.2]), np.array([-0.3, 0.1, 0.0, -0.2]))
    mean_force, force_amplitude, force_frequency, ramp_time = 5.0, 2.0, 1.0, 0.5
    seat_force = 2.0  # N: the hold before the contact goal presses the tip this hard

    def environment(self) -> Surfaces:
        return surfaces_of(ContactModel.PLANE, sim_scenarios.plane_under_tip(self.start))

    def seat(self, hold_kp: NDArray) -> NDArray:
        """The seat pose (:func:`seat_pose`) pressing the tip on the plane with
        ``seat_force``."""
        normals = self.environment().normals
        return seat_pose(self.payload, self.start, (names.TIP_FRAME,), normals,
                         [self.seat_force], hold_kp)  # fmt: skip

    def segment(self, plan: Planner, duration: float) -> Segment:
        surfaces = self.environment()
        normal, point = surfaces.normals[0], surfaces.points[0]
        parameters = [*normal.tolist(), float(normal @ point)]
        pieces, q = [], self.start
        for offset in self.waypoints:
            request = plan_request(
                q, self.start + offset, duration / 2, "plane", parameters, PLANE_WEIGHTS
            )
            pieces.append(plan_arrays(plan(request)))
            q = pieces[-1][1][-1]
        return plane_segments(
            pieces,
            normal,
            self.mean_force,
            self.force_amplitude,
            self.force_frequency,
            self.ramp_time,
            self.seat_force,
        )

    def leave(self, q: NDArray) -> NDArray:
        return lift(self.payload, q, self.environment().normals[0])


class Sphere:
    payload, contacts = "pawn", 0
    centre, radius = np.array([0.6, 0.0, 0.0]), 0.3
    start = np.array([1.3, 0.6, -1.2, 2.3])  # Example 2.3's start seed
    goal = np.array([1.5, 1.7, -1.6, 2.3])

    def environment(self) -> Surfaces:
        return Surfaces(ContactModel.NONE, np.zeros((0, 3)), np.zeros((0, 3)))

    def segment(self, plan: Planner, duration: float) -> Segment:
        parameters = [*self.centre.tolist(), self.radius]
        t, q, v, a = plan_arrays(plan(plan_request(self.start, self.goal, duration, "sphere",
                                                   parameters)))  # fmt: skip
        planned = Segment("Example 2.3 on the sphere", t, q, v, a)
        back = min_jerk_segment("back", q[-1], q[0], 2.0, dwell=0.2)
        return concatenate("Example 2.3 on the sphere (free motion)", [planned, back])

    def leave(self, q: NDArray) -> NDArray:
        return q


class Walls:
    payload, contacts = "dumbbell", 2
    start = sim_scenarios.Q_WALLS
    z_magnitude, theta_magnitude, motion_frequency = 0.02, 0.05, 1.0
    f1, f2 = (8.0, 3.0, 0.8), 6.0
    seat_force = 2.0  # N on each wall: the hold before the contact goal presses this hard

    @property
    def coupling_frequencies(self) -> tuple[float, float]:
        """(f₁_freq, z_freq = θ_freq) in Hz: the §4.5 cross-coupling analysis' frequencies."""
        return self.f1[2], self.motion_frequency

    def environment(self) -> Surfaces:
        return surfaces_of(ContactModel.DUAL_WALLS, sim_scenarios.walls_at_spheres(self.start))

    def segment(self, plan: Planner, duration: float) -> Segment:
        env = sim_scenarios.walls_at_spheres(self.start)
        normals = np.array([s.normal for s in env.surfaces])
        z0 = shared_model(self.payload).frame_position(self.start)[2]
        theta0 = sim_scenarios.twist(self.start)
        motion = walls_segment(
            lambda z, th, guess: sim_scenarios.walls_configuration(env, z, th, guess),
            self.start,
            normals,
            sim_scenarios.sphere_centres,
            duration,
            (z0, self.z_magnitude, self.motion_frequency),
            (theta0, self.theta_magnitude, self.motion_frequency),
            self.f1,
            self.f2,
        )
        seated = contact_wrench(sim_scenarios.sphere_centres(self.start), normals,
                                [self.seat_force] * 2)  # fmt: skip
        return ramped(motion, 0.5, seated)

    def seat(self, hold_kp: NDArray) -> NDArray:
        """The seat pose (:func:`seat_pose`) pressing both spheres on their walls with
        ``seat_force``."""
        normals = self.environment().normals
        return seat_pose(self.payload, self.start, names.DUMBBELL_SPHERE_FRAMES, normals,
                         [self.seat_force] * 2, hold_kp)  # fmt: skip

    def leave(self, q: NDArray) -> NDArray:
        normals = self.environment().normals
        return lift(self.payload, q, normals.sum(axis=0) / np.linalg.norm(normals.sum(axis=0)))


class StretchedPlane(Plane):
    """The §4.4 plane task with the arm stretched out (the thesis' Fig. 4.2 situation):
    shoulder forward, elbow nearly straight, where cond(H) is about 19 against 11 at
    ``Q_PLANE`` (eigenvalues of H about 0.076 and 1.4 kg·m² against 0.10 and 1.1)."""

    start = np.array([0.1, 1.3, 0.2, 0.4])
    waypoints = (np.array([0.25, 0.05, 0.0, 0.1]), np.array([-0.25, 0.05, 0.0, 0.1]))


class Transition:
    """Free motion → contact → force regulation → free motion, on the §4.4 plane (the
    transition the thesis leaves for future work, §4.6).

    Within what ``controller_node`` supports (a contact goal regulates force on a surface it
    touches; free-motion goals control position only), the transition is three goals:

    1. approach (free motion): from ``height`` above the plane a minimum-jerk joint path to
       ``depth`` *below* it, timed so that the tip meets the surface at about ``speed``; the
       rigid surface stops it (a plastic impact of impulse ``Λ ≈ m_eff · speed``) and the
       joint PD then presses with a force bounded by ``m_eff K_p depth``;
    2. contact goal at the pose reached: the desired normal force ramps 0 → ``force``
       (minimum jerk), is regulated for ``regulate_time``, and ramps back to 0, so the
       contact-loss monitor never sees a wanted force without contact;
    3. leave (free motion): the tip rises ``LIFT`` along the normal.

    The impact is bounded by the approach speed, not by a force loop acting on free space:
    the peak force (the simulator's truth and impulses) is reported by
    :func:`wam_bringup.analysis.transition_analysis`.
    """

    payload, contacts, transition = "pawn", 1, True
    surface_pose = sim_scenarios.Q_PLANE  # the plane passes through the tip here
    height, depth, speed = 0.02, 0.003, 0.01  # m above, m below, m/s at the surface
    force, ramp_time, regulate_time = 5.0, 0.5, 1.0  # N, s, s

    def environment(self) -> Surfaces:
        return surfaces_of(ContactModel.PLANE, sim_scenarios.plane_under_tip(self.surface_pose))

    @property
    def normal(self) -> NDArray:
        return self.environment().normals[0]

    @property
    def start(self) -> NDArray:
        return lift(self.payload, self.surface_pose, self.normal, self.height)

    def approach(self, q: NDArray) -> Segment:
        """Free motion from ``q`` (above the plane) to ``depth`` below it; the minimum-jerk
        profile runs at 0.88 × its mean speed where the tip crosses the surface."""
        target = lift(self.payload, self.surface_pose, self.normal, -self.depth)
        duration = 0.88 * (self.height + self.depth) / self.speed
        return min_jerk_segment("approach to contact", q, target, duration, dwell=0.3)

    def contact(self, q: NDArray) -> Segment:
        """The contact goal at the pose ``q`` reached: ramp up, regulate, ramp down."""
        wrench = normal_wrenches(self.normal, np.array([self.force]))[0]
        zero = np.zeros(6)
        parts = [
            hold_with_wrench("ramp up", q, zero, wrench, self.ramp_time),
            hold_with_wrench("regulate", q, wrench, wrench, self.regulate_time),
            hold_with_wrench("ramp down", q, wrench, zero, self.ramp_time),
        ]
        return concatenate("force regulation", parts)

    def leave(self, q: NDArray) -> NDArray:
        return lift(self.payload, q, self.normal)


SCENARIOS = {
    "plane": Plane(),
    "plane_stretched": StretchedPlane(),
    "sphere": Sphere(),
    "walls": Walls(),
    "transition": Transition(),
}
