"""Cross products for the 1 kHz path, where numpy's per-call cost exceeds the arithmetic
(``numpy.cross`` takes ~10–35 µs on 3-vectors here; these take ~1 µs)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

_NEXT, _PREVIOUS = [1, 2, 0], [2, 0, 1]


def cross(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float]:
    """``a × b`` of two 3-vectors given as Python floats (e.g. ``array.tolist()``)."""
    (ax, ay, az), (bx, by, bz) = a, b
    return (ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx)


def cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise ``aᵢ × bᵢ`` of two m×3 arrays."""
    return a[:, _NEXT] * b[:, _PREVIOUS] - a[:, _PREVIOUS] * b[:, _NEXT]
