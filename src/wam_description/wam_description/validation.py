"""Checks of external numbers (request fields, message fields, parameters).

Each check returns the value in the form the mathematics wants, or raises
:class:`~wam_description.rejections.InputError` with a message that names the field, so that
every node words its rejections the same way.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from wam_description.rejections import InputError


def finite_vector(name: str, values: Sequence[float], size: int | None = None) -> NDArray:
    """``values`` as a float array: ``size`` entries (if given), every one finite."""
    array = np.asarray(values, dtype=float)
    if array.ndim != 1:
        raise InputError(f"{name}: expected a list of numbers, got shape {array.shape}")
    if size is not None and array.size != size:
        raise InputError(f"{name}: {array.size} values, expected {size}")
    bad = np.flatnonzero(~np.isfinite(array))
    if bad.size:
        raise InputError(f"{name}[{bad[0]}]: not a finite number ({array[bad[0]]})")
    return array


def positive(name: str, value: float) -> float:
    """``value`` if it is a finite number > 0."""
    if not (math.isfinite(value) and value > 0.0):
        raise InputError(f"{name}: must be a finite number > 0, got {value}")
    return float(value)


def non_negative(name: str, value: float) -> float:
    """``value`` if it is a finite number ≥ 0."""
    if not (math.isfinite(value) and value >= 0.0):
        raise InputError(f"{name}: must be a finite number >= 0, got {value}")
    return float(value)
