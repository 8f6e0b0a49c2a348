"""Executing hybrid goals: validation, reference sampling, safety and error statistics.

The ROS-free core of ``controller_node`` (which only translates messages): a goal is a sampled
joint reference ``q_d, q̇_d, q̈_d`` with desired wrenches and a contact model; it is validated
(:func:`make_goal`, :func:`check_goal`: lengths, finite values, increasing times, joint limits,
a start near the current state, and desired wrenches that comply with the contact model,
``Jᵀ f̂_cd ∈ 𝒩_j``, Eq. 4.3.23, and press rather than pull), then sampled every cycle by
quintic Hermite interpolation of ``(q, q̇, q̈)`` (exact for consistent samples) and executed
by the chosen law (``hybrid_law``, ``operational_space``).

Safety (:class:`HybridController`): torques saturate at ``torque_limit``; a goal is aborted
when the contact wrench is stale (none within ``stale_cycles`` cycles of the state), when the
contact force exceeds ``max_force``, when contact is lost (measured normal force below
``contact_loss_force`` for ``contact_loss_cycles`` cycles while pressing is wanted), or on a
non-finite torque. The safe reaction to every abort, and the state with no goal, is the
**hold**: the pose where it happened is held with gravity compensation (the free-motion law
with ``hold_kp``, ``hold_kv`` about that pose, no desired force, force integral cleared).
While the driver's outputs are off (:meth:`HybridController.set_outputs`) no goal runs and the
hold pose follows the arm, so that the hold starts from where the unpowered arm came to rest
when they are enabled again, instead of pulling it back to where the outputs went off.

Sign convention (``wam_hybrid_control.contact``): wrenches are those the surface exerts on the
probe; desired ones have their moment about the tip, measured ones about the base origin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from wam_description import names
from wam_description.model import WamModel
from wam_description.rejections import InputError
from wam_hybrid_control.hybrid_law import Gains, JointSpaceHybridLaw, PointContacts, Reference
from wam_hybrid_control.operational_space import OperationalSpaceHybridLaw
from wam_hybrid_control.terms import ModelTerms

LAWS = ("joint_space", "fisher", "operational_space")
CONTACT_NONE, CONTACT_PLANE, CONTACT_DUAL_WALLS = 0, 1, 2  # wam_interfaces/ContactModel.type
CONTACT_FRAMES = {
    CONTACT_NONE: (),
    CONTACT_PLANE: (names.TIP_FRAME,),
    CONTACT_DUAL_WALLS: names.DUMBBELL_SPHERE_FRAMES,
}
CONTACT_PAYLOAD = {CONTACT_PLANE: "pawn", CONTACT_DUAL_WALLS: "dumbbell"}


@dataclass(frozen=True)
class ControllerSettings:
    """The controller's parameters (``config/wam_hybrid_control.yaml``)."""

    law: str
    joint_gains: Gains
    task_gains: Gains
    torque_limit: np.ndarray  # N·m per joint
    hold_kp: np.ndarray  # 1/s²
    hold_kv: np.ndarray  # 1/s
    stale_cycles: int
    max_force: float  # N
    contact_loss_force: float  # N
    contact_loss_cycles: int
    start_tolerance: float  # rad
    consistency_tolerance: float  # relative residual of Eq. 4.3.23


@dataclass(frozen=True)
class HybridGoal:
    """A validated goal: samples at ``times`` (s from the start) and its contact model."""

    times: np.ndarray  # (K,)
    q: np.ndarray  # (K, nq)
    v: np.ndarray
    a: np.ndarray
    wrenches: np.ndarray  # (K, 6): [f; τ about the tip], base axes
    contacts: PointContacts | None

    @property
    def duration(self) -> float:
        return float(self.times[-1])


def _matrix(name: str, rows, width: int, count: int) -> np.ndarray:
    if len(rows) != count:
        raise InputError(f"{name}: need {count} points, got {len(rows)}")
    for i, row in enumerate(rows):
        if len(row) != width:
            raise InputError(f"{name}: point {i} has {len(row)} values, need {width}")
    values = np.asarray(rows, dtype=float)
    if values.shape != (count, width):
        raise InputError(f"{name}: need {count} points of {width} values, got shape {values.shape}")
    if not np.all(np.isfinite(values)):
        raise InputError(f"{name}: values must be finite")
    return values


def make_goal(
    wam: WamModel,
    times,
    positions,
    velocities,
    accelerations,
    wrenches,
    contact_type: int,
    normals,
) -> HybridGoal:
    """A :class:`HybridGoal` from plain arrays, or :class:`InputError` with the reason.

    ``wrenches`` may be empty for free motion (``contact_type`` 0); a contact goal needs one
    per point. ``normals`` (one unit vector per contact surface) define the contact model.
    """
    times = np.asarray(times, dtype=float)
    count = len(times)
    if count < 2:
        raise InputError(f"the trajectory needs at least 2 points, got {count}")
    if not np.all(np.isfinite(times)) or times[0] < 0.0 or np.any(np.diff(times) <= 0.0):
        raise InputError("time_from_start must be finite, >= 0 and strictly increasing")
    nq = wam.nq
    q = _matrix("positions", positions, nq, count)
    v = _matrix("velocities", velocities, nq, count)
    a = _matrix("accelerations", accelerations, nq, count)
    if np.any(q < wam.lower) or np.any(q > wam.upper):
        raise InputError("positions outside the joint limits")
    if np.any(np.abs(v) > wam.velocity_limit):
        raise InputError(f"velocities beyond the joint speed limits {wam.velocity_limit.tolist()}")
    if contact_type not in CONTACT_FRAMES:
        raise InputError(f"unknown contact model type {contact_type}; use 0, 1 or 2")
    frames = CONTACT_FRAMES[contact_type]
    needed = CONTACT_PAYLOAD.get(contact_type)
    if needed is not None and needed != wam.payload:
        raise InputError(f"contact type {contact_type} needs the {needed} probe, not {wam.payload}")
    if len(normals) != len(frames):
        raise InputError(f"contact type {contact_type} needs {len(frames)} surface normal(s)")
    contacts = None
    if frames:
        try:
            contacts = PointContacts(frames, np.asarray(normals, dtype=float).reshape(-1, 3))
        except ValueError as err:
            raise InputError(f"contact model: {err}") from None
        if len(wrenches) == 0:
            raise InputError("a contact goal needs one desired wrench per point")
    if len(wrenches) == 0:
        wrench_rows = np.zeros((count, 6))
    else:
        wrench_rows = _matrix("desired_wrenches", wrenches, 6, count)
        if contacts is None and np.any(wrench_rows != 0.0):
            raise InputError("desired wrenches need a contact model (type 0 is free motion)")
    return HybridGoal(times, q, v, a, wrench_rows, contacts)


def contact_forces(wam: WamModel, goal: HybridGoal) -> tuple[np.ndarray, np.ndarray]:
    """Normal forces ``λ`` (K×m) of the goal's desired wrenches and the relative residual of
    Eq. 4.3.23 at every knot, ``|(I − P_j) J_tipᵀ ŵ_d| / (1 + |J_tipᵀ ŵ_d|)`` (``P_j`` the
    orthogonal projector onto ``𝒩_j = Image(Jᵀ N)``), vectorised over the knots."""
    terms = ModelTerms(wam, points=goal.contacts.frames)
    count, m = len(goal.times), len(goal.contacts.frames)
    J, J_tip = np.empty((count, 6, wam.nq)), np.empty((count, 6, wam.nq))
    points, tips = np.empty((count, m, 3)), np.empty((count, 1, 3))
    zero = np.zeros(wam.nq)
    for k, q in enumerate(goal.q):
        terms.update(q, zero)
        J[k], J_tip[k], points[k], tips[k, 0] = terms.J, terms.J_point, terms.points, terms.position
    normals, wrenches = goal.contacts.normals, goal.wrenches
    torque = np.einsum("kij,ki->kj", J_tip, wrenches)  # the desired wrenches are about the tip

    def basis(at: np.ndarray) -> np.ndarray:  # N of Eq. 4.2.6 per knot, K×6×m
        moments = np.cross(at, normals[None])
        stacked = np.concatenate([np.broadcast_to(normals, at.shape), moments], axis=2)
        return stacked.transpose(0, 2, 1)

    Y = np.einsum("kim,kij->kmj", basis(points), J)  # N_jᵀ per knot (full rank)
    gram = np.einsum("kmj,knj->kmn", Y, Y)
    coefficients = np.linalg.solve(gram, np.einsum("kmj,kj->km", Y, torque)[..., None])
    in_Nj = np.einsum("kmj,km->kj", Y, coefficients[..., 0])
    size = np.linalg.norm(torque, axis=1)
    residual = np.linalg.norm(torque - in_Nj, axis=1) / (1.0 + size)
    N_tip = basis(points - tips)
    normal = np.einsum("kim,kin->kmn", N_tip, N_tip)
    forces = np.linalg.solve(normal, np.einsum("kim,ki->km", N_tip, wrenches)[..., None])
    return forces[..., 0], residual


def check_goal(
    wam: WamModel, goal: HybridGoal, q_now: np.ndarray, settings: ControllerSettings
) -> None:
    """Raise :class:`InputError` unless the goal starts near ``q_now`` and its desired wrenches
    comply with its contact model (Eq. 4.3.23) and press on the surfaces."""
    gap = float(np.abs(goal.q[0] - q_now).max())
    if gap > settings.start_tolerance:
        raise InputError(
            f"the first point is {gap:.4g} rad from the current state "
            f"(start_tolerance {settings.start_tolerance} rad)"
        )
    if goal.contacts is None:
        return
    forces, residual = contact_forces(wam, goal)
    worst = int(np.argmax(residual))
    if residual[worst] > settings.consistency_tolerance:
        raise InputError(
            f"desired wrench {worst} does not comply with the contact model: Jᵀ f_cd leaves "
            f"N_j by {residual[worst]:.3g} (relative; Eq. 4.3.23, tolerance "
            f"{settings.consistency_tolerance})"
        )
    pulling = np.flatnonzero(np.any(forces < -1e-9, axis=1))
    if pulling.size:
        k = int(pulling[0])
        raise InputError(f"desired wrench {k} pulls on a surface (normal forces {forces[k]})")
    if np.any(forces > settings.max_force):
        raise InputError(f"desired wrenches exceed max_force {settings.max_force} N")


class Sampler:
    """``(q, q̇, q̈)`` at any time by quintic Hermite interpolation of the goal's samples (the
    wrench linearly); constant final sample after the end."""

    def __init__(self, goal: HybridGoal) -> None:
        self.goal = goal
        self.index = 0

    def sample(self, t: float) -> Reference:
        g = self.goal
        times = g.times
        if t >= times[-1]:
            return Reference(g.q[-1].copy(), g.v[-1].copy(), g.a[-1].copy(), g.wrenches[-1].copy())
        t = max(t, float(times[0]))
        while times[self.index + 1] <= t:
            self.index += 1
        k = self.index
        h = times[k + 1] - times[k]
        s = (t - times[k]) / h
        q, v, a = _quintic(g.q[k], g.v[k], g.a[k], g.q[k + 1], g.v[k + 1], g.a[k + 1], h, s)
        wrench = (1.0 - s) * g.wrenches[k] + s * g.wrenches[k + 1]
        return Reference(q, v, a, wrench)


def _quintic(q0, v0, a0, q1, v1, a1, h, s):
    """Position, velocity and acceleration at ``s ∈ [0, 1]`` of the quintic with the given
    end values over a segment of length ``h``."""
    d = q1 - q0
    c3 = 10 * d - (6 * v0 + 4 * v1) * h - (1.5 * a0 - 0.5 * a1) * h * h
    c4 = -15 * d + (8 * v0 + 7 * v1) * h + (1.5 * a0 - a1) * h * h
    c5 = 6 * d - 3 * (v0 + v1) * h - 0.5 * (a0 - a1) * h * h
    c1, c2 = v0 * h, 0.5 * a0 * h * h
    q = q0 + s * (c1 + s * (c2 + s * (c3 + s * (c4 + s * c5))))
    dq = c1 + s * (2 * c2 + s * (3 * c3 + s * (4 * c4 + s * 5 * c5)))
    ddq = 2 * c2 + s * (6 * c3 + s * (12 * c4 + s * 20 * c5))
    return q, dq / h, ddq / (h * h)


@dataclass
class ErrorStatistics:
    """Running RMS and maximum of the joint error (all joints) and the force error (N)."""

    cycles: int = 0
    missed: int = 0
    position_square_sum: float = 0.0
    position_max: float = 0.0
    force_square_sum: float = 0.0
    force_max: float = 0.0
    saturated: int = 0

    def add(self, position_error: np.ndarray, force_error: float) -> None:
        self.cycles += 1
        self.position_square_sum += float(position_error @ position_error)
        self.position_max = max(self.position_max, float(np.abs(position_error).max()))
        self.force_square_sum += force_error * force_error
        self.force_max = max(self.force_max, force_error)

    def rms_position(self, nq: int) -> float:
        return math.sqrt(self.position_square_sum / max(1, self.cycles * nq))

    def rms_force(self) -> float:
        return math.sqrt(self.force_square_sum / max(1, self.cycles))


@dataclass
class Outcome:
    """What one control cycle decided besides the torque."""

    status: str = "idle"  # idle | running | succeeded | aborted
    message: str = ""
    position_error: np.ndarray = field(default_factory=lambda: np.zeros(0))
    force_error: float = 0.0
    time_from_start: float = 0.0


class HybridController:
    """The hold / execute state machine with its safety monitors (see the module docstring)."""

    def __init__(self, wam: WamModel, settings: ControllerSettings) -> None:
        self.wam = wam
        self.settings = settings
        self._hold_law = JointSpaceHybridLaw(wam, self._hold_gains(), settings.torque_limit)
        self.goal: HybridGoal | None = None
        self.hold_pose: np.ndarray | None = None
        self.outputs_enabled = True  # until the driver says otherwise
        self.statistics = ErrorStatistics()
        self._zero = np.zeros(wam.nq)
        self._zero_wrench = np.zeros(6)
        self._last_cycle: int | None = None
        # the reference of the last step, and whether it was a goal's (and a contact goal's)
        self.reference: Reference | None = None
        self.reference_active = self.reference_in_contact = False

    def _hold_gains(self) -> Gains:
        s, zeros = self.settings, np.zeros(self.wam.nq)
        return Gains(s.hold_kp, s.hold_kv, zeros, zeros)

    def update_settings(self, settings: ControllerSettings) -> None:
        """New parameters: the hold uses them at once, a running goal keeps its law."""
        self.settings = settings
        self._hold_law = JointSpaceHybridLaw(self.wam, self._hold_gains(), settings.torque_limit)

    @property
    def active(self) -> bool:
        return self.goal is not None

    def _make_law(self, contacts: PointContacts | None):
        s = self.settings
        if s.law == "operational_space":
            return OperationalSpaceHybridLaw(self.wam, s.task_gains, s.torque_limit, contacts)
        projector = "fisher" if s.law == "fisher" else "joint_space"
        return JointSpaceHybridLaw(self.wam, s.joint_gains, s.torque_limit, contacts, projector)

    def start(self, goal: HybridGoal) -> None:
        """Execute ``goal`` from the next cycle (its time 0 is that cycle's stamp)."""
        self.goal = goal
        self.law = self._make_law(goal.contacts)
        self.sampler = Sampler(goal)
        self.start_time: float | None = None
        self.statistics = ErrorStatistics()
        self._low_force_cycles = 0
        self._last_cycle = None

    def set_outputs(self, enabled: bool) -> bool:
        """The driver's outputs are now ``enabled`` or not; returns whether a goal was ended
        (outputs off). Either way the hold restarts from the next state's pose."""
        ended = self.goal is not None and not enabled
        if ended:
            self.goal = None
        self.outputs_enabled = bool(enabled)
        self.hold_pose = None
        return ended

    def stop(self, q: np.ndarray | None = None) -> None:
        """End the goal (if any) and hold ``q`` (default: the last state's pose)."""
        self.goal = None
        if q is not None:
            self.hold_pose = np.array(q, dtype=float)

    def step(
        self,
        q: np.ndarray,
        v: np.ndarray,
        t: float,
        cycle: int,
        wrench: np.ndarray | None,
        wrench_cycle: int | None,
        dt: float,
    ) -> tuple[np.ndarray, Outcome]:
        """Torque for the state of ``cycle`` (stamp ``t``) and what happened to the goal."""
        if self.goal is None:
            return self._hold(q, v, dt), Outcome()
        if self.start_time is None:
            self.start_time = t
        if self._last_cycle is not None and cycle > self._last_cycle + 1:
            self.statistics.missed += cycle - self._last_cycle - 1
        self._last_cycle = cycle
        elapsed = t - self.start_time
        ref = self.sampler.sample(elapsed)
        reason = self._safety(ref, wrench, cycle, wrench_cycle)
        if reason:
            return self._abort(q, v, dt, reason, elapsed)
        measured = self._zero_wrench if wrench is None else wrench
        tau = self.law.torque(q, v, ref, measured, dt)
        self.reference, self.reference_active = ref, True
        self.reference_in_contact = self.goal.contacts is not None
        if not all(map(math.isfinite, tau.tolist())):  # on floats: numpy's all() costs µs
            return self._abort(q, v, dt, "non-finite torque", elapsed)
        self.statistics.saturated += int(self.law.saturated)
        position_error = ref.q - q
        force_error = 0.0
        if self.goal.contacts is not None:
            force_error = math.hypot(*(measured[:3] - ref.wrench[:3]).tolist())
        self.statistics.add(position_error, force_error)
        outcome = Outcome("running", "", position_error, force_error, elapsed)
        if elapsed >= self.goal.duration - 0.5 * dt:  # the last sample's cycle
            outcome.status, outcome.message = "succeeded", "trajectory executed"
            self.stop(self.goal.q[-1])
        return tau, outcome

    def _safety(self, ref: Reference, wrench, cycle: int, wrench_cycle) -> str:
        s = self.settings
        if self.goal.contacts is None:
            return ""
        if wrench is None or wrench_cycle is None or cycle - wrench_cycle > s.stale_cycles:
            age = "never received" if wrench_cycle is None else f"{cycle - wrench_cycle} cycles old"
            return f"stale contact wrench ({age}; stale_cycles {s.stale_cycles})"
        over = self.over_force(wrench)
        if over:
            return over
        normals = self.goal.contacts.normals  # per contact: normal components of the forces
        desired, measured = normals @ ref.wrench[:3], normals @ wrench[:3]
        lost = (desired > s.contact_loss_force) & (measured < s.contact_loss_force)
        if lost.any():
            measured = float(measured[lost].min())
            self._low_force_cycles += 1
            if self._low_force_cycles >= s.contact_loss_cycles:
                return (
                    f"contact lost: normal force {measured:.3g} N below contact_loss_force "
                    f"{s.contact_loss_force} N for {self._low_force_cycles} cycles"
                )
        else:
            self._low_force_cycles = 0
        return ""

    def over_force(self, wrench: np.ndarray) -> str:
        """Why a measured ``wrench`` aborts the contact goal (its force beyond ``max_force``),
        or "" (also with no contact goal). Every wrench that arrives is judged, not only
        those a step uses."""
        if self.goal is None or self.goal.contacts is None:
            return ""
        force, limit = math.hypot(*wrench[:3].tolist()), self.settings.max_force
        return f"contact force {force:.3g} N beyond max_force {limit} N" if force > limit else ""

    def _abort(self, q, v, dt, reason: str, elapsed: float) -> tuple[np.ndarray, Outcome]:
        self.stop(q)
        return self._hold(q, v, dt), Outcome("aborted", reason, time_from_start=elapsed)

    def _hold(self, q: np.ndarray, v: np.ndarray, dt: float) -> np.ndarray:
        if self.hold_pose is None or not self.outputs_enabled:
            self.hold_pose = np.array(q, dtype=float)
        ref = Reference(self.hold_pose, self._zero, self._zero, self._zero_wrench)
        self.reference, self.reference_active, self.reference_in_contact = ref, False, False
        return self._hold_law.torque(q, v, ref, self._zero_wrench, dt)
