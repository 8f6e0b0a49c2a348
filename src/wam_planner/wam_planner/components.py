"""Which on-surface configurations of the WAM one continuous trajectory can join.

With the tip on a surface, the configurations with C(κₚ(q)) = 0 inside the joint limits
(Eqs. 2.5.5, 2.5.6: one equation in four joints) form a 3-D set that falls apart into
pieces that no continuous trajectory joins (Eq. 2.4.9 for all t), while the knots of P2.6
can jump between them: its cost sees nothing between two knots (Eqs. 2.3.24, 2.3.25). Two
invariants of a piece are kept here:

* the elbow branch: the shoulder–tip distance depends on the last joint only
  (:attr:`WamKinematics.stretched_elbow`), so on the surface it crosses the stretched (q*)
  or folded (q* + π) elbow only where J loses rank, the tip on the reach boundary, which
  A2.3's on-surface tip path (step 2) meets only by chance;
* the shoulder side: at q₂ = 0 joint 2 puts the upper arm on joint 1's axis, and the tip
  depends on q₁ + q₃ and the elbow only. Where no such configuration on the branch puts the
  tip on the surface (:func:`pole_on_surface`, certified), q₂ keeps its sign as long as the
  limits keep it from reaching ±π (|q₂| ≤ 2 on the WAM).

:func:`piece_limits` turns both into joint bounds around a reference configuration, which
P2.6 imposes as inequalities (Eq. 2.4.7) and the projection onto the surface respects.

Within a piece the joint limits can still cut the on-surface set apart: a trajectory moves
each joint continuously from its start to its goal value, so where some value c between them
admits no on-surface configuration of the piece (:func:`unreachable_value`), no trajectory
exists (e.g. joint 1 from one limit to the other with the arm reaching over its head: the
long way round points the arm away from the surface).

Both tests are decided by :func:`has_zero`: C(κₚ(q)) is continuous on a box of joint values,
so it vanishes in the box iff it takes a value ≤ 0 and one ≥ 0 there (intermediate values on
the segment between them), and on a sub-box with centre c and half-widths r it differs from
C(c) by at most Σⱼ Lⱼ rⱼ (C is 1-Lipschitz in p for the plane and the sphere, and
‖∂p/∂qⱼ‖ ≤ Lⱼ, :attr:`WamKinematics.axis_reach`). Bisecting the boxes that may hold the
missing sign either finds it (a zero exists) or discards them all (none exists): both answers
are certified; an undecided search (a surface tangent to the set) answers ``None``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from wam_planner.kinematics import WamKinematics
from wam_planner.surfaces import Plane, Sphere

SHOULDER = 1  # index of joint 2
POLE_ANSWERS = 256  # answers of pole_on_surface kept


class Piece(NamedTuple):
    """The piece of a configuration: elbow branch (±1) and shoulder side (±1, 0 if q₂ may
    change sign on the surface)."""

    branch: float
    side: float


def branch_interval(kinematics: WamKinematics, branch: float, near: float) -> tuple[float, float]:
    """The open interval of the last joint on elbow branch ``branch`` (q* + (0, π) for +1,
    q* − (0, π) for −1), the one (mod 2π) nearest the angle ``near``."""
    centre = kinematics.stretched_elbow + branch * 0.5 * np.pi
    centre += 2.0 * np.pi * np.round((near - centre) / (2.0 * np.pi))
    return centre - 0.5 * np.pi, centre + 0.5 * np.pi


def _surface_key(surface: Plane | Sphere) -> tuple:
    if isinstance(surface, Sphere):
        return ("sphere", *surface.center.tolist(), surface.radius)
    return ("plane", *surface.normal.tolist(), surface.offset)


def pole_on_surface(
    kinematics: WamKinematics,
    surface: Plane | Sphere,
    elbow: tuple[float, float],
) -> bool:
    """Does a configuration with q₂ = 0 and the last joint in ``elbow`` put the tip on the
    surface? (:func:`has_zero` on q₁ ∈ [−π, π], q₂ = q₃ = 0: the tip depends on q₁ + q₃ only;
    an undecided search answers True, which lets q₂ change sign. The answers are kept per
    model, surface and interval.)"""
    key = (id(kinematics.model), _surface_key(surface), *elbow)
    if key not in _POLE_ANSWERS:
        if len(_POLE_ANSWERS) >= POLE_ANSWERS:
            _POLE_ANSWERS.clear()
        lower, upper = np.zeros(kinematics.nq), np.zeros(kinematics.nq)
        lower[0], upper[0] = -np.pi, np.pi
        lower[-1], upper[-1] = elbow
        _POLE_ANSWERS[key] = has_zero(kinematics, surface, lower, upper) is not False
    return _POLE_ANSWERS[key]


_POLE_ANSWERS: dict[tuple, bool] = {}
MAX_BOXES = 1 << 15  # boxes one round of has_zero may hold
MAX_ROUNDS = 60  # bisection rounds of has_zero


def has_zero(
    kinematics: WamKinematics,
    surface: Plane | Sphere,
    lower: NDArray,
    upper: NDArray,
    max_boxes: int = MAX_BOXES,
) -> bool | None:
    """Whether C(κₚ(q)) = 0 for some q in the box [lower, upper] (equal bounds fix a joint):
    True or False certified (module doc), ``None`` if undecided within ``max_boxes`` boxes
    per round and :data:`MAX_ROUNDS` rounds."""
    reach = kinematics.axis_reach
    centre = (0.5 * (np.asarray(lower, float) + upper))[None]
    half = (0.5 * (np.asarray(upper, float) - lower))[None]
    negative = positive = False
    for _ in range(MAX_ROUNDS):
        value = surface(kinematics.position(centre)).value
        negative |= bool(np.any(value <= 0.0))
        positive |= bool(np.any(value >= 0.0))
        if negative and positive:
            return True
        spread = half @ reach  # |C(q) − C(centre)| ≤ spread on the box
        keep = value - spread <= 0.0 if positive else value + spread >= 0.0
        if not np.any(keep):
            return False
        centre, half = centre[keep], half[keep]
        if 2 * centre.shape[0] > max_boxes:
            return None
        rows, j = np.arange(centre.shape[0]), np.argmax(half * reach, axis=1)
        half[rows, j] *= 0.5
        step = np.zeros_like(centre)
        step[rows, j] = half[rows, j]
        centre, half = np.vstack([centre - step, centre + step]), np.vstack([half, half])
    return None


def unreachable_value(
    kinematics: WamKinematics,
    surface: Plane | Sphere,
    of: Piece,
    start: NDArray,
    goal: NDArray,
    lower: NDArray,
    upper: NDArray,
    candidates: int = 8,
    samples: int = 128,
) -> tuple[int, float] | None:
    """(j, c): a value c strictly between start[j] and goal[j] at which no configuration of
    piece ``of`` within [lower, upper] puts the tip on the surface (certified by
    :func:`has_zero`), or ``None`` if none was found among ``candidates`` values per joint.

    Seeded samples of each candidate's slice that take both signs show it is reached (most
    candidates of a feasible task); the others are decided by :func:`has_zero`, those whose
    samples stay farthest from the surface first.
    """
    lower, upper = piece_limits(kinematics, of, float(start[-1]), lower, upper, 0.0)
    box = lower + np.random.default_rng(0).random((samples, kinematics.nq)) * (upper - lower)
    for j in range(kinematics.nq):
        a, b = sorted((float(start[j]), float(goal[j])))
        if b - a <= 1e-9:
            continue
        values = np.linspace(a, b, candidates + 2)[1:-1]
        q = np.repeat(box[None], values.size, axis=0)
        q[:, :, j] = values[:, None]
        c = surface(kinematics.position(q.reshape(-1, kinematics.nq))).value
        c = c.reshape(values.size, samples)
        one_sign = (np.min(c, axis=1) > 0.0) | (np.max(c, axis=1) < 0.0)
        for k in np.argsort(-np.min(np.abs(c), axis=1)):
            if not one_sign[k]:
                continue
            box_lower, box_upper = lower.copy(), upper.copy()
            box_lower[j] = box_upper[j] = values[k]
            if has_zero(kinematics, surface, box_lower, box_upper) is False:
                return j, float(values[k])
    return None


def piece(
    kinematics: WamKinematics,
    surface: Plane | Sphere,
    q: NDArray,
    lower: NDArray,
    upper: NDArray,
) -> Piece:
    """The piece of configuration q (inside ``lower``, ``upper``) on ``surface``."""
    branch = float(kinematics.elbow_branch(q[None])[0]) or 1.0
    low, high = branch_interval(kinematics, branch, float(q[-1]))
    elbow = (max(low, lower[-1]), min(high, upper[-1]))
    turns = lower[SHOULDER] <= -np.pi or upper[SHOULDER] >= np.pi
    free = turns or pole_on_surface(kinematics, surface, elbow)
    return Piece(branch, 0.0 if free else float(np.sign(q[SHOULDER])))


def piece_limits(
    kinematics: WamKinematics,
    of: Piece,
    near: float,
    lower: NDArray,
    upper: NDArray,
    margin: float,
) -> tuple[NDArray, NDArray]:
    """``lower``, ``upper`` narrowed to piece ``of`` less ``margin`` (the last joint inside
    the branch interval nearest ``near``, q₂ on its side of 0)."""
    lower, upper = np.array(lower, float), np.array(upper, float)
    low, high = branch_interval(kinematics, of.branch, near)
    lower[-1], upper[-1] = max(lower[-1], low + margin), min(upper[-1], high - margin)
    if of.side > 0.0:
        lower[SHOULDER] = max(lower[SHOULDER], margin)
    elif of.side < 0.0:
        upper[SHOULDER] = min(upper[SHOULDER], -margin)
    return lower, upper


def room(kinematics: WamKinematics, of: Piece, q: NDArray) -> float:
    """How far (rad) configuration q is inside piece ``of``'s interval and side (< 0 outside)."""
    low, high = branch_interval(kinematics, of.branch, float(q[-1]))
    inside = min(q[-1] - low, high - q[-1])
    return float(min(inside, of.side * q[SHOULDER])) if of.side else float(inside)
