"""The joint-space hybrid motion/force control law of Eq. 4.3.6, and Fisher's variant.

    τ = H (q̈_d + Ψ_mj K_v (q̇_d − q̇) + Ψ_mj K_p (q_d − q))
        + (Jᵀ f̂_cd + Ψ_fj K_i ∫ Jᵀ (f̂_cd − f̂_c) dt) + C                           (4.3.6)

with ``f̂`` the robot-on-environment wrench of the thesis. In this package's sign convention
(``wam_hybrid_control.contact``: ``ŵ = −f̂`` is the wrench the surface exerts on the probe)
the force part reads ``−Jᵀ ŵ_d + Ψ_fj K_i ∫ Jᵀ (ŵ − ŵ_d) dt``.

``K_p, K_v, K_i`` are per-joint (diagonal) gains. Sampling: the wrench measured at ``t_k``
is the response to the torque held over the previous period, so the force error integrated at
cycle ``k`` compares it with the desired wrench of cycle ``k − 1`` (comparing it with cycle
``k``'s would integrate the reference's change over one period, a steady force offset of
``K_i T Δŵ_d``). The force integral has anti-windup (each
joint's ``K_i ∫`` is clamped to ``integral_limit``, and integration stops while the output
saturates), and the torque is saturated at ``torque_limit``. With ``projector="fisher"`` the
kinematic projectors are Fisher and Mujtaba's (Eq. 4.3.17), the baseline of §4.3.2.

Kinematic projectors need a complement ``T′`` (Eqs. 4.3.7–4.3.9): the pure translations along
the contact normals (:func:`~wam_hybrid_control.contact.translation_complement`) made reachable,
``J J† T′₀`` (:func:`~wam_hybrid_control.contact.reachable_complement`), or the always-valid
:func:`~wam_hybrid_control.contact.kinematic_complement` when that is singular.
"""

from __future__ import annotations

import operator
from dataclasses import dataclass

import numpy as np

from wam_description.model import WamModel
from wam_hybrid_control.contact import (
    fill_moments,
    point_contact_basis,
    translation_complement,
    wrench_about_origin,
)
from wam_hybrid_control.projectors import hybrid_projectors
from wam_hybrid_control.terms import ModelTerms

PROJECTORS = ("joint_space", "fisher")


@dataclass(frozen=True)
class PointContacts:
    """Frictionless point contacts: probe frames touching planes with unit normals (base frame).

    One frame and normal for the pawn on a plane (Eq. 4.2.6, §4.4); the two dumbbell spheres
    and the two wall normals for §4.5. The normal forces act through the frames' origins.
    """

    frames: tuple[str, ...]
    normals: np.ndarray  # m×3

    def __post_init__(self) -> None:
        normals = np.atleast_2d(np.asarray(self.normals, dtype=float))
        if normals.shape != (len(self.frames), 3):
            raise ValueError(f"need one 3-vector normal per frame, got shape {normals.shape}")
        lengths = np.linalg.norm(normals, axis=1)
        if not np.all(np.isfinite(normals)) or np.any(np.abs(lengths - 1.0) > 1e-6):
            raise ValueError("contact normals must be finite unit vectors")
        object.__setattr__(self, "normals", normals)


@dataclass(frozen=True)
class Gains:
    """Diagonal gains (one entry per joint, or per twist/wrench component for the
    operational-space law) and the anti-windup bound of the force integral term."""

    kp: np.ndarray  # 1/s²
    kv: np.ndarray  # 1/s
    ki: np.ndarray  # 1/s (force integral)
    integral_limit: np.ndarray  # N·m (N, N·m for the operational-space law): |K_i ∫| bound

    def __post_init__(self) -> None:
        for name in ("kp", "kv", "ki", "integral_limit"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.ndim != 1 or not np.all(np.isfinite(value)) or np.any(value < 0.0):
                raise ValueError(f"gain {name} must be a vector of finite values >= 0")
            object.__setattr__(self, name, value)


class ForceIntegral:
    """``z = ∫ e dt`` with ``|K_i z|`` clamped per component and conditional integration."""

    def __init__(self, ki: np.ndarray, limit: np.ndarray) -> None:
        self.ki = ki
        self.bound = np.divide(limit, ki, out=np.zeros_like(ki), where=ki > 0.0)
        self._lower = -self.bound
        self.value = np.zeros_like(ki)

    def reset(self) -> None:
        self.value[:] = 0.0

    def step(self, error: np.ndarray, dt: float, frozen: bool) -> np.ndarray:
        """Integrate ``error`` over ``dt`` unless ``frozen``; returns ``K_i z``."""
        if not frozen:
            self.value += dt * error
            np.minimum(self.value, self.bound, out=self.value)  # np.clip costs ~10 × more
            np.maximum(self.value, self._lower, out=self.value)
        return self.ki * self.value


@dataclass
class Reference:
    """One sample of the hybrid reference: ``q_d, q̇_d, q̈_d`` and the desired wrench
    ``[f; τ]`` the surface exerts on the probe, its moment about the tip frame's origin
    (``wam_tip``), base axes (zero in free motion), as the ExecuteHybridTrajectory action gives
    it. The laws move it to the base origin with the actual tip position,
    ``ŵ_d = [f; τ + p(q) × f]``, so a pure normal force at the tip is ``λ N(q)`` (Eq. 4.2.6)
    and complies with the contact model (Eq. 4.3.23) at the actual configuration. (Measured
    wrenches are given at the base origin, as ``wam/ft/contact_wrench`` and the simulator's
    ground truth give them.)"""

    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    wrench: np.ndarray


def at_origin(wrench: np.ndarray, point: np.ndarray) -> np.ndarray:
    """A wrench ``[f; τ]`` with its moment about ``point`` moved to the base origin."""
    return wrench_about_origin(wrench[:3], wrench[3:], point)


class HybridLaw:
    """What every hybrid law here shares: gains of one size, the force integral with its
    anti-windup, the previous desired wrench (the one the last measurement answers) and the
    torque saturation. Subclasses implement ``set_contacts`` and ``torque``."""

    def __init__(self, gains: Gains, size: int, torque_limit: np.ndarray, space: str) -> None:
        for name in ("kp", "kv", "ki", "integral_limit"):
            if getattr(gains, name).shape != (size,):
                raise ValueError(f"gain {name} needs {size} {space} values")
        self.gains = gains
        self.torque_limit = np.asarray(torque_limit, dtype=float)
        self._limits = self.torque_limit.tolist()
        self.integral = ForceIntegral(gains.ki, gains.integral_limit)
        self.saturated = False

    def reset(self) -> None:
        """Restart the force integral (before a new reference)."""
        self.integral.reset()
        self.saturated = False
        self._previous_wrench = None

    def previous_wrench(self, ref: Reference) -> np.ndarray:
        """The desired wrench of the previous cycle (the measured one responds to it), and
        remember this cycle's."""
        previous = ref.wrench if self._previous_wrench is None else self._previous_wrench
        self._previous_wrench = ref.wrench
        return previous

    def saturate(self, tau: np.ndarray) -> np.ndarray:
        """``tau`` clamped to ±``torque_limit``; sets :attr:`saturated`."""
        # on Python floats: numpy's any() costs several µs on four values (1 kHz path)
        self.saturated = any(map(operator.gt, map(abs, tau.tolist()), self._limits))
        limit = self.torque_limit
        return np.clip(tau, -limit, limit) if self.saturated else tau


class JointSpaceHybridLaw(HybridLaw):
    """Eq. 4.3.6 on the one WAM model; :meth:`torque` once per control cycle.

    After each call :attr:`saturated` tells whether the torque limit was hit,
    :attr:`acceleration` holds the commanded ``q̈_d + Ψ_mj (K_v ė + K_p e)`` (Eq. 4.3.24),
    :attr:`force_feedback` the integral term ``Ψ_fj K_i ∫ Jᵀ (f̂_cd − f̂_c) dt`` and
    :attr:`motion_projector` / :attr:`force_projector` the ``Ψ_mj`` / ``Ψ_fj`` used.
    """

    def __init__(
        self,
        wam: WamModel,
        gains: Gains,
        torque_limit: np.ndarray,
        contacts: PointContacts | None = None,
        projector: str = "joint_space",
    ) -> None:
        if projector not in PROJECTORS:
            raise ValueError(f"projector must be one of {PROJECTORS}, got {projector!r}")
        super().__init__(gains, wam.nq, torque_limit, "joint")
        self.wam = wam
        self.projector = projector
        self.identity = np.eye(wam.nq)
        self.set_contacts(contacts)

    def set_contacts(self, contacts: PointContacts | None) -> None:
        """Switch the contact model (``None``: free motion); resets the force integral."""
        self.contacts = contacts
        frames = () if contacts is None else contacts.frames
        self.terms = ModelTerms(self.wam, points=frames)
        if contacts is not None:
            self._translations = translation_complement(contacts.normals)
            self._N = point_contact_basis(np.zeros((len(frames), 3)), contacts.normals)
        self.motion_projector = self.identity
        self.force_projector = self.identity
        self.acceleration = np.zeros(self.wam.nq)
        self.force_feedback = np.zeros(self.wam.nq)
        self.reset()

    def projectors(self, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(Ψ_mj, Ψ_fj)`` at the contact points of the last :meth:`ModelTerms.update`."""
        fill_moments(self._N, self.terms.points)
        return hybrid_projectors(J, self._N, self._translations, self.projector == "fisher")

    def torque(
        self, q: np.ndarray, v: np.ndarray, ref: Reference, wrench: np.ndarray, dt: float
    ) -> np.ndarray:
        """Joint torque of Eq. 4.3.6 at state ``(q, q̇)`` with the measured contact wrench
        ``wrench`` (surface on probe, base axes, moment about the base origin) and time step
        ``dt`` (s)."""
        terms, gains = self.terms, self.gains
        terms.update(q, v)
        H, C, J = terms.H, terms.C, terms.J
        feedback = gains.kv * (ref.v - v) + gains.kp * (ref.q - q)
        if self.contacts is None:
            self.acceleration = ref.a + feedback
            tau = H @ self.acceleration + C
        else:
            Psi_m, Psi_f = self.projectors(J)
            self.motion_projector, self.force_projector = Psi_m, Psi_f
            J_tip = terms.J_point.T  # Jᵀ of wrenches about the tip (ModelTerms)
            error = J.T @ wrench - J_tip @ self.previous_wrench(ref)
            self.force_feedback = Psi_f @ self.integral.step(error, dt, self.saturated)
            self.acceleration = ref.a + Psi_m @ feedback
            tau = H @ self.acceleration + C - J_tip @ ref.wrench + self.force_feedback
        return self.saturate(tau)
