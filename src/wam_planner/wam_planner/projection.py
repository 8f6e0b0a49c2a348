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


def nearest_on_surface_batch(
    constraint: SurfaceConstraint,
    q: NDArray,
    lower: NDArray | None = None,
    upper: NDArray | None = None,
    tolerance: float = 1e-10,
) -> tuple[NDArray, NDArray]:
    """The nearest on-surface configurations within [lower, upper] to many q (N, p) at once.

    Newton's method on the optimality conditions of min ½‖x − q‖² s.t. C(x) = 0,
    x − q + λ ∇C(x) = 0 on the free coordinates and C(x) = 0, from x = q, λ = 0 (its first
    step is the minimal-norm Gauss–Newton step onto C = 0), for the whole batch; a coordinate
    that ends outside its bound is fixed at it and that row solved again (an active set, one
    round per coordinate at most). Returns x and a mask of the rows that converged (|C| and
    the stationarity residual ≤ ``tolerance``) to a local minimum (:func:`_local_minimum`,
    bound multipliers of the right sign) no farther than twice the first step from where it
    started; the others need :func:`nearest_on_surface`.
    """
    count, p = q.shape
    lower = np.full(p, -np.inf) if lower is None else lower
    upper = np.full(p, np.inf) if upper is None else upper
    fixed, start = np.zeros((count, p), bool), np.array(q, dtype=float)
    x, lam, done, reach = _kkt_newton(constraint, q, start, fixed, tolerance)
    for _ in range(p):
        outside = (x < lower) | (x > upper)
        again = np.any(outside, axis=1)  # only these rows are solved again
        if not np.any(again):
            break
        fixed |= outside
        start[again] = np.clip(x[again], lower, upper)
        x[again], lam[again], done[again], reach[again] = _kkt_newton(
            constraint, q[again], start[again], fixed[again], tolerance
        )
    outside = (x < lower) | (x > upper)
    gradient = x - q + lam[:, None] * constraint(x).gradient
    wrong_sign = fixed & (((x <= lower) & (gradient < 0.0)) | ((x >= upper) & (gradient > 0.0)))
    done &= ~np.any(outside | wrong_sign, axis=1)
    done &= np.linalg.norm(x - start, axis=1) <= reach + tolerance
    return x, done & _local_minimum(constraint, x, lam, fixed)


def _kkt_newton(constraint, q, start, fixed, tolerance, iterations: int = 20):
    """(x, λ, converged, first step length × 2) of Newton on the conditions above, the
    ``fixed`` coordinates held at their ``start`` values."""
    count, p = q.shape
    x, lam = start.copy(), np.zeros(count)
    first = constraint(x)
    reach = 2.0 * np.abs(first.value) / np.maximum(np.linalg.norm(first.gradient, axis=1), 1e-300)
    done = np.zeros(count, bool)
    for _ in range(iterations):
        d = constraint(x)
        stationarity = np.where(fixed, 0.0, x - q + lam[:, None] * d.gradient)
        done = (np.abs(d.value) <= tolerance) & (np.max(np.abs(stationarity), 1) <= tolerance)
        if np.all(done):
            break
        kkt = np.zeros((count, p + 1, p + 1))
        kkt[:, :p, :p] = np.eye(p) + lam[:, None, None] * d.hessian
        kkt[:, :p, p], kkt[:, p, :p] = d.gradient, d.gradient
        rows, cols = np.nonzero(fixed)
        kkt[rows, cols, :] = 0.0
        kkt[rows, cols, cols] = 1.0  # dxⱼ = 0 for a fixed coordinate
        rhs = -np.hstack([stationarity, d.value[:, None]])
        try:
            step = np.linalg.solve(kkt, rhs[..., None])[..., 0]
        except np.linalg.LinAlgError:
            break
        if not np.all(np.isfinite(step)):
            break
        x, lam = x + step[:, :p], lam + step[:, p]
    return x, lam, done, reach


def _local_minimum(constraint: SurfaceConstraint, x: NDArray, lam: NDArray, fixed) -> NDArray:
    """Whether I + λ∇²C(x) is positive definite on the tangent spaces of C = 0 and the fixed
    coordinates at x, row by row (N,)."""
    d = constraint(x)
    hessian = np.eye(x.shape[1]) + lam[:, None, None] * d.hessian
    result = np.zeros(x.shape[0], bool)
    for k in range(x.shape[0]):
        rows = np.vstack([d.gradient[k], np.eye(x.shape[1])[fixed[k]]])
        tangent = np.linalg.svd(rows)[2][rows.shape[0] :]
        reduced = tangent @ hessian[k] @ tangent.T
        result[k] = reduced.size == 0 or bool(np.all(np.linalg.eigvalsh(reduced) > 0.0))
    return result
