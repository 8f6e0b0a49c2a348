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
    tolerance: float = 1e-10,
    iterations: int = 20,
) -> tuple[NDArray, NDArray]:
    """The nearest on-surface configurations to many q (N, p) at once, without limits.

    Newton's method on the optimality conditions of min ½‖x − q‖² s.t. C(x) = 0,
    x − q + λ ∇C(x) = 0 and C(x) = 0, from x = q, λ = 0 (its first step is the minimal-norm
    Gauss–Newton step onto C = 0), for the whole batch. Returns x and a mask of the rows that
    converged (|C| and the stationarity residual ≤ ``tolerance``) to a local minimum (I + λ∇²C
    positive definite on the tangent space) no farther than twice the first step; the others
    need :func:`nearest_on_surface`.
    """
    x, lam = np.array(q, dtype=float), np.zeros(q.shape[0])
    p = q.shape[1]
    done = np.zeros(q.shape[0], bool)
    first = constraint(x)
    reach = 2.0 * np.abs(first.value) / np.maximum(np.linalg.norm(first.gradient, axis=1), 1e-300)
    for _ in range(iterations):
        d = constraint(x)
        stationarity = x - q + lam[:, None] * d.gradient
        done = (np.abs(d.value) <= tolerance) & (np.max(np.abs(stationarity), 1) <= tolerance)
        if np.all(done):
            break
        kkt = np.zeros((q.shape[0], p + 1, p + 1))
        kkt[:, :p, :p] = np.eye(p) + lam[:, None, None] * d.hessian
        kkt[:, :p, p], kkt[:, p, :p] = d.gradient, d.gradient
        rhs = -np.hstack([stationarity, d.value[:, None]])
        try:
            step = np.linalg.solve(kkt, rhs[..., None])[..., 0]
        except np.linalg.LinAlgError:
            break
        x, lam = x + step[:, :p], lam + step[:, p]
        if not np.all(np.isfinite(x)):
            break
    finite = np.all(np.isfinite(x), axis=1)
    x = np.where(finite[:, None], x, q)
    done &= finite & (np.linalg.norm(x - q, axis=1) <= reach + tolerance)
    return x, done & _local_minimum(constraint, x, lam)


def _local_minimum(constraint: SurfaceConstraint, x: NDArray, lam: NDArray) -> NDArray:
    """Whether I + λ∇²C(x) is positive definite on the tangent spaces of C at x (N,)."""
    d = constraint(x)
    tangent = np.linalg.svd(d.gradient[:, None, :])[2][:, 1:, :]  # (N, p − 1, p)
    hessian = np.eye(x.shape[1]) + lam[:, None, None] * d.hessian
    reduced = tangent @ hessian @ np.swapaxes(tangent, 1, 2)
    return np.all(np.linalg.eigvalsh(reduced) > 0.0, axis=1)
