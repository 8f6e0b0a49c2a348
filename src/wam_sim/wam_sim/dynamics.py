"""Free and contact-constrained forward dynamics of the WAM, and their time integration.

Free motion: ``H(q) q̈ + C(q, q̇) q̇ + g(q) = τ`` (Eq. 4.2.8 of ``wam_description.model``),
solved by Pinocchio's ABA (drive-train armature included).

Rigid frictionless contacts (Eqs. 4.2.18–4.2.19): the active contacts' rows ``N_jᵀ`` and drifts
``Ṅ_jᵀ q̇`` (``wam_sim.contact``) constrain ``N_jᵀ q̈ + Ṅ_jᵀ q̇ = −2ω φ̇ − ω² φ`` (Baumgarte drift
stabilisation of the gap ``φ`` at natural frequency ``ω``, critically damped), and

    λ = −(N_jᵀ H⁻¹ N_j)⁻¹ (N_jᵀ H⁻¹ (τ − C) + Ṅ_jᵀ q̇ + 2ω φ̇ + ω² φ),
    q̈ = H⁻¹ (τ − C + N_j λ),

which is Eq. 4.2.19 with ``α' = −λ`` and the stabilisation added to the drift. Contacts are
unilateral: among the contacts touching (``φ ≤`` a small tolerance) the active set
solves the linear complementarity problem ``λ ≥ 0``, ``φ̈* ≥ 0``, ``λᵀ φ̈* = 0`` (``φ̈*`` the
stabilised gap acceleration ``φ̈ + 2ω φ̇ + ω² φ``), in closed form (at most two contacts).
A contact that touches while approaching gets a plastic impact: the velocity jump
``H⁻¹ N_j Λ`` with ``Λ ≥ 0`` that stops it (same complementarity problem on velocities).

Compliant contacts: ``λ = max(0, −k φ − c φ̇)`` while ``φ < 0`` (a spring–damper normal force).

Integration: classical RK4 over the control period with ``substeps`` sub-steps, the drive
torque held over the period (zero-order hold, like the card's DAC), joint friction and the
joint stops (``wam_sim.joint_stops``) evaluated at each stage, and impacts applied at the start
of a sub-step (so a state at the end of a period is the one just before any impact it carries).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from wam_sim.actuators import JointFriction
from wam_sim.contact import ContactKind, ContactKinematics, Environment
from wam_sim.joint_stops import JointStops

TOUCH_TOLERANCE = 1e-5  # m: a contact closer than this (and not separating) may carry force
SEPARATION_RATE = 1e-6  # m/s: a touching contact closing faster than this has an impact
COMPLEMENTARITY_TOLERANCE = 1e-9


def model_with_gravity(model: pin.Model, gravity_on: bool) -> pin.Model:
    """A copy of ``model`` with gravity kept (``True``) or set to zero (``False``)."""
    copy = pin.Model(model)
    if not gravity_on:
        copy.gravity.linear = np.zeros(3)
    return copy


def solve_unilateral(A: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``λ ≥ 0`` with ``w = A λ + c ≥ 0`` and ``λᵀ w = 0`` for one or two contacts.

    The linear complementarity problem of unilateral frictionless contacts (``A`` positive
    definite), solved in closed form by trying the active sets {both}, {first}, {second},
    {none}: for a positive definite ``A`` exactly one is consistent.
    """
    if len(c) == 1:
        return np.array([max(-c[0] / A[0, 0], 0.0)])
    a, b, d = float(A[0, 0]), float(A[0, 1]), float(A[1, 1])
    c0, c1 = float(c[0]), float(c[1])
    tol = COMPLEMENTARITY_TOLERANCE
    det = a * d - b * b
    l0, l1 = (b * c1 - d * c0) / det, (b * c0 - a * c1) / det
    if l0 >= -tol and l1 >= -tol:
        return np.array([max(l0, 0.0), max(l1, 0.0)])
    if -c0 / a >= 0.0 and c1 - b * c0 / a >= -tol * (1.0 + abs(c1)):
        return np.array([-c0 / a, 0.0])
    if -c1 / d >= 0.0 and c0 - b * c1 / d >= -tol * (1.0 + abs(c0)):
        return np.array([0.0, -c1 / d])
    return np.zeros(2)


class ContactDynamics:
    """Joint accelerations and contact forces for given joint torques (Eqs. 4.2.18–4.2.19).

    After each :meth:`acceleration`, :attr:`forces` holds the normal force ``λ`` (N) of every
    contact of the environment (zero when not in contact).
    """

    def __init__(self, model: pin.Model, baumgarte_frequency: float) -> None:
        self.model = model
        self.data = model.createData()
        self.omega = float(baumgarte_frequency)
        self.approaching = False
        self.set_environment(Environment())

    def set_environment(self, environment: Environment) -> None:
        self.environment = environment
        self.contacts = ContactKinematics(self.model, environment)
        self.forces = np.zeros(environment.count)
        w, identity = self.omega, np.eye(environment.count)
        self._stabilisation = np.hstack([2.0 * w * identity, w * w * identity, identity])

    def stabilised_drift(self) -> np.ndarray:
        """``Ṅ_jᵀ q̇ + 2ω φ̇ + ω² φ`` of the contacts last evaluated."""
        return self._stabilisation.dot(self.contacts.state)

    def constrained_acceleration(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, active: list[int]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Eq. 4.2.19 with the contacts ``active`` held bilaterally: ``(q̈, λ_active)``."""
        a_free = pin.aba(self.model, self.data, q, v, tau).copy()
        self.contacts.evaluate(self.data, q, v)
        G = self.contacts.rows[active]
        HinvG = pin.computeMinverse(self.model, self.data, q) @ G.T
        lam = -np.linalg.solve(G @ HinvG, G @ a_free + self.stabilised_drift()[active])
        return a_free + HinvG @ lam, lam

    def acceleration(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """q̈ with unilateral contacts (rigid: complementarity; compliant: spring–damper).

        Also sets :attr:`approaching`: a rigid contact touches while closing (needs
        :meth:`impact` before this acceleration is meaningful).
        """
        self.approaching = False
        if self.environment.count == 0:
            return pin.aba(self.model, self.data, q, v, tau).copy()
        contacts = self.contacts
        contacts.evaluate(self.data, q, v)
        if self.environment.kind is ContactKind.COMPLIANT:
            return self._compliant_acceleration(q, v, tau)
        gap, rate = contacts.gap.tolist(), contacts.gap_rate.tolist()
        touching = [i for i, g in enumerate(gap) if g <= TOUCH_TOLERANCE]
        self.approaching = any(rate[i] < -SEPARATION_RATE for i in touching)
        if not touching:
            self.forces[:] = 0.0
            return pin.aba(self.model, self.data, q, v, tau).copy()
        rows, drift = contacts.rows, self.stabilised_drift()
        if len(touching) < len(gap):
            rows, drift = rows[touching], drift[touching]
        # Usually every touching contact pushes: then the bilateral KKT solution (Pinocchio's
        # forwardDynamics on the terms evaluate computed) is the complementarity solution.
        # Otherwise solve the LCP.
        a = pin.forwardDynamics(self.model, self.data, tau, rows, drift, 0.0)
        lam = self.data.lambda_c.tolist()
        if all(f >= 0.0 for f in lam):
            self._store_forces(touching, lam)
            return a.copy()
        a_free = pin.aba(self.model, self.data, q, v, tau).copy()
        HinvG = pin.computeMinverse(self.model, self.data, q) @ rows.T
        lam = solve_unilateral(rows @ HinvG, rows @ a_free + drift)
        self._store_forces(touching, lam)
        return a_free + HinvG @ lam

    def _store_forces(self, touching: list[int], lam: list[float] | np.ndarray) -> None:
        """:attr:`forces` ← ``λ`` on the touching contacts, zero on the others."""
        if len(touching) == len(self.forces):
            self.forces[:] = lam
        else:
            self.forces[:] = 0.0
            self.forces[touching] = lam

    def _compliant_acceleration(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        env, c = self.environment, self.contacts
        push = -env.stiffness * c.gap - env.damping * c.gap_rate
        self.forces[:] = np.where(c.gap < 0.0, np.maximum(push, 0.0), 0.0)
        return pin.aba(self.model, self.data, q, v, tau + c.rows.T @ self.forces).copy()

    def impact(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Velocity after the plastic impact of the rigid contacts touching at ``q``.

        Uses the contacts as evaluated by the last :meth:`acceleration` at ``(q, v)``.
        """
        touching = np.flatnonzero(self.contacts.gap <= TOUCH_TOLERANCE)
        rows = self.contacts.rows[touching]
        HinvG = pin.computeMinverse(self.model, self.data, q) @ rows.T
        return v + HinvG @ solve_unilateral(rows @ HinvG, rows @ v)


@dataclass(frozen=True)
class Sample:
    """Joint accelerations, contact forces ``λ`` and contact centres at one instant."""

    accelerations: np.ndarray
    forces: np.ndarray
    centres: np.ndarray


class Integrator:
    """RK4 over one control period with sub-steps; drive torque held, friction per stage."""

    def __init__(
        self,
        dynamics: ContactDynamics,
        period: float,
        substeps: int,
        friction: JointFriction,
        stops: JointStops,
    ) -> None:
        if not (np.isfinite(period) and period > 0.0):
            raise ValueError(f"control period must be > 0 s, got {period}")
        if substeps < 1:
            raise ValueError(f"substeps must be >= 1, got {substeps}")
        self.dynamics = dynamics
        self.period = float(period)
        self.substeps = int(substeps)
        self.friction = friction
        self.stops = stops

    def derivative(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        if self.friction.enabled:
            tau = tau + self.friction(v)
        if self.stops.engaged(q):
            tau = tau + self.stops.torque(q, v)
        return self.dynamics.acceleration(q, v, tau)

    def sample(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> Sample:
        """Accelerations and contact forces at ``(q, q̇)`` under joint torque ``tau``."""
        a = self.derivative(q, v, tau)
        return Sample(a, self.dynamics.forces.copy(), self.dynamics.contacts.centres.copy())

    def _last_sample(self, a: np.ndarray) -> Sample:
        return Sample(a, self.dynamics.forces.copy(), self.dynamics.contacts.centres.copy())

    def step(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, Sample, Sample]:
        """Integrate one period from ``(q, q̇)`` with torque ``tau``.

        Returns ``(q, q̇)`` at the end of the period, the exact :class:`Sample` at its start
        and the one of the last RK4 stage, which stands for the end of the period (the stage
        state is within O(h²) of it; re-evaluating there would cost a fifth dynamics solve).
        """
        h = self.period / self.substeps
        half, sixth = 0.5 * h, h / 6.0
        start = None
        for _ in range(self.substeps):
            a1 = self.derivative(q, v, tau)
            if self.dynamics.approaching:
                v = self.dynamics.impact(q, v)
                a1 = self.derivative(q, v, tau)
            if start is None:
                start = self._last_sample(a1)
            v2 = v + half * a1
            a2 = self.derivative(q + half * v, v2, tau)
            v3 = v + half * a2
            a3 = self.derivative(q + half * v2, v3, tau)
            v4 = v + h * a3
            a4 = self.derivative(q + h * v3, v4, tau)
            q = q + sixth * (v + 2.0 * (v2 + v3) + v4)
            v = v + sixth * (a1 + 2.0 * (a2 + a3) + a4)
        return q, v, start, self._last_sample(a4)
