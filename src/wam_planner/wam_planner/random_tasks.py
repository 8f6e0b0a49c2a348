"""Seeded random planning tasks for the WAM: any start and goal on a sphere or a plane.

The robustness benchmark (``benchmarks/bench_planner.py``) and the property tests draw their
tasks here, as a new user would pose them: uniform joint seeds inside the limits moved to the
nearest on-surface configurations (``project_endpoints``), the goal's, as the node projects
it, in the start's piece of the on-surface configurations (elbow branch and shoulder side,
:mod:`wam_planner.components`: a goal in another piece has no continuous solution, and the
planner refuses it, :meth:`Planner.check_pieces`), 4 s, the weights of Example 2.3, joint
limits on, zero end velocities. Kinds:

* ``sphere-near``, ``sphere-far``, ``sphere-across``: the Example 2.3 sphere, the tip on the
  side facing the base, on the far side, or from one to the other;
* ``table``, ``wall``, ``tilted``: a horizontal plane below the shoulder, a vertical plane in
  front of the robot, a plane with a random normal;
* ``limits``: a sphere task whose seeds lie within 0.15 rad of a joint limit, so that the
  bound is active along the path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from wam_planner.components import Piece
from wam_planner.examples import example_2_3
from wam_planner.planner import Planner, PlanRequest
from wam_planner.projection import ProjectionError
from wam_planner.surfaces import Plane, Sphere

KINDS = ("sphere-near", "sphere-far", "sphere-across", "table", "wall", "tilted", "limits")
DURATION = 4.0
PARTITIONS = 64
MIN_TIP_DISTANCE = 0.1  # m between the start and goal tips: a real move
ATTEMPTS = 200  # seeds tried per endpoint


@dataclass(frozen=True)
class Task:
    """One random task: its kind, index and the request (endpoints already on the surface)."""

    kind: str
    index: int
    request: PlanRequest


def _surface(kind: str, rng: np.random.Generator) -> Plane | Sphere:
    if kind.startswith("sphere") or kind == "limits":
        return example_2_3.sphere()
    if kind == "table":
        return Plane([0.0, 0.0, 1.0], rng.uniform(-0.1, 0.3))
    if kind == "wall":
        return Plane([1.0, 0.0, 0.0], rng.uniform(0.45, 0.7))
    normal = rng.normal(size=3)
    normal[0] = abs(normal[0]) + 0.5  # facing the robot, so that it can reach the plane
    normal /= np.linalg.norm(normal)
    return Plane(normal, rng.uniform(0.3, 0.6) * normal[0])


def _side(surface: Plane | Sphere, tip: NDArray) -> str:
    """ "near" if the tip is on the sphere's half facing the base, else "far"."""
    center = surface.center
    return "near" if (tip - center) @ center < 0.0 else "far"


def _seed(planner: Planner, rng: np.random.Generator, near_limit: bool) -> NDArray:
    lower, upper = planner.model.lower, planner.model.upper
    if not near_limit:
        return rng.uniform(lower + 0.05 * (upper - lower), upper - 0.05 * (upper - lower))
    q = rng.uniform(lower + 0.2 * (upper - lower), upper - 0.2 * (upper - lower))
    j = rng.integers(q.size)
    q[j] = upper[j] - rng.uniform(0.02, 0.15) if rng.random() < 0.5 else lower[j] + 0.15
    return q


def _endpoint(
    planner, surface, rng, side: str | None, near_limit: bool, of: Piece | None = None
) -> NDArray | None:
    for _ in range(ATTEMPTS):
        try:
            q = planner.project(_seed(planner, rng, near_limit), surface, of=of)
        except ProjectionError:
            continue
        tip = planner.kinematics.position(q[None])[0]
        if side is None or _side(surface, tip) == side:
            return q
    return None


def random_task(planner: Planner, kind: str, index: int, seed: int) -> Task | None:
    """Task ``index`` of ``kind`` from ``seed`` (``None`` if no reachable endpoints were drawn)."""
    rng = np.random.default_rng([seed, KINDS.index(kind), index])
    surface = _surface(kind, rng)
    sides = {"sphere-near": ("near", "near"), "sphere-far": ("far", "far")}
    sides["sphere-across"] = ("near", "far")
    first, second = sides.get(kind, (None, None))
    near_limit = kind == "limits"
    start = _endpoint(planner, surface, rng, first, near_limit)
    if start is None:
        return None
    of = planner.piece(start, surface)
    for _ in range(10):
        goal = _endpoint(planner, surface, rng, second, near_limit, of)
        if goal is None:
            return None
        tips = planner.kinematics.position(np.vstack([start, goal]))
        if np.linalg.norm(tips[1] - tips[0]) >= MIN_TIP_DISTANCE:
            zero = np.zeros(planner.model.nq)
            request = PlanRequest(
                start, goal, zero, zero, DURATION, surface, example_2_3.WEIGHTS, True, PARTITIONS
            )
            return Task(kind, index, request)
    return None


def random_tasks(planner: Planner, per_kind: int, seed: int = 0) -> list[Task]:
    """``per_kind`` tasks of every kind (fewer where endpoints could not be drawn)."""
    tasks = [random_task(planner, kind, i, seed) for kind in KINDS for i in range(per_kind)]
    return [task for task in tasks if task is not None]
