"""Contact geometry and projectors on random configurations and contacts of the WAM model.

Eqs. 4.2.6–4.2.8 (N, N_j), 4.2.10–4.2.20 (Φ and the constrained-dynamics split), 4.3.7–4.3.9
(T, N′, T′), the theorem before Eq. 4.3.13 and Eqs. 4.3.13–4.3.21 (Ψ), 4.3.17–4.3.19 (Fisher).
"""

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wam_description import names
from wam_description.model import shared_model
from wam_hybrid_control.contact import (
    contact_bases,
    coupling,
    joint_constraint_basis,
    kinematic_complement,
    point_contact_basis,
    reachable_complement,
    task_complement,
    translation_complement,
    wrench_about_origin,
    wrench_about_point,
)
from wam_hybrid_control.hybrid_law import Gains, JointSpaceHybridLaw, PointContacts
from wam_hybrid_control.projectors import (
    constrained_dynamics,
    dynamical_projectors,
    fisher_force_projector,
    fisher_motion_projector,
    hybrid_projectors,
    joint_force_projector,
    joint_motion_projector,
    operational_force_projector,
    operational_motion_projector,
    pseudo_inverse,
)
from wam_hybrid_control.terms import ModelTerms

PROPERTY = settings(derandomize=True, database=None, max_examples=40, deadline=None)
TOL = 1e-9
seeds = st.integers(0, 2**32 - 1)


def unit(rng: np.random.Generator) -> np.ndarray:
    n = rng.standard_normal(3)
    return n / np.linalg.norm(n)


def wam_contact(seed: int, payload: str = "pawn"):
    """A random configuration of the WAM and a random contact at its probe: the pawn's tip on a
    plane of random normal, or the dumbbell's two spheres on two random walls (§4.5)."""
    rng = np.random.default_rng(seed)
    wam = shared_model(payload)
    q = rng.uniform(wam.lower + 0.05, wam.upper - 0.05)
    v = rng.uniform(-1.0, 1.0, wam.nq)
    frames = (names.TIP_FRAME,) if payload == "pawn" else names.DUMBBELL_SPHERE_FRAMES
    terms = ModelTerms(wam, points=frames)
    terms.update(q, v, time_variation=True)
    normals = np.array([unit(rng) for _ in frames])
    N = point_contact_basis(terms.points, normals)
    return wam, q, v, terms, normals, N


def contact_cases(seed: int):
    return [wam_contact(seed, "pawn"), wam_contact(seed, "dumbbell")]


def assert_close(a, b, tol=TOL):
    scale = max(1.0, float(np.abs(b).max()) if np.size(b) else 1.0)
    assert np.abs(np.asarray(a) - np.asarray(b)).max() <= tol * scale


# --- model terms -------------------------------------------------------------------------
@PROPERTY
@given(seed=seeds)
def test_model_terms_are_pinocchios_frame_quantities(seed):
    """ModelTerms takes the tip's WORLD Jacobian from the joints' (data.J) on the serial
    chain: the same as Pinocchio's frame Jacobian, as are the other terms."""
    for wam, q, v, terms, _, _ in contact_cases(seed):
        data = wam.model.createData()
        pin.computeAllTerms(wam.model, data, q, v)
        frame = terms.frame_id
        assert np.array_equal(terms.J, pin.getFrameJacobian(wam.model, data, frame, pin.WORLD))
        lwa = pin.getFrameJacobian(wam.model, data, frame, pin.LOCAL_WORLD_ALIGNED)
        assert np.array_equal(terms.J_point, lwa)
        upper = np.triu(pin.crba(wam.model, wam.model.createData(), q))
        assert_close(terms.H, upper + np.triu(upper, 1).T)
        assert_close(terms.C, pin.nonLinearEffects(wam.model, wam.model.createData(), q, v))


# --- contact geometry --------------------------------------------------------------------
def test_point_contact_basis_is_the_unit_normal_force_at_the_point():
    p, n = np.array([0.3, -0.2, 0.1]), np.array([0.0, 0.6, 0.8])
    N = point_contact_basis(p, n)
    assert_close(N[:, 0], np.concatenate([n, np.cross(p, n)]))
    # the power of the wrench on any rigid-body twist is nᵀ times the point's velocity
    twist = np.random.default_rng(1).standard_normal(6)
    point_velocity = twist[:3] + np.cross(twist[3:], p)
    assert_close(N[:, 0] @ twist, n @ point_velocity)
    force, torque = wrench_about_point(wrench_about_origin(n, np.ones(3), p), p)
    assert_close(np.concatenate([force, torque]), np.concatenate([n, np.ones(3)]))


@PROPERTY
@given(seed=seeds)
def test_bases_satisfy_reciprocity_and_duality(seed):
    """Eqs. 4.2.5, 4.3.7–4.3.8 for the physical and the reachable complements."""
    for _, _, _, terms, normals, N in contact_cases(seed):
        J = terms.J
        for T0 in (
            translation_complement(normals),
            task_complement(N, J, pseudo_inverse(J), translation_complement(normals)),
            kinematic_complement(N, J),
        ):
            b = contact_bases(N, T0)
            m = b.m
            assert_close(b.N.T @ b.T, np.zeros((m, 6 - m)))
            assert_close(b.N_prime.T @ b.T_prime, np.zeros((6 - m, m)))
            assert_close(b.N_prime.T @ b.T, np.eye(6 - m))
            assert_close(b.N.T @ b.T_prime, np.eye(m))


def test_contact_bases_reject_a_complement_inside_the_motion_space():
    N = point_contact_basis(np.zeros(3), np.array([0.0, 0.0, 1.0]))
    with pytest.raises(ValueError, match="not a complement"):
        contact_bases(N, np.array([[1.0], [0.0], [0.0], [0.0], [0.0], [0.0]]))  # x ∈ T


@PROPERTY
@given(seed=seeds)
def test_joint_constraint_basis_detects_rank(seed):
    """Eqs. 4.2.7–4.2.8: N_j spans Jᵀ N; a wrench the structure absorbs (Ker Jᵀ ∩ 𝒩 ≠ {0})
    drops the rank to m′ < m."""
    _, _, _, terms, _, N = wam_contact(seed, "dumbbell")
    J = terms.J
    Nj = joint_constraint_basis(J, N)
    assert Nj.shape == (4, 2)
    assert_close(Nj.T @ Nj, np.eye(2))
    assert_close(Nj @ Nj.T @ (J.T @ N), J.T @ N)
    absorbed = np.linalg.svd(J.T)[2][-1]  # a wrench in Ker Jᵀ (the 4-DOF arm cannot feel it)
    singular = np.column_stack([N[:, 0], N[:, 0] + absorbed])
    assert np.linalg.matrix_rank(singular) == 2
    Nj1 = joint_constraint_basis(J, singular)
    assert Nj1.shape == (4, 1)
    assert_close(abs(Nj1[:, 0] @ (J.T @ N[:, 0])), np.linalg.norm(J.T @ N[:, 0]))
    # the kinematic complement still completes the bases when Jᵀ N is singular
    b = contact_bases(singular, kinematic_complement(singular, J))
    assert_close(b.N.T @ b.T_prime, np.eye(2))


# --- dynamical projectors ------------------------------------------------------------------
@PROPERTY
@given(seed=seeds)
def test_dynamical_projectors_are_idempotent_and_self_adjoint(seed):
    """Eqs. 4.2.13–4.2.16: all four Φ idempotent; Φ_mj self-adjoint in ⟨,⟩_H, Φ_fj in
    ⟨,⟩_{H⁻¹}; Φ_fj = H Φ′_mj H⁻¹, Φ′_fj = H Φ_mj H⁻¹."""
    for _, _, _, terms, _, N in contact_cases(seed):
        H, J = terms.H, terms.J
        Phi = dynamical_projectors(H, joint_constraint_basis(J, N))
        for P in (Phi.force, Phi.force_complement, Phi.motion_complement, Phi.motion):
            assert_close(P @ P, P)
        assert_close(H @ Phi.motion, (H @ Phi.motion).T)  # ⟨x, Φ y⟩_H = ⟨Φ x, y⟩_H
        Hinv = np.linalg.inv(H)
        assert_close(Hinv @ Phi.force, (Hinv @ Phi.force).T)
        assert_close(Phi.force, H @ Phi.motion_complement @ Hinv)
        assert_close(Phi.force_complement, H @ Phi.motion @ Hinv)


@PROPERTY
@given(seed=seeds, tau_seed=seeds)
def test_constrained_dynamics_split_and_pinocchio_agree(seed, tau_seed):
    """Eq. 4.2.19 equals Pinocchio's KKT solve; its response satisfies the split Eq. 4.2.20."""
    for wam, q, v, terms, normals, N in contact_cases(seed):
        H, C, J = terms.H, terms.C, terms.J
        tau = np.random.default_rng(tau_seed).uniform(-20.0, 20.0, wam.nq)
        rows = (J.T @ N).T  # N_jᵀ = Nᵀ J (full rank here)
        data = wam.create_data()
        drift = np.array(
            [
                n @ wam.frame_acceleration_drift(q, v, f, data)
                for n, f in zip(normals, terms_frames(wam, len(normals)), strict=True)
            ]
        )
        response = constrained_dynamics(H, C, tau, rows.T, drift)
        pin.computeAllTerms(wam.model, data, q, v)
        a_kkt = pin.forwardDynamics(wam.model, data, tau, rows, drift, 0.0)
        assert_close(response.acceleration, a_kkt, 1e-8)
        assert_close(response.multiplier, -data.lambda_c, 1e-8)  # α′ = −λ (robot on surface)
        assert_close(rows @ response.acceleration + drift, np.zeros(len(drift)), 1e-8)
        Phi = dynamical_projectors(H, rows.T)
        a = response.acceleration
        assert_close(H @ Phi.motion @ a, Phi.force_complement @ (tau - C), 1e-8)
        assert_close(
            H @ Phi.motion_complement @ a,
            Phi.force @ (tau - C) - response.contact_torque,
            1e-8,
        )


def terms_frames(wam, count: int) -> tuple[str, ...]:
    return (names.TIP_FRAME,) if count == 1 else names.DUMBBELL_SPHERE_FRAMES


# --- kinematic projectors --------------------------------------------------------------------
def kinematic_projectors(J, normals, N):
    T0 = task_complement(N, J, pseudo_inverse(J), translation_complement(normals))
    b = contact_bases(N, T0)
    Psi_mo, Psi_fo = operational_motion_projector(b), operational_force_projector(b)
    return b, Psi_mo, Psi_fo, joint_motion_projector(J, Psi_mo), joint_force_projector(J, Psi_fo)


@PROPERTY
@given(seed=seeds)
def test_kinematic_projectors_are_idempotent_and_filter_as_eqs_4_3_20_21(seed):
    for _, _, _, terms, normals, N in contact_cases(seed):
        J = terms.J
        _, Psi_mo, Psi_fo, (Psi_mj, Psi_mj_c), (Psi_fj, Psi_fj_c) = kinematic_projectors(
            J, normals, N
        )
        for P in (Psi_mo, Psi_fo, Psi_mj, Psi_mj_c, Psi_fj, Psi_fj_c):
            assert_close(P @ P, P)
        assert_close(Psi_fo, (np.eye(6) - Psi_mo).T)  # Ψ_fo = Ψ′_moᵀ
        Nj = joint_constraint_basis(J, N)
        assert_close(Nj.T @ Psi_mj, np.zeros((Nj.shape[1], 4)))  # Eq. 4.3.20
        assert_close(Psi_fj, Nj @ Nj.T @ Psi_fj)  # Eq. 4.3.21: range in 𝒩_j
        kernel = np.eye(4) - pseudo_inverse(J) @ J
        assert_close(Psi_fj, Psi_mj_c.T + kernel)  # Ψ_fj = Ψ′_mjᵀ + (I − J†J)


@PROPERTY
@given(seed=seeds, shape=st.sampled_from([(6, 4), (6, 7), (6, 3)]), rank_drop=st.booleans())
def test_theorem_before_eq_4_3_13(seed, shape, rank_drop):
    """Properties 1–3 on random Jacobians (fewer, more joints than six; rank-deficient ones
    with a non-trivial Ker J): Ψ_mj fixes Q₁ ⊕ Ker J, annihilates Q₂, and I − Ψ_mj = Ψ′_mj."""
    rng = np.random.default_rng(seed)
    J = rng.standard_normal(shape)
    if rank_drop:
        J[:, -1] = J[:, :-1] @ rng.standard_normal(shape[1] - 1)
    normals = np.array([unit(rng)])
    N = point_contact_basis(rng.uniform(-1.0, 1.0, (1, 3)), normals)
    J_pinv = pseudo_inverse(J)
    T0 = reachable_complement(translation_complement(normals), J, J_pinv)
    b = contact_bases(N, T0)
    Psi_mo = operational_motion_projector(b)
    Psi_mj, Psi_mj_c = joint_motion_projector(J, Psi_mo)
    # Q₁ = J̃⁻¹(T ∩ Image J), Q₂ = J̃⁻¹(T′ ∩ Image J) (Eqs. 4.3.10–4.3.12), Ker J
    row_space = np.linalg.svd(J)[2][: np.linalg.matrix_rank(J)].T  # basis of Ker(J)^⊥
    A = N.T @ J @ row_space
    Q1 = row_space @ np.linalg.svd(A)[2][np.linalg.matrix_rank(A) :].T
    Q2 = J_pinv @ b.T_prime
    kernel = np.linalg.svd(J)[2][np.linalg.matrix_rank(J) :].T
    assert_close(J @ Q1 - Psi_mo @ J @ Q1, np.zeros_like(J @ Q1))  # J Q₁ ⊂ T
    x = Q1 @ rng.standard_normal(Q1.shape[1]) + kernel @ rng.standard_normal(kernel.shape[1])
    assert_close(Psi_mj @ x, x)  # property 1
    assert_close(Psi_mj @ Q2, np.zeros_like(Q2))  # property 2
    assert_close(np.eye(shape[1]) - Psi_mj, Psi_mj_c)  # property 3
    assert_close(Psi_mj @ Psi_mj, Psi_mj)


@PROPERTY
@given(seed=seeds)
def test_ours_equals_psi_mo_for_identity_jacobian_and_fishers_does_not(seed):
    """Eqs. 4.3.18–4.3.19 for a Cartesian robot with a spherical wrist (J = I₆)."""
    rng = np.random.default_rng(seed)
    normals = np.array([unit(rng)])
    point = rng.uniform(0.2, 1.0, 3)
    point -= (point @ normals[0]) * normals[0] - 0.3 * unit(rng)  # p × n ≠ 0
    N = point_contact_basis(point, normals)
    J = np.eye(6)
    b = contact_bases(N, translation_complement(normals))
    Psi_mo = operational_motion_projector(b)
    ours, _ = joint_motion_projector(J, Psi_mo)
    fisher = fisher_motion_projector(J, Psi_mo)
    assert_close(ours, Psi_mo)  # Eq. 4.3.18
    assert_close(fisher @ fisher, fisher)
    assert_close(fisher, fisher.T)  # V diag(I, 0) Vᵀ: an orthogonal projector (Eq. 4.3.19)
    assert np.abs(fisher - Psi_mo).max() > 1e-3  # drifts away from Ψ_mo
    assert np.abs(Psi_mo - Psi_mo.T).max() > 1e-3  # Ψ_mo itself is oblique


@PROPERTY
@given(seed=seeds)
def test_closed_form_projectors_equal_eqs_4_3_13_15_17(seed):
    """The control cycle's closed form (hybrid_projectors) is the general formula."""
    for _, _, _, terms, normals, N in contact_cases(seed):
        J = terms.J
        T0 = translation_complement(normals)
        _, Psi_mo, Psi_fo, (Psi_mj, _), (Psi_fj, _) = kinematic_projectors(J, normals, N)
        fast_m, fast_f = hybrid_projectors(J, N, T0)
        assert_close(fast_m, Psi_mj, 1e-8)
        assert_close(fast_f, Psi_fj, 1e-8)
        fisher_m, fisher_f = hybrid_projectors(J, N, T0, fisher=True)
        assert_close(fisher_m, fisher_motion_projector(J, Psi_mo), 1e-8)
        assert_close(fisher_f, fisher_force_projector(J, Psi_fo), 1e-8)


def test_closed_form_falls_back_at_a_singular_jacobian():
    rng = np.random.default_rng(3)
    J = rng.standard_normal((6, 4))
    J[:, 3] = J[:, 2]  # two parallel joint axes: rank 3
    normals = np.array([unit(rng)])
    N = point_contact_basis(rng.uniform(-1.0, 1.0, (1, 3)), normals)
    Psi_mj, Psi_fj = hybrid_projectors(J, N, translation_complement(normals))
    assert_close(Psi_mj @ Psi_mj, Psi_mj)
    assert_close(Psi_fj @ Psi_fj, Psi_fj)
    assert_close(N.T @ J @ Psi_mj, np.zeros((1, 4)))


def test_fishers_projector_destabilises_the_tangent_motion_on_the_plane():
    """Why the Fisher baseline fails on the §4.4 plane task: restricted to T_j (what the
    constrained dynamics keep, Φ_mj), its motion feedback has a negative eigenvalue, ours is
    the identity there."""
    from wam_sim.scenarios import Q_PLANE, UP

    wam = shared_model("pawn")
    contacts = PointContacts((names.TIP_FRAME,), UP[None])
    gains = Gains(np.ones(4), np.ones(4), np.zeros(4), np.zeros(4))
    eigenvalues = {}
    for projector in ("joint_space", "fisher"):
        law = JointSpaceHybridLaw(wam, gains, wam.effort_limit, contacts, projector)
        law.terms.update(Q_PLANE, np.zeros(4))
        J = law.terms.J
        Psi_m, _ = law.projectors(J)
        Nj = joint_constraint_basis(J, point_contact_basis(law.terms.points, UP[None]))
        Phi = dynamical_projectors(law.terms.H, Nj).motion
        Tj = np.linalg.svd(Nj.T)[2][1:].T
        restricted = np.linalg.lstsq(Tj, Phi @ Psi_m @ Tj, rcond=None)[0]
        eigenvalues[projector] = np.sort(np.linalg.eigvals(restricted).real)
    assert_close(eigenvalues["joint_space"], np.ones(3))
    assert eigenvalues["fisher"][0] < -0.1


@PROPERTY
@given(seed=seeds, m=st.sampled_from([1, 2, 3]), singular=st.booleans())
def test_coupling_is_the_smallest_normalised_singular_value(seed, m, singular):
    rng = np.random.default_rng(seed)
    N, T_prime = rng.standard_normal((6, m)), rng.standard_normal((6, m))
    if singular and m > 1:
        T_prime[:, -1] = T_prime[:, :-1] @ rng.standard_normal(m - 1)
    unit_columns = (N / np.linalg.norm(N, axis=0)).T @ (T_prime / np.linalg.norm(T_prime, axis=0))
    expected = np.linalg.svd(unit_columns, compute_uv=False)[-1]
    assert abs(coupling(N, T_prime) - expected) < 1e-12
