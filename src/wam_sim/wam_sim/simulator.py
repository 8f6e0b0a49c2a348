"""The simulated WAM: one object stepping dynamics, actuators and sensors at the control rate.

Usable directly (tests, other packages' lockstep tests without ROS) and wrapped by
``sim_node``. Cycle ``k`` runs from ``t_k = k T`` to ``t_{k+1}``: :meth:`Simulator.step` takes
the current command for cycle ``k``, integrates the period with the resulting joint torque held,
and returns the ground truth of cycle ``k`` (state, joint torque, acceleration and contact
forces at ``t_k⁺``, and the impulses of the impacts within the cycle); the sensors then show
the state at ``t_{k+1}``. A reset restarts the cycle count and sim time at zero, so a run
depends on nothing but the reset (configuration, seed) and the commands.

Encoders count from a power-up offset (``encoder_offsets``, default random from the seed):
the raw counts are ``(⌊θ_m / δ⌋ + offset) mod 2^bits``, so a driver must home (see the README).
Compliant contacts pick their sub-steps (:func:`compliant_substeps`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from wam_description.model import shared_model
from wam_description.rejections import InputError
from wam_description.transmission import wam_transmission
from wam_description.validation import finite_vector
from wam_sim.actuators import Actuators, JointFriction, TorqueRipple
from wam_sim.contact import ContactKind, ContactKinematics, Environment
from wam_sim.dynamics import (
    HOLD_TOLERANCE,
    ContactDynamics,
    Impact,
    Integrator,
    Sample,
    model_with_gravity,
)
from wam_sim.joint_stops import JointStops
from wam_sim.plant import ModelMismatch, perturbed_probe, plant_model
from wam_sim.sensors import ForceSensor, encoder_counts, probe_inertia

PROJECTION_TOLERANCE = 1e-12  # m
PROJECTION_ITERATIONS = 50
#: RK4 rule for compliant contacts: h·max(ω, c/m) ≤ this, ω = √(k/m) (RK4 is stable to 2.78)
COMPLIANT_STEP_PRODUCT = 0.5
COMPLIANT_MASS_MARGIN = 0.5  # m taken as this times the effective mass at set-up
MAX_SUBSTEPS = 100


def compliant_substeps(
    period: float, stiffness: float, damping: float, effective_mass: float
) -> int:
    """Sub-steps per period so that RK4 resolves a compliant contact.

    With ``m = COMPLIANT_MASS_MARGIN · m_eff`` (the effective mass may drop as the arm moves)
    and ``ω = √(k/m)``, the sub-step ``h`` satisfies ``h · max(ω, c/m) ≤ 0.5``: the contact
    oscillation is resolved with ≥ 12 sub-steps per period of it and the damper's pole well
    inside RK4's stability region. Raises :class:`InputError` beyond :data:`MAX_SUBSTEPS`.
    """
    m = COMPLIANT_MASS_MARGIN * effective_mass
    rate = max(math.sqrt(stiffness / m), damping / m)
    needed = max(1, math.ceil(period * rate / COMPLIANT_STEP_PRODUCT))
    if needed > MAX_SUBSTEPS:
        raise InputError(
            f"compliant contact k = {stiffness:g} N/m, c = {damping:g} N·s/m with effective "
            f"mass {effective_mass:.3g} kg needs {needed} RK4 sub-steps per {period:g} s "
            f"(at most {MAX_SUBSTEPS}): use a softer contact or the RIGID kind"
        )
    return needed


@dataclass(frozen=True)
class SimulatorConfig:
    """Everything fixed for a simulator's life (the node's parameters)."""

    payload: str = "pawn"
    period: float = 1e-3
    substeps: int = 1
    gravity: bool = True
    baumgarte_frequency: float = 100.0
    command_limit: float = 13.8  # A: larger commands are rejected
    viscous_friction_scale: float = 1.0  # times the model's joint damping (wam4.yaml)
    coulomb_friction: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)  # N·m
    coulomb_smoothing_speed: float = 0.01  # rad/s
    joint_stop_stiffness: float = 2000.0  # N·m/rad
    joint_stop_damping: float = 20.0  # N·m·s/rad
    ripple: TorqueRipple = field(default_factory=lambda: TorqueRipple(0.04, 6, 0.005, 24))
    torque_noise_std: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)  # N·m
    sensor_bias: tuple[float, ...] = (0.0,) * 6  # N, N·m
    sensor_noise_std: tuple[float, ...] = (0.0,) * 6  # N, N·m
    seed: int = 0
    restitution: float = 0.0  # Newton's coefficient of the rigid impacts (0 plastic)
    encoder_offsets: tuple[int, ...] | None = None  # counts at zero angle; None, -1: random
    mismatch: ModelMismatch = field(default_factory=ModelMismatch)


@dataclass(frozen=True)
class Disturbances:
    """The switchable imperfections (all off by default)."""

    torque_ripple: bool = False
    joint_friction: bool = False
    torque_noise: bool = False
    sensor_noise: bool = False


class CycleTruth(NamedTuple):
    """Ground truth of cycle ``k`` at ``t_k``."""

    cycle: int
    time: float
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    torques: np.ndarray  # joint torque the motors applied (plus torque noise), N·m
    contact_forces: np.ndarray  # normal force λ of each contact, N
    contact_points: np.ndarray  # sphere centres (tip), base frame, m
    contact_normals: np.ndarray
    contact_impulses: np.ndarray  # Σ Λ of each contact over the cycle's impacts, N·s
    impacts: tuple[Impact, ...]  # within [t_k, t_{k+1}]


class Snapshot(NamedTuple):
    """What a :meth:`Simulator.step` changes, for :meth:`Simulator.restore`."""

    cycle: int
    state: tuple  # q, q̇, the held torque, the impulse wrench, the sensor values
    in_contact: np.ndarray
    forces: np.ndarray
    noise: tuple[dict, dict]  # the torque and sensor noise streams


class Simulator:
    """The WAM in its environment, stepped one control period at a time."""

    #: attributes a step replaces (new objects: a snapshot keeps references)
    STEPPED = ("q", "v", "_held_torque", "_impulse_wrench", "sample", "true_wrench", "wrench",
               "counts")  # fmt: skip

    def __init__(self, config: SimulatorConfig = SimulatorConfig()) -> None:
        self.config = config
        self.wam = shared_model(config.payload)
        self.transmission = wam_transmission()
        if not (math.isfinite(config.restitution) and 0.0 <= config.restitution <= 1.0):
            raise InputError(f"restitution must be in [0, 1], got {config.restitution}")
        if config.seed < 0:
            raise InputError(f"seed must be >= 0, got {config.seed}")
        probe = probe_inertia(config.payload)
        plant = plant_model(self.wam.model, probe, config.mismatch)
        self.model = model_with_gravity(plant, config.gravity)
        self.dynamics = ContactDynamics(self.model, config.baumgarte_frequency)
        self.dynamics.restitution = config.restitution
        nq = self.wam.nq
        self.encoder_offsets = self._encoder_offsets(config)
        self.friction = JointFriction(
            config.viscous_friction_scale * self.wam.model.damping,
            finite_vector("coulomb_friction", config.coulomb_friction, nq),
            config.coulomb_smoothing_speed,
        )
        stops = JointStops(
            self.wam.lower, self.wam.upper, config.joint_stop_stiffness, config.joint_stop_damping
        )
        self.integrator = Integrator(
            self.dynamics, config.period, config.substeps, self.friction, stops
        )
        self._seed_streams()
        self.actuators = Actuators(
            self.transmission,
            self.transmission.current_limit,
            config.command_limit,
            config.ripple,
            finite_vector("torque_noise_std", config.torque_noise_std, nq),
            self._torque_rng,
        )
        self.force_sensor = ForceSensor(
            self.model,
            perturbed_probe(probe, config.mismatch),
            finite_vector("sensor_bias", config.sensor_bias, 6),
            finite_vector("sensor_noise_std", config.sensor_noise_std, 6),
            self._sensor_rng,
        )
        self.disturbances = Disturbances()
        self.cycle = 0
        self.q = np.zeros(nq)
        self.v = np.zeros(nq)
        self._held_torque = np.zeros(nq)
        self._impulse_wrench: np.ndarray | None = None
        self._compliant_substeps = 1
        self.reset(np.zeros(nq))

    #: fields fixed at construction (the plant, the clock, the encoders' power-up)
    FIXED = ("payload", "period", "gravity", "encoder_offsets", "mismatch")

    def configure(self, config: SimulatorConfig) -> None:
        """Apply a new configuration at run time (the live parameters of ``sim_node``).

        Everything but :attr:`FIXED` takes effect from the next step; the seed from the next
        reset. Raises :class:`InputError` (nothing changed) for an invalid one.
        """
        nq = self.wam.nq
        changed = [f for f in self.FIXED if getattr(config, f) != getattr(self.config, f)]
        if changed:
            raise InputError(f"{', '.join(changed)} cannot change while running")
        if not (math.isfinite(config.restitution) and 0.0 <= config.restitution <= 1.0):
            raise InputError(f"restitution must be in [0, 1], got {config.restitution}")
        if config.seed < 0 or config.substeps < 1:
            raise InputError("seed must be >= 0 and substeps >= 1")
        friction = JointFriction(
            config.viscous_friction_scale * self.wam.model.damping,
            finite_vector("coulomb_friction", config.coulomb_friction, nq),
            config.coulomb_smoothing_speed,
        )
        noise = finite_vector("torque_noise_std", config.torque_noise_std, nq)
        bias = finite_vector("sensor_bias", config.sensor_bias, 6)
        sensor_noise = finite_vector("sensor_noise_std", config.sensor_noise_std, 6)
        friction.enabled = self.friction.enabled
        self.friction = self.integrator.friction = friction
        self.integrator.stops = JointStops(
            self.wam.lower, self.wam.upper, config.joint_stop_stiffness, config.joint_stop_damping
        )
        self.integrator.substeps = max(config.substeps, self._compliant_substeps)
        self.dynamics.restitution = config.restitution
        self.dynamics.set_baumgarte_frequency(config.baumgarte_frequency)
        self.actuators.command_limit = float(config.command_limit)
        self.actuators.ripple = config.ripple
        self.actuators.torque_noise_std = noise
        self.force_sensor.bias, self.force_sensor.noise_std = bias, sensor_noise
        self.config = config

    # --- settings ---------------------------------------------------------------------
    def _encoder_offsets(self, config: SimulatorConfig) -> np.ndarray:
        """Power-up counter values at the zero motor angle; ``None`` or ``-1`` entries random
        (the seed's third stream)."""
        span, nq = 1 << self.transmission.counter_bits, self.wam.nq
        stream = np.random.SeedSequence(config.seed).spawn(3)[2]
        random = np.random.Generator(np.random.PCG64(stream)).integers(0, span, nq)
        if config.encoder_offsets is None:
            return random
        offsets = np.asarray(config.encoder_offsets)
        if offsets.shape != (nq,) or np.any((offsets < -1) | (offsets >= span)):
            raise InputError(
                f"encoder_offsets must be {nq} counts in [0, {span}) or -1 (random), "
                f"got {list(config.encoder_offsets)}"
            )
        return np.where(offsets == -1, random, offsets).astype(np.int64)

    def _seed_streams(self, seed: int | None = None) -> None:
        self.seed = self.config.seed if seed is None else seed
        torque, sensor = np.random.SeedSequence(self.seed).spawn(2)
        self._torque_rng = np.random.Generator(np.random.PCG64(torque))
        self._sensor_rng = np.random.Generator(np.random.PCG64(sensor))
        if hasattr(self, "actuators"):
            self.actuators.rng, self.force_sensor.rng = self._torque_rng, self._sensor_rng

    @property
    def time(self) -> float:
        return self.cycle * self.config.period

    @property
    def environment(self) -> Environment:
        return self.dynamics.environment

    def set_disturbances(self, disturbances: Disturbances) -> None:
        self.disturbances = disturbances
        self.actuators.ripple_on = disturbances.torque_ripple
        self.friction.enabled = disturbances.joint_friction
        self.actuators.noise_on = disturbances.torque_noise
        self.force_sensor.noise_on = disturbances.sensor_noise
        self._update_sensors()

    def set_environment(self, environment: Environment) -> str:
        """Switch the environment; a configuration that penetrates a rigid surface is moved
        onto it (at rest). A compliant contact sets the sub-steps (:func:`compliant_substeps`;
        :class:`InputError`, nothing changed, if it needs too many). Returns a note."""
        needed = 1
        if environment.kind is ContactKind.COMPLIANT and environment.count:
            trial = ContactDynamics(self.model, self.config.baumgarte_frequency)
            trial.set_environment(environment)
            mass = float(trial.effective_masses(self.q).min())
            needed = compliant_substeps(
                self.config.period, environment.stiffness, environment.damping, mass
            )
        self.dynamics.set_environment(environment)
        self._compliant_substeps = needed
        substeps = self.integrator.substeps = max(self.config.substeps, needed)
        note = f"environment {environment.type.name}, {substeps} RK4 sub-step(s) per period"
        gaps = self.gaps()
        if environment.kind is ContactKind.RIGID and np.any(gaps < 0.0):
            self.reset(self.q, project_onto_surface=True, restart=False)
            note += f" (configuration penetrated by {-gaps.min():.3g} m: moved onto the surface)"
        self._mark_contacts()
        self._update_sensors()
        return note

    def _mark_contacts(self) -> None:
        """Rigid contacts touching the current configuration (|φ| at the hold tolerance) are in
        contact."""
        dyn = self.dynamics
        if dyn.rigid:
            gap = np.array(dyn.contacts.gaps_at(dyn.data, self.q))
            dyn.set_active(gap <= HOLD_TOLERANCE)

    # --- state ------------------------------------------------------------------------
    def gaps(self, q: np.ndarray | None = None) -> np.ndarray:
        """Gap φ of each contact (m; negative: penetration)."""
        contacts = self.dynamics.contacts
        q = self.q if q is None else q
        contacts.evaluate(self.dynamics.data, q, np.zeros_like(q))
        return contacts.gap.copy()

    def reset(
        self,
        positions,
        velocities=(),
        project_onto_surface: bool = False,
        seed: int | None = None,
        restart: bool = True,
    ) -> np.ndarray:
        """Put the arm at ``positions`` (and ``velocities``, default rest); returns q used.

        With ``project_onto_surface`` the configuration is first moved (least-norm joint
        change) onto the active surfaces and the velocity made tangent to them. Restarts the
        cycle count and sim time at zero (unless ``restart`` is false) and the noise streams
        from ``seed`` (default the configured one), so runs after a reset repeat exactly. The
        encoder offsets are kept (no power cycle): the counts follow the motor angles.
        """
        if seed is not None and seed < 0:
            raise InputError(f"seed must be >= 0, got {seed}")
        nq = self.wam.nq
        q = finite_vector("joint_positions", positions, nq)
        v = (
            np.zeros(nq)
            if len(velocities) == 0
            else finite_vector("joint_velocities", velocities, nq)
        )
        if np.any(np.abs(v) > self.wam.velocity_limit):
            raise InputError(f"joint_velocities {v.tolist()} exceed {self.wam.velocity_limit}")
        contacts = self.dynamics.contacts
        if project_onto_surface:
            if contacts.count == 0:
                raise InputError("project_onto_surface needs an environment with surfaces")
            q, v = self._project(q, v, contacts)
        if not self.wam.within_limits(q):
            raise InputError(
                f"joint_positions {q.tolist()} outside limits "
                f"[{self.wam.lower.tolist()}, {self.wam.upper.tolist()}]"
            )
        gaps = self.gaps(q)
        if self.environment.kind is ContactKind.RIGID and np.any(gaps < -1e-6):
            raise InputError(
                f"the configuration penetrates a rigid surface by {-gaps.min():.3g} m; "
                "use project_onto_surface"
            )
        self.q, self.v = q, v
        if restart:
            self.cycle = 0
            self._seed_streams(seed)
        self._held_torque = self.actuators.joint_torque(np.zeros(nq), q)
        self._impulse_wrench = None
        self._mark_contacts()
        self._update_sensors()
        return q.copy()

    def _project(
        self, q: np.ndarray, v: np.ndarray, contacts: ContactKinematics
    ) -> tuple[np.ndarray, np.ndarray]:
        data = self.dynamics.data
        for _ in range(PROJECTION_ITERATIONS):
            contacts.evaluate(data, q, v)
            if np.max(np.abs(contacts.gap)) < PROJECTION_TOLERANCE:
                pinv = np.linalg.pinv(contacts.rows)
                return q, v - pinv @ (contacts.rows @ v)
            q = q - np.linalg.lstsq(contacts.rows, contacts.gap, rcond=None)[0]
        raise InputError("could not move the configuration onto the surface(s): out of reach?")

    # --- stepping ----------------------------------------------------------------------
    def snapshot(self) -> Snapshot:
        """The state before a step, so that the step can be undone (:meth:`restore`):
        ``restore(snapshot())`` then ``step(u)`` gives the same bits as ``step(u)``."""
        dyn = self.dynamics
        return Snapshot(
            self.cycle,
            tuple(getattr(self, name) for name in self.STEPPED),
            dyn.in_contact.copy(),
            dyn.forces.copy(),
            (self._torque_rng.bit_generator.state, self._sensor_rng.bit_generator.state),
        )

    def restore(self, snapshot: Snapshot) -> None:
        """Back to the state of :meth:`snapshot` (same configuration and environment)."""
        self.cycle = snapshot.cycle
        for name, value in zip(self.STEPPED, snapshot.state, strict=True):
            setattr(self, name, value)
        self.dynamics.set_active(snapshot.in_contact)
        self.dynamics.forces[:] = snapshot.forces
        torque, sensor = snapshot.noise
        self._torque_rng.bit_generator.state = torque
        self._sensor_rng.bit_generator.state = sensor

    def step(self, currents) -> CycleTruth:
        """Integrate cycle ``k`` with the motor ``currents`` (A); returns its ground truth.

        Raises :class:`InputError` (and integrates nothing) for an invalid command.
        """
        currents = self.actuators.validate(currents)
        tau = self.actuators.joint_torque(currents, self.q)
        step = self.integrator.step(self.q, self.v, tau)
        q1, v1 = step.positions, step.velocities
        if not math.isfinite(q1.dot(q1) + v1.dot(v1)):  # any NaN or inf, or an overflow
            raise FloatingPointError(f"integration diverged at cycle {self.cycle}")
        contacts = self.dynamics.contacts
        impulses = contacts.no_impulses
        if step.impacts:
            impulses = sum(impact.impulses for impact in step.impacts)
        truth = CycleTruth(
            self.cycle,
            self.time,
            self.q,
            step.start_velocities,
            step.start.accelerations,
            tau,
            step.start.forces,
            step.start.centres,
            contacts.normals,
            impulses,
            step.impacts,
        )
        self._impulse_wrench = self._sensor_impulse(step.impacts) if step.impacts else None
        self.q, self.v, self._held_torque = q1, v1, tau
        self.cycle += 1
        self._update_sensors(step.end)
        return truth

    def _sensor_impulse(self, impacts: tuple[Impact, ...]) -> np.ndarray:
        """Impulsive wrench (N·s, N·m·s) the probe exerted on the JR3 over the cycle."""
        total = np.zeros(6)
        contacts = self.dynamics.contacts
        for impact in impacts:
            centres = np.array(
                [self.wam.frame_position(impact.positions, f) for f in self.environment.frames]
            )
            total += self.force_sensor.impulse(
                impact.positions,
                impact.velocities_after - impact.velocities_before,
                contacts.wrench(impact.impulses, centres),
            )
        return total

    def _update_sensors(self, sample: Sample | None = None) -> None:
        """Sensor values at the current state, the held torque still applied (t_k⁻)."""
        if sample is None:
            sample = self.integrator.sample(self.q, self.v, self._held_torque)
        self.sample = sample
        contact = sample.wrench if self.environment.count else None
        self.true_wrench = self.force_sensor.true_wrench(
            self.q, self.v, sample.accelerations, contact
        )
        # the JR3's filter spreads an impact over the sample it falls in: mean over the period
        felt = self.true_wrench
        if self._impulse_wrench is not None:
            felt = felt + self._impulse_wrench / self.config.period
        self.wrench = self.force_sensor.reading(felt)
        self.counts = encoder_counts(self.transmission, self.q, self.encoder_offsets)
