"""Free and contact-constrained forward dynamics of the WAM, and their time integration.

Free motion: ``H(q) q̈ + C(q, q̇) q̇ + g(q) = τ`` (Eq. 4.2.8 of ``wam_description.model``),
solved by Pinocchio's ABA (drive-train armature included).

Rigid frictionless contacts (Eqs. 4.2.18–4.2.19): the contacts *in contact* (the active set,
below) with rows ``N_jᵀ`` and drifts ``Ṅ_jᵀ q̇`` (``wam_sim.contact``) constrain
``N_jᵀ q̈ + Ṅ_jᵀ q̇ = −2ω φ̇ − ω² φ`` (Baumgarte drift stabilisation of the gap ``φ`` at natural
frequency ``ω``, critically damped), and

    λ = −(N_jᵀ H⁻¹ N_j)⁻¹ (N_jᵀ H⁻¹ (τ − C) + Ṅ_jᵀ q̇ + 2ω φ̇ + ω² φ),
    q̈ = H⁻¹ (τ − C + N_j λ),

which is Eq. 4.2.19 with ``α' = −λ`` and the stabilisation added to the drift. Contacts are
unilateral: the active set solves the linear complementarity problem ``λ ≥ 0``, ``φ̈* ≥ 0``,
``λᵀ φ̈* = 0`` (``φ̈*`` the stabilised gap acceleration ``φ̈ + 2ω φ̇ + ω² φ``), in closed form
(at most two contacts).

Active set (event-driven time stepping): a contact enters the set only at ``φ ≤ 0`` (so no
surface pushes a probe that is above it), stays while ``φ ≤`` :data:`HOLD_TOLERANCE` (the
numerical zero of the stabilised constraint) and leaves when it separates. Within a sub-step
the set is fixed. When a free contact's gap turns negative during a sub-step, the instant of
contact is located (Illinois regula falsi on the gap, to :data:`IMPACT_TOLERANCE`), the impact
is applied there and the rest of the sub-step is integrated with the contact active.

Impacts (Newton's law with restitution coefficient ``e``, ``0`` plastic by default): the
velocity jump ``H⁻¹ N_j Λ`` with impulses ``Λ ≥ 0`` such that ``N_jᵀ q̇⁺ + e N_jᵀ q̇⁻ ≥ 0``,
complementary to ``Λ`` (same closed-form LCP, on velocities); impacts slower than
:data:`RESTITUTION_SPEED` are plastic.

Compliant contacts: ``λ = max(0, −k φ − c φ̇)`` while ``φ < 0`` (a spring–damper normal force).

Integration: classical RK4 over the control period with sub-steps, the drive torque held over
the period (zero-order hold, like the card's DAC), joint friction and the joint stops
(``wam_sim.joint_stops``) evaluated at each stage.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from wam_sim.actuators import JointFriction
from wam_sim.contact import ContactKind, ContactKinematics, Environment
from wam_sim.joint_stops import JointStops

HOLD_TOLERANCE = 1e-9  # m: a contact in contact stays so while its gap is below this
IMPACT_TOLERANCE = 1e-10  # m: an impact is located where the gap is in [−this, 0]
IMPACT_ITERATIONS = 60
SEPARATION_RATE = 1e-6  # m/s: a contact in contact closing faster than this has an impact
RESTITUTION_SPEED = 1e-3  # m/s: slower impacts are plastic (no Zeno chain of tiny bounces)
COMPLEMENTARITY_TOLERANCE = 1e-9
SINGULAR_DETERMINANT = 1e-12  # relative: two contact rows this close to dependent
NO_WRENCH = np.zeros(6)  # the contact wrench without contacts (read-only, shared)
NO_WRENCH.setflags(write=False)


def model_with_gravity(model: pin.Model, gravity_on: bool) -> pin.Model:
    """A copy of ``model`` with gravity kept (``True``) or set to zero (``False``)."""
    copy = pin.Model(model)
    if not gravity_on:
        copy.gravity.linear = np.zeros(3)
    return copy


def solve_unilateral(A: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``λ ≥ 0`` with ``w = A λ + c ≥ 0`` and ``λᵀ w = 0`` for one or two contacts.

    The linear complementarity problem of unilateral frictionless contacts (``A`` positive
    semi-definite), solved in closed form by trying the active sets {both}, {first},
    {second}, {none}: for a positive definite ``A`` exactly one is consistent. With
    (nearly) dependent rows the both-active set is skipped: one contact then carries the load.
    """
    if len(c) == 1:
        return np.array([max(-c[0] / A[0, 0], 0.0)])
    a, b, d = float(A[0, 0]), float(A[0, 1]), float(A[1, 1])
    c0, c1 = float(c[0]), float(c[1])
    tol = COMPLEMENTARITY_TOLERANCE
    det = a * d - b * b
    if det > SINGULAR_DETERMINANT * a * d:
        l0, l1 = (b * c1 - d * c0) / det, (b * c0 - a * c1) / det
        if l0 >= -tol and l1 >= -tol:
            return np.array([max(l0, 0.0), max(l1, 0.0)])
    if -c0 / a >= 0.0 and c1 - b * c0 / a >= -tol * (1.0 + abs(c1)):
        return np.array([-c0 / a, 0.0])
    if -c1 / d >= 0.0 and c0 - b * c1 / d >= -tol * (1.0 + abs(c0)):
        return np.array([0.0, -c1 / d])
    return np.zeros(2)


def _independent(rows: np.ndarray) -> bool:
    """Whether two constraint rows are linearly independent (not a slot exactly as wide as
    the dumbbell, or a plane under both spheres of a beam along its normal)."""
    a, b, d = rows[0].dot(rows[0]), rows[0].dot(rows[1]), rows[1].dot(rows[1])
    return a * d - b * b > SINGULAR_DETERMINANT * a * d


@dataclass(frozen=True)
class Impact:
    """One impact within a cycle: when (s after the cycle's start), where and how hard."""

    time: float  # s after t_k
    positions: np.ndarray
    velocities_before: np.ndarray
    velocities_after: np.ndarray
    impulses: np.ndarray  # Λ of every contact of the environment, N·s


class ContactDynamics:
    """Joint accelerations and contact forces for given joint torques (Eqs. 4.2.18–4.2.19).

    After each :meth:`acceleration`, :attr:`forces` holds the normal force ``λ`` (N) of every
    contact of the environment (zero when not in contact). :attr:`in_contact` is the rigid
    active set (one flag per contact).
    """

    def __init__(self, model: pin.Model, baumgarte_frequency: float) -> None:
        self.model = model
        self.data = model.createData()
        self.omega = float(baumgarte_frequency)
        self.restitution = 0.0
        self.set_environment(Environment())

    def set_baumgarte_frequency(self, omega: float) -> None:
        """Natural frequency ω (rad/s) of the drift stabilisation."""
        self.omega = float(omega)
        self.set_environment(self.environment, keep_contacts=True)

    def set_environment(self, environment: Environment, keep_contacts: bool = False) -> None:
        in_contact = self.in_contact.copy() if keep_contacts else None
        self.environment = environment
        self.contacts = ContactKinematics(self.model, environment)
        self.forces = np.zeros(environment.count)
        self.in_contact = np.zeros(environment.count, dtype=bool)
        self._in_contact: list[bool] = [False] * environment.count
        self._active: list[int] = []
        self._all_active = environment.count == 0
        self._rows_independent: bool | None = None
        self._bilateral = False
        #: whether the environment has no contacts
        self.free = environment.count == 0
        self._compliant = not self.free and environment.kind is ContactKind.COMPLIANT
        #: whether the environment's contacts are rigid (complementarity, impacts)
        self.rigid = not (self.free or self._compliant)
        w, identity = self.omega, np.eye(environment.count)
        # [φ; Ṅ_jᵀ q̇; φ̇] ↦ Ṅ_jᵀ q̇ + 2ω φ̇ + ω² φ
        self._stabilisation = np.hstack([w * w * identity, identity, 2.0 * w * identity])
        if in_contact is not None:
            self.set_active(in_contact)

    def set_active(self, in_contact) -> None:
        """Fix the rigid active set (for the stages of a sub-step)."""
        self.in_contact[:] = in_contact
        self._in_contact = self.in_contact.tolist()
        self._active = np.flatnonzero(self.in_contact).tolist()
        self._all_active = len(self._active) == len(self._in_contact)
        self._reset_rank()

    def _reset_rank(self) -> None:
        """Forget the active rows' rank (checked again at the next :meth:`acceleration`);
        one active contact has independent rows, so the bilateral fast path holds at once."""
        single = len(self._active) == 1
        self._rows_independent = True if single else None
        self._bilateral = self.rigid and single and self._all_active

    def update_active_set(self, q: np.ndarray, v: np.ndarray) -> bool:
        """Active set at ``q``: entered at ``φ ≤ 0``, kept while ``φ ≤ HOLD_TOLERANCE``.

        With a contact in contact, the gaps come from :meth:`ContactKinematics.evaluate` at
        ``(q, q̇)``, whose terms the next :meth:`acceleration` at that state reuses (returns
        ``True``); otherwise from forward kinematics only (returns ``False``).
        """
        self._reset_rank()
        evaluated = bool(self._active)
        if evaluated:
            self.contacts.evaluate(self.data, q, v)
            gap = self.contacts.gap.tolist()
        else:
            gap = self.contacts.gaps_at(self.data, q)
        was = self._in_contact
        now = [g <= 0.0 or (w and g <= HOLD_TOLERANCE) for g, w in zip(gap, was, strict=True)]
        if now != was:
            self.set_active(now)
        return evaluated

    def free_gap(self, q: np.ndarray) -> float:
        """Smallest gap at ``q`` of the contacts not in contact (``inf`` if none)."""
        if all(self._in_contact):
            return np.inf
        gap = self.contacts.gaps_at(self.data, q)
        return min(g for g, w in zip(gap, self._in_contact, strict=True) if not w)

    def approaching(self) -> bool:
        """Whether a contact in the active set closes (as last evaluated): needs an impact."""
        rate = self.contacts.gap_rate
        return any(rate[i] < -SEPARATION_RATE for i in self._active)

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

    def acceleration(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, evaluated: bool = False
    ) -> np.ndarray:
        """q̈ with unilateral contacts (rigid: complementarity on the active set; compliant:
        spring–damper). ``evaluated``: the contact terms at ``(q, q̇)`` are already in
        :attr:`data` (see :meth:`update_active_set`)."""
        if self.free:
            return pin.aba(self.model, self.data, q, v, tau).copy()
        contacts = self.contacts
        if self._bilateral:  # every contact in the active set, independent rows
            if not evaluated:
                contacts.evaluate(self.data, q, v)
            drift = self._stabilisation.dot(contacts.state)
            return self._kkt_acceleration(q, v, tau, contacts.rows, drift)
        if self.rigid and not self._active:
            self.forces[:] = 0.0
            return pin.aba(self.model, self.data, q, v, tau).copy()
        if not evaluated:
            contacts.evaluate(self.data, q, v)
        if self._compliant:
            return self._compliant_acceleration(q, v, tau)
        rows, drift = contacts.rows, self._stabilisation.dot(contacts.state)
        if not self._all_active:
            rows, drift = rows[self._active], drift[self._active]
        if self._rows_independent is None:  # once per sub-step: the rank does not change within
            self._rows_independent = _independent(rows)
            self._bilateral = self._rows_independent and self._all_active
        if self._rows_independent:
            return self._kkt_acceleration(q, v, tau, rows, drift)
        return self._lcp_acceleration(q, v, tau, rows, drift)

    def _kkt_acceleration(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, rows: np.ndarray, drift: np.ndarray
    ) -> np.ndarray:
        """Eq. 4.2.19 on the active rows by Pinocchio's KKT solve (``forwardDynamics`` on the
        terms :meth:`ContactKinematics.evaluate` left in :attr:`data`): the complementarity
        solution when every active contact pushes (the usual case), else the LCP's."""
        a = pin.forwardDynamics(self.model, self.data, tau, rows, drift, 0.0)
        lam = self.data.lambda_c.tolist()
        if min(lam) >= 0.0:  # (a NaN here makes q̈ NaN, which the step rejects)
            self._store_forces(self._active, lam)
            return a.copy()
        return self._lcp_acceleration(q, v, tau, rows, drift)

    def _lcp_acceleration(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, rows: np.ndarray, drift: np.ndarray
    ) -> np.ndarray:
        """Eq. 4.2.19 with the active set of the LCP (:func:`solve_unilateral`)."""
        a_free = pin.aba(self.model, self.data, q, v, tau).copy()
        HinvG = pin.computeMinverse(self.model, self.data, q) @ rows.T
        lam = solve_unilateral(rows @ HinvG, rows @ a_free + drift)
        self._store_forces(self._active, lam)
        return a_free + HinvG @ lam

    def _store_forces(self, active: list[int], lam: list[float] | np.ndarray) -> None:
        """:attr:`forces` ← ``λ`` on the active contacts, zero on the others."""
        if self._all_active:
            self.forces[:] = lam
        else:
            self.forces[:] = 0.0
            self.forces[active] = lam

    def _compliant_acceleration(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        env, c = self.environment, self.contacts
        push = -env.stiffness * c.gap - env.damping * c.gap_rate
        self.forces[:] = np.where(c.gap < 0.0, np.maximum(push, 0.0), 0.0)
        return pin.aba(self.model, self.data, q, v, tau + c.rows.T @ self.forces).copy()

    def impact(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(q̇⁺, Λ)``: velocity after the impact of the active contacts at ``q``, and the
        impulses of every contact (N·s; zero off the active set).

        Uses the contacts as evaluated last at ``(q, q̇)``.
        """
        active = self._active
        rows = self.contacts.rows[active]
        HinvG = pin.computeMinverse(self.model, self.data, q) @ rows.T
        closing = rows @ v
        bounce = np.where(closing < -RESTITUTION_SPEED, 1.0 + self.restitution, 1.0)
        impulse = solve_unilateral(rows @ HinvG, bounce * closing)
        impulses = np.zeros(len(self.forces))
        impulses[active] = impulse
        return v + HinvG @ impulse, impulses

    def effective_masses(self, q: np.ndarray) -> np.ndarray:
        """``1 / (N_jᵀ H⁻¹ N_j)`` of each contact at ``q`` (kg): the mass a surface feels."""
        self.contacts.evaluate(self.data, q, np.zeros_like(q))
        rows = self.contacts.rows
        Hinv = pin.computeMinverse(self.model, self.data, q)
        return 1.0 / np.einsum("ij,jk,ik->i", rows, Hinv, rows)


class Sample(NamedTuple):
    """Joint accelerations, contact forces ``λ`` and contact centres at one instant, and the
    contact forces as one wrench ``Σᵢ λᵢ Nᵢ`` (Eq. 4.2.6) at the base origin, base axes."""

    accelerations: np.ndarray
    forces: np.ndarray
    centres: np.ndarray
    wrench: np.ndarray


class Step(NamedTuple):
    """One control period integrated: end state, samples at both ends, the impacts within."""

    positions: np.ndarray
    velocities: np.ndarray
    start_velocities: np.ndarray  # q̇ at t_k⁺ (after an impact at t_k itself)
    start: Sample
    end: Sample
    impacts: tuple[Impact, ...]


def rk4_coefficients(h: float) -> np.ndarray:
    """Classical RK4 for ``q̈ = f(q, q̇)`` on the rows ``[q, q̇, q̈₁, q̈₂, q̈₃, q̈₄]``: the 2×6
    matrices giving ``[q; q̇]`` at stages 2, 3, 4 and at the end of a step of length ``h``.

    With ``k_i = [q̇_i; q̈_i]``: ``q̇₂ = q̇ + h/2 q̈₁``, ``q̇₃ = q̇ + h/2 q̈₂``, ``q̇₄ = q̇ + h q̈₃``,
    so ``q₃ = q + h/2 q̇ + h²/4 q̈₁``, ``q₄ = q + h q̇ + h²/2 q̈₂`` and the step
    ``q⁺ = q + h q̇ + h²/6 (q̈₁ + q̈₂ + q̈₃)``, ``q̇⁺ = q̇ + h/6 (q̈₁ + 2 q̈₂ + 2 q̈₃ + q̈₄)``.
    """
    half, sq = 0.5 * h, h * h
    return np.array(
        [
            [[1.0, half, 0.0, 0.0, 0.0, 0.0], [0.0, 1.0, half, 0.0, 0.0, 0.0]],
            [[1.0, half, sq / 4.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, half, 0.0, 0.0]],
            [[1.0, h, 0.0, sq / 2.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0, h, 0.0]],
            [
                [1.0, h, sq / 6.0, sq / 6.0, sq / 6.0, 0.0],
                [0.0, 1.0, h / 6.0, h / 3.0, h / 3.0, h / 6.0],
            ],
        ]
    )


class Integrator:
    """RK4 over one control period with sub-steps; drive torque held, friction per stage,
    rigid impacts located within the sub-step."""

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
        self.friction = friction
        self.stops = stops
        self._stages = np.zeros((6, dynamics.model.nv))
        # the states [q; q̇] of stages 2–4, and views of their rows
        self._stage_states = np.zeros((3, 2, dynamics.model.nv))
        self._stage_rows = [(x[0], x[1]) for x in self._stage_states]
        self.substeps = substeps

    @property
    def substeps(self) -> int:
        """RK4 sub-steps per control period."""
        return self._substeps

    @substeps.setter
    def substeps(self, substeps: int) -> None:
        self._substeps = int(substeps)
        self._h = self.period / self._substeps
        self._coefficients = rk4_coefficients(self._h)

    def derivative(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, evaluated: bool = False
    ) -> np.ndarray:
        if self.friction.enabled:
            tau = tau + self.friction(v)
        if self.stops.engaged(q):
            tau = tau + self.stops.torque(q, v)
        return self.dynamics.acceleration(q, v, tau, evaluated)

    def sample(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> Sample:
        """Accelerations and contact forces at ``(q, q̇)`` under joint torque ``tau``."""
        a = self.derivative(q, v, tau)
        return self._last_sample(a)

    def _last_sample(self, a: np.ndarray) -> Sample:
        dyn = self.dynamics
        if dyn.free:  # empty forces and centres (nothing to copy), the shared zero wrench
            return Sample(a, dyn.forces, dyn.contacts.centres, NO_WRENCH)
        forces, contacts = dyn.forces.copy(), dyn.contacts
        return Sample(a, forces, contacts.centres.copy(), contacts.wrench_at_centres(forces))

    def _rk4(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float, a1: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One RK4 step of length ``h`` from ``(q, q̇)`` with first stage ``a1``; also
        returns the last stage's acceleration.

        The classical RK4 stages of ``ẋ = [q̇; q̈]`` written on the rows ``[q, q̇, q̈₁ … q̈₄]``
        of :attr:`_stages`: each stage state, and the result, is one product with the
        coefficients of :func:`rk4_coefficients` (few small array operations per stage).
        """
        stages = self._stages
        coefficients = self._coefficients if h == self._h else rk4_coefficients(h)
        stages[0], stages[1], stages[2] = q, v, a1
        for k, (q_k, v_k) in enumerate(self._stage_rows):
            coefficients[k].dot(stages, out=self._stage_states[k])
            stages[3 + k] = self.derivative(q_k, v_k, tau)
        x = coefficients[3].dot(stages)  # a new array: the step's result is kept
        return x[0], x[1], stages[5].copy()

    def _locate_impact(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, a1: np.ndarray, h: float
    ) -> tuple[float, np.ndarray, np.ndarray]:
        """First instant ``s ∈ (0, h]`` at which a free contact's gap reaches ``[−tol, 0]``
        (Illinois regula falsi on the RK4 sub-step of length ``s``), and the state there."""
        lo, hi, g_lo, g_hi = 0.0, h, self.dynamics.free_gap(q), None
        q_hi, v_hi, _ = self._rk4(q, v, tau, h, a1)
        g_hi = self.dynamics.free_gap(q_hi)
        side = 0
        for _ in range(IMPACT_ITERATIONS):
            if -IMPACT_TOLERANCE <= g_hi <= 0.0:
                break
            s = hi - g_hi * (hi - lo) / (g_hi - g_lo)
            if not lo < s < hi:
                s = 0.5 * (lo + hi)
            q_s, v_s, _ = self._rk4(q, v, tau, s, a1)
            g_s = self.dynamics.free_gap(q_s)
            if g_s <= 0.0:
                hi, g_hi, q_hi, v_hi = s, g_s, q_s, v_s
                g_lo = 0.5 * g_lo if side == -1 else g_lo
                side = -1
            else:
                lo, g_lo = s, g_s
                g_hi = 0.5 * g_hi if side == 1 else g_hi
                side = 1
        else:
            raise FloatingPointError("impact not located: the gap did not converge")
        return hi, q_hi, v_hi

    def _first_stage(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, time: float, impacts: list[Impact]
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(q̇, q̈)`` at the start of a sub-step: the active set updated at ``q`` and, if a
        contact in contact closes, the impact applied (and recorded) first."""
        dyn = self.dynamics
        evaluated = dyn.rigid and dyn.update_active_set(q, v)
        a = self.derivative(q, v, tau, evaluated)
        if dyn.rigid and dyn.approaching():
            v_after, impulses = dyn.impact(q, v)
            impacts.append(Impact(time, q, v, v_after, impulses))
            v, a = v_after, self.derivative(q, v_after, tau)
        return v, a

    def step(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> Step:
        """Integrate one period from ``(q, q̇)`` with torque ``tau``.

        Returns the state at the end of the period, the exact :class:`Sample` at its start
        and the one of the last RK4 stage, which stands for the end of the period (the stage
        state is within O(h²) of it; re-evaluating there would cost a fifth dynamics solve),
        and the impacts located within the period.
        """
        h_nominal = self._h
        rigid = self.dynamics.rigid
        impacts: list[Impact] = []
        elapsed, start, start_v, a4 = 0.0, None, v, None
        while self.period - elapsed > 1e-15 * self.period:
            h = min(h_nominal, self.period - elapsed)
            v, a1 = self._first_stage(q, v, tau, elapsed, impacts)
            if start is None:
                start, start_v = self._last_sample(a1), v
            q1, v1, a4 = self._rk4(q, v, tau, h, a1)
            if rigid and self.dynamics.free_gap(q1) < -IMPACT_TOLERANCE:
                h, q1, v1 = self._locate_impact(q, v, tau, a1, h)
                a4 = None
            q, v = q1, v1
            elapsed += h
        if a4 is None or (rigid and self.dynamics.free_gap(q) <= 0.0):
            v, a = self._first_stage(q, v, tau, self.period, impacts)  # contact at t_{k+1}
            end = self._last_sample(a)
        else:
            end = self._last_sample(a4)
        return Step(q, v, start_v, start, end, tuple(impacts))
