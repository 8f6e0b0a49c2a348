"""The configuration on the surface nearest to a given one (users rarely know one exactly).

min ½‖q − q_given‖² subject to C(κₚ(q)) = 0 and the joint limits, by SLSQP with the exact
constraint gradient of :class:`~wam_planner.wam_costs.SurfaceConstraint`.
"""

from __future__ import annotations

import numpy as np
import scipy.optimize
from numpy.typing import NDArray

from wam_planner.wam_costs import SurfaceConstraint


class ProjectionError(ValueError):
    """No configuration on the surface was found near the given one."""


def nearest_on_surface(
    constraint: SurfaceConstraint,
    q: NDArray,
    lower: NDArray,
    upper: NDArray,
    tolerance: float = 1e-10,
    start: NDArray | None = None,
) -> NDArray:
    """The joint configuration within [lower, upper] closest to ``q`` with |C| ≤ tolerance.

    The search starts at ``start`` (default: q clipped to the limits).
    """
    q = np.asarray(q, dtype=float)

    def value(x: NDArray) -> float:
        return float(constraint(x[None]).value[0])

    def gradient(x: NDArray) -> NDArray:
        return constraint(x[None]).gradient[0]

    result = scipy.optimize.minimize(
        lambda x: (0.5 * float((x - q) @ (x - q)), x - q),
        np.clip(q if start is None else start, lower, upper),
        jac=True,
        method="SLSQP",
        bounds=list(zip(lower, upper, strict=True)),
        constraints=[{"type": "eq", "fun": value, "jac": gradient}],
        options={"ftol": 1e-14, "maxiter": 200},
    )
    violation = abs(value(result.x))
    if violation > tolerance:
        raise ProjectionError(
            f"no on-surface configuration found near {np.round(q, 4).tolist()}: "
            f"closest surface distance {violation:.3g} m ({result.message})"
        )
    return result.x
