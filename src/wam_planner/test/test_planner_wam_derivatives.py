"""The robot layer's exact derivatives (kinematics to order 3, Eq. 2.5.8 terms, surfaces)."""

from __future__ import annotations

import numpy as np
import pytest

from wam_description.model import shared_model
from wam_planner.kinematics import WamKinematics
from wam_planner.surfaces import Plane, Sphere
from wam_planner.wam_costs import EndEffectorSpeed, NormalAlignment, SurfaceConstraint

STEP = 1e-6


@pytest.fixture(scope="module")
def kinematics() -> WamKinematics:
    return WamKinematics(shared_model("pawn"))


def _central(f, x: np.ndarray) -> np.ndarray:
    return np.stack([(f(x + STEP * e) - f(x - STEP * e)) / (2 * STEP) for e in np.eye(x.size)], -1)


def test_kinematic_derivatives_match_finite_differences(kinematics: WamKinematics) -> None:
    q = np.random.default_rng(0).uniform(-1.0, 1.0, 4)
    kin = kinematics.evaluate(q[None], third_order=True)
    np.testing.assert_allclose(
        kin.jacobian[0], shared_model("pawn").frame_jacobian(q)[:3], atol=1e-12
    )
    for value, derivative in (
        ("position", "jacobian"),
        ("jacobian", "hessian"),
        ("hessian", "third"),
        ("axis", "axis_jacobian"),
        ("axis_jacobian", "axis_hessian"),
    ):
        fd = _central(lambda x, v=value: getattr(kinematics.evaluate(x[None]), v)[0], q)
        np.testing.assert_allclose(getattr(kin, derivative)[0], fd, atol=1e-8)


SURFACES = [Sphere([0.6, 0.0, 0.0], 0.3), Plane([0.0, 0.6, 0.8], 0.1)]


@pytest.mark.parametrize("surface", SURFACES, ids=["sphere", "plane"])
def test_cost_terms_and_constraint_match_finite_differences(
    kinematics: WamKinematics, surface
) -> None:
    rng = np.random.default_rng(1)
    w = np.hstack([rng.uniform(-1.0, 1.0, 4), rng.normal(size=4)])
    for term in (EndEffectorSpeed(kinematics, 0.5), NormalAlignment(kinematics, surface, 1.0)):
        d = term(np.zeros(1), w[None, :4], w[None, 4:])

        def at(x, term=term):
            return term(np.zeros(1), x[None, :4], x[None, 4:])

        np.testing.assert_allclose(d.gradient[0], _central(lambda x: at(x).value, w)[0], atol=1e-8)
        np.testing.assert_allclose(
            d.hessian[0], _central(lambda x: at(x).gradient[0], w), atol=1e-8
        )
    constraint = SurfaceConstraint(kinematics, surface)
    q = w[:4]
    d = constraint(q[None])
    np.testing.assert_allclose(
        d.gradient[0], _central(lambda x: constraint(x[None]).value, q)[0], atol=1e-8
    )
    np.testing.assert_allclose(
        d.hessian[0], _central(lambda x: constraint(x[None]).gradient[0], q), atol=1e-8
    )
