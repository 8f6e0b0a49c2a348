"""The operational-space hybrid law of §4.1 (category 3: task-space servoing with inverse
dynamics), the baseline the joint-space law of Eq. 4.3.6 is compared with.

    â* = â_d + Ψ_mo (K_v (v̂_d − v̂) + K_p ξ),      ξ = log(M_d M⁻¹)  (world twist)
    τ  = Jᵀ Λ (â* − J̇ q̇) + C + Jᵀ (f̂_cd + Ψ_fo K_i ∫ (f̂_cd − f̂_c) dt),

the PID-like servo producing a 6-dim acceleration that the task-space inertia turns into a drive
wrench [37]. For the 4-DOF WAM the operational-space inertia ``H_o = J⁻ᵀ H J⁻¹`` does not exist
(Eq. 4.2.21); ``Λ = (J H⁻¹ Jᵀ)†`` is the inertia on the directions the arm controls,
``Image(J)``, and with ``J`` of full column rank ``Jᵀ Λ = H J†`` (so the law asks for the
least-squares joint acceleration of ``â*``). The reference is the same joint reference as the
joint-space law's, mapped to the task space: ``v̂_d = J(q_d) q̇_d``, ``â_d = J(q_d) q̈_d +
J̇(q_d, q̇_d) q̇_d`` and the pose of ``q_d``. The force error is sampled as in the joint-space
law (the measured wrench against the previous cycle's desired wrench). Gains are per
twist/wrench component (6 each); the sign convention is ``wam_hybrid_control.contact``'s
(``ŵ = −f̂``).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from wam_description.model import WamModel
from wam_hybrid_control.contact import (
    contact_bases,
    point_contact_basis,
    task_complement,
    translation_complement,
)
from wam_hybrid_control.hybrid_law import (
    Gains,
    HybridLaw,
    PointContacts,
    Reference,
    at_origin,
)
from wam_hybrid_control.projectors import (
    operational_force_projector,
    operational_motion_projector,
    pseudo_inverse,
)
from wam_hybrid_control.terms import ModelTerms


class OperationalSpaceHybridLaw(HybridLaw):
    """Category-3 operational-space hybrid law on the one WAM model (same interface as
    :class:`~wam_hybrid_control.hybrid_law.JointSpaceHybridLaw`; :attr:`acceleration` is the
    commanded joint acceleration ``J† (â* − J̇ q̇)``)."""

    def __init__(
        self,
        wam: WamModel,
        gains: Gains,
        torque_limit: np.ndarray,
        contacts: PointContacts | None = None,
    ) -> None:
        super().__init__(gains, 6, torque_limit, "task-space")
        self.wam = wam
        self.set_contacts(contacts)

    def set_contacts(self, contacts: PointContacts | None) -> None:
        self.contacts = contacts
        frames = () if contacts is None else contacts.frames
        self.terms = ModelTerms(self.wam, points=frames)
        self.desired = ModelTerms(self.wam)
        self.acceleration = np.zeros(self.wam.nq)
        self.reset()

    def projectors(self, J: np.ndarray, J_pinv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(Ψ_mo, Ψ_fo)`` (Eq. 4.3.9) at the contact points of the last update."""
        contacts = self.contacts
        N = point_contact_basis(self.terms.points, contacts.normals)
        T0 = translation_complement(contacts.normals)
        bases = contact_bases(N, task_complement(N, J, J_pinv, T0))
        return operational_motion_projector(bases), operational_force_projector(bases)

    def torque(
        self, q: np.ndarray, v: np.ndarray, ref: Reference, wrench: np.ndarray, dt: float
    ) -> np.ndarray:
        terms, desired, gains = self.terms, self.desired, self.gains
        terms.update(q, v, time_variation=True)
        desired.update(ref.q, ref.v, time_variation=True)
        J = terms.J
        twist_error = desired.J @ ref.v - J @ v
        pose_error = pin.log6(desired.placement() * terms.placement().inverse()).vector
        a_d = desired.J @ ref.a + desired.J_dot @ ref.v
        feedback = gains.kv * twist_error + gains.kp * pose_error
        J_pinv = pseudo_inverse(J)
        if self.contacts is None:
            a_star = a_d + feedback
            force = np.zeros(6)
        else:
            Psi_mo, Psi_fo = self.projectors(J, J_pinv)
            a_star = a_d + Psi_mo @ feedback
            error = wrench - at_origin(self.previous_wrench(ref), terms.position)
            integral = self.integral.step(error, dt, self.saturated)
            force = -at_origin(ref.wrench, terms.position) + Psi_fo @ integral
        self.acceleration = J_pinv @ (a_star - terms.J_dot @ v)
        return self.saturate(terms.H @ self.acceleration + terms.C + J.T @ force)
