"""Inequality constraints C′(y) < 0 on single coordinates: joint position limits (Eq. 2.5.5)."""

from __future__ import annotations

import functools

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wam_planner.problem import Constraint, Derivatives


class CoordinateBound:
    """C′(y) = s (y_j − b): y_j < b for s = +1 (upper bound), y_j > b for s = −1 (lower)."""

    def __init__(self, index: int, bound: float, sign: float) -> None:
        self.index, self.bound, self.sign = int(index), float(bound), float(sign)

    def __call__(self, y: NDArray) -> Derivatives:
        count, p = y.shape
        gradient = np.zeros((count, p))
        gradient[:, self.index] = self.sign
        value = self.sign * (y[:, self.index] - self.bound)
        return Derivatives(value, gradient, np.zeros((count, p, p)))


def stacked_bounds(bounds: list[CoordinateBound], y: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """Values (N, m), gradients (N, m, p) and Hessians (zero) of m bounds at once.

    The gradients and Hessians do not depend on y: they are read-only broadcast views (of
    arrays built once per set of bounds).
    """
    count, p = y.shape
    index, sign, bound, gradient, hessian = _stacked(
        tuple((b.index, b.sign, b.bound) for b in bounds), p
    )
    return (
        sign * (y[:, index] - bound),
        np.broadcast_to(gradient, (count, *gradient.shape)),
        np.broadcast_to(hessian, (count, *hessian.shape)),
    )


@functools.lru_cache(maxsize=64)
def _stacked(bounds: tuple[tuple[int, float, float], ...], p: int):
    """Index, sign, bound (m,), gradients (m, p) and Hessians (m, p, p) of the bounds."""
    index = np.array([b[0] for b in bounds], dtype=int)
    sign = np.array([b[1] for b in bounds])
    bound = np.array([b[2] for b in bounds])
    gradient = np.zeros((len(bounds), p))
    gradient[np.arange(len(bounds)), index] = sign
    return index, sign, bound, gradient, np.zeros((len(bounds), p, p))


def box_bounds(lower: ArrayLike, upper: ArrayLike) -> list[Constraint]:
    """lower < y < upper as 2p inequality constraints (finite bounds only)."""
    constraints: list[Constraint] = []
    for j, (lo, hi) in enumerate(
        zip(np.asarray(lower, float), np.asarray(upper, float), strict=True)
    ):
        if np.isfinite(lo):
            constraints.append(CoordinateBound(j, lo, -1.0))
        if np.isfinite(hi):
            constraints.append(CoordinateBound(j, hi, 1.0))
    return constraints
