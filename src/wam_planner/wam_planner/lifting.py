"""A tip path p(t) lifted to joint space on one branch of the WAM's self-motion.

The 4-DOF WAM reaching a 3-D point has a one-dimensional self-motion (the null space of
J = ∂κₚ/∂q, the linear rows of the Jacobian of Eq. 2.4.11), so κₚ(q) = p(t) alone does not
fix q(t). The redundancy is resolved explicitly, relative to a reference joint path q_ref(t)
(in A2.3 the spline q_org through the knots, step 1) and a smooth reference self-motion
direction ν(t) (in A2.3 the spline through the unit null vectors of J at the knots): q(t)
solves the square system

    F(q; t) = [κₚ(q) − p(t);  ν(t)ᵀ(q − q_ref(t))] = 0,

i.e. q(t) is where the self-motion curve of p(t) crosses the hyperplane through q_ref(t)
normal to ν(t). At a knot q_ref = q_k lies on the curve, so q(t_k) = q_k exactly; since
ν(t) is close to the self-motion direction, the crossing is transversal and ∂F/∂q =
[J; νᵀ] well conditioned wherever J has full rank. (The closest point to q_ref, the
minimum-norm choice of Eq. 2.4.10, bifurcates where q_ref cuts across the curve between
knots; the hyperplane crossing does not.) It is computed by

* **continuation along t**: each point is corrected from the prediction of the previous one
  (q + Δt q̇), with the step Δt halved when the corrector fails or moves farther than
  ``max_correction`` from the prediction, so consecutive points stay on one branch;
* **damped least squares** (Nakamura & Hanafusa 1986): the Newton step solves
  (GᵀG + εI) dq = −GᵀF, G = [J; νᵀ], ε = max(0, σ₀² − σ_min(G)²): pure Newton away from
  singular configurations, bounded near them;
* **derivatives of the returned path** by the implicit-function theorem on F:

      G q̇ = [ṗ;  νᵀq̇_ref − ν̇ᵀ(q − q_ref)],
      G q̈ = [p̈ − ∇²κₚ[q̇, q̇];  νᵀq̈_ref − 2ν̇ᵀ(q̇ − q̇_ref) − ν̈ᵀ(q − q_ref)],

  so q̇ and q̈ are the time derivatives of q(t) itself (J q̇ = ṗ and J q̈ + ∇²κₚ[q̇, q̇] = p̈
  hold exactly).

A whole sample grid is lifted in two passes: the sequential continuation on a coarse grid
(:func:`continuation`), then all samples at once (vectorised) from the cubic Hermite
prediction of the coarse points (:func:`correct`), continuation again for the few samples
where that prediction is poor.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicHermiteSpline, CubicSpline

from wam_planner.kinematics import WamKinematics

# t (N,) ↦ value, first and second time derivative, each (N, d)
Path = Callable[[NDArray], tuple[NDArray, NDArray, NDArray]]


class LiftError(RuntimeError):
    """The path could not be lifted (singular configuration, corrector failure, branch)."""


@dataclass(frozen=True)
class LiftSettings:
    tolerance: float = 1e-10  # m, ‖κₚ(q) − p‖, and rad, |νᵀ(q − q_ref)|, at every point
    max_iterations: int = 12  # corrector iterations per point
    singular_value: float = 0.02  # σ₀ below which the corrector is damped
    max_step: float = 0.02  # s, largest continuation step
    min_step: float = 1e-7  # s
    max_correction: float = 0.02  # rad, largest corrector move from the prediction
    fine_correction: float = 1e-3  # rad, same for the samples from the coarse prediction
    max_steps: int = 5  # continuation steps allowed per requested time (refused ones count)


class LiftedPath(NamedTuple):
    """q (N, nq), q̇, q̈ at the times t."""

    times: NDArray
    positions: NDArray
    velocities: NDArray
    accelerations: NDArray


def null_directions(kinematics: WamKinematics, q: NDArray) -> NDArray:
    """Unit null vectors of J at configurations q (N, nq), signs aligned along the sequence."""
    _, jac, _, _ = kinematics.first_order(q)
    null = np.linalg.svd(jac)[2][:, -1, :]
    signs = np.sign(np.einsum("kq,kq->k", null[1:], null[:-1]))
    null[1:] *= np.cumprod(np.where(signs == 0.0, 1.0, signs))[:, None]
    return null


def direction_path(times: NDArray, directions: NDArray) -> Path:
    """ν(t): the natural cubic spline through ``directions`` at ``times``."""
    spline = CubicSpline(times, directions, bc_type="natural")
    return lambda t: (spline(t), spline(t, 1), spline(t, 2))


def _gap(kinematics, q, p, q_ref, nu):
    """(J, F) at q: the corrector needs the first-order kinematics only."""
    position, jacobian, _, _ = kinematics.first_order(q)
    residual = np.hstack([position - p, np.einsum("kq,kq->k", nu, q - q_ref)[:, None]])
    return jacobian, residual


def _matrix(jacobian: NDArray, nu: NDArray) -> NDArray:
    return np.concatenate([jacobian, nu[:, None, :]], axis=1)


def _solve(m: NDArray, rhs: NDArray, batch: bool = False) -> NDArray:
    """m x = rhs per row; raises :class:`LiftError` on a singular or non-finite row, unless
    ``batch`` (then such rows are NaN, for the caller to treat row by row)."""
    try:
        x = np.linalg.solve(m, rhs[..., None])[..., 0]
    except np.linalg.LinAlgError:
        if not batch:
            raise LiftError("singular Jacobian (a singular configuration on the path)") from None
        x = np.array([_row(a, b) for a, b in zip(m, rhs, strict=True)])
    if not batch and not np.all(np.isfinite(x)):
        raise LiftError("non-finite correction (a singular configuration on the path)")
    return x


def _row(m: NDArray, rhs: NDArray) -> NDArray:
    try:
        return np.linalg.solve(m, rhs)
    except np.linalg.LinAlgError:
        return np.full(rhs.shape, np.nan)


def newton_correct(
    kinematics: WamKinematics,
    q: NDArray,
    p: NDArray,
    q_ref: NDArray,
    nu: NDArray,
    settings: LiftSettings,
) -> tuple[NDArray, bool]:
    """Damped Newton on F(q) = 0 for a batch; returns (q, all converged)."""
    for _ in range(settings.max_iterations + 1):
        jacobian, residual = _gap(kinematics, q, p, q_ref, nu)
        if np.max(np.abs(residual)) <= settings.tolerance:
            return q, True
        g = _matrix(jacobian, nu)
        sigma = np.linalg.svd(g, compute_uv=False)[:, -1]
        damping = np.maximum(0.0, settings.singular_value**2 - sigma**2)
        gt = np.swapaxes(g, 1, 2)
        normal = gt @ g + damping[:, None, None] * np.eye(q.shape[1])
        step = _solve(normal, np.einsum("kqi,ki->kq", gt, residual), batch=True)
        q = q - np.where(np.isfinite(step), step, 0.0)  # a failed row keeps its value
    return q, False


def derivatives(
    kinematics: WamKinematics,
    q: NDArray,
    target: tuple[NDArray, NDArray, NDArray],
    reference: tuple[NDArray, NDArray, NDArray],
    direction: tuple[NDArray, NDArray, NDArray],
) -> tuple[NDArray, NDArray]:
    """(q̇, q̈) of the lifted path by the implicit-function theorem on F."""
    kin = kinematics.evaluate(q)
    g = _matrix(kin.jacobian, direction[0])
    _, pd, pdd = target
    q_ref, qd_ref, qdd_ref = reference
    nu, nud, nudd = direction
    offset = q - q_ref

    def dot(a, b):
        return np.einsum("kq,kq->k", a, b)[:, None]

    qd = _solve(g, np.hstack([pd, dot(nu, qd_ref) - dot(nud, offset)]))
    curvature = np.einsum("kiqr,kq,kr->ki", kin.hessian, qd, qd)
    second = dot(nu, qdd_ref) - 2.0 * dot(nud, qd - qd_ref) - dot(nudd, offset)
    qdd = _solve(g, np.hstack([pdd - curvature, second]))
    return qd, qdd


def continuation(
    kinematics: WamKinematics,
    target: Path,
    reference: Path,
    direction: Path,
    times: NDArray,
    start: NDArray,
    settings: LiftSettings = LiftSettings(),
) -> LiftedPath:
    """The lifted path at ``times`` (increasing), followed from ``start`` at times[0].

    Between the requested times the step adapts (at most ``max_step``); a step is refused
    and halved when the corrector does not converge or moves more than ``max_correction``
    from the prediction q + Δt q̇ (which would be a jump to another branch).
    """

    def at(t: float, q: NDArray):
        tt = np.array([t])
        p, q_ref, nu = target(tt), reference(tt), direction(tt)
        q, ok = newton_correct(kinematics, q, p[0], q_ref[0], nu[0], settings)
        return q, ok, (p, q_ref, nu)

    q, ok, data = at(float(times[0]), start[None])
    if not ok:
        raise LiftError(f"the start is not on the path at t={times[0]:.4g} s")
    qd, qdd = derivatives(kinematics, q, *data)
    rows = [(q[0], qd[0], qdd[0])]
    t, step = float(times[0]), settings.max_step
    budget = settings.max_steps * len(times)
    for t_next in times[1:]:
        while t < t_next:
            budget -= 1
            if budget < 0:
                raise LiftError(
                    f"continuation needs more than {settings.max_steps * len(times)} steps "
                    f"(at t={t:.4g} s: near a singular configuration)"
                )
            dt = min(step, float(t_next) - t)
            prediction = q + dt * qd + 0.5 * dt**2 * qdd
            q_new, ok, data = at(t + dt, prediction)
            if not ok or np.max(np.abs(q_new - prediction)) > settings.max_correction:
                step = 0.5 * dt
                if step < settings.min_step:
                    raise LiftError(
                        f"continuation stalled at t={t:.4g} s (step {dt:.2g} s refused: "
                        "a singular configuration on the path)"
                    )
                continue
            t = float(t_next) if dt == float(t_next) - t else t + dt
            q = q_new
            qd, qdd = derivatives(kinematics, q, *data)
            step = min(2.0 * dt, settings.max_step)
        rows.append((q[0], qd[0], qdd[0]))
    columns = [np.array(c) for c in zip(*rows, strict=True)]
    return LiftedPath(np.asarray(times, float), *columns)


def correct(
    kinematics: WamKinematics,
    target: Path,
    reference: Path,
    direction: Path,
    coarse: LiftedPath,
    t: NDArray,
    settings: LiftSettings = LiftSettings(),
) -> LiftedPath:
    """The lifted path at all times ``t`` at once, from the Hermite prediction of ``coarse``.

    A sample whose corrector does not converge, or moves more than ``fine_correction`` from
    the prediction (poor near a singular configuration, or another branch), is lifted again
    by :func:`continuation` from the coarse point before it, which follows the branch.
    """
    p, q_ref, nu = target(t), reference(t), direction(t)
    prediction = CubicHermiteSpline(coarse.times, coarse.positions, coarse.velocities)(t)
    q, _ = newton_correct(kinematics, prediction, p[0], q_ref[0], nu[0], settings)
    _, residual = _gap(kinematics, q, p[0], q_ref[0], nu[0])
    doubtful = (np.max(np.abs(residual), axis=1) > settings.tolerance) | (
        np.max(np.abs(q - prediction), axis=1) > settings.fine_correction
    )
    before = np.clip(np.searchsorted(coarse.times, t, side="right") - 1, 0, coarse.times.size - 1)
    for i in np.unique(before[doubtful]):
        chosen = doubtful & (before == i)
        times = np.concatenate([coarse.times[i : i + 1], t[chosen]])
        if times[1] == times[0]:
            times = times[1:]
        path = continuation(
            kinematics, target, reference, direction, times, coarse.positions[i], settings
        )
        q[chosen] = path.positions[-int(np.count_nonzero(chosen)) :]
    qd, qdd = derivatives(kinematics, q, p, q_ref, nu)
    return LiftedPath(t, q, qd, qdd)
