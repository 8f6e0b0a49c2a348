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

from wam_description.names import JOINT_NAMES
from wam_description.rejections import InputError


def finite_vector(name: str, values: Sequence[float], size: int | None = None) -> NDArray:
    """``values`` as a float array: ``size`` entries (if given), every one finite."""
    array = np.asarray(values, dtype=float)
    if array.ndim != 1:
        raise InputError(f"{name}: expected a list of numbers, got shape {array.shape}")
    if size is not None and array.size != size:
        raise InputError(f"{name}: {array.size} values, expected {size}")
    if math.isfinite(sum(array.tolist())):  # the 1 kHz loop's case, in a microsecond
        return array
    bad = np.flatnonzero(~np.isfinite(array))  # a NaN or ±inf, or only an overflowing sum
    if bad.size:
        raise InputError(f"{name}[{bad[0]}]: not a finite number ({array[bad[0]]})")
    return array


def joint_vector(field: str, joint_names: Sequence[str], values: Sequence[float]) -> NDArray:
    """A ``sensor_msgs/JointState`` field (``field`` names it, e.g. ``joint_states.position``)
    as one finite value per WAM joint; ``joint_names`` (the message's ``name``) must be
    :data:`~wam_description.names.JOINT_NAMES` or empty (then that order is meant)."""
    if joint_names and tuple(joint_names) != JOINT_NAMES:
        raise InputError(f"{field}: joint names {list(joint_names)}, expected {list(JOINT_NAMES)}")
    return finite_vector(field, values, len(JOINT_NAMES))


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
