"""The 1 kHz path's cross products against numpy's."""

import numpy as np

from wam_description.geometry import cross, cross_rows


def test_cross_products_are_numpys():
    rng = np.random.default_rng(7)
    for _ in range(100):
        a, b = rng.normal(size=(2, 5, 3)) * 10.0 ** rng.integers(-3, 4)
        np.testing.assert_allclose(cross_rows(a, b), np.cross(a, b), rtol=1e-14, atol=1e-300)
        np.testing.assert_allclose(cross(a[0].tolist(), b[0].tolist()), np.cross(a[0], b[0]))
