"""Shared input checks name the field and the problem."""

import math

import numpy as np
import pytest

from wam_description.names import JOINT_NAMES
from wam_description.rejections import InputError
from wam_description.validation import finite_vector, joint_vector, non_negative, positive


def test_finite_vector_accepts_and_converts():
    assert np.array_equal(finite_vector("q", [1, 2.5], 2), [1.0, 2.5])
    huge = [1.7e308, 1.7e308, 1e308]  # their sum overflows to inf
    assert np.array_equal(finite_vector("q", huge), huge)
    assert finite_vector("q", []).size == 0


def test_finite_vector_finds_every_non_finite_on_random_vectors():
    rng = np.random.default_rng(5)
    for _ in range(500):
        values = rng.choice([0.0, 1.0, -2.5, 1e308, -1e308, math.nan, math.inf, -math.inf],
                            rng.integers(1, 8))  # fmt: skip
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            with pytest.raises(InputError, match=rf"q\[{bad[0]}\]"):
                finite_vector("q", values)
        else:
            assert np.array_equal(finite_vector("q", values), values)


@pytest.mark.parametrize(
    ("values", "size", "message"),
    [
        ([1.0, math.nan], 2, r"q\[1\]: not a finite number \(nan\)"),
        ([1.0, math.inf, 2.0], None, r"q\[1\]: not a finite number \(inf\)"),
        ([1.0], 4, "q: 1 values, expected 4"),
        ([[1.0, 2.0]], None, "q: expected a list of numbers"),
    ],
)
def test_finite_vector_rejects_by_name(values, size, message):
    with pytest.raises(InputError, match=message):
        finite_vector("q", values, size)


def test_scalar_checks():
    assert positive("T", 2) == 2.0
    assert non_negative("w", 0.0) == 0.0
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(InputError, match="T: must be a finite number > 0"):
            positive("T", bad)
    with pytest.raises(InputError, match="w: must be a finite number >= 0"):
        non_negative("w", -1e-9)


def test_joint_vector_takes_the_wam_joints_in_order_or_unnamed():
    names = JOINT_NAMES
    np.testing.assert_array_equal(joint_vector("js.position", names, [1, 2, 3, 4]), [1, 2, 3, 4])
    np.testing.assert_array_equal(joint_vector("js.position", [], [1, 2, 3, 4]), [1, 2, 3, 4])
    with pytest.raises(InputError, match=r"js.position: joint names \[.*\], expected"):
        joint_vector("js.position", names[::-1], [1, 2, 3, 4])
    with pytest.raises(InputError, match=r"js\.velocity: 3 values, expected 4"):
        joint_vector("js.velocity", names, [1, 2, 3])
    with pytest.raises(InputError, match=r"js.velocity\[2\]: not a finite number"):
        joint_vector("js.velocity", (), [1, 2, float("nan"), 4])
