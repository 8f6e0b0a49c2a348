"""Contact geometry of thesis §4.2.1 and §4.3.2: N, T, N′, T′ and the joint-space basis N_j.

Spatial-vector convention (the one used throughout this package)
-----------------------------------------------------------------
Twists and wrenches are 6-vectors in the base frame, taken at the base origin, linear part
first, exactly as Pinocchio's ``WORLD`` frame Jacobians and ``pinocchio.Force``/``Motion`` at
the origin:

* a twist ``v̂ = [v_O; ω]`` (``v_O`` the velocity of the body point passing through the base
  origin), so ``v̂ = J q̇`` with ``J = getFrameJacobian(..., WORLD)`` (Eq. 4.2.3), and its time
  derivative ``â = J q̈ + J̇ q̇`` with ``J̇ = getFrameJacobianTimeVariation(..., WORLD)``;
* a wrench ``ŵ = [f; τ_O]`` (``τ_O`` the moment about the base origin), so the pairing
  ``ŵᵀ v̂`` is the power (Eq. 4.2.1) and ``Jᵀ ŵ`` the joint torque (Eq. 4.2.4).

A force ``f`` through a point ``p`` is then ``[f; p × f]``, which makes Eq. 4.2.6's
``N = [n; p × n]`` the wrench of a unit normal force at the contact point.

Sign of contact wrenches: the thesis' ``f̂_c = N α`` is the wrench the robot exerts on the
environment (Eq. 4.2.18: ``H q̈ + C + Jᵀ f̂_c = τ``). This package's public functions take the
wrench ``ŵ`` the SURFACE exerts on the PROBE (what the simulator's ground truth and the JR3 show;
pressing down on a horizontal plane with 5 N gives ``f_z = +5``), i.e. ``ŵ = −f̂_c``.

Motion and force subspaces (Eqs. 4.2.5, 4.3.7–4.3.8): ``N`` (6×m) spans the achievable contact
wrenches, ``T`` (6×(6−m)) the allowed twists (``Nᵀ T = 0``), ``T′`` (6×m) a complement of the
constrained twists and ``N′`` (6×(6−m)) of the wrenches that do no work on them, normalised so
that ``N′ᵀ T = I``, ``Nᵀ T′ = I``, ``N′ᵀ T′ = 0``: ``[N′ | N] = [T | T′]⁻ᵀ``, the dual basis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wam_description.geometry import cross, cross_rows

#: relative singular-value threshold of the rank detections (Eq. 4.2.8)
RANK_TOLERANCE = 1e-9
#: smallest normalised coupling of ``Nᵀ T′`` for which the reachable complement is used
COUPLING_TOLERANCE = 1e-6


def _floats(vector: np.ndarray) -> list[float]:
    return np.asarray(vector, dtype=float).tolist()


def force_at_point(force: np.ndarray, point: np.ndarray) -> np.ndarray:
    """The wrench ``[f; p × f]`` of a pure force ``f`` acting through ``p``."""
    f = _floats(force)
    return np.array([*f, *cross(_floats(point), f)])


def wrench_about_origin(force: np.ndarray, torque: np.ndarray, point: np.ndarray) -> np.ndarray:
    """A wrench given as force and moment about ``point`` (base axes), moved to the origin."""
    wrench = force_at_point(force, point)
    wrench[3:] += torque
    return wrench


def wrench_about_point(wrench: np.ndarray, point: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Force and moment about ``point`` of a wrench given at the origin (inverse of the above)."""
    force = wrench[:3].copy()
    return force, wrench[3:] - cross(_floats(point), force.tolist())


def point_contact_basis(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """``N`` of frictionless point contacts: one column ``[nᵢ; pᵢ × nᵢ]`` each (Eq. 4.2.6).

    ``points`` (m×3) are the points the normal forces act through (the pawn's tip on the plane
    of §4.4, or the centres of the dumbbell's spheres on the two walls of §4.5) and ``normals``
    (m×3) the surfaces' unit normals (pointing into free space), all in the base frame.
    """
    points = np.atleast_2d(points)
    normals = np.atleast_2d(normals)
    return np.vstack([normals.T, cross_rows(points, normals).T])


def fill_moments(N: np.ndarray, points: np.ndarray) -> None:
    """Overwrite the moment rows of ``N`` (normals in its first three rows) with ``pᵢ × nᵢ``
    for new contact ``points``: the per-cycle update of Eq. 4.2.6."""
    for i, (p, n) in enumerate(zip(points.tolist(), N[:3].T.tolist(), strict=True)):
        N[3:, i] = cross(p, n)


def translation_complement(normals: np.ndarray) -> np.ndarray:
    """Pure translations ``[nᵢ; 0]`` along the normals: the physical ``T′`` of a point contact
    (a translation is the same twist at every reference point), before normalisation."""
    normals = np.atleast_2d(normals)
    return np.vstack([normals.T, np.zeros((3, len(normals)))])


def motion_basis(N: np.ndarray) -> np.ndarray:
    """An orthonormal ``T`` with ``Nᵀ T = 0`` (reciprocity, Eq. 4.2.5): the null space of Nᵀ."""
    u, s, _ = np.linalg.svd(N, full_matrices=True)
    rank = _rank(s)
    if rank != N.shape[1]:
        raise ValueError(f"N must have full column rank {N.shape[1]}, has rank {rank}")
    return u[:, rank:]


def reachable_complement(T0: np.ndarray, J: np.ndarray, J_pinv: np.ndarray) -> np.ndarray:
    """``J J† T′₀``: the part of a complement ``T′₀`` the arm can produce (closest twists in
    ``Image(J)``).

    The theorem before Eq. 4.3.13 needs ``Image(J) = M₁ ⊕ M₂`` (Eq. 4.3.11); for a robot with
    fewer than six joints a fixed ``T′₀`` such as :func:`translation_complement` generally
    misses ``Image(J)``, and then ``Ψ_mj`` of Eq. 4.3.13 is not a projector. Projected into
    ``Image(J)`` (with ``Nᵀ J J† T′₀`` invertible) it splits ``Image(J)``; for ``J = I₆`` it is
    ``T′₀`` itself (Eq. 4.3.18).
    """
    return J @ (J_pinv @ T0)


def coupling(N: np.ndarray, T_prime: np.ndarray) -> float:
    """Smallest singular value of ``Nᵀ T′`` with unit columns: 0 when ``T′`` meets ``T``."""
    if N.shape[1] == 1:
        n, t = N[:, 0], T_prime[:, 0]
        return abs(float(n @ t)) / math.sqrt(float(n @ n) * float(t @ t))
    if N.shape[1] == 2:  # closed-form singular values of the 2×2 (the dual contact)
        both = np.concatenate((N, T_prime), axis=1)  # one Gram matrix holds every product
        (n11, _, a, b), (_, n22, c, d), (_, _, t11, _), (_, _, _, t22) = (both.T @ both).tolist()
        a, b = a / math.sqrt(n11 * t11), b / math.sqrt(n11 * t22)
        c, d = c / math.sqrt(n22 * t11), d / math.sqrt(n22 * t22)
        frobenius, determinant = a * a + b * b + c * c + d * d, a * d - b * c
        gap = math.sqrt(max(frobenius * frobenius - 4.0 * determinant * determinant, 0.0))
        largest = math.sqrt(0.5 * (frobenius + gap))
        return abs(determinant) / largest if largest > 0.0 else 0.0  # σ₁ σ₂ = |det|
    normalised = (N / np.linalg.norm(N, axis=0)).T @ (T_prime / np.linalg.norm(T_prime, axis=0))
    return float(np.linalg.svd(normalised, compute_uv=False)[-1])


def task_complement(N: np.ndarray, J: np.ndarray, J_pinv: np.ndarray, T0: np.ndarray) -> np.ndarray:
    """The ``T′`` the control laws use: :func:`reachable_complement` of ``T′₀`` while it is a
    complement (:func:`coupling` above :data:`COUPLING_TOLERANCE`), else
    :func:`kinematic_complement`. (For the dumbbell on two walls the reachable translations
    always meet ``T``, so the kinematic complement is used there.)"""
    T_prime = reachable_complement(T0, J, J_pinv)
    if coupling(N, T_prime) > COUPLING_TOLERANCE:
        return T_prime
    return kinematic_complement(N, J)


def kinematic_complement(N: np.ndarray, J: np.ndarray) -> np.ndarray:
    """A ``T′`` that splits ``Image(J)`` for every ``J``, also when ``Jᵀ N`` is singular.

    ``Image(J) = (T ∩ Image J) ⊕ (T′ ∩ Image J)`` as the theorem before Eq. 4.3.13 needs
    (the fallback of :func:`reachable_complement`; with it Eq. 4.3.13 and Fisher's Eq. 4.3.17
    coincide, both the orthogonal projector onto ``T_j``). With the SVD
    ``Jᵀ N = U Σ Vᵀ`` (Eq. 4.2.8) split into the directions ``V₁`` (σ > 0) and ``V₀`` (σ = 0),

        T′ = [J Jᵀ N V₁ | N V₀],

    the twists of the joint motions along ``N_j`` plus, when ``Jᵀ N`` is singular, the wrench
    directions the structure absorbs (they lie in ``Ker Jᵀ = Image(J)^⊥``). ``Nᵀ T′`` is then
    invertible, so ``[T | T′]`` is a basis, and ``Ψ_mo`` maps ``Image(J)`` into itself.
    """
    _, s, vt = np.linalg.svd(J.T @ N, full_matrices=True)
    rank = _rank(s)
    v = vt.T
    return np.hstack([J @ (J.T @ (N @ v[:, :rank])), N @ v[:, rank:]])


@dataclass(frozen=True)
class ContactBases:
    """``N, T, N′, T′`` with the reciprocity and duality of Eqs. 4.3.7–4.3.8."""

    N: np.ndarray  # 6×m
    T: np.ndarray  # 6×(6−m)
    N_prime: np.ndarray  # 6×(6−m)
    T_prime: np.ndarray  # 6×m

    @property
    def m(self) -> int:
        return self.N.shape[1]


def contact_bases(N: np.ndarray, T_prime: np.ndarray) -> ContactBases:
    """Complete ``N`` and a complement ``T′`` (any basis of it) to the four bases of §4.3.2.

    ``T′`` is renormalised to ``T′ (Nᵀ T′)⁻¹`` so that ``Nᵀ T′ = I_m``; ``T`` is an orthonormal
    basis of ``Ker Nᵀ`` and ``[N′ | N] = [T | T′]⁻ᵀ`` (Eqs. 4.3.7–4.3.8). Raises ``ValueError``
    when ``T′`` is not a complement of ``T`` (``Nᵀ T′`` singular).
    """
    N = np.asarray(N, dtype=float)
    m = N.shape[1]
    T = motion_basis(N)
    coupling = N.T @ T_prime
    if _rank(np.linalg.svd(coupling, compute_uv=False)) < m:
        raise ValueError("T′ is not a complement of T: Nᵀ T′ is singular")
    T_prime = T_prime @ np.linalg.inv(coupling)
    dual = np.linalg.inv(np.hstack([T, T_prime])).T
    return ContactBases(N, T, dual[:, : 6 - m], T_prime)


def joint_constraint_basis(J: np.ndarray, N: np.ndarray) -> np.ndarray:
    """``N_j`` (q×m′, orthonormal columns) spanning ``Image(Jᵀ N)`` (Eqs. 4.2.7–4.2.8).

    The SVD ``Jᵀ N = U Σ Vᵀ`` keeps the ``m′`` columns of ``U`` whose singular values exceed
    :data:`RANK_TOLERANCE` times the largest (``m′ < m`` when ``Ker Jᵀ ∩ 𝒩 ≠ {0}``).
    """
    u, s, _ = np.linalg.svd(J.T @ N, full_matrices=False)
    return u[:, : _rank(s)]


def _rank(singular_values: np.ndarray) -> int:
    if singular_values.size == 0 or singular_values[0] <= 0.0:
        return 0
    return int(np.count_nonzero(singular_values > RANK_TOLERANCE * singular_values[0]))
