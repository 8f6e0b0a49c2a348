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
  tip on the surface (tested on a grid, :func:`pole_on_surface`), q₂ keeps its sign as long
  as the limits keep it from reaching ±π (|q₂| ≤ 2 on the WAM).

:func:`piece_limits` turns both into joint bounds around a reference configuration, which
P2.6 imposes as inequalities (Eq. 2.4.7) and the projection onto the surface respects.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from wam_planner.kinematics import WamKinematics
from wam_planner.surfaces import Plane, Sphere
from wam_planner.wam_costs import SurfaceConstraint

POLE_GRID = (360, 120)  # samples of q₁ + q₃ over 2π and of the elbow over its branch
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
    surface? (C changes sign on a grid of q₁ + q₃ and the elbow angle, q₂ = q₃ = 0; the
    answers are kept per model, surface and interval.)"""
    key = (id(kinematics.model), _surface_key(surface), *elbow)
    if key not in _POLE_ANSWERS:
        if len(_POLE_ANSWERS) >= POLE_ANSWERS:
            _POLE_ANSWERS.clear()
        _POLE_ANSWERS[key] = _pole_on_surface(kinematics, surface, elbow)
    return _POLE_ANSWERS[key]


_POLE_ANSWERS: dict[tuple, bool] = {}


def _pole_on_surface(kinematics, surface, elbow) -> bool:
    turn, bend = np.meshgrid(
        np.linspace(-np.pi, np.pi, POLE_GRID[0], endpoint=False),
        np.linspace(elbow[0], elbow[1], POLE_GRID[1]),
    )
    q = np.zeros((turn.size, kinematics.nq))
    q[:, 0], q[:, -1] = turn.ravel(), bend.ravel()
    value = SurfaceConstraint(kinematics, surface)(q).value
    return bool(np.min(value) <= 0.0 <= np.max(value))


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
