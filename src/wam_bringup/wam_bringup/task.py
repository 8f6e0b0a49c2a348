"""The main job's compliant-motion tasks as sampled hybrid references (no ROS).

A task is a sequence of :class:`Segment` s, each a goal of the hybrid controller
(``wam/execute_hybrid_trajectory``): joint positions, velocities and accelerations at the
control period and, in contact, the desired wrench of each sample (the wrench the surface
exerts on the probe, moment about the tip, base axes: pressing down on a horizontal plane
with 5 N is force z = +5, as the action states).

* §4.4 (:func:`plane_segments`): the pawn's tip on a horizontal plane, joint paths planned by
  ``planner_node`` under the plane constraint (Eq. 2.5.8) through a waypoint, so the tip
  traces an S with the body swinging, under a normal force that fluctuates about its mean;
  the force is ramped up at the start and down at the end while the arm holds still.
* §4.5 (:func:`walls_segment`): the dumbbell between two perpendicular vertical walls with
  Eq. 4.5.1's motion (rod-centre height ``z`` and twist ``θ``) and forces (f₁ sinusoidal,
  f₂ constant, ``z_freq = θ_freq = 1.25 f₁_freq``).
* Free motion (:func:`min_jerk_segment`): approach, calibration poses and leaving contact.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

PERIOD = 1e-3  # s: the control period, samples of every segment


@dataclass(frozen=True)
class Segment:
    """One controller goal: samples at ``times`` (from 0), wrenches ``None`` in free motion."""

    name: str
    times: NDArray  # (N,)
    positions: NDArray  # (N, 4)
    velocities: NDArray
    accelerations: NDArray
    wrenches: NDArray | None = None  # (N, 6): [force; moment about the tip], base axes

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    @property
    def in_contact(self) -> bool:
        return self.wrenches is not None


def _sample_times(duration: float, period: float = PERIOD) -> NDArray:
    count = max(2, round(duration / period) + 1)
    return np.linspace(0.0, (count - 1) * period, count)


def min_jerk(s: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """The minimum-jerk blend 10s³ − 15s⁴ + 6s⁵ of s ∈ [0, 1] and its first two derivatives."""
    s = np.clip(s, 0.0, 1.0)
    return (
        s**3 * (10.0 - 15.0 * s + 6.0 * s**2),
        30.0 * s**2 * (1.0 - s) ** 2,
        60.0 * s * (1.0 - s) * (1.0 - 2.0 * s),
    )


def min_jerk_segment(
    name: str, q0: NDArray, q1: NDArray, duration: float, dwell: float = 0.0
) -> Segment:
    """Free motion from rest at ``q0`` to rest at ``q1`` in ``duration`` s, then ``dwell`` s."""
    t = _sample_times(duration + dwell)
    shape, rate, curvature = min_jerk(t / duration)
    delta = np.asarray(q1, dtype=float) - np.asarray(q0, dtype=float)
    return Segment(
        name,
        t,
        q0 + np.outer(shape, delta),
        np.outer(rate / duration, delta),
        np.outer(curvature / duration**2, delta),
    )


def pose_tour(name: str, start: NDArray, poses: Sequence[Sequence[float]], move: float,
              dwell: float) -> Segment:  # fmt: skip
    """Free motion through ``poses`` from ``start``, resting ``dwell`` s at each."""
    waypoints = [np.asarray(start, dtype=float), *(np.asarray(p, dtype=float) for p in poses)]
    parts = [min_jerk_segment(name, a, b, move, dwell) for a, b in itertools.pairwise(waypoints)]
    return concatenate(name, parts)


def concatenate(name: str, parts: Sequence[Segment]) -> Segment:
    """Segments one after the other (each continues where the previous ended)."""
    times, offset = [], 0.0
    for k, part in enumerate(parts):
        t = part.times if k == 0 else part.times[1:]
        times.append(t + offset)
        offset += part.duration

    def stack(field: str) -> NDArray:
        arrays = [getattr(p, field) for p in parts]
        return np.vstack([a if k == 0 else a[1:] for k, a in enumerate(arrays)])

    wrenches = stack("wrenches") if all(p.in_contact for p in parts) else None
    if wrenches is None and any(p.in_contact for p in parts):
        raise ValueError("cannot join free-motion and contact segments into one goal")
    return Segment(
        name,
        np.concatenate(times),
        stack("positions"),
        stack("velocities"),
        stack("accelerations"),
        wrenches,
    )


def fluctuating_force(offset: float, magnitude: float, frequency: float) -> Callable:
    """``f(t) = offset + magnitude sin(2π frequency t)`` (N) — the §4.4 normal force, and
    f₁ of Eq. 4.5.1 (its frequency in Hz)."""

    def force(t: NDArray) -> NDArray:
        return offset + magnitude * np.sin(2.0 * np.pi * frequency * np.asarray(t))

    return force


def normal_wrenches(normal: NDArray, forces: NDArray) -> NDArray:
    """Wrenches ``[f n; 0]`` of a normal force ``f`` at the tip (moment about the tip 0)."""
    wrenches = np.zeros((len(forces), 6))
    wrenches[:, :3] = np.outer(forces, normal)
    return wrenches


def hold_with_wrench(name: str, q: NDArray, w0: NDArray, w1: NDArray, duration: float) -> Segment:
    """Hold ``q`` while the desired wrench goes from ``w0`` to ``w1`` (minimum-jerk ramp)."""
    t = _sample_times(duration)
    shape, _, _ = min_jerk(t / duration)
    zeros = np.zeros((len(t), len(q)))
    return Segment(
        name,
        t,
        np.tile(q, (len(t), 1)),
        zeros,
        zeros.copy(),
        np.asarray(w0) + np.outer(shape, np.asarray(w1) - np.asarray(w0)),
    )


def ramped(segment: Segment, duration: float, initial: NDArray | None = None) -> Segment:
    """``segment`` with its first wrench ramped up from ``initial`` (default zero) before it
    and its last ramped down to zero after it, the arm holding still meanwhile."""
    zero = np.zeros(6)
    start = zero if initial is None else np.asarray(initial, dtype=float)
    up = hold_with_wrench("ramp up", segment.positions[0], start, segment.wrenches[0], duration)
    down = hold_with_wrench(
        "ramp down", segment.positions[-1], segment.wrenches[-1], zero, duration
    )
    return concatenate(segment.name, [up, segment, down])


def planned_contact_segment(name: str, times: NDArray, q: NDArray, v: NDArray, a: NDArray,
                            normal: NDArray, force: Callable) -> Segment:  # fmt: skip
    """A planned joint path (planner reply) under the normal force ``force(t)``."""
    return Segment(name, times, q, v, a, normal_wrenches(normal, force(times)))


def plane_segments(plans: Sequence[tuple[NDArray, NDArray, NDArray, NDArray]], normal: NDArray,
                   mean_force: float, force_amplitude: float, force_frequency: float,
                   ramp_time: float, initial_force: float = 0.0) -> Segment:  # fmt: skip
    """The §4.4 contact goal: ramp up (from the normal force ``initial_force`` the arm presses
    with at its start), the planned paths under the fluctuating force, ramp down.

    ``plans``: (times, q, q̇, q̈) of each planned piece, in order, each starting where the
    previous ended (at rest). The fluctuation runs on the plans' joint time axis.
    """
    pieces, elapsed = [], 0.0
    fluctuation = fluctuating_force(mean_force, force_amplitude, force_frequency)
    for times, q, v, a in plans:
        pieces.append(
            planned_contact_segment(
                "planned", times, q, v, a, normal, lambda t, e=elapsed: fluctuation(t + e)
            )
        )
        elapsed += float(times[-1])
    initial = normal_wrenches(normal, np.array([initial_force]))[0]
    return ramped(concatenate("§4.4 plane task", pieces), ramp_time, initial)


def walls_segment(configuration: Callable[[float, float, NDArray], NDArray], q_start: NDArray,
                  normals: NDArray, centres: Callable[[NDArray], NDArray], duration: float,
                  z: tuple[float, float, float], theta: tuple[float, float, float],
                  f1: tuple[float, float, float], f2: float) -> Segment:  # fmt: skip
    """Eq. 4.5.1 on the two walls: ``z = z₀ + z_m sin(ω t)``, ``θ = θ₀ + θ_m sin(ω t)``,
    ``f₁ = f₁₀ + f₁m sin(ω_f t)``, ``f₂`` constant, each triple (offset, magnitude, frequency
    in Hz). ``configuration(z, θ, q_guess)`` solves the joints on the walls;
    ``centres(q)`` gives the sphere centres (2×3). Velocities and accelerations are central
    differences of the solved path (smooth: the solve is exact to 1e-12 at each sample).
    """
    t = _sample_times(duration)
    path = np.empty((len(t) + 2, len(q_start)))
    guess = np.asarray(q_start, dtype=float)
    for k, tk in enumerate(np.concatenate([[t[0] - PERIOD], t, [t[-1] + PERIOD]])):
        zk = z[0] + z[1] * np.sin(2.0 * np.pi * z[2] * tk)
        thk = theta[0] + theta[1] * np.sin(2.0 * np.pi * theta[2] * tk)
        guess = path[k] = configuration(zk, thk, guess)
    q = path[1:-1]
    v = (path[2:] - path[:-2]) / (2.0 * PERIOD)
    a = (path[2:] - 2.0 * path[1:-1] + path[:-2]) / PERIOD**2
    forces = np.column_stack([fluctuating_force(*f1)(t), np.full(len(t), f2)])
    wrenches = np.array([contact_wrench(centres(q[k]), normals, forces[k]) for k in range(len(t))])
    return Segment("§4.5 dual-wall task", t, q, v, a, wrenches)


def contact_wrench(points: NDArray, normals: NDArray, forces: NDArray) -> NDArray:
    """``[Σ fᵢ nᵢ; Σ (cᵢ − c̄) × fᵢ nᵢ]``: normal forces ``fᵢ`` at the points ``cᵢ`` as one
    wrench with its moment about their mean ``c̄`` (the dumbbell's rod centre, its tip
    frame)."""
    points, normals = np.atleast_2d(points), np.atleast_2d(normals)
    force = np.asarray(forces, dtype=float)[:, None] * normals
    moment = np.cross(points - points.mean(axis=0), force)
    return np.concatenate([force.sum(axis=0), moment.sum(axis=0)])
