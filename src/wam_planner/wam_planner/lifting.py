"""A tip path p(t) lifted to joint space on one branch of the WAM's self-motion.

The 4-DOF WAM reaching a 3-D point has a one-dimensional self-motion, so κₚ(q) = p(t) alone
does not fix q(t). The redundancy is resolved explicitly: q(t) is the configuration on
κₚ(q) = p(t) closest to a reference joint path q_ref(t) (in A2.3 the spline q_org through the
knots, step 1), i.e. the solution of

    F(q, λ; t) = [q − q_ref(t) − J(q)ᵀλ;  κₚ(q) − p(t)] = 0              (KKT of min ½‖q − q_ref‖²)

with J = ∂κₚ/∂q the linear rows of the Jacobian of Eq. 2.4.11. This replaces the per-sample
pseudo-inverse iteration of Eq. 2.4.10 (which it contains: with λ eliminated at A = I one
Newton step is q ← q + J†(p − κₚ(q)) relative to q_ref) by

* **continuation along t**: each point is corrected from the prediction of the previous one
  (q + Δt q̇), with the step Δt halved when the corrector fails or moves farther than
  ``max_correction`` from the prediction, so consecutive points stay on one branch;
* **damped least squares** (Nakamura & Hanafusa 1986): the KKT matrix
  [[I − Σᵢλᵢ∇²κᵢ, −Jᵀ], [J, εI]] with ε = max(0, σ₀² − σ_min(J)²), so the corrector is
  pure Newton away from singular configurations and bounded near them;
* **derivatives of the returned path** by the implicit-function theorem on F:

      M [q̇; λ̇] = [q̇_ref; ṗ],
      M [q̈; λ̈] = [q̈_ref + 2 Σᵢ λ̇ᵢ ∇²κᵢ q̇ + Σᵢ λᵢ ∇³κᵢ[q̇, q̇];  p̈ − ∇²κ[q̇, q̇]],

  M = [[I − Σᵢλᵢ∇²κᵢ, −Jᵀ], [J, 0]], so q̇ and q̈ are the time derivatives of q(t) itself
  (and J q̇ = ṗ, J q̈ + ∇²κ[q̇, q̇] = p̈ hold exactly).

A whole sample grid is lifted in two passes: the sequential continuation on a coarse grid
(:func:`continuation`), then all samples at once (vectorised) from the cubic Hermite
prediction of the coarse points (:func:`correct`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicHermiteSpline

from wam_planner.kinematics import WamKinematics

# t (N,) ↦ value, first and second time derivative, each (N, d)
Path = Callable[[NDArray], tuple[NDArray, NDArray, NDArray]]


class LiftError(RuntimeError):
    """The path could not be lifted (singular configuration, corrector failure, branch)."""


@dataclass(frozen=True)
class LiftSettings:
    tolerance: float = 1e-10  # m, ‖κₚ(q) − p‖ at every point
    stationarity_tolerance: float = 1e-10  # rad, ‖q − q_ref − Jᵀλ‖
    max_iterations: int = 12  # corrector iterations per point
    singular_value: float = 0.02  # σ₀ (m/rad) below which the corrector is damped
    max_step: float = 0.02  # s, largest continuation step
    min_step: float = 1e-7  # s
    max_correction: float = 0.02  # rad, largest corrector move from the prediction
    fine_correction: float = 1e-3  # rad, same for the samples from the coarse prediction


class LiftedPath(NamedTuple):
    """q (N, nq), q̇, q̈ and the multipliers λ (N, 3) at the times t."""

    times: NDArray
    positions: NDArray
    velocities: NDArray
    accelerations: NDArray
    multipliers: NDArray


def _residual(kinematics, q, lam, p, q_ref):
    kin = kinematics.evaluate(q)
    stationarity = q - q_ref - np.einsum("kiq,ki->kq", kin.jacobian, lam)
    return kin, stationarity, kin.position - p


def _matrix(kin, lam: NDArray, damping: NDArray | float) -> NDArray:
    count, nq = lam.shape[0], kin.jacobian.shape[2]
    m = np.zeros((count, nq + 3, nq + 3))
    m[:, :nq, :nq] = np.eye(nq) - np.einsum("ki,kiqr->kqr", lam, kin.hessian)
    m[:, :nq, nq:] = -np.swapaxes(kin.jacobian, 1, 2)
    m[:, nq:, :nq] = kin.jacobian
    m[:, nq:, nq:] = np.asarray(damping).reshape(-1, 1, 1) * np.eye(3)
    return m


def _solve(m: NDArray, rhs: NDArray) -> NDArray:
    try:
        x = np.linalg.solve(m, rhs[..., None])[..., 0]
    except np.linalg.LinAlgError:
        raise LiftError("singular KKT matrix (a singular configuration on the path)") from None
    if not np.all(np.isfinite(x)):
        raise LiftError("non-finite correction (a singular configuration on the path)")
    return x


def newton_correct(
    kinematics: WamKinematics,
    q: NDArray,
    lam: NDArray,
    p: NDArray,
    q_ref: NDArray,
    settings: LiftSettings,
) -> tuple[NDArray, NDArray, bool]:
    """Damped Newton on F(q, λ) = 0 for a batch; returns (q, λ, all converged)."""
    nq = q.shape[1]
    for _ in range(settings.max_iterations + 1):
        kin, stationarity, gap = _residual(kinematics, q, lam, p, q_ref)
        converged = (np.linalg.norm(gap, axis=1) <= settings.tolerance) & (
            np.linalg.norm(stationarity, axis=1) <= settings.stationarity_tolerance
        )
        if np.all(converged):
            return q, lam, True
        sigma = np.linalg.svd(kin.jacobian, compute_uv=False)[:, -1]
        damping = np.maximum(0.0, settings.singular_value**2 - sigma**2)
        step = _solve(_matrix(kin, lam, damping), -np.hstack([stationarity, gap]))
        q, lam = q + step[:, :nq], lam + step[:, nq:]
    return q, lam, False


def derivatives(
    kinematics: WamKinematics,
    q: NDArray,
    lam: NDArray,
    target: tuple[NDArray, NDArray, NDArray],
    reference: tuple[NDArray, NDArray, NDArray],
) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """(q̇, q̈, λ̇, λ̈) of the lifted path by the implicit-function theorem on F."""
    nq = q.shape[1]
    kin = kinematics.evaluate(q, third_order=True)
    m = _matrix(kin, lam, 0.0)
    _, pd, pdd = target
    _, qd_ref, qdd_ref = reference
    first = _solve(m, np.hstack([qd_ref, pd]))
    qd, lamd = first[:, :nq], first[:, nq:]
    curvature = np.einsum("kiqr,kq,kr->ki", kin.hessian, qd, qd)
    rhs_q = (
        qdd_ref
        + 2.0 * np.einsum("ki,kiqr,kr->kq", lamd, kin.hessian, qd)
        + np.einsum("ki,kiqrs,kr,ks->kq", lam, kin.third, qd, qd)
    )
    second = _solve(m, np.hstack([rhs_q, pdd - curvature]))
    return qd, second[:, :nq], lamd, second[:, nq:]


def continuation(
    kinematics: WamKinematics,
    target: Path,
    reference: Path,
    times: NDArray,
    start: NDArray,
    settings: LiftSettings = LiftSettings(),
) -> LiftedPath:
    """The lifted path at ``times`` (increasing), followed from ``start`` at times[0].

    Between the requested times the step adapts (at most ``max_step``); a step is refused
    and halved when the corrector does not converge or moves more than ``max_correction``
    from the prediction q + Δt q̇ (which would be a jump to another branch).
    """

    def at(t: float, q: NDArray, lam: NDArray):
        tt = np.array([t])
        p, q_ref = target(tt), reference(tt)
        q, lam, ok = newton_correct(kinematics, q, lam, p[0], q_ref[0], settings)
        return q, lam, ok, p, q_ref

    q, lam, ok, p, q_ref = at(float(times[0]), start[None], np.zeros((1, 3)))
    if not ok:
        raise LiftError(f"the start is not on the path at t={times[0]:.4g} s")
    qd, qdd, lamd, _ = derivatives(kinematics, q, lam, p, q_ref)
    rows = [(q[0], qd[0], qdd[0], lam[0])]
    t, step = float(times[0]), settings.max_step
    for t_next in times[1:]:
        while t < t_next:
            dt = min(step, float(t_next) - t)
            prediction = q + dt * qd
            q_new, lam_new, ok, p, q_ref = at(t + dt, prediction, lam + dt * lamd)
            if not ok or np.max(np.abs(q_new - prediction)) > settings.max_correction:
                step = 0.5 * dt
                if step < settings.min_step:
                    raise LiftError(
                        f"continuation stalled at t={t:.4g} s (step {dt:.2g} s refused: "
                        "a singular configuration or a branch point of the self-motion)"
                    )
                continue
            t = float(t_next) if dt == float(t_next) - t else t + dt
            q, lam = q_new, lam_new
            qd, qdd, lamd, _ = derivatives(kinematics, q, lam, p, q_ref)
            step = min(2.0 * dt, settings.max_step)
        rows.append((q[0], qd[0], qdd[0], lam[0]))
    columns = [np.array(c) for c in zip(*rows, strict=True)]
    return LiftedPath(np.asarray(times, float), *columns)


def correct(
    kinematics: WamKinematics,
    target: Path,
    reference: Path,
    coarse: LiftedPath,
    t: NDArray,
    settings: LiftSettings = LiftSettings(),
) -> LiftedPath:
    """The lifted path at all times ``t`` at once, from the Hermite prediction of ``coarse``."""
    p, q_ref = target(t), reference(t)
    prediction = CubicHermiteSpline(coarse.times, coarse.positions, coarse.velocities)(t)
    lam = np.vstack([np.interp(t, coarse.times, c) for c in coarse.multipliers.T]).T
    q, lam, ok = newton_correct(kinematics, prediction, lam, p[0], q_ref[0], settings)
    if not ok:
        raise LiftError("the samples' correction did not converge")
    moved = np.max(np.abs(q - prediction), axis=1)
    worst = int(np.argmax(moved))
    if moved[worst] > settings.fine_correction:
        raise LiftError(
            f"sample at t={t[worst]:.4g} s moved {moved[worst]:.3g} rad from its prediction "
            "(another branch)"
        )
    qd, qdd, _, _ = derivatives(kinematics, q, lam, p, q_ref)
    return LiftedPath(t, q, qd, qdd, lam)
