"""Is a sampled joint trajectory safe to hand to a controller? The planner's own final check.

A plan is usable when at every sample (times t_k, positions q_k, velocities q̇_k,
accelerations q̈_k):

* all values are finite;
* the tip is on the surface: |C(κₚ(q_k))| ≤ ``surface`` (Eq. 2.4.8);
* q_k is inside the joint limits (Eq. 2.5.5 for all sampled t);
* it is continuous: |q_{k+1} − q_k| ≤ (1 + ``step_margin``) q̇_max (t_{k+1} − t_k) per joint,
  no step beyond what the velocity limits allow in one period;
* q̇ and q̈ are the derivatives of q and q̇ (trapezoidal rule, error O(Δt²)):
  |(q_{k+1} − q_k)/Δt − (q̇_k + q̇_{k+1})/2| ≤ ``velocity`` (1 + ‖q̇‖_∞), and the same for
  (q̇, q̈) with ``acceleration``;
* it starts and ends at the requested configurations and velocities.

:func:`check` raises :class:`UnusablePlanError` naming the first failed check and where.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from wam_planner.kinematics import WamKinematics
from wam_planner.surfaces import Plane, Sphere


class UnusablePlanError(RuntimeError):
    """The sampled trajectory fails a usability check (the message says which, and where)."""


@dataclass(frozen=True)
class Tolerances:
    surface: float = 1e-6  # m
    step_margin: float = 0.01  # of q̇_max Δt
    velocity: float = 1e-3  # rad/s, relative to 1 + max |q̇|
    acceleration: float = 1e-2  # rad/s², relative to 1 + max |q̈|
    boundary: float = 1e-8  # rad and rad/s at the ends


@dataclass(frozen=True)
class Expected:
    """What the request fixes: ends, limits and the velocity limits the plan must respect."""

    start: NDArray
    goal: NDArray
    start_velocity: NDArray
    goal_velocity: NDArray
    lower: NDArray
    upper: NDArray
    velocity_limit: NDArray


def _where(times: NDArray, values: NDArray) -> tuple[int, int, float]:
    """(sample, joint, value) of the largest entry."""
    k, j = np.unravel_index(int(np.argmax(values)), values.shape)
    return int(k), int(j), float(values[k, j])


def _consistency(name: str, times, value, rate, tolerance: float) -> None:
    dt = np.diff(times)[:, None]
    error = np.abs(np.diff(value, axis=0) / dt - 0.5 * (rate[1:] + rate[:-1]))
    bound = tolerance * (1.0 + float(np.max(np.abs(rate))))
    k, j, worst = _where(times, error)
    if worst > bound:
        raise UnusablePlanError(
            f"{name} disagree with the finite differences by {worst:.3g} (> {bound:.3g}) at "
            f"t={times[k]:.4g} s, joint {j + 1}"
        )


def check(
    kinematics: WamKinematics,
    surface: Plane | Sphere | None,
    times: NDArray,
    q: NDArray,
    qd: NDArray,
    qdd: NDArray,
    expected: Expected,
    tolerances: Tolerances = Tolerances(),
) -> None:
    """Raise :class:`UnusablePlanError` unless the samples pass every check above."""
    if not all(np.all(np.isfinite(a)) for a in (times, q, qd, qdd)):
        raise UnusablePlanError("non-finite samples")
    if np.any(np.diff(times) <= 0.0):
        raise UnusablePlanError("sample times not increasing")
    if surface is not None:
        distance = np.abs(surface(kinematics.position(q)).value)
        k = int(np.argmax(distance))
        if distance[k] > tolerances.surface:
            raise UnusablePlanError(
                f"tip {distance[k]:.3g} m off the surface at t={times[k]:.4g} s "
                f"(tolerance {tolerances.surface:.3g} m)"
            )
    excess = np.maximum(expected.lower - q, q - expected.upper)
    k, j, worst = _where(times, excess)
    if worst > 0.0:
        raise UnusablePlanError(
            f"joint {j + 1} outside its limits by {worst:.3g} rad at t={times[k]:.4g} s"
        )
    allowed = (1.0 + tolerances.step_margin) * expected.velocity_limit * np.diff(times)[:, None]
    k, j, worst = _where(times, np.abs(np.diff(q, axis=0)) / allowed)
    if worst > 1.0:
        raise UnusablePlanError(
            f"joint {j + 1} jumps by {abs(q[k + 1, j] - q[k, j]):.3g} rad between "
            f"t={times[k]:.4g} s and t={times[k + 1]:.4g} s (the velocity limit allows "
            f"{allowed[k, j]:.3g} rad)"
        )
    _consistency("velocities", times, q, qd, tolerances.velocity)
    _consistency("accelerations", times, qd, qdd, tolerances.acceleration)
    for name, value, wanted in (
        ("start position", q[0], expected.start),
        ("goal position", q[-1], expected.goal),
        ("start velocity", qd[0], expected.start_velocity),
        ("goal velocity", qd[-1], expected.goal_velocity),
    ):
        error = float(np.max(np.abs(value - wanted)))
        if error > tolerances.boundary:
            raise UnusablePlanError(f"{name} differs from the request's by {error:.3g}")
