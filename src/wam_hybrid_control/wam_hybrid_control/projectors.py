"""Dynamical projectors Φ (Eqs. 4.2.10–4.2.14) and kinematic projectors Ψ (Eqs. 4.3.9–4.3.17).

Dynamical projectors come from the contact model and the inertia ``H`` (``Φ_mj`` is
self-adjoint in ``⟨,⟩_H``, ``Φ_fj`` in ``⟨,⟩_{H⁻¹}``, Eq. 4.2.16) and split the constrained
dynamics into two decoupled subsystems (Eq. 4.2.20). Kinematic projectors come from the contact
and robot kinematics only; they filter the motion and force feedback of the control law
(Eq. 4.3.6). Conventions (twists, wrenches, signs): ``wam_hybrid_control.contact``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np
from scipy.linalg import lapack

from wam_hybrid_control.contact import (
    COUPLING_TOLERANCE,
    RANK_TOLERANCE,
    ContactBases,
    contact_bases,
    coupling,
    task_complement,
)


@dataclass(frozen=True)
class DynamicalProjectors:
    """``Φ_fj, Φ′_fj, Φ′_mj, Φ_mj`` (q×q) of Eqs. 4.2.10–4.2.13."""

    force: np.ndarray  # Φ_fj: F^q → N_j
    force_complement: np.ndarray  # Φ′_fj: F^q → N′_j
    motion_complement: np.ndarray  # Φ′_mj: M^q → T′_j
    motion: np.ndarray  # Φ_mj: M^q → T_j


def dynamical_projectors(H: np.ndarray, Nj: np.ndarray) -> DynamicalProjectors:
    """Eqs. 4.2.10–4.2.13 for the inertia ``H`` and the joint-space constraint basis ``N_j``.

    ``Φ′_mj = H⁻¹ N_j (N_jᵀ H⁻¹ N_j)⁻¹ N_jᵀ``, ``Φ_fj = H Φ′_mj H⁻¹`` (Eq. 4.2.14) and the
    complements ``I − Φ``. With no constraint (``m′ = 0``) the motion projector is the identity.
    """
    q = H.shape[0]
    identity = np.eye(q)
    HinvN = np.linalg.solve(H, Nj)
    gain = np.linalg.solve(Nj.T @ HinvN, np.eye(Nj.shape[1]))  # (N_jᵀ H⁻¹ N_j)⁻¹
    motion_complement = HinvN @ gain @ Nj.T
    force = Nj @ gain @ HinvN.T
    return DynamicalProjectors(
        force, identity - force, motion_complement, identity - motion_complement
    )


@dataclass(frozen=True)
class ConstrainedResponse:
    """Solution of the constrained dynamics (Eq. 4.2.19)."""

    acceleration: np.ndarray  # q̈
    multiplier: np.ndarray  # α′ (robot on environment, in the N_j basis)
    contact_torque: np.ndarray  # τ_c = N_j α′


def constrained_dynamics(
    H: np.ndarray, C: np.ndarray, tau: np.ndarray, Nj: np.ndarray, drift: np.ndarray
) -> ConstrainedResponse:
    """``q̈`` and ``α′`` of ``H q̈ + C + N_j α′ = τ``, ``N_jᵀ q̈ + Ṅ_jᵀ q̇ = 0`` (Eqs. 4.2.18–19).

    ``drift`` is ``Ṅ_jᵀ q̇`` (m′,). The response satisfies the split of Eq. 4.2.20:
    ``H Φ_mj q̈ = Φ′_fj (τ − C)`` and ``H Φ′_mj q̈ = Φ_fj (τ − C) − τ_c``.
    """
    HinvN = np.linalg.solve(H, Nj)
    free = np.linalg.solve(H, tau - C)
    alpha = np.linalg.solve(Nj.T @ HinvN, drift + Nj.T @ free)
    contact_torque = Nj @ alpha
    return ConstrainedResponse(free - HinvN @ alpha, alpha, contact_torque)


# --- kinematic projectors -------------------------------------------------------------------
def operational_motion_projector(bases: ContactBases) -> np.ndarray:
    """``Ψ_mo = [T | T′] diag(I, 0) [T | T′]⁻¹ = T N′ᵀ`` (Eq. 4.3.9): onto T along T′."""
    return bases.T @ bases.N_prime.T


def operational_force_projector(bases: ContactBases) -> np.ndarray:
    """``Ψ_fo = [N | N′] diag(I, 0) [N | N′]⁻¹ = N T′ᵀ``: onto 𝒩 along 𝒩′ (after Eq. 4.3.16).

    It is the adjoint of the motion complement, ``Ψ_fo = Ψ′_moᵀ`` (power-consistent filtering).
    """
    return bases.N @ bases.T_prime.T


def pseudo_inverse(J: np.ndarray) -> np.ndarray:
    """Moore–Penrose ``J†`` with the package's rank tolerance."""
    return np.linalg.pinv(J, rcond=RANK_TOLERANCE)


def joint_motion_projector(
    J: np.ndarray, Psi_mo: np.ndarray, J_pinv: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """``(Ψ_mj, Ψ′_mj)``: ``Ψ_mj = J† Ψ_mo J + (I − J† J)``, ``Ψ′_mj = J† Ψ′_mo J``
    (Eqs. 4.3.13–4.3.14). ``Ψ_mj`` projects onto ``Q₁ ⊕ Ker J`` along ``Q₂`` (Eq. 4.3.12)."""
    J_pinv = pseudo_inverse(J) if J_pinv is None else J_pinv
    kept = J_pinv @ Psi_mo @ J
    complement = J_pinv @ J - kept  # J† (I − Ψ_mo) J
    return np.eye(J.shape[1]) - complement, complement


def joint_force_projector(
    J: np.ndarray, Psi_fo: np.ndarray, J_pinv: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """``(Ψ_fj, Ψ′_fj)``: ``Ψ_fj = Jᵀ Ψ_fo (Jᵀ)† + (I − Jᵀ (Jᵀ)†)``, ``Ψ′_fj = Jᵀ Ψ′_fo (Jᵀ)†``
    (Eqs. 4.3.15–4.3.16); ``(Jᵀ)† = (J†)ᵀ``."""
    JT_pinv = (pseudo_inverse(J) if J_pinv is None else J_pinv).T
    complement = J.T @ JT_pinv - J.T @ Psi_fo @ JT_pinv  # Jᵀ (I − Ψ_fo) (Jᵀ)†
    return np.eye(J.shape[1]) - complement, complement


def fisher_motion_projector(J: np.ndarray, Psi_mo: np.ndarray) -> np.ndarray:
    """Fisher and Mujtaba's ``Ψ_mj = (Ψ_mo J)† (Ψ_mo J)`` (Eq. 4.3.17): an orthogonal
    projector, which differs from Eq. 4.3.13 even for ``J = I₆`` (Eq. 4.3.19).

    Eq. 4.3.17 prints ``J Ψ_mo``, which only composes for ``J = I₆`` (where both orders agree);
    for a 6×q Jacobian the product that composes, Fisher and Mujtaba's ``(S J)⁺ (S J)`` with the
    selection ``S = Ψ_mo``, is used. Its kernel is ``Q₂ ⊕ Ker J``, its range the orthogonal
    complement of that kernel, which is not ``Q₁`` in general: its motion feedback leaks into
    the constrained directions (``N_jᵀ Ψ_mj ≠ 0``).
    """
    A = Psi_mo @ J
    return pseudo_inverse(A) @ A


def fisher_force_projector(J: np.ndarray, Psi_fo: np.ndarray) -> np.ndarray:
    """The force-side analogue of Eq. 4.3.17: the orthogonal projector
    ``(Jᵀ Ψ_fo)(Jᵀ Ψ_fo)†`` onto ``Image(Jᵀ Ψ_fo) = 𝒩_j``."""
    A = J.T @ Psi_fo
    return A @ pseudo_inverse(A)


# --- the control law's closed form -----------------------------------------------------------
#: smallest eigenvalue ratio of JᵀJ (σ_min²/σ_max²) for the closed form's plain inverse
GRAM_CONDITION = 1e-10


def hybrid_projectors(
    J: np.ndarray, N: np.ndarray, T0: np.ndarray, fisher: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """``(Ψ_mj, Ψ_fj)`` of Eqs. 4.3.13 and 4.3.15 (or Fisher's, Eq. 4.3.17) with the reachable
    complement ``T′ = J J† T′₀`` (``wam_hybrid_control.contact.reachable_complement``), in
    closed form for the control cycle.

    With ``J`` of full column rank, ``X = J† T′₀`` and ``Y = Nᵀ J`` (``= N_jᵀ`` up to a basis):
    ``Ψ′_mj = J† Ψ′_mo J = X (Y X)⁻¹ Y``, ``Ψ_mj = I − Ψ′_mj`` (onto ``T_j = Ker Y`` along
    ``Q₂ = span X``) and ``Ψ_fj = Jᵀ Ψ_fo (Jᵀ)† = Ψ′_mjᵀ`` (onto ``𝒩_j`` along ``Ker Xᵀ``).
    Fisher's ``(Ψ_mo J)† (Ψ_mo J)`` is the orthogonal projector along ``span X``,
    ``I − X (XᵀX)⁻¹ Xᵀ``, with the orthogonal projector onto ``𝒩_j`` on the force side.
    When ``J X`` is no complement the kinematic complement ``T′ = J Jᵀ N`` is used (``X = Yᵀ``,
    both projectors then the orthogonal one onto ``T_j``, as in
    :func:`~wam_hybrid_control.contact.task_complement`); near a singularity of ``J`` or of
    ``Jᵀ N`` the general route (pseudo-inverses) is taken.
    """
    q = J.shape[1]
    gram = J.T @ J
    eigenvalues = lapack.dsyev(gram, compute_v=0)[0]  # ascending
    if eigenvalues[0] > GRAM_CONDITION * eigenvalues[-1]:
        Y = N.T @ J
        X = _solve_positive_definite(gram, J.T @ T0)  # J† T′₀
        if coupling(N, J @ X) <= COUPLING_TOLERANCE:  # J X meets T: kinematic complement,
            X = Y.T  # J† J Jᵀ N = Jᵀ N
            if coupling(N, J @ X) <= COUPLING_TOLERANCE:  # Jᵀ N singular
                return _general_projectors(J, N, T0, fisher)
        if fisher:
            motion = _identity(q) - X @ _solve_positive_definite(X.T @ X, X.T)
            return motion, Y.T @ _solve_positive_definite(Y @ Y.T, Y)
        complement = X @ _solve(Y @ X, Y)
        return _identity(q) - complement, complement.T
    return _general_projectors(J, N, T0, fisher)


@cache
def _identity(q: int) -> np.ndarray:
    """The q×q identity, made once (read-only: shared)."""
    identity = np.eye(q)
    identity.setflags(write=False)
    return identity


def _solve(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A⁻¹ B`` by LAPACK's LU solve (``dgesv``), without ``numpy.linalg``'s per-call cost:
    the control cycle solves several systems of size 1 to 4 (size 1: a division)."""
    if A.shape == (1, 1):
        pivot = float(A[0, 0])
        if pivot == 0.0:
            raise np.linalg.LinAlgError("singular 1×1 system")
        return B / pivot
    _, _, x, info = lapack.dgesv(A, B)
    if info != 0:
        raise np.linalg.LinAlgError(f"singular {A.shape[0]}×{A.shape[0]} system")
    return x


def _solve_positive_definite(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A⁻¹ B`` for a symmetric positive definite ``A`` (Cholesky, LAPACK ``dposv``)."""
    _, x, info = lapack.dposv(A, B)
    if info != 0:
        raise np.linalg.LinAlgError(f"{A.shape[0]}×{A.shape[0]} system not positive definite")
    return x


def _general_projectors(
    J: np.ndarray, N: np.ndarray, T0: np.ndarray, fisher: bool
) -> tuple[np.ndarray, np.ndarray]:
    J_pinv = pseudo_inverse(J)
    bases = contact_bases(N, task_complement(N, J, J_pinv, T0))
    Psi_mo, Psi_fo = operational_motion_projector(bases), operational_force_projector(bases)
    if fisher:
        return fisher_motion_projector(J, Psi_mo), fisher_force_projector(J, Psi_fo)
    return joint_motion_projector(J, Psi_mo, J_pinv)[0], joint_force_projector(J, Psi_fo, J_pinv)[0]
