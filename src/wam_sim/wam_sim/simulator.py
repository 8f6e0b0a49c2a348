"""The simulated WAM: one object stepping dynamics, actuators and sensors at the control rate.

Usable directly (tests, other packages' lockstep tests without ROS) and wrapped by
``sim_node``. Cycle ``k`` runs from ``t_k = k T`` to ``t_{k+1}``: :meth:`Simulator.step` takes
the current command for cycle ``k``, integrates the period with the resulting joint torque held,
and returns the ground truth of cycle ``k`` (state, joint torque, acceleration and contact
forces at ``t_k``); the sensors then show the state at ``t_{k+1}``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from wam_description.model import shared_model
from wam_description.rejections import InputError
from wam_description.transmission import wam_transmission
from wam_description.validation import finite_vector
from wam_sim.actuators import Actuators, JointFriction, TorqueRipple
from wam_sim.contact import ContactKind, ContactKinematics, Environment
from wam_sim.dynamics import ContactDynamics, Integrator, Sample, model_with_gravity
from wam_sim.joint_stops import JointStops
from wam_sim.sensors import ForceSensor, encoder_counts

PROJECTION_TOLERANCE = 1e-12  # m
PROJECTION_ITERATIONS = 50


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


@dataclass(frozen=True)
class Disturbances:
    """The switchable imperfections (all off by default)."""

    torque_ripple: bool = False
    joint_friction: bool = False
    torque_noise: bool = False
    sensor_noise: bool = False


@dataclass(frozen=True)
class CycleTruth:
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


class Simulator:
    """The WAM in its environment, stepped one control period at a time."""

    def __init__(self, config: SimulatorConfig = SimulatorConfig()) -> None:
        self.config = config
        self.wam = shared_model(config.payload)
        self.transmission = wam_transmission()
        self.model = model_with_gravity(self.wam.model, config.gravity)
        self.dynamics = ContactDynamics(self.model, config.baumgarte_frequency)
        nq = self.wam.nq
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
            config.payload,
            finite_vector("sensor_bias", config.sensor_bias, 6),
            finite_vector("sensor_noise_std", config.sensor_noise_std, 6),
            self._sensor_rng,
        )
        self.disturbances = Disturbances()
        self.cycle = 0
        self.q = np.zeros(nq)
        self.v = np.zeros(nq)
        self._held_torque = np.zeros(nq)
        self.reset(np.zeros(nq))

    # --- settings ---------------------------------------------------------------------
    def _seed_streams(self) -> None:
        torque, sensor = np.random.SeedSequence(self.config.seed).spawn(2)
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
        onto it (at rest). Returns a note for the caller."""
        self.dynamics.set_environment(environment)
        note = f"environment {environment.type.name}"
        gaps = self.gaps()
        if environment.kind is ContactKind.RIGID and np.any(gaps < 0.0):
            self.reset(self.q, project_onto_surface=True)
            note += f" (configuration penetrated by {-gaps.min():.3g} m: moved onto the surface)"
        self._update_sensors()
        return note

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
    ) -> np.ndarray:
        """Put the arm at ``positions`` (and ``velocities``, default rest); returns q used.

        With ``project_onto_surface`` the configuration is first moved (least-norm joint
        change) onto the active surfaces and the velocity made tangent to them. Also restarts
        the noise streams from the seed, so runs after a reset repeat exactly.
        """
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
        self._seed_streams()
        self._held_torque = self.actuators.joint_torque(np.zeros(nq), q)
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
    def step(self, currents) -> CycleTruth:
        """Integrate cycle ``k`` with the motor ``currents`` (A); returns its ground truth.

        Raises :class:`InputError` (and integrates nothing) for an invalid command.
        """
        currents = self.actuators.validate(currents)
        tau = self.actuators.joint_torque(currents, self.q)
        q1, v1, start, end = self.integrator.step(self.q, self.v, tau)
        if not math.isfinite(q1.dot(q1) + v1.dot(v1)):  # any NaN or inf, or an overflow
            raise FloatingPointError(f"integration diverged at cycle {self.cycle}")
        truth = CycleTruth(
            self.cycle,
            self.time,
            self.q,
            self.v,
            start.accelerations,
            tau,
            start.forces,
            start.centres,
            self.dynamics.contacts.normals.copy(),
        )
        self.q, self.v, self._held_torque = q1, v1, tau
        self.cycle += 1
        self._update_sensors(end)
        return truth

    def _update_sensors(self, sample: Sample | None = None) -> None:
        """Sensor values at the current state, the held torque still applied (t_k⁻)."""
        if sample is None:
            sample = self.integrator.sample(self.q, self.v, self._held_torque)
        self.sample = sample
        contacts = self.dynamics.contacts
        contact = contacts.wrench(sample.forces, sample.centres) if contacts.count else None
        self.true_wrench = self.force_sensor.true_wrench(
            self.q, self.v, sample.accelerations, contact
        )
        self.wrench = self.force_sensor.reading(self.true_wrench)
        self.counts = encoder_counts(self.transmission, self.q)
